"""Vectorised plane geometry of points, segments and polygons (NumPy, no numba).

What arena validation and the arena's queries (:class:`qlwr.sim.arena.Arena`) need:
crossing counts and point-in-polygon tests, point-to-segment distances, segment
intersection, orientation and rotation. Nothing assumes a slope or an orientation;
segments are rows ``x1, y1, x2, y2`` and polygons ``(V, 2)`` vertex arrays, closed
implicitly (edge ``k`` joins vertex ``k`` to vertex ``k + 1``, wrapping).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

CHUNK_ELEMENTS = 1 << 20
"""Points per chunk times segments kept below this many elements, so the (M, N)
temporaries of the point-against-segment functions stay a few tens of MB at most."""


def as_points(points: Any) -> tuple[np.ndarray, tuple[int, ...]]:
    """``points`` as a C-contiguous (M, 2) float64 array, and their leading shape.

    Parameters
    ----------
    points : array_like, shape (..., 2)
        Points in metres.

    Returns
    -------
    pts : ndarray, shape (M, 2)
        The points, flattened.
    lead : tuple of int
        ``points.shape[:-1]``, to give results the shape of the input.

    Raises
    ------
    ValueError
        If the last axis does not have length 2.
    """
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"points must have shape (M, 2) or (2,), got {arr.shape}")
    lead = arr.shape[:-1]
    return np.ascontiguousarray(arr.reshape(-1, 2)), lead


def crossing_counts(pts: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Number of segments crossed by a ray from each point towards +x (crossing rule).

    Uses the half-open convention ``(y1 > py) != (y2 > py)`` so that a ray
    through a vertex is counted once.

    Parameters
    ----------
    pts : ndarray, shape (M, 2)
        Ray origins.
    segs : ndarray, shape (N, 4)
        Segments ``x1, y1, x2, y2``.

    Returns
    -------
    ndarray of int64, shape (M,)
    """
    out = np.empty(len(pts), dtype=np.int64)
    if len(segs) == 0:
        out[:] = 0
        return out
    x1, y1, x2, y2 = (segs[:, k][None, :] for k in range(4))
    dy = y2 - y1
    safe_dy = np.where(dy == 0.0, 1.0, dy)
    step = max(1, CHUNK_ELEMENTS // len(segs))
    for s in range(0, len(pts), step):
        px = pts[s : s + step, 0:1]
        py = pts[s : s + step, 1:2]
        straddle = (y1 > py) != (y2 > py)
        x_cross = x1 + (py - y1) * (x2 - x1) / safe_dy
        out[s : s + step] = np.count_nonzero(straddle & (px < x_cross), axis=1)
    return out


def segment_distances_min(pts: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Minimum Euclidean distance from each point to any of the segments.

    Parameters
    ----------
    pts : ndarray, shape (M, 2)
        Points.
    segs : ndarray, shape (N, 4)
        Segments ``x1, y1, x2, y2``; zero-length ones count as points.

    Returns
    -------
    ndarray of float64, shape (M,)
        ``inf`` everywhere when there are no segments.
    """
    out = np.full(len(pts), np.inf)
    if len(segs) == 0:
        return out
    ax = segs[:, 0][None, :]
    ay = segs[:, 1][None, :]
    dx = (segs[:, 2] - segs[:, 0])[None, :]
    dy = (segs[:, 3] - segs[:, 1])[None, :]
    len2 = dx * dx + dy * dy
    inv_len2 = np.where(len2 > 0.0, 1.0 / np.where(len2 > 0.0, len2, 1.0), 0.0)
    step = max(1, CHUNK_ELEMENTS // len(segs))
    for s in range(0, len(pts), step):
        px = pts[s : s + step, 0:1]
        py = pts[s : s + step, 1:2]
        t = np.clip(((px - ax) * dx + (py - ay) * dy) * inv_len2, 0.0, 1.0)
        ex = px - (ax + t * dx)
        ey = py - (ay + t * dy)
        out[s : s + step] = np.sqrt(np.min(ex * ex + ey * ey, axis=1))
    return out


def polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """The edges of a closed polygon as segments.

    Parameters
    ----------
    vertices : ndarray, shape (V, 2)

    Returns
    -------
    ndarray, shape (V, 4)
        ``x1, y1, x2, y2``; edge ``k`` joins vertex ``k`` and ``k + 1`` (wrapping).
    """
    nxt = np.roll(vertices, -1, axis=0)
    return np.hstack([vertices, nxt])


def signed_area(vertices: np.ndarray) -> float:
    """Signed area of a polygon (shoelace formula): positive when counter-clockwise.

    Parameters
    ----------
    vertices : ndarray, shape (V, 2)

    Returns
    -------
    float
    """
    x = vertices[:, 0]
    y = vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def orient_sign(
    ax: np.ndarray, ay: np.ndarray, bx: np.ndarray, by: np.ndarray, px: np.ndarray, py: np.ndarray
) -> np.ndarray:
    """Sign (-1, 0, +1) of the turn a->b->p, with a tolerance relative to the lengths.

    Parameters
    ----------
    ax, ay, bx, by, px, py : ndarray
        Coordinates of the three points; broadcast together.

    Returns
    -------
    ndarray of int
        +1 for a left (counter-clockwise) turn, -1 for a right turn, 0 for collinear.
    """
    cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    scale = np.hypot(bx - ax, by - ay) * np.hypot(px - ax, py - ay)
    tol = 1e-12 * scale + 1e-18
    return np.where(cross > tol, 1, np.where(cross < -tol, -1, 0))


def segments_intersect(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
    s1 = orient_sign(b1x, b1y, b2x, b2y, a1x, a1y)
    s2 = orient_sign(b1x, b1y, b2x, b2y, a2x, a2y)
    s3 = orient_sign(a1x, a1y, a2x, a2y, b1x, b1y)
    s4 = orient_sign(a1x, a1y, a2x, a2y, b2x, b2y)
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


def points_in_polygon(pts: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test.

    Parameters
    ----------
    pts : ndarray, shape (M, 2)
    vertices : ndarray, shape (V, 2)

    Returns
    -------
    ndarray of bool, shape (M,)
        Points on an edge may go either way.
    """
    return (crossing_counts(pts, polygon_edges(vertices)) % 2) == 1


def rotate_clockwise(points: np.ndarray, deg: float, centre: np.ndarray) -> np.ndarray:
    """Rotate ``points`` clockwise by ``deg`` degrees about ``centre``.

    Parameters
    ----------
    points : ndarray, shape (M, 2)
    deg : float
        Clockwise angle in degrees.
    centre : ndarray, shape (2,)

    Returns
    -------
    ndarray, shape (M, 2)
        A new array (a copy when ``deg`` is 0).
    """
    if deg == 0.0:
        return points.copy()
    th = math.radians(deg)
    c, s = math.cos(th), math.sin(th)
    d = points - centre
    out = np.empty_like(points)
    out[:, 0] = centre[0] + c * d[:, 0] + s * d[:, 1]
    out[:, 1] = centre[1] - s * d[:, 0] + c * d[:, 1]
    return out


def ccw(vertices: np.ndarray) -> np.ndarray:
    """The polygon in counter-clockwise order, keeping the first vertex first.

    Parameters
    ----------
    vertices : ndarray, shape (V, 2)

    Returns
    -------
    ndarray, shape (V, 2)
        ``vertices`` itself if it already runs counter-clockwise.
    """
    if signed_area(vertices) < 0.0:
        return np.concatenate([vertices[:1], vertices[:0:-1]])
    return vertices


__all__ = [
    "CHUNK_ELEMENTS",
    "as_points",
    "ccw",
    "crossing_counts",
    "orient_sign",
    "points_in_polygon",
    "polygon_edges",
    "rotate_clockwise",
    "segment_distances_min",
    "segments_intersect",
    "signed_area",
]
