"""The product-limit estimate and Greenwood bands written out in NumPy: the twin that
``qlwr.experiments.stats.kaplan_meier`` (scipy.stats.ecdf) is compared against."""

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
