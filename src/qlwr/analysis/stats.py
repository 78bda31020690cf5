"""Statistics for "time until task failure" results (thesis 4.4, 5.5).

A run counts the steps from a random start pose to the first collision and stops at
a step cap (100,000 by default): a run that reaches the cap is *right-censored*, its
true time to failure is only known to be at least the cap. Means of raw step counts
are then biased low, so the report uses survival methods:

- :func:`kaplan_meier` (product-limit estimate of P(no collision within t steps)),
  with Greenwood confidence bands;
- :func:`restricted_mean`, the area under the Kaplan-Meier curve up to ``tau``: the
  mean of ``min(T, tau)``, a fair mean under censoring (with a common cap and
  ``tau`` = cap it equals the plain mean of the capped step counts);
- :func:`logrank_test` for two conditions, :func:`paired_test` when the runs of two
  conditions share their start poses (same ``run_index``);
- :func:`bootstrap_ci`, a hierarchical bootstrap over training seeds and runs, since
  runs of one Q-table are not independent samples of the method (scipy has none);
  :func:`bootstrap_ci_flat`, ``scipy.stats.bootstrap``'s percentile interval over
  independent runs, for a single seed.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

Stat = Callable[[np.ndarray], float]
RngLike = np.random.Generator | int | None

# Resampled indices held at once by bootstrap_ci_flat (int64: 32 MB).
_BOOTSTRAP_BATCH_ELEMENTS = 1 << 22


# --------------------------------------------------------------------------------------
# bootstrap
# --------------------------------------------------------------------------------------


def _percentile_interval(boot: np.ndarray, ci: float) -> tuple[float, float]:
    alpha = 1.0 - ci
    low, high = np.quantile(boot, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(low), float(high)


def _check_ci(ci: float, n_boot: int) -> None:
    if not 0.0 < ci < 1.0:
        raise ValueError(f"ci: expected a level in (0, 1), got {ci}")
    if n_boot < 1:
        raise ValueError(f"n_boot: expected a positive count, got {n_boot}")


def bootstrap_ci_flat(
    values: np.ndarray | Sequence[float],
    stat: Stat = np.mean,
    n_boot: int = 2000,
    ci: float = 0.95,
    rng: RngLike = None,
) -> tuple[float, float, float]:
    """Percentile bootstrap confidence interval of ``stat`` over independent samples.

    ``scipy.stats.bootstrap`` with ``method="percentile"`` draws the resamples and
    takes the interval. It resamples the sample indices, so that rows of a 2-D
    ``values`` are resampled whole and ``stat`` sees them as it would the data.

    Parameters
    ----------
    values
        The samples: a 1-D array, or a 2-D array whose rows are resampled whole (e.g.
        columns ``steps, censored`` with ``stat=lambda a: restricted_mean(a[:, 0],
        a[:, 1], tau)``).
    stat
        Statistic of one (resampled) array.
    n_boot
        Number of bootstrap resamples.
    ci
        Confidence level.
    rng
        Generator or seed.

    Returns
    -------
    tuple of float
        ``(estimate, low, high)``: ``stat(values)`` and the percentile interval.

    Examples
    --------
    >>> est, low, high = bootstrap_ci_flat(np.arange(100.0), rng=0)
    >>> low < est == 49.5 < high
    True
    """
    _check_ci(ci, n_boot)
    values = np.asarray(values)
    n = len(values)
    if n == 0:
        raise ValueError("values: need at least one sample")
    estimate = float(stat(values))
    if n == 1:
        # Every resample is the sample itself (and scipy wants two observations).
        return estimate, estimate, estimate

    def resampled_stat(index: np.ndarray, axis: int = -1) -> np.ndarray:
        # One row of ``index`` per resample (scipy passes a batch of them).
        return np.array([stat(values[i]) for i in index.reshape(-1, n)], dtype=np.float64)

    with warnings.catch_warnings():
        # A NaN statistic gives a NaN interval; scipy's warning about it speaks of BCa.
        warnings.simplefilter("ignore", sps.DegenerateDataWarning)
        res = sps.bootstrap(
            (np.arange(n),),
            resampled_stat,
            n_resamples=n_boot,
            batch=max(1, _BOOTSTRAP_BATCH_ELEMENTS // n),
            vectorized=True,
            confidence_level=ci,
            method="percentile",
            rng=np.random.default_rng(rng),
        )
    low, high = res.confidence_interval
    return estimate, float(low), float(high)


def bootstrap_ci(
    values_by_seed: Sequence[np.ndarray],
    stat: Stat = np.mean,
    n_boot: int = 2000,
    ci: float = 0.95,
    rng: RngLike = None,
) -> tuple[float, float, float]:
    """Hierarchical bootstrap confidence interval over training seeds, then runs.

    Each resample draws as many training seeds as given, with replacement, then
    for each drawn seed as many of its runs as it has, with replacement, and applies
    ``stat`` to the pooled runs. This keeps the between-seed variation (a different
    Q-learning run gives a different Q-table) in the interval, which a flat bootstrap
    over all runs would hide.

    Parameters
    ----------
    values_by_seed
        One array of run values per training seed (1-D, or 2-D with one row per run
        as in :func:`bootstrap_ci_flat`).
    stat
        Statistic of the pooled (resampled) runs.
    n_boot
        Number of bootstrap resamples.
    ci
        Confidence level.
    rng
        Generator or seed.

    Returns
    -------
    tuple of float
        ``(estimate, low, high)``: ``stat`` of all runs pooled and the percentile
        interval.

    Examples
    --------
    >>> seeds = [np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0]), np.array([6.0])]
    >>> est, low, high = bootstrap_ci(seeds, rng=0)
    >>> est, low <= est <= high
    (3.5, True)
    """
    _check_ci(ci, n_boot)
    groups = [np.asarray(v) for v in values_by_seed]
    if not groups or any(len(g) == 0 for g in groups):
        raise ValueError("values_by_seed: need at least one seed, each with at least one run")
    if len({g.shape[1:] for g in groups}) != 1:
        raise ValueError("values_by_seed: every seed's array must have the same row shape")
    flat = np.concatenate(groups)
    sizes = np.array([len(g) for g in groups])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    k = len(groups)
    gen = np.random.default_rng(rng)
    boot = np.empty(n_boot)
    for b in range(n_boot):
        picked = gen.integers(0, k, k)
        n_pick = sizes[picked]
        # Runs within each picked seed: uniform local index, shifted to the seed's block.
        local = np.floor(gen.random(n_pick.sum()) * np.repeat(n_pick, n_pick)).astype(np.int64)
        boot[b] = stat(flat[np.repeat(offsets[picked], n_pick) + local])
    return (float(stat(flat)), *_percentile_interval(boot, ci))


# --------------------------------------------------------------------------------------
# survival
# --------------------------------------------------------------------------------------


def _survival_input(steps: Any, censored: Any) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(steps, dtype=np.float64)
    c = np.asarray(censored, dtype=bool)
    if t.ndim != 1 or c.shape != t.shape:
        raise ValueError(
            f"steps and censored: expected 1-D arrays of one length, got shapes "
            f"{t.shape} and {c.shape}"
        )
    if np.isnan(t).any() or (t < 0).any():
        raise ValueError("steps: expected non-negative numbers without NaN")
    return t, c


def kaplan_meier(
    steps: np.ndarray | Sequence[float],
    censored: np.ndarray | Sequence[bool],
    ci: float = 0.95,
    conf_type: str = "log-log",
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kaplan-Meier (product-limit) survival curve with Greenwood confidence bands
    (``scipy.stats.ecdf`` on ``scipy.stats.CensoredData``).

    ``S(t) = prod over event times t_i <= t of (1 - d_i / n_i)`` where ``d_i`` runs
    fail (collide) at ``t_i`` and ``n_i`` runs are still going just before it (a run
    censored at ``t_i`` counts as at risk at ``t_i``). Greenwood's variance is
    ``Var S(t) = S(t)**2 * sum d_i / (n_i (n_i - d_i))``.

    Parameters
    ----------
    steps
        Steps of each run (to the collision, or to the cap when censored).
    censored
        True where the run was censored (no collision observed).
    ci
        Confidence level of the pointwise bands.
    conf_type
        ``"log-log"`` (default; the interval for ``log(-log S)``, transformed back, as
        R's ``survfit(conf.type="log-log")``: always inside [0, 1] and better covering
        in the tails) or ``"plain"`` (``S +- z sqrt(Var S)``, clipped to [0, 1]).

    Returns
    -------
    times, survival, lower, upper : numpy.ndarray
        The distinct collision times and the curve just after each: ``survival[i]``
        is S(t) for ``times[i] <= t < times[i + 1]``; S(t) = 1 before ``times[0]``.
        Where S reaches 0 both bands are 0. Empty arrays when no run collided.

    Examples
    --------
    >>> t, s, lo, hi = kaplan_meier([3, 5, 5, 8], [False, False, True, False])
    >>> t.tolist(), s.round(3).tolist()
    ([3.0, 5.0, 8.0], [0.75, 0.5, 0.0])
    """
    if not 0.0 < ci < 1.0:
        raise ValueError(f"ci: expected a level in (0, 1), got {ci}")
    if conf_type not in ("log-log", "plain"):
        raise ValueError(f"conf_type: expected 'log-log' or 'plain', got {conf_type!r}")
    t, c = _survival_input(steps, censored)
    if c.all():
        empty = np.zeros(0)
        return empty, empty.copy(), empty.copy(), empty.copy()
    res = sps.ecdf(sps.CensoredData(uncensored=t[~c], right=t[c])).sf
    # scipy lists censoring times as well; the curve only steps at collisions.
    steps_at = np.isin(res.quantiles, t[~c])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # bands are NaN where S = 0
        band = res.confidence_interval(ci, method="linear" if conf_type == "plain" else "log-log")
    times = res.quantiles[steps_at].astype(np.float64)
    survival = res.probabilities[steps_at].astype(np.float64)
    lower = band.low.probabilities[steps_at].astype(np.float64)
    upper = band.high.probabilities[steps_at].astype(np.float64)
    dead = survival <= 0.0
    lower[dead] = upper[dead] = 0.0
    return times, survival, lower, upper


