"""Soak testing: drive a robot for a long time and check after every step that it is
neither inside an obstacle nor outside the arena (the thesis' first simulator let
robots escape, 3.3)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qlwr._numba import jit
from qlwr.sim import kernels as K
from qlwr.sim.rng import _randint, _uniform, make_state
from qlwr.sim.world import World


@jit
def _soak(
    pose,
    n_steps,
    forward_prob,
    tol,
    seg,
    refl,
    seg_aux,
    grid,
    grid_start,
    grid_items,
    s_origin,
    s_dir,
    s_cone,
    ray_start,
    ray_dir,
    bump_dir,
    params,
    rng,
    scratch,
    out,
):
    """Random actions (forward with probability ``forward_prob``, else uniform) for
    ``n_steps``; ``out`` receives violations, collisions and the minimum clearance."""
    n_ir = s_origin.shape[0]
    obs = np.zeros(n_ir + bump_dir.shape[0])
    r = params[0]
    violations = 0
    collisions = 0
    min_clear2 = np.inf
    for _ in range(n_steps):
        a = 0 if _uniform(rng) < forward_prob else _randint(rng, 4)
        collisions += K._step(
            pose, a, seg, refl, seg_aux, grid, grid_start, grid_items, s_origin, s_dir,
            s_cone, ray_start, ray_dir, bump_dir, params, rng, obs, scratch,
        )  # fmt: skip
        x = pose[0]
        y = pose[1]
        for i in range(seg.shape[0]):
            d2 = K._point_segment_dist2(x, y, seg[i, 0], seg[i, 1], seg[i, 2], seg[i, 3])
            if d2 < min_clear2:
                min_clear2 = d2
        if not K._is_free(x, y, r - tol, seg):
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
    rng = make_state(seed)
    p = np.zeros(3)
    if pose is None:
        if not K._sample_free_pose(
            rng, world.bounds_array, world.robot.radius_m, world.arena.segments, p
        ):
            raise RuntimeError(f"arena {world.arena.name}: no free pose found")
    else:
        p[:] = pose
    out = np.zeros(3)
    _soak(
        p, int(n_steps), float(forward_prob), float(tol_m), *world.kernel_args(), rng,
        world.new_scratch(), out,
    )  # fmt: skip
    return SoakResult(int(n_steps), int(out[0]), int(out[1]), float(out[2]))
