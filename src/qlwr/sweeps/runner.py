"""Chunked, resumable execution of a sweep on local processes or a Dask cluster.

A sweep is a list of :class:`Chunk` s. A chunk is a block of consecutive runs of one
condition plus a JSON-like ``payload`` that says everything needed to compute them
(controller, arena, Q-table file, base seed, step cap...). A *work function*
``work_fn(chunk) -> rows`` computes a chunk's runs from the chunk alone, so the
results do not depend on which process, machine or executor ran it.

:func:`run_sweep` skips the chunks the store already has, sends the rest to a
:class:`concurrent.futures.Executor` and writes each finished chunk from the calling
process (the store's only writer). Interrupting it (Ctrl-C) or losing a worker keeps
every chunk written so far; running it again with ``resume=True`` continues.

Work functions and chunks are pickled to reach the worker processes (they are code
and parameters the caller wrote); files that qlwr reads are never unpickled.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import (
    FIRST_COMPLETED,
    Executor,
    Future,
    ProcessPoolExecutor,
    wait,
)
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._workers import stop_process_pool, worker_initializer
from qlwr.sweeps.chunks import (
    Chunk,
    ChunkError,
    ChunkResult,
    WorkFn,
    dispatch_order,
    execute_chunk,
    make_chunks,
    start_seed,
)
from qlwr.sweeps.progress import Progress, ProgressPrinter, SweepSummary
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import StoreError

MP_START_METHOD = "spawn"
"""Start method of the local worker processes. Not ``fork``: a forked child inherits
numba's threading layer and any running threads of the parent in an undefined state;
``spawn`` starts each worker from a fresh interpreter on every platform."""


CANCEL_TIMEOUT_S = 5.0  # seconds allowed for cancelling pending chunks on a stop


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_sweep`; what was written is kept, resume continues."""


class SweepAborted(RuntimeError):
    """The executor failed (a worker died, the cluster was lost); resume continues."""


def code_version() -> str:
    """The qlwr version plus, inside a git checkout, ``git describe --dirty``.

    Examples
    --------
    >>> code_version().startswith("0.")
    True
    """
    from qlwr._version import __version__

    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "describe", "--always", "--dirty", "--abbrev=12"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return __version__
    return f"{__version__}+g{out}" if out else __version__


# --------------------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------------------


def _ignore_sigint(parent: int) -> None:
    """Worker initializer: Ctrl-C is handled by the driver, which stops the workers,
    and a worker whose driver (``parent``) died (``kill -9``) stops itself within a
    second."""
    worker_initializer(parent, ignore_sigint=True)


def make_process_pool(max_workers: int | None = None) -> ProcessPoolExecutor:
    """A pool of ``max_workers`` (default: all cores) ``spawn``-ed worker processes.

    The workers ignore SIGINT: on Ctrl-C the driver cancels the pending chunks and
    stops the workers itself, instead of every worker printing a traceback.
    """
    n = max_workers or os.cpu_count() or 1
    return ProcessPoolExecutor(
        max_workers=n,
        mp_context=multiprocessing.get_context(MP_START_METHOD),
        initializer=_ignore_sigint,
        initargs=(os.getpid(),),
    )


class _QueueDepth:
    """How many chunks to keep submitted: twice what the executor runs at once.

    A Dask cluster grows and shrinks as workers join and leave, so its thread count
    is asked again every ``refresh_s``.
    """

    refresh_s = 5.0

    def __init__(self, executor: Executor, fixed: int | None) -> None:
        self.executor = executor
        self.fixed = fixed
        self._value = 0
        self._checked = -float("inf")

    def __call__(self) -> int:
        if self.fixed:
            return self.fixed
        now = time.monotonic()
        if now - self._checked >= self.refresh_s:
            self._checked = now
            self._value = max(4, 2 * self._slots())
        return self._value

    def _slots(self) -> int:
        workers = getattr(self.executor, "_max_workers", None)
        if isinstance(workers, int) and workers > 0:
            return workers
        client = getattr(self.executor, "_client", None)  # a Dask ClientExecutor
        if client is not None:
            with contextlib.suppress(Exception):
                return sum(client.nthreads().values())
        return os.cpu_count() or 1


# --------------------------------------------------------------------------------------
# the driver
# --------------------------------------------------------------------------------------


def _check_chunks(store: ResultsStore, sweep_id: str, chunks: Sequence[Chunk]) -> None:
    ids = [c.chunk_id for c in chunks]
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})[:5]
        raise ValueError(f"chunks: duplicate chunk ids {dup}")
    known = {c["condition_id"] for c in store.conditions(sweep_id)}
    unknown = sorted({c.condition_id for c in chunks} - known)
    if unknown:
        raise StoreError(
            f"{store.path}: chunks refer to conditions not in sweep {sweep_id!r}: "
            f"{unknown[:5]}; add_condition them first"
        )
    spans: dict[str, list[tuple[int, int]]] = {}
    for c in chunks:
        spans.setdefault(c.condition_id, []).append((c.first_run, c.first_run + c.n_runs))
    for cid, s in spans.items():
        s.sort()
        for (_, end), (start, _) in itertools.pairwise(s):
            if start < end:
                raise ValueError(f"chunks: overlapping run ranges for condition {cid}")


