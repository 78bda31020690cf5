"""Per-thread CPU rates of the hot paths, for A/B runs of two checkouts.

Run it once per checkout and round, alternating (``PYTHONPATH=<checkout>/src``), so
both see the same load::

    for r in 1 2 3; do
      PYTHONPATH=/tmp/base/src .venv/bin/python tools/ab_rates.py --label base
      PYTHONPATH=src .venv/bin/python tools/ab_rates.py --label new
    done

Prints one JSON line: ns per step of the single-robot kernel, the Q-learning and
SARSA(lambda) training steps, and the table and LWR controllers' recovery runs, each
the best of ``--repeats`` timings of the thread's CPU time (numba on one thread).
"""

from __future__ import annotations

import argparse
import json
import time

import numba


def _best_ns(func, n: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.thread_time()
        func(n)
        best = min(best, (time.thread_time() - start) * 1e9 / n)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--label", required=True)
    parser.add_argument("--preset", default="default")
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    from qlwr.control.bench import _quick_learner, quick_lwr_controller
    from qlwr.control.controllers import TableController
    from qlwr.control.evaluate import recovery_run, start_poses
    from qlwr.learn.qlearning import QLearner, QLearningConfig
    from qlwr.learn.quantize import Quantizer
    from qlwr.learn.sarsa import SarsaLearner
    from qlwr.presets import load_preset
    from qlwr.sim.simulator import Simulator

    numba.set_num_threads(1)
    world = load_preset(args.preset).world("arena1")
    n, k = args.steps, args.repeats
    out: dict[str, object] = {"label": args.label}
    sim = Simulator(world, seed=0)
    sim.run_random(1000)
    out["kernel_ns"] = _best_ns(sim.run_random, n, k)
    for name, cls in (("train_ns", QLearner), ("sarsa_ns", SarsaLearner)):
        learner = cls(world, Quantizer(), QLearningConfig(), seed=0)
        learner.run(200_000)
        out[name] = _best_ns(learner.run, n, k)
    pose = start_poses(world, 1, seed=0)[0]
    lwr = quick_lwr_controller(world)
    qz, learner = _quick_learner(world, 2_000_000)
    table = TableController(learner.q, qz)
    for name, ctrl in (("table_controller_ns", table), ("lwr_controller_ns", lwr)):
        recovery_run(world, ctrl, pose, 1000)
        out[name] = _best_ns(lambda m, c=ctrl: recovery_run(world, c, pose, m), n, k)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
