"""Conditions compared with the training seed as the unit of replication.

The runs of one Q-table are not independent samples of a learning method: they share
the table. Every comparison here therefore resamples training seeds first, then start
poses within each drawn seed (a *clustered* bootstrap), and tests the seed-level
variation, never the run-level one.

The measure is *time until task failure* (thesis 4.4): steps, or metres, to the first
collision, right-censored at the step cap. The estimand is the restricted mean
survival time (RMST: the area under the Kaplan-Meier curve up to ``tau``), which
handles censoring instead of averaging it away:

- :func:`rmst`, the restricted mean of one sample (its scipy-based reference twin is
  :func:`qlwr.analysis.stats.restricted_mean`);
- :func:`sample_of`, a condition's runs per seed as a :class:`Sample`, with stalls
  optionally scored as failures;
- :func:`bootstrap_rmst`, the clustered bootstrap of several samples' RMSTs at once;
  intervals and p-values take its standard error (with the factor k / (k - 1) for k
  clusters) and Student's t with k - 1 degrees of freedom, since a percentile interval
  over few seeds covers too little (in simulation, 5 seeds: 0.80 for a nominal 0.95,
  against 0.92 with t);
- :func:`compare`, two conditions: the RMST difference with its interval and p-value,
  and a Cox hazard ratio clustered on the seed (lifelines' ``CoxPHFitter``);
- :func:`judge`, the verdict on a claim from a family of comparisons, Holm-corrected,
  with its reason: ``reproduced``, ``contradicted``, ``not shown`` or ``not judged``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

ALPHA = 0.05
"""Familywise error rate of a claim's family."""
MIN_SEEDS = 3
"""Fewer training seeds than this in a condition: not judged."""
CEILING_CENSORED = 0.25
"""The better condition censored at the cap in more of its runs than this: not judged
(the difference is the cap's as much as the controllers')."""
N_BOOT = 2000
"""Bootstrap resamples of a comparison."""
COX_MAX_LOG_HR = 10.0
"""A fitted |log hazard ratio| beyond this is separation (the ratio runs off to 0 or
infinity): no ratio is reported."""
_BATCH_ELEMENTS = 1 << 22
"""Resampled run indices held at once (int64: 32 MB)."""

REPRODUCED = "reproduced"
CONTRADICTED = "contradicted"
NOT_SHOWN = "not shown"
NOT_JUDGED = "not judged"
VERDICTS = (REPRODUCED, CONTRADICTED, NOT_SHOWN, NOT_JUDGED)
"""Every verdict a claim can get."""

NO_SEED = -1
"""Seed key of a condition without a training seed (random, always forward)."""

STALL_EXTENT_M = 0.17
"""A censored run stalled if its last 2,000 steps stayed within this (the TJ Pro's
diameter, 2 x 8.5 cm): it turned in place or shuttled instead of avoiding walls."""


# --------------------------------------------------------------------------- RMST
def rmst(time: np.ndarray, event: np.ndarray, tau: float) -> float:
    """Restricted mean survival time: the area under the Kaplan-Meier curve on [0, tau].

    A NumPy product-limit estimate (a run censored at ``t`` is at risk at ``t``); its
    reference twin is :func:`qlwr.analysis.stats.restricted_mean`.

    Parameters
    ----------
    time
        Time of each run: to its failure, or to its censoring.
    event
        True where the failure was observed.
    tau
        Restriction time (positive).

    Returns
    -------
    float
        The estimate of E[min(T, tau)]; NaN without runs.

    Examples
    --------
    >>> rmst(np.array([3.0, 5.0, 5.0, 8.0]), np.array([True, True, False, True]), 10.0)
    5.75
    """
    t = np.asarray(time, dtype=np.float64)
    e = np.asarray(event, dtype=bool)
    if t.size == 0:
        return math.nan
    if not (e & (t < tau)).any():
        return float(tau)
    if not (~e & (t < tau)).any():
        # No censoring before tau: the plain mean of the truncated times.
        return float(np.minimum(t, tau).mean())
    ts = np.sort(t)
    u, d = np.unique(t[e & (t < tau)], return_counts=True)
    at_risk = t.size - np.searchsorted(ts, u, side="left")
    surv = np.cumprod(1.0 - d / at_risk)
    edges = np.concatenate([[0.0], u, [float(tau)]])
    heights = np.concatenate([[1.0], surv])
    return float(np.sum(heights * np.diff(edges)))


