"""What stepping robots in turn costs: the vector env's ceiling.

A vector env steps every robot once per call; the batch benchmark steps each robot
many times in a row. This times the same ``step_robot`` both ways inside one compiled
loop (no Python between steps), on one thread and in CPU time, so it stays comparable
while other work shares the cores. It prints ns per robot-step for each robot count,
two rounds of each order.

Run it with ``PYTHONPATH=src python tools/step_order.py [--preset default] [--arena arena1]``.
"""

from __future__ import annotations

import argparse
import time

import numba
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default=None, help="the world's preset (default: default)")
    parser.add_argument("--arena", default="arena1")
    parser.add_argument("--steps", type=int, default=400_000, help="robot-steps per timing")
    args = parser.parse_args()

    from qlwr._numba import jit
    from qlwr.presets import load_preset
    from qlwr.sim import BatchSimulator, robot_at
    from qlwr.sim.kernels import step_robot

    @jit
    def in_turn(world, robots, actions, collided):
        for t in range(actions.shape[0]):
            for m in range(robots.pose.shape[0]):
                collided[m] = step_robot(world, robot_at(robots, m), actions[t, m])

    @jit
    def one_after_another(world, robots, actions, collided):
        for m in range(robots.pose.shape[0]):
            robot = robot_at(robots, m)
            for t in range(actions.shape[0]):
                collided[m] = step_robot(world, robot, actions[t, m])

    numba.set_num_threads(1)
    world = load_preset(args.preset).world(args.arena)
    print("robots  one robot after another (ns per robot-step)  every robot one step, in turn")
    for n_robots in (1, 16, 64, 256):
        batch = BatchSimulator(world, n_robots=n_robots, seed=0)
        batch.run_random(50)
        n = max(1, args.steps // n_robots)
        actions = np.random.default_rng(0).integers(0, 4, (n, n_robots)).astype(np.int64)
        collided = np.zeros(n_robots, dtype=np.int64)
        for f in (in_turn, one_after_another):  # compiled before timing
            f(world.arrays, batch.robots, actions[:2], collided)
        ns: dict[str, list[float]] = {}
        for f in (one_after_another, in_turn, one_after_another, in_turn):
            start = time.process_time()
            f(world.arrays, batch.robots, actions, collided)
            cpu = time.process_time() - start
            ns.setdefault(f.__name__, []).append(cpu / (n * n_robots) * 1e9)
        a, b = ns["one_after_another"], ns["in_turn"]
        print(f"{n_robots:6d}  {a[0]:,.0f} / {a[1]:,.0f}  {b[0]:,.0f} / {b[1]:,.0f}")


if __name__ == "__main__":
    main()
