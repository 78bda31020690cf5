"""Summaries of one condition group that the report and the stages' sections share."""

from __future__ import annotations

from typing import Any

import numpy as np

from qlwr.analysis import stats
from qlwr.analysis.bootstrap import bootstrap_rmst
from qlwr.analysis.compare import from_boot
from qlwr.analysis.samples import sample_of
from qlwr.experiments.results import ConditionGroup


def summarize_group(g: ConditionGroup, rng) -> dict[str, Any]:
    """Restricted mean with its seed-clustered interval (:mod:`~qlwr.analysis.compare`),
    median and censored fraction of a group."""
    steps, cens = g.all_steps()
    by_seed = [s for s in g.steps_by_seed() if len(s)]
    est = lo = hi = float("nan")
    if len(steps):
        s = sample_of(g)
        (rmst,), (boot,) = bootstrap_rmst([[s]], float(steps.max()), rng=rng)
        c = from_boot(s.label, "", "steps", rmst[0], boot[:, 0], s.n_seeds, runs=s.n_runs)
        est, (lo, hi) = c.estimate, c.interval()
        lo, hi = max(lo, 0.0), min(hi, float(steps.max()))  # a restricted mean lies in [0, cap]
    summary = stats.summarize(steps, cens) if len(steps) else {}
    metres, _ = g.all_metres()
    return {
        "label": g.label,
        "n": len(steps),
        "seeds": len(by_seed),
        "mean": float(est),
        "lo": float(lo),
        "hi": float(hi),
        "median": float(summary.get("median", float("nan"))),
        "censored": float(summary.get("censored_fraction", float("nan"))),
        "metres": float(np.mean(metres)) if len(metres) else float("nan"),
        "stalled": g.stalled_fraction(),
    }


def recovery_mean(g: ConditionGroup | None, name: str) -> float:
    """The mean over a recovery group's runs of one measure (``coverage_fraction``,
    ``stuck_fraction``, ``collisions_per_10k``); NaN without the group or the measure."""
    if g is None:
        return float("nan")
    vals = [m[name] for m in g.metrics.values() if name in m]
    return float(np.mean(vals)) if vals else float("nan")


__all__ = ["recovery_mean", "summarize_group"]