# --------------------------------------------------------------------------- samples
@dataclass(frozen=True)
class Sample:
    """A condition's runs per training seed, as survival data.

    ``seeds[s] = (run_index, time, event)``, each ordered by run index; a condition
    without a training seed has the single key :data:`NO_SEED`.
    """

    label: str
    seeds: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]
    censored_fraction: float

    @property
    def n_seeds(self) -> int:
        """Training seeds (0 for a condition without one)."""
        return sum(1 for s in self.seeds if s != NO_SEED)

    @property
    def n_runs(self) -> int:
        """Runs over all seeds."""
        return sum(len(v[0]) for v in self.seeds.values())


def sample_of(
    group: Any,
    measure: str = "steps",
    stalls_as_failures: bool = False,
    stall_window: int | None = None,
) -> Sample:
    """The runs of a :class:`~qlwr.experiments.results.ConditionGroup` as a :class:`Sample`.

    Parameters
    ----------
    group
        The condition over its seeds.
    measure
        ``"steps"`` or ``"metres"`` to the first collision.
    stalls_as_failures
        Score a stalled run (censored, its last ``stall_window`` steps within the
        stall extent) as a failure: in steps at ``steps - stall_window``, the start of
        the window in which it was found stuck (the runs record only that window, so
        this is the latest step at which its stall can have begun); in metres at what
        it travelled. A stalled run then no longer counts as censored.
    stall_window
        Steps of the stall window (default: the first-collision runs' own,
        :data:`qlwr.control.evaluate.STUCK_WINDOW_STEPS`).

    Returns
    -------
    Sample
    """
    if measure not in ("steps", "metres"):
        raise ValueError(f"measure: expected 'steps' or 'metres', got {measure!r}")
    from qlwr.control.evaluate import STUCK_WINDOW_STEPS, stalled_runs

    window = STUCK_WINDOW_STEPS if stall_window is None else int(stall_window)
    seeds = {}
    n_cens = n_all = 0
    for s in sorted(group.seeds):
        r = group.seeds[s]
        t = np.asarray(getattr(r, measure), dtype=np.float64).copy()
        event = ~np.asarray(r.censored, dtype=bool)
        if stalls_as_failures:
            stalled = stalled_runs(r.censored, r.tail_extent_m, STALL_EXTENT_M)
            if measure == "steps":
                t[stalled] = np.maximum(t[stalled] - window, 0.0)
            event = event | stalled
        n_cens += int((~event).sum())
        n_all += len(t)
        seeds[int(s)] = (np.asarray(r.run_index, dtype=np.int64), t, event)
    return Sample(group.label, seeds, n_cens / n_all if n_all else math.nan)


# --------------------------------------------------------------------------- bootstrap
@dataclass
class _Block:
    """Samples that share training seeds and start poses: resampled together."""

    times: list[np.ndarray]  # per seed: (n_samples, n_runs) aligned by run index
    events: list[np.ndarray]


def _block(samples: Sequence[Sample]) -> _Block | str:
    """Align samples by seed and run index; a string is the reason they cannot be."""
    seeded = [set(s.seeds) - {NO_SEED} for s in samples if s.n_seeds]
    if any(not s.seeds for s in samples):
        return "a condition has no runs"
    if any(NO_SEED in s.seeds and s.n_seeds for s in samples):
        return "a condition mixes runs with and without a training seed"
    seeds = sorted(set.intersection(*seeded)) if seeded else [NO_SEED]
    if not seeds:
        return "the conditions share no training seed"
    times, events = [], []
    for seed in seeds:
        rows = [s.seeds[seed] if s.n_seeds else s.seeds[NO_SEED] for s in samples]
        common = rows[0][0]
        for r in rows[1:]:
            common = np.intersect1d(common, r[0])
        if not len(common):
            return f"seed {seed}: the conditions share no start pose"
        t = np.empty((len(rows), len(common)))
        e = np.empty((len(rows), len(common)), dtype=bool)
        for i, (idx, ti, ei) in enumerate(rows):
            pos = np.searchsorted(idx, common)
            t[i], e[i] = ti[pos], ei[pos]
        times.append(t)
        events.append(e)
    return _Block(times, events)


def _rmst_rows(t: np.ndarray, e: np.ndarray, tau: float) -> np.ndarray:
    return np.array([rmst(t[i], e[i], tau) for i in range(len(t))])


