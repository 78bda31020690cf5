"""Everything the kernels need, laid out once as contiguous arrays.

A :class:`World` joins an arena, a robot and its sensors. Its :attr:`World.arrays` is
the :class:`~qlwr.sim.packed.WorldArrays` every simulator kernel takes, so that the
simulator, the batched simulator, the trainer and the evaluation kernels all pass
the same one value; :meth:`World.new_robot` makes the matching
:class:`~qlwr.sim.packed.RobotState`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qlwr.sim.arena import Arena, load_arena
from qlwr.sim.packed import CACHE_LEN, CAND_LEN, G_MAX_STEP, RobotState, WorldArrays
from qlwr.sim.robot import RobotConfig, pack_params
from qlwr.sim.sensors import SensorArrays, SensorConfig, sensor_arrays

GRID_CELL_M = 0.25  # collision-grid cell size in metres


def build_grid(
    segments: np.ndarray, bounds: tuple[float, float, float, float], reach_m: float, cell_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bucket segments into a uniform grid for the collision test.

    Cell ``c`` lists every segment that comes within ``reach_m`` of some point of the
    cell (tested conservatively from the cell centre plus half its diagonal), so a
    robot whose centre is in the cell and which moves at most ``max_step`` can only
    touch listed segments when ``reach_m >= radius + max_step``.

    Returns
    -------
    grid : ndarray of float64, shape (6,)
        ``x0, y0, cell, nx, ny, max_step`` (``max_step`` is filled in by the caller).
    start : ndarray of int64, shape (nx * ny + 1,)
        CSR offsets into ``items``.
    items : ndarray of int64
        Segment indices per cell.
    """
    xmin, ymin, xmax, ymax = bounds
    margin = cell_m
    x0, y0 = xmin - margin, ymin - margin
    nx = math.ceil((xmax + margin - x0) / cell_m)
    ny = math.ceil((ymax + margin - y0) / cell_m)
    cx = x0 + (np.arange(nx) + 0.5) * cell_m
    cy = y0 + (np.arange(ny) + 0.5) * cell_m
    px, py = np.meshgrid(cx, cy)  # (ny, nx): row-major cell index iy * nx + ix
    px = px.ravel()[:, None]
    py = py.ravel()[:, None]
    x1, y1, x2, y2 = (segments[:, k][None, :] for k in range(4))
    ex, ey = x2 - x1, y2 - y1
    ee = np.maximum(ex * ex + ey * ey, 1e-300)
    t = np.clip(((px - x1) * ex + (py - y1) * ey) / ee, 0.0, 1.0)
    d = np.hypot(px - (x1 + t * ex), py - (y1 + t * ey))
    near = d <= reach_m + cell_m * math.sqrt(0.5)
    counts = near.sum(axis=1)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(counts, out=start[1:])
    items = np.nonzero(near)[1].astype(np.int64)
    grid = np.array([x0, y0, cell_m, nx, ny, 0.0])
    return grid, start, np.ascontiguousarray(items)


