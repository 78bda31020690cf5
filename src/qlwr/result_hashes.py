"""Hashes of results, to show that a change of code left them bit-identical.

``qlwr bench --hashes`` prints, for the ``default`` and ``thesis-literal`` presets in
arena1, the SHA-256 (first 16 hex digits) of what a short fixed run produces:

* ``train``: the Q-table, visit counts and counters after 300,000 Q-learning updates;
* ``first_collision``: the steps and metres of 40 first-collision runs (cap 5,000) of
  the learned table and of an LWR controller over it (n = 2, k = 10);
* ``recovery``: the coverage, collisions and stuck windows of a 50,000-step recovery
  run of each controller;
* ``batch``: the poses and observations of 64 robots after 500 random steps.

A kernel change that keeps the arithmetic keeps every hash; running the command on
two checkouts and comparing the output is the check. The hashes depend on the
machine's floating-point library as well (``log``, ``cos``), so they are compared
between checkouts on one machine, not against numbers from elsewhere.
"""

from __future__ import annotations

import hashlib

import numpy as np

PRESETS = ("default", "thesis-literal")


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def result_hashes(presets: tuple[str, ...] = PRESETS, arena: str = "arena1") -> dict[str, str]:
    """The result hashes (see the module docstring), keyed ``<preset>/<what>``.

    Parameters
    ----------
    presets
        Presets to run.
    arena
        Arena name or path.
    """
    from qlwr.approx import LWRRegressor
    from qlwr.control.controllers import LWRController, TableController
    from qlwr.control.evaluate import first_collision_runs, recovery_run, start_poses
    from qlwr.learn.qlearning import QLearner, QLearningConfig
    from qlwr.learn.quantize import Quantizer
    from qlwr.presets import load_preset
    from qlwr.sim.simulator import BatchSimulator

    out: dict[str, str] = {}
    for name in presets:
        world = load_preset(name).world(arena)
        qz = Quantizer(n_ir=world.sensors.n_ir, n_bump=world.sensors.n_bump)
        learner = QLearner(world, qz, QLearningConfig(), seed=3)
        learner.run(300_000)
        out[f"{name}/train"] = _digest(learner.q, learner.visits, learner.counters)
        states = np.flatnonzero(learner.visits > 0)
        x = np.column_stack([learner.centroids()[states], qz.bump_codes()[states].astype(float)])
        est = LWRRegressor(n_neighbors=min(10, states.size), power=2.0, group_column=qz.n_ir)
        controllers = {
            "table": TableController(learner.q, qz),
            "lwr": LWRController(est.fit(x, learner.q[states]), qz),
        }
        poses = start_poses(world, 40, seed=11)
        for label, ctrl in controllers.items():
            runs = first_collision_runs(world, ctrl, poses, max_steps=5_000)
            out[f"{name}/first_collision/{label}"] = _digest(
                runs.steps, runs.metres, runs.collision_xy, runs.tail_extent_m
            )
            rec = recovery_run(world, ctrl, poses[0], 50_000)
            out[f"{name}/recovery/{label}"] = _digest(
                np.array([rec.steps, rec.collisions]),
                rec.collision_xy,
                rec.coverage,
                rec.window_extent_m,
                rec.final_pose,
            )
        batch = BatchSimulator(world, n_robots=64, seed=5)
        batch.run_random(500)
        out[f"{name}/batch"] = _digest(batch.poses, batch.obs)
    return out
