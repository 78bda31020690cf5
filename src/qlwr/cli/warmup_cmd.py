"""``qlwr warmup``: compile and cache every numba kernel once, up front."""

from __future__ import annotations

import argparse
import time


def add_parser(sub) -> argparse.ArgumentParser:
    return sub.add_parser("warmup", help="compile the numba kernels now (cached on disk)")


def run(args: argparse.Namespace) -> int:
    from qlwr.learn.qlearning import QLearner, QLearningConfig
    from qlwr.learn.quantize import Quantizer
    from qlwr.sim.simulator import BatchSimulator, Simulator
    from qlwr.sim.world import World

    start = time.perf_counter()
    sim = Simulator("arena1", seed=0)
    sim.step(0)
    sim.run_random(10)
    BatchSimulator("arena1", n_robots=2, seed=0).run_random(10)
    world = World("arena1")
    learner = QLearner(world, Quantizer(), QLearningConfig(), 0)
    learner.warmup()
    learner.run(2000)
    from qlwr.learn.methods import methods
    from qlwr.learn.train_config import TrainConfig

    for method in methods(tabular=True):
        TrainConfig(method=method.name).new_learner(world).warmup()
    from qlwr.control import TableController
    from qlwr.control.evaluate import first_collision_runs, recovery_run, start_poses

    table = TableController(learner.q.copy(), Quantizer())
    poses = start_poses(world.arena, 2, seed=0)
    first_collision_runs(world, table, poses, max_steps=10)
    recovery_run(world, table, tuple(poses[0]), 10)
    print(f"kernels ready in {time.perf_counter() - start:.1f} s (cached for later runs)")
    return 0