def run_sweep(
    store: ResultsStore,
    sweep_id: str,
    chunks: Iterable[Chunk],
    work_fn: WorkFn,
    executor: Executor | None = None,
    max_workers: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    resume: bool = True,
    *,
    max_pending: int | None = None,
) -> SweepSummary:
    """Compute the chunks of a sweep that are not yet stored, and store them.

    Parameters
    ----------
    store
        The results store; the sweep and its conditions must already be in it.
    sweep_id
        The sweep.
    chunks
        All chunks of the sweep (done ones are skipped). They are dealt to the
        workers in :func:`~qlwr.sweeps.chunks.dispatch_order`, every condition
        spread evenly, so the ETA paced by the first chunks holds for the rest.
    work_fn
        ``work_fn(chunk)`` returns the chunk's rows (list of dicts) or a
        :class:`ChunkResult`. A top-level function of an importable module (it is
        pickled by reference to reach the workers); its result must depend only on
        the chunk.
    executor
        Where to run: any :class:`concurrent.futures.Executor` (see
        :func:`qlwr.sweeps.cluster.get_executor`). Default: a pool of ``spawn``-ed
        processes, one per core, created and shut down here.
    max_workers
        Size of the default pool.
    progress
        Called with a :class:`Progress` at the start and after each stored chunk
        (e.g. :class:`ProgressPrinter`).
    resume
        Skip the chunks already done. With False, a sweep that has done chunks is
        an error (nothing is recomputed or overwritten).
    max_pending
        Chunks submitted ahead of the results (default: twice the executor's worker
        count, at least 4); bounds memory and makes Ctrl-C quick.

    Returns
    -------
    SweepSummary

    Raises
    ------
    SweepInterrupted
        On Ctrl-C (a :class:`KeyboardInterrupt`): pending chunks are cancelled,
        finished ones written, the sweep marked ``interrupted``.
    SweepAborted
        When the executor fails (a worker process died, the cluster went away).
    ChunkError
        When the work function raises; the worker's traceback is in the message.
    """
    chunks = list(chunks)
    _check_chunks(store, sweep_id, chunks)
    done = store.done_chunks(sweep_id)
    if done and not resume:
        raise StoreError(
            f"{store.path}: sweep {sweep_id!r} already has {len(done)} done chunks; "
            "pass --resume to continue it"
        )
    todo = [c for c in dispatch_order(chunks) if c.chunk_id not in done]
    total = len(chunks)
    skipped = total - len(todo)
    state = _DriverState(sweep_id, total, skipped, len(todo), progress)
    store.set_sweep_status(sweep_id, "running")
    state.report()
    if not todo:
        store.set_sweep_status(sweep_id, "done")
        return state.summary()

    own = executor is None
    pool: Executor = make_process_pool(max_workers) if executor is None else executor
    depth = _QueueDepth(pool, max_pending)
    pending: dict[Future[Any], Chunk] = {}
    queue = iter(todo)

    def refill() -> None:
        while len(pending) < depth():
            chunk = next(queue, None)
            if chunk is None:
                return
            pending[pool.submit(execute_chunk, work_fn, chunk)] = chunk

    try:
        refill()
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED, timeout=depth.refresh_s)
            for fut in finished:
                chunk = pending.pop(fut)
                state.written(_write(store, sweep_id, chunk, fut.result()))
            refill()
    except KeyboardInterrupt as exc:
        _wind_down(store, sweep_id, pending, state, pool, own, "interrupted")
        msg = state.stopped_message(store, "interrupted")
        print(msg, file=sys.stderr, flush=True)
        raise SweepInterrupted(msg) from exc
    except (ChunkError, StoreError, sqlite3.Error):  # a bug in the work or a store problem
        _wind_down(store, sweep_id, pending, state, pool, own, "failed")
        raise
    except BaseException as exc:  # BrokenProcessPool, CancelledError, lost Dask scheduler...
        _wind_down(store, sweep_id, pending, state, pool, own, "interrupted")
        detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise SweepAborted(
            state.stopped_message(
                store,
                f"stopped: the executor failed ({detail}; a worker process died or the "
                "connection to the cluster was lost)",
            )
        ) from exc
    else:
        if own:
            pool.shutdown(wait=True)
    store.set_sweep_status(sweep_id, "done")
    return state.summary()


