"""Further Lloyd iterations of the vector quantisation (thesis 5.2).

The thesis performed one step of Lloyd's algorithm: its regions were the
quantisation cells and it moved each cell's sample point to the mean of the inputs
observed in it. The trainer does that step exactly, over every observation of the
run (``ir_sum / visits``, :meth:`~qlwr.learn.qlearning.QLearner.centroids`).

Further iterations alternate between (1) assigning every observation to its nearest
sample point, which redraws the regions as the Voronoi cells of the points, and
(2) moving every point to the mean of the observations now assigned to it. They need
the observations themselves, not just per-cell sums, so the trainer keeps a uniform
reservoir sample of ``(IR readings, state)`` when ``sample_cap > 0``
(``samples.npz``); the iterations run on that sample.

The bump switches are discrete, so by default an observation is only assigned to
points of the same bump code (the thesis' separate treatment of bumped and unbumped
states, 5.5). The Q-values stay those learned for the original cells: as the thesis
notes, re-deriving them for the moved regions would mean learning again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qlwr.learn.checkpoint import save_npz
from qlwr.learn.quantize import Quantizer

LLOYD_FILE = "lloyd.npz"

_CHUNK = 4096  # samples per block of the distance computation


@dataclass
class LloydResult:
    """The outcome of :func:`lloyd_iterations`."""

    centroids: np.ndarray
    """``(n_states, n_ir)`` sample points after the iterations (NaN for states that
    had no point to start with)."""
    counts: np.ndarray
    """``(n_states,)`` samples assigned to each point in the last iteration."""
    assignment: np.ndarray
    """``(n_samples,)`` the state whose point each sample was assigned to last."""
    distortion: np.ndarray
    """``(n_iter + 1,)`` mean squared distance from the samples to their nearest
    point after ``k`` iterations: ``distortion[0]`` measures the starting centroids."""


def _nearest(x: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest point (lowest on ties) and squared distance, per row of x."""
    idx = np.empty(x.shape[0], dtype=np.int64)
    d2 = np.empty(x.shape[0])
    for lo in range(0, x.shape[0], _CHUNK):
        block = x[lo : lo + _CHUNK]
        d = ((block[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
        k = np.argmin(d, axis=1)
        idx[lo : lo + _CHUNK] = k
        d2[lo : lo + _CHUNK] = d[np.arange(k.size), k]
    return idx, d2


def lloyd_iterations(
    samples: np.ndarray,
    sample_states: np.ndarray,
    centroids: np.ndarray,
    quantizer: Quantizer,
    n_iter: int = 1,
    same_bump: bool = True,
) -> LloydResult:
    """Run ``n_iter`` further Lloyd iterations from ``centroids`` over ``samples``.

    Parameters
    ----------
    samples
        ``(n, n_ir)`` observed IR readings (the reservoir sample).
    sample_states
        ``(n,)`` the state each sample was observed in (gives its bump code).
    centroids
        ``(n_states, n_ir)`` starting points, NaN for states without one (never
        visited); those states stay without a point.
    quantizer
        The run's quantiser (for the bump codes).
    n_iter
        Number of iterations (>= 0).
    same_bump
        Assign samples only to points of the same bump code.

    Returns
    -------
    LloydResult
        A point that loses all its samples keeps its previous position.
    """
    x = np.asarray(samples, dtype=np.float64)
    st = np.asarray(sample_states, dtype=np.int64)
    c = np.array(centroids, dtype=np.float64)
    n_states = quantizer.n_states
    if x.ndim != 2 or x.shape[1] != quantizer.n_ir or st.shape != (x.shape[0],):
        raise ValueError(
            f"samples, sample_states: expected shapes (n, {quantizer.n_ir}) and (n,), got "
            f"{x.shape} and {st.shape}"
        )
    if c.shape != (n_states, quantizer.n_ir):
        raise ValueError(f"centroids: expected shape ({n_states}, {quantizer.n_ir}), got {c.shape}")
    if st.size and (st.min() < 0 or st.max() >= n_states):
        raise ValueError(f"sample_states: expected states in 0..{n_states - 1}")
    if n_iter < 0:
        raise ValueError(f"n_iter: expected >= 0, got {n_iter}")
    has_point = np.isfinite(c).all(axis=1)
    codes = quantizer.bump_codes()
    groups = np.unique(codes) if same_bump else np.array([-1])
    assignment = np.full(x.shape[0], -1, dtype=np.int64)
    distortion = []
    counts = np.zeros(n_states, dtype=np.int64)
    for it in range(n_iter + 1):
        total = 0.0
        for g in groups:
            cand = np.flatnonzero(has_point & ((codes == g) if g >= 0 else True))
            rows = np.flatnonzero(codes[st] == g) if g >= 0 else np.arange(x.shape[0])
            if rows.size == 0:
                continue
            if cand.size == 0:
                raise ValueError(
                    f"samples with bump code {g} exist but no state of that code has a centroid"
                )
            k, d2 = _nearest(x[rows], c[cand])
            assignment[rows] = cand[k]
            total += float(d2.sum())
        distortion.append(total / max(1, x.shape[0]))
        counts = np.bincount(assignment[assignment >= 0], minlength=n_states)
        if it == n_iter:
            break
        sums = np.zeros_like(c)
        np.add.at(sums, assignment[assignment >= 0], x[assignment >= 0])
        moved = counts > 0
        c[moved] = sums[moved] / counts[moved, None]
    return LloydResult(c, counts, assignment, np.array(distortion))


def write_lloyd(run_dir: os.PathLike[str] | str, n_iter: int) -> Path:
    """Run ``n_iter`` further iterations on a finished run's sample; write ``lloyd.npz``.

    ``lloyd.npz`` holds ``centroids``, ``counts``, ``distortion`` and ``n_iter``.

    Raises
    ------
    ValueError
        If the run kept no reservoir sample (train with ``sample_cap > 0``).
    """
    from qlwr.learn.run_folder import load_run

    run = load_run(run_dir)
    if run.samples is None or run.samples[0].shape[0] == 0:
        raise ValueError(
            f"{run_dir}: the run kept no observation sample; train with --sample-cap N "
            "(sample_cap > 0) to allow further Lloyd iterations"
        )
    res = lloyd_iterations(run.samples[0], run.samples[1], run.centroids, run.quantizer, n_iter)
    path = Path(run_dir) / LLOYD_FILE
    save_npz(
        path,
        {
            "centroids": res.centroids,
            "counts": res.counts,
            "distortion": res.distortion,
            "n_iter": np.int64(n_iter),
        },
        kind="lloyd",
    )
    return path
