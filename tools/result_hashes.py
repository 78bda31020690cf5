"""Result hashes that a refactoring must leave unchanged.

For both presets and every tabular method: the SHA-256 of the Q-tables after 200,000
updates (trained in one go, and resumed from a checkpoint at 100,000), of the
configuration's ``to_dict`` output (canonical JSON) and of the checkpoint's arrays;
then, over the default preset's Q-learning table, the first-collision step counts of
20 start poses and a recovery run for the table and LWR controllers, each built both
from a spec string and from a protocol payload; and the loaded tables and configs of
a committed run folder. Run it with ``PYTHONPATH=src python tools/result_hashes.py``
before and after a change and compare the output line by line. It is the thorough
check of a refactoring; ``qlwr bench --hashes`` (:mod:`qlwr.result_hashes`, whose
digest it uses) is the quick one of a kernel change.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from qlwr.result_hashes import _digest as sha

STEPS = 200_000
METHODS = (
    ("qlearning", {}),
    ("sarsa-lambda", {}),
    ("online-lwr", {"online": {"mode": "control"}}),
    ("online-lwr", {"online": {"mode": "target"}}),
    ("iterated-vq", {}),
)
COMMITTED_RUNS = Path(__file__).resolve().parents[1] / "docs/results/thesis-scale/runs/primary-200M"


def sha_json(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:16]


def train_hashes(out: Path) -> dict[str, Path]:
    from qlwr.learn.checkpoint import load_npz
    from qlwr.learn.trainer import TrainConfig, Trainer, load_run

    runs = {}
    for preset in ("default", "thesis-literal"):
        for method, changes in METHODS:
            # Built through to_dict/from_dict, the API that a refactoring keeps.
            data = TrainConfig.from_preset(
                preset, steps=STEPS, seed=0, history_every=50_000, checkpoint_every=100_000
            ).to_dict()
            cfg = TrainConfig.from_dict({**data, "method": method, **changes})
            label = f"{preset}/{cfg.run_name}"
            d = out / label.replace("/", "_")
            Trainer(cfg, d).run()
            run = load_run(d)
            arrays, _ = load_npz(d / "checkpoint.npz", kind="checkpoint")
            ck = sha(*(arrays[k] for k in sorted(arrays)))
            half = out / (label.replace("/", "_") + "_resumed")
            Trainer(cfg, half).run(until=STEPS // 2)
            resumed = Trainer.from_checkpoint(half).run()
            same = "same" if np.array_equal(resumed.q, run.q) else "DIFFERENT"
            print(
                f"train {label}: q {sha(run.q)} q_last {sha(run.q_last)} "
                f"config {sha_json(cfg.to_dict())} checkpoint {ck} resumed {same}"
            )
            runs[label] = d
    return runs


def controller_hashes(runs: dict[str, Path]) -> None:
    from qlwr.control import first_collision_runs, load_controller, recovery_run, start_poses
    from qlwr.experiments.factory import controller_from_payload
    from qlwr.learn.trainer import load_run

    for preset in ("default", "thesis-literal"):
        d = runs[f"{preset}/arena1__qlearning__seed0"]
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
            spec_same = all(
                np.array_equal(x, y) for x, y in zip(a.kernel_spec(), b.kernel_spec(), strict=True)
            )
            fc = first_collision_runs(world, a, poses, max_steps=5_000)
            rec = recovery_run(world, a, tuple(poses[0]), 20_000)
            print(
                f"control {preset}/{kind}: first-collision {sha(fc.steps, fc.metres)} "
                f"recovery {sha(rec.coverage, rec.collision_xy, rec.window_extent_m)} "
                f"spec==payload {spec_same}"
            )
        fwd = first_collision_runs(world, load_controller("random?seed=3"), poses, max_steps=5_000)
        print(f"control {preset}/random: first-collision {sha(fwd.steps)}")


def committed_hashes() -> None:
    from qlwr.learn.trainer import Trainer, load_run

    for d in sorted(COMMITTED_RUNS.glob("*"))[:3]:
        run = load_run(d)
        t = Trainer.from_checkpoint(d)
        print(
            f"committed {d.name}: q {sha(run.q)} config {sha_json(run.config.to_dict())} "
            f"checkpoint-config {sha_json(t.config.to_dict())} step {t.step}"
        )


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        runs = train_hashes(Path(tmp))
        controller_hashes(runs)
    committed_hashes()
    return 0


if __name__ == "__main__":
    sys.exit(main())
