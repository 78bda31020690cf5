"""``qlwr reproduce``: the thesis' experiment end to end (the project's main job)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qlwr.cli import output_arg
from qlwr.cli.curves_cmd import add_curve_options, parse_budgets
from qlwr.cli.train_cmd import parse_count


def _cell_names(text: str) -> list[str]:
    """``--cells A,B``: one or more cell names (an empty list would run nothing)."""
    names = [c.strip() for c in text.split(",") if c.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"expected one or more cell names, got {text!r}")
    return names


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "reproduce",
        help="train, evaluate and report the thesis' experiment (use --quick for minutes)",
        description="Train Q-tables, evaluate every controller by steps to the first "
        "collision in every arena, measure recovery and coverage, and write "
        "DIR/results.sqlite, DIR/report.md and DIR/figures/*.png.",
    )
    p.add_argument("--out", type=output_arg, default=Path("reproduction"), help="output folder")
    p.add_argument(
        "--design",
        type=Path,
        default=None,
        metavar="FILE",
        help="a multi-cell design (TOML: shared evaluation fields and [[cells]] with a "
        "preset, budget and seeds each; see docs/guide.md), trained, evaluated into one "
        "store and reported cell by cell",
    )
    p.add_argument(
        "--cells",
        type=_cell_names,
        default=None,
        metavar="NAME,...",
        help="with --design: train and evaluate only these cells now (default: all); the "
        "store keeps the whole design and a later --resume adds the others",
    )
    p.add_argument(
        "--train-only",
        action="store_true",
        help="with --design: train the cells' tables and stop before the evaluation "
        "(a later --resume evaluates them)",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="the same pipeline on a small budget (minutes on two cores)",
    )
    p.add_argument("--resume", action="store_true", help="continue an interrupted reproduction")
    p.add_argument(
        "--sensitivity",
        action="store_true",
        help="also retrain with each configuration choice reverted to the thesis and "
        "report whether the verdicts change (7 variants x 2 seeds)",
    )
    p.add_argument(
        "--extended",
        action="store_true",
        help="also train and evaluate the methods beyond the thesis (SARSA(lambda), online "
        "LWR in both modes, iterated VQ, and DQN when qlwr[deep] is installed) on the same "
        "protocol and compare them in the report",
    )
    p.add_argument(
        "--dqn-steps",
        type=parse_count,
        default=None,
        metavar="N",
        help="with --extended: env steps per DQN seed (default 200k; 0 leaves DQN out)",
    )
    p.add_argument(
        "--curves",
        type=parse_budgets,
        default=None,
        metavar="N,...",
        help="with --extended: also the learning curves at these env-step budgets (e.g. "
        "1e5,1e6,1e7,4e7), on the protocol's seeds, poses and cap (see qlwr curves)",
    )
    add_curve_options(p)
    p.add_argument(
        "--preset",
        default=None,
        metavar="NAME|PATH",
        help="robot, sensors, learner and quantiser (default: 'default'; "
        "'thesis-literal' is the thesis' numbers)",
    )
    p.add_argument(
        "--cluster",
        default=None,
        metavar="SPEC",
        help="'local' starts a Dask cluster on 127.0.0.1; tcp://HOST:PORT uses a "
        "running scheduler; default: a local process pool",
    )
    return p


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from qlwr.cli import check_lowest
    from qlwr.experiments.extended import DQN_STEPS
    from qlwr.experiments.protocol import ProtocolConfig
    from qlwr.experiments.reproduce import reproduce
    from qlwr.presets import DEFAULT_PRESET, load_preset

    check_lowest(args, {"dqn_steps": 0})
    if args.design is not None:
        return _design(args)
    if args.cells is not None:
        raise ValueError("--cells: only applies with --design")
    if args.train_only:
        raise ValueError("--train-only: only applies with --design")
    if args.dqn_steps is not None and not args.extended:
        raise ValueError("--dqn-steps: only applies with --extended")
    for flag, value in (("--curves", args.curves), ("--limits", args.limits)):
        if value is not None and not args.extended:
            raise ValueError(f"{flag}: only applies with --extended")
    if args.limits is not None and args.curves is None:
        raise ValueError("--limits: only applies with --curves")
    curves = None
    if args.curves is not None:
        from qlwr.cli.curves_cmd import plan_from

        curves = plan_from(args.curves, args.limits)
    cfg = ProtocolConfig.quick() if args.quick else ProtocolConfig()
    preset = args.preset or DEFAULT_PRESET
    load_preset(preset)  # a bad name or file is refused before any work starts
    cfg = replace(cfg, preset=preset)
    report = reproduce(
        args.out,
        cfg,
        cluster=args.cluster,
        resume=args.resume,
        sensitivity=args.sensitivity,
        command=getattr(args, "command_line", None),
        extended=args.extended,
        dqn_steps=DQN_STEPS if args.dqn_steps is None else args.dqn_steps,
        curves=curves,
    )
    print(f"report: {report}", file=sys.stderr)
    print(report)
    return 0


def _design(args: argparse.Namespace) -> int:
    """``--design FILE``: the design's cells, in one store."""
    from qlwr.experiments.design import load_design
    from qlwr.experiments.reproduce_design import reproduce_design

    given = [
        flag
        for flag, value in (
            ("--quick", args.quick),
            ("--preset", args.preset),
            ("--sensitivity", args.sensitivity),
            ("--extended", args.extended),
            ("--dqn-steps", args.dqn_steps),
            ("--curves", args.curves),
        )
        if value
    ]
    if given:
        raise ValueError(
            f"--design: does not combine with {', '.join(given)}; the design file sets "
            "every cell's preset and budget"
        )
    design = load_design(args.design)
    report = reproduce_design(
        args.out,
        design,
        cluster=args.cluster,
        resume=args.resume,
        command=getattr(args, "command_line", None),
        cells=args.cells,
        train_only=args.train_only,
    )
    print(f"{'record' if args.train_only else 'report'}: {report}", file=sys.stderr)
    print(report)
    return 0
