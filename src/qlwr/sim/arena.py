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
"""

from __future__ import annotations

import functools
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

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
_PACKAGE_PREFIX = "package:"

_TOP_KEYS = ("name", "description", "rotate_deg", "reflectivity", "wall", "obstacles")
_WALL_KEYS = ("vertices", "reflectivity")
_OBSTACLE_KEYS = ("name", "vertices", "reflectivity")

# Points per chunk times segments per chunk kept below this many elements, so the
# (M, N) temporaries of the vectorised kernels stay a few tens of MB at most.
_CHUNK_ELEMENTS = 1 << 20
# Grid used to check that the robot fits somewhere (metres); coarsened for huge arenas.
_FREE_CHECK_RESOLUTION = 0.02
_FREE_CHECK_MAX_POINTS = 4_000_000


class ArenaError(ValueError):
    """An arena file or arena description is invalid.

    The message always names the arena (the file path, or ``arena1 (shipped)``
    for a shipped arena), the offending field (for example
    ``obstacles[2].vertices``) and what was expected::

        arena file /tmp/x.toml: obstacles[1].vertices: polygon is
        self-intersecting (edges 0 and 2 cross); expected a simple polygon

    Parameters
    ----------
    where : str
        Human-readable name of the arena (``"arena file /tmp/x.toml"``).
    field : str
        Dotted path of the offending field, e.g. ``"wall.vertices"``.
    problem : str
        What is wrong.
    expected : str
        What was expected instead.

    Attributes
    ----------
    where, field, problem, expected : str
        The parts of the message, for programmatic use.
    """

    def __init__(self, where: str, field: str, problem: str, expected: str) -> None:
        self.where = where
        self.field = field
        self.problem = problem
        self.expected = expected
        super().__init__(f"{where}: {field}: {problem}; expected {expected}")

    def __reduce__(self):
        # Rebuilt from its parts, so that it crosses a process boundary as itself.
        return (type(self), (self.where, self.field, self.problem, self.expected))


# --------------------------------------------------------------------------------------
# Geometry kernels (vectorised numpy, no assumption about slopes or orientation)
# --------------------------------------------------------------------------------------


def _as_points(points: Any) -> tuple[np.ndarray, tuple[int, ...]]:
    """Return ``points`` as a C-contiguous (M, 2) float64 array and the leading shape."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"points must have shape (M, 2) or (2,), got {arr.shape}")
    lead = arr.shape[:-1]
    return np.ascontiguousarray(arr.reshape(-1, 2)), lead


