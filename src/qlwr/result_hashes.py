"""Hashes of results, to show that a change of code left them bit-identical.

``qlwr bench --hashes`` (:func:`result_hashes`, about a minute) prints, for the
``default`` and ``thesis-literal`` presets in arena1 (or ``--arena``), the SHA-256 (first 16 hex
digits) of what a short fixed run produces:

* ``train``: the Q-table, visit counts and counters after 300,000 Q-learning updates;
* ``first_collision``: the steps and metres of 40 first-collision runs (cap 5,000) of
  the learned table and of an LWR controller over it (n = 2, k = 10);
* ``recovery``: the coverage, collisions and stuck windows of a 50,000-step recovery
  run of each controller;
* ``batch``: the poses and observations of 64 robots after 500 random steps.

``qlwr bench --hashes --thorough`` (:func:`thorough_hashes`, several minutes) is the
check of a refactoring; it adds, for the same presets (in arena1):

* ``train``: for every tabular method, the Q-table after 200,000 updates trained in
  one go and resumed from a checkpoint at 100,000 (``resumed`` is ``same`` when the
  two agree), the configuration's ``to_dict`` (canonical JSON) and the checkpoint's
  arrays;
* ``control``: over the Q-learning table, the first-collision runs of 20 start poses
  and a recovery run of the table, LWR, k-NN and kernel controllers, each built from
  a spec string and from a protocol payload (``spec_payload`` is ``same`` when the
  two builds agree), and of a random controller;
* ``committed``: the loaded tables and configurations of the first three committed
  run folders of ``docs/results/thesis-scale/runs/primary-200M``, when the command
  runs from a checkout that holds them.

A kernel change that keeps the arithmetic keeps every hash; running the command on
two checkouts and comparing the output is the check. The hashes depend on the
machine's floating-point library as well (``log``, ``cos``), so they are compared
between checkouts on one machine, not against numbers from elsewhere.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

PRESETS = ("default", "thesis-literal")
THOROUGH_STEPS = 200_000
"""Updates of every run that :func:`thorough_hashes` trains."""
THOROUGH_METHODS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("qlearning", {}),
    ("sarsa-lambda", {}),
    ("online-lwr", {"online": {"mode": "control"}}),
    ("online-lwr", {"online": {"mode": "target"}}),
    ("iterated-vq", {}),
)
"""The tabular methods (and variants) that :func:`thorough_hashes` trains."""
COMMITTED_RUNS = Path(__file__).resolve().parents[2] / "docs/results/thesis-scale/runs/primary-200M"
"""Committed run folders whose loading :func:`thorough_hashes` checks (in a checkout)."""


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _digest_json(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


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


def thorough_hashes(
    presets: tuple[str, ...] = PRESETS, committed: Path | None = COMMITTED_RUNS
) -> dict[str, str]:
    """The thorough hashes (see the module docstring), keyed ``<preset>/<part>/...``
    and ``committed/<run>/...``.

    Parameters
    ----------
    presets
        Presets to run.
    committed
        Folder of committed run folders to load; skipped when None or missing.
    """
    out: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset in presets:
            runs = _train_hashes(preset, Path(tmp), out)
            _controller_hashes(preset, runs["arena1__qlearning__seed0"], out)
    if committed is not None and committed.is_dir():
        _committed_hashes(committed, out)
    return out


def _train_hashes(preset: str, tmp: Path, out: dict[str, str]) -> dict[str, Path]:
    from qlwr.learn.checkpoint import load_npz
    from qlwr.learn.trainer import TrainConfig, Trainer, load_run

    runs = {}
    for method, changes in THOROUGH_METHODS:
        # Built through to_dict/from_dict, the API that a refactoring keeps.
        data = TrainConfig.from_preset(
            preset, steps=THOROUGH_STEPS, seed=0, history_every=50_000, checkpoint_every=100_000
        ).to_dict()
        cfg = TrainConfig.from_dict({**data, "method": method, **changes})
        key = f"{preset}/train/{cfg.run_name}"
        d = tmp / key.replace("/", "_")
        Trainer(cfg, d).run()
        run = load_run(d)
        arrays, _ = load_npz(d / "checkpoint.npz", kind="checkpoint")
        half = tmp / (key.replace("/", "_") + "_resumed")
        Trainer(cfg, half).run(until=THOROUGH_STEPS // 2)
        resumed = Trainer.from_checkpoint(half).run()
        out[f"{key}/q"] = _digest(run.q)
        out[f"{key}/q_last"] = _digest(run.q_last)
        out[f"{key}/config"] = _digest_json(cfg.to_dict())
        out[f"{key}/checkpoint"] = _digest(*(arrays[k] for k in sorted(arrays)))
        out[f"{key}/resumed"] = _same(np.array_equal(resumed.q, run.q))
        runs[cfg.run_name] = d
    return runs


def _controller_hashes(preset: str, d: Path, out: dict[str, str]) -> None:
    from qlwr.control import first_collision_runs, load_controller, recovery_run, start_poses
    from qlwr.experiments.factory import controller_from_payload
    from qlwr.learn.trainer import load_run

    world = load_run(d).config.world()
    poses = start_poses(world.arena, 20, seed=0)
    builds = {
        "table": (f"table:{d}", {"controller": "table"}),
        "lwr": (f"lwr:{d}?power=2", {"controller": "lwr", "power": 2.0, "degree": 0}),
        "knn": (f"knn:{d}?k=5", {"controller": "knn", "k": 5}),
        "kernel": (f"kernel:{d}?bandwidth=10", {"controller": "kernel", "bandwidth": 10.0}),
    }
    for kind, (spec, payload) in builds.items():
        a = load_controller(spec)
        b = controller_from_payload({**payload, "run_dir": str(d)})
        fc = first_collision_runs(world, a, poses, max_steps=5_000)
        rec = recovery_run(world, a, tuple(poses[0]), 20_000)
        key = f"{preset}/control/{kind}"
        out[f"{key}/first_collision"] = _digest(fc.steps, fc.metres)
        out[f"{key}/recovery"] = _digest(rec.coverage, rec.collision_xy, rec.window_extent_m)
        out[f"{key}/spec_payload"] = _same(
            all(np.array_equal(x, y) for x, y in zip(a.kernel_spec(), b.kernel_spec(), strict=True))
        )
    rand = first_collision_runs(world, load_controller("random?seed=3"), poses, max_steps=5_000)
    out[f"{preset}/control/random/first_collision"] = _digest(rand.steps)


def _committed_hashes(folder: Path, out: dict[str, str]) -> None:
    from qlwr.learn.trainer import Trainer, load_run

    for d in sorted(folder.glob("*"))[:3]:
        run = load_run(d)
        t = Trainer.from_checkpoint(d)
        key = f"committed/{d.name}"
        out[f"{key}/q"] = _digest(run.q)
        out[f"{key}/config"] = _digest_json(run.config.to_dict())
        out[f"{key}/checkpoint_config"] = _digest_json(t.config.to_dict())
        out[f"{key}/step"] = str(t.step)


def _same(equal: bool) -> str:
    return "same" if equal else "DIFFERENT"
