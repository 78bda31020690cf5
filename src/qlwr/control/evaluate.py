"""Evaluating controllers in the simulator: runs to the first collision, long recovery runs.

The thesis compared controllers by the steps until the first collision (4.4, 5.5),
from many start poses; after a bump, it checked that the LWR controller recovers
without spinning in place or advancing into the same wall again (5.5), and it asked
of a good controller that it covers all of the reachable area (4.1).

* :func:`start_poses`: uniformly random collision-free poses, shared by all the
  conditions of a comparison.
* :func:`first_collision_runs`: one run per start pose, in parallel over runs.
* :func:`recovery_run`: one long run with collisions, coverage and stuck windows.

Built-in controllers, and any other :class:`~qlwr.control.base.KernelController`
such as the deep baselines' policies, run inside the numba kernels here (no Python
per step). Any other callable ``obs -> action`` runs in a Python loop with the same
semantics: same sensing, same order of random draws, same results for the same controller.

Every run has its own xoshiro generator (``make_states(seed, n)``, one per start
pose), used for the simulator's noise and by the random controller, so results do
not depend on the number of threads or their scheduling. Per step the controller
draws first, then the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numba
import numpy as np
from numba import prange

from qlwr._numba import jit, jit_parallel, jit_step
from qlwr.control.policy import C_IWORK, C_WORK, _policy_action
from qlwr.sim import (
    Arena,
    RobotState,
    World,
    check_pose,
    check_poses,
    robot_at,
    sense,
    sense_robot,
    step_robot,
)
from qlwr.sim.robot import N_ACTIONS, RobotConfig

STUCK_WINDOW_STEPS = 2000
"""Steps per stuck-detection window (100 s of robot time at the 50 ms control period)."""

STALL_EXTENT_M = 0.17
"""The stall rule's extent: a robot whose positions over a window of
:data:`STUCK_WINDOW_STEPS` steps fit in a box with sides below this (the robot's
diameter) has stalled."""

COLLISION_CAP = 100_000
"""Default number of collision positions a recovery run keeps (the first ones)."""

_CHUNK = 4096  # steps per bookkeeping call of the Python fallback

# Entries of the int64 tally of a recovery run.
T_COLLISIONS = 0
T_STORED = 1


# --------------------------------------------------------------------------- kernels
@jit_step
def _tail_box(t, max_steps, tail_steps, x, y, box):
    """Grow ``box`` (``xmin, xmax, ymin, ymax``) by ``(x, y)`` if step ``t`` is one of
    the last ``tail_steps`` of a run capped at ``max_steps``."""
    if t == max_steps - tail_steps:
        box[0] = x
        box[1] = x
        box[2] = y
        box[3] = y
    elif t > max_steps - tail_steps:
        box[0] = min(box[0], x)
        box[1] = max(box[1], x)
        box[2] = min(box[2], y)
        box[3] = max(box[3], y)


@jit_step
def _onset_push(t, x, y, extent, xs, ys, dq, ends):
    """Add the position after step ``t + 1`` (``t`` counts from 0) to the sliding
    window of the last ``xs.shape[0]`` positions; the window's first step (counting
    from 1) if the window is full and its positions fit in a box with sides below
    ``extent``, else 0.

    The window's extremes come from four monotonic queues (``dq[k]``, ring buffers
    of position indices for the lowest x, highest x, lowest y and highest y; ``ends``
    holds each queue's head and tail counters), so a step costs O(1) amortised.
    The NumPy twin is :func:`stall_onset`."""
    window = xs.shape[0]
    xs[t % window] = x
    ys[t % window] = y
    for k in range(4):
        v = x if k < 2 else y
        lo = ends[2 * k]
        hi = ends[2 * k + 1]
        while lo < hi and dq[k, lo % window] <= t - window:
            lo += 1
        while hi > lo:
            j = dq[k, (hi - 1) % window] % window
            w = xs[j] if k < 2 else ys[j]
            if (w >= v) if k % 2 == 0 else (w <= v):
                hi -= 1
            else:
                break
        dq[k, hi % window] = t
        ends[2 * k] = lo
        ends[2 * k + 1] = hi + 1
    if t < window - 1:
        return 0
    x_lo = xs[dq[0, ends[0] % window] % window]
    x_hi = xs[dq[1, ends[2] % window] % window]
    y_lo = ys[dq[2, ends[4] % window] % window]
    y_hi = ys[dq[3, ends[6] % window] % window]
    if max(x_hi - x_lo, y_hi - y_lo) < extent:
        return t - window + 2
    return 0


def stall_onset(xy: np.ndarray, window: int, extent: float) -> int:
    """The first step (counting from 1) of the first window of ``window`` positions
    that fit in a box with sides below ``extent``, or 0 if there is none.

    Parameters
    ----------
    xy
        ``(n, 2)`` positions after steps 1 to ``n``.
    window
        Positions per window.
    extent
        The box's largest side must be below this (metres).

    Returns
    -------
    int
        The onset, or 0. The NumPy twin of the evaluation kernels' running test
        (:func:`_onset_push`).
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.shape[0] < window:
        return 0
    views = np.lib.stride_tricks.sliding_window_view(xy, window, axis=0)  # (m, 2, window)
    sides = views.max(axis=2) - views.min(axis=2)
    hits = np.flatnonzero(sides.max(axis=1) < extent)
    return int(hits[0]) + 1 if hits.size else 0


