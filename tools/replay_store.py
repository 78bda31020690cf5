"""Replay stored first-collision chunks of a design's results store and check that the
current code reproduces them bit for bit.

A design reproduction (``qlwr reproduce --design``) evaluates its conditions in chunks
of consecutive runs (:func:`qlwr.experiments.protocol.plan_chunks`); the rows of a
chunk depend on its payload (controller, arena, Q-table, base seed, step cap...) and
on its first run, whose index seeds the runs' generators. This tool rebuilds those
payloads the way the reproduction did, training nothing and writing nothing to the
store (opened read-only): it loads the design with
:func:`qlwr.experiments.design.load_design` (and refuses one that differs from the
design stored with the sweep), maps every chosen cell's tables
to the existing run folders (:func:`qlwr.experiments.reproduce_design.wanted_runs`,
each folder checked to hold its finished run), plans the conditions with
:func:`~qlwr.experiments.reproduce_design.design_conditions` and their chunks with
:func:`~qlwr.experiments.protocol.plan_chunks`, and matches them to the store's
condition and chunk ids. It then draws a deterministic sample of chunks for each
controller, runs each through :func:`~qlwr.experiments.protocol.work_first_collision`
and compares every run with its stored row: ``start_seed``, ``x0``, ``y0``,
``theta0``, ``steps``, ``censored``, ``collision_x``, ``collision_y``, ``metres`` and
``tail_extent_m``, floats bit for bit (``float.hex``; NaN or None equals NULL).

It prints one line per chunk (the condition, its controller and training seed, the
number of runs, and ``identical`` or the first differing run and field with both
values) and a summary line ``N of M runs identical``. Where the store's folder holds
``run.json``, each chunk also names the code version of the invocation that wrote it
(the store's ``sweeps.code_version`` is that of the invocation that created the
sweep only).

Exit status: 0 if every replayed run is identical, 1 if any differs, 2 on bad input
(a one-line error naming the file and what was expected).

The kernels run on one numba thread unless ``NUMBA_NUM_THREADS`` is set (each run's
random stream is explicit, so the thread count changes nothing but the time). Run it
from the repository's root::

    .venv/bin/python tools/replay_store.py [--store docs/results/thesis-scale/results.sqlite]
        [--cells primary] [--controllers table,lwr] [--chunks 3] [--seed 0]
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported

import argparse
import json
import math
import random
import sqlite3
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import CONDITION_COLUMNS, RUN_COLUMNS, StoreError

DEFAULT_STORE = Path("docs/results/thesis-scale/results.sqlite")
_NOT_COMPARED = ("sweep_id", "condition_id", "run_index", "elapsed_s", "worker")
COMPARED: tuple[str, ...] = tuple(c for c in RUN_COLUMNS if c not in _NOT_COMPARED)
"""The fields of a run compared with its stored row, in the order they are reported: every
column of the store's ``runs`` but the run's identity, its timing and its worker."""


class BadInput(Exception):
    """A file or option the tool cannot work with; the message is one line."""


@dataclass(frozen=True)
class Planned:
    """A planned first-collision chunk matched to the store."""

    chunk: Any  # qlwr.sweeps.chunks.Chunk
    condition: Any  # qlwr.sweeps.store_schema.Condition
    finished_at: str


@dataclass(frozen=True)
class Outcome:
    """The comparison of one replayed chunk with the store."""

    n_runs: int
    n_identical: int
    first_difference: str | None


# ----------------------------------------------------------------------------- inputs
def open_store(path: Path) -> ResultsStore:
    """The store, opened read-only by the project's own reader (which checks it is one)."""
    try:
        return ResultsStore(path, readonly=True)
    except (StoreError, sqlite3.Error) as exc:
        raise BadInput(str(exc).splitlines()[0]) from None


def stored_design(store: ResultsStore, sweep_id: str) -> tuple[dict, str]:
    """The design and code version stored with the sweep ``sweep_id``."""
    try:
        sweep = store.sweep(sweep_id)
    except StoreError as exc:
        raise BadInput(f"{exc}; expected a design reproduction's store") from None
    design = sweep["config"].get("design")
    if not isinstance(design, dict):
        raise BadInput(
            f"{store.path}: sweeps.config_json of {sweep_id!r}: expected a JSON object with a "
            "'design' key (a store of `qlwr reproduce --design`)"
        )
    return design, str(sweep["code_version"])