def km_median(steps: np.ndarray | Sequence[float], censored: np.ndarray | Sequence[bool]) -> float:
    """Kaplan-Meier median: the first time at which S(t) <= 0.5.

    Returns ``inf`` when the curve never drops to one half (more than half of the
    runs outlasted every collision, e.g. censored at the cap).
    """
    times, survival, _, _ = kaplan_meier(steps, censored)
    below = np.flatnonzero(survival <= 0.5 + 1e-12)
    return float(times[below[0]]) if below.size else math.inf


def restricted_mean(
    steps: np.ndarray | Sequence[float],
    censored: np.ndarray | Sequence[bool],
    tau: float,
) -> float:
    """Restricted mean time to failure: the area under the Kaplan-Meier curve on [0, tau].

    The estimate of E[min(T, tau)]. Without censoring it equals
    ``mean(minimum(steps, tau))``.

    Parameters
    ----------
    steps, censored
        As in :func:`kaplan_meier`.
    tau
        Horizon, e.g. the step cap; must be positive.

    Returns
    -------
    float
        The restricted mean, in steps.
    """
    if not tau > 0:
        raise ValueError(f"tau: expected a positive horizon, got {tau}")
    times, survival, _, _ = kaplan_meier(steps, censored)
    keep = times < tau
    edges = np.concatenate([[0.0], times[keep], [float(tau)]])
    heights = np.concatenate([[1.0], survival[keep]])
    return float(np.sum(heights * np.diff(edges)))


