"""The Python simulator API: single robot, batch, placement, noise and bias."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from qlwr.sim import BatchSimulator, RobotConfig, SensorConfig, Simulator, load_arena
from qlwr.sim.robot import pack_params
from qlwr.sim.sensors import calibration_table


def test_defaults_follow_the_tj_pro():
    robot = RobotConfig()
    assert robot.radius_m == 0.085
    assert robot.forward_step_m == pytest.approx(0.005)
    assert robot.turn_step_rad == pytest.approx(2 * 0.10 * 0.05 / 0.15)
    sensors = SensorConfig()
    assert sensors.n_ir == 4 and sensors.n_bump == 4
    front, side = sensors.ir[0], sensors.ir[-1]
    assert side.n_rays < front.n_rays  # lower side resolution, thesis Fig. 3-2
    p = pack_params(robot, sensors)
    assert p.dtype == np.float64 and p.flags.c_contiguous


def test_calibration_table_is_monotone_and_distinct():
    table = calibration_table()
    readings = [front for _, front, _ in table]
    assert readings[0] == 255.0  # saturated at 5 cm
    assert all(a > b for a, b in itertools.pairwise(readings))
    assert readings[-1] < 1.0  # beyond the rays: about nothing


@pytest.mark.parametrize(
    "kwargs",
    [{"radius_m": 0.0}, {"radius_m": float("nan")}, {"forward_m": 0.2}, {"motion_noise": -1.0}],
)
def test_robot_config_rejects_bad_values(kwargs):
    with pytest.raises(ValueError, match="RobotConfig"):
        RobotConfig(**kwargs)


def test_place_rejects_occupied_and_outside_poses():
    sim = Simulator("arena1", seed=0)
    with pytest.raises(ValueError, match="not free"):
        sim.place(-1.0, -1.0, 0.0)
    x1, y1, x2, y2 = sim.arena.segments[0]
    with pytest.raises(ValueError, match="not free"):
        sim.place((x1 + x2) / 2, (y1 + y2) / 2, 0.0)
    with pytest.raises(ValueError, match="finite"):
        sim.place(float("nan"), 1.0, 0.0)
    with pytest.raises(ValueError, match="action"):
        sim.step(4)


def test_turns_never_move_the_centre():
    sim = Simulator("arena1", seed=0)
    x, y, th = sim.pose
    sim.step(1)
    assert sim.pose[:2] == (x, y)
    assert sim.pose[2] == pytest.approx(
        math.remainder(th + RobotConfig().turn_step_rad, 2 * math.pi)
    )


def test_seeded_reset_is_deterministic():
    a = Simulator("arena2", seed=5)
    b = Simulator("arena2", seed=5)
    assert a.pose == b.pose
    assert a.run_random(5000) == b.run_random(5000)
    assert a.pose == b.pose


def test_batch_matches_single_robots():
    batch = BatchSimulator("arena1", n_robots=6, seed=11)
    singles = [Simulator("arena1", seed=0) for _ in range(6)]
    for sim, pose, state in zip(singles, batch.poses, batch.rng_states, strict=True):
        sim.place(*pose)
        sim.rng_state[:] = state
    rng = np.random.default_rng(0)
    for _ in range(300):
        actions = rng.integers(0, 4, 6)
        obs, collided = batch.step(actions)
        for m, sim in enumerate(singles):
            o, c = sim.step(int(actions[m]))
            np.testing.assert_array_equal(obs[m], o)
            assert bool(collided[m]) == c
    np.testing.assert_array_equal(batch.poses, np.array([s.pose for s in singles]))


def test_batch_rejects_bad_shapes():
    batch = BatchSimulator("arena1", n_robots=3, seed=0)
    with pytest.raises(ValueError, match="actions"):
        batch.step(np.zeros(2, dtype=int))
    with pytest.raises(ValueError, match="actions"):
        batch.step(np.array([0, 1, 9]))
    with pytest.raises(ValueError, match="poses"):
        batch.reset(np.zeros((2, 3)))


def test_wheel_bias_curves_the_path():
    arena = load_arena("arena3")
    free = arena.sample_free_poses(np.random.default_rng(0), 200, 0.085)
    x, y, _ = free[np.argmax(arena.clearance(free[:, :2]))]
    straight = Simulator(arena, seed=0)
    biased = Simulator(arena, robot=RobotConfig(arc_curvature_per_m=2.0), seed=0)
    for sim in (straight, biased):
        sim.place(x, y, 0.0)
        for _ in range(20):
            sim.step(0)
    assert straight.pose[1] == pytest.approx(y) and straight.pose[2] == pytest.approx(0.0)
    assert biased.pose[2] == pytest.approx(2.0 * 20 * 0.005)  # heading turned by kappa * s
    assert biased.pose[1] > y


def test_noise_is_seeded_and_changes_readings():
    noisy = SensorConfig(ir_noise=3.0, ir_integer=False)
    a = Simulator("arena1", sensors=noisy, seed=1)
    b = Simulator("arena1", sensors=noisy, seed=1)
    clean = Simulator("arena1", sensors=SensorConfig(ir_integer=False), seed=1)
    for sim in (a, b, clean):
        sim.place(*a.pose)
    oa, ob, oc = a.sense(), b.sense(), clean.sense()
    np.testing.assert_array_equal(oa, ob)
    assert not np.array_equal(oa, oc)


def test_rays_end_at_hits():
    sim = Simulator("arena1", seed=2)
    rays = sim.rays()
    assert rays.shape == (sim.world.sensors.n_rays, 4)
    lengths = np.hypot(rays[:, 2] - rays[:, 0], rays[:, 3] - rays[:, 1])
    finite = np.isfinite(sim.ray_t)
    np.testing.assert_allclose(lengths[finite], sim.ray_t[finite])
    np.testing.assert_allclose(lengths[~finite], sim.world.sensors.ray_length_m)


@pytest.mark.parametrize("preset", ["default", "thesis-literal"])
@pytest.mark.parametrize("arena", ["arena1", "arena3"])
def test_reference_without_scan_cache_steps_the_same(preset, arena):
    # The reference of `qlwr bench`: every segment listed for every sensor, the lists
    # built once and never rebuilt, and the same readings, bit for bit.
    from qlwr.presets import load_preset
    from qlwr.sim.packed import CACHE_LEN, CACHE_X, CAND_LEN
    from qlwr.sim.world import World

    world = load_preset(preset).world(arena)
    reference = World(world.arena, world.robot, world.sensors, scan_cache=False)
    a, b = Simulator(world, seed=3), Simulator(reference, seed=3)
    assert a.pose == b.pose
    n_rays, n_ir, n_seg = world.sensors.n_rays, world.sensors.n_ir, world.arena.n_segments
    cache = 2 * n_rays
    built_at = b.scratch[cache + CACHE_X]
    rng = np.random.default_rng(1)
    cached_rebuilds = 0
    for _ in range(3000):
        action = int(rng.integers(0, 4))
        before = a.scratch[cache + CACHE_X]
        oa, ca = a.step(action)
        ob, cb = b.step(action)
        cached_rebuilds += a.scratch[cache + CACHE_X] != before
        np.testing.assert_array_equal(oa, ob)
        assert ca == cb and a.pose == b.pose
        if ca:
            a.reset()
            b.reset()
            built_at = b.scratch[cache + CACHE_X]
    rows = cache + CACHE_LEN + np.arange(n_ir) * (1 + CAND_LEN * n_seg)
    assert (b.scratch[rows] == n_seg).all()
    assert b.scratch[cache + CACHE_X] == built_at
    assert cached_rebuilds > 10 and (a.scratch[rows] < n_seg).any()
