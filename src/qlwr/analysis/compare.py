"""Two conditions compared with the training seed as the unit of replication.

:func:`compare` gives the restricted-mean difference of two conditions with its
seed-clustered interval and p-value (:mod:`qlwr.analysis.bootstrap`) and a Cox hazard
ratio clustered on the seed (:mod:`qlwr.analysis.cox`); :func:`gain_contrasts`, linear
contrasts of several cells' gains; :func:`from_boot`, a :class:`Comparison` of any
statistic bootstrapped elsewhere. :func:`qlwr.analysis.verdicts.judge` reads them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qlwr.analysis.bootstrap import N_BOOT, bootstrap_rmst, bootstrap_se, t_interval, t_p_value
from qlwr.analysis.cox import cox_hazard_ratio
from qlwr.analysis.rmst import rmst
from qlwr.analysis.rules import ALPHA, ceiling_reason, seeds_reason, too_few_seeds
from qlwr.analysis.samples import NO_SEED, Sample


@dataclass(frozen=True)
class Comparison:
    """Condition ``a`` against condition ``b``: the RMST difference ``a - b``."""

    a: str
    b: str
    measure: str
    tau: float
    estimate: float
    rmst_a: float
    rmst_b: float
    low: float
    high: float
    p_value: float
    seeds: int
    runs: int
    censored_a: float
    censored_b: float
    hazard_ratio: float = math.nan
    hr_low: float = math.nan
    hr_high: float = math.nan
    hr_p: float = math.nan
    reason: str | None = None
    """Why the comparison cannot be judged (None when it can)."""
    boot: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)

    clusters: int = 0
    """Independent units the bootstrap resampled: training seeds, or runs when the
    conditions have no training seed."""

    @property
    def se(self) -> float:
        """Standard error of the estimate (bootstrap, with the factor k / (k - 1))."""
        return bootstrap_se(self.boot, self.clusters)

    def interval(self, level: float = 1.0 - ALPHA) -> tuple[float, float]:
        """The interval of the estimate at ``level``: ``estimate +- t_(k-1) se``."""
        return t_interval(self.estimate, self.se, self.clusters, level)

    def p(self, null: float = 0.0) -> float:
        """Two-sided p-value of an estimate equal to ``null`` (t with k - 1 df)."""
        return t_p_value(self.estimate, self.se, self.clusters, null)


def _not_judged(a: Sample | None, b: Sample | None, measure: str, reason: str) -> Comparison:
    nan = math.nan
    return Comparison(
        a.label if a else "?",
        b.label if b else "?",
        measure,
        nan,
        nan,
        nan,
        nan,
        nan,
        nan,
        nan,
        min(a.n_seeds, b.n_seeds) if a and b else 0,
        0,
        a.censored_fraction if a else nan,
        b.censored_fraction if b else nan,
        reason=reason,
    )


def compare(
    a: Sample | None,
    b: Sample | None,
    tau: float | None = None,
    measure: str = "steps",
    n_boot: int = N_BOOT,
    rng: np.random.Generator | int | None = None,
    paired: bool = True,
    cox: bool = True,
) -> Comparison:
    """Compare two conditions by their restricted means, the seed as the unit.

    Parameters
    ----------
    a, b
        The conditions (:func:`sample_of`); None (not measured) gives a comparison
        that says so.
    tau
        Restriction time; default the smaller of the two samples' longest runs (with a
        common step cap, the cap).
    measure
        Name of the measure, for the text.
    n_boot
        Bootstrap resamples.
    rng
        Generator or seed.
    paired
        Runs with the same seed and run index started from the same pose (the same
        arena): resample them together. Otherwise (e.g. two arenas) the seeds are
        still drawn together when both have them, the poses independently.
    cox
        Also fit the Cox model.

    Returns
    -------
    Comparison
        With ``reason`` set when the data cannot support a verdict: a missing or
        empty condition, fewer than :data:`MIN_SEEDS` seeds, conditions that cannot
        be paired, or the better condition censored above :data:`CEILING_CENSORED`
        (the estimate and interval are still given then).
    """
    if a is None or b is None:
        return _not_judged(a, b, measure, "not measured")
    if not a.n_runs or not b.n_runs:
        return _not_judged(a, b, measure, "a condition has no runs")
    if tau is None:
        tau = min(max(float(v[1].max()) for v in s.seeds.values()) for s in (a, b))
    if not tau > 0:
        return _not_judged(a, b, measure, "no run lasted any time")
    try:
        if paired:
            (est,), (boot,) = bootstrap_rmst([[a, b]], tau, n_boot, rng)
        else:
            est, boot = _unpaired(a, b, tau, n_boot, rng)
    except ValueError as exc:
        return _not_judged(a, b, measure, str(exc))
    diff = boot[:, 0] - boot[:, 1]
    seeds = min(a.n_seeds, b.n_seeds) if a.n_seeds and b.n_seeds else max(a.n_seeds, b.n_seeds)
    reason = seeds_reason(a, b) or ceiling_reason(a if est[0] >= est[1] else b)
    hr = cox_hazard_ratio(a, b) if cox else (math.nan,) * 4
    clusters = seeds if seeds else min(a.n_runs, b.n_runs)
    se = bootstrap_se(diff, clusters)
    d = float(est[0] - est[1])
    lo, hi = t_interval(d, se, clusters, 1.0 - ALPHA)
    return Comparison(
        a.label,
        b.label,
        measure,
        float(tau),
        d,
        float(est[0]),
        float(est[1]),
        lo,
        hi,
        t_p_value(d, se, clusters),
        seeds,
        min(a.n_runs, b.n_runs),
        a.censored_fraction,
        b.censored_fraction,
        *hr,
        reason=reason,
        boot=diff,
        clusters=clusters,
    )


def _unpaired(a: Sample, b: Sample, tau: float, n_boot: int, rng: Any):
    """Seeds drawn together (when both have them), poses independently per sample."""
    gen = np.random.default_rng(rng)
    shared = sorted((set(a.seeds) & set(b.seeds)) - {NO_SEED})
    if a.n_seeds and b.n_seeds and not shared:
        raise ValueError("the conditions share no training seed")

    def pooled(s: Sample, keys: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.concatenate([s.seeds[k][1] for k in keys]),
            np.concatenate([s.seeds[k][2] for k in keys]),
        )

    keys_a = shared if a.n_seeds and b.n_seeds else sorted(a.seeds)
    keys_b = shared if a.n_seeds and b.n_seeds else sorted(b.seeds)
    est = np.array([rmst(*pooled(a, keys_a), tau), rmst(*pooled(b, keys_b), tau)])
    boot = np.empty((n_boot, 2))
    for i in range(n_boot):
        pick = gen.integers(0, len(shared), len(shared)) if shared else None
        for j, (s, keys) in enumerate(((a, keys_a), (b, keys_b))):
            drawn = (
                [keys[p] for p in pick]
                if pick is not None
                else [keys[p] for p in gen.integers(0, len(keys), len(keys))]
            )
            ts, es = [], []
            for k in drawn:
                _, t, e = s.seeds[k]
                idx = gen.integers(0, len(t), len(t))
                ts.append(t[idx])
                es.append(e[idx])
            boot[i, j] = rmst(np.concatenate(ts), np.concatenate(es), tau)
    return est, boot


def gain_contrasts(
    cells: dict[str, tuple[Sample, Sample]],
    contrasts: dict[str, dict[str, float]],
    tau: float,
    n_boot: int = N_BOOT,
    rng: np.random.Generator | int | None = None,
) -> list[Comparison]:
    """Linear contrasts of several cells' gains, ``RMST(a) - RMST(b)`` per cell.

    The cells' tables are different training runs, so each cell is a block of its
    own (:func:`bootstrap_rmst`): its seeds are drawn independently of the others'.

    Parameters
    ----------
    cells
        ``{cell: (a, b)}``, e.g. LWR n = 2 and the table of each cell.
    contrasts
        ``{name: {cell: weight}}``; a contrast naming a cell not in ``cells`` is
        returned not judged.
    tau
        Restriction time.
    n_boot, rng
        As for :func:`bootstrap_rmst`.

    Returns
    -------
    list of Comparison
        One per contrast, its estimate ``sum weight x gain``; its clusters are the
        smallest cell's seeds.
    """
    names = list(cells)
    estimates, boots = bootstrap_rmst([list(cells[n]) for n in names], tau, n_boot, rng)
    gain = {n: float(e[0] - e[1]) for n, e in zip(names, estimates, strict=True)}
    gain_boot = {n: b[:, 0] - b[:, 1] for n, b in zip(names, boots, strict=True)}
    out = []
    for label, weights in contrasts.items():
        missing = [c for c in weights if c not in cells]
        if missing:
            out.append(
                from_boot(
                    label,
                    "0",
                    "steps",
                    math.nan,
                    np.zeros(0),
                    0,
                    f"not measured: {', '.join(missing)}",
                )
            )
            continue
        used = [cells[c] for c in weights]
        seeds = min(min(a.n_seeds, b.n_seeds) for a, b in used)
        reason = too_few_seeds(seeds)
        if reason is None:
            for c, (a, b) in zip(weights, used, strict=True):
                best = a if gain[c] >= 0 else b
                reason = ceiling_reason(best)
                if reason is not None:
                    reason = f"{c}: {reason}"
                    break
        est = sum(w * gain[c] for c, w in weights.items())
        boot = sum(w * gain_boot[c] for c, w in weights.items())
        out.append(from_boot(label, "0", "steps", est, boot, seeds, reason))
    return out


def from_boot(
    a: str,
    b: str,
    measure: str,
    estimate: float,
    boot: np.ndarray,
    seeds: int,
    reason: str | None = None,
    runs: int = 0,
) -> Comparison:
    """A :class:`Comparison` of any statistic whose clustered bootstrap was drawn
    elsewhere (e.g. a contrast of several conditions' restricted means); ``seeds`` is
    the number of clusters resampled (``runs`` when there are no seeds)."""
    boot = np.asarray(boot, dtype=np.float64)
    clusters = seeds if seeds else runs
    se = bootstrap_se(boot, clusters)
    lo, hi = t_interval(float(estimate), se, clusters, 1.0 - ALPHA)
    nan = math.nan
    return Comparison(
        a,
        b,
        measure,
        nan,
        float(estimate),
        nan,
        nan,
        lo,
        hi,
        t_p_value(float(estimate), se, clusters),
        seeds,
        runs,
        nan,
        nan,
        reason=reason,
        boot=boot,
        clusters=clusters,
    )
