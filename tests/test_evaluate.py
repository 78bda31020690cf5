"""Tests of qlwr.control.evaluate: the run kernels against Python twins, stuck detection."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numpy.testing import assert_array_equal

from qlwr.control import (
    Controller,
    ForwardController,
    LWRController,
    RandomController,
    TableController,
    first_collision_runs,
    recovery_run,
    start_poses,
)
from qlwr.learn import TrainConfig, Trainer
from qlwr.sim import World
from qlwr.sim.kernels import _is_free
from qlwr.sim.rng import make_states

from reference import control as ref


@pytest.fixture(scope="session")
def world() -> World:
    return World("arena1")


@pytest.fixture(scope="session")
def run():
    cfg = TrainConfig(steps=1_000_000, seed=1, history_every=50_000, checkpoint_every=500_000)
    return Trainer(cfg).run()


class Spinner(Controller):
    """Always turns left: never collides, never leaves the spot."""

    name = "spinner"

    def __call__(self, obs):
        return 1


class Shuttle(Controller):
    """Forward and back up in turn: an advance-retreat loop."""

    name = "shuttle"

    def __init__(self):
        self.t = 0

    def __call__(self, obs):
        self.t += 1
        return 0 if self.t % 2 else 3


class Avoider(Controller):
    """Forward, turning left while a front sensor sees a near wall or a switch is pressed."""

    name = "avoider"

    def __call__(self, obs):
        return 1 if obs[0] > 30 or obs[1] > 30 or obs[4:].any() else 0


def as_callable(controller):
    """The same controller hidden behind a plain function (forces the Python loop)."""
    return lambda obs: controller(obs)


# --------------------------------------------------------------------------- start poses
def test_start_poses(world):
    p = start_poses(world, 50, seed=3)
    assert p.shape == (50, 3)
    assert all(_is_free(x, y, world.robot.radius_m, world.arena.segments) for x, y, _ in p)
    assert_array_equal(p, start_poses("arena1", 50, seed=3))
    assert not np.array_equal(p, start_poses(world, 50, seed=4))
    assert (np.abs(p[:, 2]) <= np.pi).all()
    wide = start_poses(world, 20, seed=3, margin=0.2)
    assert world.arena.is_free(wide[:, :2], world.robot.radius_m + 0.2).all()


# --------------------------------------------------------------------------- first collision
def check_against_twin(world, make, poses, max_steps, seed, tail_steps=500):
    res = first_collision_runs(world, make(), poses, max_steps, seed, tail_steps=tail_steps)
    rngs = make_states(seed, len(poses))
    for m in range(len(poses)):
        s, c, p, metres, extent, onset = ref.first_collision(
            world, make(), poses[m], max_steps, rngs[m].copy(), tail_steps
        )
        assert (res.steps[m], res.censored[m], res.stall_onset[m]) == (s, c, onset), m
        assert_array_equal(res.collision_xy[m], p)
        # The kernel adds step lengths one by one; the twin sums them with numpy.
        assert res.metres[m] == pytest.approx(metres, rel=1e-9, abs=1e-12)
        if c:
            assert res.tail_extent_m[m] == pytest.approx(extent, abs=1e-12)
        else:
            assert math.isnan(res.tail_extent_m[m])
    return res.steps, res.censored


@pytest.mark.parametrize("kind", ["table", "lwr", "random", "forward"])
def test_first_collision_runs_match_the_python_loop(kind, world, run):
    made = {
        "table": TableController.from_run(run),
        "lwr": LWRController.from_run(run),
        "random": RandomController(seed=0),
        "forward": ForwardController(),
    }
    if kind in ("table", "lwr"):
        ctrl = made[kind]
        make = lambda: ctrl  # noqa: E731 - stateless: one instance serves all runs
    else:
        make = lambda: type(made[kind])()  # noqa: E731 - fresh generator state per run
    poses = start_poses(world, 5, seed=11)
    steps, censored = check_against_twin(world, make, poses, 1500, seed=7)
    assert (steps >= 1).all() and (steps <= 1500).all()
    if kind == "forward":
        assert not censored.any()
    short, cens_short = check_against_twin(world, make, poses[:3], 40, seed=7)
    assert_array_equal(short, np.where(cens_short, 40, short))


def test_python_fallback_equals_kernel(world, run):
    poses = start_poses(world, 4, seed=5)
    for ctrl in (LWRController.from_run(run), TableController.from_run(run), ForwardController()):
        fast = first_collision_runs(world, ctrl, poses, 2000, seed=2)
        slow = first_collision_runs(world, as_callable(ctrl), poses, 2000, seed=2)
        for a, b in zip(fast, slow, strict=True):
            assert_array_equal(a, b)


def test_results_do_not_depend_on_threads(world, run):
    poses = start_poses(world, 16, seed=8)
    ctrl = RandomController(seed=1)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = first_collision_runs(world, ctrl, poses, 3000, seed=4)
        numba.set_num_threads(threads)
        many = first_collision_runs(world, ctrl, poses, 3000, seed=4)
    finally:
        numba.set_num_threads(threads)
    for a, b in zip(one, many, strict=True):
        assert_array_equal(a, b)
    again = first_collision_runs(world, ctrl, poses, 3000, seed=5)
    assert not np.array_equal(one.steps, again.steps)


def test_first_collision_outputs(world):
    poses = start_poses(world, 8, seed=0)
    res = first_collision_runs(world, ForwardController(), poses, 100_000)
    steps, censored, xy = res.steps, res.censored, res.collision_xy
    # straight ahead at full speed: metres = steps x step length, up to the extraction
    step_m = world.robot.forward_step_m
    assert (res.metres <= steps * step_m + 1e-9).all()
    assert (res.metres >= (steps - 1) * step_m - 1e-9).all()
    assert np.isnan(res.tail_extent_m).all() and not res.stalled(0.17).any()
    assert steps.dtype == np.int64 and censored.dtype == bool and xy.shape == (8, 2)
    assert not censored.any() and np.isfinite(xy).all()
    # a forward run is a straight line from the start to the wall
    heading = np.column_stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])])
    along = ((xy - poses[:, :2]) * heading).sum(axis=1)
    assert np.all(along <= steps * world.robot.forward_step_m + 1e-9)
    spin = first_collision_runs(world, Spinner(), poses[:2], 300)
    assert spin.censored.all() and (spin.steps == 300).all() and np.isnan(spin.collision_xy).all()
    # turning in place travels nothing and stalls by any measure
    assert_array_equal(spin.metres, 0.0) and spin.stalled(1e-6).all()
    assert_array_equal(spin.tail_extent_m, 0.0)
    empty = first_collision_runs(world, ForwardController(), np.zeros((0, 3)))
    assert empty.steps.shape == (0,) and empty.collision_xy.shape == (0, 2)


def test_first_collision_validation(world):
    poses = start_poses(world, 2, seed=0)
    with pytest.raises(ValueError, match=r"start_poses\[1\]"):
        first_collision_runs(world, ForwardController(), [poses[0], [-50.0, -50.0, 0.0]])
    with pytest.raises(ValueError, match="shape"):
        first_collision_runs(world, ForwardController(), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="max_steps"):
        first_collision_runs(world, ForwardController(), poses, max_steps=0)
    with pytest.raises(ValueError, match="action"):
        first_collision_runs(world, lambda obs: 7, poses)
    with pytest.raises(TypeError, match="callable"):
        first_collision_runs(world, object(), poses)


# --------------------------------------------------------------------------- recovery
def test_recovery_run_matches_twin(world, run):
    pose = start_poses(world, 1, seed=2)[0]
    ctrl = LWRController.from_run(run)
    n, win = 5000, 500
    res = recovery_run(world, ctrl, pose, n, seed=3, window_steps=win)
    slow = recovery_run(world, as_callable(ctrl), pose, n, seed=3, window_steps=win)
    xy, hits = ref.positions(world, ctrl, pose, n, make_states(3, 1)[0].copy())
    ext, stuck = ref.stuck_windows(xy, win, 2 * world.robot.radius_m)
    for r in (res, slow):
        assert r.steps == n and r.collisions == int(hits.sum())
        assert_array_equal(r.collision_xy, xy[hits])
        assert_array_equal(r.window_extent_m, ext)
        assert r.stuck_windows == stuck and r.n_windows == n // win
        assert_array_equal(r.final_pose[:2], xy[-1])
        assert r.coverage.sum() == n
    assert_array_equal(res.coverage, slow.coverage)
    # the coverage grid is the arena's free grid
    _, _, free = world.arena.free_grid(world.robot.radius_m, 0.05)
    assert_array_equal(res.reachable, free)
    cx = np.floor((xy[:, 0] - res.extent[0]) / 0.05).astype(int)
    cy = np.floor((xy[:, 1] - res.extent[2]) / 0.05).astype(int)
    counts = np.zeros_like(res.coverage)
    np.add.at(counts, (cy, cx), 1)
    assert_array_equal(res.coverage, counts)
    assert res.collisions_per_10k == pytest.approx(1e4 * res.collisions / n)
    visited = (counts > 0) & free
    assert res.coverage_fraction == pytest.approx(visited.sum() / free.sum())


def test_recovery_random_controller_matches_twin(world):
    pose = start_poses(world, 1, seed=9)[0]
    res = recovery_run(world, RandomController(), pose, 3000, seed=1, window_steps=1000)
    xy, hits = ref.positions(world, RandomController(), pose, 3000, make_states(1, 1)[0].copy())
    assert res.collisions == hits.sum()
    assert_array_equal(res.window_extent_m, ref.stuck_windows(xy, 1000, 0.17)[0])


def test_stuck_detection(world):
    pose = start_poses(world, 1, seed=1, margin=0.3)[0]
    n = 6000
    spin = recovery_run(world, Spinner(), pose, n)
    shuttle = recovery_run(world, Shuttle(), pose, n)
    moving = recovery_run(world, Avoider(), pose, n)
    assert spin.n_windows == shuttle.n_windows == moving.n_windows == 3
    assert spin.stuck_windows == 3 and spin.collisions == 0 and spin.stuck_fraction == 1.0
    assert shuttle.stuck_windows == 3
    assert moving.stuck_windows == 0
    assert moving.coverage_fraction > 10 * spin.coverage_fraction
    assert spin.window_extent_m.max() == 0.0
    assert moving.summary()["stuck_windows"] == 0.0
    # pressed against a wall is stuck too
    wall = recovery_run(world, ForwardController(), pose, n)
    assert wall.stuck_windows >= 2 and wall.collisions > n // 2
    assert wall.collision_xy.shape == (wall.collisions, 2)
    capped = recovery_run(world, ForwardController(), pose, n, collision_cap=10)
    assert capped.collisions == wall.collisions and capped.collision_xy.shape == (10, 2)
    assert_array_equal(capped.collision_xy, wall.collision_xy[:10])


def test_recovery_validation(world):
    pose = start_poses(world, 1, seed=0)[0]
    with pytest.raises(ValueError, match="n_steps"):
        recovery_run(world, ForwardController(), pose, -1)
    with pytest.raises(ValueError, match="grid_cell_m"):
        recovery_run(world, ForwardController(), pose, 10, grid_cell_m=0.0)
    with pytest.raises(ValueError, match="not free"):
        recovery_run(world, ForwardController(), (-9.0, -9.0, 0.0), 10)
    res = recovery_run(world, ForwardController(), pose, 0)
    assert res.steps == 0 and res.collisions_per_10k == 0.0 and res.n_windows == 0
    assert np.isnan(res.stuck_fraction)


def test_bench_entry(world):
    from qlwr.bench import BENCHMARKS
    from qlwr.control.bench import bench_lwr_controller

    assert BENCHMARKS["lwr_controller_steps_per_s"] is bench_lwr_controller
    threads = numba.get_num_threads()
    rate = bench_lwr_controller(world, scale=0.01)
    assert rate > 1000.0
    assert numba.get_num_threads() == threads
