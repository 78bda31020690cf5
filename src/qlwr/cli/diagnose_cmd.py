"""``qlwr diagnose``: the loops a greedy controller falls into, and why."""

from __future__ import annotations

import argparse
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "diagnose",
        help="find the loops (spinning, dithering, advance-retreat) a learned controller ends in",
        description="Drive the run's greedy controller from many start poses through "
        "collisions and report the (state, action) cycles its runs end in: length, how "
        "often, where in the arena, and the Q-values of the states that hold it there. "
        "Writes diagnose-<controller>.json and .png into --out.",
    )
    p.add_argument("run_dir", type=Path, help="a trained run folder (qlwr train --out)")
    p.add_argument(
        "--controller",
        action="append",
        metavar="SPEC",
        help="table, lwr or a spec such as 'lwr:RUN?power=1' (repeatable; default: table and lwr)",
    )
    p.add_argument("--runs", type=int, default=64, help="start poses (default 64)")
    p.add_argument("--steps", type=int, default=6000, help="steps per run (default 6000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start poses and noise")
    p.add_argument("--out", type=output_arg, help="output folder (default RUN_DIR/diagnose)")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.cli import check_lowest
    from qlwr.control import load_controller
    from qlwr.learn.run_folder import load_run
    from qlwr.study.diagnose import diagnose, write_diagnosis

    check_lowest(args, {"runs": 1, "steps": 2000})  # 2,000 steps: the examined tail
    run_ = load_run(args.run_dir)
    specs = args.controller or ["table", "lwr"]
    controllers = [
        load_controller(f"{s}:{args.run_dir}" if s in ("table", "lwr") else s) for s in specs
    ]
    out = args.out or args.run_dir / "diagnose"
    for ctrl in controllers:
        d = diagnose(run_, ctrl, n_runs=args.runs, n_steps=args.steps, seed=args.seed)
        print(d.summary())
        js, png = write_diagnosis(d, out)
        print(f"wrote {js} and {png}")
    return 0
