"""Drawing of the arena, the robot, its IR rays and its trail, with pygame.

One module serves the Gymnasium env's ``rgb_array`` and ``human`` modes, the
``qlwr arenas --png`` command and the interactive viewer. Drawing goes to an
off-screen ``pygame.Surface``, so no display is needed unless a window is asked for.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from qlwr._files import atomic_output, check_png
from qlwr.sim.world import World

BACKGROUND = (250, 250, 246)
WALL = (40, 40, 40)
OBSTACLE_FILL = (170, 170, 178)
ROBOT = (30, 90, 200)
ROBOT_BUMPED = (220, 40, 40)
HEADING = (255, 255, 255)
RAY = (240, 150, 30)
TRAIL = (120, 170, 230)
HEAT_LOW = (255, 230, 90)  # colour of rarely visited coverage cells
HEAT_HIGH = (200, 30, 30)  # colour of the most visited coverage cells


def ray_segments(world: World, pose: np.ndarray, ray_t: np.ndarray) -> np.ndarray:
    """IR rays as ``(R, 4)`` segments from each sensor to its hit (or full length)."""
    sa = world.sensor_arrays
    x, y, th = float(pose[0]), float(pose[1]), float(pose[2])
    c, s = math.cos(th), math.sin(th)
    sensor_of_ray = np.repeat(np.arange(sa.origin.shape[0]), np.diff(sa.ray_start))
    o = sa.origin[sensor_of_ray]
    ox = x + c * o[:, 0] - s * o[:, 1]
    oy = y + s * o[:, 0] + c * o[:, 1]
    base = np.arctan2(sa.direction[:, 1], sa.direction[:, 0])[sensor_of_ray]
    ang = th + base + np.arctan2(sa.ray_dir[:, 1], sa.ray_dir[:, 0])
    t = np.where(np.isfinite(ray_t), ray_t, world.sensors.ray_length_m)
    return np.column_stack([ox, oy, ox + t * np.cos(ang), oy + t * np.sin(ang)])


def coverage_overlay(
    counts: np.ndarray, size: tuple[int, int] | None = None, max_alpha: int = 170
) -> np.ndarray:
    """Colour a grid of visit counts as an RGBA overlay for :meth:`Renderer.draw`.

    Parameters
    ----------
    counts
        ``(rows, cols)`` visit counts on a grid laid over the picture (row 0 at the top).
    size
        ``(width, height)`` of the picture in pixels; each cell is stretched to cover
        its share of it. ``None`` keeps one pixel per cell (:meth:`Renderer.draw`
        stretches an overlay to the view).
    max_alpha
        Opacity of the most visited cell (0..255); unvisited cells stay transparent.

    Returns
    -------
    ndarray of uint8, shape (height, width, 4)
        Log-scaled from :data:`HEAT_LOW` to :data:`HEAT_HIGH`; ``(rows, cols, 4)``
        when ``size`` is ``None``.
    """
    counts = np.asarray(counts, dtype=np.float64)
    if counts.ndim != 2:
        raise ValueError(f"counts: expected a 2-d grid, got shape {counts.shape}")
    top = float(counts.max()) if counts.size else 0.0
    level = np.log1p(counts) / math.log1p(top) if top > 0 else np.zeros_like(counts)
    lo = np.asarray(HEAT_LOW, dtype=np.float64)
    hi = np.asarray(HEAT_HIGH, dtype=np.float64)
    cells = np.empty((*counts.shape, 4), dtype=np.uint8)
    cells[..., :3] = np.rint(lo + level[..., None] * (hi - lo))
    alpha = np.where(counts > 0, 60 + level * (max_alpha - 60), 0.0)
    cells[..., 3] = np.rint(np.clip(alpha, 0, 255))
    if size is None:
        return cells
    w, h = size
    rows = (np.arange(h) * counts.shape[0]) // h
    cols = (np.arange(w) * counts.shape[1]) // w
    return cells[rows][:, cols]


def surface_array(surface) -> np.ndarray:
    """A pygame surface's pixels as a new ``(H, W, 3)`` uint8 array."""
    pg = import_pygame()
    w, h = surface.get_size()
    data = bytearray(pg.image.tobytes(surface, "RGB"))
    return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)


