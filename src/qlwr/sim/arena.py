"""Arenas: walls and obstacles as line segments, loaded from TOML files.

An arena is one outer wall polygon (the robot lives inside it) and any number
of obstacle polygons inside the wall (the robot lives outside them).  Both are
stored as simple, counter-clockwise polygons and flattened into one
``(N, 4)`` array of line segments ``x1, y1, x2, y2`` in metres, which is what
the ray-casting and collision kernels consume.  There is no functional
difference between wall segments and obstacle segments.

Arena files are TOML; see ``docs/arena-format.md`` for the format.  Three
arenas ship with the package (``arena1``, ``arena2``, ``arena3``) and load by
name::

    >>> from qlwr.sim.arena import load_arena
    >>> arena = load_arena("arena1")
    >>> arena.segments.shape[1]
    4

As in the original simulator, every arena is rotated clockwise by
``rotate_deg`` (5 degrees in the shipped arenas) about the centre of the wall's
bounding box after validation.  The rotation only changes coordinates: all
geometry in this module and in the kernels uses general segment math.

This module holds the :class:`Arena` type, its construction and the loading of
arena files; the checks live in :mod:`qlwr.sim.arena_check` and the vectorised
geometry in :mod:`qlwr.sim.geometry`.
"""

from __future__ import annotations

import functools
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.sim.arena_check import (
    PACKAGE_PREFIX,
    ArenaError,
    check_arena_data,
    check_free_space,
    source_label,
)
from qlwr.sim.geometry import (
    as_points,
    ccw,
    crossing_counts,
    polygon_edges,
    rotate_clockwise,
    segment_distances_min,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "ROBOT_RADIUS",
    "Arena",
    "ArenaError",
    "arena_from_dict",
    "list_arenas",
    "load_arena",
]

#: Radius of the TJ Pro robot in metres; used for the "is there free space" check.
ROBOT_RADIUS: float = 0.085

_PACKAGE = "qlwr.arenas"


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.ascontiguousarray(arr)
    arr.flags.writeable = False
    return arr