@jit
def _first_collision_one(world, robot, max_steps, spec, track):
    """Drive ``robot`` from where it stands until the first collision; the steps taken
    (including the colliding one), or ``max_steps + 1`` if none happened. The robot
    ends where it stopped. ``track`` receives the metres travelled (the sum of the
    straight distances between consecutive positions); for a run that reaches the
    cap, the largest side of the bounding box of its last ``track[1]`` positions
    (given on entry as a step count; see :func:`_tail_box`); and the run's stall
    onset (:func:`_onset_push`, over windows of ``track[1]`` positions with the
    extent given in ``track[2]``; 0 if the robot never stalled).

    This wrapper allocates the controller's work arrays; the steps run in
    :func:`_first_collision_steps`, without reference counting."""
    work = np.zeros(int(spec.cparams[C_WORK]))
    iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
    box = np.zeros(4)
    window = max(1, int(track[1]))
    xs = np.zeros(window)
    ys = np.zeros(window)
    dq = np.zeros((4, window), dtype=np.int64)
    ends = np.zeros(8, dtype=np.int64)
    return _first_collision_steps(
        world, robot, max_steps, spec, track, work, iwork, box, xs, ys, dq, ends
    )


@jit_step
def _first_collision_steps(
    world, robot, max_steps, spec, track, work, iwork, box, xs, ys, dq, ends
):
    """The steps of :func:`_first_collision_one`, on its work arrays."""
    pose = robot.pose
    tail = min(int(track[1]), max_steps)
    extent = track[2]
    onset = 0
    metres = 0.0
    track[1] = math.nan
    sense_robot(world, robot)
    for t in range(max_steps):
        x0 = pose[0]
        y0 = pose[1]
        a = _policy_action(robot.obs, robot.rng, spec, work, iwork)
        hit = step_robot(world, robot, a)
        metres += math.hypot(pose[0] - x0, pose[1] - y0)
        if onset == 0:
            onset = _onset_push(t, pose[0], pose[1], extent, xs, ys, dq, ends)
        if hit:
            track[0] = metres
            track[2] = onset
            return t + 1
        _tail_box(t, max_steps, tail, pose[0], pose[1], box)
    track[0] = metres
    track[1] = max(box[1] - box[0], box[3] - box[2])
    track[2] = onset
    return max_steps + 1


@jit_parallel
def _first_collision_batch(world, robots, max_steps, spec, track, steps):
    """:func:`_first_collision_one` for every robot of the batch, in parallel over runs."""
    for m in prange(robots.pose.shape[0]):
        steps[m] = _first_collision_one(world, robot_at(robots, m), max_steps, spec, track[m])


