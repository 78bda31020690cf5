"""Where the time of one step goes: ``qlwr bench --profile``.

A training step and an LWR-controller step are split into their parts by differences
of whole loops, each the one before with one part taken away, so the parts add up to
the step. The trajectories are recorded first (a Q-learner after a warm-up, an LWR
controller over its table); then, over that same recorded drive: the learner's or
controller's whole step, the simulator's step alone (the recorded actions replayed),
the scans alone at the poses the steps reached (no move), the same scans with the IR
noise off (no noise draws), and the candidate-list rebuilds alone where the scans
rebuilt them. Quantising, the policy and its LWR search and regression are timed on
the recorded observations and queries. Every loop is timed by the thread's CPU time,
the best of ``repeats``; a difference of two loops can come out slightly negative
where a part costs less than the loops' timing noise.

The timing loops call the model's kernels unchanged, without reference counting as
in the real step (``jit_step``); the replay loops are checked
(``tests/test_profile.py``) to reproduce the recorded readings and actions exactly,
so what is timed is what runs.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from qlwr._benchmarks import cpu_seconds
from qlwr._numba import jit, jit_step
from qlwr.approx._kernels import (
    NeighbourScratch,
    _knn_indices,
    _knn_indices_cols,
    _lwr_combine,
    _lwr_weights,
    new_scratch,
)
from qlwr.control.policy import C_GROUP_COL, C_IWORK, C_WORK, _policy_action
from qlwr.learn.quantize import _state_of
from qlwr.sim import step_robot
from qlwr.sim.packed import CACHE_THETA, CACHE_X, CACHE_Y
from qlwr.sim.rng import rand_int, rand_uniform
from qlwr.sim.timing import time_rebuilds, time_scans
from qlwr.sim.world import World


# --------------------------------------------------------------------------- recording
@jit
def _record_drive(world, robot, spec, epsilon, explore_rng, rec_actions, rec):
    """Drive ``robot`` with the controller ``spec``, taking a uniformly random action
    with probability ``epsilon`` (drawn from ``explore_rng``, not the robot's stream).

    Keeps per step: the pose before and after (``rec[t, 0:3]``, ``rec[t, 3:6]``),
    the observation before (``rec[t, 6:6 + n_obs]``) and after (the next
    ``n_obs``), whether the scan rebuilt its candidate lists and whether it collided
    (the last two columns), and the action in ``rec_actions``.
    """
    work = np.zeros(int(spec.cparams[C_WORK]))
    iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
    cache = 2 * world.ray_dir.shape[0]
    sc = robot.scratch
    n_obs = robot.obs.shape[0]
    for t in range(rec_actions.shape[0]):
        for i in range(3):
            rec[t, i] = robot.pose[i]
        for i in range(n_obs):
            rec[t, 6 + i] = robot.obs[i]
        a = _policy_action(robot.obs, robot.rng, spec, work, iwork)
        if epsilon > 0.0 and rand_uniform(explore_rng) < epsilon:
            a = rand_int(explore_rng, 4)
        rec_actions[t] = a
        cx = sc[cache + CACHE_X]
        cy = sc[cache + CACHE_Y]
        ct = sc[cache + CACHE_THETA]
        hit = step_robot(world, robot, a)
        moved = sc[cache + CACHE_X] != cx or sc[cache + CACHE_Y] != cy
        rec[t, 6 + 2 * n_obs] = 1.0 if moved or sc[cache + CACHE_THETA] != ct else 0.0
        rec[t, 7 + 2 * n_obs] = hit
        for i in range(3):
            rec[t, 3 + i] = robot.pose[i]
        for i in range(n_obs):
            rec[t, 6 + n_obs + i] = robot.obs[i]


# --------------------------------------------------------------------------- timing loops
@jit_step
def _time_steps(world, robot, actions):
    hits = 0
    for t in range(actions.shape[0]):
        hits += step_robot(world, robot, actions[t])
    return hits


@jit_step
def _time_states(obs, quant):
    acc = 0
    for t in range(obs.shape[0]):
        acc += _state_of(obs[t], quant)
    return acc


@jit_step
def _time_policy(obs, rng, spec, work, iwork):
    acc = 0
    for t in range(obs.shape[0]):
        acc += _policy_action(obs[t], rng, spec, work, iwork)
    return acc


@jit_step
def _time_knn(XT, lo, hi, skip, queries, k, scratch):
    acc = 0.0
    for t in range(queries.shape[0]):
        _knn_indices_cols(XT, lo, hi, skip, queries[t], k, scratch)
        acc += scratch.dist[0]
    return acc


@jit_step
def _time_combine(X, Y, queries, settings, idx, dist, w, out, none):
    # The neighbours are found once per query outside the timed part: see profile_lwr.
    acc = 0.0
    k = settings.k
    for t in range(queries.shape[0]):
        _lwr_weights(dist[t], k, settings.kernel_id, settings.param, w)
        _lwr_combine(X, Y, queries[t], NeighbourScratch(idx[t], dist[t], w, none), k, settings, out)
        acc += out[0]
    return acc


# --------------------------------------------------------------------------- profiles
@dataclass
class Profile:
    """ns per step of each part of a step (they add up to it), and the step's own time."""

    what: str
    parts: dict[str, float]
    step_ns: float
    notes: dict[str, float]

    def rows(self) -> list[tuple[str, float, float]]:
        """``(part, ns per step, share of the step)``; the parts add up to the step."""
        return [(k, v, v / self.step_ns) for k, v in self.parts.items()]


@dataclass
class Trajectory:
    """A recorded drive: where the robot was, what it saw and did, step by step."""

    start_pose: tuple[float, float, float]
    seed: int
    actions: np.ndarray
    poses_before: np.ndarray
    poses_after: np.ndarray
    obs_before: np.ndarray
    obs_after: np.ndarray
    rebuilt: np.ndarray
    hits: np.ndarray


def record(world: World, spec, n_steps: int, epsilon: float = 0.0, seed: int = 7) -> Trajectory:
    """Drive ``n_steps`` with the controller ``spec`` (exploring with ``epsilon``) from a
    random free pose; the robot's noise stream is seeded with ``seed``."""
    from qlwr.sim.placement import place
    from qlwr.sim.rng import make_state

    robot = world.new_robot(make_state(seed))
    place(world, robot, None, make_state(seed + 1))
    start_pose = tuple(float(v) for v in robot.pose)
    n_obs = robot.obs.shape[0]
    actions = np.zeros(n_steps, np.int64)
    rec = np.zeros((n_steps, 8 + 2 * n_obs))
    _record_drive(world.arrays, robot, spec, float(epsilon), make_state(seed + 2), actions, rec)
    return Trajectory(
        start_pose,
        seed,
        actions,
        np.ascontiguousarray(rec[:, 0:3]),
        np.ascontiguousarray(rec[:, 3:6]),
        np.ascontiguousarray(rec[:, 6 : 6 + n_obs]),
        np.ascontiguousarray(rec[:, 6 + n_obs : 6 + 2 * n_obs]),
        rec[:, 6 + 2 * n_obs] != 0.0,
        rec[:, 7 + 2 * n_obs].astype(np.int64),
    )


def replay(world: World, traj: Trajectory):
    """A robot at ``traj``'s start with its noise stream: stepping it with
    ``traj.actions`` drives the recorded path again."""
    from qlwr.sim.placement import place
    from qlwr.sim.rng import make_state

    robot = world.new_robot(make_state(traj.seed))
    place(world, robot, traj.start_pose, make_state(traj.seed + 1))
    return robot


def _best_ns(func, n_per: int, *args, repeats: int = 3) -> float:
    """The best of ``repeats`` timings of ``func(*args)`` (compiled before timing), in
    ns of the thread's CPU time per item over ``n_per`` items."""
    func(*args)
    best = min(cpu_seconds(lambda: func(*args)) for _ in range(repeats))
    return best * 1e9 / max(n_per, 1)


def _quiet(world: World) -> World:
    """``world`` with the IR noise off (the same robot, arena and rays)."""
    sensors = dataclasses.replace(world.sensors, ir_noise=0.0)
    return World(world.arena, world.robot, sensors)


def _sim_parts(world: World, traj: Trajectory, repeats: int) -> tuple[dict, dict, float]:
    """The simulator's parts of a step along ``traj``, in ns per step, by differences.

    Four loops over the same recorded drive, each the one before with a part taken
    away: the whole step (:func:`_time_steps`), the scans alone at the poses the
    steps reached (no move, :func:`time_scans`), the same scans with the IR noise off
    (no noise draws), and the candidate-list rebuilds alone at the poses where the
    scans rebuilt them (:func:`time_rebuilds`). Each part is the difference of two of
    them, so the parts add up to the step.
    """
    from qlwr.sim.rng import make_state

    arrays = world.arrays
    n = traj.actions.shape[0]
    robot = replay(world, traj)
    step = _best_ns(_time_replay, n, world, traj, repeats=repeats)
    out = np.zeros(robot.obs.shape[0])

    def scans(w: World) -> float:
        return _best_ns(
            time_scans,
            n,
            w.arrays,
            traj.poses_after,
            make_state(traj.seed + 4),
            out,
            robot.scratch.copy(),
            repeats=repeats,
        )

    scan = scans(world)
    quiet = scans(_quiet(world))
    rebuild_poses = np.ascontiguousarray(traj.poses_after[traj.rebuilt])
    rebuild = _best_ns(
        time_rebuilds, n, arrays, rebuild_poses, robot.scratch.copy(), repeats=repeats
    )
    parts = {
        "move, collision, motion noise": step - scan,
        "IR noise draws": scan - quiet,
        "candidate-list rebuilds": rebuild,
        "IR rays (cached lists)": quiet - rebuild,
    }
    moving = (traj.actions == 0) | (traj.actions == 3)
    notes = {
        "rebuilds_per_step": float(traj.rebuilt.mean()),
        "moves_per_step": float(moving.mean()),
        "collisions_per_step": float(traj.hits.mean()),
        "sim_step_ns": step,
    }
    return parts, notes, step


def _time_replay(world: World, traj: Trajectory) -> int:
    return int(_time_steps(world.arrays, replay(world, traj), traj.actions))


def profile_training(
    world: World, n_steps: int = 300_000, warmup: int = 2_000_000, repeats: int = 3
) -> Profile:
    """Profile one Q-learning step (the ``train_updates_per_s`` trainer).

    Parameters
    ----------
    world
        Arena, robot and sensors (a preset's world).
    n_steps
        Steps of the recorded trajectory (and of every timing loop).
    warmup
        Q-learning steps before recording, so the policy is no longer the all-zero one.
    repeats
        Timings of every loop; each part is from the best of its loops' timings.
    """
    from qlwr.control.controllers import TableController
    from qlwr.learn.qlearning import QLearner, QLearningConfig
    from qlwr.learn.quantize import Quantizer

    learner = QLearner(world, Quantizer(), QLearningConfig(), seed=0)
    learner.run(warmup)
    train_ns = _best_ns(learner.run, n_steps, n_steps, repeats=repeats)
    # The learner's epsilon-greedy policy on its table, driven closed-loop.
    spec = TableController(learner.q, learner.quantizer).kernel_spec()
    traj = record(world, spec, n_steps, learner.config.epsilon)
    parts, notes, sim_step = _sim_parts(world, traj, repeats)
    quant = learner.quantizer.kernel_args()
    quantise = _best_ns(_time_states, n_steps, traj.obs_after, quant, repeats=repeats)
    parts["quantise"] = quantise
    parts["Q-update, epsilon-greedy, recording"] = train_ns - sim_step - quantise
    return Profile("training step (Q-learning)", parts, train_ns, notes)


def profile_lwr(
    world: World, n_steps: int = 300_000, train_steps: int = 2_000_000, repeats: int = 3
) -> Profile:
    """Profile one step of an LWR controller (``lwr_controller_steps_per_s``).

    Parameters
    ----------
    world
        Arena, robot and sensors.
    n_steps
        Controller steps recorded and timed.
    train_steps
        Q-learning steps behind the controller's table.
    repeats
        Timings of every loop; each part is from the best of its loops' timings.
    """
    from qlwr.control.bench import quick_lwr_controller
    from qlwr.control.evaluate import recovery_run, start_poses
    from qlwr.sim.rng import make_state

    ctrl = quick_lwr_controller(world, train_steps)
    spec = ctrl.kernel_spec()
    pose = start_poses(world, 1, seed=0)[0]
    step_ns = _best_ns(
        lambda n: recovery_run(world, ctrl, pose, n), n_steps, n_steps, repeats=repeats
    )
    traj = record(world, spec, n_steps)
    parts, notes, sim_step = _sim_parts(world, traj, repeats)
    work = np.zeros(int(spec.cparams[C_WORK]))
    iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
    policy = _best_ns(
        _time_policy, n_steps, traj.obs_before, make_state(9), spec, work, iwork, repeats=repeats
    )
    # The neighbour search and the regression, on the queries the policy builds.
    queries, slots = _queries(ctrl, traj.obs_before)
    k = spec.settings.k
    knn = 0.0
    combine = 0.0
    for g in np.unique(slots):
        lo, hi = spec.offsets[g], spec.offsets[g + 1]
        Xg = np.ascontiguousarray(spec.X[lo:hi])
        Yg = np.ascontiguousarray(spec.Y[lo:hi])
        Qg = np.ascontiguousarray(queries[slots == g])
        kk = min(k, Xg.shape[0])
        gc = int(spec.cparams[C_GROUP_COL])
        scratch = new_scratch(kk, hi - lo)
        knn += _best_ns(_time_knn, n_steps, spec.XT, lo, hi, gc, Qg, kk, scratch, repeats=repeats)
        idx = np.zeros((Qg.shape[0], kk), np.int64)
        dist = np.zeros((Qg.shape[0], kk))
        for q in range(Qg.shape[0]):
            _knn_indices(Xg, Qg[q], kk, idx[q], dist[q])
        combine += _best_ns(
            _time_combine,
            n_steps,
            Xg,
            Yg,
            Qg,
            spec.settings._replace(k=kk),
            idx,
            dist,
            np.zeros(kk),
            np.zeros(Yg.shape[1]),
            np.empty(0),
            repeats=repeats,
        )
    # The policy searches the reading cells' candidate rows where it can; the
    # column-major search timed alone is a bound on its search, so it goes to notes.
    parts["policy: quantise, query, LWR search and regression"] = policy
    parts["recovery book-keeping"] = step_ns - sim_step - policy
    notes["column_search_alone_ns"] = knn
    notes["weights_and_regression_alone_ns"] = combine
    notes["sample_points"] = float(spec.X.shape[0])
    notes["repeated_queries"] = float(np.mean(np.all(queries[1:] == queries[:-1], axis=1)))
    return Profile("LWR controller step (n = 2, k = 10)", parts, step_ns, notes)


def _queries(ctrl, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The standardised queries and group slots the policy kernel builds from ``obs``."""
    spec = ctrl.kernel_spec()
    feats = np.array([ctrl.features(o) for o in obs])
    q = (feats - spec.mean) / spec.scale
    gc = int(spec.cparams[C_GROUP_COL])
    slots = np.array([int(np.flatnonzero(spec.groups == v)[0]) for v in q[:, gc]])
    return np.ascontiguousarray(q), slots
