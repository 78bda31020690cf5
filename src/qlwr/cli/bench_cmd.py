"""``qlwr bench``: measure the hot paths' speed on this machine."""

from __future__ import annotations

import argparse
import json
import os
import platform

TARGETS = {
    "kernel_steps_per_s": 1_000_000,
    "env_steps_per_s": 50_000,
    "batched_steps_per_s": 2_000_000,
    "train_updates_per_s": 1_000_000,
    "lwr_controller_steps_per_s": 200_000,
}


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("bench", help="measure steps/s of the simulator, trainer and controllers")
    p.add_argument("--arena", default="arena1", help="arena name or path (default: arena1)")
    p.add_argument(
        "--preset",
        default=None,
        metavar="NAME|PATH",
        help="robot and sensors (default: 'default'; 'thesis-literal' for the thesis')",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these benchmarks")
    p.add_argument("--scale", type=float, default=1.0, help="fraction of the default work")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.bench import run_benchmarks

    results = run_benchmarks(args.arena, args.only, args.scale, args.preset)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    preset = args.preset or "default"
    print(
        f"qlwr bench on {args.arena}, preset {preset}: "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    )
    for key, value in results.items():
        target = TARGETS.get(key)
        verdict = (
            ""
            if target is None
            else ("  meets" if value >= target else "  BELOW") + (f" target {target:,}")
        )
        print(f"  {key:28s} {value:>14,.0f}{verdict}")
    return 0