def import_pygame():
    """Import pygame without its start-up banner (the optional import of every drawing)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame

    return pygame


class Renderer:
    """Draws a :class:`~qlwr.sim.world.World` onto a pygame surface.

    Parameters
    ----------
    world
        What to draw.
    size_px
        Width and height of the arena view in pixels.
    window
        Open a display window (``human`` mode) instead of drawing off-screen.
    """

    def __init__(self, world: World, size_px: int = 600, window: bool = False) -> None:
        pg = import_pygame()
        self.pg = pg
        self.world = world
        xmin, ymin, xmax, ymax = world.arena.bounds
        margin = 0.1
        self._x0, self._y0 = xmin - margin, ymin - margin
        span = max(xmax - xmin, ymax - ymin) + 2 * margin
        self.scale = size_px / span  # pixels per metre
        self.size = (size_px, size_px)
        self.window = None
        if window:
            pg.display.init()
            self.window = pg.display.set_mode(self.size)
            pg.display.set_caption(f"qlwr - {world.arena.name}")
            self.clock = pg.time.Clock()
        self.surface = pg.Surface(self.size)
        self._background = self._draw_arena()

    def to_px(self, x: float, y: float) -> tuple[int, int]:
        """Arena metres to pixel coordinates (y grows downwards on screen)."""
        return (
            round((x - self._x0) * self.scale),
            round(self.size[1] - (y - self._y0) * self.scale),
        )

    def to_m(self, px: float, py: float) -> tuple[float, float]:
        """Pixel coordinates to arena metres."""
        return px / self.scale + self._x0, (self.size[1] - py) / self.scale + self._y0

    def to_px_array(self, points: np.ndarray) -> np.ndarray:
        """Arena metres ``(N, 2)`` to unrounded pixel coordinates ``(N, 2)``."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.empty_like(pts)
        out[:, 0] = (pts[:, 0] - self._x0) * self.scale
        out[:, 1] = self.size[1] - (pts[:, 1] - self._y0) * self.scale
        return out

    def _draw_arena(self):
        pg = self.pg
        surf = pg.Surface(self.size)
        surf.fill(BACKGROUND)
        arena = self.world.arena
        wall = [self.to_px(*v) for v in arena.wall]
        outside = pg.Surface(self.size)
        outside.fill(OBSTACLE_FILL)
        pg.draw.polygon(outside, BACKGROUND, wall)
        surf.blit(outside, (0, 0))
        for poly in arena.obstacles:
            pg.draw.polygon(surf, OBSTACLE_FILL, [self.to_px(*v) for v in poly])
        for x1, y1, x2, y2 in arena.segments:
            pg.draw.line(surf, WALL, self.to_px(x1, y1), self.to_px(x2, y2), 2)
        return surf

    def draw(
        self,
        pose: Sequence[float],
        rays: np.ndarray | None = None,
        obs: np.ndarray | None = None,
        trail: Sequence[tuple[float, float]] | None = None,
        heat: np.ndarray | None = None,
        markers: np.ndarray | None = None,
        bumped: bool | None = None,
    ) -> np.ndarray:
        """Draw one frame and return it as an ``(H, W, 3)`` uint8 array.

        Takes the arguments of :meth:`draw_surface`.
        """
        surf = self.draw_surface(pose, rays, obs, trail, heat, markers, bumped)
        return surface_array(surf)

    def draw_surface(
        self,
        pose: Sequence[float],
        rays: np.ndarray | None = None,
        obs: np.ndarray | None = None,
        trail: Sequence[tuple[float, float]] | None = None,
        heat: np.ndarray | None = None,
        markers: np.ndarray | None = None,
        bumped: bool | None = None,
    ):
        """Draw one frame onto :attr:`surface` and return that pygame surface.

        Parameters
        ----------
        pose
            Robot pose ``(x, y, theta)``.
        rays
            ``(R, 4)`` ray segments to draw, or ``None`` to hide them.
        obs
            Observation; a pressed switch (bump entries > 0) flashes the robot red.
        trail
            Past robot positions to draw as a line.
        heat
            Optional ``(H, W, 3)`` uint8 overlay (e.g. coverage) blended over the arena,
            or ``(H, W, 4)`` with a per-pixel alpha (see :func:`coverage_overlay`);
            an overlay of another size than the view is stretched to cover it.
        markers
            Optional ``(M, 2)`` positions to mark (e.g. collision points).
        bumped
            Draw the robot in the bump colour (``True``) or not (``False``);
            ``None`` decides from the switches in ``obs``.
        """
        pg = self.pg
        surf = self.surface
        surf.blit(self._background, (0, 0))
        if heat is not None:
            surf.blit(self._heat_surface(heat), (0, 0))
        if trail is not None and len(trail) > 1:
            points = np.rint(self.to_px_array(np.asarray(trail))).astype(np.int64).tolist()
            pg.draw.lines(surf, TRAIL, False, points, 1)
        if markers is not None:
            for x, y in markers:
                pg.draw.circle(surf, ROBOT_BUMPED, self.to_px(x, y), 3)
        if rays is not None:
            for x1, y1, x2, y2 in rays:
                pg.draw.line(surf, RAY, self.to_px(x1, y1), self.to_px(x2, y2), 1)
        x, y, th = (float(v) for v in pose[:3])
        n_ir = self.world.sensors.n_ir
        if bumped is None:
            bumped = obs is not None and bool(np.any(np.asarray(obs)[n_ir:] > 0))
        r_px = max(2, round(self.world.robot.radius_m * self.scale))
        centre = self.to_px(x, y)
        pg.draw.circle(surf, ROBOT_BUMPED if bumped else ROBOT, centre, r_px)
        r = self.world.robot.radius_m
        pg.draw.line(
            surf, HEADING, centre, self.to_px(x + r * math.cos(th), y + r * math.sin(th)), 2
        )
        if self.window is not None:
            self.window.blit(surf, (0, 0))
        return surf

    def _heat_surface(self, heat: np.ndarray):
        pg = self.pg
        heat = np.asarray(heat, dtype=np.uint8)
        h, w = heat.shape[:2]
        if heat.ndim == 3 and heat.shape[2] == 4:
            overlay = pg.image.frombuffer(np.ascontiguousarray(heat).tobytes(), (w, h), "RGBA")
        else:
            overlay = pg.surfarray.make_surface(np.ascontiguousarray(heat.swapaxes(0, 1)))
            overlay.set_alpha(140)
        if (w, h) != self.size:
            overlay = pg.transform.scale(overlay, self.size)
        return overlay

    def present(self, fps: float | None = None) -> None:
        """Show the latest frame in the window and keep it responsive."""
        if self.window is None:
            return
        self.pg.event.pump()
        self.pg.display.flip()
        if fps:
            self.clock.tick(fps)

    def save_png(self, path: str | os.PathLike) -> None:
        """Save the latest frame as a PNG file, written whole or not at all."""
        with atomic_output(path, "wb") as fh:
            self.pg.image.save(self.surface, fh, "png")

    def close(self) -> None:
        """Close the window, if one was opened."""
        if self.window is not None:
            self.pg.display.quit()
            self.window = None


def draw_png(world: World, path: str | os.PathLike, rays: bool = True, seed: int = 0) -> Path:
    """Draw ``world``'s arena with its robot at a random free pose (drawn from
    ``seed``) and, with ``rays``, the IR rays of that pose, to the PNG ``path`` (which
    must end in ``.png`` and may only replace a PNG image, :func:`qlwr._files.check_png`)."""
    from qlwr.sim.simulator import Simulator

    path = check_png(path, option="path")
    sim = Simulator(world, seed=seed)
    renderer = Renderer(sim.world)
    renderer.draw(sim.robot.pose, sim.rays() if rays else None, sim.robot.obs)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    renderer.save_png(out)
    return out
