"""One way to check a pose, place a robot and sense: every entry point agrees."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import qlwr  # noqa: F401  (registers the env)
from qlwr.control import ForwardController
from qlwr.control.evaluate import first_collision_runs, recovery_run
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim import BatchSimulator, Simulator, World, check_pose, place, random_pose
from qlwr.sim.rng import make_state

SRC = Path(__file__).resolve().parents[1] / "src" / "qlwr"


@pytest.fixture(scope="module")
def world():
    return World("arena1")


def _entry_points(world):
    """Every public way to put a robot at a pose, as pose -> None."""
    cfg = QLearningConfig()
    return {
        "check_pose": lambda p: check_pose(world, p),
        "Simulator.reset": lambda p: Simulator(world, seed=0).reset(p),
        "BatchSimulator.reset": lambda p: BatchSimulator(world, 1, seed=0).reset(np.array([p])),
        "env.reset": lambda p: gym.make("qlwr/TJPro-v0").reset(seed=0, options={"pose": p}),
        "QLearner": lambda p: QLearner(world, Quantizer(), cfg, seed=0, start_pose=p),
        "first_collision_runs": lambda p: first_collision_runs(
            world, ForwardController(), [p], max_steps=5
        ),
        "recovery_run": lambda p: recovery_run(world, ForwardController(), p, 5),
    }


@pytest.mark.parametrize(
    ("pose", "match"),
    [
        ((math.nan, 1.0, 0.0), "expected finite x_m, y_m, theta_rad"),
        ((1.0, 1.0, math.inf), "expected finite x_m, y_m, theta_rad"),
        ((-10.0, -10.0, 0.0), r"not free in arena arena1: the body \(radius 0.085 m\)"),
    ],
)
def test_every_entry_point_refuses_a_bad_pose_alike(world, pose, match):
    for name, put in _entry_points(world).items():
        with pytest.raises(ValueError, match=match):
            put(pose)
        assert name  # the loop reached every entry point


def test_every_entry_point_wraps_the_heading_alike(world):
    free = world.arena.sample_free_poses(np.random.default_rng(0), 1, world.robot.radius_m)[0]
    pose = (float(free[0]), float(free[1]), 3 * math.pi + 0.25)
    want = check_pose(world, pose)
    assert -math.pi <= want[2] < math.pi
    assert want[2] == pytest.approx(0.25 - math.pi)
    sim = Simulator(world, seed=0)
    sim.reset(pose)
    batch = BatchSimulator(world, 1, seed=0)
    batch.reset(np.array([pose]))
    env = gym.make("qlwr/TJPro-v0")
    _, info = env.reset(seed=0, options={"pose": pose})
    learner = QLearner(world, Quantizer(), QLearningConfig(), seed=0, start_pose=pose)
    for got in (sim.pose, batch.poses[0], info["pose"], learner.pose):
        np.testing.assert_array_equal(np.asarray(got), want)


def test_place_releases_the_switches_and_senses(world):
    sim = Simulator(world, seed=1)
    for _ in range(400):  # drive into a wall so that a switch is pressed
        obs, hit = sim.step(0)
        if hit:
            break
    assert hit and obs[world.sensors.n_ir :].any()
    free = random_pose(world, make_state(3))
    sim.place(*free)
    assert not sim.observation[world.sensors.n_ir :].any()
    fresh = Simulator(world, seed=1)
    fresh.robot.rng[:] = sim.robot.rng
    robot = world.new_robot(make_state(9))
    place(world, robot, free)
    # the readings are those of the pose (noise aside: the default robot has none)
    np.testing.assert_array_equal(robot.obs, sim.observation)


def test_random_pose_is_free_and_reproducible(world):
    a = random_pose(world, make_state(5))
    b = random_pose(world, make_state(5))
    np.testing.assert_array_equal(a, b)
    assert world.arena.is_free(a[None, :2], world.robot.radius_m).all()
    assert -math.pi <= a[2] < math.pi


def _private_sim_imports(path: Path) -> list[str]:
    """Names a module imports from ``qlwr.sim.*`` that are private or kernel-level."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("qlwr.sim"):
            if node.module == "qlwr.sim.kernels":
                bad.append(f"from {node.module} import ...")
            bad += [f"{node.module}.{a.name}" for a in node.names if a.name.startswith("_")]
            bad += [f"{node.module}.{a.name}" for a in node.names if a.name == "kernels"]
        elif isinstance(node, ast.Import):
            bad += [a.name for a in node.names if a.name == "qlwr.sim.kernels"]
    return bad


def test_only_the_simulator_package_reaches_into_its_kernels():
    outside = [p for p in SRC.rglob("*.py") if "sim" not in p.relative_to(SRC).parts[:1]]
    assert len(outside) > 30
    found = {str(p.relative_to(SRC)): _private_sim_imports(p) for p in outside}
    assert {k: v for k, v in found.items() if v} == {}


def test_the_import_check_catches_a_private_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from qlwr.sim import kernels as K\nfrom qlwr.sim.rng import _next_u64\n")
    assert _private_sim_imports(bad) == ["qlwr.sim.kernels", "qlwr.sim.rng._next_u64"]