class RecoveryTrack(NamedTuple):
    """What a recovery run records as it goes, as the one value :func:`_track` updates."""

    cov: np.ndarray
    """``x0, y0, cell`` of the coverage grid (metres)."""
    counts: np.ndarray
    """``(ny, nx)`` steps that ended in each cell."""
    window_steps: int
    """Steps per stuck-detection window."""
    box: np.ndarray
    """The running ``xmin, xmax, ymin, ymax`` of the current window."""
    extents: np.ndarray
    """Largest side of each full window's bounding box."""
    coll_xy: np.ndarray
    """``(cap, 2)`` positions of the first collisions."""
    tally: np.ndarray
    """int64 ``T_COLLISIONS``, ``T_STORED``."""


@jit_step
def _track(t, x, y, hit, rec):
    """Book-keeping of step ``t`` of a recovery run, the robot now at ``(x, y)``.

    ``rec`` is a :class:`RecoveryTrack`; the window's box is written as its largest
    side to ``rec.extents[t // window_steps]`` at the window's last step.
    """
    cov = rec.cov
    counts = rec.counts
    window_steps = rec.window_steps
    box = rec.box
    extents = rec.extents
    coll_xy = rec.coll_xy
    tally = rec.tally
    nx = counts.shape[1]
    ny = counts.shape[0]
    ix = min(max(math.floor((x - cov[0]) / cov[2]), 0), nx - 1)
    iy = min(max(math.floor((y - cov[1]) / cov[2]), 0), ny - 1)
    counts[iy, ix] += 1
    if hit:
        n = tally[T_STORED]
        if n < coll_xy.shape[0]:
            coll_xy[n, 0] = x
            coll_xy[n, 1] = y
            tally[T_STORED] = n + 1
        tally[T_COLLISIONS] += 1
    r = t % window_steps
    if r == 0:
        box[0] = x
        box[1] = x
        box[2] = y
        box[3] = y
    else:
        box[0] = min(box[0], x)
        box[1] = max(box[1], x)
        box[2] = min(box[2], y)
        box[3] = max(box[3], y)
    if r == window_steps - 1:
        w = t // window_steps
        if w < extents.shape[0]:
            extents[w] = max(box[1] - box[0], box[3] - box[2])


@jit_step
def _track_chunk(t0, xy, hits, n, rec):
    """:func:`_track` for the first ``n`` steps of a chunk starting at step ``t0``."""
    for i in range(n):
        _track(t0 + i, xy[i, 0], xy[i, 1], hits[i], rec)


@jit
def _recovery(world, robot, n_steps, spec, rec):
    """Drive ``robot`` for ``n_steps`` from where it stands with the controller,
    tracking coverage, collisions and stuck windows into ``rec`` (see :func:`_track`).
    The steps run in :func:`_recovery_steps` on the work arrays allocated here."""
    work = np.zeros(int(spec.cparams[C_WORK]))
    iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
    _recovery_steps(world, robot, n_steps, spec, rec, work, iwork)


@jit_step
def _recovery_steps(world, robot, n_steps, spec, rec, work, iwork):
    """The steps of :func:`_recovery`, on its work arrays, without reference counting."""
    pose = robot.pose
    sense_robot(world, robot)
    for t in range(n_steps):
        a = _policy_action(robot.obs, robot.rng, spec, work, iwork)
        hit = step_robot(world, robot, a)
        _track(t, pose[0], pose[1], hit, rec)


# --------------------------------------------------------------------------- helpers
def _as_world(world: World | Arena | str) -> World:
    return world if isinstance(world, World) else World(world)


def _check_controller(controller: Any) -> Any:
    """The controller's kernel spec, or ``None`` for the Python path."""
    spec_of = getattr(controller, "kernel_spec", None)
    spec = spec_of() if callable(spec_of) else None
    if spec is None and not callable(controller):
        raise TypeError(
            f"controller: expected a callable obs -> action, got {type(controller).__name__}"
        )
    return spec


