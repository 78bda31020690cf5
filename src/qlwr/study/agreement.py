"""Does LWR with a large power n act like the table? (thesis 4.4: "values of n greater
than 3 increasingly reproduced the quantized Q-values of the original table, and thus
the identical action-selection").

The claim is about actions, so it is measured on actions: the robot drives the greedy
table through collisions (a recovery run: it goes on after each one) from a few start
poses, every observation it meets is kept, and for each power n the share of those
observations in which LWR's greedy action equals the table's is the *agreement* at n.
One share per training seed; the report judges the claim with the seed as the unit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from qlwr.control import LWRController, TableController
from qlwr.control.evaluate import start_poses
from qlwr.sim.simulator import Simulator

AGREEMENT_POWERS: tuple[float, ...] = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0, 20.0)
"""Powers n whose agreement with the table is measured by default."""


def visited_observations(
    world: Any, controller: Any, n_runs: int = 4, n_steps: int = 5_000, seed: int = 0
) -> np.ndarray:
    """The observations ``controller`` meets in ``n_runs`` recovery runs of ``n_steps``.

    Returns
    -------
    numpy.ndarray
        ``(n_runs * n_steps, n_obs)`` observations, in the order they were met.
    """
    sim = Simulator(world, seed=seed)
    out = np.empty((n_runs * n_steps, world.n_obs))
    i = 0
    for pose in start_poses(world, n_runs, seed=seed):
        sim.reset(tuple(pose))
        obs = sim.observation.copy()
        for _ in range(n_steps):
            out[i] = obs
            i += 1
            obs, _ = sim.step(int(controller(obs)))
            obs = obs.copy()
    return out


def greedy_actions(controller: Any, obs: np.ndarray) -> np.ndarray:
    """The greedy action of ``controller`` at each row of ``obs``."""
    return np.array([int(controller(o)) for o in obs], dtype=np.int64)


def action_agreement(
    run: Any,
    powers: Sequence[float] = AGREEMENT_POWERS,
    n_runs: int = 4,
    n_steps: int = 5_000,
    n_neighbors: int = 10,
    seed: int = 0,
) -> dict[str, Any]:
    """The share of visited states in which LWR (degree 0, 1/d**n) acts as the table.

    Parameters
    ----------
    run
        A trained run (``TrainResult`` or run folder loaded by ``load_run``).
    powers
        The powers n.
    n_runs, n_steps
        The table's recovery runs whose observations are the states.
    n_neighbors
        LWR's neighbours.
    seed
        Seed of the start poses and of the runs.

    Returns
    -------
    dict
        ``{"powers": [...], "agreement": [...], "states": n}`` (plain data).
    """
    world = run.config.world()
    table = TableController.from_run(run)
    obs = visited_observations(world, table, n_runs, n_steps, seed)
    reference = greedy_actions(table, obs)
    shares = []
    for n in powers:
        lwr = LWRController.from_run(run, power=float(n), n_neighbors=n_neighbors)
        shares.append(float(np.mean(greedy_actions(lwr, obs) == reference)))
    return {"powers": [float(n) for n in powers], "agreement": shares, "states": len(obs)}
