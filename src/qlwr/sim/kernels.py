"""numba kernels of the simulator: ray casting, collision, extraction, one step.

The step and scan kernels take a world's arrays and a robot's state packed as one
value each (:mod:`qlwr.sim.packed`); the geometry helpers take scalars. The public
kernels :func:`step_robot` and :func:`sense_robot` are what other packages' kernels
call; :mod:`qlwr.sim.simulator` wraps them for Python.
Their plain-NumPy twins live in ``tests/reference/sim.py`` and the tests compare
the two on random and degenerate cases.

Geometry conventions: a segment row is ``x1, y1, x2, y2`` in metres; a pose is
``x, y, theta`` (metres, radians, theta counter-clockwise from +x). Nothing here
assumes axis-aligned or non-vertical segments: all tests are cross and dot
products, so the thesis' 5 degree rotation against infinite slopes is not needed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from qlwr._numba import jit_inline, jit_parallel_step, jit_step
from qlwr.sim.packed import (
    CACHE_LEN,
    CACHE_THETA,
    CACHE_VALID,
    CACHE_X,
    CACHE_Y,
    CAND_LEN,
    G_CELL,
    G_MAX_STEP,
    G_NX,
    G_NY,
    G_X0,
    G_Y0,
    robot_at,
)
from qlwr.sim.rng import rand_int, rand_normal, rand_uniform
from qlwr.sim.robot import (
    P_ARC_CURVATURE,
    P_BACKUP,
    P_CONTACT_TOL,
    P_FORWARD,
    P_IR_GAIN,
    P_IR_INTEGER,
    P_IR_MAX,
    P_IR_NOISE,
    P_MOTION_NOISE,
    P_RADIUS,
    P_RAY_LENGTH,
    P_SCAN_CACHE_M,
    P_SCAN_CACHE_RAD,
    P_TURN,
    P_TURN_NOISE,
)

_MIN_RAY_T = 1e-6  # metres; a hit closer than this saturates the sensor anyway


# --------------------------------------------------------------------------- geometry
@jit_step
def _point_segment_dist2(px, py, x1, y1, x2, y2):
    """Squared distance from point ``p`` to segment ``(x1, y1)-(x2, y2)``."""
    ex = x2 - x1
    ey = y2 - y1
    wx = px - x1
    wy = py - y1
    ee = ex * ex + ey * ey
    t = 0.0
    if ee > 0.0:
        t = (wx * ex + wy * ey) / ee
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
    dx = wx - t * ex
    dy = wy - t * ey
    return dx * dx + dy * dy


@jit_step
def _closest_point(px, py, x1, y1, x2, y2):
    """Closest point to ``p`` on the segment, as ``(cx, cy)``."""
    ex = x2 - x1
    ey = y2 - y1
    ee = ex * ex + ey * ey
    t = 0.0
    if ee > 0.0:
        t = ((px - x1) * ex + (py - y1) * ey) / ee
        t = min(max(t, 0.0), 1.0)
    return x1 + t * ex, y1 + t * ey


@jit_step
def _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
    """True when segments ab and cd cross at a single interior point."""
    d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
    d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
    d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
    return ((d1 > 0.0 and d2 < 0.0) or (d1 < 0.0 and d2 > 0.0)) and (
        (d3 > 0.0 and d4 < 0.0) or (d3 < 0.0 and d4 > 0.0)
    )


@jit_step
def _segment_segment_dist2(ax, ay, bx, by, cx, cy, dx, dy):
    """Squared distance between segments ab and cd (0 when they touch or cross)."""
    if _segments_cross(ax, ay, bx, by, cx, cy, dx, dy):
        return 0.0
    d = _point_segment_dist2(ax, ay, cx, cy, dx, dy)
    d = min(d, _point_segment_dist2(bx, by, cx, cy, dx, dy))
    d = min(d, _point_segment_dist2(cx, cy, ax, ay, bx, by))
    return min(d, _point_segment_dist2(dx, dy, ax, ay, bx, by))


@jit_step
def _ray_segment_t(ox, oy, ux, uy, x1, y1, x2, y2):
    """Distance along the unit ray ``o + t u`` to the segment, or ``inf``."""
    px = x1 - ox
    py = y1 - oy
    ex = x2 - x1
    ey = y2 - y1
    det = ex * uy - ey * ux
    if det == 0.0:  # parallel (collinear rays graze the segment's end: no return)
        return np.inf
    t = (ex * py - ey * px) / det
    u = (ux * py - uy * px) / det
    if t > 0.0 and 0.0 <= u <= 1.0:
        return t
    return np.inf


@jit_step
def _cast_ray(ox, oy, ux, uy, seg, max_len):
    """Closest hit of a ray over all segments: ``(t, index)``; ``(inf, -1)`` if none."""
    best = np.inf
    idx = -1
    for i in range(seg.shape[0]):
        t = _ray_segment_t(ox, oy, ux, uy, seg[i, 0], seg[i, 1], seg[i, 2], seg[i, 3])
        if t < best and t <= max_len:
            best = t
            idx = i
    return best, idx


@jit_step
def _contact_time(px, py, dx, dy, r, x1, y1, x2, y2):
    """First ``t`` in ``[0, 1]`` at which a circle of radius ``r`` moving from ``p`` by
    ``d`` touches the segment; 0 if it already touches, 2.0 if it never does."""
    if _point_segment_dist2(px, py, x1, y1, x2, y2) <= r * r:
        return 0.0
    best = 2.0
    ex = x2 - x1
    ey = y2 - y1
    length = math.sqrt(ex * ex + ey * ey)
    if length > 0.0:
        nx = -ey / length
        ny = ex / length
        s0 = nx * (px - x1) + ny * (py - y1)
        if s0 < 0.0:
            nx = -nx
            ny = -ny
            s0 = -s0
        rate = nx * dx + ny * dy
        if rate < 0.0:
            t = (r - s0) / rate
            if 0.0 <= t <= 1.0:
                cx = px + t * dx
                cy = py + t * dy
                u = ((cx - x1) * ex + (cy - y1) * ey) / (length * length)
                if 0.0 <= u <= 1.0:
                    best = t
    a = dx * dx + dy * dy
    if a > 0.0:
        for k in range(2):
            qx = x1 if k == 0 else x2
            qy = y1 if k == 0 else y2
            wx = px - qx
            wy = py - qy
            b = 2.0 * (dx * wx + dy * wy)
            c = wx * wx + wy * wy - r * r
            disc = b * b - 4.0 * a * c
            if disc >= 0.0 and b < 0.0:
                t = (-b - math.sqrt(disc)) / (2.0 * a)
                if 0.0 <= t < best:
                    best = t
    return best


@jit_step
def _wrap_angle(theta):
    """Wrap an angle to ``[-pi, pi)``."""
    return (theta + np.pi) % (2.0 * np.pi) - np.pi


# --------------------------------------------------------------------------- motion
@jit_step
def _press_switch(cx, cy, x, y, theta, bump_dir, bumps):
    """Press the switch whose centre angle is nearest the contact at ``(cx, cy)``."""
    vx = cx - x
    vy = cy - y
    c = math.cos(theta)
    s = math.sin(theta)
    lx = c * vx + s * vy  # contact direction in the robot frame
    ly = -s * vx + c * vy
    best = -np.inf
    k_best = 0
    for k in range(bump_dir.shape[0]):
        dot = lx * bump_dir[k, 0] + ly * bump_dir[k, 1]
        if dot > best:
            best = dot
            k_best = k
    bumps[k_best] = 1.0


@jit_inline
def _move(world, pose, dist, dtheta, bumps):
    """Translate the robot by ``dist`` metres along its heading (an arc when the wheel
    bias is on) with collision detection and extraction. Returns 1 on a collision.

    A segment is hit when the swept path of the centre comes within ``r - tol`` of it.
    One hit: the robot retreats along its motion to where it first touched (the
    thesis' extraction, 3.4.5). More than one: it returns to its old pose. Either
    way the switches facing the contacts are pressed.
    """
    seg = world.seg
    grid = world.grid
    params = world.params
    x = pose[0]
    y = pose[1]
    theta = pose[2]
    r = params[P_RADIUS]
    tol = params[P_CONTACT_TOL]
    kappa = params[P_ARC_CURVATURE]
    turn = dtheta
    heading = theta + dtheta
    chord = dist
    if kappa != 0.0:
        arc = kappa * dist
        turn += arc
        chord = 2.0 * math.sin(arc / 2.0) / kappa
        heading += arc / 2.0
    dx = chord * math.cos(heading)
    dy = chord * math.sin(heading)
    step = abs(chord)
    mx = x + 0.5 * dx
    my = y + 0.5 * dy
    reach = r + 0.5 * step
    reach2 = reach * reach
    inner = r - tol
    inner2 = inner * inner

    # Candidate segments: the grid cell's list, or all of them for an unusually long step.
    use_grid = step <= grid[G_MAX_STEP]
    if use_grid:
        nx = int(grid[G_NX])
        ny = int(grid[G_NY])
        ix = int((x - grid[G_X0]) / grid[G_CELL])
        iy = int((y - grid[G_Y0]) / grid[G_CELL])
        ix = min(max(ix, 0), nx - 1)
        iy = min(max(iy, 0), ny - 1)
        cell = iy * nx + ix
        lo = world.grid_start[cell]
        hi = world.grid_start[cell + 1]
    else:
        lo = 0
        hi = seg.shape[0]

    n_hit = 0
    t_min = 2.0
    for q in range(lo, hi):
        i = world.grid_items[q] if use_grid else q
        x1 = seg[i, 0]
        y1 = seg[i, 1]
        x2 = seg[i, 2]
        y2 = seg[i, 3]
        if _point_segment_dist2(mx, my, x1, y1, x2, y2) >= reach2:
            continue
        if _segment_segment_dist2(x, y, x + dx, y + dy, x1, y1, x2, y2) >= inner2:
            continue
        n_hit += 1
        t = _contact_time(x, y, dx, dy, r, x1, y1, x2, y2)
        if t > 1.0:  # hit within the tolerance band only: treat as touching now
            t = 0.0
        if t < t_min:
            t_min = t
        cx, cy = _closest_point(x + t * dx, y + t * dy, x1, y1, x2, y2)
        _press_switch(cx, cy, x + t * dx, y + t * dy, theta, world.bump_dir, bumps)

    if n_hit == 0:
        pose[0] = x + dx
        pose[1] = y + dy
        pose[2] = _wrap_angle(theta + turn)
        return 0
    if n_hit == 1:
        pose[0] = x + t_min * dx
        pose[1] = y + t_min * dy
        pose[2] = _wrap_angle(theta + t_min * turn)
    return 1


# --------------------------------------------------------------------------- sensing
@jit_step
def _scan_candidates(world, x, y, theta, scratch):
    """Refresh the per-sensor candidate lists kept in ``scratch`` (see ``_ir_scan``).

    A segment is listed for sensor ``k`` unless its bounding circle, grown by
    ``P_SCAN_CACHE_M``, lies wholly behind the sensor, outside the fan widened by
    ``P_SCAN_CACHE_RAD`` on both sides, or beyond the rays' length. The lists then
    stay valid (a superset of what any ray can hit) while the sensor apex moves by
    less than ``P_SCAN_CACHE_M`` and the heading turns by less than
    ``P_SCAN_CACHE_RAD``.

    Each listed segment is copied (endpoints and reflectivity) rather than indexed,
    so the per-step scan streams through one contiguous block per sensor.
    """
    seg = world.seg
    seg_aux = world.seg_aux
    params = world.params
    n_ir = world.ir_origin.shape[0]
    n_seg = seg.shape[0]
    cache = 2 * world.ray_dir.shape[0]
    base = cache + CACHE_LEN
    grow = params[P_SCAN_CACHE_M]
    alpha = params[P_SCAN_CACHE_RAD]
    length = params[P_RAY_LENGTH]
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    c = math.cos(theta)
    s = math.sin(theta)
    for k in range(n_ir):
        ox = x + c * world.ir_origin[k, 0] - s * world.ir_origin[k, 1]
        oy = y + s * world.ir_origin[k, 0] + c * world.ir_origin[k, 1]
        ux = c * world.ir_dir[k, 0] - s * world.ir_dir[k, 1]
        uy = s * world.ir_dir[k, 0] + c * world.ir_dir[k, 1]
        ch = world.ir_cone[k, 0] * ca - world.ir_cone[k, 1] * sa
        sh = world.ir_cone[k, 1] * ca + world.ir_cone[k, 0] * sa
        row = base + k * (1 + CAND_LEN * n_seg)
        w = row + 1
        for i in range(n_seg):
            mx = seg_aux[i, 0] - ox
            my = seg_aux[i, 1] - oy
            half = seg_aux[i, 2] + grow
            fx = mx * ux + my * uy
            fy = my * ux - mx * uy
            reach = length + half
            drop = (
                (fx < -half)
                | (ch * fy - sh * fx > half)
                | (ch * fy + sh * fx < -half)
                | (mx * mx + my * my > reach * reach)  # beyond the rays' length
            )
            # Written whether kept or not (the list has room for every segment), then
            # kept by moving on: no branch to mispredict.
            scratch[w] = seg[i, 0]
            scratch[w + 1] = seg[i, 1]
            scratch[w + 2] = seg[i, 2]
            scratch[w + 3] = seg[i, 3]
            scratch[w + 4] = world.refl[i]
            w += 0 if drop else CAND_LEN
        scratch[row] = (w - row - 1) // CAND_LEN
    scratch[cache + CACHE_X] = x
    scratch[cache + CACHE_Y] = y
    scratch[cache + CACHE_THETA] = theta
    scratch[cache + CACHE_VALID] = 1.0


@jit_step(error_model="numpy")
def _fan_scan(cx, cy, best, refl, scratch, row, ox, oy, ux, uy, ch, sh, length):
    """Cast one fan's lanes against the candidate list at ``scratch[row]``.

    ``cx``, ``cy`` are the fan's lane directions in its sensor's frame (a multiple of
    four: the rays, then padding lanes of direction (0, 0)); ``best`` receives each
    lane's nearest hit (``inf`` for none, at most ``length``), ``refl`` the
    reflectivity of what it hit. The sensor's apex is ``(ox, oy)``, its direction
    ``(ux, uy)``, its half field of view has cosine ``ch`` and sine ``sh``.

    A segment behind the sensor or wholly outside the fan is skipped. Otherwise, in
    the sensor's frame, it is ``(pax, pay) + u (ex, ey)`` for ``0 <= u <= 1`` and lane
    j hits it at ``t = nt / det``, ``u = nu / det``. The numerator of t is the same for
    every lane; multiplying ``det`` and ``nu`` by its sign turns the tests ``t > 0`` and
    ``0 <= u <= 1`` into ``det > 0`` and ``0 <= nu <= det`` (exact sign flips), and
    ``|nt| / det`` is exactly ``nt / det`` then. Written without branches over a
    multiple of four lanes, the lane loop runs as whole AVX2 vectors with no scalar
    remainder; a padding lane's ``det`` is 0: it divides by zero (hence numpy's error
    model) and is rejected by ``det > 0``. The lanes are the rays of the old per-ray
    test, in the same order with the same arithmetic, so every reading is bit for bit
    what it was.
    """
    n_lanes = best.shape[0]
    for j in range(n_lanes):
        best[j] = np.inf
        refl[j] = 0.0
    for q in range(int(scratch[row])):
        e = row + 1 + CAND_LEN * q
        ax = scratch[e] - ox
        ay = scratch[e + 1] - oy
        bx = scratch[e + 2] - ox
        by = scratch[e + 3] - oy
        rf = scratch[e + 4]
        pax = ax * ux + ay * uy
        pbx = bx * ux + by * uy
        pay = ay * ux - ax * uy
        pby = by * ux - bx * uy
        if pax <= 0.0 and pbx <= 0.0:
            continue  # behind the sensor
        if ch * pay - sh * pax > 0.0 and ch * pby - sh * pbx > 0.0:
            continue  # left of the fan
        if ch * pay + sh * pax < 0.0 and ch * pby + sh * pbx < 0.0:
            continue  # right of the fan
        ex = pbx - pax
        ey = pby - pay
        nt = ex * pay - ey * pax
        if nt == 0.0:
            continue  # the segment's line passes through the sensor: no ray has t > 0
        sgn = 1.0 if nt > 0.0 else -1.0
        ant = abs(nt)
        for j in range(n_lanes):
            det = (ex * cy[j] - ey * cx[j]) * sgn
            nu = (cx[j] * pay - cy[j] * pax) * sgn
            t = ant / det
            hit = (det > 0.0) & (nu >= 0.0) & (nu <= det) & (t < best[j]) & (t <= length)
            best[j] = t if hit else best[j]
            refl[j] = rf if hit else refl[j]


@jit_inline
def _ir_scan(world, pose, rng, out, scratch):
    """Fill ``out[:S]`` with the IR readings at ``pose``.

    ``scratch`` is the robot's own work array (layout in :mod:`qlwr.sim.packed`): the
    rays' hit distances and reflectivities, the pose at which the per-sensor candidate
    lists were built, the lists, and the lanes of :func:`_fan_scan`.
    ``world.seg_aux`` holds each segment's midpoint and half-length (its bounding
    circle). The candidate lists only skip segments that no ray can reach, so the
    readings are exactly those of testing every segment against every ray. The
    sensors' noise is drawn after all the rays, one draw per sensor in sensor order.
    """
    x = pose[0]
    y = pose[1]
    theta = pose[2]
    params = world.params
    n_ir = world.ir_origin.shape[0]
    n_seg = world.seg.shape[0]
    n_rays = world.ray_dir.shape[0]
    cache = 2 * n_rays
    alpha = params[P_SCAN_CACHE_RAD]
    dth = abs(theta - scratch[cache + CACHE_THETA])
    if dth > alpha:  # only then can wrapping across +-pi matter; skip the fmod otherwise
        dth = abs(_wrap_angle(theta - scratch[cache + CACHE_THETA]))
    # The apex moves at most |centre shift| + radius * turn; comparing squares against
    # the remaining slack avoids a hypot on every step.
    slack = params[P_SCAN_CACHE_M] - params[P_RADIUS] * dth
    ddx = x - scratch[cache + CACHE_X]
    ddy = y - scratch[cache + CACHE_Y]
    if (
        scratch[cache + CACHE_VALID] == 0.0
        or dth > alpha
        or slack < 0.0
        or ddx * ddx + ddy * ddy > slack * slack
    ):
        _scan_candidates(world, x, y, theta, scratch)
    base = cache + CACHE_LEN
    stride = 1 + CAND_LEN * n_seg
    n_lanes = world.lane_dx.shape[0]
    lanes = base + n_ir * stride
    c = math.cos(theta)
    s = math.sin(theta)
    length = params[P_RAY_LENGTH]
    gain = params[P_IR_GAIN]
    vmax = params[P_IR_MAX]
    noise = params[P_IR_NOISE]
    integer = params[P_IR_INTEGER] != 0.0
    for k in range(n_ir):
        ox = x + c * world.ir_origin[k, 0] - s * world.ir_origin[k, 1]
        oy = y + s * world.ir_origin[k, 0] + c * world.ir_origin[k, 1]
        ux = c * world.ir_dir[k, 0] - s * world.ir_dir[k, 1]
        uy = s * world.ir_dir[k, 0] + c * world.ir_dir[k, 1]
        l0 = world.lane_start[k]
        l1 = world.lane_start[k + 1]
        _fan_scan(
            world.lane_dx[l0:l1],
            world.lane_dy[l0:l1],
            scratch[lanes + l0 : lanes + l1],
            scratch[lanes + n_lanes + l0 : lanes + n_lanes + l1],
            scratch,
            base + k * stride,
            ox,
            oy,
            ux,
            uy,
            world.ir_cone[k, 0],
            world.ir_cone[k, 1],
            length,
        )
        r0 = world.ray_start[k]
        r1 = world.ray_start[k + 1]
        acc = 0.0
        for j in range(r1 - r0):
            tj = scratch[lanes + l0 + j]
            rj = scratch[lanes + n_lanes + l0 + j]
            scratch[r0 + j] = tj
            scratch[n_rays + r0 + j] = rj
            d = max(tj, _MIN_RAY_T)
            ret = rj / (d * d)  # 0 for a ray that saw nothing
            acc += ret if tj <= length else 0.0
        out[k] = gain * acc / (r1 - r0)
    for k in range(n_ir):
        v = out[k]
        if noise > 0.0:
            v += noise * rand_normal(rng)
        v = min(max(v, 0.0), vmax)
        if integer:
            v = np.rint(v)
        out[k] = v


@jit_inline
def sense_robot(world, robot):
    """Release the robot's switches and read its IR sensors where it stands."""
    n_ir = world.ir_origin.shape[0]
    for j in range(n_ir, robot.obs.shape[0]):
        robot.obs[j] = 0.0
    _ir_scan(world, robot.pose, robot.rng, robot.obs, robot.scratch)


