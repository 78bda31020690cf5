"""The registry of ``qlwr bench`` entries, below every package that registers one.

A module that owns a hot path registers its benchmark with :func:`benchmark`;
:mod:`qlwr.bench` imports those modules and runs what they registered.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

BENCHMARKS: dict[str, Callable[[Any, float], float]] = {}
"""Name -> function(world, scale) returning a rate per second; ``scale`` shrinks work."""


def benchmark(name: str):
    """Register a benchmark under ``name`` (its key in ``qlwr bench --json``)."""

    def deco(func):
        BENCHMARKS[name] = func
        return func

    return deco


def cpu_seconds(func: Callable[[], object]) -> float:
    """The calling thread's CPU time of ``func()``, in seconds.

    For the benchmarks that run on one thread: unlike wall time, it does not count
    the time the thread waits for a core, so another job on the machine slows the
    measured rate only through shared caches and memory, not by taking turns.
    """
    start = time.thread_time()
    func()
    return time.thread_time() - start


def wall_seconds(func: Callable[[], object]) -> float:
    """The wall time of ``func()``, in seconds (for benchmarks on all cores)."""
    start = time.perf_counter()
    func()
    return time.perf_counter() - start


__all__ = ["BENCHMARKS", "benchmark", "cpu_seconds", "wall_seconds"]
