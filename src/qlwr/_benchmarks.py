"""The registry of ``qlwr bench`` entries, below every package that registers one.

A module that owns a hot path registers its benchmark with :func:`benchmark`;
:mod:`qlwr.bench` imports those modules and runs what they registered.
"""

from __future__ import annotations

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


__all__ = ["BENCHMARKS", "benchmark"]
