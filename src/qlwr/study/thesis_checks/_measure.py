"""Measurements and verdict helpers the thesis checks share.

* :func:`first_collisions`: a controller's runs to the first collision from the
  arena's shared start poses, one entry per training seed, cached on disk;
* :func:`sample`: those runs as a :class:`~qlwr.analysis.samples.Sample`;
* :func:`seed_mean`: a per-seed statistic's mean over seeds with its clustered
  bootstrap, as a :class:`~qlwr.analysis.compare.Comparison` that
  :func:`~qlwr.analysis.verdicts.judge` reads;
* :func:`member_record`, :func:`verdict_record`: the plain data a study's JSON keeps.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import atomic_write_text
from qlwr.analysis.bootstrap import N_BOOT, bootstrap_rmst
from qlwr.analysis.compare import Comparison, from_boot
from qlwr.analysis.rules import too_few_seeds
from qlwr.analysis.samples import NO_SEED, Sample
from qlwr.analysis.verdicts import judge
from qlwr.control.evaluate import first_collision_runs, start_poses
from qlwr.study.thesis_checks._budget import CheckBudget

POSE_SEED = 1
"""Seed of every arena's start poses (the same poses for every condition there)."""
RUN_SEED = 2
"""Seed of the runs' noise generators (the same noise for every condition)."""
BOOT_SEED = 0
"""Seed of every bootstrap (a study renders the same twice)."""


def first_collisions(
    cache: Path,
    key: str,
    world_of: Callable[[Any], Any],
    controllers: Sequence[Callable[[], Any]],
    budget: CheckBudget,
    tails: bool = False,
) -> list[dict[str, list]]:
    """Runs to the first collision of one controller per training seed.

    Parameters
    ----------
    cache
        Folder of the cached runs; ``cache/<key>.json`` holds them once measured.
    key
        Names the condition (controller, tables, arena, updates).
    world_of
        ``seed index -> World`` the runs happen in.
    controllers
        Per seed, a function building the controller (called only when not cached).
    budget
        Start poses and cap.
    tails
        The runs must record how far a censored run moved in its last 2,000 steps
        (``tail_extent_m``, for the stall rule); a cached measurement without it is
        measured again.

    Returns
    -------
    list of dict
        Per seed: ``steps``, ``censored``, ``collision_xy`` and ``tail_extent_m``
        (lists; the last NaN, written null, for a run that collided).
    """
    path = Path(cache) / f"{key}.json"
    want = {"n_poses": budget.n_poses, "cap": budget.cap, "seeds": len(controllers)}
    if path.exists():
        data = json.loads(path.read_text())
        if data.get("key") == want and (not tails or "tail_extent_m" in data["runs"][0]):
            return data["runs"]
    runs = []
    for i, make in enumerate(controllers):
        world = world_of(i)
        poses = start_poses(world, budget.n_poses, seed=POSE_SEED)
        r = first_collision_runs(world, make(), poses, max_steps=budget.cap, seed=RUN_SEED)
        runs.append(
            {
                "steps": r.steps.tolist(),
                "censored": r.censored.tolist(),
                "collision_xy": np.nan_to_num(r.collision_xy, nan=-1.0).tolist(),
                "tail_extent_m": [None if math.isnan(x) else x for x in r.tail_extent_m],
            }
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({"key": want, "runs": runs}) + "\n")
    return runs


def stalled(r: dict[str, list]) -> np.ndarray:
    """The stall rule of :func:`qlwr.analysis.samples.sample_of`: censored, and the
    last 2,000 steps within one body diameter."""
    from qlwr.analysis.samples import STALL_EXTENT_M
    from qlwr.control.evaluate import stalled_runs

    tail = np.array([np.nan if x is None else x for x in r["tail_extent_m"]], dtype=float)
    return stalled_runs(np.asarray(r["censored"], dtype=bool), tail, STALL_EXTENT_M)


