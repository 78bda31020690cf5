"""The controllers' entry in ``qlwr bench``: an LWR controller driving the simulator.

The LWR controller is fitted to a Q-table from a short Q-learning run (2 million
steps, about two seconds), so nothing heavy is trained; the benchmark then times
one long :func:`~qlwr.control.evaluate.recovery_run` (one robot, the controller
inside the kernel, coverage and stuck bookkeeping on) on one core.
"""

from __future__ import annotations

import numba
import numpy as np

from qlwr._benchmarks import benchmark, cpu_seconds
from qlwr.approx import LWRRegressor
from qlwr.control.controllers import LWRController, TableController
from qlwr.control.evaluate import recovery_run, start_poses
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim.world import World

_TRAIN_STEPS = 2_000_000  # Q-updates behind the benchmark's Q-table
_RUN_STEPS = 1_000_000  # timed controller steps


def quick_lwr_controller(world: World, steps: int = _TRAIN_STEPS, seed: int = 0) -> LWRController:
    """An LWR controller (thesis parameters) over a Q-table learned in ``steps`` steps.

    Parameters
    ----------
    world
        Where to learn.
    steps
        Q-learning steps.
    seed
        Seed of the learner.
    """
    qz, learner = _quick_learner(world, steps, seed)
    centroids = learner.centroids()
    states = np.flatnonzero(learner.visits > 0)
    x = np.column_stack([centroids[states], qz.bump_codes()[states].astype(np.float64)])
    k = min(10, states.shape[0])
    est = LWRRegressor(n_neighbors=k, power=2.0, group_column=qz.n_ir)
    return LWRController(est.fit(x, learner.q[states]), qz)


def _quick_learner(world: World, steps: int, seed: int = 0) -> tuple[Quantizer, QLearner]:
    qz = Quantizer(n_ir=world.sensors.n_ir, n_bump=world.sensors.n_bump)
    learner = QLearner(world, qz, QLearningConfig(), seed=seed)
    learner.run(int(steps))
    return qz, learner


def _controller_rate(world: World, ctrl, scale: float) -> float:
    """Steps per second of the thread's CPU time of one recovery run driven by
    ``ctrl``, on one core."""
    pose = start_poses(world, 1, seed=0)[0]
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        recovery_run(world, ctrl, pose, 1000)  # compile
        n = max(10_000, int(_RUN_STEPS * scale))
        return n / cpu_seconds(lambda: recovery_run(world, ctrl, pose, n))
    finally:
        numba.set_num_threads(threads)


@benchmark("lwr_controller_steps_per_s")
def bench_lwr_controller(world: World, scale: float = 1.0) -> float:
    """One robot driven by an LWR controller (n = 2, 10 neighbours), one core."""
    ctrl = quick_lwr_controller(world, max(100_000, int(_TRAIN_STEPS * scale)))
    return _controller_rate(world, ctrl, scale)


@benchmark("table_controller_steps_per_s")
def bench_table_controller(world: World, scale: float = 1.0) -> float:
    """One robot driven by a Q-table (the LWR benchmark's), one core."""
    qz, learner = _quick_learner(world, max(100_000, int(_TRAIN_STEPS * scale)))
    return _controller_rate(world, TableController(learner.q, qz), scale)