def _point_chunks(n_points: int, n_segments: int) -> range:
    step = max(1, _CHUNK_ELEMENTS // max(1, n_segments))
    return range(0, n_points, step)


def _crossing_counts(pts: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Number of segments crossed by a ray from each point towards +x (crossing rule).

    Uses the half-open convention ``(y1 > py) != (y2 > py)`` so that a ray
    through a vertex is counted once.
    """
    out = np.empty(len(pts), dtype=np.int64)
    if len(segs) == 0:
        out[:] = 0
        return out
    x1, y1, x2, y2 = (segs[:, k][None, :] for k in range(4))
    dy = y2 - y1
    safe_dy = np.where(dy == 0.0, 1.0, dy)
    step = max(1, _CHUNK_ELEMENTS // len(segs))
    for s in range(0, len(pts), step):
        px = pts[s : s + step, 0:1]
        py = pts[s : s + step, 1:2]
        straddle = (y1 > py) != (y2 > py)
        x_cross = x1 + (py - y1) * (x2 - x1) / safe_dy
        out[s : s + step] = np.count_nonzero(straddle & (px < x_cross), axis=1)
    return out


def _segment_distances_min(pts: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Minimum Euclidean distance from each point to any of the segments."""
    out = np.full(len(pts), np.inf)
    if len(segs) == 0:
        return out
    ax = segs[:, 0][None, :]
    ay = segs[:, 1][None, :]
    dx = (segs[:, 2] - segs[:, 0])[None, :]
    dy = (segs[:, 3] - segs[:, 1])[None, :]
    len2 = dx * dx + dy * dy
    inv_len2 = np.where(len2 > 0.0, 1.0 / np.where(len2 > 0.0, len2, 1.0), 0.0)
    step = max(1, _CHUNK_ELEMENTS // len(segs))
    for s in range(0, len(pts), step):
        px = pts[s : s + step, 0:1]
        py = pts[s : s + step, 1:2]
        t = np.clip(((px - ax) * dx + (py - ay) * dy) * inv_len2, 0.0, 1.0)
        ex = px - (ax + t * dx)
        ey = py - (ay + t * dy)
        out[s : s + step] = np.sqrt(np.min(ex * ex + ey * ey, axis=1))
    return out


def _polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """(V, 4) edges ``x1, y1, x2, y2`` of a closed polygon; edge k joins vertex k and k+1."""
    nxt = np.roll(vertices, -1, axis=0)
    return np.hstack([vertices, nxt])


def _signed_area(vertices: np.ndarray) -> float:
    x = vertices[:, 0]
    y = vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _orient_sign(
    ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray, px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    """Sign (-1, 0, +1) of the turn a->b->p, with a tolerance relative to the lengths."""
    cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    scale = np.hypot(bx - ax, by - ay) * np.hypot(px - ax, py - ay)
    tol = 1e-12 * scale + 1e-18
    return np.where(cross > tol, 1, np.where(cross < -tol, -1, 0))


def _segments_intersect(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairwise intersection test of closed segments (touching counts).

    Parameters
    ----------
    a : ndarray, shape (Na, 4)
    b : ndarray, shape (Nb, 4)

    Returns
    -------
    hit : ndarray of bool, shape (Na, Nb)
        Segments share at least one point.
    proper : ndarray of bool, shape (Na, Nb)
        Segments cross at a single interior point of both.
    """
    a1x, a1y, a2x, a2y = (a[:, k][:, None] for k in range(4))
    b1x, b1y, b2x, b2y = (b[:, k][None, :] for k in range(4))
    s1 = _orient_sign(b1x, b1y, b2x, b2y, a1x, a1y)
    s2 = _orient_sign(b1x, b1y, b2x, b2y, a2x, a2y)
    s3 = _orient_sign(a1x, a1y, a2x, a2y, b1x, b1y)
    s4 = _orient_sign(a1x, a1y, a2x, a2y, b2x, b2y)
    collinear = (s1 == 0) & (s2 == 0) & (s3 == 0) & (s4 == 0)
    # Collinear: overlap iff the projections on both axes overlap.
    ox = np.minimum(np.maximum(a1x, a2x), np.maximum(b1x, b2x)) >= np.maximum(
        np.minimum(a1x, a2x), np.minimum(b1x, b2x)
    )
    oy = np.minimum(np.maximum(a1y, a2y), np.maximum(b1y, b2y)) >= np.maximum(
        np.minimum(a1y, a2y), np.minimum(b1y, b2y)
    )
    hit = (s1 * s2 <= 0) & (s3 * s4 <= 0) & (~collinear | (ox & oy))
    proper = (s1 * s2 < 0) & (s3 * s4 < 0)
    return hit, proper


def _points_in_polygon(pts: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test."""
    return (_crossing_counts(pts, _polygon_edges(vertices)) % 2) == 1


def _rotate_clockwise(points: np.ndarray, deg: float, centre: np.ndarray) -> np.ndarray:
    """Rotate ``points`` clockwise by ``deg`` degrees about ``centre``."""
    if deg == 0.0:
        return points.copy()
    th = math.radians(deg)
    c, s = math.cos(th), math.sin(th)
    d = points - centre
    out = np.empty_like(points)
    out[:, 0] = centre[0] + c * d[:, 0] + s * d[:, 1]
    out[:, 1] = centre[1] - s * d[:, 0] + c * d[:, 1]
    return out


def _ccw(vertices: np.ndarray) -> np.ndarray:
    """Return the polygon counter-clockwise, keeping the first vertex first."""
    if _signed_area(vertices) < 0.0:
        return np.concatenate([vertices[:1], vertices[:0:-1]])
    return vertices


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
        pts, lead = _as_points(points)
        # Obstacles are disjoint and strictly inside the wall, so the parity of
        # crossings over *all* segments is odd exactly in free space.
        inside = (_crossing_counts(pts, self.segments) % 2) == 1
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
        pts, lead = _as_points(points)
        return _segment_distances_min(pts, self.segments).reshape(lead)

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
        pts, lead = _as_points(points)
        ok = self.contains(pts)
        if np.any(ok):
            ok[ok] = _segment_distances_min(pts[ok], self.segments) >= radius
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
                    _where(self.source),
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


# --------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------


def _where(source: str) -> str:
    """How error messages name an arena: its file path, or ``<name> (shipped)``."""
    if source.startswith(_PACKAGE_PREFIX):
        return f"arena {source[len(_PACKAGE_PREFIX) :]} (shipped)"
    return f"arena file {source}"


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(
        x, (bool, np.bool_)
    )


def _type_name(x: Any) -> str:
    if isinstance(x, bool):
        return f"boolean {str(x).lower()}"
    if isinstance(x, str):
        return f"string {x!r}"
    if isinstance(x, Mapping):
        return "table"
    if isinstance(x, (list, tuple)):
        return "array"
    return f"{type(x).__name__} {x!r}"


class _Validator:
    """Collects the context needed to produce uniform error messages."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.where = _where(source)

    def fail(self, field: str, problem: str, expected: str) -> ArenaError:
        return ArenaError(self.where, field, problem, expected)

    def check_keys(self, table: Mapping[str, Any], allowed: Sequence[str], field: str) -> None:
        for key in table:
            if key not in allowed:
                raise self.fail(
                    f"{field}.{key}" if field else str(key),
                    f"unknown key {key!r}" + (f" in {field}" if field else ""),
                    "only the keys " + ", ".join(allowed),
                )

    def number(self, value: Any, field: str, what: str) -> float:
        if not _is_number(value):
            raise self.fail(field, f"got {_type_name(value)}", what)
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(field, f"value is not finite ({x})", what)
        return x

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"got {_type_name(value)}", "a string")
        return value

    def reflectivity(self, value: Any, field: str) -> float:
        what = "a finite number > 0 (IR reflectivity, 1.0 = white)"
        x = self.number(value, field, what)
        if x <= 0.0:
            raise self.fail(field, f"reflectivity is {x}", what)
        return x

    def polygon(self, value: Any, field: str) -> np.ndarray:
        """Check a vertex list and return it as a (V, 2) array in file order."""
        pair_msg = "an array of [x, y] number pairs in metres, e.g. [[0.0, 0.0], [5.0, 0.0], ...]"
        if isinstance(value, np.ndarray):
            value = list(value) if value.ndim > 0 else value.item()
        if not isinstance(value, (list, tuple)):
            raise self.fail(field, f"got {_type_name(value)}", pair_msg)
        coords = []
        for k, v in enumerate(value):
            if isinstance(v, np.ndarray):
                v = v.tolist()
            if not isinstance(v, (list, tuple)) or len(v) != 2:
                raise self.fail(f"{field}[{k}]", f"got {_type_name(v)}", pair_msg)
            for c in v:
                if not _is_number(c):
                    raise self.fail(f"{field}[{k}]", f"coordinate is {_type_name(c)}", pair_msg)
            x, y = float(v[0]), float(v[1])
            if not (math.isfinite(x) and math.isfinite(y)):
                raise self.fail(
                    f"{field}[{k}]",
                    f"coordinate is not finite ([{x}, {y}])",
                    "finite coordinates in metres",
                )
            coords.append((x, y))
        n = len(coords)
        if n < 3:
            raise self.fail(
                field, f"polygon has {n} vertices", "at least 3 vertices (a closed polygon)"
            )
        verts = np.array(coords, dtype=np.float64)
        scale = max(1.0, float(np.max(np.abs(verts))))
        tol = 1e-9 * scale
        if np.hypot(*(verts[0] - verts[-1])) <= tol:
            raise self.fail(
                field,
                f"the last vertex (index {n - 1}) repeats the first",
                "each corner listed once; do not repeat the first vertex "
                "(polygons are closed automatically)",
            )
        edge_len = np.hypot(*(np.roll(verts, -1, axis=0) - verts).T)
        short = np.flatnonzero(edge_len <= tol)
        if len(short):
            k = int(short[0])
            raise self.fail(
                field,
                f"vertices {k} and {(k + 1) % n} are the same point (zero-length edge {k})",
                "distinct consecutive vertices",
            )
        centred = verts - verts.mean(axis=0)
        sv = np.linalg.svd(centred, compute_uv=False)
        if sv[-1] <= 1e-9 * max(sv[0], 1e-300):
            raise self.fail(
                field,
                "polygon is degenerate (all vertices are collinear, zero area)",
                "a polygon with non-zero area",
            )
        self._check_simple(verts, field)
        return verts

    def _check_simple(self, verts: np.ndarray, field: str) -> None:
        n = len(verts)
        edges = _polygon_edges(verts)
        hit, proper = _segments_intersect(edges, edges)
        i_idx, j_idx = np.triu_indices(n, k=1)
        adjacent = (j_idx == i_idx + 1) | ((i_idx == 0) & (j_idx == n - 1))
        bad = hit[i_idx, j_idx] & ~adjacent
        if np.any(bad):
            first = int(np.flatnonzero(bad)[0])
            i, j = int(i_idx[first]), int(j_idx[first])
            how = "cross" if proper[i, j] else "touch"
            raise self.fail(
                field,
                f"polygon is self-intersecting (edges {i} and {j} {how})",
                "a simple polygon (edges meet only at shared corners)",
            )
        # Adjacent edges share a corner; they must not fold back onto each other.
        prev = np.roll(verts, 1, axis=0) - verts
        nxt = np.roll(verts, -1, axis=0) - verts
        cross = prev[:, 0] * nxt[:, 1] - prev[:, 1] * nxt[:, 0]
        dot = np.sum(prev * nxt, axis=1)
        lens = np.hypot(*prev.T) * np.hypot(*nxt.T)
        fold = (np.abs(cross) <= 1e-12 * lens) & (dot > 0.0)
        if np.any(fold):
            k = int(np.flatnonzero(fold)[0])
            raise self.fail(
                field,
                f"polygon is self-intersecting (edges {(k - 1) % n} and {k} overlap: "
                f"the outline doubles back at vertex {k})",
                "a simple polygon (edges meet only at shared corners)",
            )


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
    v = _Validator(str(source))
    if not isinstance(data, Mapping):
        raise v.fail("(top level)", f"got {_type_name(data)}", "a table of arena keys")
    v.check_keys(data, _TOP_KEYS, "")

    default_name = (
        source[len(_PACKAGE_PREFIX) :]
        if source.startswith(_PACKAGE_PREFIX)
        else Path(source).stem or str(source)
    )
    name = v.string(data.get("name", default_name), "name")
    if not name.strip():
        raise v.fail("name", "name is empty", "a non-empty string")
    description = v.string(data.get("description", ""), "description")
    rotate_deg = v.number(
        data.get("rotate_deg", 0.0), "rotate_deg", "a finite number of degrees (clockwise)"
    )
    default_refl = v.reflectivity(data.get("reflectivity", 1.0), "reflectivity")

    if "wall" not in data:
        raise v.fail("wall", "missing [wall] table", "a [wall] table with vertices = [[x, y], ...]")
    wall_tab = data["wall"]
    if not isinstance(wall_tab, Mapping):
        raise v.fail("wall", f"got {_type_name(wall_tab)}", "a [wall] table")
    v.check_keys(wall_tab, _WALL_KEYS, "wall")
    if "vertices" not in wall_tab:
        raise v.fail("wall.vertices", "missing", "vertices = [[x, y], ...] in the [wall] table")
    wall = v.polygon(wall_tab["vertices"], "wall.vertices")
    wall_refl = v.reflectivity(wall_tab.get("reflectivity", default_refl), "wall.reflectivity")

    obs_list = data.get("obstacles", [])
    if not isinstance(obs_list, (list, tuple)):
        raise v.fail(
            "obstacles",
            f"got {_type_name(obs_list)}",
            "an array of tables, each written as [[obstacles]]",
        )
    obstacles: list[np.ndarray] = []
    obs_refl: list[float] = []
    for i, tab in enumerate(obs_list):
        f = f"obstacles[{i}]"
        if not isinstance(tab, Mapping):
            raise v.fail(f, f"got {_type_name(tab)}", "a table written as [[obstacles]]")
        v.check_keys(tab, _OBSTACLE_KEYS, f)
        if "name" in tab:
            v.string(tab["name"], f"{f}.name")
        if "vertices" not in tab:
            raise v.fail(f"{f}.vertices", "missing", "vertices = [[x, y], ...] in every obstacle")
        obstacles.append(v.polygon(tab["vertices"], f"{f}.vertices"))
        obs_refl.append(v.reflectivity(tab.get("reflectivity", default_refl), f"{f}.reflectivity"))

    _check_layout(v, wall, obstacles)

    # Orientation, then rotation (rotation preserves orientation).
    wall = _ccw(wall)
    obstacles = [_ccw(o) for o in obstacles]
    lo = wall.min(axis=0)
    hi = wall.max(axis=0)
    centre = 0.5 * (lo + hi)
    wall = _rotate_clockwise(wall, rotate_deg, centre)
    obstacles = [_rotate_clockwise(o, rotate_deg, centre) for o in obstacles]

    polys = [wall, *obstacles]
    segments = np.vstack([_polygon_edges(p) for p in polys])
    owner = np.concatenate(
        [np.full(len(p), k - 1, dtype=np.int64) for k, p in enumerate(polys)]
    ).astype(np.int64)
    refls = [wall_refl, *obs_refl]
    refl = np.concatenate(
        [np.full(len(p), r, dtype=np.float64) for p, r in zip(polys, refls, strict=True)]
    )

    arena = Arena(
        name=name,
        source=str(source),
        description=description,
        rotate_deg=rotate_deg,
        wall=_readonly(wall),
        obstacles=tuple(_readonly(o) for o in obstacles),
        segments=_readonly(segments.astype(np.float64)),
        reflectivity=_readonly(refl),
        segment_owner=_readonly(owner),
    )
    _check_free_space(v, arena)
    return arena


def _check_layout(v: _Validator, wall: np.ndarray, obstacles: list[np.ndarray]) -> None:
    """Obstacles strictly inside the wall, and pairwise disjoint (not touching)."""
    wall_edges = _polygon_edges(wall)
    edges = [_polygon_edges(o) for o in obstacles]
    for i, (obs, e) in enumerate(zip(obstacles, edges, strict=True)):
        f = f"obstacles[{i}].vertices"
        hit, _ = _segments_intersect(e, wall_edges)
        if np.any(hit):
            a, b = np.argwhere(hit)[0]
            raise v.fail(
                f,
                f"obstacle edge {a} touches or crosses wall edge {b}",
                "every obstacle strictly inside the wall, not touching it "
                "(model attached blocks as part of the wall polygon)",
            )
        outside = np.flatnonzero(~_points_in_polygon(obs, wall))
        if len(outside):
            k = int(outside[0])
            x, y = obs[k]
            raise v.fail(
                f,
                f"vertex {k} ({x:g}, {y:g}) is outside the wall",
                "every obstacle strictly inside the wall polygon",
            )
    for j in range(len(obstacles)):
        for i in range(j):
            f = f"obstacles[{j}].vertices"
            hit, _ = _segments_intersect(edges[j], edges[i])
            if np.any(hit):
                a, b = np.argwhere(hit)[0]
                raise v.fail(
                    f,
                    f"obstacle overlaps or touches obstacles[{i}] (edge {a} meets edge {b} "
                    f"of obstacles[{i}])",
                    "obstacles that neither overlap nor touch (merge touching obstacles "
                    "into one polygon)",
                )
            if _points_in_polygon(obstacles[j][:1], obstacles[i])[0]:
                raise v.fail(
                    f,
                    f"obstacle lies inside obstacles[{i}]",
                    "obstacles that neither overlap nor touch",
                )
            if _points_in_polygon(obstacles[i][:1], obstacles[j])[0]:
                raise v.fail(
                    f,
                    f"obstacle encloses obstacles[{i}]",
                    "obstacles that neither overlap nor touch",
                )


def _check_free_space(v: _Validator, arena: Arena) -> None:
    """Grid search for at least one point where the robot fits; stop at the first."""
    xmin, ymin, xmax, ymax = arena.bounds
    res = max(
        _FREE_CHECK_RESOLUTION,
        math.sqrt((xmax - xmin) * (ymax - ymin) / _FREE_CHECK_MAX_POINTS),
    )
    xs = np.arange(xmin + 0.5 * res, xmax, res)
    ys = np.arange(ymin + 0.5 * res, ymax, res)
    if len(xs) and len(ys):
        rows = max(1, _CHUNK_ELEMENTS // (len(xs) * max(1, arena.n_segments)))
        # Visit rows from the middle outwards: free space is usually found at once.
        order = np.argsort(np.abs(np.arange(len(ys)) - len(ys) / 2), kind="stable")
        for s in range(0, len(order), rows):
            gy, gx = np.meshgrid(ys[order[s : s + rows]], xs, indexing="ij")
            pts = np.column_stack([gx.ravel(), gy.ravel()])
            if np.any(arena.is_free(pts, ROBOT_RADIUS)):
                return
    raise v.fail(
        "wall/obstacles",
        f"no free space for the robot: no point has clearance >= {ROBOT_RADIUS} m from "
        f"every segment (searched a {res:g} m grid)",
        f"room somewhere for a robot of radius {ROBOT_RADIUS} m",
    )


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
    source = f"{_PACKAGE_PREFIX}{name}"
    return arena_from_dict(_parse_toml(text, _where(source)), source)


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
    where = _where(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ArenaError(where, "(file)", f"cannot read file: {exc}", "a UTF-8 text file") from None
    return arena_from_dict(_parse_toml(text, where), str(path))