def sample(
    label: str,
    runs: Sequence[dict[str, list]],
    seeded: bool = True,
    stalls_as_failures: bool = False,
) -> Sample:
    """Per-seed runs as a :class:`~qlwr.analysis.samples.Sample` (steps, censored at
    the cap); ``seeded=False`` for a controller without a training seed (random).

    With ``stalls_as_failures`` a stalled run (:func:`stalled`) fails at the start of
    its last 2,000 steps, as in :func:`qlwr.analysis.samples.sample_of`.
    """
    from qlwr.control.evaluate import STUCK_WINDOW_STEPS

    seeds = {}
    n_cens = n_all = 0
    for s, r in enumerate(runs):
        t = np.asarray(r["steps"], dtype=np.float64).copy()
        event = ~np.asarray(r["censored"], dtype=bool)
        if stalls_as_failures:
            stall = stalled(r)
            t[stall] = np.maximum(t[stall] - STUCK_WINDOW_STEPS, 0.0)
            event = event | stall
        seeds[s if seeded else NO_SEED] = (np.arange(len(t)), t, event)
        n_cens += int((~event).sum())
        n_all += len(t)
    return Sample(label, seeds, n_cens / n_all if n_all else math.nan)


def seed_mean(
    a: str,
    b: str,
    measure: str,
    values: Sequence[float],
    minus: Sequence[float] | None = None,
    n_boot: int = N_BOOT,
) -> Comparison:
    """The mean over training seeds of a per-seed statistic (minus another
    condition's mean over its own seeds), with a bootstrap over the seeds.

    The interval is the estimate +- t(k - 1) x the bootstrap standard error (with the
    factor k / (k - 1)), k the fewer seeds of the two, as for every comparison in
    :mod:`qlwr.analysis.compare`; fewer than :data:`~qlwr.analysis.rules.MIN_SEEDS`
    seeds, or a statistic missing for some seed, is not judged.
    """
    x = np.asarray(values, dtype=np.float64)
    y = None if minus is None else np.asarray(minus, dtype=np.float64)
    gen = np.random.default_rng(BOOT_SEED)
    missing = not len(x) or not np.isfinite(x).all()
    if y is not None:
        missing = missing or not len(y) or not np.isfinite(y).all()
    k = len(x) if y is None else min(len(x), len(y))
    if missing:
        why = too_few_seeds(k) or "a seed has no value (e.g. no collision to rank)"
        return from_boot(a, b, measure, math.nan, np.zeros(0), k, why)
    est = float(x.mean() - (0.0 if y is None else y.mean()))
    boot = x[gen.integers(0, len(x), (n_boot, len(x)))].mean(axis=1)
    if y is not None:
        boot = boot - y[gen.integers(0, len(y), (n_boot, len(y)))].mean(axis=1)
    return from_boot(a, b, measure, est, boot, k, too_few_seeds(k))


def member_record(c: Comparison, level: float, claim: str = "") -> dict[str, Any]:
    """One member of a verdict's family as plain data."""
    lo, hi = c.interval(level) if math.isfinite(c.estimate) else (math.nan, math.nan)

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    out = {
        "claim": claim,
        "a": c.a,
        "b": c.b,
        "measure": c.measure,
        "estimate": num(c.estimate),
        "low": num(lo),
        "high": num(hi),
        "level": level,
        "p_value": num(c.p_value),
        "seeds": int(c.seeds),
        "reason": c.reason,
    }
    if math.isfinite(c.rmst_a):
        out.update(
            rmst_a=num(c.rmst_a),
            rmst_b=num(c.rmst_b),
            censored_a=num(c.censored_a),
            censored_b=num(c.censored_b),
        )
    if math.isfinite(c.hazard_ratio):
        out.update(hazard_ratio=c.hazard_ratio, hr_low=c.hr_low, hr_high=c.hr_high)
    return out


def verdict_record(
    members: Sequence[Comparison],
    claims: Sequence[str],
    direction: int = 1,
    null: float | Sequence[float] = 0.0,
    against: float | Sequence[float] | None = None,
) -> dict[str, Any]:
    """The verdict on a family (:func:`~qlwr.analysis.verdicts.judge`) with its members."""
    v = judge(members, direction, null=null, against=against)
    return {
        "verdict": v.verdict,
        "reason": v.reason,
        "members": [
            member_record(c, lv, t) for c, lv, t in zip(members, v.levels, claims, strict=True)
        ],
    }


def rmst_of(s: Sample, tau: float) -> dict[str, Any]:
    """A condition's own restricted mean with its seed-clustered interval."""
    (est,), (boot,) = bootstrap_rmst([[s]], tau, rng=BOOT_SEED)
    c = from_boot(s.label, "", "steps", est[0], boot[:, 0], s.n_seeds, runs=s.n_runs)
    lo, hi = c.interval()
    return {
        "label": s.label,
        "rmst": float(est[0]),
        "low": float(max(lo, 0.0)),
        "high": float(min(hi, tau)),
        "censored": s.censored_fraction,
        "seeds": s.n_seeds,
        "runs": s.n_runs,
    }
