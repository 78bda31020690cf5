"""The verdict on "LWR beats the table", in steps and in metres, both ways."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.experiments.report import _verdict, acceptance_rows, evaluate_claims
from qlwr.experiments.results import ConditionGroup, SeedRuns
from qlwr.sim.arena import load_arena

N = 60
ARENA = load_arena("arena1")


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
):
    """A condition whose runs take ``steps`` and travel ``metres`` (arrays or scalars)
    and end at ``xy``; the first ``stalled`` share of its runs reach the cap without
    moving."""
    rng = np.random.default_rng(seed)
    steps = np.asarray(steps, dtype=np.int64) + rng.integers(0, 5, N)
    metres = np.asarray(metres, dtype=np.float64) + rng.uniform(0, 0.01, N)
    censored = np.zeros(N, bool)
    tail = np.full(N, np.nan)
    k = int(stalled * N)
    censored[:k] = True
    steps[:k] = 20_000
    tail[:k] = 0.0
    where = np.ones((N, 2)) if xy is None else np.asarray(xy, dtype=float)
    where = np.where(censored[:, None], np.nan, where)
    runs = SeedRuns(np.arange(N), steps, censored, where, metres, tail)
    kernel = "inverse_distance" if controller == "lwr" else None
    train = None if controller in ("random", "forward") else "arena1"
    return ConditionGroup(
        controller,
        arena,
        train,
        power,
        0 if power else None,
        kernel,
        dict(params or {}),
        {0: runs},
        {0: metrics} if metrics else {},
    )


def claim(groups, measure):
    text = "LWR (n = 2) beats the Q-table in every arena"
    if measure == "metres":
        text += ", in metres travelled before the first collision"
    return next(c for c in evaluate_claims(groups, [ARENA], "arena1") if c.text == text)


def test_lwr_better_in_both_measures():
    groups = [group("table", 3000, 20.0), group("lwr", 5000, 35.0, power=2.0, seed=1)]
    assert claim(groups, "steps").verdict == "reproduced"
    assert claim(groups, "metres").verdict == "reproduced"


def test_table_better_is_not_reproduced():
    groups = [group("table", 5000, 35.0), group("lwr", 3000, 20.0, power=2.0, seed=1)]
    assert claim(groups, "steps").verdict == "not reproduced"
    assert claim(groups, "metres").verdict == "not reproduced"


@pytest.mark.parametrize("lwr_metres", [8.0, 60.0])
def test_a_stalling_comparison_is_not_judged(lwr_metres):
    # LWR "survives" longer by stopping in half of its runs; spinning travels nothing,
    # an advance-retreat loop travels a lot: neither measure can be trusted then
    groups = [group("table", 3000, 20.0), group("lwr", 3000, lwr_metres, stalled=0.5, power=2.0)]
    for measure in ("steps", "metres"):
        c = claim(groups, measure)
        assert c.verdict == "inconclusive" and "stall" in c.evidence


def test_verdict_rules():
    assert _verdict([]) == "inconclusive"
    assert _verdict([True, None]) == "inconclusive"
    assert _verdict([True, True]) == "reproduced"
    assert _verdict([True, None, False]) == "not reproduced"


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


def named(groups, start, arenas=(ARENA,)):
    claims = evaluate_claims(groups, list(arenas), "arena1")
    return next(c for c in claims if c.text.startswith(start))


def curve(means, table=3000):
    powers = (0.5, 1.0, 2.0, 3.0, 6.0)
    pairs = enumerate(zip(powers, means, strict=True))
    lwr = [group("lwr", m, 20.0, power=n, seed=i) for i, (n, m) in pairs]
    return [group("table", table, 20.0), *lwr]


@pytest.mark.parametrize(
    ("means", "verdict"),
    [
        ((2000, 4000, 6000, 5000, 3100), "reproduced"),
        ((6000, 4000, 3000, 3500, 9000), "not reproduced"),
    ],
)
def test_the_power_curve_claims_both_ways(means, verdict):
    groups = curve(means)
    assert named(groups, "the best power n lies").verdict == verdict
    assert named(groups, "n above 3 tends").verdict == verdict
    assert named(groups, "n below 1 degrades").verdict == verdict


@pytest.mark.parametrize(
    ("nn", "rnd", "verdict"),
    [(400, 3000, "reproduced"), (8000, 3000, "not reproduced"), (400, 20, "not reproduced")],
)
def test_nn_hundreds_random_thousands(nn, rnd, verdict):
    groups = [
        group("nn", nn, 1.0, params={"size": "rule_of_thumb"}),
        group("random", rnd, 1.0, seed=1),
    ]
    assert named(groups, "the neural network manages").verdict == verdict


def test_collisions_at_corners_both_ways():
    wall = np.asarray(ARENA.wall, dtype=float)
    inward = wall.mean(axis=0) - wall[0]
    inward /= np.linalg.norm(inward)
    near = wall[0] + 0.1 * inward
    mid = 0.5 * (wall[0] + wall[1]) + 0.1 * inward
    at_corner = group("table", 3000, 20.0, xy=np.tile(near, (N, 1)))
    mid_wall = group("table", 3000, 20.0, xy=np.tile(mid, (N, 1)))
    assert named([at_corner], "collisions happen at corners").verdict == "reproduced"
    assert named([mid_wall], "collisions happen at corners").verdict == "not reproduced"


@pytest.mark.parametrize(("other", "verdict"), [(5000, "reproduced"), (1000, "not reproduced")])
def test_other_arenas_do_no_worse_both_ways(other, verdict):
    arena2 = load_arena("arena2")
    groups = [
        group("lwr", 3000, 20.0, power=2.0),
        group("lwr", other, 20.0, power=2.0, arena="arena2", seed=1),
    ]
    found = named(groups, "the other arenas do no worse", arenas=(ARENA, arena2))
    assert found.verdict == verdict
