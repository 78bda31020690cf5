"""Tests of the PPO baseline (qlwr.baselines.ppo) and of what it shares with DQN
(qlwr.baselines.sb3_run): training on the vector env, resuming, snapshots, the
controller under the evaluation, the method and controller registries.

The tests marked ``deep`` need the optional extra ``qlwr[deep]`` and skip without it
(``make test-deep`` installs it and runs them); the others run everywhere.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.baselines.ppo import MODEL_FILE, PPOController, train_ppo
from qlwr.baselines.sb3_run import CHECKPOINT_FILE, RUN_FILE, scale_observation, snapshot_dir
from qlwr.control import first_collision_runs, load_controller, start_poses
from qlwr.control.registry import get_controller_kind
from qlwr.learn.methods import get_method
from qlwr.presets import load_preset

from reference import control as ref_control
from reference.control import visited_observations

DEEP_REASON = "needs the optional extra qlwr[deep] (pip install qlwr[deep], or make test-deep)"

# 4 robots x 64 steps: rollouts of 256 env steps, 4 epochs of 4 minibatches each.
TINY = {"n_envs": 4, "n_steps": 64, "batch_size": 64}
STEPS = 2_048
CHECKPOINT_EVERY = 512


@pytest.fixture(scope="module")
def sb3() -> Any:
    return pytest.importorskip("stable_baselines3", reason=DEEP_REASON)


@pytest.fixture(scope="module")
def tiny_run(sb3: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One uninterrupted tiny run with snapshots, shared: the reference of the resume tests."""
    out = tmp_path_factory.mktemp("ppo") / "run"
    return train_ppo(
        out,
        total_steps=STEPS,
        checkpoint_every=CHECKPOINT_EVERY,
        hyperparameters=TINY,
        snapshots=(1_000, STEPS),
    )


def _weights(run_dir: Path) -> dict[str, np.ndarray]:
    controller = PPOController.from_run(run_dir)
    return {k: v.numpy().copy() for k, v in controller.model.policy.state_dict().items()}


def _same_weights(a: Path, b: Path) -> None:
    want, got = _weights(a), _weights(b)
    assert want.keys() == got.keys()
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


# --------------------------------------------------------------------------- deep
@pytest.mark.deep
def test_tiny_run_writes_model_record_and_snapshots(tiny_run: Path) -> None:
    info = json.loads((tiny_run / RUN_FILE).read_text())
    assert (info["method"], info["env_steps"], info["seed"]) == ("ppo", STEPS, 0)
    assert info["hyperparameters"]["n_envs"] == 4
    assert info["episodes"] == 0 and info["obs_high"] == [255.0] * 4 + [1.0] * 4
    assert (tiny_run / MODEL_FILE).is_file() and (tiny_run / CHECKPOINT_FILE).is_file()
    # The snapshot at 1,000 is taken after learning from the rollout that crossed it.
    early = json.loads((snapshot_dir(tiny_run, 1_000) / RUN_FILE).read_text())
    assert early["env_steps"] == 1_024 and early["snapshot_of"] == str(tiny_run)
    _same_weights(snapshot_dir(tiny_run, STEPS), tiny_run)


@pytest.mark.deep
def test_controller_is_greedy_and_runs_under_the_evaluation(tiny_run: Path) -> None:
    controller = load_controller(f"ppo:{tiny_run}")
    assert isinstance(controller, PPOController) and controller.name == "ppo"
    assert isinstance(load_controller(str(tiny_run)), PPOController)  # the bare folder
    assert isinstance(load_controller(f"ppo:{snapshot_dir(tiny_run, 1_000)}"), PPOController)
    rng = np.random.default_rng(0)
    for _ in range(30):
        obs = np.concatenate([rng.integers(0, 256, 4), rng.integers(0, 2, 4)]).astype(float)
        want, _ = controller.model.predict(
            scale_observation(obs, controller.high), deterministic=True
        )
        probs = controller.probabilities(obs)
        assert controller(obs) == int(want) == int(np.argmax(probs))
        assert probs.shape == (4,) and abs(probs.sum() - 1.0) < 1e-6
    world = load_preset("default").world("arena1")
    res = first_collision_runs(world, controller, start_poses(world, 2, seed=0), max_steps=200)
    assert res.steps.shape == (2,) and (res.steps >= 1).all()


