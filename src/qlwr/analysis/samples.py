"""A condition's runs per training seed as survival data (:class:`Sample`), with
stalls optionally scored as failures."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from qlwr.control.evaluate import STALL_EXTENT_M

NO_SEED = -1
"""Seed key of a condition without a training seed (random, always forward)."""


@dataclass(frozen=True)
class Sample:
    """A condition's runs per training seed, as survival data.

    ``seeds[s] = (run_index, time, event)``, each ordered by run index; a condition
    without a training seed has the single key :data:`NO_SEED`.
    """

    label: str
    seeds: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]
    censored_fraction: float

    @property
    def n_seeds(self) -> int:
        """Training seeds (0 for a condition without one)."""
        return sum(1 for s in self.seeds if s != NO_SEED)

    @property
    def n_runs(self) -> int:
        """Runs over all seeds."""
        return sum(len(v[0]) for v in self.seeds.values())


def sample_of(
    group: Any,
    measure: str = "steps",
    stalls_as_failures: bool = False,
    stall_window: int | None = None,
    stalls_from_onset: bool = False,
) -> Sample:
    """The runs of a :class:`~qlwr.experiments.results.ConditionGroup` as a :class:`Sample`.

    Parameters
    ----------
    group
        The condition over its seeds.
    measure
        ``"steps"`` or ``"metres"`` to the first collision.
    stalls_as_failures
        Score a stalled run (censored, its last ``stall_window`` steps within the
        stall extent) as a failure: in steps at ``steps - stall_window``, the start of
        the window in which it was found stuck (the runs record only that window, so
        this is the latest step at which its stall can have begun); in metres at what
        it travelled. A stalled run then no longer counts as censored.
    stall_window
        Steps of the stall window (default: the first-collision runs' own,
        :data:`qlwr.control.evaluate.STUCK_WINDOW_STEPS`).
    stalls_from_onset
        Score every run that stalled (its recorded ``stall_onset``, the first step of
        its first window of stalled positions) as a failure at the earlier of its
        onset and its collision, in steps; in metres at what it travelled. A run
        without a stall keeps its steps and censoring. Needs the onsets recorded.

    Returns
    -------
    Sample

    Raises
    ------
    ValueError
        With ``stalls_from_onset``, for runs whose stall onset was not recorded (a store
        written before onsets were), naming the condition.
    """
    if stalls_as_failures and stalls_from_onset:
        raise ValueError("stalls_as_failures and stalls_from_onset: choose one scoring")
    if measure not in ("steps", "metres"):
        raise ValueError(f"measure: expected 'steps' or 'metres', got {measure!r}")
    from qlwr.control.evaluate import STUCK_WINDOW_STEPS, stalled_runs

    window = STUCK_WINDOW_STEPS if stall_window is None else int(stall_window)
    seeds = {}
    n_cens = n_all = 0
    for s in sorted(group.seeds):
        r = group.seeds[s]
        t = np.asarray(getattr(r, measure), dtype=np.float64).copy()
        event = ~np.asarray(r.censored, dtype=bool)
        if stalls_from_onset:
            onset = getattr(r, "stall_onset", None)
            if onset is None or (np.asarray(onset) < 0).any():
                raise ValueError(
                    f"{group.label}, seed {s}: stall onsets not recorded; evaluate the runs "
                    "again to score stalls from their onset"
                )
            stalled = np.asarray(onset) > 0
            if measure == "steps":
                t[stalled] = np.minimum(t[stalled], np.asarray(onset, dtype=np.float64)[stalled])
            event = event | stalled
        if stalls_as_failures:
            stalled = stalled_runs(r.censored, r.tail_extent_m, STALL_EXTENT_M)
            if measure == "steps":
                t[stalled] = np.maximum(t[stalled] - window, 0.0)
            event = event | stalled
        n_cens += int((~event).sum())
        n_all += len(t)
        seeds[int(s)] = (np.asarray(r.run_index, dtype=np.int64), t, event)
    return Sample(group.label, seeds, n_cens / n_all if n_all else math.nan)
