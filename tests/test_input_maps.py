"""The maps of the IR readings an approximating controller can measure distances in:
the kernel against its NumPy twin, and the controller built with each."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.control import LWRController
from qlwr.control.evaluate import first_collision_runs, start_poses
from qlwr.control.input_maps import INPUT_MAPS, InputMap, _map_reading
from qlwr.learn.trainer import TrainConfig, Trainer

from reference import control as ref

THRESHOLDS = np.array([[8.0, 30.0, 100.0]] * 4)


@pytest.mark.parametrize("name", INPUT_MAPS)
def test_the_kernel_map_gives_the_twins_bits(name):
    imap = InputMap(name)
    rng = np.random.default_rng(0)
    v = np.concatenate([rng.uniform(-3, 300, (500, 4)), [[0, 8, 30, 100], [255, 0.25, 1, 2]]])
    twin = imap.apply(v, THRESHOLDS)
    kernel = np.array(
        [
            [
                _map_reading(x, i, imap.code, THRESHOLDS, imap.ir_gain, imap.ray_length_m, 255.0)
                for i, x in enumerate(row)
            ]
            for row in v
        ]
    )
    np.testing.assert_array_equal(kernel, twin)


def test_each_map_on_readings_whose_value_is_known():
    v = np.array([[0.0, 8.0, 30.0, 100.0], [255.0, 19.0, 65.0, 2.0]])
    levels = InputMap("levels").apply(v, THRESHOLDS)
    np.testing.assert_allclose(levels, [[0, 1, 2, 3], [4, 1.5, 2.5, 0.25]])
    dist = InputMap("distance").apply(v, THRESHOLDS)
    np.testing.assert_allclose(dist[0], [2.0, 0.5, np.sqrt(2 / 30), np.sqrt(0.02)])
    assert InputMap("distance").apply(np.array([[0.1]]), THRESHOLDS)[0, 0] == 2.0
    np.testing.assert_allclose(InputMap("log").apply(v, THRESHOLDS), np.log1p(v))
    np.testing.assert_array_equal(InputMap().apply(v, THRESHOLDS), v)
    with pytest.raises(ValueError, match="input_map: expected one of counts, log"):
        InputMap("inverse")
    with pytest.raises(ValueError, match=r"input_map\.ir_gain: expected a finite number > 0"):
        InputMap("distance", ir_gain=0.0)


@pytest.fixture(scope="module")
def run():
    return Trainer(
        TrainConfig(arena="arena1", steps=100_000, seed=2, checkpoint_every=50_000)
    ).run()


@pytest.mark.parametrize("name", INPUT_MAPS)
def test_a_mapped_controller_acts_in_the_kernel_as_its_estimator_says(run, name, tmp_path):
    ctrl = LWRController.from_run(run, input_map=name)
    assert ctrl.input_map.name == name
    rng = np.random.default_rng(1)
    obs = np.column_stack([rng.uniform(0, 255, (200, 4)), rng.integers(0, 2, (200, 4))])
    kernel_q = np.array([ctrl.q_values(o) for o in obs])  # the kernel's Q-values
    feats = np.array([ctrl.features(o) for o in obs])
    np.testing.assert_array_equal(kernel_q, ctrl.estimator.predict(feats))
    # The plain twin, from the map's definition and the estimator's public state.
    twin = np.array([ref.policy(ctrl, o, None)[1] for o in obs[:40]])
    np.testing.assert_allclose(twin, kernel_q[:40], rtol=1e-12, atol=1e-12)
    # The map travels with the controller through a file.
    from qlwr.control.io import load_controller_file, save_controller

    path = save_controller(ctrl, tmp_path / f"{name}.npz")
    back = load_controller_file(path)
    assert back.input_map == ctrl.input_map
    np.testing.assert_array_equal([back.q_values(o) for o in obs], kernel_q)


def test_the_maps_change_what_the_controller_does(run):
    poses = start_poses("arena1", 12, seed=3)
    steps = {
        name: first_collision_runs(
            "arena1", LWRController.from_run(run, input_map=name), poses, max_steps=3_000
        ).steps
        for name in INPUT_MAPS
    }
    assert any(not np.array_equal(steps["counts"], steps[n]) for n in INPUT_MAPS[1:])
    again = first_collision_runs("arena1", LWRController.from_run(run), poses, max_steps=3_000)
    np.testing.assert_array_equal(again.steps, steps["counts"])