@dataclass(frozen=True, eq=False)
class World:
    """An arena, a robot and its sensors, as the arrays the kernels read.

    Parameters
    ----------
    arena
        The arena (or its name or path).
    robot
        Robot body and kinematics.
    sensors
        IR and bump sensor configuration.
    scan_cache
        Keep per-sensor candidate segment lists between steps (the default). ``False``
        tests every segment against every sensor on every step: the same readings,
        the reference ``qlwr bench`` measures the cache against.
    """

    arena: Arena
    robot: RobotConfig = field(default_factory=RobotConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    scan_cache: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.arena, Arena):
            object.__setattr__(self, "arena", load_arena(self.arena))
        params = pack_params(self.robot, self.sensors, self.scan_cache)
        max_step = max(self.robot.forward_step_m, self.robot.backup_step_m)
        # Room for translation noise: steps up to twice nominal use the grid.
        max_step *= 2.0
        reach = self.robot.radius_m + max_step + 1e-6
        grid, start, items = build_grid(self.arena.segments, self.arena.bounds, reach, GRID_CELL_M)
        grid[G_MAX_STEP] = max_step
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "grid", grid)
        object.__setattr__(self, "grid_start", start)
        object.__setattr__(self, "grid_items", items)
        object.__setattr__(self, "sensor_arrays", sensor_arrays(self.sensors, self.robot.radius_m))
        object.__setattr__(self, "bounds_array", np.asarray(self.arena.bounds, dtype=np.float64))
        seg = self.arena.segments
        aux = np.column_stack(
            [
                0.5 * (seg[:, 0] + seg[:, 2]),
                0.5 * (seg[:, 1] + seg[:, 3]),
                0.5 * np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]) * (1 + 1e-9) + 1e-12,
            ]
        )
        object.__setattr__(self, "segment_aux", np.ascontiguousarray(aux))
        sa = self.sensor_arrays
        packed = WorldArrays(
            seg=self.arena.segments,
            refl=self.arena.reflectivity,
            seg_aux=self.segment_aux,
            grid=grid,
            grid_start=start,
            grid_items=items,
            ir_origin=sa.origin,
            ir_dir=sa.direction,
            ir_cone=sa.cone,
            ray_start=sa.ray_start,
            ray_dir=sa.ray_dir,
            lane_start=sa.lane_start,
            lane_dx=sa.lane_dx,
            lane_dy=sa.lane_dy,
            bump_dir=sa.bump_dir,
            params=params,
        )
        object.__setattr__(self, "arrays", packed)

    params: np.ndarray = field(init=False, repr=False)
    grid: np.ndarray = field(init=False, repr=False)
    grid_start: np.ndarray = field(init=False, repr=False)
    grid_items: np.ndarray = field(init=False, repr=False)
    sensor_arrays: SensorArrays = field(init=False, repr=False)
    bounds_array: np.ndarray = field(init=False, repr=False)
    segment_aux: np.ndarray = field(init=False, repr=False)
    arrays: WorldArrays = field(init=False, repr=False)
    """Everything the simulator kernels read, as one value."""

    @property
    def n_obs(self) -> int:
        """Length of the observation vector: IR readings then bump switches."""
        return self.sensors.n_ir + self.sensors.n_bump

    @property
    def scratch_size(self) -> int:
        """Length of one robot's scratch array (layout in :mod:`qlwr.sim.packed`)."""
        n_seg = self.arena.n_segments
        # Rays: distance and reflectivity; the cached pose; per sensor a count and up
        # to n_seg candidates; the lanes' distance and reflectivity.
        lists = self.sensors.n_ir * (1 + CAND_LEN * n_seg)
        lanes = 2 * int(self.sensor_arrays.lane_start[-1])
        return 2 * self.sensors.n_rays + CACHE_LEN + lists + lanes

    def new_scratch(self, n_robots: int | None = None) -> np.ndarray:
        """A fresh scratch array for one robot, or ``(n_robots, size)`` for a batch."""
        shape = self.scratch_size if n_robots is None else (n_robots, self.scratch_size)
        return np.zeros(shape)

    def new_robot(self, rng: np.ndarray) -> RobotState:
        """A robot at the origin with the switches released and an empty scan cache.

        Parameters
        ----------
        rng
            Its noise stream: one xoshiro state (``qlwr.sim.rng.make_state``), kept by
            reference so that the caller's array advances; or ``(n, 4)`` states for a
            batch of ``n`` robots.

        Returns
        -------
        RobotState
            Place it with :func:`qlwr.sim.place` before stepping.
        """
        if rng.ndim == 1:
            return RobotState(np.zeros(3), rng, np.zeros(self.n_obs), self.new_scratch())
        n = rng.shape[0]
        return RobotState(np.zeros((n, 3)), rng, np.zeros((n, self.n_obs)), self.new_scratch(n))