@jit_inline
def step_robot(world, robot, action):
    """Apply ``action`` (0 forward, 1 left, 2 right, 3 back up) to the robot in place,
    then sense. ``robot.obs`` receives the IR readings followed by the switch states.
    Returns 1 if the robot collided during the step, else 0."""
    params = world.params
    pose = robot.pose
    n_ir = world.ir_origin.shape[0]
    bumps = robot.obs[n_ir:]
    bumps[:] = 0.0
    collided = 0
    turn_noise = params[P_TURN_NOISE]
    motion_noise = params[P_MOTION_NOISE]
    dtheta = 0.0
    if turn_noise > 0.0:
        dtheta = turn_noise * rand_normal(robot.rng)
    if action == 0 or action == 3:
        dist = params[P_FORWARD] if action == 0 else -params[P_BACKUP]
        if motion_noise > 0.0:
            dist *= 1.0 + motion_noise * rand_normal(robot.rng)
        collided = _move(world, pose, dist, dtheta, bumps)
    else:
        turn = params[P_TURN] if action == 1 else -params[P_TURN]
        pose[2] = _wrap_angle(pose[2] + turn + dtheta)
    _ir_scan(world, pose, robot.rng, robot.obs, robot.scratch)
    return collided


# --------------------------------------------------------------------------- placement
@jit_step
def _is_free(x, y, r, seg):
    """True when a robot of radius ``r`` centred at ``(x, y)`` lies in free space.

    Free space is inside the wall and outside every obstacle; since all polygons are
    closed, that is an odd number of crossings of a ray towards +x (even-odd rule).
    """
    crossings = 0
    r2 = r * r
    for i in range(seg.shape[0]):
        x1 = seg[i, 0]
        y1 = seg[i, 1]
        x2 = seg[i, 2]
        y2 = seg[i, 3]
        if _point_segment_dist2(x, y, x1, y1, x2, y2) < r2:
            return False
        if (y1 > y) != (y2 > y):
            xc = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if xc > x:
                crossings += 1
    return crossings % 2 == 1