# --------------------------------------------------------------------------------------
# Arena
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, repr=False)
class Arena:
    """An immutable, validated arena: one wall polygon plus obstacle polygons.

    Build one with :func:`load_arena` or :func:`arena_from_dict`; the constructor
    itself does no validation.  All coordinates are in metres and already
    rotated by ``rotate_deg`` (clockwise about the wall's bounding-box centre).
    All arrays are read-only.

    Attributes
    ----------
    name : str
        Arena name (the file stem unless the file sets ``name``).
    source : str
        Where the arena came from: a file path, or ``"package:<name>"`` for a
        shipped arena.
    description : str
        Free-text description from the file (may be empty).
    rotate_deg : float
        Clockwise rotation that was applied, in degrees.
    wall : ndarray, shape (V, 2)
        Wall polygon vertices, counter-clockwise.
    obstacles : tuple of ndarray, each shape (V_i, 2)
        Obstacle polygon vertices, counter-clockwise, in file order.
    segments : ndarray, shape (N, 4)
        C-contiguous float64 ``x1, y1, x2, y2`` for every edge: wall edges
        first, then each obstacle's edges in order.  Edge ``k`` of a polygon
        joins vertex ``k`` to vertex ``k + 1`` (wrapping).
    reflectivity : ndarray, shape (N,)
        IR reflectivity of each segment (float64, > 0).
    segment_owner : ndarray, shape (N,)
        int64 owner of each segment: ``-1`` for the wall, ``i`` for obstacle ``i``.
    """

    name: str
    source: str
    description: str
    rotate_deg: float
    wall: np.ndarray
    obstacles: tuple[np.ndarray, ...]
    segments: np.ndarray
    reflectivity: np.ndarray
    segment_owner: np.ndarray

    def __repr__(self) -> str:
        return (
            f"Arena(name={self.name!r}, source={self.source!r}, rotate_deg={self.rotate_deg:g}, "
            f"n_segments={self.n_segments}, n_obstacles={len(self.obstacles)})"
        )

    # ---------------------------------------------------------------- properties

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box ``(xmin, ymin, xmax, ymax)`` of the (rotated) wall, in metres."""
        lo = self.wall.min(axis=0)
        hi = self.wall.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    @property
    def n_segments(self) -> int:
        """Number of line segments (wall edges plus obstacle edges)."""
        return int(self.segments.shape[0])

    # ---------------------------------------------------------------- queries

    def contains(self, points: Any) -> np.ndarray:
        """Whether points lie inside the wall and outside every obstacle.

        Parameters
        ----------
        points : array_like, shape (M, 2) or (2,)
            Query points in metres.

        Returns
        -------
        ndarray of bool, shape (M,) (or scalar shape for a single point)
            Even-odd (crossing-rule) test against all segments at once.  Points
            exactly on a segment may go either way.
        """
        pts, lead = as_points(points)
        # Obstacles are disjoint and strictly inside the wall, so the parity of
        # crossings over *all* segments is odd exactly in free space.
        inside = (crossing_counts(pts, self.segments) % 2) == 1
        return inside.reshape(lead)

    def clearance(self, points: Any) -> np.ndarray:
        """Minimum Euclidean distance from each point to any wall or obstacle segment.

        Parameters
        ----------
        points : array_like, shape (M, 2) or (2,)
            Query points in metres.

        Returns
        -------
        ndarray of float64, shape (M,)
            Distance in metres (also defined for points outside free space).
        """
        pts, lead = as_points(points)
        return segment_distances_min(pts, self.segments).reshape(lead)

    def is_free(self, points: Any, radius: float) -> np.ndarray:
        """Whether a disc of ``radius`` centred at each point fits in free space.

        Parameters
        ----------
        points : array_like, shape (M, 2) or (2,)
            Disc centres in metres.
        radius : float
            Disc radius in metres (the robot radius is :data:`ROBOT_RADIUS`).

        Returns
        -------
        ndarray of bool, shape (M,)
            ``contains(points) & (clearance(points) >= radius)``.
        """
        pts, lead = as_points(points)
        ok = self.contains(pts)
        if np.any(ok):
            ok[ok] = segment_distances_min(pts[ok], self.segments) >= radius
        return ok.reshape(lead)

    def sample_free_poses(
        self,
        rng: np.random.Generator,
        n: int,
        radius: float,
        margin: float = 0.0,
    ) -> np.ndarray:
        """Draw robot poses uniformly over the free space.

        Positions are drawn uniformly over the wall's bounding box and rejected
        unless a disc of ``radius + margin`` fits there (vectorised, in
        batches).  Headings are uniform in ``[-pi, pi)``.  The result depends
        only on the state of ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of randomness.
        n : int
            Number of poses (>= 0).
        radius : float
            Robot radius in metres (>= 0).
        margin : float, optional
            Extra clearance in metres required on top of ``radius`` (>= 0).

        Returns
        -------
        ndarray, shape (n, 3)
            Columns ``x, y, theta`` (metres, metres, radians).

        Raises
        ------
        ValueError
            If ``n``, ``radius`` or ``margin`` is invalid.
        ArenaError
            If no (or too few) free poses are found after many tries.
        """
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"radius must be finite and >= 0, got {radius}")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise ValueError(f"margin must be finite and >= 0, got {margin}")
        need = radius + margin
        xmin, ymin, xmax, ymax = self.bounds
        lo = np.array([xmin, ymin])
        hi = np.array([xmax, ymax])
        out = np.empty((n, 3), dtype=np.float64)
        have = 0
        drawn = 0
        max_draws = 1_000_000 + 1000 * n
        while have < n:
            batch = max(1024, 2 * (n - have))
            xy = rng.uniform(lo, hi, size=(batch, 2))
            drawn += batch
            good = xy[self.is_free(xy, need)][: n - have]
            k = len(good)
            out[have : have + k, :2] = good
            out[have : have + k, 2] = rng.uniform(-math.pi, math.pi, size=k)
            have += k
            if have < n and drawn >= max_draws:
                raise ArenaError(
                    source_label(self.source),
                    "sample_free_poses",
                    f"found only {have} of {n} free poses after {drawn} tries with "
                    f"radius {radius} m + margin {margin} m",
                    "an arena with room for a disc of that size",
                )
        return out

    def corner_angles(self) -> np.ndarray:
        """Interior angle at every polygon vertex, as seen from free space.

        For wall vertices this is the polygon's interior angle; for obstacle
        vertices it is 360 degrees minus the obstacle's interior angle.  Small
        values are acute traps (wedges the robot can drive into); values above
        180 are convex corners that stick out into free space.

        Returns
        -------
        ndarray, shape (K, 3)
            Columns ``x, y, angle_deg``; wall vertices first, then each
            obstacle's vertices, in the same order as :attr:`wall` and
            :attr:`obstacles`.
        """
        rows = []
        for poly, from_inside in [(self.wall, True), *((o, False) for o in self.obstacles)]:
            prev = np.roll(poly, 1, axis=0) - poly
            nxt = np.roll(poly, -1, axis=0) - poly
            # ccw polygon: interior angle is the ccw sweep from the next edge to the previous.
            cross = nxt[:, 0] * prev[:, 1] - nxt[:, 1] * prev[:, 0]
            dot = nxt[:, 0] * prev[:, 0] + nxt[:, 1] * prev[:, 1]
            interior = np.degrees(np.arctan2(cross, dot)) % 360.0
            ang = interior if from_inside else 360.0 - interior
            rows.append(np.column_stack([poly, ang]))
        return np.vstack(rows)

    def free_grid(
        self, radius: float, resolution: float = 0.02
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample free space on a regular grid covering the wall's bounding box.

        Parameters
        ----------
        radius : float
            Required clearance in metres.
        resolution : float, optional
            Grid spacing in metres (cell centres are sampled).

        Returns
        -------
        xs : ndarray, shape (nx,)
            Cell-centre x coordinates.
        ys : ndarray, shape (ny,)
            Cell-centre y coordinates.
        free : ndarray of bool, shape (ny, nx)
            ``free[j, i]`` is ``is_free((xs[i], ys[j]), radius)``.
        """
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"resolution must be finite and > 0, got {resolution}")
        xmin, ymin, xmax, ymax = self.bounds
        nx = max(1, math.ceil((xmax - xmin) / resolution))
        ny = max(1, math.ceil((ymax - ymin) / resolution))
        xs = xmin + (np.arange(nx) + 0.5) * resolution
        ys = ymin + (np.arange(ny) + 0.5) * resolution
        gx, gy = np.meshgrid(xs, ys)
        free = self.is_free(np.column_stack([gx.ravel(), gy.ravel()]), radius)
        return xs, ys, free.reshape(ny, nx)

    def free_area(self, radius: float, resolution: float = 0.02) -> float:
        """Approximate area (m^2) reachable by the centre of a disc of ``radius``.

        Parameters
        ----------
        radius : float
            Required clearance in metres (0 gives the free floor area).
        resolution : float, optional
            Grid spacing in metres.

        Returns
        -------
        float
            Number of free grid cells times ``resolution ** 2``.
        """
        _, _, free = self.free_grid(radius, resolution)
        return float(np.count_nonzero(free)) * resolution * resolution