def bootstrap_rmst(
    blocks: Sequence[Sequence[Sample]],
    tau: float,
    n_boot: int = N_BOOT,
    rng: np.random.Generator | int | None = None,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Clustered bootstrap of restricted means.

    Each block is a list of samples that share training seeds and start poses (e.g.
    the table and LWR over the same tables in one arena): a resample draws the
    block's seeds with replacement, then, within each drawn seed, its start poses
    with replacement, the same poses for every sample of the block. Blocks are
    resampled independently of each other (different tables, e.g. different cells).

    Parameters
    ----------
    blocks
        Lists of samples; runs are paired by run index within a block.
    tau
        Restriction time.
    n_boot
        Resamples.
    rng
        Generator or seed.

    Returns
    -------
    estimates, boots : list of numpy.ndarray
        Per block, the samples' RMSTs (shape ``(n_samples,)``) and their resampled
        values (``(n_boot, n_samples)``).

    Raises
    ------
    ValueError
        With the reason, when a block's samples cannot be aligned.
    """
    gen = np.random.default_rng(rng)
    estimates, boots = [], []
    for samples in blocks:
        b = _block(samples)
        if isinstance(b, str):
            raise ValueError(b)
        t = np.concatenate(b.times, axis=1)
        e = np.concatenate(b.events, axis=1)
        estimates.append(_rmst_rows(t, e, tau))
        sizes = np.array([x.shape[1] for x in b.times])
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        # No censoring before tau in any run: every resample's RMST is a plain mean.
        plain = not (~e & (t < tau)).any()
        capped = np.minimum(t, tau)
        out = np.empty((n_boot, len(samples)))
        per_batch = max(1, _BATCH_ELEMENTS // max(1, int(sizes.sum())))
        for first in range(0, n_boot, per_batch):
            n = min(per_batch, n_boot - first)
            picked = gen.integers(0, len(sizes), (n, len(sizes)))
            n_pick = sizes[picked].ravel()
            local = np.floor(gen.random(n_pick.sum()) * np.repeat(n_pick, n_pick))
            idx = np.repeat(offsets[picked].ravel(), n_pick) + local.astype(np.int64)
            lengths = sizes[picked].sum(axis=1)
            starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
            if plain:
                sums = np.add.reduceat(capped[:, idx], starts, axis=1)
                out[first : first + n] = (sums / lengths).T
            else:
                for j, (lo, m) in enumerate(zip(starts, lengths, strict=True)):
                    sel = idx[lo : lo + m]
                    out[first + j] = _rmst_rows(t[:, sel], e[:, sel], tau)
        boots.append(out)
    return estimates, boots


def _se(boot: np.ndarray, clusters: int) -> float:
    """The bootstrap standard error with the small-sample factor ``k / (k - 1)``."""
    k = max(int(clusters), 2)
    return float(np.std(boot, ddof=1) * math.sqrt(k / (k - 1))) if len(boot) > 1 else math.nan


def _p_value(estimate: float, se: float, clusters: int, null: float = 0.0) -> float:
    """Two-sided p-value of ``null`` from the t distribution with ``k - 1`` degrees of
    freedom on the bootstrap standard error."""
    from scipy.stats import t as student

    if not (math.isfinite(estimate) and math.isfinite(se)):
        return math.nan
    if se <= 0:
        return 1.0 if estimate == null else 0.0
    return float(2.0 * student.sf(abs(estimate - null) / se, max(int(clusters), 2) - 1))


def _interval(estimate: float, se: float, clusters: int, level: float) -> tuple[float, float]:
    """``estimate +- t_(k-1) se``: the interval at ``level``."""
    from scipy.stats import t as student

    if not (math.isfinite(estimate) and math.isfinite(se)):
        return math.nan, math.nan
    half = float(student.ppf(0.5 + level / 2.0, max(int(clusters), 2) - 1)) * se
    return estimate - half, estimate + half


# --------------------------------------------------------------------------- Cox
def cox_hazard_ratio(a: Sample, b: Sample) -> tuple[float, float, float, float]:
    """Hazard ratio of ``a`` against ``b`` from a Cox model clustered on the seed.

    lifelines' ``CoxPHFitter`` with the condition as the one covariate (Efron ties)
    and a robust (sandwich) covariance over the training seeds (``cluster_col``). A
    ratio below 1: ``a`` collides at a lower rate.

    Returns
    -------
    tuple of float
        ``(hazard_ratio, low, high, p_value)`` (95% Wald interval); NaNs when the
        model cannot be fitted (no failure, a single cluster, or a fit that does not
        converge, e.g. every run of one condition outlasting every run of the other).
    """
    import pandas as pd
    from lifelines import CoxPHFitter
    from lifelines.exceptions import ConvergenceError, ConvergenceWarning

    rows = []
    for flag, s in ((1.0, a), (0.0, b)):
        for seed, (_, t, e) in s.seeds.items():
            rows.append((np.full(len(t), flag), t, e, np.full(len(t), seed)))
    x, t, e, g = (np.concatenate(c) for c in zip(*rows, strict=True))
    nan = (math.nan,) * 4
    if not e.any() or len(np.unique(g)) < 2 or len(np.unique(x)) < 2:
        return nan
    frame = pd.DataFrame({"time": t, "event": e.astype(np.int64), "x": x, "seed": g})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            fit = CoxPHFitter().fit(frame, "time", "event", cluster_col="seed")
        except (ConvergenceError, np.linalg.LinAlgError, ValueError, ZeroDivisionError):
            return nan
    if any(issubclass(w.category, ConvergenceWarning) for w in caught):
        return nan
    coef, se = float(fit.params_["x"]), float(fit.standard_errors_["x"])
    if not (math.isfinite(coef) and math.isfinite(se)) or abs(coef) > COX_MAX_LOG_HR:
        return nan
    p = float(fit.summary.loc["x", "p"])
    return math.exp(coef), math.exp(coef - 1.96 * se), math.exp(coef + 1.96 * se), p


# --------------------------------------------------------------------------- comparison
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
        return _se(self.boot, self.clusters)

    def interval(self, level: float = 1.0 - ALPHA) -> tuple[float, float]:
        """The interval of the estimate at ``level``: ``estimate +- t_(k-1) se``."""
        return _interval(self.estimate, self.se, self.clusters, level)

    def p(self, null: float = 0.0) -> float:
        """Two-sided p-value of an estimate equal to ``null`` (t with k - 1 df)."""
        return _p_value(self.estimate, self.se, self.clusters, null)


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


def _fmt(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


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
    se = _se(diff, clusters)
    d = float(est[0] - est[1])
    lo, hi = _interval(d, se, clusters, 1.0 - ALPHA)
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
        _p_value(d, se, clusters),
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


# --------------------------------------------------------------------------- verdicts
@dataclass(frozen=True)
class Verdict:
    """A claim's verdict with the reason a reader needs."""

    verdict: str
    reason: str
    levels: tuple[float, ...] = ()
    """Per member, the confidence level of its Holm-corrected interval."""


def holm_levels(p_values: Sequence[float], alpha: float = ALPHA) -> tuple[list[float], list[bool]]:
    """Holm's step-down procedure (``statsmodels.stats.multitest.multipletests``).

    Returns
    -------
    levels, rejected : list
        Per member, the level ``1 - alpha / (m - rank + 1)`` of its interval (rank by
        ascending p-value), and whether Holm rejects it.
    """
    from statsmodels.stats.multitest import multipletests

    p = np.asarray(p_values, dtype=np.float64)
    m = len(p)
    if m == 0:
        return [], []
    rejected = multipletests(p, alpha=alpha, method="holm")[0]
    rank = np.empty(m, dtype=np.int64)
    rank[np.argsort(p, kind="stable")] = np.arange(m)
    levels = [1.0 - alpha / (m - int(r)) for r in rank]
    return levels, [bool(x) for x in rejected]


def judge(
    members: Sequence[Comparison],
    direction: int = 1,
    null: float | Sequence[float] = 0.0,
    alpha: float = ALPHA,
    against: float | Sequence[float] | None = None,
) -> Verdict:
    """The verdict on a claim that every member of a family shows an effect.

    Parameters
    ----------
    members
        The family's comparisons (e.g. one per arena).
    direction
        +1: the claim is that ``a - b`` exceeds ``null``; -1: that it is below it.
    null
        The boundary of the claim (0 for "better"; minus a margin for "no worse"),
        one for all or one per member.
    alpha
        Familywise error rate (Holm across the members).
    against
        The boundary beyond which a member contradicts the claim (default 0; for a
        claim of "no worse" with a margin, the margin: only a member shown worse than
        that contradicts it).

    Returns
    -------
    Verdict
        ``reproduced`` when Holm rejects every member's null with its estimate on the
        claim's side; ``contradicted`` when some member's Holm interval lies wholly on
        the other side of ``against``; ``not judged`` (with the members' reasons) when some
        member cannot be judged and none contradicts; otherwise ``not shown``.
    """
    if direction not in (1, -1):
        raise ValueError(f"direction: expected +1 or -1, got {direction!r}")
    if not members:
        return Verdict(NOT_JUDGED, "nothing measured bears on it")

    def per_member(v: float | Sequence[float]) -> list[float]:
        return [float(v)] * len(members) if np.ndim(v) == 0 else [float(x) for x in v]

    nulls = per_member(null)
    bounds = per_member(0.0 if against is None else against)
    judged = [i for i, c in enumerate(members) if c.reason is None]
    levels = [1.0 - alpha] * len(members)
    rejected = [False] * len(members)
    if judged:
        lv, rj = holm_levels([members[i].p(nulls[i]) for i in judged], alpha)
        for i, level, r in zip(judged, lv, rj, strict=True):
            levels[i], rejected[i] = level, r
    against = [
        i for i in judged if direction * _side(members[i].interval(levels[i]), bounds[i]) < 0
    ]
    if against:
        names = ", ".join(_describe(members[i], levels[i]) for i in against)
        return Verdict(CONTRADICTED, f"the other way: {names}", tuple(levels))
    unjudged = [i for i in range(len(members)) if members[i].reason is not None]
    if unjudged:
        why = "; ".join(dict.fromkeys(str(members[i].reason) for i in unjudged))
        return Verdict(NOT_JUDGED, why, tuple(levels))
    support = [rejected[i] and direction * (members[i].estimate - nulls[i]) > 0 for i in judged]
    if all(support):
        return Verdict(
            REPRODUCED, "every interval excludes no effect, Holm-corrected", tuple(levels)
        )
    weak = ", ".join(
        _describe(members[i], levels[i]) for i, ok in zip(judged, support, strict=True) if not ok
    )
    return Verdict(NOT_SHOWN, f"interval includes no effect: {weak}", tuple(levels))


def _side(interval: tuple[float, float], at: float) -> int:
    """+1 if the interval lies wholly above ``at``, -1 wholly below, else 0."""
    lo, hi = interval
    if lo > at:
        return 1
    if hi < at:
        return -1
    return 0


def level_text(level: float) -> str:
    """A confidence level as a percentage: ``95%``, ``98.3%``."""
    return f"{level:.1%}".replace(".0%", "%")


def _describe(c: Comparison, level: float) -> str:
    lo, hi = c.interval(level)
    return f"{c.a} - {c.b} {_fmt(c.estimate)} ({level_text(level)} CI {_fmt(lo)} to {_fmt(hi)})"


def comparison_text(
    c: Comparison, unit: str = "", level: float = 1.0 - ALPHA, reason: bool = True
) -> str:
    """One cell of a report table: the difference with its interval, seeds and HR, and
    (with ``reason``) why it cannot be judged."""
    if c.reason is not None and not math.isfinite(c.estimate):
        return f"not judged: {c.reason}"
    lo, hi = c.interval(level)
    text = (
        f"{_signed(c.estimate)}{unit} ({level_text(level)} CI {_signed(lo)} to {_signed(hi)}), "
        f"{c.seeds} seeds"
    )
    if math.isfinite(c.hazard_ratio):
        text += f", HR {c.hazard_ratio:.2f} ({c.hr_low:.2f}-{c.hr_high:.2f})"
    if reason and c.reason is not None:
        text += f"; not judged: {c.reason}"
    return text


def _signed(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:+,.0f}" if abs(x) >= 100 else f"{x:+.3g}"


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
    se = _se(boot, clusters)
    lo, hi = _interval(float(estimate), se, clusters, 1.0 - ALPHA)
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
        _p_value(float(estimate), se, clusters),
        seeds,
        runs,
        nan,
        nan,
        reason=reason,
        boot=boot,
        clusters=clusters,
    )


def too_few_seeds(k: int) -> str | None:
    """Why ``k`` training seeds cannot be judged (None if they can)."""
    if k < MIN_SEEDS:
        return f"{k} training seed{'s' if k != 1 else ''} (at least {MIN_SEEDS} needed)"
    return None


def seeds_reason(*samples: Sample) -> str | None:
    """Why samples with too few training seeds cannot be judged (None if they can).

    A condition without a training seed (random, always forward) has none to count.
    """
    seeded = [s.n_seeds for s in samples if s.n_seeds]
    return too_few_seeds(min(seeded)) if seeded else None


def ceiling_reason(best: Sample) -> str | None:
    """The ceiling rule: ``best`` censored at the cap above :data:`CEILING_CENSORED`."""
    if best.censored_fraction > CEILING_CENSORED:
        return (
            f"ceiling at the cap: {best.censored_fraction:.0%} of {best.label}'s runs reach "
            f"it (at most {CEILING_CENSORED:.0%} to judge)"
        )
    return None
