"""``qlwr report``: render a results store, or an export of one, as report.md and figures."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from qlwr.cli import output_arg


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "report",
        help="render a results store or its Parquet export (report.md + figures/*.png)",
        description="Render report.md and figures/*.png from a results store "
        "(results.sqlite), from a Parquet export of one (written by --parquet: the runs "
        "plus everything the report needs), or from a folder holding either.",
    )
    p.add_argument(
        "store",
        type=Path,
        metavar="SOURCE",
        help="results.sqlite, an export .parquet, or a folder holding one of them",
    )
    p.add_argument("--out", type=output_arg, help="output folder (default: next to the source)")
    p.add_argument(
        "--sweep",
        default=None,
        help="sweep id (default: a reproduction's own, else the only or latest one)",
    )
    p.add_argument("--csv", type=output_arg, help="also export the runs to this CSV file")
    p.add_argument(
        "--parquet",
        type=output_arg,
        help="also export the sweep to this Parquet file, from which `qlwr report FILE` "
        "renders the same report (needs pip install qlwr[parquet])",
    )
    return p


def _source(path: Path) -> Path:
    """The store or export to render: ``path`` itself, or the one in the folder."""
    from qlwr.experiments.export import is_export
    from qlwr.experiments.reproduce import STORE_FILE

    if not path.is_dir():
        return path
    if (path / STORE_FILE).exists():
        return path / STORE_FILE
    exports = sorted(p for p in path.glob("*.parquet") if is_export(p))
    if len(exports) == 1:
        return exports[0]
    found = f"{len(exports)} Parquet files" if exports else "neither"
    raise FileNotFoundError(
        f"{path}: a folder holding {found}; expected a folder with {STORE_FILE} or with "
        "one exported .parquet file, or the path of one"
    )


def run(args: argparse.Namespace) -> int:
    from qlwr.experiments.design_report import is_design_sweep, write_design_report
    from qlwr.experiments.export import is_export, write_export
    from qlwr.experiments.report import write_report, write_report_from_export
    from qlwr.experiments.saved_results import saved_report_context
    from qlwr.sweeps.store import ResultsStore

    if not args.store.exists():
        raise FileNotFoundError(f"{args.store}: no such results store or export")
    source = _source(args.store)
    out = args.out or source.parent
    _check_exports(args, source)
    if is_export(source):
        if args.csv or args.parquet:
            flag = "--csv" if args.csv else "--parquet"
            raise ValueError(f"{flag}: {source} is already an export; export from the store")
        report = write_report_from_export(source, out, args.sweep)
        print(report)
        return 0
    with ResultsStore(source, readonly=True) as store:
        sweeps = store.sweeps()
        if not sweeps:
            raise ValueError(f"{source}: holds no sweep")
        ids = [s["sweep_id"] for s in sweeps]
        sweep_id = args.sweep or _default_sweep(ids)
        if sweep_id not in ids:
            raise ValueError(
                f"--sweep {sweep_id!r}: not a sweep of {source}; expected one of {ids}"
            )
        if not store.n_runs(sweep_id):
            raise ValueError(
                f"{source}: sweep {sweep_id!r} holds no runs yet (stopped before its first "
                "chunk?); nothing to report, nothing was written"
            )
        if args.csv:
            print(f"{store.export_csv(args.csv, sweep_id)} runs -> {args.csv}", file=sys.stderr)
    if args.parquet:
        n = write_export(source, args.parquet, sweep_id)
        print(f"{n} runs -> {args.parquet}", file=sys.stderr)
    if is_design_sweep(next((s for s in sweeps if s["sweep_id"] == sweep_id), {})):
        # A design's report: a section per cell, from the store and its folder.
        print(write_design_report(source, out))
        return 0
    # A reproduction's report has notes and figures of its trained tables: keep them.
    context = saved_report_context(source.parent, sweep_id)
    report = write_report(
        source, sweep_id, out, extra_figures=context["figures"], notes=context["notes"]
    )
    print(report)
    return 0


def _check_exports(args: argparse.Namespace, source: Path) -> None:
    """Refuse, before any work, an export that would replace the source or a file
    that is not an export of its kind."""
    from qlwr._files import check_output
    from qlwr.experiments.export import is_export
    from qlwr.sweeps.store_schema import is_csv_export

    if args.csv:
        check_output(
            args.csv,
            option="--csv",
            kind="a CSV export of runs",
            is_kind=is_csv_export,
            inputs=[source],
        )
    if args.parquet:
        if args.csv and args.csv.resolve() == args.parquet.resolve():
            raise ValueError(
                f"--parquet {args.parquet}: is also the --csv file; expected another file name"
            )
        check_output(
            args.parquet,
            option="--parquet",
            kind="a Parquet file",
            is_kind=is_export,
            inputs=[source],
        )


def _default_sweep(ids: list[str]) -> str:
    """A reproduction's main sweep (its ``--extended`` methods are a section of its
    report, not a report of their own), else the latest sweep."""
    from qlwr.experiments.extended import SWEEP_ID as EXTENDED
    from qlwr.experiments.reproduce import SWEEP_ID

    if SWEEP_ID in ids:
        return SWEEP_ID
    return [i for i in ids if i != EXTENDED][-1] if set(ids) - {EXTENDED} else ids[-1]
