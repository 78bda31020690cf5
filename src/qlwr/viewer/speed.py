"""The viewer's speed ladder: the steps per second that ``+`` and ``-`` move through."""

from __future__ import annotations

import math

SPEED_LADDER: tuple[float, ...] = (
    1.0,
    2.0,
    5.0,
    10.0,
    20.0,
    50.0,
    100.0,
    200.0,
    500.0,
    1_000.0,
    2_000.0,
    5_000.0,
    10_000.0,
    20_000.0,
    50_000.0,
    math.inf,
)
"""Speeds in steps per second that ``+`` and ``-`` move through; ``inf`` is unlimited."""


DEFAULT_SPEED = 100.0  # steps per second (5x real time with the 50 ms control period)


def nearest_speed_index(speed: float) -> int:
    """Index of the ladder speed nearest to ``speed`` (in ratio)."""
    if not speed > 0:
        raise ValueError(f"speed: expected steps per second > 0 (or inf), got {speed}")
    if math.isinf(speed):
        return len(SPEED_LADDER) - 1
    finite = [s for s in SPEED_LADDER if math.isfinite(s)]
    return min(range(len(finite)), key=lambda k: abs(math.log(finite[k] / speed)))
