"""Tests of the DQN baseline (qlwr.baselines.dqn): training wiring, resuming, the
controller under the evaluation, and the message when the extra is missing.

The tests marked ``deep`` need the optional extra ``qlwr[deep]`` and skip without it
(``make test-deep`` installs it and runs them); the others run everywhere.
"""

from __future__ import annotations

import json
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.baselines import MissingExtraError, require_deep
from qlwr.baselines.dqn import (
    CHECKPOINT_FILE,
    EPISODE_STEPS,
    MODEL_FILE,
    RUN_FILE,
    DQNController,
    scale_observation,
    train_dqn,
)
from qlwr.control import first_collision_runs, load_controller, recovery_run, start_poses
from qlwr.presets import load_preset

from reference import control as ref_control
from reference.control import visited_observations

DEEP_REASON = "needs the optional extra qlwr[deep] (pip install qlwr[deep], or make test-deep)"

# A tiny run that still trains: updates start after 500 random steps, not 5,000.
TINY = {"learning_starts": 500}
STEPS = 3_000
CHECKPOINT_EVERY = 1_000


@pytest.fixture(scope="module")
def sb3() -> Any:
    return pytest.importorskip("stable_baselines3", reason=DEEP_REASON)


@pytest.fixture(scope="module")
def tiny_run(sb3: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One uninterrupted tiny run, shared: the reference of the resume tests."""
    out = tmp_path_factory.mktemp("dqn") / "run"
    logs = out.parent / "sb3-logs"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SB3_LOGDIR", str(logs))  # where SB3's default logger would write
        run = train_dqn(
            out, total_steps=STEPS, checkpoint_every=CHECKPOINT_EVERY, hyperparameters=TINY
        )
    assert not logs.exists()  # no empty log folder left behind
    return run


@pytest.fixture(scope="module")
def world() -> Any:
    return load_preset("default").world("arena1")


def _weights(run_dir: Path) -> dict[str, np.ndarray]:
    controller = DQNController.from_run(run_dir)
    return {k: v.numpy().copy() for k, v in controller.model.policy.state_dict().items()}


# --------------------------------------------------------------------------- deep
@pytest.mark.deep
def test_tiny_run_writes_model_and_record(tiny_run: Path) -> None:
    info = json.loads((tiny_run / RUN_FILE).read_text())
    assert info["method"] == "dqn"
    assert (info["preset"], info["arena"], info["seed"]) == ("default", "arena1", 0)
    assert info["env_steps"] == STEPS
    assert info["episode_steps"] == EPISODE_STEPS
    assert info["wall_seconds"] > 0
    assert {"stable_baselines3", "torch", "gymnasium", "qlwr"} <= set(info["software"])
    assert info["hyperparameters"]["learning_starts"] == 500
    assert info["obs_high"] == [255.0] * 4 + [1.0] * 4
    assert (tiny_run / MODEL_FILE).is_file() and (tiny_run / CHECKPOINT_FILE).is_file()


@pytest.mark.deep
def test_controller_runs_under_the_evaluation(tiny_run: Path, world: Any) -> None:
    controller = load_controller(f"dqn:{tiny_run}")
    assert isinstance(controller, DQNController) and controller.name == "dqn"
    assert isinstance(load_controller(str(tiny_run)), DQNController)  # the bare folder
    poses = start_poses(world, 3, seed=0)
    seen: list[Any] = []
    qs: list[np.ndarray] = []

    def recording(obs: np.ndarray) -> int:
        qs.append(controller.q_values(obs))
        seen.append(controller(obs))
        return seen[-1]

    res = first_collision_runs(world, recording, poses, max_steps=300)
    assert res.steps.shape == (3,) and (res.steps >= 1).all() and (res.steps <= 300).all()
    assert seen and all(type(a) is int and 0 <= a <= 3 for a in seen)
    assert all(q.shape == (4,) and q.dtype == np.float64 for q in qs)
    # Greedy: the action of the largest Q-value, as SB3's deterministic predict.
    assert all(int(np.argmax(q)) == a for q, a in zip(qs, seen, strict=True))
    # The controller itself (not wrapped) gives the same runs, and runs a recovery run.
    again = first_collision_runs(world, controller, poses, max_steps=300)
    np.testing.assert_array_equal(again.steps, res.steps)
    rec = recovery_run(world, controller, poses[0], n_steps=200)
    assert rec.steps == 200


@pytest.mark.deep
def test_controller_matches_sb3_predict(tiny_run: Path) -> None:
    controller = DQNController.from_run(tiny_run)
    rng = np.random.default_rng(0)
    for _ in range(50):
        obs = np.concatenate([rng.integers(0, 256, 4), rng.integers(0, 2, 4)]).astype(float)
        want, _ = controller.model.predict(
            scale_observation(obs, controller.high), deterministic=True
        )
        assert controller(obs) == int(want)
    with pytest.raises(ValueError, match="expected shape"):
        controller(np.zeros(5))


@pytest.mark.deep
def test_kernel_network_equals_its_numpy_twin_and_torch(tiny_run: Path, world: Any) -> None:
    controller = DQNController.from_run(tiny_run)
    observations = visited_observations(world, controller, controller.high)
    for obs in observations:
        want, q_ref = ref_control.policy(controller, obs, None)
        q = controller.q_values(obs)
        np.testing.assert_array_equal(q, controller.scores(obs))
        np.testing.assert_allclose(q, q_ref, rtol=1e-12, atol=1e-12)
        assert controller(obs) == want
        # PyTorch's float32 pass: the same scores to float32 rounding, the same action.
        np.testing.assert_allclose(controller.torch_scores(obs), q, rtol=1e-4, atol=1e-4)
        assert int(np.argmax(controller.torch_scores(obs))) == want


@pytest.mark.deep
def test_only_linear_stacks_with_one_activation_become_kernel_networks(sb3: Any) -> None:
    from torch import nn

    from qlwr.baselines.sb3_run import network_of

    high = np.array([255.0] * 4 + [1.0] * 4)
    net = network_of([nn.Linear(8, 5), nn.Tanh(), nn.Linear(5, 4)], high)
    assert net.sizes.tolist() == [8, 5, 4] and net.weights.shape == (8 * 5 + 5 + 5 * 4 + 4,)
    for bad in (
        [nn.Linear(8, 5), nn.Sigmoid(), nn.Linear(5, 4)],
        [nn.Linear(8, 5), nn.ReLU(), nn.Linear(5, 5), nn.Tanh(), nn.Linear(5, 4)],
        [nn.Linear(8, 5), nn.ReLU()],
    ):
        with pytest.raises(ValueError, match="expected Linear layers with ReLU or Tanh"):
            network_of(bad, high)


@pytest.mark.deep
def test_resume_extends_a_finished_run(sb3: Any, tmp_path: Path) -> None:
    out = tmp_path / "run"
    train_dqn(out, total_steps=2_000, checkpoint_every=CHECKPOINT_EVERY, hyperparameters=TINY)
    assert DQNController.from_run(out).model.num_timesteps == 2_000
    train_dqn(
        out,
        total_steps=STEPS,
        checkpoint_every=CHECKPOINT_EVERY,
        hyperparameters=TINY,
        resume=True,
    )
    assert DQNController.from_run(out).model.num_timesteps == STEPS
    info = json.loads((out / RUN_FILE).read_text())
    assert info["env_steps"] == STEPS
    assert [(s["from_step"], s["to_step"]) for s in info["segments"]] == [
        (0, 2_000),
        (2_000, STEPS),
    ]


class _Stop(Exception):
    pass


@pytest.mark.deep
def test_interrupted_run_resumes_bit_identically(tiny_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"

    def stop(p: Any) -> None:
        if p.step >= 2_400:  # past the checkpoint at 2,000: those steps are redone
            raise _Stop

    with pytest.raises(_Stop):
        train_dqn(
            out,
            total_steps=STEPS,
            checkpoint_every=CHECKPOINT_EVERY,
            hyperparameters=TINY,
            progress=stop,
            report_every=100,
        )
    assert not (out / MODEL_FILE).exists()
    with zipfile.ZipFile(out / CHECKPOINT_FILE) as z:
        assert json.loads(z.read("meta.json"))["step"] == 2_000
    train_dqn(
        out, total_steps=STEPS, checkpoint_every=CHECKPOINT_EVERY, hyperparameters=TINY, resume=True
    )
    # The steps after the checkpoint are not counted twice.
    segments = json.loads((out / RUN_FILE).read_text())["segments"]
    assert [(s["from_step"], s["to_step"]) for s in segments] == [(0, 2_000), (2_000, STEPS)]
    want, got = _weights(tiny_run), _weights(out)
    assert want.keys() == got.keys()
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


@pytest.mark.deep
def test_bad_runs_are_refused(tiny_run: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="already holds a run"):
        train_dqn(tiny_run, total_steps=STEPS, hyperparameters=TINY)
    with pytest.raises(ValueError, match="another seed"):
        train_dqn(tiny_run, total_steps=STEPS, seed=1, hyperparameters=TINY, resume=True)
    with pytest.raises(ValueError, match=r"other hyperparameters \(learning_starts\)"):
        train_dqn(tiny_run, total_steps=STEPS, resume=True)
    with pytest.raises(ValueError, match="unknown name"):
        train_dqn(tmp_path / "x", total_steps=10, hyperparameters={"gama": 0.9})
    with pytest.raises(ValueError, match="total_steps"):
        train_dqn(tmp_path / "x", total_steps=0)
    with pytest.raises(FileNotFoundError, match=r"no run\.json"):
        load_controller(f"dqn:{tmp_path}")


# --------------------------------------------------------------------------- everywhere
def _fake_run(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / RUN_FILE).write_text(json.dumps({"method": "dqn", "obs_high": [1.0] * 8}))
    (folder / MODEL_FILE).write_bytes(b"")
    return folder


def test_missing_extra_is_one_line_naming_it(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # None in sys.modules makes the import fail as if the package were not installed
    # (torch is left alone: other libraries look it up in sys.modules).
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(MissingExtraError) as info:
        require_deep()
    message = str(info.value)
    assert "pip install qlwr[deep]" in message and "\n" not in message
    # Reported as one line by every handler of bad requests (CLI, viewer, loaders).
    assert isinstance(info.value, ValueError) and isinstance(info.value, ImportError)
    run = _fake_run(tmp_path / "run")
    for call in (
        lambda: load_controller(f"dqn:{run}"),
        lambda: DQNController.from_run(run),
        lambda: train_dqn(tmp_path / "new", total_steps=10),
    ):
        with pytest.raises(MissingExtraError, match=r"pip install qlwr\[deep\]"):
            call()
    from qlwr.viewer.controllers import make_controller

    with pytest.raises(ValueError, match=r"pip install qlwr\[deep\]"):
        make_controller(f"dqn:{run}")


def test_dqn_specs_are_checked_before_loading(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="expected dqn:RUN_DIR"):
        load_controller("dqn")
    with pytest.raises(ValueError, match="unknown option"):
        load_controller(f"dqn:{_fake_run(tmp_path / 'run')}?power=2")
    other = tmp_path / "other"
    other.mkdir()
    (other / RUN_FILE).write_text(json.dumps({"method": "qlearning"}))
    (other / MODEL_FILE).write_bytes(b"")
    with pytest.raises(ValueError, match="not a DQN run"):
        load_controller(f"dqn:{other}")


@pytest.mark.deep
def test_training_env_scales_and_truncates(sb3: Any) -> None:
    from qlwr.baselines.sb3_vec_env import training_env

    env = training_env(2, episode_steps=5)
    assert env.observation_space.low.min() == 0.0 and env.observation_space.high.max() == 1.0
    env.seed(0)
    obs = env.reset()
    raw = env.venv.venv.venv.robots.obs
    np.testing.assert_array_equal(obs, scale_observation(raw, np.float32([255] * 4 + [1] * 4)))
    dones = []
    for _ in range(5):
        obs, _, done, infos = env.step(np.zeros(2, dtype=np.int64))
        dones.append(bool(done[0]))
    assert dones == [False] * 4 + [True]
    assert (0.0 <= infos[0]["terminal_observation"]).all()
    assert (infos[0]["terminal_observation"] <= 1.0).all() and "episode" in infos[0]
    assert (0.0 <= obs).all() and (obs <= 1.0).all()


@pytest.mark.deep
def test_vector_env_run_equals_the_single_env_run(tiny_run: Path, tmp_path: Path) -> None:
    """One robot on the vector env trains exactly the network that the single env
    qlwr/TJPro-v0 under a TimeLimit in SB3's DummyVecEnv trains (the baseline's
    first setup, whose results docs/baselines.md gives)."""
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from qlwr.baselines import _sb3
    from qlwr.baselines.dqn import HYPERPARAMETERS

    high = np.float32([255] * 4 + [1] * 4)

    def single() -> gym.Env:
        env = gym.make("qlwr/TJPro-v0", arena="arena1", preset="default")
        env = gym.wrappers.TransformObservation(
            env,
            lambda o: scale_observation(o, high),
            gym.spaces.Box(0.0, 1.0, shape=(8,), dtype=np.float32),
        )
        return Monitor(gym.wrappers.TimeLimit(env, max_episode_steps=EPISODE_STEPS))

    hp = {**HYPERPARAMETERS, **TINY}
    hp.pop("n_envs")
    model = _sb3.new_model(DQN, DummyVecEnv([single]), hp, seed=0)
    model.set_logger(_sb3.silent_logger())
    with _sb3.torch_threads(1):
        model.learn(STEPS)
    want = _weights(tiny_run)
    got = {k: v.numpy() for k, v in model.policy.state_dict().items()}
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
