"""The product-limit estimate and Greenwood bands written out in NumPy: the twin that
``qlwr.analysis.stats.kaplan_meier`` (scipy.stats.ecdf) is compared against."""

from __future__ import annotations

import numpy as np
from scipy import stats as sps


def kaplan_meier(t, c, ci=0.95, conf_type="log-log"):
    t = np.asarray(t, dtype=np.float64)
    c = np.asarray(c, dtype=bool)
    times, d = np.unique(t[~c], return_counts=True)
    n = len(t) - np.searchsorted(np.sort(t), times, side="left")  # at risk just before
    survival = np.cumprod(1.0 - d / n)
    z = sps.norm.ppf(0.5 + ci / 2.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        greenwood = np.cumsum(d / (n * (n - d)))
        if conf_type == "plain":
            half = z * survival * np.sqrt(greenwood)
            lower = np.clip(survival - half, 0.0, 1.0)
            upper = np.clip(survival + half, 0.0, 1.0)
        else:
            se = np.sqrt(greenwood) / np.abs(np.log(survival))
            lower = survival ** np.exp(z * se)
            upper = survival ** np.exp(-z * se)
    dead = survival <= 0.0
    lower[dead] = upper[dead] = 0.0
    return times, survival, lower, upper


def bootstrap_ci_flat(values, stat=np.mean, n_boot=2000, ci=0.95, rng=None):
    """The percentile bootstrap as a plain loop: one resample of ``len(values)`` rows
    at a time, the interval from ``np.quantile``; the twin of
    ``qlwr.analysis.stats.bootstrap_ci_flat`` (scipy.stats.bootstrap)."""
    values = np.asarray(values)
    n = len(values)
    gen = np.random.default_rng(rng)
    boot = np.empty(n_boot)
    for b in range(n_boot):
        boot[b] = stat(values[gen.integers(0, n, n)])
    alpha = 1.0 - ci
    low, high = np.quantile(boot, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(stat(values)), float(low), float(high)
