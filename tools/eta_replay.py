"""How far off the ETA of a sweep is after its first tenth, replayed from a results store.

A sweep's ETA is paced by the chunks finished so far (``qlwr.sweeps.runner``).
This replays every first-collision sweep of a store on ``W`` workers, each chunk taking
the time its runs were measured to take (the stored ``elapsed_s``), in two dispatch
orders: the planned one (condition by condition) and
:func:`qlwr.sweeps.chunks.dispatch_order`. At the moment a tenth of the chunks is
done it compares the ETA the runner would print with the time that was actually left.

Run it with ``PYTHONPATH=src python tools/eta_replay.py STORE [--workers 2]``.
"""

from __future__ import annotations

import argparse
import heapq
import sqlite3
import sys
from pathlib import Path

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
    args = parser.parse_args(argv)
    if not args.store.is_file():
        parser.error(f"{args.store}: no such results store")
    conn = sqlite3.connect(f"file:{args.store}?mode=ro", uri=True)
    print("sweep | chunks | work (s) | order | ETA at 1/10 (s) | left (s) | error")
    for (sweep_id,) in conn.execute("SELECT sweep_id FROM sweeps ORDER BY created"):
        timed = sweep_chunks(conn, sweep_id)
        if len(timed) < 20:
            continue
        cost = {c.chunk_id: d for c, d in timed}
        planned = [c for c, _ in timed]
        for name, order in (("planned", planned), ("shuffled", dispatch_order(planned))):
            eta, left = replay([cost[c.chunk_id] for c in order], args.workers)
            print(
                f"{sweep_id} | {len(timed)} | {sum(cost.values()):,.0f} | {name} | "
                f"{eta:,.0f} | {left:,.0f} | {eta / left - 1:+.0%}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
