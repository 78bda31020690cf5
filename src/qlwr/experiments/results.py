"""Read a results store back as conditions grouped over training seeds."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qlwr.analysis.samples import STALL_EXTENT_M
from qlwr.analysis.text import seeds_text
from qlwr.sweeps.store import ResultsStore

FIT_CONVERGED = "fit_converged"
"""Metric of a condition whose controller fits a network: 1 when the solver met its
tolerance, 0 when it stopped at its iteration limit (written with the condition's
first chunk of runs, :func:`qlwr.experiments.protocol.work_first_collision`)."""
FIT_ITERATIONS = "fit_iterations"
"""Metric beside :data:`FIT_CONVERGED`: the solver iterations the fit ran."""


@dataclass
class SeedRuns:
    """The runs of one condition with one training seed, ordered by run index."""

    run_index: np.ndarray
    steps: np.ndarray
    censored: np.ndarray
    collision_xy: np.ndarray  # (n, 2), NaN where censored
    metres: np.ndarray  # metres travelled before the first collision (NaN if not recorded)
    tail_extent_m: np.ndarray  # how far a censored run moved at its end (NaN otherwise)
    stall_onset: np.ndarray | None = None
    """The first step of each run's first stall, 0 for none, -1 where the store did not
    record it (:data:`qlwr.sweeps.store_rows.NO_ONSET`); None: not given."""


@dataclass
class ConditionGroup:
    """One condition over all its training seeds."""

    controller: str
    arena: str
    train_arena: str | None
    power: float | None
    degree: int | None
    kernel: str | None
    params: dict[str, Any]
    seeds: dict[int, SeedRuns] = field(default_factory=dict)
    metrics: dict[int, dict[str, float]] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """A short human-readable name."""
        c = self.controller
        if c == "lwr":
            if self.kernel == "gaussian":
                return f"LWR gaussian h={self.params.get('bandwidth')}"
            mapped = self.params.get("input_map")
            if mapped:
                return f"LWR n={self.power:g} deg {self.degree} ({mapped})"
            return f"LWR n={self.power:g} deg {self.degree}"
        if c == "nn":
            bad = self.unconverged_seeds()
            if bad:
                return f"NN ({self.params.get('size')}; NOT CONVERGED, {seeds_text(bad)})"
            return f"NN ({self.params.get('size')})"
        if c == "knn":
            return f"k-NN (k={self.params.get('k')})"
        if c == "kernel":
            return f"kernel regression (h={self.params.get('bandwidth')})"
        return {"table": "Q-table", "random": "random", "forward": "always forward"}.get(c, c)

    def fit_converged(self) -> dict[int, bool | None]:
        """Per training seed, whether the fit of its network converged.

        Returns
        -------
        dict
            ``{seed: True | False | None}`` over the seeds with runs or metrics
            (None: the store does not record the fit, e.g. its first chunk of runs is
            missing); empty for a controller that fits no network.
        """
        if self.controller != "nn":
            return {}
        seeds = sorted(set(self.seeds) | set(self.metrics))
        out: dict[int, bool | None] = {}
        for seed in seeds:
            value = self.metrics.get(seed, {}).get(FIT_CONVERGED)
            out[seed] = None if value is None else bool(value)
        return out

    def unconverged_seeds(self) -> list[int]:
        """The training seeds whose network's fit did not converge."""
        return [s for s, ok in self.fit_converged().items() if ok is False]

    @property
    def experiment(self) -> str:
        """``"first_collision"`` or ``"recovery"``."""
        return self.params.get("experiment", "first_collision")

    def steps_by_seed(self) -> list[np.ndarray]:
        """Steps per seed (censored runs count at the cap: a restricted mean)."""
        return [self.seeds[s].steps.astype(np.float64) for s in sorted(self.seeds)]

    def all_steps(self) -> tuple[np.ndarray, np.ndarray]:
        """All runs of all seeds: ``(steps, censored)``."""
        if not self.seeds:
            return np.zeros(0), np.zeros(0, bool)
        s = np.concatenate([r.steps for r in self.seeds.values()])
        c = np.concatenate([r.censored for r in self.seeds.values()])
        return s, c

    def _concat(self, name: str) -> np.ndarray:
        if not self.seeds:
            return np.zeros(0)
        return np.concatenate([getattr(self.seeds[s], name) for s in sorted(self.seeds)])

    def all_metres(self) -> tuple[np.ndarray, np.ndarray]:
        """All runs of all seeds: ``(metres before the first collision, censored)``."""
        return self._concat("metres").astype(np.float64), self._concat("censored").astype(bool)

    def metres_by_seed(self) -> list[np.ndarray]:
        """Metres per seed (censored runs count what they travelled up to the cap)."""
        return [self.seeds[s].metres.astype(np.float64) for s in sorted(self.seeds)]

    def stalled(self, extent_m: float = STALL_EXTENT_M) -> np.ndarray:
        """Per run: reached the cap while its last steps stayed within ``extent_m``."""
        from qlwr.control.evaluate import stalled_runs

        return stalled_runs(self._concat("censored"), self._concat("tail_extent_m"), extent_m)

    def stalled_fraction(self, extent_m: float = STALL_EXTENT_M) -> float:
        """Fraction of runs that stalled (NaN without runs)."""
        st = self.stalled(extent_m)
        return float(st.mean()) if len(st) else float("nan")

    def collisions(self) -> np.ndarray:
        """First-collision positions of all uncensored runs, ``(n, 2)``."""
        if not self.seeds:
            return np.zeros((0, 2))
        xy = np.concatenate([r.collision_xy for r in self.seeds.values()])
        return xy[np.isfinite(xy[:, 0])]


