"""The parts of the deep baselines that touch Stable-Baselines3 and PyTorch.

Imported only after :func:`qlwr.baselines.require_deep` has succeeded, so that
:mod:`qlwr.baselines.sb3_run`, :mod:`~qlwr.baselines.dqn` and
:mod:`~qlwr.baselines.ppo` themselves import without the extra.

A checkpoint is one uncompressed zip archive, written atomically, holding everything
a run needs to continue as if it had not stopped:

``model.zip``
    The algorithm's ``save``: networks, optimiser state, step counters,
    exploration rate (DQN), the last observation and the episode statistics.
``replay_buffer.pkl``
    ``save_replay_buffer``: every stored transition (DQN); empty for an on-policy
    algorithm (PPO), whose rollout buffer is refilled from scratch every rollout.
``env.pkl``
    The vectorised training env, pickled: the robot's pose and noise stream, the
    env's generator, the time limit's step count and the episode's running return.
``rng.pkl``
    The states of Python's, NumPy's and PyTorch's global generators and of the
    action space's generator (exploration and replay sampling draw from them).
``meta.json``
    The step, the run's configuration and the timed segments so far.

It is written at the start of a rollout, where SB3's state is complete: the
transitions of the previous rollout are stored and trained on, and nothing of the
next one has happened yet.
"""

from __future__ import annotations

import contextlib
import io
import json
import pickle
import random
import time
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import VecEnv

from qlwr._files import atomic_output

