"""The simulator kernels against their NumPy twins, on random and nasty cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qlwr.sim import kernels as K
from qlwr.sim.arena import arena_from_dict, load_arena
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import SensorConfig
from qlwr.sim.world import World

from reference import sim as ref

ARENAS = ["arena1", "arena2", "arena3"]


def square_arena(size: float = 5.0, obstacles=()):
    data = {"wall": {"vertices": [[0, 0], [size, 0], [size, size], [0, size]]}}
    if obstacles:
        data["obstacles"] = [{"vertices": o} for o in obstacles]
    return arena_from_dict(data, "test-square")


def test_point_segment_distance_random_and_degenerate():
    rng = np.random.default_rng(0)
    seg = rng.uniform(-1, 1, (50, 4))
    seg[0, 2:] = seg[0, :2]  # zero-length segment
    for p in rng.uniform(-2, 2, (40, 2)):
        want = ref.point_segment_dist(p, seg)
        got = [math.sqrt(K._point_segment_dist2(p[0], p[1], *row)) for row in seg]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    # endpoints and the segment's interior are at distance 0
    row = seg[1]
    assert K._point_segment_dist2(row[0], row[1], *row) == 0.0
    mid = 0.5 * (row[:2] + row[2:])
    assert K._point_segment_dist2(mid[0], mid[1], *row) < 1e-30


def test_ray_segment_random_against_reference():
    rng = np.random.default_rng(1)
    seg = rng.uniform(-1, 1, (60, 4))
    for _ in range(60):
        o = rng.uniform(-1, 1, 2)
        a = rng.uniform(-np.pi, np.pi)
        u = np.array([math.cos(a), math.sin(a)])
        want = ref.ray_segment_t(o, u, seg)
        got = np.array([K._ray_segment_t(o[0], o[1], u[0], u[1], *row) for row in seg])
        finite = np.isfinite(want)
        np.testing.assert_array_equal(np.isfinite(got), finite)
        np.testing.assert_allclose(got[finite], want[finite], rtol=1e-9)


@pytest.mark.parametrize(
    ("row", "origin", "direction", "expected"),
    [
        ((1.0, -1.0, 1.0, 1.0), (0.0, 0.0), (1.0, 0.0), 1.0),  # perpendicular
        ((1.0, 0.0, 2.0, 1.0), (0.0, 0.0), (1.0, 0.0), 1.0),  # hits the endpoint
        ((0.0, 1.0, 2.0, 1.0), (0.0, 0.0), (1.0, 0.0), np.inf),  # parallel
        ((1.0, 0.0, 2.0, 0.0), (0.0, 0.0), (1.0, 0.0), np.inf),  # collinear: grazes
        ((-2.0, -1.0, -2.0, 1.0), (0.0, 0.0), (1.0, 0.0), np.inf),  # behind
        ((1.0, 0.5, 1.0, 2.0), (0.0, 0.0), (1.0, 0.0), np.inf),  # misses beside
    ],
)
def test_ray_segment_degenerate_cases(row, origin, direction, expected):
    t = K._ray_segment_t(*origin, *direction, *row)
    assert t == expected


def test_cast_ray_picks_closest_and_respects_length():
    seg = np.array([[3.0, -1, 3, 1], [1.0, -1, 1, 1], [2.0, -1, 2, 1]])
    assert K._cast_ray(0.0, 0.0, 1.0, 0.0, seg, 5.0) == (1.0, 1)
    assert K._cast_ray(0.0, 0.0, 1.0, 0.0, seg, 0.5) == (np.inf, -1)


def test_segment_segment_distance_against_reference():
    rng = np.random.default_rng(2)
    seg = rng.uniform(-1, 1, (30, 4))
    for _ in range(20):
        p, q = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        want = ref.segment_segment_dist(p, q, seg)
        got = np.sqrt([K._segment_segment_dist2(*p, *q, *row) for row in seg])
        np.testing.assert_allclose(got, want, atol=2e-3)
    # crossing, touching at an endpoint, collinear overlap
    assert K._segment_segment_dist2(0, 0, 1, 1, 0, 1, 1, 0) == 0.0
    assert K._segment_segment_dist2(0, 0, 1, 0, 1, 0, 2, 5) == 0.0
    assert K._segment_segment_dist2(0, 0, 2, 0, 1, 0, 3, 0) == 0.0
    assert K._segment_segment_dist2(0, 0, 1, 0, 0, 1, 1, 1) == pytest.approx(1.0)


def test_contact_time_against_reference():
    rng = np.random.default_rng(3)
    r = 0.085
    checked = 0
    while checked < 40:
        row = rng.uniform(0, 1, 4)
        p = rng.uniform(-0.5, 1.5, 2)
        if ref.point_segment_dist(p, row[None])[0] <= r:
            continue
        d = rng.uniform(-0.6, 0.6, 2)
        want = ref.contact_time(p, d, r, row)
        got = K._contact_time(p[0], p[1], d[0], d[1], r, *row)
        if want > 1.0:
            assert got > 1.0
        else:
            assert got == pytest.approx(want, abs=1e-9)
        checked += 1


def test_contact_time_face_endpoint_and_tangent():
    r = 0.1
    # head-on into a vertical wall at x = 1: touches when x = 0.9
    assert K._contact_time(0.0, 0.0, 2.0, 0.0, r, 1.0, -1.0, 1.0, 1.0) == pytest.approx(0.45)
    # into the end of a horizontal segment starting at (1, 0)
    assert K._contact_time(0.0, 0.0, 2.0, 0.0, r, 1.0, 0.0, 2.0, 0.0) == pytest.approx(0.45)
    # already touching
    assert K._contact_time(0.9, 0.0, 0.1, 0.0, r, 1.0, -1.0, 1.0, 1.0) == 0.0
    # moving parallel at exactly the radius never touches
    assert K._contact_time(0.0, 0.2, 1.0, 0.0, r, 0.0, 0.0, 1.0, 0.0) > 1.0


def _move_both(world, pose, dist):
    bumps = np.zeros(world.sensors.n_bump)
    p = np.array(pose, dtype=np.float64)
    c = K._move(world.arrays, p, dist, 0.0, bumps)
    want_pose, want_c, want_b = ref.move(
        pose, dist, world.arena.segments, world.params, np.radians(world.sensors.bump_angles_deg)
    )
    return (p, bool(c), bumps), (np.array(want_pose), want_c, want_b)


def test_move_head_on_wall_extracts_to_tangent():
    world = World(square_arena(), RobotConfig(forward_m=0.05))
    r = world.robot.radius_m
    (p, c, bumps), (wp, wc, wb) = _move_both(world, (5.0 - r - 0.02, 2.5, 0.0), 0.05)
    assert c and wc
    assert p[0] == pytest.approx(5.0 - r, abs=1e-12)
    np.testing.assert_allclose(p, wp, atol=1e-9)
    np.testing.assert_array_equal(bumps, [0, 1, 0, 0])  # the front switch
    np.testing.assert_array_equal(bumps, wb)


def test_move_backwards_presses_back_switch():
    world = World(square_arena(), RobotConfig(backup_m=0.05))
    r = world.robot.radius_m
    (p, c, bumps), (wp, _, wb) = _move_both(world, (5.0 - r - 0.02, 2.5, math.pi), -0.05)
    assert c
    np.testing.assert_array_equal(bumps, [0, 0, 0, 1])
    np.testing.assert_allclose(p, wp, atol=1e-9)
    np.testing.assert_array_equal(bumps, wb)


def test_move_into_corner_returns_to_old_pose():
    # Two walls hit at once (the corner) -> old pose, bump pressed.
    world = World(square_arena(), RobotConfig(forward_m=0.05))
    r = world.robot.radius_m
    start = (5.0 - r - 0.01, 5.0 - r - 0.01, math.pi / 4)
    (p, c, bumps), (wp, wc, wb) = _move_both(world, start, 0.05)
    assert c and wc
    np.testing.assert_array_equal(p, start)
    np.testing.assert_allclose(wp, start)
    assert bumps.sum() >= 1
    np.testing.assert_array_equal(bumps, wb)


def test_move_sliding_along_tangent_wall_is_free():
    world = World(square_arena(), RobotConfig(forward_m=0.05))
    r = world.robot.radius_m
    start = (5.0 - r, 2.5, math.pi / 2)  # touching the right wall, heading along it
    (p, c, _), _ = _move_both(world, start, 0.05)
    assert not c
    assert p[1] == pytest.approx(2.55)


@pytest.mark.parametrize("name", ARENAS)
def test_move_random_against_reference(name):
    world = World(load_arena(name), RobotConfig(forward_m=0.03, backup_m=0.03))
    rng = np.random.default_rng(4)
    r = world.robot.radius_m
    # Start poses close to walls, where collisions happen.
    poses = world.arena.sample_free_poses(rng, 400, r)
    clear = world.arena.clearance(poses[:, :2])
    poses = poses[clear < r + 0.03][:25]
    assert len(poses) >= 10
    n_coll = 0
    for pose in poses:
        for dist in (0.03, -0.03):
            (p, c, bumps), (wp, wc, wb) = _move_both(world, tuple(pose), dist)
            assert c == wc
            np.testing.assert_allclose(p, wp, atol=1e-7)
            np.testing.assert_array_equal(bumps, wb)
            n_coll += c
    assert n_coll >= 5


def _scan(world, pose):
    out = np.zeros(world.n_obs)
    scratch = world.new_scratch()
    rng = np.zeros(4, dtype=np.uint64)
    K._ir_scan(world.arrays, np.asarray(pose, dtype=np.float64), rng, out, scratch)
    return out[: world.sensors.n_ir], scratch[: world.sensors.n_rays].copy()


@pytest.mark.parametrize("name", ARENAS)
def test_ir_scan_against_reference(name):
    world = World(load_arena(name))
    rng = np.random.default_rng(5)
    poses = world.arena.sample_free_poses(rng, 60, world.robot.radius_m)
    for pose in poses:
        got, got_t = _scan(world, pose)
        want, want_t = ref.ir_scan(
            pose,
            world.arena.segments,
            world.arena.reflectivity,
            world.sensors,
            world.robot.radius_m,
        )
        np.testing.assert_array_equal(np.isfinite(got_t), np.isfinite(want_t))
        np.testing.assert_allclose(
            got_t[np.isfinite(got_t)], want_t[np.isfinite(want_t)], rtol=1e-9
        )
        np.testing.assert_array_equal(got, want)


def test_ir_calibration_at_10_20_40_cm_and_open_space():
    world = World(square_arena(20.0))
    sensor = world.sensors.ir[0]
    mount = math.radians(sensor.mount_deg)
    r = world.robot.radius_m
    readings = []
    for dist in (0.10, 0.20, 0.40):
        # Point the front-left sensor straight at the right wall from `dist` away.
        theta = -math.radians(sensor.direction_deg)
        sx = r * math.cos(mount + theta)
        x = 20.0 - dist - sx
        y = 10.0 - r * math.sin(mount + theta)
        got, _ = _scan(world, (x, y, theta))
        readings.append(got[0])
    assert 150 <= readings[0] <= 240
    assert 35 <= readings[1] <= 65
    assert 8 <= readings[2] <= 20
    assert readings[0] > readings[1] > readings[2]
    # In the middle of a 20 m square nothing is within 2 m: every sensor reads 0.
    got, t = _scan(world, (10.0, 10.0, 0.3))
    np.testing.assert_array_equal(got, 0.0)
    assert not np.isfinite(t).any()


def test_reflectivity_scales_return():
    base = {"wall": {"vertices": [[0, 0], [20, 0], [20, 20], [0, 20]]}}
    dim = {**base, "reflectivity": 0.25}
    sensors = SensorConfig(ir_integer=False)
    pose = (19.5, 10.0, 0.0)
    bright, _ = _scan(World(arena_from_dict(base, "bright"), sensors=sensors), pose)
    dark, _ = _scan(World(arena_from_dict(dim, "dark"), sensors=sensors), pose)
    np.testing.assert_allclose(dark[:2], 0.25 * bright[:2], rtol=1e-12)


@pytest.mark.parametrize("name", ARENAS)
def test_step_against_reference(name):
    world = World(load_arena(name))
    rng = np.random.default_rng(6)
    r = world.robot.radius_m
    poses = world.arena.sample_free_poses(rng, 30, r)
    robot = world.new_robot(np.zeros(4, dtype=np.uint64))
    p, obs = robot.pose, robot.obs
    for pose in poses:
        p[:] = pose
        want_pose = tuple(pose)
        for _ in range(25):
            action = int(rng.integers(4))
            obs[:] = 0.0
            c = K.step_robot(world.arrays, robot, action)
            want_pose, want_obs, want_c = ref.step(
                want_pose,
                action,
                world.arena.segments,
                world.arena.reflectivity,
                world.params,
                world.sensors,
            )
            assert bool(c) == want_c
            np.testing.assert_allclose(p, want_pose, atol=1e-7)
            np.testing.assert_array_equal(obs, want_obs)
            want_pose = tuple(p)  # resynchronise away from sub-tolerance differences


@pytest.mark.parametrize("name", ARENAS)
def test_is_free_against_reference(name):
    arena = load_arena(name)
    rng = np.random.default_rng(7)
    xmin, ymin, xmax, ymax = arena.bounds
    pts = rng.uniform([xmin - 0.2, ymin - 0.2], [xmax + 0.2, ymax + 0.2], (400, 2))
    got = np.array([K._is_free(x, y, 0.085, arena.segments) for x, y in pts])
    want = np.array([ref.is_free(x, y, 0.085, arena.segments) for x, y in pts])
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(got, arena.is_free(pts, 0.085))
    assert got.any() and not got.all()


@pytest.mark.parametrize("name", ARENAS)
def test_cached_candidate_lists_never_change_readings(name):
    """Scans reusing the candidate lists along a random walk equal fresh full scans."""
    world = World(load_arena(name), RobotConfig(forward_m=0.01, turn_rad=0.05))
    rng = np.random.default_rng(8)
    robot = world.new_robot(np.zeros(4, dtype=np.uint64))
    robot.pose[:] = world.arena.sample_free_poses(rng, 1, world.robot.radius_m)[0]
    pose, obs, scratch = robot.pose, robot.obs, robot.scratch
    rebuilt = 0
    for _ in range(3000):
        before = scratch[2 * world.sensors.n_rays : 2 * world.sensors.n_rays + 3].copy()
        K.step_robot(world.arrays, robot, int(rng.integers(4)))
        after = scratch[2 * world.sensors.n_rays : 2 * world.sensors.n_rays + 3]
        rebuilt += not np.array_equal(before, after)
        fresh, fresh_t = _scan(world, pose)
        np.testing.assert_array_equal(obs[: world.sensors.n_ir], fresh)
        np.testing.assert_array_equal(scratch[: world.sensors.n_rays], fresh_t)
    assert 20 < rebuilt < 2000  # the lists were both reused and refreshed (8 cm, 16 deg)
