"""The robot never ends a step inside an obstacle or outside the arena."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qlwr.sim import RobotConfig, Simulator, World, load_arena
from qlwr.sim.soak import soak

from reference import sim as ref

ARENAS = ["arena1", "arena2", "arena3"]
TOL = 1e-7


def _acute_starts(arena, n: int, rng) -> list[tuple[float, float, float]]:
    """Free poses deep inside the arena's sharpest corners, heading into them."""
    corners = arena.corner_angles()
    acute = corners[corners[:, 2] < 60.0]
    if len(acute) == 0:
        acute = corners[np.argsort(corners[:, 2])[:3]]
    starts = []
    for cx, cy, _ in acute:
        pts = rng.uniform([cx - 0.5, cy - 0.5], [cx + 0.5, cy + 0.5], (20000, 2))
        ok = pts[arena.is_free(pts, 0.085)]
        d = np.hypot(ok[:, 0] - cx, ok[:, 1] - cy)
        for x, y in ok[np.argsort(d)[: max(1, n // len(acute))]]:
            starts.append((float(x), float(y), math.atan2(cy - y, cx - x)))
    return starts


@pytest.mark.parametrize("name", ARENAS)
def test_soak_kernel_matches_reference_check(name):
    """The soak kernel's violation check agrees with the NumPy twin on a short run."""
    world = World(load_arena(name))
    sim = Simulator(world, seed=3)
    r = world.robot.radius_m
    rng = np.random.default_rng(len(name))
    for _ in range(300):
        sim.step(int(rng.integers(4)))
        x, y, _ = sim.pose
        assert ref.is_free(x, y, r - TOL, world.arena.segments)
    res = soak(world, 300, pose=sim.pose, seed=3)
    assert res.violations == 0


@pytest.mark.parametrize("name", ARENAS)
def test_random_soak_in_the_open(name):
    res = soak(World(load_arena(name)), 300_000, seed=1)
    assert res.violations == 0
    assert res.collisions > 0
    assert res.min_clearance_m >= 0.085 - TOL


@pytest.mark.parametrize("name", ARENAS)
def test_soak_deep_in_acute_corners(name):
    world = World(load_arena(name))
    starts = _acute_starts(world.arena, 12, np.random.default_rng(0))
    assert starts
    for i, pose in enumerate(starts):
        res = soak(world, 20_000, pose=pose, forward_prob=0.7, seed=i)
        assert res.violations == 0, pose
        assert res.min_clearance_m >= 0.085 - TOL


@pytest.mark.parametrize("name", ARENAS)
def test_soak_with_long_steps_noise_and_bias(name):
    robot = RobotConfig(
        forward_m=0.06,
        backup_m=0.04,
        motion_noise=0.3,
        turn_noise_rad=0.05,
        arc_curvature_per_m=1.5,
    )
    world = World(load_arena(name), robot)
    res = soak(world, 100_000, forward_prob=0.5, seed=2)
    assert res.violations == 0 and res.collisions > 100


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    arena=st.sampled_from(ARENAS),
    seed=st.integers(0, 2**31),
    actions=st.lists(st.integers(0, 3), min_size=1, max_size=400),
    step=st.floats(0.001, 0.085),
)
def test_any_action_sequence_stays_free(arena, seed, actions, step):
    sim = Simulator(load_arena(arena), robot=RobotConfig(forward_m=step, backup_m=step), seed=seed)
    r = sim.world.robot.radius_m
    seg = sim.arena.segments
    for a in actions:
        sim.step(a)
        x, y, _ = sim.pose
        assert ref.is_free(x, y, r - TOL, seg), (x, y)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), push=st.integers(50, 400))
def test_pushing_into_a_wedge_stays_free(seed, push):
    arena = load_arena("arena1")
    starts = _acute_starts(arena, 6, np.random.default_rng(seed % 1000))
    sim = Simulator(arena, seed=seed)
    rng = np.random.default_rng(seed)
    pose = starts[int(rng.integers(len(starts)))]
    sim.place(*pose)
    for _ in range(push):
        sim.step(0 if rng.random() < 0.8 else int(rng.integers(4)))
        x, y, _ = sim.pose
        assert ref.is_free(x, y, sim.world.robot.radius_m - TOL, arena.segments)


@pytest.mark.long
@pytest.mark.parametrize("name", ARENAS)
def test_long_soak(name):
    world = World(load_arena(name))
    for seed in range(4):
        res = soak(world, 25_000_000, seed=seed, forward_prob=0.3)
        assert res.violations == 0