def _write(
    store: ResultsStore,
    sweep_id: str,
    chunk: Chunk,
    result: tuple[list[dict[str, Any]], dict[str, float]],
) -> tuple[bool, int]:
    """Store one finished chunk; returns (newly written, number of runs)."""
    rows, metrics = result
    new = store.write_chunk(
        sweep_id,
        chunk.chunk_id,
        rows,
        condition_id=chunk.condition_id,
        first_run=chunk.first_run,
        n_runs=chunk.n_runs,
        metrics=metrics,
    )
    return new, len(rows)


def _wind_down(
    store: ResultsStore,
    sweep_id: str,
    pending: dict[Future[Any], Chunk],
    state: _DriverState,
    pool: Executor,
    own: bool,
    status: str,
) -> None:
    """After a failure: keep what finished, stop the rest, record the sweep's status.

    Errors here are suppressed so that the one that stopped the sweep is reported.
    """
    with contextlib.suppress(Exception):
        _salvage(store, sweep_id, pending, state)
    _stop(pool, pending, own)
    with contextlib.suppress(Exception):
        store.set_sweep_status(sweep_id, status)


def _salvage(
    store: ResultsStore, sweep_id: str, pending: dict[Future[Any], Chunk], state: _DriverState
) -> None:
    """Write the chunks that finished successfully but were not collected yet."""
    for fut, chunk in list(pending.items()):
        if not fut.done() or fut.cancelled():
            continue
        with contextlib.suppress(Exception):  # a second Ctrl-C still stops this
            if fut.exception(timeout=0) is None:
                state.written(_write(store, sweep_id, chunk, fut.result(timeout=0)))
                del pending[fut]


def _stop(pool: Executor, pending: dict[Future[Any], Chunk], own: bool) -> None:
    # Cancelling a Dask future talks to the scheduler, which may be gone: bound the wait.
    canceller = threading.Thread(
        target=lambda: [fut.cancel() for fut in list(pending)], name="qlwr-cancel", daemon=True
    )
    canceller.start()
    canceller.join(CANCEL_TIMEOUT_S)
    if own and isinstance(pool, ProcessPoolExecutor):
        stop_process_pool(pool)
    elif own:
        pool.shutdown(wait=False, cancel_futures=True)


class _DriverState:
    """Counters of one :func:`run_sweep` call and the progress callback."""

    def __init__(
        self,
        sweep_id: str,
        total: int,
        skipped: int,
        n_todo: int,
        progress: Callable[[Progress], None] | None,
    ) -> None:
        self.sweep_id = sweep_id
        self.total = total
        self.skipped = skipped
        self.n_todo = n_todo
        self.chunks_written = 0
        self.runs_written = 0
        self.progress = progress
        self.t0 = time.perf_counter()
        self.t_first: float | None = None  # when the first chunk of this call was stored

    def written(self, outcome: tuple[bool, int]) -> None:
        was_new, n_rows = outcome
        if was_new:
            self.chunks_written += 1
            self.runs_written += n_rows
            if self.t_first is None:
                self.t_first = time.perf_counter()
        else:  # done meanwhile by another driver sharing the store
            self.skipped += 1
            self.n_todo -= 1
        self.report()

    def report(self) -> None:
        if self.progress is None:
            return
        elapsed = time.perf_counter() - self.t0
        rate = self.runs_written / elapsed if elapsed > 0 else 0.0
        remaining = self.n_todo - self.chunks_written
        if remaining <= 0:
            eta = 0.0
        elif self.chunks_written >= 2 and self.t_first is not None:
            # Paced by the chunks after the first: the first one also pays for starting
            # the workers and compiling their kernels, which would inflate the estimate.
            since_first = time.perf_counter() - self.t_first
            eta = since_first / (self.chunks_written - 1) * remaining
        elif self.chunks_written:
            eta = elapsed / self.chunks_written * remaining
        else:
            eta = np.inf
        self.progress(
            Progress(
                sweep_id=self.sweep_id,
                done=self.skipped + self.chunks_written,
                total=self.total,
                skipped=self.skipped,
                runs_done=self.runs_written,
                elapsed_s=elapsed,
                runs_per_s=rate,
                eta_s=float(eta),
            )
        )

    def summary(self) -> SweepSummary:
        return SweepSummary(
            sweep_id=self.sweep_id,
            total=self.total,
            skipped=self.skipped,
            written=self.chunks_written,
            runs_written=self.runs_written,
            elapsed_s=time.perf_counter() - self.t0,
        )

    def stopped_message(self, store: ResultsStore, what: str) -> str:
        done = self.skipped + self.chunks_written
        return (
            f"sweep {self.sweep_id} {what}: {done} of {self.total} chunks are saved in "
            f"{store.path}; run the same command again with --resume to continue"
        )


__all__ = [
    "MP_START_METHOD",
    "Chunk",
    "ChunkError",
    "ChunkResult",
    "Progress",
    "ProgressPrinter",
    "SweepAborted",
    "SweepInterrupted",
    "SweepSummary",
    "WorkFn",
    "code_version",
    "execute_chunk",
    "make_chunks",
    "make_process_pool",
    "run_sweep",
    "start_seed",
]
