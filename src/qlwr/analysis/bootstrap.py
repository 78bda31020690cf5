"""The clustered bootstrap of restricted means, and the t intervals and p-values on
its standard error.

A resample draws training seeds first, then start poses within each drawn seed.
Intervals and p-values take the bootstrap's standard error (with the factor
k / (k - 1) for k clusters) and Student's t with k - 1 degrees of freedom, since a
percentile interval over few seeds covers too little (in simulation, 5 seeds: 0.80
for a nominal 0.95, against 0.92 with t).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from qlwr.analysis.rmst import rmst
from qlwr.analysis.samples import NO_SEED, Sample

N_BOOT = 2000
"""Bootstrap resamples of a comparison."""
_BATCH_ELEMENTS = 1 << 22
"""Resampled run indices held at once (int64: 32 MB)."""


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


def bootstrap_se(boot: np.ndarray, clusters: int) -> float:
    """The bootstrap standard error with the small-sample factor ``k / (k - 1)``."""
    k = max(int(clusters), 2)
    return float(np.std(boot, ddof=1) * math.sqrt(k / (k - 1))) if len(boot) > 1 else math.nan


def t_p_value(estimate: float, se: float, clusters: int, null: float = 0.0) -> float:
    """Two-sided p-value of ``null`` from the t distribution with ``k - 1`` degrees of
    freedom on the bootstrap standard error."""
    from scipy.stats import t as student

    if not (math.isfinite(estimate) and math.isfinite(se)):
        return math.nan
    if se <= 0:
        return 1.0 if estimate == null else 0.0
    return float(2.0 * student.sf(abs(estimate - null) / se, max(int(clusters), 2) - 1))


def t_interval(estimate: float, se: float, clusters: int, level: float) -> tuple[float, float]:
    """``estimate +- t_(k-1) se``: the interval at ``level``."""
    from scipy.stats import t as student

    if not (math.isfinite(estimate) and math.isfinite(se)):
        return math.nan, math.nan
    half = float(student.ppf(0.5 + level / 2.0, max(int(clusters), 2) - 1)) * se
    return estimate - half, estimate + half