def load_checked_design(design_path: Path, stored: Mapping[str, Any]) -> Any:
    """The design file, loaded with the project's loader and checked against the store."""
    from qlwr._json import canonical_json, config_differences
    from qlwr.experiments.design import load_design

    try:
        design = load_design(design_path)
    except ValueError as exc:
        raise BadInput(str(exc).splitlines()[0]) from None
    given = json.loads(canonical_json(design.to_dict()))
    if canonical_json(given) != canonical_json(stored):
        diff = config_differences(dict(stored), given)
        raise BadInput(
            f"{design_path}: expected the design stored with the sweep; differs in "
            + "; ".join(diff)
        )
    return design


def cell_run_dirs(cell: Any, runs_root: Path) -> dict[tuple[str, int], str]:
    """``(train_arena, seed) -> run folder`` of a cell's tables, each checked to hold its
    finished run (nothing is trained)."""
    from qlwr.experiments.reproduce import is_trained
    from qlwr.experiments.reproduce_design import wanted_runs
    from qlwr.learn.parallel import run_dir_for

    out = {}
    for key, wanted in wanted_runs(cell).items():
        d = run_dir_for(wanted, runs_root / cell.name)
        if not d.is_dir():
            raise BadInput(f"{d}: no such folder; expected a trained run of cell {cell.name!r}")
        if not is_trained(wanted, d):
            raise BadInput(
                f"{d}: expected the finished run of cell {cell.name!r} ({wanted.steps:,} "
                "updates of its preset); it holds another or an unfinished one"
            )
        out[key] = str(d)
    return out


def invocations(run_json: Path) -> list[tuple[datetime, datetime | None, str]]:
    """``(started, finished, code_version)`` of every invocation ``run.json`` records
    (empty if there is none)."""
    if not run_json.is_file():
        return []
    try:
        data = json.loads(run_json.read_text(encoding="utf-8"))
        records = [*data.get("earlier_runs", []), data]
        out = []
        for r in records:
            end = r.get("finished")
            out.append(
                (
                    datetime.fromisoformat(r["started"]),
                    None if end is None else datetime.fromisoformat(end),
                    str(r.get("code_version")),
                )
            )
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return []
    return sorted(out, key=lambda r: r[0])


def writer_version(finished_at: str, runs: list[tuple[datetime, datetime | None, str]]) -> str:
    """The code version of the invocation that finished a chunk at ``finished_at``."""
    try:
        t = datetime.fromisoformat(finished_at)
    except (TypeError, ValueError):
        return "?"
    found = "?"
    for i, (start, end, version) in enumerate(runs):
        until = end if end is not None else (runs[i + 1][0] if i + 1 < len(runs) else None)
        if start <= t and (until is None or t <= until):
            found = version
    return found


# ----------------------------------------------------------------------------- planning
def plan(
    store: ResultsStore,
    sweep_id: str,
    design: Any,
    cells: Sequence[Any],
    runs_root: Path,
) -> tuple[list[Planned], int]:
    """The chosen cells' first-collision chunks, rebuilt and matched to the store.

    Returns the matched chunks and the number of planned ones the store lacks.

    Raises
    ------
    BadInput
        If a planned condition's stored row or a chunk's runs differ from the plan, or
        the store holds first-collision chunks of the cells that the plan lacks.
    """
    from qlwr._json import canonical_json
    from qlwr.experiments.protocol import plan_chunks
    from qlwr.experiments.reproduce_design import design_conditions

    run_dirs = {cell.name: cell_run_dirs(cell, runs_root) for cell in cells}
    planned = design_conditions(design, run_dirs, list(cells))
    ids = [(pc.condition.condition_id(sweep_id), pc) for pc in planned]
    chunks = plan_chunks(ids, design.cells[0].protocol)["first_collision"]
    by_id = {cid: pc.condition for cid, pc in ids}
    stored_conditions = {d["condition_id"]: d for d in store.conditions(sweep_id)}
    stored_chunks = {d["chunk_id"]: d for d in store.chunks(sweep_id)}
    store_path = store.path
    for cid, cond in by_id.items():
        if cid not in stored_conditions:
            continue
        d = stored_conditions[cid]
        have = (*(d[c] for c in CONDITION_COLUMNS), canonical_json(d["params"]))
        want = (*(getattr(cond, c) for c in CONDITION_COLUMNS), canonical_json(cond.params))
        if have != want:
            raise BadInput(
                f"{store_path}: condition {cid}: stored as {have}, "
                f"expected {want} (the design's condition of that id)"
            )
    out, missing = [], 0
    for chunk in chunks:
        row = stored_chunks.get(chunk.chunk_id)
        if row is None:
            missing += 1
            continue
        have = (row["condition_id"], row["first_run"], row["n_runs"])
        if have != (chunk.condition_id, chunk.first_run, chunk.n_runs):
            raise BadInput(
                f"{store_path}: chunk {chunk.chunk_id}: stored with condition, first run and "
                f"runs {have}, expected {(chunk.condition_id, chunk.first_run, chunk.n_runs)}"
            )
        out.append(Planned(chunk, by_id[chunk.condition_id], str(row["finished_at"])))
    names = {cell.name for cell in cells}
    planned_ids = {c.chunk_id for c in chunks}
    for chunk_id, row in stored_chunks.items():
        cid = row["condition_id"]
        if row["n_runs"] == 0 or chunk_id in planned_ids or cid not in stored_conditions:
            continue
        params = stored_conditions[cid]["params"]
        if params.get("cell") in names and params.get("experiment") is None:
            raise BadInput(
                f"{store_path}: chunk {chunk_id} of cell {params['cell']!r} is not among the "
                "chunks the design plans; expected the store of this design"
            )
    return out, missing


