"""Tests of qlwr.study.mechanism: switch points, turn moments, the 5.6 verdict both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qlwr.experiments.claims import claim_high_power_tends_to_table
from qlwr.experiments.report import mechanism_claim
from qlwr.learn import TrainConfig, Trainer
from qlwr.sim.robot import Action
from qlwr.study.agreement import action_agreement
from qlwr.study.mechanism import (
    Line,
    default_lines,
    earlier_than_table,
    measure_mechanism,
    switch_point,
)

F, L, R = int(Action.FORWARD), int(Action.LEFT), int(Action.RIGHT)


@pytest.fixture(scope="module")
def run():
    cfg = TrainConfig.from_preset("default", steps=200_000, checkpoint_every=50_000)
    return Trainer(cfg).run()


def test_switch_point():
    x = np.arange(6.0)
    assert switch_point(np.array([F, F, F, L, L, R]), x) == 3.0
    assert math.isnan(switch_point(np.array([F] * 6), x))  # never leaves forward
    assert math.isnan(switch_point(np.array([L, F, F, F, F, F]), x))  # never drives


def test_lines():
    names = ("front_left", "front_right", "side_left", "side_right")
    lines = default_lines(names)
    assert [ln.name for ln in lines][:4] == [f"{n} alone" for n in names]
    both = next(ln for ln in lines if ln.rising == (0, 1))
    obs = both.observations(8, np.array([0.0, 50.0]))
    assert obs[1].tolist() == [50, 50, 0, 0, 0, 0, 0, 0]
    wall = Line("x", (0,), {2: 60.0}).observations(8, np.array([7.0]))
    assert wall[0].tolist() == [7, 0, 60, 0, 0, 0, 0, 0]


def result(lwr_points, table_points):
    rows = {
        f"line {i}": {"table": t, "LWR n=2 (centroids)": w}
        for i, (w, t) in enumerate(zip(lwr_points, table_points, strict=True))
    }
    turn = {"median_front_reading_at_turn": 100.0, "median_gap_at_turn_m": 0.1}
    return {"switch_points": rows, "turns": {"table": turn, "LWR n=2 (centroids)": turn}}


def test_the_verdict_both_ways():
    earlier = result([80.0, 90.0], [101.0, 101.0])
    assert earlier_than_table(earlier) == [True, True]
    assert mechanism_claim(earlier).verdict == "reproduced"
    later = result([150.0, 90.0], [101.0, 101.0])
    assert earlier_than_table(later) == [False, True]
    assert mechanism_claim(later).verdict == "not shown"
    unknown = result([float("nan"), 90.0], [101.0, 101.0])
    assert earlier_than_table(unknown) == [None, True]
    assert mechanism_claim(unknown).verdict == "not judged"
    assert "earlier on 1 of 1 lines" in mechanism_claim(unknown).evidence


def test_measure_mechanism_on_a_trained_table(run):
    res = measure_mechanism(run, n_runs=4, max_steps=1_500, turn_runs=2, turn_steps=600)
    lines = res["switch_points"]
    assert len(lines) == 7 and "front_left + front_right" in lines
    thresholds = res["thresholds"][0]
    for row in lines.values():
        t = row["table"]
        # the table's greedy action can only change where the state changes
        assert math.isnan(t) or t - 1 in thresholds
        assert {"LWR n=2 (centroids)", "LWR n=2, bin centres", "LWR n=2, k=5"} <= set(row)
    fc = res["first_collision"]["table"]
    assert 0 < fc["mean_steps"] <= 1_500 and fc["mean_metres"] >= 0
    turns = res["turns"]["LWR n=2 (centroids)"]
    assert turns["turns"] >= 0 and set(res["turns"]) == {"table", "LWR n=2 (centroids)"}


def test_action_agreement_on_a_trained_table(run):
    res = action_agreement(run, powers=(2.0, 1e6), n_runs=1, n_steps=300)
    assert res["states"] == 300 and res["powers"] == [2.0, 1e6]
    assert all(0.0 <= a <= 1.0 for a in res["agreement"])
    # with an enormous power the nearest centroid dominates: LWR reads its own state's
    # Q-values back wherever the centroid lies in the observation's cell
    assert res["agreement"][1] >= res["agreement"][0] - 0.05
    again = action_agreement(run, powers=(2.0, 1e6), n_runs=1, n_steps=300)
    assert again == res  # seeded: the same states and shares


def agreement(rows):
    """``{seed: {...}}`` with agreement at n = 2 and n = 20 per seed."""
    return {
        str(s): {"powers": [2.0, 20.0], "agreement": [a, b], "states": 100}
        for s, (a, b) in enumerate(rows)
    }


@pytest.mark.parametrize(
    ("rows", "verdict"),
    [
        ([(0.80, 0.97), (0.82, 0.96), (0.79, 0.98), (0.81, 0.97)], "reproduced"),
        ([(0.95, 0.70), (0.96, 0.72), (0.94, 0.69), (0.95, 0.71)], "contradicted"),
        ([(0.90, 0.99), (0.95, 0.85), (0.80, 0.97), (0.93, 0.88)], "not shown"),
        ([(0.80, 0.97), (0.82, 0.96)], "not judged"),
    ],
)
def test_the_agreement_claim_both_ways(rows, verdict):
    c = claim_high_power_tends_to_table([], [], "arena1", agreement(rows))
    assert c.verdict == verdict, c.evidence
    assert "agreement at n=20" in c.evidence
