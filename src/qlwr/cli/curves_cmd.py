"""``qlwr curves``: the learners' greedy controllers at equal experience."""

from __future__ import annotations

import argparse
import sys

from qlwr._counts import parse_count
from qlwr.cli import output_arg


def parse_budgets(text: str) -> list[int]:
    """``1e5,1e6,40M`` -> ``[100000, 1000000, 40000000]`` (one-line errors)."""
    parts = [t.strip() for t in text.split(",") if t.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"expected step counts separated by commas, got {text!r}")
    return [parse_count(t) for t in parts]


def parse_limits(text: str) -> dict[str, int]:
    """``dqn=1e5,ppo=1e6`` -> ``{"dqn": 100000, "ppo": 1000000}``."""
    out = {}
    for part in (t.strip() for t in text.split(",") if t.strip()):
        method, sep, count = part.partition("=")
        if not sep:
            raise argparse.ArgumentTypeError(f"expected METHOD=STEPS, got {part!r}")
        out[method.strip()] = parse_count(count)
    return out


def add_curve_options(p: argparse.ArgumentParser) -> None:
    """The options that ``qlwr curves`` and ``qlwr reproduce --curves`` share."""
    p.add_argument(
        "--limits",
        type=parse_limits,
        default=None,
        metavar="METHOD=N,...",
        help="the largest budget of a method (default dqn=10M,ppo=10M: the deep "
        "baselines join the curves at the budgets up to it)",
    )


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "curves",
        help="learning curves at equal experience: every learner after the same env steps",
        description="Train Q-learning, SARSA(lambda), iterated VQ, DQN and PPO (the last "
        "two with qlwr[deep]) once per seed to their largest budget with a snapshot at "
        "every budget, run each snapshot's greedy controllers (table and LWR n=2; the "
        "network) to the first collision and in a recovery run, and write OUT/report.md, "
        "OUT/curves.json, OUT/results.sqlite and OUT/figures/learning_curves.png. "
        "Resumable with --resume.",
    )
    p.add_argument("--out", type=output_arg, required=True, help="output folder")
    p.add_argument(
        "--budgets",
        type=parse_budgets,
        required=True,
        metavar="N,...",
        help="env steps at which every learner is measured, e.g. 1e5,1e6,1e7,4e7",
    )
    add_curve_options(p)
    p.add_argument("--seeds", type=int, default=5, help="training seeds per method (5)")
    p.add_argument("--runs", type=int, default=60, help="first-collision runs per seed (60)")
    p.add_argument("--cap", type=parse_count, default=20_000, help="step cap of a run (20,000)")
    p.add_argument(
        "--recovery-steps",
        type=parse_count,
        default=300_000,
        help="steps of the recovery run per seed and controller (300,000)",
    )
    p.add_argument("--preset", default=None, metavar="NAME|PATH", help="default: 'default'")
    p.add_argument("--arena", default="arena1", help="the arena (arena1)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted study")
    p.add_argument(
        "--cluster", default=None, metavar="SPEC", help="as for qlwr reproduce (default: processes)"
    )
    return p


def plan_from(budgets: list[int], limits: dict[str, int] | None):
    """The :class:`~qlwr.experiments.curves.CurvesPlan` of the options, checked."""
    from qlwr.experiments.curves import DEFAULT_LIMITS, CurvesPlan

    return CurvesPlan(tuple(budgets), {**DEFAULT_LIMITS, **(limits or {})})


def run(args: argparse.Namespace) -> int:
    from qlwr.cli import check_lowest
    from qlwr.experiments.curves_run import run_curves
    from qlwr.experiments.protocol import ProtocolConfig
    from qlwr.presets import DEFAULT_PRESET, load_preset

    check_lowest(args, {"seeds": 1, "runs": 1, "cap": 1, "recovery_steps": 1})
    plan = plan_from(args.budgets, args.limits)
    preset = args.preset or DEFAULT_PRESET
    load_preset(preset)  # a bad name or file is refused before any work starts
    from qlwr.sim import load_arena

    load_arena(args.arena)
    cfg = ProtocolConfig(
        arenas=(args.arena,),
        seeds=tuple(range(args.seeds)),
        train_steps=plan.budgets[-1],
        train_in_each_arena=False,
        runs=args.runs,
        max_steps=args.cap,
        chunk_size=min(30, args.runs),
        recovery_steps=args.recovery_steps,
        preset=preset,
    )
    report = run_curves(
        args.out,
        cfg,
        plan,
        cluster=args.cluster,
        resume=args.resume,
        command=getattr(args, "command_line", None),
    )
    print(f"report: {report}", file=sys.stderr)
    print(report)
    return 0
