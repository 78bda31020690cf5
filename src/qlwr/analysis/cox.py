"""The hazard ratio of two conditions from a Cox model clustered on the training seed."""

from __future__ import annotations

import math
import warnings

import numpy as np

from qlwr.analysis.samples import Sample

COX_MAX_LOG_HR = 10.0
"""A fitted |log hazard ratio| beyond this is separation (the ratio runs off to 0 or
infinity): no ratio is reported."""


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