def summarize(
    steps: np.ndarray | Sequence[float], censored: np.ndarray | Sequence[bool]
) -> dict[str, float]:
    """Summary of one condition's runs for the report.

    Returns
    -------
    dict
        ``n``; ``n_censored`` and ``censored_fraction``; ``mean`` (of the step
        counts as observed: a lower bound under censoring, equal to the restricted
        mean at the cap when every censored run stopped at a common cap);
        ``restricted_mean`` (up to the longest run); ``median`` (the Kaplan-Meier
        median when any run is censored, ``inf`` if not reached, else the sample
        median); ``median_reached`` (1.0 or 0.0).
    """
    t, c = _survival_input(steps, censored)
    n = len(t)
    if n == 0:
        raise ValueError("steps: need at least one run")
    median = km_median(t, c) if c.any() else float(np.median(t))
    tau = float(t.max())
    return {
        "n": n,
        "n_censored": int(c.sum()),
        "censored_fraction": float(c.mean()),
        "mean": float(t.mean()),
        "restricted_mean": restricted_mean(t, c, tau) if tau > 0 else 0.0,
        "median": median,
        "median_reached": float(math.isfinite(median)),
    }


# --------------------------------------------------------------------------------------
# tests between conditions
# --------------------------------------------------------------------------------------


