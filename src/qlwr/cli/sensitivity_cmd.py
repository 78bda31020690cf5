"""``qlwr sensitivity``: does the verdict change when one choice goes back to the thesis?"""

from __future__ import annotations

import argparse

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    from qlwr.cli.train_cmd import parse_count

    p = sub.add_parser(
        "sensitivity",
        help="retrain with each study choice reverted to the thesis and re-judge LWR vs table",
        description="Variants of the default preset, each with one group of settings as in "
        "the thesis (5 mm steps, 3.8-degree turns, no noise, the thesis' front fans, the "
        "thesis' rewards), and both presets: train each, measure acceptance and LWR n = 2 "
        "against the table in steps and metres to the first collision. Resumable; writes "
        "DIR/sensitivity.json and DIR/sensitivity.md.",
    )
    p.add_argument("--out", type=output_arg, required=True, help="output folder")
    p.add_argument("--steps", type=parse_count, default=20_000_000, help="updates per table")
    p.add_argument("--seeds", type=int, default=2, help="training seeds per variant (2)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--variant", action="append", metavar="NAME", help="only these variants")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.cli import check_lowest
    from qlwr.study.sensitivity import run_sensitivity, sensitivity_lines, variants

    check_lowest(args, {"seeds": 1, "steps": 50_000})
    if args.variant:
        unknown = sorted(set(args.variant) - set(variants()))
        if unknown:
            raise ValueError(f"--variant: unknown {unknown}; expected some of {list(variants())}")
    results = run_sensitivity(
        args.out, args.steps, tuple(range(args.seeds)), args.workers, names=args.variant
    )
    text = "\n".join(
        [
            "# Sensitivity of the verdicts to the configuration",
            "",
            f"Each variant: {args.seeds} tables of {args.steps:,} updates in arena1; "
            "acceptance from 4 recovery runs of 300,000 steps and 100 runs to the first "
            "collision (cap 20,000 steps) per table, LWR n = 2 against the table over the "
            "same start poses: the restricted-mean difference with the training seed as the "
            "unit, Holm-corrected across the variants (fewer than 3 seeds: not judged).",
            "",
            *sensitivity_lines(results),
            "",
        ]
    )
    (args.out / "sensitivity.md").write_text(text, encoding="utf-8")
    print(text)
    return 0
