"""The reinforcement schedule: what each outcome of an action earns (thesis 4.1)."""

from __future__ import annotations

import math

import numpy as np

DEFAULT_REWARDS: dict[str, float] = {
    "collision": -20.0,
    "forward": 5.0,
    "turn": 2.0,
    "backup": 1.0,
}
"""The thesis' reinforcement schedule (4.1); the ``default`` preset changes it."""

R_COLLISION = 4
"""Index of the collision's reward in :func:`reward_vector` (after the four actions)."""


def reward_vector(rewards: dict[str, float] | None = None) -> np.ndarray:
    """Rewards as a float64 array: forward, left, right, back up, then collision
    (indexed by action, and :data:`R_COLLISION`); keys left out keep the thesis' value."""
    r = dict(DEFAULT_REWARDS)
    if rewards:
        unknown = set(rewards) - set(DEFAULT_REWARDS)
        if unknown:
            raise ValueError(
                f"rewards: unknown keys {sorted(unknown)}; "
                f"expected some of {sorted(DEFAULT_REWARDS)}"
            )
        for k, v in rewards.items():
            try:
                value = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"rewards.{k}: expected a number, got {v!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"rewards.{k}: expected a finite number, got {v!r}")
            r[k] = value
    return np.array([r["forward"], r["turn"], r["turn"], r["backup"], r["collision"]])
