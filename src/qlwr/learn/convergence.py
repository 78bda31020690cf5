"""Predicted vs. observed convergence of the Q-table (thesis 2.5 and 5.1).

:func:`kearns_singh_transitions` is the bound of Eq. 2-23 on the number of
transitions needed to come within ``epsilon`` of the true Q-values with well-mixed
transitions; :func:`levelling_off_step` finds where an observed convergence curve
(the absolute sum of the Q-table, Figure 4-3) levels off; :func:`plot_convergence`
draws the two side by side.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np


def kearns_singh_transitions(
    n_states: int, epsilon: float = 0.01, log: Callable[[float], float] = np.log
) -> float:
    """Transitions to come within ``epsilon`` of the true Q-values (Eq. 2-23).

    ``(N log(1/e) / e**2) * (log N + log log(1/e))`` with ``N = n_states``.

    The thesis does not say which logarithm it used. With ``log=np.log10`` and
    ``N = 128`` this gives about 6.2 million, close to its "about 6 million steps"
    (5.1); the natural logarithm gives about 38 million for the same ``N``. For the
    512 states of the default quantiser: 30.8 million (log10) or 183 million (ln).

    Parameters
    ----------
    n_states
        Number of discrete states ``N``.
    epsilon
        Distance to the true Q-values, ``e`` (0.01 in the thesis).
    log
        The logarithm to use (``np.log``, ``np.log10``, ``np.log2`` ...).

    Examples
    --------
    >>> round(kearns_singh_transitions(128, log=np.log10) / 1e6, 2)
    6.17
    """
    n = int(n_states)
    if n < 2:
        raise ValueError(f"n_states: expected >= 2, got {n_states}")
    if not 0.0 < epsilon < 1.0 / math.e:
        raise ValueError(f"epsilon: expected a number in (0, 1/e), got {epsilon}")
    inv = 1.0 / epsilon
    return float(n * log(inv) / epsilon**2 * (log(n) + log(log(inv))))


def _curve(history) -> tuple[np.ndarray, np.ndarray]:
    """``(step, abs_q_sum)`` from a History, a ``(n, >=2)`` array or a CSV path."""
    if isinstance(history, (str, os.PathLike)):
        from qlwr.learn.run_folder import History

        history = History.from_csv(history)
    if hasattr(history, "abs_q_sum"):
        return np.asarray(history.step, dtype=np.float64), np.asarray(history.abs_q_sum)
    arr = np.asarray(history, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise ValueError(f"history: expected rows of step, abs_q_sum; got shape {arr.shape}")
    return arr[:, 0], arr[:, 1]


def _moving_average(y: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average; the window shrinks near the ends."""
    if width <= 1:
        return y.astype(np.float64)
    c = np.concatenate([[0.0], np.cumsum(y, dtype=np.float64)])
    i = np.arange(y.size)
    lo = np.maximum(i - width // 2, 0)
    hi = np.minimum(i + width - width // 2, y.size)
    return (c[hi] - c[lo]) / (hi - lo)


def levelling_off_step(
    history, rel_tol: float = 0.05, tail: float = 0.1, smooth: float = 0.01
) -> int | None:
    """The step after which the convergence curve stays level.

    Rule: smooth ``abs_q_sum`` with a centred moving average over a fraction
    ``smooth`` of the rows (the chattering of 4.2 is much faster than convergence,
    5.1); take the final level ``F`` as the mean of the raw curve over the last
    ``tail`` fraction of the rows; the curve has levelled off at the first recorded
    step from which the smoothed curve stays within ``rel_tol * |F|`` of ``F`` until
    the end. The answer is only meaningful if the run went on well past it.

    Parameters
    ----------
    history
        A :class:`~qlwr.learn.trainer.History`, an array of rows ``step, abs_q_sum``
        or the path of a ``history.csv``.
    rel_tol
        Half-width of the band around the final level, relative to it.
    tail
        Fraction of the last rows whose mean is the final level.
    smooth
        Width of the moving average as a fraction of the rows.

    Returns
    -------
    int or None
        The step, or ``None`` for a curve with fewer than 10 rows or a flat zero one.
    """
    step, y = _curve(history)
    n = y.size
    if n < 10:
        return None
    final = float(np.mean(y[-max(1, round(tail * n)) :]))
    if final == 0.0:
        return None
    ys = _moving_average(y, max(1, round(smooth * n)))
    outside = np.flatnonzero(np.abs(ys - final) > rel_tol * abs(final))
    if outside.size == 0:
        return int(step[0])
    last = int(outside[-1])
    return int(step[min(last + 1, n - 1)])


def plot_convergence(
    history,
    n_states: int,
    path: os.PathLike[str] | str | None = None,
    epsilon: float = 0.01,
    title: str | None = None,
):
    """Figure 4-3 with the Kearns-Singh estimate: the Q-table sum against steps.

    Draws the absolute Q-value sum (top) and the collisions per window (bottom, if the
    history has them) against millions of steps, a dashed line at the Kearns-Singh
    estimate (Eq. 2-23, log10, as the thesis' 6 million) and a dotted one where the
    curve levels off (:func:`levelling_off_step`).

    Parameters
    ----------
    history
        A :class:`~qlwr.learn.trainer.History`, rows ``step, abs_q_sum[, collisions]``
        or a ``history.csv`` path.
    n_states
        Number of states for the estimate.
    path
        Where to save the figure (PNG, SVG, PDF by extension); ``None`` only returns it.
    epsilon
        ``e`` of Eq. 2-23.
    title
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    step, y = _curve(history)
    coll = None
    if hasattr(history, "collisions"):
        coll = np.asarray(history.collisions)
    elif not isinstance(history, (str, os.PathLike)):
        arr = np.asarray(history)
        if arr.ndim == 2 and arr.shape[1] >= 3:
            coll = arr[:, 2]
    ks = kearns_singh_transitions(n_states, epsilon, log=np.log10)
    level = levelling_off_step(history) if y.size else None

    fig = Figure(figsize=(8, 6 if coll is not None else 4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2 if coll is not None else 1, 1, sharex=True, squeeze=False)[:, 0]
    ax = axes[0]
    ax.plot(step / 1e6, y, lw=0.8, color="C0", label="sum of |Q| over all states")
    ax.axvline(
        ks / 1e6,
        color="C3",
        ls="--",
        label=f"Kearns-Singh (Eq. 2-23, log10, N={n_states}): {ks / 1e6:.1f} M",
    )
    if level is not None:
        ax.axvline(
            level / 1e6, color="C2", ls=":", lw=1.5, label=f"levels off: {level / 1e6:.1f} M"
        )
    ax.set_ylabel("absolute Q-value sum")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    if coll is not None:
        window = int(np.median(np.diff(step))) if step.size > 1 else 0
        axes[1].plot(step / 1e6, coll, lw=0.4, color="C1", alpha=0.4)
        width = max(1, round(0.01 * coll.size))
        axes[1].plot(
            step / 1e6,
            _moving_average(coll, width),
            lw=1.2,
            color="C1",
            label=f"moving average over {width} windows",
        )
        axes[1].set_ylabel(f"collisions per {window:,} steps")
        axes[1].set_ylim(bottom=0)
        axes[1].legend(loc="upper right", fontsize=8)
        axes[1].grid(alpha=0.3)
    axes[-1].set_xlabel("steps (millions)")
    fig.suptitle(title or "Q-table convergence")
    if path is not None:
        fig.savefig(Path(path), dpi=120)
    return fig
