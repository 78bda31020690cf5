"""Time an LWR controller of a trained table, and fingerprint what it does.

Prints the first-collision runs' rate (steps per second of CPU time, one thread, so it
stays comparable while other work shares the cores) and a digest of every run's steps
and metres; with ``--policy``, also the policy kernel's ns per call over a recorded
drive. Run it once per checkout, alternating, to compare two versions of the code:
the digests must be equal and the rates say which is faster::

    PYTHONPATH=<checkout>/src python tools/lwr_runs.py \\
        --run docs/results/thesis-scale/runs/primary/arena1__qlearning__seed0 \\
        --preset docs/results/thesis-scale/design/cells/thesis-fans-thesis-rewards.toml \\
        --arena arena3 --power 2 --degree 0 [--poses 40] [--cap 100000] [--policy]
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import time

import numba


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="a run folder (its Q-table)")
    parser.add_argument("--preset", default=None, help="the world's preset (default: default)")
    parser.add_argument("--arena", default="arena1")
    parser.add_argument("--power", type=float, default=2.0)
    parser.add_argument("--degree", type=int, default=0)
    parser.add_argument("--poses", type=int, default=40)
    parser.add_argument("--cap", type=int, default=100_000)
    parser.add_argument("--policy", action="store_true", help="also time the policy kernel")
    args = parser.parse_args()

    from qlwr.control import LWRController
    from qlwr.control.evaluate import first_collision_runs, start_poses
    from qlwr.presets import load_preset

    numba.set_num_threads(1)
    world = load_preset(args.preset).world(args.arena)
    ctrl = LWRController.from_run(args.run, power=args.power, degree=args.degree)
    poses = start_poses(world, args.poses, seed=3)
    first_collision_runs(world, ctrl, poses[:2], max_steps=1000)  # compiled before timing
    start = time.process_time()
    res = first_collision_runs(world, ctrl, poses, max_steps=args.cap)
    cpu = time.process_time() - start
    digest = hashlib.sha256(res.steps.tobytes() + res.metres.tobytes()).hexdigest()[:12]
    steps = int(res.steps.sum())
    print(f"{steps:,} steps in {cpu:.2f} s of CPU: {steps / cpu:,.0f} steps/s; digest {digest}")
    if args.policy:
        import numpy as np

        from qlwr.control.policy import C_IWORK, C_WORK
        from qlwr.profile import _ns, _time_policy, record
        from qlwr.sim.rng import make_state

        spec = ctrl.kernel_spec()
        traj = record(world, spec, 100_000)
        work = np.zeros(int(spec.cparams[C_WORK]))
        iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
        args_ = (traj.obs_before, make_state(9), spec, work, iwork)
        ns = [_ns(_time_policy, 100_000, *args_) for _ in range(7)]
        print(f"policy: {statistics.median(ns):,.0f} ns per call (median of 7)")


if __name__ == "__main__":
    main()
