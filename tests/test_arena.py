"""Tests for qlwr.sim.arena: loading, validation, geometry queries and the shipped arenas."""

from __future__ import annotations

import copy
import json
import math
import sys
from collections import deque
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.sim.arena import (
    ROBOT_RADIUS,
    Arena,
    ArenaError,
    arena_from_dict,
    list_arenas,
    load_arena,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SHIPPED = ["arena1", "arena1-quad", "arena2", "arena2-quad", "arena3", "arena3-quad"]


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and math.isnan(v):
            return "nan"
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def to_toml(data: dict[str, Any]) -> str:
    """Serialise the simple nested dicts used in these tests to TOML."""
    lines = []
    for k, v in data.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{k} = {_toml_value(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"\n[{k}]")
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif _is_table_array(v):
            for tab in v:
                lines.append(f"\n[[{k}]]")
                lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in tab.items()]
    return "\n".join(lines) + "\n"


def base() -> dict[str, Any]:
    """A small valid arena: 5 x 5 square wall, a square and a triangle obstacle."""
    return {
        "name": "test",
        "description": "unit-test arena",
        "rotate_deg": 0.0,
        "wall": {"vertices": [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0]]},
        "obstacles": [
            {"name": "box", "vertices": [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]},
            {"name": "tri", "vertices": [[3.0, 3.0], [4.0, 3.0], [3.5, 4.0]], "reflectivity": 0.5},
        ],
    }


def write(tmp_path: Path, data: dict[str, Any], name: str = "custom.toml") -> Path:
    path = tmp_path / name
    path.write_text(to_toml(data), encoding="utf-8")
    return path


def flood_components(free: np.ndarray) -> list[int]:
    """Sizes of the 8-connected components of a boolean grid."""
    label = np.full(free.shape, -1, dtype=np.int64)
    sizes: list[int] = []
    ny, nx = free.shape
    for j0, i0 in zip(*np.nonzero(free), strict=True):
        if label[j0, i0] >= 0:
            continue
        comp = len(sizes)
        label[j0, i0] = comp
        queue = deque([(int(j0), int(i0))])
        count = 0
        while queue:
            j, i = queue.popleft()
            count += 1
            for dj in (-1, 0, 1):
                for di in (-1, 0, 1):
                    jj, ii = j + dj, i + di
                    if 0 <= jj < ny and 0 <= ii < nx and free[jj, ii] and label[jj, ii] < 0:
                        label[jj, ii] = comp
                        queue.append((jj, ii))
        sizes.append(count)
    return sizes


def point_segment_distance(px: float, py: float, s: np.ndarray) -> float:
    x1, y1, x2, y2 = (float(c) for c in s)
    dx, dy = x2 - x1, y2 - y1
    t = ((px - x1) * dx + (py - y1) * dy) / (dx * dx + dy * dy)
    t = min(1.0, max(0.0, t))
    return math.hypot(px - (x1 + t * dx), py - (y1 + t * dy))


