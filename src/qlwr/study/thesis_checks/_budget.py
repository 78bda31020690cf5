"""The budget of the thesis checks: seeds, updates, start poses, caps."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class CheckBudget:
    """How much every study trains and measures (one dataclass for all five).

    Every study uses the training seed as the unit of replication; a condition's
    tables are seeds ``0 .. seeds - 1``.
    """

    seeds: int = 5
    """Training seeds per condition (tables)."""
    steps: int = 8_000_000
    """Q-updates per table."""
    milestones: tuple[int, ...] = (500_000, 2_000_000)
    """Earlier updates at which a copy of every table is kept (the learning curve of
    the back-up study); each a multiple of 50,000 below ``steps - chatter_window``."""
    chatter_window: int = 1_000_000
    """The last updates of training, over which the Q-table is sampled every 50,000
    updates to measure its chattering."""
    n_poses: int = 40
    """Start poses of the runs to the first collision, the same for every condition
    of an arena."""
    cap: int = 100_000
    """Step cap of a run to the first collision (a longer run is censored)."""
    recovery_runs: int = 2
    """Long runs per table and arena for the collisions by corner."""
    recovery_steps: int = 300_000
    """Steps of each long run (the thesis' Figure 4-2 ran 300,000)."""
    agreement_steps: int = 5_000
    """Steps of each of two table runs whose observations the network is checked on."""
    nn_max_iter: int = 1000
    """L-BFGS iterations of the network fits."""

    def __post_init__(self) -> None:
        chunk = 50_000
        for name in ("seeds", "steps", "n_poses", "cap", "recovery_runs"):
            if getattr(self, name) < 1:
                raise ValueError(f"CheckBudget.{name}: expected >= 1, got {getattr(self, name)}")
        w = self.chatter_window
        if w < 2 * chunk or w % chunk or self.steps % w:
            raise ValueError(
                f"CheckBudget.chatter_window: expected a multiple of {chunk:,} (at least two) "
                f"that divides steps ({self.steps:,}), got {w:,}"
            )
        for m in self.milestones:
            if m % chunk or not 0 < m <= self.steps - w:
                raise ValueError(
                    f"CheckBudget.milestones: expected multiples of {chunk:,} in "
                    f"(0, {self.steps - w:,}], got {m:,}"
                )
        object.__setattr__(self, "milestones", tuple(sorted(int(m) for m in self.milestones)))

    @property
    def curve(self) -> tuple[int, ...]:
        """The updates at which tables are measured: the milestones, then the end."""
        return (*self.milestones, self.steps)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, the key a study's saved result is reused under."""
        d = asdict(self)
        d["milestones"] = list(self.milestones)
        return d


TINY = CheckBudget(
    seeds=3,
    steps=200_000,
    milestones=(50_000,),
    chatter_window=100_000,
    n_poses=4,
    cap=400,
    recovery_runs=1,
    recovery_steps=3_000,
    agreement_steps=300,
    nn_max_iter=50,
)
"""A budget for tests: every code path, no meaning."""
