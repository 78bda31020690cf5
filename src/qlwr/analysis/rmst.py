"""The restricted mean survival time of one sample (a NumPy Kaplan-Meier area)."""

from __future__ import annotations

import math

import numpy as np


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
