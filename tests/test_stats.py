"""Tests for qlwr.analysis.stats against brute-force twins and textbook values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from qlwr.analysis.stats import (
    bootstrap_ci,
    bootstrap_ci_flat,
    kaplan_meier,
    km_median,
    logrank_test,
    pair_runs,
    paired_test,
    restricted_mean,
    summarize,
)

# The 6-MP arm of the Freireich et al. (1963) leukaemia remission trial, the textbook
# Kaplan-Meier example (Kleinbaum & Klein, "Survival Analysis", ch. 2; R's survival
# package, data ``gehan``). Weeks in remission; 1 = censored.
MP6_T = np.array([6, 6, 6, 6, 7, 9, 10, 10, 11, 13, 16, 17, 19, 20, 22, 23, 25, 32, 32, 34, 35])
MP6_C = np.array([0, 0, 0, 1, 0, 1, 0, 1, 1, 0, 0, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1], dtype=bool)
PLACEBO_T = np.array([1, 1, 2, 2, 3, 4, 4, 5, 5, 8, 8, 8, 8, 11, 11, 12, 12, 15, 17, 22, 23])


# --------------------------------------------------------------------------------------
# brute-force twins
# --------------------------------------------------------------------------------------


def km_brute(t: np.ndarray, c: np.ndarray) -> tuple[list[float], list[float], list[float]]:
    """Product-limit estimate and Greenwood variance, one event time at a time."""
    times, surv, var = [], [], []
    s, g = 1.0, 0.0
    for u in sorted({float(x) for x, cc in zip(t, c, strict=True) if not cc}):
        n = sum(1 for x in t if x >= u)
        d = sum(1 for x, cc in zip(t, c, strict=True) if x == u and not cc)
        s *= 1.0 - d / n
        g = g + d / (n * (n - d)) if n > d else math.inf
        times.append(u)
        surv.append(s)
        var.append(s * s * g if s > 0 else 0.0)
    return times, surv, var


def logrank_brute(ta, ca, tb, cb) -> float:
    """Log-rank chi-square (1 d.o.f.) by the hypergeometric sums over event times."""
    t = np.concatenate([ta, tb])
    c = np.concatenate([ca, cb])
    group_a = np.r_[np.ones(len(ta), bool), np.zeros(len(tb), bool)]
    o_minus_e, v = 0.0, 0.0
    for u in np.unique(t[~c]):
        at_risk = t >= u
        n, na = at_risk.sum(), (at_risk & group_a).sum()
        dead = (t == u) & ~c
        d, da = dead.sum(), (dead & group_a).sum()
        o_minus_e += da - d * na / n
        if n > 1:
            v += d * (na / n) * (1 - na / n) * (n - d) / (n - 1)
    return o_minus_e**2 / v


def _random_survival(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    t = rng.integers(0, 12, n).astype(float)  # small range: many ties
    return t, rng.random(n) < 0.35


# --------------------------------------------------------------------------------------
# Kaplan-Meier
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(12))
def test_km_matches_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t, c = _random_survival(rng, int(rng.integers(1, 60)))
    times, s, lo, hi = kaplan_meier(t, c, conf_type="plain")
    bt, bs, bv = km_brute(t, c)
    np.testing.assert_array_equal(times, bt)
    np.testing.assert_allclose(s, bs, rtol=1e-12, atol=1e-15)
    z = sps.norm.ppf(0.975)
    half = z * np.sqrt(np.nan_to_num(np.array(bv), posinf=0.0))
    np.testing.assert_allclose(lo, np.clip(np.array(bs) - half, 0, 1), atol=1e-12)
    np.testing.assert_allclose(hi, np.clip(np.array(bs) + half, 0, 1), atol=1e-12)


@pytest.mark.parametrize(
    ("t", "c"),
    [
        ([5.0, 5.0, 5.0], [True, True, True]),  # no collision at all
        ([1.0, 2.0, 3.0], [False, False, False]),  # no censoring, curve reaches 0
        ([4.0, 4.0, 4.0, 9.0], [False, True, False, True]),  # censored at an event time
        ([7.0], [False]),
        ([0.0, 0.0, 3.0], [False, False, True]),  # failure at step 0
    ],
)
def test_km_edge_cases_match_brute_force(t: list[float], c: list[bool]) -> None:
    t_, c_ = np.array(t), np.array(c)
    for conf_type in ("plain", "log-log"):
        times, s, lo, hi = kaplan_meier(t_, c_, conf_type=conf_type)
        bt, bs, _ = km_brute(t_, c_)
        np.testing.assert_array_equal(times, bt)
        np.testing.assert_allclose(s, bs)
        assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
        assert np.all((lo <= s + 1e-12) & (s <= hi + 1e-12))


def test_km_textbook_6mp() -> None:
    """Values printed by R ``survfit(Surv(time, status) ~ 1, conf.type = "log-log")``."""
    times, s, lo, hi = kaplan_meier(MP6_T, MP6_C)
    assert times.tolist() == [6, 7, 10, 13, 16, 22, 23]
    np.testing.assert_allclose(s, [0.857, 0.807, 0.753, 0.690, 0.627, 0.538, 0.448], atol=5e-4)
    np.testing.assert_allclose(lo, [0.620, 0.563, 0.503, 0.432, 0.368, 0.268, 0.188], atol=5e-4)
    np.testing.assert_allclose(hi, [0.952, 0.923, 0.889, 0.849, 0.805, 0.747, 0.680], atol=5e-4)
    # Greenwood standard errors (the plain band is S +- 1.96 se).
    _, _, plo, phi = kaplan_meier(MP6_T, MP6_C, conf_type="plain")
    se = (phi - plo) / (2 * sps.norm.ppf(0.975))
    np.testing.assert_allclose(
        se[1:], [0.0869, 0.0963, 0.1068, 0.1141, 0.1282, 0.1346], atol=5e-5
    )  # the first band is clipped at 1
    assert km_median(MP6_T, MP6_C) == 23.0


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("conf_type", ["plain", "log-log"])
def test_km_bands_contain_estimate(seed: int, conf_type: str) -> None:
    rng = np.random.default_rng(100 + seed)
    t = rng.exponential(500.0, 300).round()
    c = t > 800
    t[c] = 800  # a common step cap, as in the protocol
    _, s, lo, hi = kaplan_meier(t, c, conf_type=conf_type)
    assert np.all((0 <= lo) & (lo <= s) & (s <= hi) & (hi <= 1))
    _, _, lo90, hi90 = kaplan_meier(t, c, ci=0.9, conf_type=conf_type)
    assert np.all((lo <= lo90 + 1e-12) & (hi90 <= hi + 1e-12))


def test_km_input_errors() -> None:
    with pytest.raises(ValueError, match="shapes"):
        kaplan_meier([1, 2], [True])
    with pytest.raises(ValueError, match="non-negative"):
        kaplan_meier([1, -2], [False, False])
    with pytest.raises(ValueError, match="conf_type"):
        kaplan_meier([1], [False], conf_type="arcsine")


# --------------------------------------------------------------------------------------
# restricted mean, median, summary
# --------------------------------------------------------------------------------------


def test_restricted_mean() -> None:
    rng = np.random.default_rng(3)
    t = rng.integers(1, 1000, 200).astype(float)
    none = np.zeros(len(t), bool)
    assert restricted_mean(t, none, 1000) == pytest.approx(t.mean())
    assert restricted_mean(t, none, 400) == pytest.approx(np.minimum(t, 400).mean())
    # With a common cap the censored runs sit at the cap: RMST at the cap = plain mean.
    capped = np.minimum(t, 600)
    assert restricted_mean(capped, t >= 600, 600) == pytest.approx(capped.mean())
    # 6-MP by hand: 6*1 + 1*18/21 + 3*S(7) + 3*S(10) + 3*S(13) + 6*S(16) + 1*S(22) + 12*S(23)
    _, s, _, _ = kaplan_meier(MP6_T, MP6_C)
    by_hand = 6 + s[0] + 3 * s[1] + 3 * s[2] + 3 * s[3] + 6 * s[4] + s[5] + 12 * s[6]
    assert restricted_mean(MP6_T, MP6_C, 35) == pytest.approx(by_hand)
    assert restricted_mean(MP6_T, MP6_C, 35) == pytest.approx(23.287, abs=1e-3)
    assert restricted_mean(MP6_T, MP6_C, 3.0) == 3.0
    with pytest.raises(ValueError, match="tau"):
        restricted_mean(t, none, 0)


def test_summarize() -> None:
    out = summarize(MP6_T, MP6_C)
    assert out["n"] == 21 and out["n_censored"] == 12
    assert out["censored_fraction"] == pytest.approx(12 / 21)
    assert out["median"] == 23.0 and out["median_reached"] == 1.0
    assert out["mean"] == pytest.approx(MP6_T.mean())
    assert out["restricted_mean"] == pytest.approx(23.287, abs=1e-3)
    mostly_censored = summarize([5, 100, 100, 100], [False, True, True, True])
    assert mostly_censored["median"] == math.inf and mostly_censored["median_reached"] == 0.0
    plain = summarize([1, 2, 3, 10], [False] * 4)
    assert plain["median"] == 2.5 and plain["restricted_mean"] == pytest.approx(4.0)


# --------------------------------------------------------------------------------------
# bootstrap
# --------------------------------------------------------------------------------------


def _hierarchical_sample(rng, mu, k, n, sd_seed, sd_run):
    seed_means = mu + sd_seed * rng.standard_normal(k)
    return [m + sd_run * rng.standard_normal(n) for m in seed_means]


def test_hierarchical_bootstrap_coverage() -> None:
    rng = np.random.default_rng(2026)
    mu, trials = 10.0, 200
    hier = flat = 0
    for _ in range(trials):
        groups = _hierarchical_sample(rng, mu, k=10, n=20, sd_seed=1.0, sd_run=2.0)
        _, lo, hi = bootstrap_ci(groups, n_boot=300, rng=rng)
        hier += lo <= mu <= hi
        _, lo, hi = bootstrap_ci_flat(np.concatenate(groups), n_boot=300, rng=rng)
        flat += lo <= mu <= hi
    # Nominal 95 %; a percentile bootstrap over 10 seeds runs a little narrow.
    assert 0.85 <= hier / trials <= 0.99
    # Ignoring that runs of one seed share a Q-table gives far too narrow intervals.
    assert flat / trials < 0.75


def test_flat_bootstrap_coverage_iid() -> None:
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(200):
        x = rng.exponential(3.0, 60)
        _, lo, hi = bootstrap_ci_flat(x, n_boot=300, rng=rng)
        hits += lo <= 3.0 <= hi
    assert 0.87 <= hits / 200 <= 0.99


def test_bootstrap_details() -> None:
    groups = [np.arange(5.0), np.arange(5.0, 8.0)]
    est, lo, hi = bootstrap_ci(groups, stat=np.median, n_boot=200, rng=1)
    assert est == 3.5 and lo <= est <= hi
    assert bootstrap_ci(groups, rng=5) == bootstrap_ci(groups, rng=5)  # seeded
    # A single seed with identical runs has no spread.
    assert bootstrap_ci([np.full(4, 2.0)], rng=0) == (2.0, 2.0, 2.0)
    # Rows are resampled whole: a censoring-aware statistic.
    rng = np.random.default_rng(0)
    t = np.minimum(rng.exponential(50, (3, 40)), 80)
    seeds = [np.column_stack([ti, ti >= 80]) for ti in t]
    est, lo, hi = bootstrap_ci(
        seeds,
        stat=lambda a: restricted_mean(a[:, 0], a[:, 1].astype(bool), 80),
        rng=0,
        n_boot=200,
    )
    assert est == pytest.approx(t.mean()) and lo < est < hi
    with pytest.raises(ValueError, match="at least one"):
        bootstrap_ci([np.array([])])
    with pytest.raises(ValueError, match="ci"):
        bootstrap_ci_flat([1.0, 2.0], ci=95)


@pytest.mark.parametrize("seed", range(6))
def test_flat_bootstrap_equals_the_loop_twin(seed: int) -> None:
    """scipy.stats.bootstrap draws the same resamples as the plain loop (one
    ``integers(0, n, (n_boot, n))`` from the same generator, in the same order), so the
    estimate and the generator's state afterwards are identical. The endpoints are not
    always bit-identical: scipy.stats.quantile and numpy.quantile interpolate between
    the same two order statistics with different rounding, a few units in the last
    place apart."""
    from reference import stats as ref

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 300))
    values = rng.exponential(400.0, n)
    if seed % 2:
        values = np.round(values)  # ties, like step counts
    stat = (np.mean, np.median, lambda a: float(np.quantile(a, 0.25)))[seed % 3]
    n_boot, ci = int(rng.integers(50, 1500)), (0.5, 0.9, 0.95)[seed % 3]
    mine, twin = np.random.default_rng(seed), np.random.default_rng(seed)
    got = bootstrap_ci_flat(values, stat=stat, n_boot=n_boot, ci=ci, rng=mine)
    want = ref.bootstrap_ci_flat(values, stat=stat, n_boot=n_boot, ci=ci, rng=twin)
    assert got[0] == want[0]
    np.testing.assert_allclose(got[1:], want[1:], rtol=1e-13, atol=0.0)
    assert mine.integers(0, 2**62) == twin.integers(0, 2**62)  # the same draws consumed


def test_flat_bootstrap_resamples_rows_whole() -> None:
    from reference import stats as ref

    rng = np.random.default_rng(4)
    t = np.minimum(rng.exponential(50, 41), 80)
    runs = np.column_stack([t, t >= 80])

    def rmst(a: np.ndarray) -> float:
        return restricted_mean(a[:, 0], a[:, 1].astype(bool), 80)

    got = bootstrap_ci_flat(runs, stat=rmst, n_boot=300, rng=1)
    want = ref.bootstrap_ci_flat(runs, stat=rmst, n_boot=300, rng=1)
    assert got[0] == want[0] == pytest.approx(t.mean())
    np.testing.assert_allclose(got[1:], want[1:], rtol=1e-13, atol=0.0)
    assert bootstrap_ci_flat([5.0], rng=0) == (5.0, 5.0, 5.0)  # one sample: no spread


# --------------------------------------------------------------------------------------
# paired and log-rank tests
# --------------------------------------------------------------------------------------


def test_paired_test_detects_shift_and_not_null() -> None:
    rng = np.random.default_rng(11)
    pose_difficulty = rng.exponential(2000.0, 300)  # shared by the pair: same start pose
    b = pose_difficulty * rng.lognormal(0, 0.3, 300)
    a = pose_difficulty * rng.lognormal(0.15, 0.3, 300)  # about 16 % longer runs
    res = paired_test(a, b)
    assert res["n"] == 300 and res["n_nonzero"] == 300
    assert res["p_value"] < 1e-4 and res["sign_p_value"] < 1e-3
    assert res["median_difference"] > 0 and res["n_positive"] > res["n_negative"]
    # Unpaired, the same shift drowns in the start-pose variation.
    assert sps.mannwhitneyu(a, b).pvalue > 0.01
    rejections = 0
    for _ in range(100):
        a0 = pose_difficulty * rng.lognormal(0, 0.3, 300)
        b0 = pose_difficulty * rng.lognormal(0, 0.3, 300)
        rejections += paired_test(a0, b0)["p_value"] < 0.05
    assert 1 <= rejections <= 12  # about 5 of 100 at the 5 % level


def test_paired_test_ties_and_errors() -> None:
    cap = 100_000
    a = np.array([cap, cap, 50, 70, cap])
    b = np.array([cap, cap, 40, 90, 10])
    res = paired_test(a, b)
    assert res["n"] == 5 and res["n_nonzero"] == 3
    assert (res["n_positive"], res["n_negative"]) == (2, 1)
    same = paired_test(a, a)
    assert same["p_value"] == 1.0 and same["sign_p_value"] == 1.0 and same["n_nonzero"] == 0
    with pytest.raises(ValueError, match="paired"):
        paired_test([1, 2], [1, 2, 3])


def test_pair_runs() -> None:
    dt = [("run_index", np.int64), ("start_seed", np.int64), ("steps", np.int64)]
    a = np.array([(0, 10, 5), (1, 11, 6), (2, 12, 7)], dtype=dt)
    b = np.array([(2, 12, 70), (0, 10, 50)], dtype=dt)
    sa, sb = pair_runs(a, b)
    assert sa.tolist() == [5, 7] and sb.tolist() == [50, 70]
    bad = b.copy()
    bad["start_seed"][0] = 99
    with pytest.raises(ValueError, match="start_seed differs"):
        pair_runs(a, bad)


def test_logrank_textbook_6mp_vs_placebo() -> None:
    res = logrank_test(MP6_T, MP6_C, PLACEBO_T, np.zeros(len(PLACEBO_T), bool))
    assert res["statistic"] ** 2 == pytest.approx(16.79, abs=0.01)  # the textbook chi-square
    assert res["p_value"] == pytest.approx(4.17e-5, rel=0.01)
    assert res["statistic"] < 0  # 6-MP: fewer relapses than expected, longer remission
    assert (res["n_a"], res["n_b"]) == (21, 21)


@pytest.mark.parametrize("seed", range(5))
def test_logrank_matches_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    ta, ca = _random_survival(rng, 40)
    tb, cb = _random_survival(rng, 30)
    tb = tb + rng.integers(0, 3, len(tb))
    res = logrank_test(ta, ca, tb, cb)
    assert res["statistic"] ** 2 == pytest.approx(logrank_brute(ta, ca, tb, cb), rel=1e-9)
    assert res["p_value"] == pytest.approx(sps.chi2.sf(res["statistic"] ** 2, 1), rel=1e-9)


@pytest.mark.parametrize("conf_type", ["log-log", "plain"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kaplan_meier_equals_the_numpy_twin(seed, conf_type):
    from reference import stats as ref

    rng = np.random.default_rng(seed)
    t = rng.integers(1, 60, 300).astype(float)
    c = rng.random(300) < 0.35
    c[t == t.max()] = False  # the curve reaches 0 in one case, not in the others
    if seed == 2:
        c[:] = rng.random(300) < 0.9
    got = kaplan_meier(t, c, conf_type=conf_type)
    want = ref.kaplan_meier(t, c, conf_type=conf_type)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)
    all_censored = kaplan_meier(t, np.ones_like(c))
    assert all(len(a) == 0 for a in all_censored)