def sample(
    matched: Sequence[Planned], controllers: Sequence[str], per_controller: int, seed: int
) -> list[Planned]:
    """``per_controller`` chunks of each controller, drawn with ``seed`` (deterministic:
    the same store, options and seed draw the same chunks)."""
    rng = random.Random(seed)
    out = []
    for name in controllers:
        pool = sorted(
            (p for p in matched if p.condition.controller == name), key=lambda p: p.chunk.chunk_id
        )
        out += rng.sample(pool, min(per_controller, len(pool)))
    return out


# ----------------------------------------------------------------------------- comparison
def _same(replayed: Any, stored: Any) -> bool:
    """Exact equality: ints as ints, floats bit for bit, NaN and None equal to NULL."""

    def null(v: Any) -> bool:
        return v is None or (isinstance(v, float) and math.isnan(v))

    if null(replayed) or null(stored):
        return null(replayed) and null(stored)
    if isinstance(replayed, float) or isinstance(stored, float):
        return float(replayed).hex() == float(stored).hex()
    return int(replayed) == int(stored)


def compare(store: ResultsStore, chunk: Any, rows: Sequence[Mapping[str, Any]]) -> Outcome:
    """Compare the replayed ``rows`` of ``chunk`` with the stored runs."""
    stored = {
        r["run_index"]: r
        for r in store.runs(condition_id=chunk.condition_id, as_dicts=True)
        if r["run_index"] in chunk.run_indices
    }
    replayed = {int(r["run_index"]): r for r in rows}
    first, identical = None, 0
    for i in chunk.run_indices:
        if i not in stored or i not in replayed:
            where = "the store" if i not in stored else "the replay"
            first = first or f"run {i}: missing from {where}"
            continue
        bad = [f for f in COMPARED if not _same(replayed[i].get(f), stored[i][f])]
        if not bad:
            identical += 1
        elif first is None:
            f = bad[0]
            also = f" (also {', '.join(bad[1:])})" if len(bad) > 1 else ""
            first = f"run {i} {f}: stored {stored[i][f]!r}, replayed {replayed[i].get(f)!r}{also}"
    return Outcome(chunk.n_runs, identical, first)


def describe(cond: Any) -> str:
    """A condition in a few words: controller, parameters, arenas, seed."""
    what = cond.controller
    if cond.power is not None:
        what += f" n={cond.power:g}"
    if cond.degree is not None:
        what += f" deg={cond.degree}"
    if cond.kernel not in (None, "inverse_distance"):
        what += f" {cond.kernel}"
    extra = {k: v for k, v in cond.params.items() if k != "cell"}
    if extra:
        what += " " + ",".join(f"{k}={v}" for k, v in sorted(extra.items()))
    trained = "" if cond.train_arena is None else f" (table of {cond.train_arena})"
    seed = "-" if cond.train_seed is None else str(cond.train_seed)
    return f"{cond.params.get('cell', '-')}: {what} in {cond.arena}{trained}, train seed {seed}"


