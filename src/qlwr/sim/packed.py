"""The packed kernel arguments: a world's arrays and a robot's state, one value each.

Every simulator kernel takes a :class:`WorldArrays` (what never changes while robots
drive: segments, collision grid, sensor geometry, parameters) and a
:class:`RobotState` (what one robot carries from step to step: pose, random stream,
latest observation, scratch). Both are ``typing.NamedTuple`` s of arrays, which numba
passes by value into compiled code and, unlike jitclass or structref, keeps in its
on-disk cache. A batch of robots is a :class:`RobotState` whose arrays have a leading
robot axis; :func:`robot_at` takes robot ``m``'s row of each inside a kernel.

Layout of a robot's ``scratch`` (``R`` rays per scan, ``S`` IR sensors, ``N``
segments; see :func:`qlwr.sim.kernels._ir_scan`):

* ``[0, R)``: each ray's hit distance of the latest scan (``inf``: nothing in range);
* ``[R, 2R)``: the reflectivity of what each ray hit;
* ``[2R, 2R + CACHE_LEN)``: the pose at which the candidate lists were built and a
  valid flag (offsets ``CACHE_X``, ``CACHE_Y``, ``CACHE_THETA``, ``CACHE_VALID``);
* then per sensor a count and up to ``N`` candidate segments of ``CAND_LEN`` floats
  (``x1, y1, x2, y2, reflectivity``);
* then the scan's lanes (``L`` of them, each fan's rays padded to a multiple of
  ``qlwr.sim.sensors.LANES``): each lane's nearest hit, then its reflectivity. The
  real rays' values are copied to ``[0, 2R)`` after each scan.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from qlwr._numba import jit_inline

# Offsets of the scan cache inside the scratch array, after the 2R ray entries.
CACHE_X = 0
CACHE_Y = 1
CACHE_THETA = 2
CACHE_VALID = 3
CACHE_LEN = 4

# Entries of the collision grid's parameter vector (``WorldArrays.grid``).
G_X0 = 0
G_Y0 = 1
G_CELL = 2
G_NX = 3
G_NY = 4
G_MAX_STEP = 5

CAND_LEN = 5
"""Floats per candidate segment of a sensor's list: x1, y1, x2, y2, reflectivity."""


class WorldArrays(NamedTuple):
    """What every simulator kernel reads about the arena, the robot and its sensors."""

    seg: np.ndarray
    """``(N, 4)`` segments ``x1, y1, x2, y2`` in metres."""
    refl: np.ndarray
    """``(N,)`` reflectivity of each segment."""
    seg_aux: np.ndarray
    """``(N, 3)`` each segment's midpoint and half-length (its bounding circle)."""
    grid: np.ndarray
    """Collision grid ``x0, y0, cell, nx, ny, max_step`` (see ``world.build_grid``)."""
    grid_start: np.ndarray
    """CSR offsets of each grid cell's segment list."""
    grid_items: np.ndarray
    """Segment indices of the grid cells' lists."""
    ir_origin: np.ndarray
    """``(S, 2)`` each IR sensor's apex in the robot frame (metres)."""
    ir_dir: np.ndarray
    """``(S, 2)`` each IR sensor's unit direction in the robot frame."""
    ir_cone: np.ndarray
    """``(S, 2)`` cosine and sine of each sensor's half field of view."""
    ray_start: np.ndarray
    """``(S + 1,)`` offsets of each sensor's rays in ``ray_dir``."""
    ray_dir: np.ndarray
    """``(R, 2)`` each ray's unit direction in its sensor's frame."""
    lane_start: np.ndarray
    """``(S + 1,)`` offsets of each sensor's lanes in ``lane_dx``: its rays, then padding
    up to a multiple of ``qlwr.sim.sensors.LANES``."""
    lane_dx: np.ndarray
    """``(L,)`` each lane's ray direction in its sensor's frame, x (0 for padding)."""
    lane_dy: np.ndarray
    """``(L,)`` the same, y (0 for padding: a ray of direction (0, 0) never hits)."""
    bump_dir: np.ndarray
    """``(B, 2)`` each bump switch's centre direction in the robot frame."""
    params: np.ndarray
    """Robot and sensor scalars, indexed by the ``P_*`` constants of ``qlwr.sim.robot``."""


class RobotState(NamedTuple):
    """What one robot (or, with a leading axis, each of a batch) carries between steps."""

    pose: np.ndarray
    """``x, y, theta`` (metres, radians)."""
    rng: np.ndarray
    """The xoshiro state of the simulator's noise (``qlwr.sim.rng``)."""
    obs: np.ndarray
    """The latest observation: IR readings then bump switches."""
    scratch: np.ndarray
    """Work space of the scan: ray hits and the cached candidate lists (see above)."""


@jit_inline
def robot_at(robots, m):
    """Robot ``m`` of a batch: a :class:`RobotState` of views into its rows."""
    return RobotState(robots.pose[m], robots.rng[m], robots.obs[m], robots.scratch[m])
