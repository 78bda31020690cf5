"""Time a deep baseline's controller (``dqn:RUN`` or ``ppo:RUN``) in first-collision
runs, in the evaluation kernels and through PyTorch one call per step.

Prints, for each path, the steps, the CPU seconds per step (one thread for numba and
PyTorch, so it stays comparable while other work shares the cores) and a digest of
every run's steps and metres; the two digests are equal unless a run met two scores
within float32 rounding of each other::

    python tools/net_runs.py --spec dqn:docs/results/dqn [--poses 20] [--cap 20000]
"""

from __future__ import annotations

import argparse
import hashlib
import time

import numba
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", required=True, help="a controller, dqn:RUN or ppo:RUN")
    parser.add_argument("--arena", default="arena1")
    parser.add_argument("--poses", type=int, default=20)
    parser.add_argument("--cap", type=int, default=20_000)
    args = parser.parse_args()

    import torch

    from qlwr.control import first_collision_runs, load_controller, start_poses
    from qlwr.presets import load_preset

    torch.set_num_threads(1)
    numba.set_num_threads(1)
    world = load_preset("default").world(args.arena)
    controller = load_controller(args.spec)
    poses = start_poses(world, args.poses, seed=0)

    def through_torch(obs: np.ndarray) -> int:
        return int(np.argmax(controller.torch_scores(obs)))

    for label, policy in (("kernel", controller), ("torch, one call per step", through_torch)):
        first_collision_runs(world, policy, poses[:1], max_steps=100)  # compile, warm
        t0 = time.process_time()
        res = first_collision_runs(world, policy, poses, max_steps=args.cap)
        cpu = time.process_time() - t0
        steps = int(res.steps.sum())
        digest = hashlib.sha256(res.steps.tobytes() + res.metres.tobytes()).hexdigest()[:16]
        print(
            f"{label}: {steps:,} steps, {cpu:.2f} s CPU, {cpu / steps * 1e6:.2f} us/step, "
            f"censored {int(res.censored.sum())}/{len(poses)}, digest {digest}"
        )


if __name__ == "__main__":
    main()
