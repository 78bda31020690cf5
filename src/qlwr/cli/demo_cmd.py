"""``qlwr demo``: the quick-start job on embedded defaults."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help="a short simulator run: sensor readings, steps/s, a PNG")
    p.add_argument("--out", type=output_arg, default=Path("demo-output"), help="output folder")
    p.add_argument("--arena", default="arena1", help="arena name or path")
    p.add_argument("--steps", type=int, default=2_000_000, help="random steps to time")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--preset", default=None, metavar="NAME|PATH", help="robot and sensors")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.cli import check_lowest
    from qlwr.presets import load_preset
    from qlwr.sim.draw import draw_png
    from qlwr.sim.robot import ACTION_NAMES
    from qlwr.sim.simulator import Simulator

    check_lowest(args, {"steps": 1})
    preset = load_preset(args.preset)
    print("compiling kernels (cached after the first run) ...", flush=True)
    sim = Simulator(args.arena, preset.robot, preset.sensors, seed=args.seed)
    names = sim.world.sensors.observation_names
    print(
        f"arena {sim.arena.name}: {sim.arena.n_segments} segments, "
        f"{sim.world.sensors.n_rays} IR rays per step"
    )
    print(f"{'step':>5s} {'action':>8s} " + " ".join(f"{n[:10]:>10s}" for n in names) + "  pose")
    actions = [0] * 12 + [1] * 4 + [0] * 8 + [3] * 3 + [2] * 3
    for i, a in enumerate(actions):
        obs, collided = sim.step(a)
        x, y, th = sim.pose
        flag = " COLLISION" if collided else ""
        print(
            f"{i:5d} {ACTION_NAMES[a]:>8s} "
            + " ".join(f"{v:10.0f}" for v in obs)
            + f"  ({x:.3f}, {y:.3f}, {th:+.2f}){flag}"
        )
    sim.run_random(1000)
    start = time.perf_counter()
    collisions = sim.run_random(args.steps)
    dt = time.perf_counter() - start
    print(
        f"{args.steps:,} random steps in {dt:.2f} s: {args.steps / dt:,.0f} steps/s, "
        f"{collisions:,} collisions"
    )
    png = args.out / f"{sim.arena.name}.png"
    draw_png(sim.world, png, rays=True, seed=args.seed)
    print(f"wrote {png}")
    return 0
