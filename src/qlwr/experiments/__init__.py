"""Experiment infrastructure: the results store, statistics and chunked sweeps.

- :mod:`qlwr.experiments.store`: :class:`ResultsStore`, the one SQLite file all
  results go to, written a chunk at a time in single transactions.
- :mod:`qlwr.experiments.runner`: :func:`run_sweep`, resumable chunked execution.
- :mod:`qlwr.experiments.cluster`: :func:`get_executor`, local processes or Dask.
- :mod:`qlwr.analysis.stats`: Kaplan-Meier, restricted means, bootstrap, tests.

Names are imported on first use, so a worker process that only needs the runner
does not import Dask or the statistics.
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
