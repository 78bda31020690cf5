"""Sweeps of evaluation runs: the results store and chunked, resumable execution.

Nothing here knows the thesis' protocol, a controller or the simulator: a sweep is a
list of chunks, a work function computes a chunk's rows from the chunk alone, and the
store keeps them. :mod:`qlwr.experiments` plans the thesis' sweeps on top of it.

- :mod:`qlwr.sweeps.store`: :class:`ResultsStore`, the one SQLite file all results
  go to, written a chunk at a time in single transactions; its format in
  :mod:`~qlwr.sweeps.store_schema`, the checks of its rows in
  :mod:`~qlwr.sweeps.store_rows`, CSV and Parquet in :mod:`~qlwr.sweeps.store_export`.
- :mod:`qlwr.sweeps.chunks`: :class:`Chunk`, :func:`make_chunks`, :func:`start_seed`,
  the dispatch order and what a worker runs.
- :mod:`qlwr.sweeps.runner`: :func:`run_sweep`, resumable chunked execution.
- :mod:`qlwr.sweeps.progress`: :class:`Progress` and its ETA, :class:`SweepSummary`.
- :mod:`qlwr.sweeps.cluster`: :func:`get_executor`, local processes or Dask.

Names are imported on first use, so a worker process that only needs the runner
does not import Dask.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ResultsStore": "store",
    "StoreError": "store_schema",
    "Condition": "store_schema",
    "Chunk": "runner",
    "ChunkResult": "runner",
    "ChunkError": "runner",
    "Progress": "runner",
    "ProgressPrinter": "runner",
    "SweepAborted": "runner",
    "SweepInterrupted": "runner",
    "SweepSummary": "runner",
    "code_version": "runner",
    "make_chunks": "runner",
    "run_sweep": "runner",
    "start_seed": "runner",
    "add_cluster_arguments": "cluster",
    "get_executor": "cluster",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