def arena_from_dict(data: Mapping[str, Any], source: str) -> Arena:
    """Validate a parsed arena description and build an :class:`Arena`.

    This is the validator behind :func:`load_arena`; the mapping has the same
    structure as an arena TOML file (see ``docs/arena-format.md``).

    Parameters
    ----------
    data : mapping
        Parsed arena description (``tomllib.load`` output or an equivalent dict).
    source : str
        Where the description came from: a file path, or ``"package:<name>"``
        for shipped arenas.  Used in error messages, as :attr:`Arena.source`,
        and (its stem) as the default name.

    Returns
    -------
    Arena
        The validated arena, rotated clockwise by ``rotate_deg``.

    Raises
    ------
    ArenaError
        If anything is invalid; the message names the arena, the field and what
        was expected.
    """
    spec = check_arena_data(data, source)

    # Orientation, then rotation (rotation preserves orientation).
    wall = ccw(spec.wall)
    obstacles = [ccw(o) for o in spec.obstacles]
    lo = wall.min(axis=0)
    hi = wall.max(axis=0)
    centre = 0.5 * (lo + hi)
    wall = rotate_clockwise(wall, spec.rotate_deg, centre)
    obstacles = [rotate_clockwise(o, spec.rotate_deg, centre) for o in obstacles]

    polys = [wall, *obstacles]
    segments = np.vstack([polygon_edges(p) for p in polys])
    owner = np.concatenate(
        [np.full(len(p), k - 1, dtype=np.int64) for k, p in enumerate(polys)]
    ).astype(np.int64)
    refls = [spec.wall_reflectivity, *spec.obstacle_reflectivity]
    refl = np.concatenate(
        [np.full(len(p), r, dtype=np.float64) for p, r in zip(polys, refls, strict=True)]
    )

    arena = Arena(
        name=spec.name,
        source=str(source),
        description=spec.description,
        rotate_deg=spec.rotate_deg,
        wall=_readonly(wall),
        obstacles=tuple(_readonly(o) for o in obstacles),
        segments=_readonly(segments.astype(np.float64)),
        reflectivity=_readonly(refl),
        segment_owner=_readonly(owner),
    )
    check_free_space(arena, ROBOT_RADIUS)
    return arena


