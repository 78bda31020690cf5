"""``qlwr report``: render a results store as report.md and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("report", help="render a results store (report.md + figures/*.png)")
    p.add_argument("store", type=Path, help="results.sqlite of a sweep")
    p.add_argument("--out", type=Path, help="output folder (default: next to the store)")
    p.add_argument("--sweep", default=None, help="sweep id (default: the only or latest one)")
    p.add_argument("--csv", type=Path, help="also export the runs to this CSV file")
    p.add_argument("--parquet", type=Path, help="also export the runs to this Parquet file")
    return p


def run(args: argparse.Namespace) -> int:
    from qlwr.experiments.report import write_report
    from qlwr.experiments.store import ResultsStore

    if not args.store.exists():
        raise FileNotFoundError(f"{args.store}: no such results store")
    with ResultsStore(args.store, readonly=True) as store:
        sweeps = store.sweeps()
        if not sweeps:
            raise ValueError(f"{args.store}: holds no sweep")
        sweep_id = args.sweep or sweeps[-1]["sweep_id"]
        if args.csv:
            print(f"{store.export_csv(args.csv, sweep_id)} runs -> {args.csv}", file=sys.stderr)
        if args.parquet:
            n = store.export_parquet(args.parquet, sweep_id)
            print(f"{n} runs -> {args.parquet}", file=sys.stderr)
    out = args.out or args.store.parent
    report = write_report(args.store, sweep_id, out)
    print(report)
    return 0
