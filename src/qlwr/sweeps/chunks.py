"""The unit of work of a sweep: a :class:`Chunk` of consecutive runs of one condition,
how a sweep is cut into chunks, the seed of every run, and how a worker runs one
(:func:`execute_chunk`, the function an executor is given)."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import socket
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from qlwr._json import canonical_json


@dataclasses.dataclass(frozen=True)
class Chunk:
    """A block of consecutive runs of one condition, and what is needed to compute it.

    Parameters
    ----------
    chunk_id
        Unique id within the store (see :func:`make_chunks`).
    condition_id
        The condition the runs belong to (from ``ResultsStore.add_condition``).
    first_run
        ``run_index`` of the first run; the chunk covers ``first_run ..
        first_run + n_runs - 1``.
    n_runs
        Number of runs (0 for a chunk that only measures metrics).
    payload
        JSON-serialisable parameters of the work function: everything the runs
        depend on (controller, arena, Q-table path, base seed, step cap...).
    """

    chunk_id: str
    condition_id: str
    first_run: int
    n_runs: int
    payload: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def run_indices(self) -> range:
        """The ``run_index`` values of the chunk."""
        return range(self.first_run, self.first_run + self.n_runs)


@dataclasses.dataclass
class ChunkResult:
    """What a work function may return instead of a plain list of rows.

    Attributes
    ----------
    runs
        One dict per run (see ``ResultsStore.write_chunk`` for the fields).
    metrics
        Named per-condition measurements to store with the chunk.
    """

    runs: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    metrics: dict[str, float] = dataclasses.field(default_factory=dict)


WorkFn = Callable[[Chunk], "list[dict[str, Any]] | ChunkResult"]


class ChunkError(RuntimeError):
    """The work function raised for a chunk; the message carries the worker's traceback."""

    def __init__(self, chunk_id: str, message: str, worker_traceback: str) -> None:
        super().__init__(chunk_id, message, worker_traceback)
        self.chunk_id = chunk_id
        self.message = message
        self.worker_traceback = worker_traceback

    def __str__(self) -> str:
        return (
            f"chunk {self.chunk_id}: {self.message}\n"
            f"--- worker traceback ---\n{self.worker_traceback}"
        )


def make_chunks(
    condition_id: str,
    n_runs: int,
    chunk_size: int,
    payload: Mapping[str, Any] | None = None,
    *,
    first_run: int = 0,
) -> list[Chunk]:
    """Split runs ``first_run .. first_run + n_runs - 1`` of a condition into chunks.

    Chunk ids are ``"{condition_id}/{first}-{last}"`` (inclusive run indices), so
    they are stable across restarts; keep ``chunk_size`` in the sweep configuration,
    since a resumed sweep with another chunk size would cut different chunks.

    Parameters
    ----------
    condition_id
        The condition.
    n_runs
        Total number of runs.
    chunk_size
        Runs per chunk (the last chunk may be smaller).
    payload
        Shared by all chunks; must be JSON-serialisable.
    first_run
        ``run_index`` of the first run.

    Returns
    -------
    list of Chunk

    Examples
    --------
    >>> [c.chunk_id for c in make_chunks("abc", 5, 2)]
    ['abc/0-1', 'abc/2-3', 'abc/4-4']
    """
    if n_runs < 0 or chunk_size < 1 or first_run < 0:
        raise ValueError(
            f"make_chunks: expected n_runs >= 0, chunk_size >= 1, first_run >= 0; got "
            f"{n_runs}, {chunk_size}, {first_run}"
        )
    payload = dict(payload or {})
    canonical_json(payload)  # fail here, not in a worker, if it is not JSON-serialisable
    out = []
    for start in range(first_run, first_run + n_runs, chunk_size):
        n = min(chunk_size, first_run + n_runs - start)
        out.append(
            Chunk(f"{condition_id}/{start}-{start + n - 1}", condition_id, start, n, payload)
        )
    return out


