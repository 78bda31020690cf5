"""``qlwr acceptance``: does a trained behaviour do its task (thesis 4.1)?"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "acceptance",
        help="measure coverage, stuck windows and stalls of trained tables (thesis 4.1)",
        description="For each run folder: the greedy table and LWR n = 2 (bumped states "
        "regressed separately) drive 4 recovery runs of 300,000 steps and 100 runs to the "
        "first collision in each arena, with the run's own robot. Prints coverage, stuck "
        "windows, collisions per 10,000 steps and stalled runs, and whether the study's "
        "bar is met; --json writes every number.",
    )
    p.add_argument("run_dirs", nargs="+", type=Path, help="trained run folders")
    p.add_argument(
        "--arena", action="append", metavar="A", help="arenas (default: arena1 arena2 arena3)"
    )
    p.add_argument("--recovery-steps", type=int, default=300_000, help="steps per recovery run")
    p.add_argument("--json", type=output_arg, metavar="FILE", help="write the measures to FILE")
    return p


_RUN_FILES = ("run.json", "qtable.npz", "history.csv", "coverage.npz", "collisions.npz")


def _is_measures(path: Path) -> bool:
    """Whether ``path`` holds what --json writes: a JSON list of objects with a run_dir."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(data, list) and all(isinstance(d, dict) and "run_dir" in d for d in data)


def run(args: argparse.Namespace) -> int:
    from qlwr._files import atomic_write_text, check_output
    from qlwr.learn.run_folder import load_run
    from qlwr.sim.world import World
    from qlwr.study.acceptance import AcceptanceBudget, measure

    budget = AcceptanceBudget(recovery_steps=args.recovery_steps)
    if args.json:
        check_output(
            args.json,
            option="--json",
            kind="a JSON list of acceptance measures",
            is_kind=_is_measures,
            inputs=[d / name for d in args.run_dirs for name in _RUN_FILES],
        )
    runs = [(d, load_run(d)) for d in args.run_dirs]  # every folder is read before any work
    arenas = args.arena or ["arena1", "arena2", "arena3"]
    worlds = {a: World(a) for a in arenas}  # bad arena names fail here, before any work
    out = []
    print(
        "| run | arena | controller | coverage | stuck | collisions/10k | stalled | "
        "first collision: steps, metres | accepted |"
    )
    print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |")
    for d, r in runs:
        for arena in arenas:
            w = World(worlds[arena].arena, r.config.robot, r.config.sensors)
            acc = measure(r, w, budget)
            out.append({"run_dir": str(d), "preset": r.config.preset, **acc.to_dict()})
            for name, m in (("table", acc.table), ("LWR n=2", acc.lwr)):
                verdict = ("yes" if acc.accepted else "no") if name != "table" else ""
                print(
                    f"| {d.name} | {arena} | {name} | {m['coverage']:.0%} | "
                    f"{m['stuck_fraction']:.0%} | {m['collisions_per_10k']:.1f} | "
                    f"{m['stalled_fraction']:.0%} | {m['first_collision_steps']:,.0f}, "
                    f"{m['first_collision_metres']:.1f} m | {verdict} |",
                    flush=True,
                )
    if args.json:
        atomic_write_text(args.json, json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0