@jit_step
def _sample_free_pose(rng, bounds, r, seg, pose):
    """Draw a uniformly random collision-free pose into ``pose``; False on failure."""
    for _ in range(100000):
        x = bounds[0] + (bounds[2] - bounds[0]) * rand_uniform(rng)
        y = bounds[1] + (bounds[3] - bounds[1]) * rand_uniform(rng)
        if _is_free(x, y, r, seg):
            pose[0] = x
            pose[1] = y
            pose[2] = -np.pi + 2.0 * np.pi * rand_uniform(rng)
            return True
    return False


# --------------------------------------------------------------------------- loops
@jit_step
def _run_random(world, robot, n_steps):
    """Drive one robot with uniformly random actions for ``n_steps``; returns the
    number of collisions. The raw-kernel benchmark and the soak tests use it."""
    collisions = 0
    for _ in range(n_steps):
        a = rand_int(robot.rng, 4)
        collisions += step_robot(world, robot, a)
    return collisions


@jit_parallel_step
def _step_batch(world, robots, actions, collided):
    """Step every robot ``m`` by ``actions[m]``, in parallel over robots."""
    for m in prange(robots.pose.shape[0]):
        collided[m] = step_robot(world, robot_at(robots, m), actions[m])


@jit_parallel_step
def _run_random_batch(world, robots, n_steps, collisions):
    """Drive every robot with random actions for ``n_steps``, in parallel."""
    for m in prange(robots.pose.shape[0]):
        collisions[m] = _run_random(world, robot_at(robots, m), n_steps)


@jit_parallel_step
def _sense_batch(world, robots):
    """Read every robot's IR sensors without moving; switches read released."""
    for m in prange(robots.pose.shape[0]):
        sense_robot(world, robot_at(robots, m))