# ----------------------------------------------------------------------------- main
def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line."""
    p = argparse.ArgumentParser(
        description="Replay a sample of a design store's first-collision chunks and check "
        "that the current code reproduces every run bit for bit."
    )
    p.add_argument("--store", type=Path, default=DEFAULT_STORE, help="the results store")
    p.add_argument(
        "--design",
        type=Path,
        default=None,
        help="the design file (default: design/design.toml beside the store)",
    )
    p.add_argument(
        "--runs",
        type=Path,
        default=None,
        help="the cells' run folders (default: runs/ beside the store)",
    )
    p.add_argument("--cells", default="primary", help="comma-separated cells (default primary)")
    p.add_argument("--controllers", default="table,lwr", help="comma-separated (default table,lwr)")
    p.add_argument(
        "--chunks", type=int, default=3, help="chunks sampled per controller (default 3)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    return p.parse_args(argv)


def _names(text: str, option: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise BadInput(f"{option}: expected one or more comma-separated names, got {text!r}")
    return list(dict.fromkeys(names))


def run(args: argparse.Namespace) -> int:
    """Plan, sample, replay and report; the exit status."""
    from qlwr.experiments.protocol import work_first_collision
    from qlwr.experiments.reproduce import SWEEP_ID
    from qlwr.experiments.reproduce_design import select_cells
    from qlwr.sweeps.chunks import ChunkResult
    from qlwr.sweeps.runner import code_version

    t0 = time.perf_counter()
    store_path: Path = args.store
    design_path = args.design or store_path.parent / "design" / "design.toml"
    runs_root = args.runs or store_path.parent / "runs"
    if args.chunks < 1:
        raise BadInput(f"--chunks: expected an integer >= 1, got {args.chunks}")
    cell_names = _names(args.cells, "--cells")
    controllers = _names(args.controllers, "--controllers")
    if not store_path.is_file():
        raise BadInput(f"{store_path}: no such file; expected a results store (results.sqlite)")
    store = open_store(store_path)
    stored, store_version = stored_design(store, SWEEP_ID)
    if not design_path.is_file():
        raise BadInput(f"{design_path}: no such file; expected the design file (--design)")
    design = load_checked_design(design_path, stored)
    try:
        cells = select_cells(design, cell_names)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    matched, missing = plan(store, SWEEP_ID, design, cells, runs_root)
    for name in controllers:
        if not any(p.condition.controller == name for p in matched):
            have = sorted({p.condition.controller for p in matched})
            raise BadInput(
                f"{store_path}: --controllers: no stored first-collision chunk of {name!r} in "
                f"cells {', '.join(cell_names)}; expected some of {', '.join(have)}"
            )
    writers = invocations(store_path.parent / "run.json")
    print(f"store {store_path}: sweep {SWEEP_ID!r} created by code {store_version}")
    print(f"current code {code_version()}, numba threads {os.environ['NUMBA_NUM_THREADS']}")
    print(
        f"cells {', '.join(c.name for c in cells)}: {len(matched) + missing} first-collision "
        f"chunks planned, {len(matched)} in the store"
        + (f", {missing} not stored" if missing else "")
    )
    chosen = sample(matched, controllers, args.chunks, args.seed)
    print(f"sample (seed {args.seed}): {len(chosen)} chunks, {args.chunks} per controller")
    total = same = 0
    for p in chosen:
        t = time.perf_counter()
        out = work_first_collision(p.chunk)
        rows = out.runs if isinstance(out, ChunkResult) else out
        result = compare(store, p.chunk, rows)
        total += result.n_runs
        same += result.n_identical
        verdict = (
            "identical"
            if result.first_difference is None
            else f"DIFFERS ({result.n_runs - result.n_identical} runs): {result.first_difference}"
        )
        wrote = writer_version(p.finished_at, writers) if writers else None
        print(
            f"{p.chunk.chunk_id}  {describe(p.condition)}; runs {p.chunk.first_run}-"
            f"{p.chunk.first_run + p.chunk.n_runs - 1} ({result.n_runs})"
            + (f", written by {wrote}" if wrote else "")
            + f": {verdict}  [{time.perf_counter() - t:.1f} s]",
            flush=True,
        )
    print(f"{same} of {total} runs identical  [{time.perf_counter() - t0:.1f} s wall]")
    return 0 if same == total else 1


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: the exit status (0 identical, 1 a difference, 2 bad input)."""
    args = parse_args(argv)
    try:
        return run(args)
    except BadInput as exc:
        print(f"replay_store: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
