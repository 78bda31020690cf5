"""The thesis' acceptance criterion for a learned behaviour (4.1), as measurements.

"An acceptable collision-avoidance behavior would have the robot covering all of
the reachable area in the arena, while colliding as little as possible. This
specification rules out otherwise ideal collision-avoidance behaviors such as
spinning in place, advance-retreat, etc." (4.1). For a trained table we measure,
for the greedy table controller and for LWR (n = 2, 10 neighbours, bumped and
unbumped states regressed separately as in 5.5):

* from long recovery runs that continue through collisions: the fraction of the
  reachable area covered (5 cm cells), the fraction of 2,000-step windows in which
  the robot stayed within one body diameter (stuck), collisions per 10,000 steps;
* from runs to the first collision: the mean steps and metres, and the fraction of
  runs that *stall*: reach the cap without a collision while their last 2,000
  steps stay within one body diameter. Such a run scores the cap on the thesis'
  measure while doing nothing.

:func:`accepted` applies the bar of the configuration study: LWR covers at least
80% of the reachable area with at most 5% stuck windows, and at most 5% of the
first-collision runs of the table and of LWR stall.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qlwr.control import LWRController, TableController
from qlwr.control.evaluate import (
    STUCK_WINDOW_STEPS,
    FirstCollisions,
    first_collision_runs,
    recovery_run,
    start_poses,
)
from qlwr.sim.world import World

MIN_COVERAGE = 0.80
"""LWR's recovery runs must cover at least this fraction of the reachable area."""
MAX_STUCK = 0.05
"""... with at most this fraction of stuck windows."""
MAX_STALLED = 0.05
"""At most this fraction of the first-collision runs of table and LWR may stall."""


@dataclass(frozen=True)
class AcceptanceBudget:
    """How much simulation one acceptance measurement spends.

    The defaults are the study's bar (4 recovery runs of 300,000 steps, as in the
    thesis' Fig. 4-2; 100 first-collision runs capped at 20,000 steps).
    """

    recovery_runs: int = 4
    recovery_steps: int = 300_000
    first_collision_runs: int = 100
    max_steps: int = 20_000
    seed: int = 1

    def __post_init__(self) -> None:
        for name, low in (
            ("recovery_runs", 1),
            ("recovery_steps", STUCK_WINDOW_STEPS),
            ("first_collision_runs", 1),
            ("max_steps", STUCK_WINDOW_STEPS),
            ("seed", 0),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(
                    f"AcceptanceBudget.{name}: expected an integer >= {low}, got {v!r}"
                )


def controller_measures(
    world: World, controller: Any, budget: AcceptanceBudget
) -> tuple[dict[str, float], FirstCollisions]:
    """Recovery and first-collision measures of one controller in one world, and its
    first-collision runs (the same start poses for every controller: paired)."""
    diameter = 2.0 * world.robot.radius_m
    poses = start_poses(world, budget.recovery_runs, seed=budget.seed)
    rec = [
        recovery_run(world, controller, p, budget.recovery_steps, seed=budget.seed + i)
        for i, p in enumerate(poses)
    ]
    fc_poses = start_poses(world, budget.first_collision_runs, seed=budget.seed + 1)
    fc = first_collision_runs(world, controller, fc_poses, budget.max_steps, seed=budget.seed + 2)
    coverage = np.array([r.coverage_fraction for r in rec])
    measures = {
        "coverage": float(coverage.mean()),
        "coverage_min": float(coverage.min()),
        "stuck_fraction": float(np.mean([r.stuck_fraction for r in rec])),
        "collisions_per_10k": float(np.mean([r.collisions_per_10k for r in rec])),
        "first_collision_steps": float(fc.steps.mean()),
        "first_collision_metres": float(fc.metres.mean()),
        "censored_fraction": float(fc.censored.mean()),
        "stalled_fraction": float(fc.stalled(diameter).mean()),
    }
    return measures, fc


@dataclass(frozen=True)
class Acceptance:
    """The measures of the table and LWR controllers of one run in one arena."""

    arena: str
    table: dict[str, float]
    lwr: dict[str, float]
    table_runs: FirstCollisions | None = field(default=None, repr=False, compare=False)
    lwr_runs: FirstCollisions | None = field(default=None, repr=False, compare=False)

    @property
    def accepted(self) -> bool:
        """Whether the study's bar is met (see the module docstring)."""
        return accepted(self.table, self.lwr)

    def to_dict(self) -> dict[str, Any]:
        """Plain data, with the verdict."""
        return {
            "arena": self.arena,
            "table": self.table,
            "lwr": self.lwr,
            "accepted": self.accepted,
        }


def accepted(table: dict[str, float], lwr: dict[str, float]) -> bool:
    """LWR covers >= 80% with <= 5% stuck windows; <= 5% of either's runs stall."""
    return (
        lwr["coverage"] >= MIN_COVERAGE
        and lwr["stuck_fraction"] <= MAX_STUCK
        and lwr["stalled_fraction"] <= MAX_STALLED
        and table["stalled_fraction"] <= MAX_STALLED
    )


def measure(run: Any, world: World, budget: AcceptanceBudget | None = None) -> Acceptance:
    """The acceptance measures of a trained run (a ``TrainResult`` or run folder).

    Parameters
    ----------
    run
        The trained table.
    world
        Where to measure: the training world, or the same robot in another arena.
    budget
        How long and how many runs.
    """
    budget = budget or AcceptanceBudget()
    table, table_runs = controller_measures(world, TableController.from_run(run), budget)
    lwr, lwr_runs = controller_measures(world, LWRController.from_run(run, power=2.0), budget)
    return Acceptance(str(world.arena.name), table, lwr, table_runs, lwr_runs)


def score(table: dict[str, float], lwr: dict[str, float]) -> float:
    """One number for a search: higher is closer to the thesis' acceptable behaviour.

    Coverage minus stuck and stalled fractions, LWR counted fully and the table
    half (the bar is on LWR, but a table that stalls makes a poor baseline), minus
    a small penalty on the log of the collision rate ("colliding as little as
    possible"). Its best value is 1.5.
    """
    part = lambda m: m["coverage"] - m["stuck_fraction"] - m["stalled_fraction"]  # noqa: E731
    collisions = 0.5 * (table["collisions_per_10k"] + lwr["collisions_per_10k"])
    return float(part(lwr) + 0.5 * part(table) - 0.1 * np.log10(1.0 + collisions))
