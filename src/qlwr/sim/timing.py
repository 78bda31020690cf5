"""Timing loops over the simulator's private kernels, for ``qlwr bench --profile``.

Each loop calls one kernel of :mod:`qlwr.sim.kernels` unchanged over recorded inputs
(poses), so :mod:`qlwr.profile` can time the part of a step that kernel does.
They compute nothing of their own; what they return only keeps the calls from being
optimised away. Like the kernels they time, they run without reference counting
(``jit_step``), so what they measure is what the step costs.
"""

from __future__ import annotations

from qlwr._numba import jit_step
from qlwr.sim import kernels as _k


@jit_step
def time_rebuilds(world, poses, scratch):
    for t in range(poses.shape[0]):
        _k._scan_candidates(world, poses[t, 0], poses[t, 1], poses[t, 2], scratch)


@jit_step
def time_scans(world, poses, rng, out, scratch):
    acc = 0.0
    for t in range(poses.shape[0]):
        _k._ir_scan(world, poses[t], rng, out, scratch)
        acc += out[0]
    return acc
