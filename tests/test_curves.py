"""Tests of the learning curves at equal experience (qlwr.experiments.curves): the plan
and its bad input, tabular snapshots, the stage end to end on tiny budgets (resumed
without retraining), and, with the optional extra, the deep baselines on the curves."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.experiments.curves import (
    CURVE_METHODS,
    CURVES_FILE,
    FIGURE_FILE,
    CurveJob,
    CurvesPlan,
    training_eta,
)
from qlwr.experiments.curves_run import run_curves
from qlwr.experiments.protocol import ProtocolConfig
from qlwr.learn.run_folder import load_run, snapshot_dir
from qlwr.learn.snapshots import train_with_snapshots
from qlwr.learn.train_config import TrainConfig
from qlwr.learn.trainer import Trainer

DEEP_REASON = "needs the optional extra qlwr[deep] (pip install qlwr[deep], or make test-deep)"
NO_DEEP = {"dqn": 1, "ppo": 1}  # below every budget: the deep baselines sit out


def _cfg(**kw: Any) -> ProtocolConfig:
    base: dict[str, Any] = {
        "arenas": ("arena1",),
        "seeds": (0, 1, 2),
        "train_steps": 3_000,
        "train_in_each_arena": False,
        "runs": 4,
        "max_steps": 1_500,
        "chunk_size": 4,
        "recovery_steps": 2_000,
    }
    return ProtocolConfig(**{**base, **kw})


def test_plan_refuses_bad_budgets_and_limits() -> None:
    with pytest.raises(ValueError, match="budgets: expected at least one"):
        CurvesPlan(())
    with pytest.raises(ValueError, match=r"budgets: expected step counts >= 1, got 0"):
        CurvesPlan((1_000, 0))
    with pytest.raises(ValueError, match="limits: unknown method 'a2c'"):
        CurvesPlan((1_000,), {"a2c": 10})
    with pytest.raises(ValueError, match="limits: ppo: expected a step count >= 1"):
        CurvesPlan((1_000,), {"ppo": -1})
    plan = CurvesPlan((10_000, 1_000, 1_000), {"dqn": 5_000})
    assert plan.budgets == (1_000, 10_000)
    assert plan.budgets_of("dqn") == (1_000,) and plan.budgets_of("qlearning") == (1_000, 10_000)


def test_cli_refuses_bad_input_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from qlwr.cli import main

    for argv, message in (
        (["curves", "--out", "x", "--budgets", "0"], "budgets: expected step counts >= 1"),
        (["curves", "--out", "x", "--budgets", "1e3", "--seeds", "0"], "--seeds: expected"),
        (["curves", "--out", "x", "--budgets", "1e3", "--limits", "dqn"], "METHOD=STEPS"),
        (["reproduce", "--curves", "1e3"], "--curves: only applies with --extended"),
    ):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
        assert code != 0
        err = capsys.readouterr().err.strip().splitlines()
        assert message in err[-1], (argv, err)


def test_training_eta_schedules_queued_jobs_and_counts_untimed_ones() -> None:
    qlearning, ppo = CURVE_METHODS[0], CURVE_METHODS[-1]

    def jobs(method, *seeds):
        return [CurveJob(method, s, (10,), f"run{s}") for s in seeds]

    rates = {"qlearning": 10 / 90}  # 90 s per job of 10 steps
    # Two workers: one job 30 s in (60 s left), three queued at 90 s each. Worker A
    # (free at 0) takes the first, worker B (free at 60) the second, A the third.
    eta, untimed = training_eta([(jobs(qlearning, 2)[0], 30.0)], jobs(qlearning, 3, 4, 5), rates, 2)
    assert (eta, untimed) == (180.0, {})
    # Dividing the work left by the workers would say (60 + 270) / 2 = 165 s.
    # A job overdue by its mean has nothing left; one worker runs the queue in turn.
    eta, _ = training_eta([(jobs(qlearning, 2)[0], 500.0)], jobs(qlearning, 3), rates, 1)
    assert eta == 90.0
    # PPO has no finished job: its runs are counted, not guessed, and the ETA is a bound.
    eta, untimed = training_eta(
        [(jobs(ppo, 0)[0], 10.0)], jobs(qlearning, 3) + jobs(ppo, 1, 2), rates, 2
    )
    assert eta == 90.0
    assert untimed == {ppo.label: 3}


def test_snapshot_tables_equal_shorter_runs(tmp_path: Path) -> None:
    config = TrainConfig.from_preset("default", arena="arena1", steps=3_000)
    snaps = train_with_snapshots(config, tmp_path / "run", [1_000, 3_000])
    short = Trainer(TrainConfig.from_preset("default", arena="arena1", steps=1_000)).run()
    np.testing.assert_array_equal(load_run(snaps[1_000]).q, short.q)
    np.testing.assert_array_equal(load_run(snaps[3_000]).q, load_run(tmp_path / "run").q)
    with pytest.raises(ValueError, match="must be the largest budget"):
        train_with_snapshots(config, tmp_path / "other", [1_000, 2_000])


def test_stage_end_to_end_and_resumed(tmp_path: Path) -> None:
    out = tmp_path / "curves"
    plan = CurvesPlan((1_000, 3_000), NO_DEEP)
    report = run_curves(out, _cfg(), plan)
    result = json.loads((out / CURVES_FILE).read_text())
    assert result["budgets"] == [1_000, 3_000]
    rows = result["rows"]
    # 3 tabular methods x (table, LWR) x 2 budgets, each over the 3 seeds.
    assert len(rows) == 12 and {r["seeds"] for r in rows} == {3}
    assert {r["controller"] for r in rows} == {"table", "LWR n=2"}
    for r in rows:
        assert 0 <= r["lo"] <= r["mean"] <= r["hi"] <= 1_500
        assert r["collisions_per_10k"] >= 0
    assert [w["budget"] for w in result["winners"]] == [1_000, 3_000]
    assert all(w["verdict"] in ("reproduced", "not shown", "not judged") for w in result["winners"])
    text = report.read_text()
    assert "## Learning curves at equal experience" in text and f"figures/{FIGURE_FILE}" in text
    assert (out / "figures" / FIGURE_FILE).stat().st_size > 0
    # Resumed: nothing is trained again, the result is the same.
    snap = snapshot_dir(out / "runs" / "arena1__qlearning__3000__seed0", 1_000) / "qtable.npz"
    before = snap.stat().st_mtime_ns
    with pytest.raises(ValueError, match="--resume"):
        run_curves(out, _cfg(), plan)
    run_curves(out, _cfg(), plan, resume=True)
    assert snap.stat().st_mtime_ns == before
    assert json.loads((out / CURVES_FILE).read_text())["rows"] == rows


@pytest.mark.deep
def test_deep_baselines_join_the_curves(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3", reason=DEEP_REASON)
    out = tmp_path / "curves"
    plan = CurvesPlan((1_000, 3_000), {"dqn": 1_000, "ppo": 1_000})
    run_curves(out, _cfg(seeds=(0, 1)), plan)
    result = json.loads((out / CURVES_FILE).read_text())
    nets = [r for r in result["rows"] if r["controller"] == "network"]
    assert {(r["method"], r["budget"]) for r in nets} == {("DQN", 1_000), ("PPO", 1_000)}
    training = {t["method"]: t for t in result["training"]}
    assert training["PPO"]["steps"] == 4_096  # one rollout of 16 robots x 256 steps
    assert training["DQN"]["steps"] == 1_000


def _row(budget: int, method: str, controller: str, mean: float) -> dict[str, Any]:
    return {
        "budget": budget,
        "method": method,
        "controller": controller,
        "seeds": 5,
        "n": 50,
        "mean": mean,
        "lo": mean - 100,
        "hi": mean + 100,
        "median": mean,
        "censored": 0.1,
        "stalled": 0.0,
        "collisions_per_10k": 3.0,
        "collisions_lo": 1.0,
        "collisions_hi": 5.0,
    }


def test_the_reproduction_report_gains_the_curves(tmp_path: Path) -> None:
    from qlwr.experiments.extended import extended_section

    curves = {
        "budgets": [1_000, 10_000],
        "rows": [_row(b, "Q-learning", "table", 100.0 * b**0.5) for b in (1_000, 10_000)],
        "winners": [
            {"budget": 1_000, "best": "Q-learning, table", "verdict": "reproduced", "reason": "r"},
            {"budget": 10_000, "best": None, "verdict": "not judged", "reason": "no runs"},
        ],
        "training": [],
    }
    figs: dict[str, str] = {}
    lines = extended_section({"rows": [], "curves": curves}, figs, tmp_path)
    text = "\n".join(lines)
    assert "## Learning curves at equal experience" in text
    assert "**Q-learning, table** goes furthest, ahead of every other controller" in text
    assert "10,000 env steps: not judged (no runs)" in text
    assert figs == {"learning curves at equal experience": FIGURE_FILE}
    assert (tmp_path / FIGURE_FILE).stat().st_size > 0
    without = extended_section({"rows": []}, {}, tmp_path)
    assert not any("Learning curves" in line for line in without)
