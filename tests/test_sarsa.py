"""SARSA(lambda): the fused kernel against its Python twin, chunking, checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.learn.sarsa import SC_ACTION, SarsaConfig, SarsaLearner
from qlwr.sim import RobotConfig, SensorConfig, World

from reference import learn as ref

ARENA1 = World("arena1")


def assert_same(lrn: SarsaLearner, want: dict) -> None:
    np.testing.assert_array_equal(lrn.q, want["q"])
    np.testing.assert_array_equal(lrn.trace, want["trace"])
    assert lrn.active[: lrn.n_live_traces].tolist() == want["live"]
    assert lrn.scounters[SC_ACTION] == want["action"]
    np.testing.assert_array_equal(lrn.pose, want["pose"])
    np.testing.assert_array_equal(lrn.rng, want["rng"])
    np.testing.assert_array_equal(lrn.visits, want["visits"])
    assert lrn.collisions == want["n_collisions"]


@pytest.mark.parametrize(("lam", "cutoff", "seed"), [(0.9, 0.01, 0), (0.5, 0.1, 5), (1.0, 0.3, 2)])
def test_kernel_matches_python_loop(lam, cutoff, seed):
    cfg = QLearningConfig()
    lrn = SarsaLearner(ARENA1, Quantizer(), cfg, seed, SarsaConfig(lam, cutoff))
    lrn.run(3000)
    want = ref.train_sarsa(ARENA1, Quantizer(), cfg, lam, cutoff, seed, 3000)
    assert want["n_collisions"] > 0 and want["live"]
    assert_same(lrn, want)


def test_kernel_matches_python_loop_with_noise():
    world = World("arena2", RobotConfig(motion_noise=0.05), SensorConfig(ir_noise=3.0))
    cfg = QLearningConfig(alpha=0.3, gamma=0.8, epsilon=0.2, rewards={"collision": -50.0})
    lrn = SarsaLearner(world, Quantizer(), cfg, 4, SarsaConfig(0.8, 0.05))
    lrn.run(2500)
    assert_same(lrn, ref.train_sarsa(world, Quantizer(), cfg, 0.8, 0.05, 4, 2500))


def test_lambda_zero_is_one_step_sarsa_and_differs_from_q_learning():
    cfg = QLearningConfig(epsilon=0.3)
    sarsa = SarsaLearner(ARENA1, Quantizer(), cfg, 1, SarsaConfig(0.0, 0.01))
    sarsa.run(2000)
    assert sarsa.n_live_traces == 0  # every trace dies within its own step
    q = QLearner(ARENA1, Quantizer(), cfg, 1)
    q.run(2000)
    # The same first action and first update (all-zero table) ...
    assert sarsa.visits.sum() == q.visits.sum() == 2000
    # ... but on-policy targets differ from max-targets once the table fills.
    assert not np.array_equal(sarsa.q, q.q)


def test_traces_spread_a_collision_backwards():
    """With lambda > 0 the colliding step updates every pair with a live trace; with
    lambda = 0 only the pair that collided."""
    cfg = QLearningConfig(epsilon=0.0)
    changed = {}
    for lam in (0.0, 0.95):
        lrn = SarsaLearner(ARENA1, Quantizer(), cfg, 3, SarsaConfig(lam, 0.001))
        before = lrn.q.copy()
        while lrn.collisions == 0:
            before = lrn.q.copy()
            lrn.run(1)
        changed[lam] = int((lrn.q != before).sum())
    assert changed[0.0] == 1
    assert changed[0.95] >= 2


def test_chunking_and_checkpoint_arrays_change_nothing():
    a = SarsaLearner(ARENA1, Quantizer(), QLearningConfig(), 6)
    a.run(4000)
    b = SarsaLearner(ARENA1, Quantizer(), QLearningConfig(), 6)
    for n in (1, 999, 1500, 1500):
        b.run(n)
    c = SarsaLearner(ARENA1, Quantizer(), QLearningConfig(), 6)
    c.run(2500)
    saved = c.state_arrays()
    assert {"trace", "active", "scounters"} <= set(saved)
    d = SarsaLearner(ARENA1, Quantizer(), QLearningConfig(), 99)
    d.load_state_arrays(saved)
    d.run(1500)
    for other in (b, d):
        np.testing.assert_array_equal(a.q, other.q)
        np.testing.assert_array_equal(a.trace, other.trace)
        np.testing.assert_array_equal(a.rng, other.rng)
        assert a.step == other.step


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"lam": 1.5}, r"lambda: expected a number in \[0, 1\], got 1.5"),
        ({"lam": -0.1}, "lambda"),
        ({"trace_cutoff": 0.0}, r"trace_cutoff: expected a number in \(0, 1\]"),
        ({"trace_cutoff": True}, "trace_cutoff"),
    ],
)
def test_bad_trace_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SarsaConfig(**kwargs)


def test_train_command_records_the_method_and_loads_as_table_and_lwr(tmp_path):
    import json

    from qlwr.cli import main
    from qlwr.control.io import load_controller
    from qlwr.learn.trainer import load_run

    out = tmp_path / "run"
    args = ["train", "--out", str(out), "--steps", "200k", "--quiet"]
    assert main([*args, "--method", "sarsa-lambda", "--lambda", "0.7"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["method"] == info["config"]["method"] == "sarsa-lambda"
    assert info["config"]["sarsa"] == {"lam": 0.7, "trace_cutoff": 0.01}
    run = load_run(out)
    assert run.config.method_config == SarsaConfig(0.7, 0.01)
    for kind in ("table", "lwr"):
        ctrl = load_controller(f"{kind}:{out}")
        assert ctrl(np.zeros(8)) in range(4)
    # resuming continues the same SARSA run: the traces come back from the checkpoint
    assert main([*args[:3], "--steps", "300k", "--quiet", "--resume"]) == 0
    assert load_run(out).config.method == "sarsa-lambda"
    q_run = tmp_path / "q"
    assert main(["train", "--out", str(q_run), "--steps", "100k", "--quiet"]) == 0
    assert json.loads((q_run / "run.json").read_text())["method"] == "qlearning"
