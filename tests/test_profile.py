"""The step profile times what runs, and the result hashes tell two results apart."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.control.controllers import TableController
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.presets import load_preset
from qlwr.profile import Profile, _time_states, record, replay
from qlwr.result_hashes import _digest, result_hashes
from qlwr.sim import kernels as K


@pytest.fixture(scope="module")
def world():
    return load_preset("default").world("arena1")


@pytest.fixture(scope="module")
def learner(world):
    lrn = QLearner(world, Quantizer(), QLearningConfig(), seed=0)
    lrn.run(50_000)
    return lrn


def test_replaying_a_recorded_drive_sees_what_was_recorded(world, learner):
    spec = TableController(learner.q, learner.quantizer).kernel_spec()
    traj = record(world, spec, 3_000, epsilon=0.1)
    assert 0.0 < traj.rebuilt.mean() < 1.0  # both cached and rebuilt scans occur
    robot = replay(world, traj)
    for t, a in enumerate(traj.actions):
        np.testing.assert_array_equal(robot.pose, traj.poses_before[t])
        hit = K.step_robot(world.arrays, robot, int(a))
        assert hit == traj.hits[t]
        np.testing.assert_array_equal(robot.obs, traj.obs_after[t])
    np.testing.assert_array_equal(traj.obs_after[:-1], traj.obs_before[1:])
    assert _time_states(traj.obs_after, learner.quantizer.kernel_args()) == sum(
        learner.quantizer.encode(o) for o in traj.obs_after
    )


def test_profile_rows_are_the_parts_and_their_shares():
    p = Profile("x", {"a": 30.0, "b": 70.0}, 100.0, {})
    assert p.rows() == [("a", 30.0, 0.3), ("b", 70.0, 0.7)]


def test_the_training_profile_adds_up_to_the_step(world):
    from qlwr.profile import profile_training

    p = profile_training(world, n_steps=20_000, warmup=20_000, repeats=1)
    assert sum(p.parts.values()) == pytest.approx(p.step_ns, rel=1e-9)
    assert set(p.parts) >= {"IR noise draws", "candidate-list rebuilds", "quantise"}
    assert p.step_ns > 0 and p.parts["IR rays (cached lists)"] > 0
    assert 0.0 < p.notes["rebuilds_per_step"] < 1.0


def test_digest_tells_dtype_shape_and_values_apart():
    a = np.arange(6, dtype=np.float64)
    assert _digest(a) == _digest(a.copy())
    assert _digest(a) != _digest(a.reshape(2, 3))
    assert _digest(a) != _digest(a.astype(np.float32))
    b = a.copy()
    b[3] = np.nextafter(b[3], 10.0)  # one ulp
    assert _digest(a) != _digest(b)


def test_result_hashes_repeat_and_differ_between_presets():
    first = result_hashes(("thesis-literal",))
    assert set(first) == {
        "thesis-literal/train",
        "thesis-literal/first_collision/table",
        "thesis-literal/first_collision/lwr",
        "thesis-literal/recovery/table",
        "thesis-literal/recovery/lwr",
        "thesis-literal/batch",
    }
    assert all(len(v) == 16 for v in first.values())
    assert len(set(first.values())) == len(first)  # every result is a different one
    assert result_hashes(("thesis-literal",)) == first