_MEMBERS = ("meta.json", "model.zip", "replay_buffer.pkl", "env.pkl", "rng.pkl")


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` PyTorch threads, then restore the previous number."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def new_model(
    algorithm: type[BaseAlgorithm], venv: VecEnv, hyperparameters: dict[str, Any], seed: int
) -> BaseAlgorithm:
    """A fresh model of ``algorithm`` on CPU over ``venv`` with ``hyperparameters``
    (``net_arch`` goes to the policy)."""
    hp = dict(hyperparameters)
    net_arch = list(hp.pop("net_arch"))
    return algorithm(
        "MlpPolicy",
        venv,
        policy_kwargs={"net_arch": net_arch},
        seed=seed,
        device="cpu",
        verbose=0,
        **hp,
    )


# SB3 draws exploration and replay batches from NumPy's legacy global generator, so
# that generator, not a Generator of our own, is what a checkpoint has to carry.
def _rng_state(model: BaseAlgorithm) -> dict[str, Any]:
    return {
        "random": random.getstate(),
        "numpy": np.random.get_state(),  # noqa: NPY002
        "torch": torch.get_rng_state(),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _set_rng_state(model: BaseAlgorithm, state: dict[str, Any]) -> None:
    random.setstate(state["random"])
    np.random.set_state(state["numpy"])  # noqa: NPY002
    torch.set_rng_state(state["torch"])
    model.action_space.np_random.bit_generator.state = state["action_space"]


def silent_logger() -> Any:
    """An SB3 logger with no outputs and no folder."""
    from stable_baselines3.common.logger import Logger

    return Logger(folder=None, output_formats=[])


def save_checkpoint(path: Path, model: BaseAlgorithm, meta: dict[str, Any]) -> None:
    """Write the checkpoint of ``model`` with ``meta`` to ``path`` atomically."""
    model_bytes = io.BytesIO()
    model.save(model_bytes)
    buffer_bytes = io.BytesIO()
    if isinstance(model, OffPolicyAlgorithm):
        model.save_replay_buffer(buffer_bytes)
    parts = {
        "meta.json": json.dumps(meta, indent=2).encode("utf-8"),
        "model.zip": model_bytes.getvalue(),
        "replay_buffer.pkl": buffer_bytes.getvalue(),
        "env.pkl": pickle.dumps(model.get_env()),
        "rng.pkl": pickle.dumps(_rng_state(model)),
    }
    with atomic_output(path, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_STORED) as z:
        for name in _MEMBERS:
            z.writestr(name, parts[name])


def read_meta(path: Path) -> dict[str, Any]:
    """The ``meta.json`` of a checkpoint.

    Raises
    ------
    ValueError
        If the file is not a readable checkpoint.
    """
    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read("meta.json"))
    except (OSError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: not a readable checkpoint of a deep baseline ({exc})") from exc


def load_checkpoint(
    path: Path, algorithm: type[BaseAlgorithm]
) -> tuple[BaseAlgorithm, dict[str, Any]]:
    """The ``algorithm`` model and meta data of a checkpoint, every random stream restored.

    Raises
    ------
    ValueError
        If the file is not a readable checkpoint.
    """
    try:
        with zipfile.ZipFile(path) as z:
            parts = {name: z.read(name) for name in _MEMBERS}
        meta = json.loads(parts["meta.json"])
        venv: VecEnv = pickle.loads(parts["env.pkl"])
        rng = pickle.loads(parts["rng.pkl"])
    except (
        OSError,
        KeyError,
        zipfile.BadZipFile,
        json.JSONDecodeError,
        pickle.UnpicklingError,
    ) as exc:
        raise ValueError(f"{path}: not a readable checkpoint of a deep baseline ({exc})") from exc
    # Loaded without an env: load with one would reseed it and drop the last
    # observation, so the run would restart its episode; set_env keeps both.
    model = algorithm.load(io.BytesIO(parts["model.zip"]), device="cpu")
    model.set_env(venv, force_reset=False)
    if isinstance(model, OffPolicyAlgorithm):
        model.load_replay_buffer(io.BytesIO(parts["replay_buffer.pkl"]))
    # load reseeds the global generators from the run's seed; put back the
    # streams as they were at the checkpoint.
    _set_rng_state(model, rng)
    return model, meta


def episode_stats(model: BaseAlgorithm, episode_steps: int) -> tuple[int, float]:
    """``(episodes finished, mean return of the last 100)`` (NaN before the first).

    Every sub-env's episode ends after exactly ``episode_steps`` steps and the
    sub-envs step together, so the count follows from the step counter."""
    returns = [float(e["r"]) for e in (model.ep_info_buffer or ())]
    n = model.n_envs
    episodes = model.num_timesteps // n // episode_steps * n
    return int(episodes), float(np.mean(returns)) if returns else float("nan")


def unscaled_high(env: VecEnv) -> np.ndarray:
    """The upper bounds that the training env's observations are divided by: the
    ``high`` of the scaling wrapper inside ``env``."""
    while not hasattr(env, "high"):
        env = env.venv
    return np.asarray(env.high, dtype=np.float32)


class RunCallback(BaseCallback):
    """Checkpoints at rollout starts, snapshots and reports progress after steps.

    Parameters
    ----------
    checkpoint
        Called with the model at the first rollout start at or after every multiple
        of ``checkpoint_every`` steps.
    checkpoint_every
        Steps between checkpoints.
    report
        Called with the model and the wall seconds of this call of ``learn`` every
        ``report_every`` steps and after the last one.
    report_every
        Steps between reports.
    snapshot
        Called with the model and the budget at the first rollout start (or the end
        of training) at or beyond each of ``snapshots``: the model has then learned
        from every rollout it collected, the one that crossed the budget included.
    snapshots
        Env steps, ascending, at which to call ``snapshot``.
    """

    def __init__(
        self,
        checkpoint: Callable[[BaseAlgorithm], None],
        checkpoint_every: int,
        report: Callable[[BaseAlgorithm, float], None],
        report_every: int,
        snapshot: Callable[[BaseAlgorithm, int], None] | None = None,
        snapshots: tuple[int, ...] = (),
    ) -> None:
        super().__init__(verbose=0)
        self._checkpoint = checkpoint
        self._checkpoint_every = checkpoint_every
        self._report = report
        self._report_every = report_every
        self._next_checkpoint = 0
        self._next_report = 0
        self._t0 = 0.0
        self._snapshot = snapshot
        self._snapshots = list(snapshots)

    def _on_training_start(self) -> None:
        step = self.model.num_timesteps
        self._next_checkpoint = (step // self._checkpoint_every + 1) * self._checkpoint_every
        self._next_report = step + self._report_every
        self._t0 = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self._take_snapshots()
        if self.model.num_timesteps >= self._next_checkpoint:
            self._checkpoint(self.model)
            step = self.model.num_timesteps
            self._next_checkpoint = (step // self._checkpoint_every + 1) * self._checkpoint_every

    def _take_snapshots(self) -> None:
        step = self.model.num_timesteps
        while self._snapshots and step >= self._snapshots[0]:
            budget = self._snapshots.pop(0)
            if self._snapshot is not None:
                self._snapshot(self.model, budget)

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next_report:
            self._report(self.model, time.perf_counter() - self._t0)
            self._next_report = self.model.num_timesteps + self._report_every
        return True

    def _on_training_end(self) -> None:
        self._take_snapshots()
        self._report(self.model, time.perf_counter() - self._t0)
