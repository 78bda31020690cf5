"""NumPy twins of the simulator kernels in ``qlwr.sim.kernels``.

Slow and obvious on purpose: vectorised over all segments, no culling, no grid,
contact times by dense sampling plus bisection rather than by closed form.
"""

from __future__ import annotations

import math

import numpy as np

from qlwr.sim.robot import (
    P_ARC_CURVATURE,
    P_BACKUP,
    P_CONTACT_TOL,
    P_FORWARD,
    P_IR_GAIN,
    P_IR_INTEGER,
    P_IR_MAX,
    P_RADIUS,
    P_RAY_LENGTH,
    P_TURN,
)


def point_segment_dist(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance from point ``p`` (2,) to every segment of ``seg`` (N, 4)."""
    a = seg[:, :2]
    e = seg[:, 2:] - a
    ee = (e * e).sum(axis=1)
    t = np.where(ee > 0, ((p - a) * e).sum(axis=1) / np.where(ee > 0, ee, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * e), axis=1)


def _points_to_segments(pts: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distances (P, N) from every point to every segment."""
    a = seg[None, :, :2]
    e = seg[None, :, 2:] - a
    ee = (e * e).sum(axis=2)
    w = pts[:, None, :] - a
    t = np.clip((w * e).sum(axis=2) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    return np.linalg.norm(w - t[..., None] * e, axis=2)


def segment_segment_dist(p: np.ndarray, q: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance from segment ``p``-``q`` to every segment, by dense sampling of both."""
    s = np.linspace(0.0, 1.0, 2001)[:, None]
    pts = p[None, :] + s * (q - p)[None, :]
    d1 = _points_to_segments(pts, seg).min(axis=0)
    pq = np.concatenate([p, q])[None, :]
    d2 = np.empty(seg.shape[0])
    for i, row in enumerate(seg):
        spts = row[None, :2] + s * (row[2:] - row[:2])[None, :]
        d2[i] = _points_to_segments(spts, pq).min()
    return np.minimum(d1, d2)


def ray_segment_t(o: np.ndarray, u: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance along unit ray ``o + t u`` to every segment (``inf`` for a miss)."""
    a = seg[:, :2]
    e = seg[:, 2:] - a
    # Solve o + t u = a + s e for (t, s) per segment with numpy.linalg.
    out = np.full(seg.shape[0], np.inf)
    for i in range(seg.shape[0]):
        m = np.array([[u[0], -e[i, 0]], [u[1], -e[i, 1]]])
        if abs(np.linalg.det(m)) < 1e-15:
            continue
        t, s = np.linalg.solve(m, a[i] - o)
        if t > 0 and 0 <= s <= 1:
            out[i] = t
    return out


def ir_scan(pose, seg, refl, sensors, radius):
    """IR readings and per-ray hit distances for a :class:`SensorConfig`."""
    x, y, th = pose
    readings, ray_t = [], []
    for s in sensors.ir:
        mount = th + math.radians(s.mount_deg)
        o = np.array([x + radius * math.cos(mount), y + radius * math.sin(mount)])
        acc = 0.0
        for off in s.ray_offsets_rad():
            ang = th + math.radians(s.direction_deg) + off
            t = ray_segment_t(o, np.array([math.cos(ang), math.sin(ang)]), seg)
            i = int(np.argmin(t))
            best = t[i]
            if best <= sensors.ray_length_m:
                acc += refl[i] / max(best, 1e-6) ** 2
                ray_t.append(best)
            else:
                ray_t.append(np.inf)
        v = min(max(sensors.ir_gain * acc / s.n_rays, 0.0), sensors.ir_max)
        readings.append(float(np.rint(v)) if sensors.ir_integer else v)
    return np.array(readings), np.array(ray_t)


def contact_time(p, d, r, row) -> float:
    """First t in [0, 1] where the moving circle touches the segment (2.0 if never)."""
    seg = row[None, :]

    def gap(t):
        return point_segment_dist(p + t * d, seg)[0] - r

    if gap(0.0) <= 0:
        return 0.0
    ts = np.linspace(0.0, 1.0, 2001)
    gaps = np.array([gap(t) for t in ts])
    below = np.nonzero(gaps <= 0)[0]
    if below.size == 0:
        return 2.0
    lo, hi = ts[below[0] - 1], ts[below[0]]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if gap(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return hi


def move(pose, dist, seg, params, bump_angles_rad):
    """Reference of ``_move`` (no noise): new pose, collided flag, pressed switches."""
    x, y, th = pose
    r = params[P_RADIUS]
    tol = params[P_CONTACT_TOL]
    kappa = params[P_ARC_CURVATURE]
    turn, heading, chord = 0.0, th, dist
    if kappa != 0.0:
        arc = kappa * dist
        turn = arc
        chord = 2.0 * math.sin(arc / 2.0) / kappa
        heading = th + arc / 2.0
    p = np.array([x, y])
    d = chord * np.array([math.cos(heading), math.sin(heading)])
    gaps = segment_segment_dist(p, p + d, seg)
    hits = np.nonzero(gaps < r - tol)[0]
    bumps = np.zeros(len(bump_angles_rad))
    if hits.size == 0:
        new = (x + d[0], y + d[1], _wrap(th + turn))
        return new, False, bumps
    times = []
    for i in hits:
        t = contact_time(p, d, r, seg[i])
        t = 0.0 if t > 1.0 else t
        times.append(t)
        c = p + t * d
        a, b = seg[i, :2], seg[i, 2:]
        e = b - a
        s = np.clip(np.dot(c - a, e) / np.dot(e, e), 0, 1)
        cp = a + s * e
        ang = math.atan2(cp[1] - c[1], cp[0] - c[0]) - th
        diffs = np.abs(np.angle(np.exp(1j * (ang - np.asarray(bump_angles_rad)))))
        bumps[int(np.argmin(diffs))] = 1.0
    if hits.size == 1:
        t = times[0]
        return (x + t * d[0], y + t * d[1], _wrap(th + t * turn)), True, bumps
    return (x, y, th), True, bumps


def step(pose, action, seg, refl, params, sensors):
    """Reference of ``_step`` without noise: (new pose, observation, collided)."""
    bump_angles = np.radians(sensors.bump_angles_deg)
    bumps = np.zeros(len(bump_angles))
    collided = False
    if action in (0, 3):
        dist = params[P_FORWARD] if action == 0 else -params[P_BACKUP]
        pose, collided, bumps = move(pose, dist, seg, params, bump_angles)
    else:
        turn = params[P_TURN] if action == 1 else -params[P_TURN]
        pose = (pose[0], pose[1], _wrap(pose[2] + turn))
    ir, _ = ir_scan(pose, seg, refl, sensors, params[P_RADIUS])
    return pose, np.concatenate([ir, bumps]), collided


def is_free(x, y, r, seg) -> bool:
    """Free when clear of every segment by ``r`` and inside an odd number of polygons."""
    if point_segment_dist(np.array([x, y]), seg).min() < r:
        return False
    y1, y2 = seg[:, 1], seg[:, 3]
    straddle = (y1 > y) != (y2 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = seg[:, 0] + (y - y1) * (seg[:, 2] - seg[:, 0]) / (y2 - y1)
    return int(np.count_nonzero(straddle & (xc > x))) % 2 == 1


def _wrap(theta: float) -> float:
    return (theta + math.pi) % (2 * math.pi) - math.pi


__all__ = [
    "P_IR_GAIN",
    "P_IR_INTEGER",
    "P_IR_MAX",
    "P_RAY_LENGTH",
    "contact_time",
    "ir_scan",
    "is_free",
    "move",
    "point_segment_dist",
    "ray_segment_t",
    "segment_segment_dist",
    "step",
]
