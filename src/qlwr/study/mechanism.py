"""The thesis' mechanism (5.6, Fig. 5-10): does LWR turn away earlier than the table?

The thesis explains LWR's gain by boundary smoothing: near a state boundary the
smoothed Q-values let the robot "know" it approaches a bad state and turn away
before the table would. Two measurements test it:

* **Switch points** (no simulation): along lines through input space (one IR
  reading rising with the others at 0, both front readings rising together, a front
  reading rising with a wall alongside), the reading at which the greedy action
  first stops being *forward*, for the table and for LWR. The table switches at a
  quantisation threshold; LWR earlier if the mechanism works, later if its action
  boundary sits past the threshold (with centroids as sample points it lies near
  the midpoint between neighbouring centroids).
* **Where the robot actually turns**: from runs of each controller, the IR readings
  and the gap to the nearest wall at the steps where it stops driving forward to
  turn, and at the steps just before a collision.

:func:`sample_point_variants` gives the alternatives of item 4 of the question:
sample points at the cells' centres instead of the centroids, other neighbour
counts, and, where the run kept a sample of observations, Lloyd-iterated centroids.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from qlwr.control import LWRController, TableController
from qlwr.control.evaluate import start_poses
from qlwr.sim.robot import Action
from qlwr.sim.simulator import Simulator

SIDE_WALL_READING = 60.0
"""A side reading of 60 counts: a wall about 18 cm alongside (see the IR calibration)."""


@dataclass(frozen=True)
class Line:
    """A line through input space: the readings ``rising`` go from 0 to 255 together,
    the others stay at ``fixed`` (0 unless named), no switch pressed."""

    name: str
    rising: tuple[int, ...]
    fixed: dict[int, float] = field(default_factory=dict)

    def observations(self, n_obs: int, x: np.ndarray) -> np.ndarray:
        obs = np.zeros((len(x), n_obs))
        for i, v in self.fixed.items():
            obs[:, i] = v
        for i in self.rising:
            obs[:, i] = x
        return obs


def default_lines(names: tuple[str, ...]) -> list[Line]:
    """Every sensor alone, both front sensors together, each front sensor beside a wall.

    ``names`` are the IR sensors' names in observation order (front left and right
    first, as in the shipped presets).
    """
    lines = [Line(f"{n} alone", (i,)) for i, n in enumerate(names)]
    if len(names) >= 4:
        lines.append(Line(f"{names[0]} + {names[1]}", (0, 1)))
        lines.append(Line(f"{names[0]}, wall at {names[2]}", (0,), {2: SIDE_WALL_READING}))
        lines.append(Line(f"{names[1]}, wall at {names[3]}", (1,), {3: SIDE_WALL_READING}))
    return lines


def switch_point(actions: np.ndarray, x: np.ndarray) -> float:
    """The first reading at which the greedy action is no longer forward (NaN if the
    action at 0 is not forward, or if it stays forward all along)."""
    if actions[0] != int(Action.FORWARD):
        return float("nan")
    off = np.flatnonzero(actions != int(Action.FORWARD))
    return float(x[off[0]]) if len(off) else float("nan")


def greedy_along(controller: Any, obs: np.ndarray) -> np.ndarray:
    """The greedy action of ``controller`` at each row of ``obs``."""
    return np.array([int(controller(o)) for o in obs], dtype=np.int64)


def switch_points(
    controllers: dict[str, Any], lines: list[Line], n_obs: int, ir_max: float = 255.0
) -> dict[str, dict[str, float]]:
    """``{line name: {controller name: switch point}}`` on integer readings 0..ir_max."""
    x = np.arange(0.0, ir_max + 1.0)
    out: dict[str, dict[str, float]] = {}
    for line in lines:
        obs = line.observations(n_obs, x)
        out[line.name] = {k: switch_point(greedy_along(c, obs), x) for k, c in controllers.items()}
    return out


def sample_point_variants(run: Any) -> dict[str, Any]:
    """LWR n = 2 controllers over different sample points (item 4 of the question)."""
    qz = run.quantizer
    visited = np.isfinite(run.centroids)
    centres = replace(run, centroids=np.where(visited, qz.bin_centres(), np.nan))
    out = {
        "LWR n=2 (centroids)": LWRController.from_run(run, power=2.0),
        "LWR n=2, bin centres": LWRController.from_run(centres, power=2.0),
        "LWR n=2, k=5": LWRController.from_run(run, power=2.0, n_neighbors=5),
        "LWR n=2, k=20": LWRController.from_run(run, power=2.0, n_neighbors=20),
        "LWR n=1": LWRController.from_run(run, power=1.0),
        "LWR n=3": LWRController.from_run(run, power=3.0),
        "LWR n=2 degree 1": LWRController.from_run(run, power=2.0, degree=1),
    }
    if run.samples is not None:
        from qlwr.learn.lloyd import lloyd_iterations

        obs, states = run.samples
        moved = lloyd_iterations(obs, states, run.centroids, qz, n_iter=3).centroids
        out["LWR n=2, Lloyd x3"] = LWRController.from_run(replace(run, centroids=moved), 2.0)
    return out


@dataclass
class TurnMoments:
    """What the IR sensors read, and how close the wall was, when a controller turned."""

    front_reading: np.ndarray
    """At each forward-to-turn step: the larger front reading before the turn."""
    gap_m: np.ndarray
    """At each forward-to-turn step: distance from the body to the nearest wall (m)."""
    pre_collision_reading: np.ndarray
    """The larger front reading at the step before each collision."""
    pre_collision_gap_m: np.ndarray
    """The gap at the step before each collision (m)."""

    def summary(self) -> dict[str, float]:
        """Counts, medians and quartiles."""

        def q(a: np.ndarray, p: float) -> float:
            return float(np.percentile(a, p)) if len(a) else float("nan")

        return {
            "turns": float(len(self.front_reading)),
            "median_front_reading_at_turn": q(self.front_reading, 50),
            "q25_front_reading_at_turn": q(self.front_reading, 25),
            "q75_front_reading_at_turn": q(self.front_reading, 75),
            "median_gap_at_turn_m": q(self.gap_m, 50),
            "q25_gap_at_turn_m": q(self.gap_m, 25),
            "q75_gap_at_turn_m": q(self.gap_m, 75),
            "collisions": float(len(self.pre_collision_reading)),
            "median_front_reading_before_collision": q(self.pre_collision_reading, 50),
            "median_gap_before_collision_m": q(self.pre_collision_gap_m, 50),
        }


def turn_moments(
    world: Any, controller: Any, n_runs: int = 20, n_steps: int = 3_000, seed: int = 0
) -> TurnMoments:
    """Drive ``controller`` through collisions and record every turn away from forward."""
    sim = Simulator(world, seed=seed)
    arena, radius = world.arena, world.robot.radius_m
    n_ir = world.sensors.n_ir
    readings, poses, pre_r, pre_p = [], [], [], []
    for pose in start_poses(world, n_runs, seed=seed):
        sim.reset(tuple(pose))
        obs = sim.observation.copy()
        last = int(Action.FORWARD)
        for _ in range(n_steps):
            a = int(controller(obs))
            front = float(obs[: min(2, n_ir)].max())
            here = sim.pose[:2]
            if last == int(Action.FORWARD) and a in (int(Action.LEFT), int(Action.RIGHT)):
                readings.append(front)
                poses.append(here)
            new, hit = sim.step(a)
            if hit:
                pre_r.append(front)
                pre_p.append(here)
            obs = new.copy()
            last = a

    def gap(points: list) -> np.ndarray:
        if not points:
            return np.zeros(0)
        return arena.clearance(np.array(points)) - radius

    return TurnMoments(np.array(readings), gap(poses), np.array(pre_r), gap(pre_p))


def mechanism_controllers(run: Any) -> dict[str, Any]:
    """The table and the LWR variants whose switch points the report compares."""
    return {"table": TableController.from_run(run), **sample_point_variants(run)}


MECHANISM_FILE = "mechanism.json"


def measure_mechanism(
    run: Any,
    world: Any = None,
    n_runs: int = 100,
    max_steps: int = 20_000,
    turn_runs: int = 20,
    turn_steps: int = 3_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Switch points, turn moments and first-collision results of every sample-point
    variant, as plain data (what ``mechanism.json`` holds)."""
    from qlwr.control.evaluate import first_collision_runs

    world = world or run.config.world()
    controllers = mechanism_controllers(run)
    names = tuple(s.name for s in world.sensors.ir)
    points = switch_points(controllers, default_lines(names), world.n_obs, world.sensors.ir_max)
    poses = start_poses(world, n_runs, seed=seed)
    diameter = 2.0 * world.robot.radius_m
    runs = {}
    for name, ctrl in controllers.items():
        fc = first_collision_runs(world, ctrl, poses, max_steps, seed=seed + 1)
        runs[name] = {
            "mean_steps": float(fc.steps.mean()),
            "mean_metres": float(fc.metres.mean()),
            "stalled_fraction": float(fc.stalled(diameter).mean()),
        }
    turns = {
        name: turn_moments(world, controllers[name], turn_runs, turn_steps, seed).summary()
        for name in ("table", "LWR n=2 (centroids)")
    }
    thresholds = np.atleast_2d(np.asarray(run.quantizer.thresholds, dtype=float)).tolist()
    return {
        "switch_points": points,
        "first_collision": runs,
        "turns": turns,
        "thresholds": thresholds,
        "runs": n_runs,
        "max_steps": max_steps,
    }


def earlier_than_table(result: dict[str, Any], lwr: str = "LWR n=2 (centroids)") -> list:
    """Per line: True if LWR leaves forward at a lower reading than the table, False if
    at the same or a higher one, None where either never leaves forward on the line."""
    out = []
    for row in result["switch_points"].values():
        t, x = row["table"], row[lwr]
        out.append(None if not (np.isfinite(t) and np.isfinite(x)) else bool(x < t))
    return out
