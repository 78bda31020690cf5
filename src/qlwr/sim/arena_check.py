"""Validation of arena descriptions: every check behind :func:`qlwr.sim.arena.load_arena`.

:func:`check_arena_data` turns a parsed arena file (a mapping with the structure of
the TOML format, ``docs/arena-format.md``) into an :class:`ArenaSpec` of checked
polygons and reflectivities, or raises :class:`ArenaError` naming the arena, the
field and what was expected: unknown keys, wrong types, non-finite numbers, polygons
with too few, repeated or collinear vertices or self-intersections, obstacles that
touch the wall or each other. :func:`check_free_space` runs on the built arena: the
robot must fit somewhere.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from qlwr.sim.geometry import (
    CHUNK_ELEMENTS,
    points_in_polygon,
    polygon_edges,
    segments_intersect,
)

if TYPE_CHECKING:
    from qlwr.sim.arena import Arena

PACKAGE_PREFIX = "package:"
"""Start of the ``source`` of a shipped arena: ``"package:arena1"``."""

_TOP_KEYS = (
    "name",
    "description",
    "rotate_deg",
    "reflectivity",
    "obstacle_corners",
    "wall",
    "obstacles",
)
MAX_VERTICES = 1_000
"""The most vertices of one polygon (the layout checks compare every pair of edges)."""

MAX_EXTENT_M = 20.0
"""The widest arena, in metres (a robot of 8.5 cm radius in rooms of a few metres)."""

_WALL_KEYS = ("vertices", "reflectivity")
_OBSTACLE_KEYS = ("name", "vertices", "reflectivity")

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


def source_label(source: str) -> str:
    """How error messages name an arena: its file path, or ``<name> (shipped)``.

    Parameters
    ----------
    source
        A file path, or ``"package:<name>"`` for a shipped arena.

    Returns
    -------
    str
        ``"arena file <path>"`` or ``"arena <name> (shipped)"``.
    """
    if source.startswith(PACKAGE_PREFIX):
        return f"arena {source[len(PACKAGE_PREFIX) :]} (shipped)"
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
        self.where = source_label(source)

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
        if len(value) > MAX_VERTICES:
            raise self.fail(
                field, f"polygon has {len(value):,} vertices", f"at most {MAX_VERTICES:,} vertices"
            )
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
        edges = polygon_edges(verts)
        hit, proper = segments_intersect(edges, edges)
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


@dataclass(frozen=True)
class ArenaSpec:
    """A checked arena description, before orientation and rotation.

    Attributes
    ----------
    name, description : str
        From the file (the name defaults to the file stem).
    rotate_deg : float
        Clockwise rotation to apply, in degrees.
    wall : ndarray, shape (V, 2)
        Wall vertices in file order.
    obstacles : list of ndarray
        Obstacle vertices in file order.
    wall_reflectivity : float
        IR reflectivity of the wall's segments.
    obstacle_reflectivity : list of float
        IR reflectivity of each obstacle's segments.
    """

    name: str
    description: str
    rotate_deg: float
    wall: np.ndarray
    obstacles: list[np.ndarray]
    wall_reflectivity: float
    obstacle_reflectivity: list[float]


def check_arena_data(data: Mapping[str, Any], source: str) -> ArenaSpec:
    """Check a parsed arena description (see ``docs/arena-format.md``).

    Parameters
    ----------
    data : mapping
        Parsed arena description (``tomllib.load`` output or an equivalent dict).
    source : str
        Where the description came from: a file path, or ``"package:<name>"``
        for shipped arenas; named in error messages, and (its stem) the default name.

    Returns
    -------
    ArenaSpec
        The checked polygons and reflectivities, in file order.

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
        source[len(PACKAGE_PREFIX) :]
        if source.startswith(PACKAGE_PREFIX)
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
    corners = data.get("obstacle_corners")
    if corners is not None and (
        isinstance(corners, bool) or not isinstance(corners, int) or corners < 3
    ):
        raise v.fail(
            "obstacle_corners",
            f"got {corners!r}",
            "an integer of at least 3 (every obstacle must have this many corners)",
        )

    if "wall" not in data:
        raise v.fail("wall", "missing [wall] table", "a [wall] table with vertices = [[x, y], ...]")
    wall_tab = data["wall"]
    if not isinstance(wall_tab, Mapping):
        raise v.fail("wall", f"got {_type_name(wall_tab)}", "a [wall] table")
    v.check_keys(wall_tab, _WALL_KEYS, "wall")
    if "vertices" not in wall_tab:
        raise v.fail("wall.vertices", "missing", "vertices = [[x, y], ...] in the [wall] table")
    wall = v.polygon(wall_tab["vertices"], "wall.vertices")
    extent = float(np.max(np.ptp(wall, axis=0)))
    if extent > MAX_EXTENT_M:
        raise v.fail(
            "wall.vertices",
            f"the arena spans {extent:,.6g} m",
            f"an arena at most {MAX_EXTENT_M:g} m across (its coverage grid and free-space "
            "map grow with its area)",
        )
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
        poly = v.polygon(tab["vertices"], f"{f}.vertices")
        if corners is not None and len(poly) != corners:
            raise v.fail(
                f"{f}.vertices",
                f"the obstacle has {len(poly)} corners",
                f"{corners} corners, as the arena's obstacle_corners requires",
            )
        obstacles.append(poly)
        obs_refl.append(v.reflectivity(tab.get("reflectivity", default_refl), f"{f}.reflectivity"))

    _check_layout(v, wall, obstacles)
    return ArenaSpec(
        name=name,
        description=description,
        rotate_deg=rotate_deg,
        wall=wall,
        obstacles=obstacles,
        wall_reflectivity=wall_refl,
        obstacle_reflectivity=obs_refl,
    )