@pytest.mark.deep
def test_kernel_network_equals_its_numpy_twin_and_torch(tiny_run: Path) -> None:
    controller = PPOController.from_run(tiny_run)
    world = load_preset("default").world("arena1")
    for obs in visited_observations(world, controller, controller.high):
        want, logits_ref = ref_control.policy(controller, obs, None)
        logits = controller.scores(obs)
        np.testing.assert_allclose(logits, logits_ref, rtol=1e-12, atol=1e-12)
        assert controller(obs) == want == int(np.argmax(controller.probabilities(obs)))
        # PyTorch's float32 pass (SB3's logits, normalised): the same action.
        torch_logits = controller.torch_scores(obs)
        np.testing.assert_allclose(
            torch_logits - torch_logits.max(), logits - logits.max(), rtol=1e-4, atol=1e-4
        )
        assert int(np.argmax(torch_logits)) == want


class _Stop(Exception):
    pass


@pytest.mark.deep
def test_interrupted_and_extended_runs_are_bit_identical(tiny_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"

    def stop(p: Any) -> None:
        if p.step >= 1_300:  # past the checkpoint at the rollout start at 1,024
            raise _Stop

    with pytest.raises(_Stop):
        train_ppo(
            out,
            total_steps=STEPS,
            checkpoint_every=CHECKPOINT_EVERY,
            hyperparameters=TINY,
            progress=stop,
            report_every=100,
            snapshots=(1_000, STEPS),
        )
    with zipfile.ZipFile(out / CHECKPOINT_FILE) as z:
        assert json.loads(z.read("meta.json"))["step"] == 1_024
    train_ppo(
        out,
        total_steps=STEPS,
        checkpoint_every=CHECKPOINT_EVERY,
        hyperparameters=TINY,
        resume=True,
        snapshots=(1_000, STEPS),
    )
    _same_weights(tiny_run, out)
    _same_weights(snapshot_dir(tiny_run, 1_000), snapshot_dir(out, 1_000))
    # Constant schedules: a run extended to more steps equals one planned for them.
    short = tmp_path / "short"
    train_ppo(short, total_steps=1_024, hyperparameters=TINY)
    train_ppo(short, total_steps=STEPS, hyperparameters=TINY, resume=True)
    _same_weights(tiny_run, short)


@pytest.mark.deep
def test_bad_runs_are_refused(tiny_run: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="already holds a run"):
        train_ppo(tiny_run, total_steps=STEPS, hyperparameters=TINY)
    with pytest.raises(ValueError, match=r"other hyperparameters \(batch_size, n_envs, n_steps\)"):
        train_ppo(tiny_run, total_steps=STEPS, resume=True)
    with pytest.raises(ValueError, match="n_envs: expected an integer >= 1"):
        train_ppo(tmp_path / "x", total_steps=10, hyperparameters={"n_envs": 0})
    with pytest.raises(ValueError, match="snapshots: 20 is beyond total_steps 10"):
        train_ppo(tmp_path / "x", total_steps=10, snapshots=(20,))
    with pytest.raises(ValueError, match="past 1,000"):
        train_ppo(tmp_path / "done", total_steps=1_024, hyperparameters=TINY, snapshots=(1_024,))
        train_ppo(
            tmp_path / "done",
            total_steps=STEPS,
            hyperparameters=TINY,
            resume=True,
            snapshots=(1_000,),
        )


# --------------------------------------------------------------------------- everywhere
def test_ppo_is_registered_like_dqn() -> None:
    method = get_method("ppo")
    assert not method.tabular and method.train_command is not None
    kind = get_controller_kind("ppo")
    assert kind.own_runs == MODEL_FILE != get_controller_kind("dqn").own_runs


def test_ppo_specs_are_checked_before_loading(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="expected ppo:RUN_DIR"):
        load_controller("ppo")
    other = tmp_path / "other"
    other.mkdir()
    (other / RUN_FILE).write_text(json.dumps({"method": "dqn"}))
    (other / MODEL_FILE).write_bytes(b"")
    with pytest.raises((ValueError, ImportError), match=r"not a PPO run|qlwr\[deep\]"):
        load_controller(f"ppo:{other}")