def _key(c: dict[str, Any]) -> str:
    return json.dumps(
        [
            c["controller"],
            c["arena"],
            c["train_arena"],
            c["power"],
            c["degree"],
            c["kernel"],
            c["params"],
        ],
        sort_keys=True,
    )


def load_groups(store: ResultsStore, sweep_id: str) -> list[ConditionGroup]:
    """All conditions of ``sweep_id``, grouped over training seeds, with their runs."""
    return build_groups(store.conditions(sweep_id), store.runs(sweep_id), store.metrics(sweep_id))


def build_groups(
    conds: list[dict[str, Any]],
    runs: np.ndarray,
    metrics: dict[str, dict[str, float | None]],
) -> list[ConditionGroup]:
    """Group conditions over training seeds, from the records of a store or an export.

    Parameters
    ----------
    conds
        The conditions, as :meth:`ResultsStore.conditions` returns them (their order
        is the order of the groups).
    runs
        The runs, as the structured array of :meth:`ResultsStore.runs`.
    metrics
        ``{condition_id: {name: value}}``, as :meth:`ResultsStore.metrics` returns.

    Returns
    -------
    list of ConditionGroup
    """
    groups: dict[str, ConditionGroup] = {}
    by_cid = {}
    for c in conds:
        g = groups.setdefault(
            _key(c),
            ConditionGroup(
                c["controller"],
                c["arena"],
                c["train_arena"],
                c["power"],
                c["degree"],
                c["kernel"],
                c["params"],
            ),
        )
        by_cid[c["condition_id"]] = (g, -1 if c["train_seed"] is None else int(c["train_seed"]))
    if len(runs):
        order = np.lexsort((runs["run_index"], runs["condition_id"]))
        runs = runs[order]
        cids, starts = np.unique(runs["condition_id"], return_index=True)
        bounds = [*starts[1:], len(runs)]
        for cid, lo, hi in zip(cids, starts, bounds, strict=True):
            if cid not in by_cid:
                continue
            g, seed = by_cid[cid]
            r = runs[lo:hi]
            g.seeds[seed] = SeedRuns(
                r["run_index"].astype(np.int64),
                r["steps"].astype(np.int64),
                r["censored"].astype(bool),
                np.column_stack([r["collision_x"], r["collision_y"]]).astype(np.float64),
                r["metres"].astype(np.float64),
                r["tail_extent_m"].astype(np.float64),
                r["stall_onset"].astype(np.int64),
            )
    for cid, m in metrics.items():
        if cid in by_cid:
            g, seed = by_cid[cid]
            g.metrics[seed] = {k: v for k, v in m.items() if v is not None}
    return list(groups.values())


def table_and_lwr(
    groups: list[ConditionGroup], arena: str, train_arena: str, input_map: str | None = None
) -> tuple[ConditionGroup | None, ConditionGroup | None]:
    """The first-collision groups of the greedy table and of LWR n = 2 (1/d^2, degree 0)
    in ``arena`` over tables learned in ``train_arena``; LWR on the IR readings in counts
    unless ``input_map`` names another scale. Either is None when not measured."""
    table = lwr = None
    for g in groups:
        if g.experiment == "recovery" or g.arena != arena or g.train_arena != train_arena:
            continue
        if g.controller == "table":
            table = g
        elif (
            g.controller == "lwr"
            and g.kernel == "inverse_distance"
            and g.degree == 0
            and g.power is not None
            and abs(g.power - 2.0) < 1e-9
            and g.params.get("input_map") == input_map
        ):
            lwr = g
    return table, lwr


def find(groups: list[ConditionGroup], **match: Any) -> list[ConditionGroup]:
    """Groups whose attributes (or params entries) equal every ``match`` item."""
    out = []
    for g in groups:
        ok = True
        for k, v in match.items():
            have = getattr(g, k) if hasattr(g, k) else g.params.get(k)
            if have != v:
                ok = False
                break
        if ok:
            out.append(g)
    return out