def segment_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two non-intersecting segments."""
    return min(
        point_segment_distance(a[0], a[1], b),
        point_segment_distance(a[2], a[3], b),
        point_segment_distance(b[0], b[1], a),
        point_segment_distance(b[2], b[3], a),
    )


def winding_inside(px: float, py: float, poly: np.ndarray) -> bool:
    """Point-in-polygon by summing turning angles (independent of the crossing rule)."""
    total = 0.0
    n = len(poly)
    for k in range(n):
        ax, ay = poly[k][0] - px, poly[k][1] - py
        bx, by = poly[(k + 1) % n][0] - px, poly[(k + 1) % n][1] - py
        total += math.atan2(ax * by - ay * bx, ax * bx + ay * by)
    return abs(total) > math.pi


def signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def rotate_cw(points: np.ndarray, deg: float, centre: np.ndarray) -> np.ndarray:
    th = math.radians(-deg)  # clockwise = negative mathematical angle
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    return (points - centre) @ rot.T + centre


# --------------------------------------------------------------------------------------
# shipped arenas
# --------------------------------------------------------------------------------------


def test_list_arenas() -> None:
    assert list_arenas() == SHIPPED


@pytest.mark.parametrize("name", ["arena1-quad", "arena2-quad", "arena3-quad"])
def test_the_quad_arenas_have_4_cornered_obstacles_and_a_square_wall(name: str) -> None:
    from qlwr.sim.arena_check import check_arena_data

    text = resources.files("qlwr.arenas").joinpath(f"{name}.toml").read_text()
    data = tomllib.loads(text)
    assert data["obstacle_corners"] == 4
    spec = check_arena_data(data, f"package:{name}")
    assert len(spec.wall) == 4 and all(len(o) == 4 for o in spec.obstacles)
    # The declaration is what refuses a triangle: the same file with one is refused.
    data["obstacles"][0]["vertices"] = data["obstacles"][0]["vertices"][:3]
    with pytest.raises(ArenaError, match=r"obstacles\[0\]\.vertices: the obstacle has 3"):
        check_arena_data(data, f"package:{name}")


@pytest.mark.parametrize("name", SHIPPED)
def test_load_shipped(name: str) -> None:
    arena = load_arena(name)
    assert isinstance(arena, Arena)
    assert arena.name == name
    assert arena.source == f"package:{name}"
    assert arena.rotate_deg == 5.0
    assert len(arena.description) > 40
    assert load_arena(name) is arena  # cached
    assert arena.n_segments <= 48
    xmin, ymin, xmax, ymax = arena.bounds
    assert -0.5 < xmin < 0.5 and -0.5 < ymin < 0.5
    assert 4.5 < xmax < 5.5 and 4.5 < ymax < 5.5


@pytest.mark.parametrize("name", SHIPPED)
def test_arrays_layout_and_readonly(name: str) -> None:
    arena = load_arena(name)
    seg = arena.segments
    n = arena.n_segments
    assert seg.shape == (n, 4)
    assert seg.dtype == np.float64
    assert seg.flags.c_contiguous
    assert arena.reflectivity.shape == (n,) and arena.reflectivity.dtype == np.float64
    assert arena.segment_owner.shape == (n,) and arena.segment_owner.dtype == np.int64
    assert np.all(arena.reflectivity > 0)
    arrays = [seg, arena.reflectivity, arena.segment_owner, arena.wall, *arena.obstacles]
    for arr in arrays:
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 0
    # Wall edges first, then each obstacle's edges in order, edge k = vertex k -> k + 1.
    polys = [arena.wall, *arena.obstacles]
    expected = np.vstack([np.hstack([p, np.roll(p, -1, axis=0)]) for p in polys])
    np.testing.assert_array_equal(seg, expected)
    owners = np.concatenate([np.full(len(p), k - 1) for k, p in enumerate(polys)])
    np.testing.assert_array_equal(arena.segment_owner, owners)
    for p in polys:
        assert p.dtype == np.float64 and p.shape[1] == 2
        assert signed_area(p) > 0  # counter-clockwise
    with pytest.raises(AttributeError):
        arena.name = "x"  # type: ignore[misc]


@pytest.mark.parametrize("name", SHIPPED)
def test_free_space_connected(name: str) -> None:
    arena = load_arena(name)
    _, _, free = arena.free_grid(ROBOT_RADIUS, 0.02)
    sizes = flood_components(free)
    assert len(sizes) == 1, f"{name}: free space splits into components of sizes {sizes}"
    assert sizes[0] * 0.02**2 > 10.0  # m^2 reachable by the robot centre


def test_arena1_acute_traps() -> None:
    angles = load_arena("arena1").corner_angles()[:, 2]
    traps = angles[(angles >= 18.0) & (angles <= 32.0)]
    assert len(traps) >= 2
    assert angles.min() >= 18.0  # nothing so sharp that it is invisible to the grid


def test_arena1_narrow_passages() -> None:
    arena = load_arena("arena1")
    seg, owner = arena.segments, arena.segment_owner
    gaps: dict[tuple[int, int], tuple[float, np.ndarray, np.ndarray]] = {}
    for i in range(len(seg)):
        for j in range(i + 1, len(seg)):
            if owner[i] == owner[j]:
                continue
            key = (int(owner[i]), int(owner[j]))
            g = segment_distance(seg[i], seg[j])
            if key not in gaps or g < gaps[key][0]:
                gaps[key] = (g, seg[i], seg[j])
    passages = [k for k, (g, _, _) in gaps.items() if 0.20 <= g <= 0.27]
    assert len(passages) >= 2, gaps
    assert any(-1 in k for k in passages)  # one between an obstacle and the wall
    assert any(-1 not in k for k in passages)  # one between two obstacles
    for k in passages:
        # The robot fits between the two owners: the middle of the gap is free space.
        _, a, b = gaps[k]
        ends_a = [a[:2], a[2:]]
        ends_b = [b[:2], b[2:]]
        best = min(
            ((p, q) for p in ends_a for q in ends_b),
            key=lambda pq: np.hypot(*(pq[0] - pq[1])),
        )
        # Closest points: project the nearer endpoints onto the other segment.
        pts = []
        for p, s in ((best[0], b), (best[1], a)):
            d = s[2:] - s[:2]
            t = np.clip(np.dot(p - s[:2], d) / np.dot(d, d), 0.0, 1.0)
            pts.append((p, s[:2] + t * d))
        p, q = min(pts, key=lambda pq: np.hypot(*(pq[0] - pq[1])))
        mid = 0.5 * (p + q)
        assert arena.is_free(mid[None, :], ROBOT_RADIUS)[0], (k, mid)


def test_arena1_is_the_most_complex() -> None:
    a1 = load_arena("arena1")
    assert 6 <= len(a1.obstacles) <= 10
    sizes = {len(o) for o in a1.obstacles}
    assert 3 in sizes and 4 in sizes
    wall_area = abs(signed_area(a1.wall))
    assert a1.free_area(ROBOT_RADIUS) > 0.5 * wall_area  # still wide-open regions


def test_arena2_blocks_and_moderate_corners() -> None:
    arena = load_arena("arena2")
    assert all(len(o) == 4 for o in arena.obstacles)
    angles = arena.corner_angles()[:, 2]
    acute = angles[angles < 89.0]
    assert len(acute) == 2
    assert np.all((acute >= 40.0) & (acute <= 60.0))


def test_arena3_obtuse_corners() -> None:
    angles = load_arena("arena3").corner_angles()[:, 2]
    assert angles.min() >= 120.0
    assert np.count_nonzero(angles < 90.0) == 0


# --------------------------------------------------------------------------------------
# geometry queries
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SHIPPED)
def test_contains_and_clearance_match_brute_force(name: str) -> None:
    arena = load_arena(name)
    rng = np.random.default_rng(1234)
    xmin, ymin, xmax, ymax = arena.bounds
    pts = rng.uniform([xmin - 0.2, ymin - 0.2], [xmax + 0.2, ymax + 0.2], size=(300, 2))
    inside = arena.contains(pts)
    clear = arena.clearance(pts)
    free = arena.is_free(pts, ROBOT_RADIUS)
    for k, (px, py) in enumerate(pts):
        exp_in = winding_inside(px, py, arena.wall) and not any(
            winding_inside(px, py, o) for o in arena.obstacles
        )
        exp_clear = min(point_segment_distance(px, py, s) for s in arena.segments)
        assert inside[k] == exp_in
        assert clear[k] == pytest.approx(exp_clear, abs=1e-12)
        assert free[k] == (exp_in and exp_clear >= ROBOT_RADIUS)
    assert inside.any() and (~inside).any()


def test_query_shapes() -> None:
    arena = load_arena("arena1")
    assert arena.contains(np.array([2.5, 2.5])).shape == ()
    assert arena.clearance(np.zeros((0, 2))).shape == (0,)
    assert arena.is_free(np.zeros((0, 2)), 0.1).shape == (0,)
    with pytest.raises(ValueError):
        arena.contains(np.zeros((3, 3)))


def test_free_area_of_empty_square(tmp_path: Path) -> None:
    data = base()
    del data["obstacles"]
    arena = load_arena(write(tmp_path, data))
    assert arena.free_area(0.0) == pytest.approx(25.0, rel=1e-9)
    assert arena.free_area(0.5, resolution=0.01) == pytest.approx(16.0, rel=0.01)


@pytest.mark.parametrize("name", SHIPPED)
def test_sample_free_poses(name: str) -> None:
    arena = load_arena(name)
    poses = arena.sample_free_poses(np.random.default_rng(7), 500, ROBOT_RADIUS)
    assert poses.shape == (500, 3) and poses.dtype == np.float64
    assert np.all(arena.contains(poses[:, :2]))
    assert np.all(arena.clearance(poses[:, :2]) >= ROBOT_RADIUS)
    assert np.all((poses[:, 2] >= -math.pi) & (poses[:, 2] < math.pi))
    again = arena.sample_free_poses(np.random.default_rng(7), 500, ROBOT_RADIUS)
    np.testing.assert_array_equal(poses, again)
    other = arena.sample_free_poses(np.random.default_rng(8), 500, ROBOT_RADIUS)
    assert not np.array_equal(poses, other)
    with_margin = arena.sample_free_poses(np.random.default_rng(7), 200, ROBOT_RADIUS, 0.1)
    assert np.all(arena.clearance(with_margin[:, :2]) >= ROBOT_RADIUS + 0.1)


def test_sample_free_poses_spreads_over_free_space() -> None:
    arena = load_arena("arena3")
    poses = arena.sample_free_poses(np.random.default_rng(0), 4000, ROBOT_RADIUS)
    cx, cy = np.mean(arena.wall, axis=0)
    quadrants = np.histogram2d(poses[:, 0] < cx, poses[:, 1] < cy, bins=2)[0].ravel()
    assert quadrants.min() > 700
    assert abs(np.mean(poses[:, 2])) < 0.15


def test_sample_free_poses_errors() -> None:
    arena = load_arena("arena2")
    rng = np.random.default_rng(0)
    assert arena.sample_free_poses(rng, 0, 0.1).shape == (0, 3)
    with pytest.raises(ValueError):
        arena.sample_free_poses(rng, -1, 0.1)
    with pytest.raises(ValueError):
        arena.sample_free_poses(rng, 1, -0.1)
    with pytest.raises(ArenaError, match="free poses"):
        arena.sample_free_poses(rng, 5, 3.0)


def test_corner_angles_square_with_box(tmp_path: Path) -> None:
    arena = load_arena(write(tmp_path, base()))
    ca = arena.corner_angles()
    assert ca.shape == (4 + 4 + 3, 3)
    np.testing.assert_allclose(ca[:8, 2], [90.0] * 4 + [270.0] * 4)
    # Triangle (3,3) (4,3) (3.5,4): interior angles sum to 180, seen from outside 3*360-180.
    assert ca[8:, 2].sum() == pytest.approx(3 * 360.0 - 180.0)
    np.testing.assert_allclose(ca[:4, :2], arena.wall)


# --------------------------------------------------------------------------------------
# rotation and orientation
# --------------------------------------------------------------------------------------


def test_rotation_is_clockwise_about_wall_centre() -> None:
    data = base()
    flat = arena_from_dict(data, "flat.toml")
    data["rotate_deg"] = 5.0
    rot = arena_from_dict(data, "rot.toml")
    centre = np.array([2.5, 2.5])
    np.testing.assert_allclose(rot.wall, rotate_cw(flat.wall, 5.0, centre), atol=1e-12)
    for a, b in zip(flat.obstacles, rot.obstacles, strict=True):
        np.testing.assert_allclose(b, rotate_cw(a, 5.0, centre), atol=1e-12)
    np.testing.assert_allclose(
        rot.segments.reshape(-1, 2), rotate_cw(flat.segments.reshape(-1, 2), 5.0, centre)
    )
    # Clockwise: the bottom-right corner (5, 0) moves down, i.e. y < 0.
    k = int(np.argmin(np.hypot(*(flat.wall - [5.0, 0.0]).T)))
    assert rot.wall[k, 1] < -0.1 and rot.wall[k, 0] < 5.0
    assert rot.rotate_deg == 5.0 and flat.rotate_deg == 0.0
    # Geometry is invariant: same clearance and containment at rotated query points.
    pts = np.random.default_rng(3).uniform(-0.5, 5.5, size=(200, 2))
    np.testing.assert_allclose(rot.clearance(rotate_cw(pts, 5.0, centre)), flat.clearance(pts))
    np.testing.assert_array_equal(rot.contains(rotate_cw(pts, 5.0, centre)), flat.contains(pts))
    np.testing.assert_array_equal(rot.reflectivity, flat.reflectivity)


def test_shipped_rotation_matches_file() -> None:
    text = (resources.files("qlwr.arenas") / "arena1.toml").read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    verts = np.array(raw["wall"]["vertices"], dtype=float)
    centre = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    expected = rotate_cw(verts, raw["rotate_deg"], centre)
    arena = load_arena("arena1")
    # Same vertex set (the file wall is counter-clockwise, so the order is kept).
    np.testing.assert_allclose(arena.wall, expected, atol=1e-12)


def test_clockwise_input_is_reoriented() -> None:
    data = base()
    data["wall"]["vertices"] = data["wall"]["vertices"][::-1]
    data["obstacles"][0]["vertices"] = data["obstacles"][0]["vertices"][::-1]
    arena = arena_from_dict(data, "cw.toml")
    assert signed_area(arena.wall) > 0
    assert all(signed_area(o) > 0 for o in arena.obstacles)
    assert arena.wall[0].tolist() == [0.0, 5.0]  # first vertex kept first
    assert arena.contains(np.array([[0.5, 0.5], [1.5, 1.5]])).tolist() == [True, False]


def test_reflectivity_defaults(tmp_path: Path) -> None:
    data = base()
    data["reflectivity"] = 0.7
    arena = load_arena(write(tmp_path, data))
    r, own = arena.reflectivity, arena.segment_owner
    assert np.all(r[own == -1] == 0.7)
    assert np.all(r[own == 0] == 0.7)
    assert np.all(r[own == 1] == 0.5)
    data["wall"]["reflectivity"] = 0.9
    arena = arena_from_dict(data, "x.toml")
    assert np.all(arena.reflectivity[arena.segment_owner == -1] == 0.9)


def test_load_from_path_and_default_name(tmp_path: Path) -> None:
    data = base()
    del data["name"]
    del data["description"]
    path = write(tmp_path, data, "my_room.toml")
    arena = load_arena(path)
    assert arena.name == "my_room"
    assert arena.source == str(path)
    assert arena.description == ""
    assert load_arena(str(path)).n_segments == arena.n_segments == 11
    assert "my_room" in repr(arena)


def test_unknown_name_lists_shipped(tmp_path: Path) -> None:
    with pytest.raises(ArenaError) as info:
        load_arena("arena9")
    msg = str(info.value)
    assert "arena9" in msg
    for name in SHIPPED:
        assert name in msg
    with pytest.raises(ArenaError, match="arena1, arena1-quad, arena2"):
        load_arena(tmp_path / "missing.toml")


def test_toml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('name = "x"\nrotate_deg = = 5\n', encoding="utf-8")
    with pytest.raises(ArenaError) as info:
        load_arena(path)
    msg = str(info.value)
    assert str(path) in msg
    assert "line 2" in msg


def test_shipped_error_label() -> None:
    data = base()
    data["rotate_deg"] = "five"
    with pytest.raises(ArenaError, match=r"arena arena9 \(shipped\): rotate_deg"):
        arena_from_dict(data, "package:arena9")


# --------------------------------------------------------------------------------------
# validation errors
# --------------------------------------------------------------------------------------

SQUARE = [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0]]


def _set(path: str, value: Any) -> Any:
    """Return a mutator that sets a nested key (``a.b[0].c``) of the base dict."""

    def mutate(d: dict[str, Any]) -> None:
        parts = path.replace("]", "").replace("[", ".").split(".")
        node: Any = d
        for p in parts[:-1]:
            node = node[int(p)] if p.isdigit() else node[p]
        last = parts[-1]
        if value is _DELETE:
            del node[last]
        elif last.isdigit():
            node[int(last)] = value
        else:
            node[last] = value

    return mutate


def _both(*mutations: Any) -> Any:
    def mutate(d: dict[str, Any]) -> None:
        for m in mutations:
            m(d)

    return mutate


_DELETE = object()

# (id, mutation, field expected in the message, text expected in the message)
ERROR_CASES: list[tuple[str, Any, str, str]] = [
    ("unknown top key", _set("colour", "red"), "colour", "only the keys name, description"),
    ("unknown wall key", _set("wall.height", 1.0), "wall.height", "only the keys vertices"),
    (
        "unknown obstacle key",
        _set("obstacles.1.height", 1.0),
        "obstacles[1].height",
        "only the keys name, vertices, reflectivity",
    ),
    ("vertices not a list", _set("wall.vertices", "square"), "wall.vertices", "[x, y] number"),
    (
        "vertex not a pair",
        _set("wall.vertices.1", [5.0, 0.0, 1.0]),
        "wall.vertices[1]",
        "[x, y] number pairs",
    ),
    (
        "vertex coordinate string",
        _set("obstacles.0.vertices.2", ["2", 2.0]),
        "obstacles[0].vertices[2]",
        "string '2'",
    ),
    (
        "vertex coordinate bool",
        _set("obstacles.0.vertices.2", [True, 2.0]),
        "obstacles[0].vertices[2]",
        "boolean true",
    ),
    ("rotate_deg string", _set("rotate_deg", "5"), "rotate_deg", "finite number of degrees"),
    ("rotate_deg bool", _set("rotate_deg", True), "rotate_deg", "boolean"),
    ("rotate_deg inf", _set("rotate_deg", math.inf), "rotate_deg", "not finite"),
    ("name not string", _set("name", 3), "name", "expected a string"),
    ("description not string", _set("description", ["x"]), "description", "expected a string"),
    (
        "too few vertices",
        _set("obstacles.0.vertices", [[1.0, 1.0], [2.0, 1.0]]),
        "obstacles[0].vertices",
        "at least 3 vertices",
    ),
    (
        "repeated vertex",
        _set("wall.vertices", [[0.0, 0.0], [5.0, 0.0], [5.0, 0.0], [5.0, 5.0], [0.0, 5.0]]),
        "wall.vertices",
        "zero-length edge 1",
    ),
    (
        "closing vertex repeated",
        _set("wall.vertices", [*SQUARE, [0.0, 0.0]]),
        "wall.vertices",
        "do not repeat the first vertex",
    ),
    (
        "collinear polygon",
        _set("obstacles.1.vertices", [[3.0, 3.0], [3.5, 3.5], [4.0, 4.0]]),
        "obstacles[1].vertices",
        "collinear",
    ),
    (
        "nan vertex",
        _set("obstacles.0.vertices.1", [math.nan, 1.0]),
        "obstacles[0].vertices[1]",
        "not finite",
    ),
    ("inf vertex", _set("wall.vertices.2", [math.inf, 5.0]), "wall.vertices[2]", "not finite"),
    (
        "self-intersecting",
        _set("obstacles.0.vertices", [[1.0, 1.0], [2.0, 2.0], [2.0, 1.0], [1.0, 2.0]]),
        "obstacles[0].vertices",
        "self-intersecting (edges 0 and 2 cross)",
    ),
    (
        "self-touching",
        _set(
            "wall.vertices",
            [[0.0, 0.0], [5.0, 0.0], [5.0, 5.0], [2.5, 0.0], [0.0, 5.0]],
        ),
        "wall.vertices",
        "self-intersecting (edges 0 and 2 touch)",
    ),
    (
        "folded back edge",
        _set("obstacles.1.vertices", [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [4.0, 3.5], [3.5, 4.0]]),
        "obstacles[1].vertices",
        "self-intersecting",
    ),
    (
        "obstacle vertex outside",
        _set("obstacles.0.vertices", [[6.0, 6.0], [7.0, 6.0], [7.0, 7.0]]),
        "obstacles[0].vertices",
        "outside the wall",
    ),
    (
        "obstacle crossing the wall",
        _set("obstacles.0.vertices", [[4.0, 1.0], [5.5, 1.0], [5.5, 2.0], [4.0, 2.0]]),
        "obstacles[0].vertices",
        "crosses wall edge",
    ),
    (
        "obstacle touching the wall",
        _set("obstacles.0.vertices", [[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 2.0]]),
        "obstacles[0].vertices",
        "touches or crosses wall edge",
    ),
    (
        "obstacles overlap",
        _set("obstacles.1.vertices", [[1.5, 1.5], [2.5, 1.5], [2.0, 2.5]]),
        "obstacles[1].vertices",
        "overlaps or touches obstacles[0]",
    ),
    (
        "obstacles touch",
        _set("obstacles.1.vertices", [[2.0, 1.0], [3.0, 1.0], [2.5, 2.0]]),
        "obstacles[1].vertices",
        "overlaps or touches obstacles[0]",
    ),
    (
        "obstacle inside another",
        _set("obstacles.1.vertices", [[1.2, 1.2], [1.8, 1.2], [1.5, 1.8]]),
        "obstacles[1].vertices",
        "lies inside obstacles[0]",
    ),
    (
        "obstacle encloses another",
        _set("obstacles.1.vertices", [[0.5, 0.5], [3.0, 0.5], [3.0, 3.0], [0.5, 3.0]]),
        "obstacles[1].vertices",
        "encloses obstacles[0]",
    ),
    ("reflectivity zero", _set("reflectivity", 0.0), "reflectivity", "finite number > 0"),
    ("wall reflectivity < 0", _set("wall.reflectivity", -1.0), "wall.reflectivity", "> 0"),
    (
        "obstacle reflectivity nan",
        _set("obstacles.1.reflectivity", math.nan),
        "obstacles[1].reflectivity",
        "not finite",
    ),
    (
        "reflectivity string",
        _set("obstacles.0.reflectivity", "white"),
        "obstacles[0].reflectivity",
        "string 'white'",
    ),
    (
        "obstacle_corners not an integer",
        _set("obstacle_corners", 2.5),
        "obstacle_corners",
        "an integer of at least 3",
    ),
    (
        "a triangle where 4 corners are required",
        _set("obstacle_corners", 4),
        "obstacles[1].vertices",
        "the obstacle has 3 corners",
    ),
    ("wall missing", _set("wall", _DELETE), "wall", "missing [wall] table"),
    ("wall not a table", _set("wall", 3), "wall", "a [wall] table"),
    ("wall vertices missing", _set("wall.vertices", _DELETE), "wall.vertices", "missing"),
    (
        "obstacles not an array of tables",
        _set("obstacles", {"vertices": [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0]]}),
        "obstacles",
        "[[obstacles]]",
    ),
    (
        "obstacle vertices missing",
        _set("obstacles.0.vertices", _DELETE),
        "obstacles[0].vertices",
        "missing",
    ),
    (
        "no free space (tiny wall)",
        _both(
            _set("obstacles", []),
            _set("wall.vertices", [[0.0, 0.0], [0.15, 0.0], [0.15, 0.15], [0.0, 0.15]]),
        ),
        "wall/obstacles",
        "no free space for the robot",
    ),
]


@pytest.mark.parametrize(
    ("mutate", "field", "text"),
    [pytest.param(m, f, t, id=i) for i, m, f, t in ERROR_CASES],
)
def test_validation_errors(tmp_path: Path, mutate: Any, field: str, text: str) -> None:
    data = copy.deepcopy(base())
    mutate(data)
    path = write(tmp_path, data, "bad_arena.toml")
    with pytest.raises(ArenaError) as info:
        load_arena(path)
    msg = str(info.value)
    assert msg.startswith(f"arena file {path}: "), msg
    assert f": {field}: " in msg, msg
    assert "expected" in msg, msg
    assert text in msg, msg
    assert info.value.field == field
    # The same problem is found when validating the dict directly.
    with pytest.raises(ArenaError, match=r"bad_arena\.toml"):
        arena_from_dict(copy.deepcopy(data), str(path))


def test_no_free_space_with_obstacle_filling_the_room() -> None:
    data = {
        "wall": {"vertices": [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]},
        "obstacles": [{"vertices": [[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]]}],
    }
    with pytest.raises(ArenaError, match="no free space"):
        arena_from_dict(data, "full.toml")
    # Same ring, but wide enough for the robot: accepted.
    data["obstacles"][0]["vertices"] = [[0.2, 0.2], [0.8, 0.2], [0.8, 0.8], [0.2, 0.8]]
    assert arena_from_dict(data, "ring.toml").free_area(ROBOT_RADIUS) > 0.0


def test_arena_error_is_value_error() -> None:
    assert issubclass(ArenaError, ValueError)
    err = ArenaError("arena file a.toml", "wall.vertices", "bad", "good")
    assert str(err) == "arena file a.toml: wall.vertices: bad; expected good"


def test_documented_example_loads(tmp_path: Path) -> None:
    doc = Path(__file__).resolve().parents[1] / "docs" / "arena-format.md"
    if not doc.is_file():
        pytest.skip("docs/arena-format.md not present")
    text = doc.read_text(encoding="utf-8")
    example = text.split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "my_room.toml"
    path.write_text(example, encoding="utf-8")
    arena = load_arena(path)
    assert arena.name == "my_room"
    assert arena.n_segments == 6 + 4 + 3
    assert arena.free_area(ROBOT_RADIUS) > 5.0


def test_an_arena_too_wide_or_with_too_many_vertices_is_refused(tmp_path: Path) -> None:
    wide = tmp_path / "wide.toml"
    wide.write_text("[wall]\nvertices = [[0, 0], [10000, 0], [10000, 10000], [0, 10000]]\n")
    with pytest.raises(ArenaError, match=r"wall.vertices: the arena spans 10,000 m; expected an"):
        load_arena(wide)
    circle = [
        [2 + math.cos(2 * math.pi * k / 10_000), 2 + math.sin(2 * math.pi * k / 10_000)]
        for k in range(10_000)
    ]
    many = tmp_path / "many.toml"
    many.write_text(f"[wall]\nvertices = {circle}\n")
    with pytest.raises(ArenaError, match="polygon has 10,000 vertices; expected at most 1,000"):
        load_arena(many)
