"""Time the IR scan cache's margins against each other, in one process.

The per-sensor candidate lists stay valid while a sensor moves less than a margin
(``P_SCAN_CACHE_M``, metres) and turns less than an angle (``P_SCAN_CACHE_RAD``).
The readings do not depend on either, only the time does. This times each variant in
turn on one Q-learner that keeps learning (or, with ``--lwr``, on recovery runs of an
LWR controller), ``--steps`` per turn, invalidating the lists at every switch and
reversing the order every round, and prints the median rate in CPU time, which stays
comparable while other work shares the cores.

Run it with ``PYTHONPATH=src python tools/scan_margins.py --preset default
--variants 0.02:8,0.08:16 [--rounds 12] [--lwr]`` (a variant is ``metres:degrees``).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

from qlwr.presets import load_preset
from qlwr.sim.packed import CACHE_VALID
from qlwr.sim.robot import P_SCAN_CACHE_M, P_SCAN_CACHE_RAD


def _variants(text: str) -> list[tuple[float, float]]:
    out = []
    for item in text.split(","):
        metres, degrees = item.split(":")
        out.append((float(metres), float(degrees)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="default")
    parser.add_argument("--arena", default="arena1")
    parser.add_argument("--variants", type=_variants, default=_variants("0.02:8,0.08:16"))
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--lwr", action="store_true", help="time an LWR controller instead")
    args = parser.parse_args()

    world = load_preset(args.preset).world(args.arena)
    params = world.arrays.params
    valid = 2 * world.arrays.ray_dir.shape[0] + CACHE_VALID
    if args.lwr:
        import numba

        from qlwr.control.bench import quick_lwr_controller
        from qlwr.control.evaluate import recovery_run, start_poses

        numba.set_num_threads(1)
        ctrl = quick_lwr_controller(world, 2_000_000)
        pose = start_poses(world, 1, seed=0)[0]
        n = args.steps or 100_000
        recovery_run(world, ctrl, pose, 1000)

        def work() -> None:  # a fresh robot each run: its lists start invalid
            recovery_run(world, ctrl, pose, n)

        def invalidate() -> None:
            pass

    else:
        from qlwr.learn.qlearning import QLearner, QLearningConfig
        from qlwr.learn.quantize import Quantizer

        learner = QLearner(world, Quantizer(), QLearningConfig(), seed=0)
        learner.run(2_000_000)
        n = args.steps or 200_000

        def work() -> None:
            learner.run(n)

        def invalidate() -> None:  # lists built under another margin are not valid
            learner.robot.scratch[valid] = 0.0

    times: dict[tuple[float, float], list[float]] = {v: [] for v in args.variants}
    for r in range(args.rounds):
        for v in args.variants if r % 2 == 0 else args.variants[::-1]:
            params[P_SCAN_CACHE_M] = v[0]
            params[P_SCAN_CACHE_RAD] = math.radians(v[1])
            invalidate()
            start = time.process_time()
            work()
            times[v].append(time.process_time() - start)
    unit = "steps" if args.lwr else "updates"
    for (metres, degrees), ts in times.items():
        rate = n / statistics.median(ts)
        print(f"{metres:g} m, {degrees:g} deg: median {rate:,.0f} {unit}/s of CPU")


if __name__ == "__main__":
    main()
