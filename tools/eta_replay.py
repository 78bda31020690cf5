"""How far off the ETA of a sweep is after its first tenth, replayed from a results store.

A sweep's ETA is paced by the chunks finished so far (``qlwr.sweeps.runner``).
This replays every first-collision sweep of a store on ``W`` workers, each chunk taking
the time its runs were measured to take (the stored ``elapsed_s``), in two dispatch
orders: the planned one (condition by condition) and
:func:`qlwr.sweeps.chunks.dispatch_order`. At the moment a tenth of the chunks is
done it compares the ETA the runner would print with the time that was actually left.
A design's sweep is also replayed cell by cell (each cell is evaluated by its own
invocation), and for each sweep or cell ``--draws`` orders more of each kind say how
often the ETA lands within 20%: ``dispatch_order`` over the chunk ids salted with the
draw's number, and plain shuffles.

Run it with ``PYTHONPATH=src python tools/eta_replay.py STORE [--workers 2] [--draws 200]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import heapq
import sqlite3
import sys
from pathlib import Path

import numpy as np

from qlwr.sweeps.chunks import Chunk, dispatch_order


def replay(durations: list[float], workers: int) -> tuple[float, float]:
    """(ETA printed when a tenth of the chunks is done, time actually left then).

    Chunks are taken in list order by the first free worker; the ETA is the runner's:
    the time since the first chunk finished, per chunk finished after it, times the
    chunks left.
    """
    free = [0.0] * workers
    ends = []
    for d in durations:
        start = heapq.heappop(free)
        ends.append(start + d)
        heapq.heappush(free, start + d)
    ends.sort()
    n = len(ends)
    k = max(2, n // 10)
    eta = (ends[k - 1] - ends[0]) / (k - 1) * (n - k)
    return eta, ends[-1] - ends[k - 1]


def sweep_chunks(conn: sqlite3.Connection, sweep_id: str) -> list[tuple[Chunk, float]]:
    """The sweep's run chunks in planned order (conditions as added), with durations."""
    rows = conn.execute(
        "SELECT k.chunk_id, k.condition_id, k.first_run, k.n_runs, "
        "(SELECT SUM(r.elapsed_s) FROM runs r WHERE r.condition_id = k.condition_id "
        "AND r.run_index >= k.first_run AND r.run_index < k.first_run + k.n_runs) "
        "FROM chunks k JOIN conditions c ON c.condition_id = k.condition_id "
        "WHERE k.sweep_id = ? AND k.n_runs > 0 ORDER BY c.rowid, k.first_run",
        (sweep_id,),
    ).fetchall()
    return [(Chunk(cid, cond, first, n), float(d or 0.0)) for cid, cond, first, n, d in rows]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", type=Path)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--draws", type=int, default=200)
    args = parser.parse_args(argv)
    if not args.store.is_file():
        parser.error(f"{args.store}: no such results store")
    conn = sqlite3.connect(f"file:{args.store}?mode=ro", uri=True)
    cells = dict(
        conn.execute("SELECT condition_id, json_extract(params_json, '$.cell') FROM conditions")
    )
    print(
        "sweep | chunks | work (s) | order | ETA at 1/10 (s) | left (s) | error | "
        f"within 20%: dispatch_order, shuffles ({args.draws} each)"
    )
    for (sweep_id,) in conn.execute("SELECT sweep_id FROM sweeps ORDER BY created"):
        timed = sweep_chunks(conn, sweep_id)
        parts = {sweep_id: timed}
        for cell in dict.fromkeys(cells.get(c.condition_id) for c, _ in timed):
            if cell is not None:
                parts[f"{sweep_id}/{cell}"] = [t for t in timed if cells[t[0].condition_id] == cell]
        for name, part in parts.items():
            if len(part) >= 20:
                _report(name, part, args.workers, args.draws)
    return 0


def _report(name: str, timed: list[tuple[Chunk, float]], workers: int, draws: int) -> None:
    cost = {c.chunk_id: d for c, d in timed}
    planned = [c for c, _ in timed]

    def error(order: list[Chunk], salt: str = "") -> float:
        eta, left = replay([cost[c.chunk_id.removesuffix(salt)] for c in order], workers)
        return eta / left - 1

    salted = []
    for k in range(draws):
        salt = f"#{k}"
        renamed = [dataclasses.replace(c, chunk_id=c.chunk_id + salt) for c in planned]
        salted.append(error(dispatch_order(renamed), salt))
    rng = np.random.default_rng(0)
    shuffled = [error([planned[i] for i in rng.permutation(len(planned))]) for _ in range(draws)]

    def within(errors: list[float]) -> str:
        return f"{np.mean(np.abs(errors) <= 0.2):.0%}"

    for label, order in (("planned", planned), ("dispatch_order", dispatch_order(planned))):
        eta, left = replay([cost[c.chunk_id] for c in order], workers)
        print(
            f"{name} | {len(timed)} | {sum(cost.values()):,.0f} | {label} | "
            f"{eta:,.0f} | {left:,.0f} | {eta / left - 1:+.0%} | "
            + (f"{within(salted)}, {within(shuffled)}" if label != "planned" else "")
        )


if __name__ == "__main__":
    sys.exit(main())