def paired_test(
    a_steps: np.ndarray | Sequence[float], b_steps: np.ndarray | Sequence[float]
) -> dict[str, float]:
    """Compare two conditions whose runs are paired by start pose.

    ``a_steps[i]`` and ``b_steps[i]`` must come from the same start pose (the same
    ``run_index`` and ``start_seed``, see :func:`pair_runs`). With a common step
    cap a censored run has the cap as its value: the sign of a difference is then
    always right and its size a lower bound, so the tests below test the capped
    times. Pairs with zero difference (e.g. both censored) carry no information and
    are dropped, as in Wilcoxon's original procedure.

    Returns
    -------
    dict
        ``n`` (pairs), ``n_nonzero``, ``median_difference`` (median of a - b),
        ``statistic`` and ``p_value`` of the two-sided Wilcoxon signed-rank test
        (``scipy.stats.wilcoxon``), ``n_positive``, ``n_negative`` and
        ``sign_p_value`` of the two-sided sign test (exact binomial).
    """
    a = np.asarray(a_steps, dtype=np.float64)
    b = np.asarray(b_steps, dtype=np.float64)
    if a.ndim != 1 or a.shape != b.shape:
        raise ValueError(
            f"a_steps and b_steps: expected paired 1-D arrays of one length, got shapes "
            f"{a.shape} and {b.shape}"
        )
    if len(a) == 0:
        raise ValueError("a_steps: need at least one pair")
    diff = a - b
    n_pos = int((diff > 0).sum())
    n_neg = int((diff < 0).sum())
    nonzero = n_pos + n_neg
    if nonzero:
        w = sps.wilcoxon(diff[diff != 0])
        statistic, p_value = float(w.statistic), float(w.pvalue)
        sign_p = float(sps.binomtest(n_pos, nonzero, 0.5).pvalue)
    else:
        statistic, p_value, sign_p = math.nan, 1.0, 1.0
    return {
        "n": len(a),
        "n_nonzero": nonzero,
        "median_difference": float(np.median(diff)),
        "statistic": statistic,
        "p_value": p_value,
        "n_positive": n_pos,
        "n_negative": n_neg,
        "sign_p_value": sign_p,
    }


def pair_runs(runs_a: np.ndarray, runs_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Align two conditions' runs (arrays from ``ResultsStore.runs``) by ``run_index``.

    Returns
    -------
    a_steps, b_steps : numpy.ndarray
        Steps of the runs present in both, in ``run_index`` order.

    Raises
    ------
    ValueError
        If a shared ``run_index`` has different ``start_seed`` values: those runs did
        not start from the same pose and cannot be paired.
    """
    common, ia, ib = np.intersect1d(runs_a["run_index"], runs_b["run_index"], return_indices=True)
    mismatch = runs_a["start_seed"][ia] != runs_b["start_seed"][ib]
    if mismatch.any():
        bad = common[mismatch][:5].tolist()
        raise ValueError(
            f"runs {bad}: start_seed differs between the conditions, so their start poses "
            "differ and the runs cannot be paired"
        )
    return runs_a["steps"][ia], runs_b["steps"][ib]


def logrank_test(
    steps_a: np.ndarray | Sequence[float],
    cens_a: np.ndarray | Sequence[bool],
    steps_b: np.ndarray | Sequence[float],
    cens_b: np.ndarray | Sequence[bool],
) -> dict[str, float]:
    """Two-sided log-rank test of equal time-to-failure distributions.

    Uses ``scipy.stats.logrank``. Unpaired: for runs that share start poses
    :func:`paired_test` is more powerful.

    Returns
    -------
    dict
        ``statistic`` (the standardised log-rank statistic z; z < 0 means condition
        a had fewer collisions than expected under equal hazards, i.e. survives
        longer; ``z**2`` is the usual chi-square with 1 degree of freedom),
        ``p_value``, ``n_a``, ``n_b``.
    """
    ta, ca = _survival_input(steps_a, cens_a)
    tb, cb = _survival_input(steps_b, cens_b)
    if len(ta) == 0 or len(tb) == 0:
        raise ValueError("logrank_test: each condition needs at least one run")
    x = sps.CensoredData(uncensored=ta[~ca], right=ta[ca])
    y = sps.CensoredData(uncensored=tb[~cb], right=tb[cb])
    res = sps.logrank(x, y)
    return {
        "statistic": float(res.statistic),
        "p_value": float(res.pvalue),
        "n_a": len(ta),
        "n_b": len(tb),
    }