# --------------------------------------------------------------------------------------
# Loading
# --------------------------------------------------------------------------------------


def list_arenas() -> list[str]:
    """Names of the arenas shipped with the package, sorted.

    Returns
    -------
    list of str
        E.g. ``["arena1", "arena2", "arena3"]``.
    """
    root = resources.files(_PACKAGE)
    return sorted(p.name[: -len(".toml")] for p in root.iterdir() if p.name.endswith(".toml"))


def _parse_toml(text: str, where: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ArenaError(where, "TOML syntax", str(exc), "a valid TOML document") from None


@functools.cache
def _load_shipped(name: str) -> Arena:
    res = resources.files(_PACKAGE) / f"{name}.toml"
    text = res.read_text(encoding="utf-8")
    source = f"{PACKAGE_PREFIX}{name}"
    return arena_from_dict(_parse_toml(text, source_label(source)), source)


def load_arena(name_or_path: str | os.PathLike[str]) -> Arena:
    """Load a shipped arena by name, or any arena TOML file by path.

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A shipped arena name (see :func:`list_arenas`; shipped names take
        precedence) or the path of a ``.toml`` arena file.

    Returns
    -------
    Arena
        The validated arena.  Shipped arenas are cached (arenas are immutable),
        files are re-read on every call.

    Raises
    ------
    ArenaError
        If the name is neither a shipped arena nor an existing file (the
        message lists the shipped names), or if the file is invalid.
    """
    if isinstance(name_or_path, str) and name_or_path in list_arenas():
        return _load_shipped(name_or_path)
    path = Path(os.fspath(name_or_path))
    if not path.is_file():
        raise ArenaError(
            f"arena {os.fspath(name_or_path)!r}",
            "name_or_path",
            "not a shipped arena name and no such file",
            "one of the shipped arenas (" + ", ".join(list_arenas()) + ") or the path of an "
            "existing .toml arena file",
        )
    where = source_label(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ArenaError(where, "(file)", f"cannot read file: {exc}", "a UTF-8 text file") from None
    return arena_from_dict(_parse_toml(text, where), str(path))