def dispatch_order(chunks: Sequence[Chunk]) -> list[Chunk]:
    """The order in which a sweep hands its chunks to the workers: every condition
    spread evenly over the sweep.

    A sweep's conditions differ in cost by orders of magnitude (a random controller
    collides within a few hundred steps, an LWR controller may drive to the step cap),
    and they are planned condition by condition. Dealt out in that order, the first
    chunks would say nothing about the rest, and neither would an ETA paced by them.
    Here the ``n`` chunks of a condition take the places ``(j + u) / n`` of the sweep,
    ``j = 0 .. n - 1`` in a shuffled order, so that every stretch of the sweep holds its
    share of every condition (to within one chunk). The offsets ``u`` of conditions
    planned one after another (in a protocol: the controllers of one table, then the
    next table) step by the golden ratio, so neighbours in the plan, which differ most
    in cost, fall far apart, and any stretch mixes them as the whole sweep does. Replayed
    on the thesis-scale cells' measured chunk times (``tools/eta_replay.py``), the ETA
    paced by the first tenth is then within 20% in 99-100% of the orders, against
    85-95% for a plain shuffle (a sweep of a few dozen chunks, whose tenth is a
    handful, has no order that makes its ETA hold).

    The order depends only on the chunk ids and the order in which the conditions are
    first met in ``chunks``, so a resumed sweep (which plans every chunk, then skips
    the done ones), another executor or another machine deals the same order; which
    chunk runs first never changes what it computes.

    Parameters
    ----------
    chunks
        All chunks of the sweep, in planned order.

    Returns
    -------
    list of Chunk
        The same chunks, in dispatch order.

    Examples
    --------
    >>> chunks = make_chunks("abc", 6, 1)
    >>> sorted(c.chunk_id for c in dispatch_order(chunks)) == [c.chunk_id for c in chunks]
    True
    """
    key = hashlib.sha256("\n".join(sorted(c.chunk_id for c in chunks)).encode()).digest()
    rng = np.random.default_rng(int.from_bytes(key[:8], "little"))
    by_condition: dict[str, list[Chunk]] = {}
    for c in chunks:
        by_condition.setdefault(c.condition_id, []).append(c)
    start = rng.random()
    places = []
    for rank, members in enumerate(by_condition.values()):
        members = sorted(members, key=lambda c: c.chunk_id)
        u = (start + rank * _GOLDEN) % 1.0
        for j, c in zip(rng.permutation(len(members)), members, strict=True):
            places.append(((j + u) / len(members), rank, c.chunk_id, c))
    places.sort(key=lambda p: p[:3])
    return [p[3] for p in places]


_GOLDEN = (5**0.5 - 1) / 2
"""The offset between conditions planned one after another (the golden ratio's
fractional part: any run of them spreads evenly over ``[0, 1)``)."""


def start_seed(base_seed: int, run_index: int) -> int:
    """The seed of run ``run_index``'s start pose: a function of the two arguments only.

    Use the same ``base_seed`` for every condition evaluated in one arena, so the
    runs with the same ``run_index`` start from the same pose in every condition
    and can be compared pairwise (``stats.paired_test``).

    Returns
    -------
    int
        A non-negative 63-bit integer (fits SQLite's INTEGER).

    Examples
    --------
    >>> start_seed(0, 7) == start_seed(0, 7) != start_seed(0, 8)
    True
    """
    ss = np.random.SeedSequence([int(base_seed), int(run_index)])
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def execute_chunk(work_fn: WorkFn, chunk: Chunk) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Run ``work_fn`` on ``chunk`` in a worker; the function the executor is given.

    Fills ``condition_id``, ``worker`` (``host:pid``) and ``elapsed_s`` (the chunk's
    wall time shared equally by its runs) in the rows that lack them, and turns an
    exception of the work function into a :class:`ChunkError` carrying its traceback.
    """
    t0 = time.perf_counter()
    try:
        out = work_fn(chunk)
    except Exception as exc:
        raise ChunkError(
            chunk.chunk_id, f"{type(exc).__name__}: {exc}", traceback.format_exc()
        ) from None
    if isinstance(out, ChunkResult):
        rows, metrics = list(out.runs), dict(out.metrics)
    elif isinstance(out, Mapping):
        rows, metrics = list(out.get("runs", ())), dict(out.get("metrics", {}))
    else:
        rows, metrics = list(out), {}
    per_run_s = (time.perf_counter() - t0) / max(1, len(rows))
    worker = _worker_name()
    filled = []
    for row in rows:
        row = dict(row)
        row.setdefault("condition_id", chunk.condition_id)
        row.setdefault("worker", worker)
        if row.get("elapsed_s") is None:
            row["elapsed_s"] = per_run_s
        filled.append(row)
    return filled, metrics


__all__ = [
    "Chunk",
    "ChunkError",
    "ChunkResult",
    "WorkFn",
    "dispatch_order",
    "execute_chunk",
    "make_chunks",
    "start_seed",
]