def _check_count(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")
    return int(value)


def _action_of(controller: Callable[[np.ndarray], Any], obs: np.ndarray) -> int:
    a = controller(obs.copy())
    try:
        ai = int(a)
    except (TypeError, ValueError):
        ai = -1
    if ai != a or not 0 <= ai < N_ACTIONS:
        raise ValueError(
            f"controller returned {a!r}; expected an integer action in 0..{N_ACTIONS - 1}"
        )
    return ai


def start_poses(
    arena: Arena | World | str,
    n: int,
    seed: int = 0,
    radius: float | None = None,
    margin: float = 0.0,
) -> np.ndarray:
    """Uniformly random collision-free start poses, the same for every condition.

    Parameters
    ----------
    arena
        Arena, its name or path, or a world (whose robot radius is the default).
    n
        Number of poses.
    seed
        Seed of ``numpy.random.default_rng``; the poses depend on nothing else.
    radius
        Robot radius in metres (default: the world's robot, else the TJ Pro's).
    margin
        Extra clearance in metres.

    Returns
    -------
    ndarray of shape (n, 3)
        Rows ``x_m, y_m, theta_rad``.

    Examples
    --------
    >>> start_poses("arena1", 2, seed=0).shape
    (2, 3)
    """
    if isinstance(arena, World):
        r = arena.robot.radius_m if radius is None else radius
        a = arena.arena
    else:
        r = RobotConfig().radius_m if radius is None else radius
        a = World(arena).arena if not isinstance(arena, Arena) else arena
    return a.sample_free_poses(np.random.default_rng(seed), int(n), float(r), float(margin))


# --------------------------------------------------------------------------- first collision
class FirstCollisions(NamedTuple):
    """Result of :func:`first_collision_runs`, one entry per start pose."""

    steps: np.ndarray
    """Steps until the first collision, the colliding step included (int64);
    ``max_steps`` for a censored run."""
    censored: np.ndarray
    """True where no collision happened within ``max_steps``."""
    collision_xy: np.ndarray
    """``(n, 2)`` position of the robot after the colliding step (metres); NaN if censored."""
    metres: np.ndarray
    """Metres the robot's centre travelled before the first collision (or the cap): a
    measure that turning in place cannot inflate."""
    tail_extent_m: np.ndarray
    """For a censored run, the largest side of the bounding box of its last
    ``tail_steps`` positions (metres); NaN for a run that collided."""
    stall_onset: np.ndarray
    """The run's first step (counting from 1) of the first window of ``tail_steps``
    positions that fit in a box with sides below ``stall_extent_m`` (int64): where
    the robot stopped making progress; 0 if it never did before the run ended.
    A collision after the onset does not clear it."""

    def stalled(self, extent_m: float) -> np.ndarray:
        """True for a run that reached the cap while its last ``tail_steps`` positions
        stayed within ``extent_m`` (one body diameter, say): a robot turning in place
        or shuttling on the spot, not one that avoids collisions."""
        return stalled_runs(self.censored, self.tail_extent_m, extent_m)


def stalled_runs(censored: np.ndarray, tail_extent_m: np.ndarray, extent_m: float) -> np.ndarray:
    """The stall rule: censored, and the last steps stayed within ``extent_m``
    (``tail_extent_m`` is NaN for runs that collided)."""
    with np.errstate(invalid="ignore"):
        return np.asarray(censored, dtype=bool) & (np.asarray(tail_extent_m) < extent_m)


def first_collision_runs(
    world: World | Arena | str,
    controller: Any,
    start_poses: Any,
    max_steps: int = 100_000,
    seed: int = 0,
    tail_steps: int = STUCK_WINDOW_STEPS,
    stall_extent_m: float = STALL_EXTENT_M,
) -> FirstCollisions:
    """Time until task failure: run from every start pose until the first collision.

    Each run places the robot at its pose with the switches released, senses, then
    repeats: the controller chooses an action on the latest observation (greedily;
    the random controller draws from the run's generator), the simulator steps.
    The run ends at the first step that collides, or after ``max_steps`` steps
    (censored). Every run also records the metres it travelled, if censored how far
    it moved in its last ``tail_steps`` steps (see :meth:`FirstCollisions.stalled`),
    and its stall onset: the first step of the first window of ``tail_steps``
    positions within ``stall_extent_m`` (:func:`stall_onset`).

    Parameters
    ----------
    world
        The world (or arena, name or path with the default robot).
    controller
        A built-in controller (runs inside the kernel, in parallel over runs) or
        any callable ``obs -> action`` (a Python loop, one run after the other).
    start_poses
        ``(n, 3)`` rows ``x_m, y_m, theta_rad``; each must be free.
    max_steps
        Step cap of a run.
    seed
        Seed of the runs' generators (``make_states(seed, n)``).
    tail_steps
        Steps at the end of a censored run whose bounding box is measured, and the
        length of the windows in which a stall is looked for.
    stall_extent_m
        A window whose positions fit in a box with sides below this is a stall.

    Returns
    -------
    FirstCollisions
        ``(steps, censored, collision_xy, metres, tail_extent_m, stall_onset)``.

    Examples
    --------
    >>> from qlwr.control import ForwardController
    >>> poses = start_poses("arena1", 4, seed=0)
    >>> res = first_collision_runs("arena1", ForwardController(), poses)
    >>> bool(res.censored.any()), res.steps.shape, bool((res.metres > 0).all())
    (False, (4,), True)
    """
    from qlwr.sim.rng import make_states

    w = _as_world(world)
    spec = _check_controller(controller)
    poses = check_poses(w, start_poses, "start_poses")
    cap = _check_count("max_steps", max_steps, 1)
    tail = _check_count("tail_steps", tail_steps, 1)
    extent = float(stall_extent_m)
    if not (math.isfinite(extent) and extent > 0):
        raise ValueError(f"stall_extent_m: expected a finite number of metres > 0, got {extent}")
    n = poses.shape[0]
    robots = w.new_robot(make_states(seed, n))
    robots.pose[:] = poses
    steps = np.zeros(n, dtype=np.int64)
    track = np.zeros((n, 3))
    track[:, 1] = tail
    track[:, 2] = extent
    if n and spec is not None:
        # Run lengths are heavy-tailed: hand runs to threads one at a time.
        chunk = numba.set_parallel_chunksize(1)
        try:
            _first_collision_batch(w.arrays, robots, cap, spec, track, steps)
        finally:
            numba.set_parallel_chunksize(chunk)
    elif n:
        for m in range(n):
            robot = RobotState(robots.pose[m], robots.rng[m], robots.obs[m], robots.scratch[m])
            steps[m] = _first_collision_python(w, controller, robot, cap, track[m])
    censored = steps > cap
    steps[censored] = cap
    xy = robots.pose[:, :2].copy()
    xy[censored] = np.nan
    onset = track[:, 2].astype(np.int64)
    return FirstCollisions(steps, censored, xy, track[:, 0].copy(), track[:, 1].copy(), onset)


def _first_collision_python(w, controller, robot, cap, track) -> int:
    """The Python twin of :func:`_first_collision_one` for any callable controller."""
    pose = robot.pose
    tail = min(int(track[1]), cap)
    box = np.zeros(4)
    window = max(1, int(track[1]))
    xs, ys = np.zeros(window), np.zeros(window)
    dq, ends = np.zeros((4, window), dtype=np.int64), np.zeros(8, dtype=np.int64)
    extent = track[2]
    onset = 0
    metres = 0.0
    track[1] = math.nan
    sense(w, robot)
    for t in range(cap):
        x0, y0 = pose[0], pose[1]
        a = _action_of(controller, robot.obs)
        hit = step_robot(w.arrays, robot, a)
        metres += math.hypot(pose[0] - x0, pose[1] - y0)
        if onset == 0:
            onset = _onset_push(t, pose[0], pose[1], extent, xs, ys, dq, ends)
        if hit:
            track[0] = metres
            track[2] = onset
            return t + 1
        _tail_box(t, cap, tail, pose[0], pose[1], box)
    track[0] = metres
    track[1] = max(box[1] - box[0], box[3] - box[2])
    track[2] = onset
    return cap + 1


# --------------------------------------------------------------------------- recovery
@dataclass(frozen=True, eq=False)
class RecoveryResult:
    """What a long run with one controller showed (see :func:`recovery_run`)."""

    steps: int
    """Steps taken."""
    collisions: int
    """Steps that collided."""
    collision_xy: np.ndarray
    """``(m, 2)`` positions after the first ``m <= collision_cap`` collisions (metres)."""
    coverage: np.ndarray
    """``(ny, nx)`` int64: steps that ended in each cell; row 0 is the lowest y."""
    extent: np.ndarray
    """``xmin, xmax, ymin, ymax`` of the coverage grid (for ``imshow(origin="lower")``)."""
    reachable: np.ndarray
    """``(ny, nx)`` bool: cells whose centre is free for the robot's body."""
    window_steps: int
    """Steps per stuck-detection window."""
    window_extent_m: np.ndarray
    """Largest side of the bounding box of the positions in every full window (metres)."""
    stuck_extent_m: float
    """A window whose extent is below this counts as stuck."""
    final_pose: np.ndarray
    """The pose after the last step."""

    @property
    def collisions_per_10k(self) -> float:
        """Collisions per 10,000 steps."""
        return 1e4 * self.collisions / self.steps if self.steps else 0.0

    @property
    def coverage_fraction(self) -> float:
        """Fraction of the reachable cells the robot ended at least one step in."""
        n = int(self.reachable.sum())
        return float(((self.coverage > 0) & self.reachable).sum() / n) if n else 0.0

    @property
    def stuck(self) -> np.ndarray:
        """Bool per full window: the robot stayed within ``stuck_extent_m``."""
        return self.window_extent_m < self.stuck_extent_m

    @property
    def stuck_windows(self) -> int:
        """Number of stuck windows."""
        return int(self.stuck.sum())

    @property
    def n_windows(self) -> int:
        """Number of full windows."""
        return int(self.window_extent_m.shape[0])

    @property
    def stuck_fraction(self) -> float:
        """Fraction of the full windows that are stuck (NaN without a full window)."""
        return self.stuck_windows / self.n_windows if self.n_windows else math.nan

    def summary(self) -> dict[str, float]:
        """The scalar results as a dict."""
        return {
            "steps": float(self.steps),
            "collisions": float(self.collisions),
            "collisions_per_10k": self.collisions_per_10k,
            "coverage_fraction": self.coverage_fraction,
            "stuck_windows": float(self.stuck_windows),
            "n_windows": float(self.n_windows),
            "stuck_fraction": self.stuck_fraction,
        }


def recovery_run(
    world: World | Arena | str,
    controller: Any,
    start_pose: Any,
    n_steps: int,
    seed: int = 0,
    grid_cell_m: float = 0.05,
    window_steps: int = STUCK_WINDOW_STEPS,
    stuck_extent_m: float | None = None,
    collision_cap: int = COLLISION_CAP,
) -> RecoveryResult:
    """One long run: collisions, coverage of the reachable area and stuck windows.

    The robot starts at ``start_pose`` (sensing with the switches released) and
    the controller drives it for ``n_steps``, through every collision. After every
    step the robot's position is counted in a coverage grid over the arena's
    bounding box (cell ``grid_cell_m``; the layout of ``Arena.free_grid``).

    Stuck rule: the run is cut into consecutive windows of ``window_steps`` steps
    (a last partial window is ignored). A window is *stuck* when the bounding box of
    the robot's centre positions over its steps has both sides shorter than
    ``stuck_extent_m`` (default: the robot's diameter): in 2,000 steps (up to 10 m
    of travel) the robot never got one body length away. Spinning in place,
    advance-retreat loops against a wall and dithering between two headings are
    stuck; exploring, wall following and even a random walk mostly are not.

    Parameters
    ----------
    world
        The world (or arena, name or path with the default robot).
    controller
        A built-in controller (one kernel call) or any callable ``obs -> action``.
    start_pose
        ``(x_m, y_m, theta_rad)``, free.
    n_steps
        Steps to run.
    seed
        Seed of the run's generator (``make_states(seed, 1)[0]``).
    grid_cell_m
        Coverage cell size in metres.
    window_steps
        Steps per stuck-detection window.
    stuck_extent_m
        Stuck threshold in metres (default ``2 * radius``).
    collision_cap
        How many collision positions to keep (the first ones).

    Returns
    -------
    RecoveryResult

    Examples
    --------
    >>> from qlwr.control import RandomController
    >>> pose = start_poses("arena1", 1, seed=0)[0]
    >>> res = recovery_run("arena1", RandomController(), pose, 4000)
    >>> res.steps, res.n_windows
    (4000, 2)
    """
    from qlwr.sim.rng import make_states

    w = _as_world(world)
    spec = _check_controller(controller)
    pose = check_pose(w, start_pose, "start_pose")
    n = _check_count("n_steps", n_steps, 0)
    win = _check_count("window_steps", window_steps, 1)
    cap = _check_count("collision_cap", collision_cap, 0)
    if not (math.isfinite(grid_cell_m) and grid_cell_m > 0.0):
        raise ValueError(f"grid_cell_m: expected a cell size > 0 in metres, got {grid_cell_m!r}")
    r = w.robot.radius_m
    thr = 2.0 * r if stuck_extent_m is None else float(stuck_extent_m)
    xs, ys, free = w.arena.free_grid(r, grid_cell_m)
    xmin, ymin, _, _ = w.arena.bounds
    cov = np.array([xmin, ymin, grid_cell_m])
    counts = np.zeros(free.shape, dtype=np.int64)
    extents = np.zeros(n // win)
    coll_xy = np.zeros((cap, 2))
    tally = np.zeros(2, dtype=np.int64)
    robot = w.new_robot(make_states(seed, 1)[0])
    robot.pose[:] = pose
    rec = RecoveryTrack(cov, counts, win, np.zeros(4), extents, coll_xy, tally)
    if spec is not None:
        _recovery(w.arrays, robot, n, spec, rec)
    else:
        _recovery_python(w, controller, robot, n, rec)
    xmax = xmin + xs.shape[0] * grid_cell_m
    ymax = ymin + ys.shape[0] * grid_cell_m
    return RecoveryResult(
        steps=n,
        collisions=int(tally[T_COLLISIONS]),
        collision_xy=coll_xy[: tally[T_STORED]].copy(),
        coverage=counts,
        extent=np.array([xmin, xmax, ymin, ymax]),
        reachable=free,
        window_steps=win,
        window_extent_m=extents,
        stuck_extent_m=thr,
        final_pose=robot.pose,
    )


def _recovery_python(w, controller, robot, n, rec) -> None:
    """The Python twin of :func:`_recovery` for any callable controller."""
    sense(w, robot)
    xy = np.zeros((_CHUNK, 2))
    hits = np.zeros(_CHUNK, dtype=np.int64)
    done = 0
    while done < n:
        k = min(_CHUNK, n - done)
        for i in range(k):
            a = _action_of(controller, robot.obs)
            hits[i] = step_robot(w.arrays, robot, a)
            xy[i, 0] = robot.pose[0]
            xy[i, 1] = robot.pose[1]
        _track_chunk(done, xy, hits, k, rec)
        done += k


__all__ = [
    "STALL_EXTENT_M",
    "STUCK_WINDOW_STEPS",
    "FirstCollisions",
    "RecoveryResult",
    "first_collision_runs",
    "recovery_run",
    "stall_onset",
    "start_poses",
]
