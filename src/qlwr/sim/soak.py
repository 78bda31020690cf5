"""Soak testing: drive a robot for a long time and check after every step that it is
neither inside an obstacle nor outside the arena (the thesis' first simulator let
robots escape, 3.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qlwr._numba import jit_step
from qlwr.sim import kernels
from qlwr.sim.placement import random_pose
from qlwr.sim.rng import make_state, rand_int, rand_uniform
from qlwr.sim.robot import P_RADIUS
from qlwr.sim.world import World


@jit_step
def _soak(world, robot, n_steps, forward_prob, tol, out):
    """Random actions (forward with probability ``forward_prob``, else uniform) for
    ``n_steps``; ``out`` receives violations, collisions and the minimum clearance."""
    seg = world.seg
    pose = robot.pose
    rng = robot.rng
    r = world.params[P_RADIUS]
    violations = 0
    collisions = 0
    min_clear2 = np.inf
    for _ in range(n_steps):
        a = 0 if rand_uniform(rng) < forward_prob else rand_int(rng, 4)
        collisions += kernels.step_robot(world, robot, a)
        x = pose[0]
        y = pose[1]
        for i in range(seg.shape[0]):
            d2 = kernels._point_segment_dist2(x, y, seg[i, 0], seg[i, 1], seg[i, 2], seg[i, 3])
            if d2 < min_clear2:
                min_clear2 = d2
        if not kernels._is_free(x, y, r - tol, seg):
            violations += 1
    out[0] = violations
    out[1] = collisions
    out[2] = math.sqrt(min_clear2)


@dataclass(frozen=True)
class SoakResult:
    """Outcome of :func:`soak`."""

    steps: int
    violations: int  # steps that ended with the body overlapping a wall or outside
    collisions: int
    min_clearance_m: float  # closest the centre came to any segment


def soak(
    world: World,
    n_steps: int,
    pose: tuple[float, float, float] | None = None,
    forward_prob: float = 0.0,
    seed: int = 0,
    tol_m: float = 1e-7,
) -> SoakResult:
    """Drive one robot for ``n_steps`` and count steps that end in a bad pose.

    Parameters
    ----------
    world
        Arena, robot and sensors.
    n_steps
        Steps to run.
    pose
        Start pose; a random free pose when ``None``.
    forward_prob
        Probability of forcing a forward action (pushes into corners and wedges).
    seed
        Generator seed.
    tol_m
        Penetration allowed before a pose counts as a violation, in metres.
    """
    robot = world.new_robot(make_state(seed))
    if pose is None:
        robot.pose[:] = random_pose(world, robot.rng)
    else:
        robot.pose[:] = pose  # as given: a soak may start from a deliberately bad pose
    out = np.zeros(3)
    _soak(world.arrays, robot, int(n_steps), float(forward_prob), float(tol_m), out)
    return SoakResult(int(n_steps), int(out[0]), int(out[1]), float(out[2]))
