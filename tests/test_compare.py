"""Comparisons with the training seed as the unit: the estimator, its twin, its verdicts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qlwr.analysis.compare import compare, gain_contrasts
from qlwr.analysis.cox import cox_hazard_ratio
from qlwr.analysis.rmst import rmst
from qlwr.analysis.samples import Sample, sample_of
from qlwr.analysis.stats import paired_test, restricted_mean
from qlwr.analysis.verdicts import (
    CONTRADICTED,
    NOT_JUDGED,
    NOT_SHOWN,
    REPRODUCED,
    holm_levels,
    judge,
)
from qlwr.experiments.results import ConditionGroup, SeedRuns


def test_rmst_matches_the_scipy_reference_twin():
    rng = np.random.default_rng(0)
    for _ in range(300):
        n = int(rng.integers(1, 60))
        t = rng.integers(1, 100, n).astype(float)
        event = rng.random(n) < 0.6
        tau = float(rng.integers(1, 120))
        assert rmst(t, event, tau) == pytest.approx(restricted_mean(t, ~event, tau), rel=1e-12)


def test_rmst_of_capped_runs_is_the_mean_at_the_cap():
    t = np.array([10.0, 20.0, 100.0, 100.0])
    assert rmst(t, t < 100, 100.0) == pytest.approx(57.5)
    assert rmst(t, np.zeros(4, bool), 100.0) == 100.0
    assert math.isnan(rmst(np.zeros(0), np.zeros(0, bool), 1.0))


def sample(label, per_seed, cap=100_000):
    """A Sample from per-seed step arrays (runs at the cap are censored)."""
    seeds = {}
    for s, x in enumerate(per_seed):
        x = np.minimum(np.asarray(x, dtype=np.float64), cap)
        seeds[s] = (np.arange(len(x)), x, x < cap)
    cens = np.concatenate([v[1] >= cap for v in seeds.values()])
    return Sample(label, seeds, float(cens.mean()))


# The measurement the verdict rule got wrong (docs/results/extended/): LWR ahead in 138
# paired runs, behind in 63, tied in 99, over 5 seeds whose mean differences are these.
WINS, LOSSES, TIES = [20, 25, 28, 33, 32], [20, 15, 12, 8, 8], [20, 20, 20, 19, 20]
SEED_DIFFS = [-1901, 1029, 1882, 7951, 5907]
LOSS_SIZE = [8000, 3000, 3000, 3000, 3000]


def extended_case():
    rng = np.random.default_rng(0)
    lwr, table = [], []
    for w, lo, ti, d, b in zip(WINS, LOSSES, TIES, SEED_DIFFS, LOSS_SIZE, strict=True):
        win = (60 * d + lo * b) / w
        diff = np.r_[np.full(w, win), np.full(lo, -b), np.zeros(ti)]
        tb = rng.integers(25_000, 35_000, 60).astype(float)
        table.append(tb)
        lwr.append(np.round(tb + diff))
    return sample("LWR", lwr), sample("table", table)


def test_pooled_runs_overstate_what_five_seeds_show():
    a, b = extended_case()
    pooled = paired_test(
        np.concatenate([v[1] for v in a.seeds.values()]),
        np.concatenate([v[1] for v in b.seeds.values()]),
    )
    assert (pooled["n_positive"], pooled["n_negative"]) == (138, 63)
    assert pooled["median_difference"] == 0 and pooled["p_value"] < 1e-6
    c = compare(a, b, 100_000, rng=0)
    # the seed-level t interval on the five seed means is about -1,900 to +7,900
    assert c.estimate == pytest.approx(np.mean(SEED_DIFFS), abs=1)
    assert -3000 < c.low < -1000 and 7000 < c.high < 9000
    assert 0.1 < c.p_value < 0.3
    v = judge([c])
    assert v.verdict == NOT_SHOWN and "includes no effect" in v.reason


def consistent(delta, seeds=10, base=20_000, spread=1500, cap=100_000, seed=0):
    rng = np.random.default_rng(seed)
    table, lwr = [], []
    for _ in range(seeds):
        t = rng.integers(base - 5000, base + 5000, 60).astype(float)
        table.append(t)
        lwr.append(t + delta + rng.normal(0, spread) + rng.normal(0, 2000, 60))
    return sample("LWR", lwr, cap), sample("table", table, cap)


@pytest.mark.parametrize(("delta", "verdict"), [(3000, REPRODUCED), (-3000, CONTRADICTED)])
def test_a_seed_level_effect_is_reproduced_or_contradicted(delta, verdict):
    c = compare(*consistent(delta), 100_000, rng=0)
    assert c.seeds == 10 and c.reason is None
    assert judge([c]).verdict == verdict
    # the thesis' direction reversed turns the verdict round
    other = CONTRADICTED if verdict == REPRODUCED else REPRODUCED
    assert judge([c], direction=-1).verdict == other


def test_a_ceiling_at_the_cap_is_not_judged():
    # most runs of the better controller reach the cap
    c = compare(*consistent(3000, base=30_000, cap=30_000), 30_000, rng=0)
    assert c.reason is not None and c.reason.startswith("ceiling at the cap")
    v = judge([c])
    assert v.verdict == NOT_JUDGED and "ceiling" in v.reason


def test_holm_levels_and_rejections():
    levels, rejected = holm_levels([0.01, 0.04])
    assert levels == [pytest.approx(0.975), pytest.approx(0.95)] and rejected == [True, True]
    _, rejected = holm_levels([0.03, 0.04])
    assert rejected == [False, False]


def test_a_family_is_reproduced_only_when_every_member_is():
    good = compare(*consistent(3000), 100_000, rng=0)
    weak = compare(*consistent(100, seed=1), 100_000, rng=0)
    assert judge([good, good]).verdict == REPRODUCED
    v = judge([good, weak])
    assert v.verdict == NOT_SHOWN and len(v.levels) == 2


@pytest.mark.parametrize(
    ("a", "b", "reason"),
    [
        (None, "t", "not measured"),
        ("empty", "t", "a condition has no runs"),
        ("one", "t", "1 training seed (at least 3 needed)"),
        ("shifted", "t", "share no start pose"),
    ],
)
def test_comparisons_that_cannot_be_made_say_why(a, b, reason):
    base_a, base_b = consistent(3000)
    made = {
        "t": base_b,
        "empty": Sample("empty", {}, math.nan),
        "one": Sample("one", {0: base_a.seeds[0]}, 0.0),
        "shifted": Sample(
            "shifted", {s: (i + 1000, t, e) for s, (i, t, e) in base_a.seeds.items()}, 0.0
        ),
    }
    c = compare(made.get(a), made[b], 100_000, rng=0)
    assert c.reason is not None and reason in c.reason
    assert judge([c]).verdict == NOT_JUDGED


def test_the_hazard_ratio_points_the_way_of_the_restricted_means():
    c = compare(*consistent(8000, seeds=5), 100_000, rng=0)
    assert c.estimate > 0 and c.hazard_ratio < 1 and c.hr_low < c.hazard_ratio < c.hr_high
    assert 0 <= c.hr_p <= 1


def test_a_separated_cox_fit_reports_no_ratio():
    a = sample("a", [np.arange(10_000, 10_060)] * 3)
    b = sample("b", [np.arange(1, 61)] * 3)
    assert all(math.isnan(x) for x in cox_hazard_ratio(a, b))


def test_stalls_scored_as_failures_at_the_start_of_their_window():
    steps = np.array([500, 20_000, 20_000])
    censored = np.array([False, True, True])
    tail = np.array([np.nan, 0.01, 3.0])  # run 1 stalled, run 2 kept moving
    g = ConditionGroup("table", "arena1", "arena1", None, None, None, {})
    g.seeds[0] = SeedRuns(np.arange(3), steps, censored, np.zeros((3, 2)), steps * 0.01, tail)
    kept = sample_of(g)
    scored = sample_of(g, stalls_as_failures=True, stall_window=2000)
    assert kept.seeds[0][1].tolist() == [500, 20_000, 20_000]
    assert kept.seeds[0][2].tolist() == [True, False, False]
    assert scored.seeds[0][1].tolist() == [500, 18_000, 20_000]
    assert scored.seeds[0][2].tolist() == [True, True, False]
    assert kept.censored_fraction == pytest.approx(2 / 3)
    assert scored.censored_fraction == pytest.approx(1 / 3)
    with pytest.raises(ValueError, match="measure"):
        sample_of(g, "seconds")


def test_the_bootstrap_resamples_seeds_not_only_runs():
    # many runs per seed, seeds that disagree: the interval is as wide as the seeds say
    a, b = consistent(2000, seeds=6, spread=6000)
    c = compare(a, b, 100_000, rng=0)
    per_seed = [a.seeds[s][1].mean() - b.seeds[s][1].mean() for s in range(6)]
    t_half = 2.571 * np.std(per_seed, ddof=1) / np.sqrt(6)
    assert (c.high - c.low) / 2 == pytest.approx(t_half, rel=0.35)


@pytest.mark.long
def test_the_t_interval_covers_better_than_the_percentile_one_on_five_seeds():
    rng = np.random.default_rng(1)
    hits_t = hits_p = 0
    trials = 300
    for r in range(trials):
        seeds_a, seeds_b = {}, {}
        for s in range(5):
            effect = rng.normal(0, 1000)
            tb = rng.uniform(1000, 9000, 60)
            ta = tb + effect + rng.normal(0, 500, 60)
            seeds_a[s] = (np.arange(60), ta, np.ones(60, bool))
            seeds_b[s] = (np.arange(60), tb, np.ones(60, bool))
        c = compare(
            Sample("a", seeds_a, 0.0),
            Sample("b", seeds_b, 0.0),
            20_000,
            rng=r,
            cox=False,
            n_boot=1000,
        )
        lo, hi = c.interval()
        hits_t += lo <= 0 <= hi
        q = np.quantile(c.boot, [0.025, 0.975])
        hits_p += q[0] <= 0 <= q[1]
    assert hits_t / trials > 0.88 > hits_p / trials


def test_gain_contrasts_weigh_independent_cells():
    cells = {
        "big": consistent(6000, seed=1),
        "small": consistent(1000, seed=2),
        "none": consistent(0, seed=3),
    }
    got = gain_contrasts(
        cells,
        {"big-small": {"big": 1.0, "small": -1.0}, "gone": {"big": 1.0, "absent": -1.0}},
        100_000,
        rng=0,
    )
    c, gone = got
    gains = {n: compare(a, b, 100_000, cox=False).estimate for n, (a, b) in cells.items()}
    assert c.estimate == pytest.approx(gains["big"] - gains["small"])
    assert c.reason is None and c.low > 0 and c.seeds == 10
    assert gone.reason is not None and "absent" in gone.reason
    # a contrast of equal gains is not shown
    (flat,) = gain_contrasts(cells, {"x": {"none": 1.0, "small": -1.0}}, 100_000, rng=0)
    assert judge([flat]).verdict in (NOT_SHOWN, CONTRADICTED)
    assert judge([c]).verdict == REPRODUCED
