"""``qlwr tune``: the configuration search (Optuna, resumable SQLite study)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    from qlwr.cli.train_cmd import parse_count

    p = sub.add_parser(
        "tune",
        help="search robot, sensor, quantiser and reward settings for acceptable behaviour",
        description="Each trial trains a short Q-table in arena1 with settings drawn from a "
        "physically plausible space and scores its greedy table and LWR controllers by the "
        "thesis' acceptance criterion (coverage without stalling, few collisions; 4.1). "
        "The study is kept in an SQLite file: rerun the command to add trials, or run it "
        "from several shells at once to share the search.",
    )
    p.add_argument("--study", type=output_arg, required=True, help="the study's SQLite file")
    p.add_argument("--trials", type=int, default=20, help="trials to add (default 20)")
    p.add_argument(
        "--train-steps", type=parse_count, default=10_000_000, help="updates per trial (10M)"
    )
    p.add_argument("--workers", type=int, default=1, help="processes sharing the study (1)")
    p.add_argument(
        "--base",
        default="thesis-literal",
        metavar="NAME|PATH",
        help="preset the unsearched settings come from (default thesis-literal)",
    )
    p.add_argument(
        "--best", type=output_arg, metavar="FILE", help="write the best trial as a preset"
    )
    return p


def _is_preset(path: Path) -> bool:
    """Whether ``path`` is a preset file (which --best may replace)."""
    from qlwr.presets import load_preset

    try:
        load_preset(path)
    except (ValueError, OSError):
        return False
    return True


def run(args: argparse.Namespace) -> int:
    from qlwr._files import atomic_write_text, check_output
    from qlwr.cli import check_lowest
    from qlwr.presets import load_preset
    from qlwr.study.tune import best_preset, check_study_file, tune

    check_lowest(args, {"trials": 1, "workers": 1, "train_steps": 50_000})
    load_preset(args.base)
    check_study_file(args.study)
    if args.best:
        check_output(
            args.best,
            option="--best",
            kind="a preset file",
            is_kind=_is_preset,
            inputs=[args.study, *([args.base] if Path(args.base).is_file() else [])],
        )
    study = tune(
        args.study,
        args.trials,
        args.train_steps,
        args.workers,
        args.base,
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    done = [t for t in study.trials if t.value is not None]
    if not done:
        print(f"{args.study}: no finished trial yet")
        return 0
    best = study.best_trial
    attrs = best.user_attrs
    print(
        f"{args.study}: {len(done)} finished trials; best #{best.number} score {best.value:.3f}: "
        f"LWR coverage {attrs['lwr_coverage']:.0%}, stuck {attrs['lwr_stuck_fraction']:.0%}; "
        f"table coverage {attrs['table_coverage']:.0%}, stuck {attrs['table_stuck_fraction']:.0%}"
    )
    if args.best:
        atomic_write_text(args.best, best_preset(study, args.base).to_toml())
        print(f"wrote {args.best}")
    return 0
