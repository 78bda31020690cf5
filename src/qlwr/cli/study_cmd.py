"""``qlwr study``: the thesis' experiments that the reproduction lacked, one study each."""

from __future__ import annotations

import argparse

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    from qlwr.cli.train_cmd import parse_count
    from qlwr.study.thesis_checks import STUDIES, CheckBudget

    d = CheckBudget()
    names = ", ".join(f"{s.name} ({s.section})" for s in STUDIES.values())
    p = sub.add_parser(
        "study",
        help="the thesis' missing experiments: back-up reward, side IR, oversized network, "
        "other arenas' tables, collisions by corner angle",
        description=f"Short studies of the thesis' statements, each judged with the training "
        f"seed as the unit: {names}, or 'all'. Trains the default preset's tables (and the "
        "variants a study needs) once into DIR/runs, writes DIR/NAME.json, DIR/figures/ and "
        "DIR/thesis-checks.md. Resumable: a study measured with the same budget is reused.",
    )
    p.add_argument("names", nargs="+", metavar="NAME", help="studies to run, or 'all'")
    p.add_argument("--out", type=output_arg, required=True, help="output folder")
    p.add_argument("--seeds", type=int, default=d.seeds, help=f"tables per condition ({d.seeds})")
    p.add_argument(
        "--steps", type=parse_count, default=d.steps, help=f"updates per table ({d.steps:,})"
    )
    p.add_argument(
        "--poses", type=int, default=d.n_poses, help=f"start poses per table ({d.n_poses})"
    )
    p.add_argument("--cap", type=parse_count, default=d.cap, help=f"steps cap of a run ({d.cap:,})")
    p.add_argument(
        "--milestones",
        type=lambda t: [parse_count(x) for x in t.split(",") if x],
        default=list(d.milestones),
        help="earlier updates at which tables are measured too (default "
        + ",".join(f"{m:,}".replace(",", "_") for m in d.milestones)
        + ")",
    )
    p.add_argument(
        "--window",
        type=parse_count,
        default=d.chatter_window,
        help=f"last updates over which chattering is measured ({d.chatter_window:,})",
    )
    p.add_argument("--tiny", action="store_true", help="a budget for tests (no meaning)")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.cli import check_lowest
    from qlwr.study.thesis_checks import (
        STUDIES,
        SUMMARY_FILE,
        TINY,
        CheckBudget,
        load_results,
        run_studies,
        summary_lines,
    )

    check_lowest(args, {"seeds": 1, "steps": 100_000, "poses": 1, "cap": 1})
    names = list(STUDIES) if "all" in args.names else args.names
    if args.tiny:
        budget = TINY
    else:
        budget = CheckBudget(
            seeds=args.seeds,
            steps=args.steps,
            milestones=tuple(args.milestones),
            chatter_window=args.window,
            n_poses=args.poses,
            cap=args.cap,
        )
    command = " ".join(getattr(args, "command_line", ["qlwr", "study", *args.names]))
    run_studies(args.out, names, budget, command=command)
    text = "\n".join(["# The thesis checks", "", *summary_lines(load_results(args.out)), ""])
    (args.out / SUMMARY_FILE).write_text(text, encoding="utf-8")
    print(text)
    return 0
