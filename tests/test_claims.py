"""The verdicts on the thesis' claims, each both ways, on seed-clustered groups."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.experiments.claims import evaluate_claims, verdict_of
from qlwr.experiments.report import acceptance_rows
from qlwr.experiments.results import ConditionGroup, SeedRuns
from qlwr.sim.arena import load_arena

N = 60
CAP = 20_000
ARENA = load_arena("arena1")
SEEDS = 5


def group(
    controller,
    steps,
    metres,
    stalled=0.0,
    power=None,
    seed=0,
    metrics=None,
    arena="arena1",
    xy=None,
    params=None,
    seeds=SEEDS,
    spread=0.1,
    censored=0.0,
):
    """A condition over ``seeds`` training seeds whose runs take about ``steps`` and
    travel about ``metres`` (seed ``s`` scaled by 1 + spread * (s - mid) / seeds) and
    end at ``xy``; the first ``stalled`` share of each seed's runs reach the cap without
    moving, the next ``censored`` share reach it moving."""
    rng = np.random.default_rng(seed)
    by_seed = {}
    for s in range(seeds):
        scale = 1.0 + spread * (s - (seeds - 1) / 2) / max(seeds, 1)
        st = (np.asarray(steps, dtype=np.float64) * scale + rng.integers(0, 50, N)).astype(np.int64)
        me = np.asarray(metres, dtype=np.float64) * scale + rng.uniform(0, 0.5, N)
        cens = np.zeros(N, bool)
        tail = np.full(N, np.nan)
        k, m = int(stalled * N), int((stalled + censored) * N)
        cens[:m] = True
        st[:m] = CAP
        tail[:k] = 0.0
        tail[k:m] = 5.0
        st = np.minimum(st, CAP)
        where = np.ones((N, 2)) if xy is None else np.asarray(xy, dtype=float)
        where = np.where(cens[:, None], np.nan, where)
        by_seed[s] = SeedRuns(np.arange(N), st, cens, where, me, tail)
    kernel = "inverse_distance" if controller == "lwr" else None
    no_table = controller in ("random", "forward")
    if no_table:
        by_seed = {-1: by_seed[0]}
    return ConditionGroup(
        controller,
        arena,
        None if no_table else "arena1",
        power,
        0 if power else None,
        kernel,
        dict(params or {}),
        by_seed,
        {s: metrics for s in by_seed} if metrics else {},
    )


def named(groups, start, arenas=(ARENA,)):
    claims = evaluate_claims(groups, list(arenas), "arena1")
    return next(c for c in claims if c.text.startswith(start))


def claim(groups, measure, stalls=False):
    text = "LWR (n = 2) beats the Q-table in every arena"
    if measure == "metres":
        text += ", in metres travelled before the first collision"
    if stalls:
        text += " (stalled runs scored as failures)"
    return next(c for c in evaluate_claims(groups, [ARENA], "arena1") if c.text == text)


def test_lwr_better_in_both_measures_is_reproduced():
    groups = [group("table", 3000, 20.0), group("lwr", 5000, 35.0, power=2.0, seed=1)]
    for measure in ("steps", "metres"):
        c = claim(groups, measure)
        assert c.verdict == "reproduced", c.evidence
        assert "5 seeds" in c.evidence and "CI" in c.evidence


def test_table_better_is_contradicted():
    groups = [group("table", 5000, 35.0), group("lwr", 3000, 20.0, power=2.0, seed=1)]
    for measure in ("steps", "metres"):
        c = claim(groups, measure)
        assert c.verdict == "contradicted", c.evidence
        assert c.evidence.startswith("the other way")


def test_equal_controllers_are_not_shown():
    groups = [group("table", 3000, 20.0, spread=0.5), group("lwr", 3020, 20.1, power=2.0)]
    c = claim(groups, "steps")
    assert c.verdict == "not shown" and "includes no effect" in c.evidence


def test_two_seeds_are_not_judged_whatever_the_difference():
    groups = [
        group("table", 3000, 20.0, seeds=2),
        group("lwr", 9000, 60.0, power=2.0, seed=1, seeds=2),
    ]
    c = claim(groups, "steps")
    assert c.verdict == "not judged" and "2 training seeds" in c.evidence


def test_a_ceiling_at_the_cap_is_not_judged():
    # LWR reaches the cap in half of its runs: the difference is the cap's as well
    groups = [
        group("table", 3000, 20.0),
        group("lwr", 5000, 35.0, power=2.0, seed=1, censored=0.5),
    ]
    c = claim(groups, "steps")
    assert c.verdict == "not judged" and "arena1: ceiling at the cap" in c.evidence


def test_stalls_scored_as_failures_judge_what_the_ceiling_hid():
    # LWR "survives" by stopping in 40% of its runs: kept censored they put it at the
    # ceiling (not judged); scored as failures where their stall window began, LWR's
    # other runs are compared on their merits
    groups = [
        group("table", 13000, 60.0),
        group("lwr", 12000, 40.0, stalled=0.4, power=2.0, seed=1),
    ]
    primary = claim(groups, "steps")
    scored = claim(groups, "steps", stalls=True)
    assert primary.verdict == "not judged" and "ceiling" in primary.evidence
    assert scored.verdict == "reproduced", scored.evidence
    worse = [group("table", 16000, 60.0), groups[1]]
    assert claim(worse, "steps", stalls=True).verdict == "contradicted"


def test_verdict_rules_without_intervals():
    assert verdict_of([]) == "not judged"
    assert verdict_of([True, None]) == "not judged"
    assert verdict_of([True, True]) == "reproduced"
    assert verdict_of([True, None, False]) == "not shown"


@pytest.mark.parametrize(
    ("coverage", "stuck", "stalled", "ok"),
    [(0.9, 0.0, 0.0, True), (0.5, 0.0, 0.0, False), (0.9, 0.3, 0.0, False), (0.9, 0.0, 0.4, False)],
)
def test_acceptance_rows(coverage, stuck, stalled, ok):
    rec = {"coverage_fraction": coverage, "stuck_fraction": stuck, "collisions_per_10k": 5.0}
    good = {"coverage_fraction": 0.9, "stuck_fraction": 0.0, "collisions_per_10k": 5.0}
    groups = [
        group("table", 3000, 20.0),
        group("lwr", 3000, 20.0, stalled=stalled, power=2.0),
        group("table", 0, 0.0, metrics=good),
        group("lwr", 0, 0.0, power=2.0, metrics=rec),
    ]
    for g in groups[2:]:
        g.params = {"experiment": "recovery"}
    (row,) = acceptance_rows(groups, [ARENA], "arena1")
    assert row["accepted"] is ok
    assert row["lwr"]["coverage"] == coverage and row["table"]["coverage"] == 0.9
    assert row["tables"] == ((SEEDS if ok else 0), SEEDS)


def curve(means, powers=(0.5, 1.0, 2.0, 3.0, 6.0), table=3000):
    pairs = enumerate(zip(powers, means, strict=True))
    lwr = [group("lwr", m, 20.0, power=n, seed=i) for i, (n, m) in pairs]
    return [group("table", table, 20.0), *lwr]


@pytest.mark.parametrize(
    ("means", "verdict"),
    [
        ((2000, 4000, 6000, 5000, 3100), "reproduced"),
        ((6000, 4000, 3000, 3500, 9000), "contradicted"),
    ],
)
def test_the_power_curve_claims_both_ways(means, verdict):
    groups = curve(means)
    assert named(groups, "the best power n lies").verdict == verdict
    assert named(groups, "n below 1 degrades").verdict == verdict


def test_best_power_needs_five_powers():
    groups = curve((2000, 6000, 3000), powers=(1.0, 2.0, 3.0))
    c = named(groups, "the best power n lies")
    assert c.verdict == "not judged" and "3 powers evaluated" in c.evidence


def test_high_power_tends_to_table_is_not_judged_on_steps():
    c = named(curve((2000, 4000, 6000, 5000, 3100)), "n above 3 tends")
    assert c.verdict == "not judged" and "agree" in c.evidence


@pytest.mark.parametrize(
    ("nn", "verdict"), [(400, "reproduced"), (8000, "contradicted"), (60, "contradicted")]
)
def test_the_network_manages_hundreds(nn, verdict):
    groups = [group("nn", nn, 1.0, params={"size": "rule_of_thumb"})]
    assert named(groups, "the neural network manages").verdict == verdict


@pytest.mark.parametrize(("rnd", "verdict"), [(3000, "reproduced"), (20, "contradicted")])
def test_random_manages_thousands(rnd, verdict):
    groups = [group("random", rnd, 1.0, seed=1)]
    c = named(groups, "a random controller manages")
    assert c.verdict == verdict and "runs are the unit" in c.evidence


def test_collisions_at_corners_both_ways():
    wall = np.asarray(ARENA.wall, dtype=float)
    inward = wall.mean(axis=0) - wall[0]
    inward /= np.linalg.norm(inward)
    near = wall[0] + 0.1 * inward
    mid = 0.5 * (wall[0] + wall[1]) + 0.1 * inward
    at_corner = group("table", 3000, 20.0, xy=np.tile(near, (N, 1)))
    mid_wall = group("table", 3000, 20.0, xy=np.tile(mid, (N, 1)))
    assert named([at_corner], "collisions happen at corners").verdict == "reproduced"
    assert named([mid_wall], "collisions happen at corners").verdict == "contradicted"


@pytest.mark.parametrize(
    ("other", "verdict"),
    [(5000, "reproduced"), (2950, "reproduced"), (1000, "contradicted"), (2400, "not shown")],
)
def test_other_arenas_do_no_worse_both_ways(other, verdict):
    # margin 10% of arena1's 3,000 steps: 2,950 is no worse, 1,000 is worse, 2,400 is
    # 20% below but the seeds' spread keeps it from being shown worse
    arena2 = load_arena("arena2")
    # seeds that do well in arena1 do badly in arena2 in the "not shown" case
    spread = 1.2 if verdict == "not shown" else 0.1
    groups = [
        group("lwr", 3000, 20.0, power=2.0, spread=spread),
        group("lwr", other, 20.0, power=2.0, arena="arena2", seed=1, spread=-spread),
    ]
    found = named(groups, "the other arenas do no worse", arenas=(ARENA, arena2))
    assert found.verdict == verdict, found.evidence


def _with_onsets(g, onset):
    """``g`` with stall onsets recorded: ``onset`` for its stalled runs, 0 for the rest."""
    for r in g.seeds.values():
        r.stall_onset = np.where(r.censored & (r.tail_extent_m == 0.0), onset, 0).astype(np.int64)
    return g


ONSET_TEXT = "LWR (n = 2) beats the Q-table in every arena (stalled runs scored as failures from"


def test_stalls_scored_from_their_onset_turn_a_win_into_a_loss():
    # A fifth of LWR's runs stall early and sit at the cap: censored, they win it the claim;
    # scored from the onset (step 300), they lose it.
    table = _with_onsets(group("table", 3000, 20.0), 300)
    lwr = _with_onsets(group("lwr", 3200, 22.0, stalled=0.2, power=2.0, seed=1), 300)
    assert claim([table, lwr], "steps").verdict == "reproduced"
    onset = named([table, lwr], ONSET_TEXT)
    assert onset.verdict == "contradicted", onset.evidence
    # Stalls that begin late change nothing: the onset scoring agrees with the censored one.
    late = _with_onsets(group("lwr", 3200, 22.0, stalled=0.2, power=2.0, seed=1), CAP - 10)
    assert named([table, late], ONSET_TEXT).verdict == "reproduced"


def test_onsets_a_store_did_not_record_are_not_judged():
    table, lwr = group("table", 3000, 20.0), group("lwr", 5000, 35.0, power=2.0, seed=1)
    for g in (table, lwr):
        for r in g.seeds.values():
            r.stall_onset = np.full(len(r.steps), -1, dtype=np.int64)
    c = named([table, lwr], ONSET_TEXT)
    assert c.verdict == "not judged" and "stall onsets not recorded" in c.evidence


EQUIV = "n above 3 tends to the table (n = 6 goes as far"


@pytest.mark.parametrize(
    ("n6", "verdict"),
    [(3050, "reproduced"), (4500, "contradicted"), (1500, "contradicted")],
)
def test_high_power_is_judged_by_going_as_far_as_the_table(n6, verdict):
    # The table at 3,000 steps: a margin of 300. n = 6 within 50 steps of it is
    # equivalent; 1,500 steps more or less is not.
    c = named(curve((2000, 4000, 6000, 5000, n6)), EQUIV)
    assert c.verdict == verdict, c.evidence
    assert "margin +-30" in c.evidence and "onsets not recorded" in c.evidence


def test_high_power_equivalence_spread_over_the_margin_is_not_shown():
    groups = curve((2000, 4000, 6000, 5000, 3250))
    for g in groups[-1:]:
        for s, r in g.seeds.items():  # seeds that disagree: a wide interval
            r.steps = np.minimum(r.steps + (s - 2) * 400, CAP)
    assert named(groups, EQUIV).verdict == "not shown"


def test_networks_that_did_not_converge_are_left_out_or_not_judged():
    from qlwr.experiments.results import FIT_CONVERGED

    def nn(bad, steps):
        g = group("nn", steps, 1.0, params={"size": "rule_of_thumb"})
        g.metrics = {s: {FIT_CONVERGED: 0.0 if s in bad else 1.0} for s in g.seeds}
        return g

    # Two unconverged fits far off the range would contradict it; left out, it holds.
    g = nn({0, 1}, 400)
    for s in (0, 1):
        g.seeds[s].steps = np.full(len(g.seeds[s].steps), 9000)
    c = named([g], "the neural network manages")
    assert (
        c.verdict == "reproduced" and "left out" in c.evidence and "3 converged seeds" in c.evidence
    )
    c = named([nn({0, 1, 2}, 400)], "the neural network manages")
    assert c.verdict == "not judged" and "2 of 5 networks converged" in c.evidence
