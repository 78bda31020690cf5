"""``qlwr robustness``: the specification curve of the robustness addendum."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "robustness",
        help="the specification curve: LWR minus the table under each specification",
        description="Read the stores a curve file names (docs/results/robustness/curve.toml), "
        "compare LWR n = 2 with the table per specification and arena, stalls scored from "
        "their onset and as censored, and write DIR/curve.md, DIR/curve.json and "
        "DIR/curve.png. A specification whose store or cell is not written yet is listed "
        "as not evaluated yet.",
    )
    p.add_argument("curve", type=Path, help="the curve file (TOML)")
    p.add_argument("--out", type=output_arg, required=True, help="output folder")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.experiments.spec_curve import load_curve, measure_curve, write_curve

    curve = load_curve(args.curve)
    report = write_curve(measure_curve(curve), args.out)
    print(f"report: {report}", file=sys.stderr)
    print(report)
    return 0