def _check_layout(v: _Validator, wall: np.ndarray, obstacles: list[np.ndarray]) -> None:
    """Obstacles strictly inside the wall, and pairwise disjoint (not touching)."""
    wall_edges = polygon_edges(wall)
    edges = [polygon_edges(o) for o in obstacles]
    for i, (obs, e) in enumerate(zip(obstacles, edges, strict=True)):
        f = f"obstacles[{i}].vertices"
        hit, _ = segments_intersect(e, wall_edges)
        if np.any(hit):
            a, b = np.argwhere(hit)[0]
            raise v.fail(
                f,
                f"obstacle edge {a} touches or crosses wall edge {b}",
                "every obstacle strictly inside the wall, not touching it "
                "(model attached blocks as part of the wall polygon)",
            )
        outside = np.flatnonzero(~points_in_polygon(obs, wall))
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
            hit, _ = segments_intersect(edges[j], edges[i])
            if np.any(hit):
                a, b = np.argwhere(hit)[0]
                raise v.fail(
                    f,
                    f"obstacle overlaps or touches obstacles[{i}] (edge {a} meets edge {b} "
                    f"of obstacles[{i}])",
                    "obstacles that neither overlap nor touch (merge touching obstacles "
                    "into one polygon)",
                )
            if points_in_polygon(obstacles[j][:1], obstacles[i])[0]:
                raise v.fail(
                    f,
                    f"obstacle lies inside obstacles[{i}]",
                    "obstacles that neither overlap nor touch",
                )
            if points_in_polygon(obstacles[i][:1], obstacles[j])[0]:
                raise v.fail(
                    f,
                    f"obstacle encloses obstacles[{i}]",
                    "obstacles that neither overlap nor touch",
                )


def check_free_space(arena: Arena, radius: float) -> None:
    """Check that a disc of ``radius`` fits somewhere in the arena.

    A grid search that stops at the first free point.

    Parameters
    ----------
    arena
        The built arena.
    radius
        Disc radius in metres (the robot's).

    Raises
    ------
    ArenaError
        If no point of the grid has that clearance.
    """
    xmin, ymin, xmax, ymax = arena.bounds
    res = max(
        _FREE_CHECK_RESOLUTION,
        math.sqrt((xmax - xmin) * (ymax - ymin) / _FREE_CHECK_MAX_POINTS),
    )
    xs = np.arange(xmin + 0.5 * res, xmax, res)
    ys = np.arange(ymin + 0.5 * res, ymax, res)
    if len(xs) and len(ys):
        rows = max(1, CHUNK_ELEMENTS // (len(xs) * max(1, arena.n_segments)))
        # Visit rows from the middle outwards: free space is usually found at once.
        order = np.argsort(np.abs(np.arange(len(ys)) - len(ys) / 2), kind="stable")
        for s in range(0, len(order), rows):
            gy, gx = np.meshgrid(ys[order[s : s + rows]], xs, indexing="ij")
            pts = np.column_stack([gx.ravel(), gy.ravel()])
            if np.any(arena.is_free(pts, radius)):
                return
    raise ArenaError(
        source_label(arena.source),
        "wall/obstacles",
        f"no free space for the robot: no point has clearance >= {radius} m from "
        f"every segment (searched a {res:g} m grid)",
        f"room somewhere for a robot of radius {radius} m",
    )


__all__ = [
    "PACKAGE_PREFIX",
    "ArenaError",
    "ArenaSpec",
    "check_arena_data",
    "check_free_space",
    "source_label",
]
