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
    QLearner(World("arena1"), Quantizer(), QLearningConfig(), 0).warmup()
    print(f"kernels ready in {time.perf_counter() - start:.1f} s (cached for later runs)")
    return 0
