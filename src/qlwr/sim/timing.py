"""Timing loops over the simulator's private kernels, for ``qlwr bench --profile``.

Each loop calls one kernel of :mod:`qlwr.sim.kernels` unchanged over recorded inputs
(poses, moves), so :mod:`qlwr.profile` can time the part of a step that kernel does.
They compute nothing of their own; what they return only keeps the calls from being
optimised away.
"""

from __future__ import annotations

import numpy as np

from qlwr._numba import jit
from qlwr.sim import kernels as _k


@jit
def time_moves(world, poses, dists, dthetas, bumps):
    hits = 0
    pose = np.empty(3)
    for t in range(poses.shape[0]):
        for i in range(3):
            pose[i] = poses[t, i]
        hits += _k._move(world, pose, dists[t], dthetas[t], bumps)
    return hits


@jit
def time_rebuilds(world, poses, scratch):
    for t in range(poses.shape[0]):
        _k._scan_candidates(world, poses[t, 0], poses[t, 1], poses[t, 2], scratch)


@jit
def time_scans(world, poses, rng, out, scratch):
    acc = 0.0
    for t in range(poses.shape[0]):
        _k._ir_scan(world, poses[t], rng, out, scratch)
        acc += out[0]
    return acc
