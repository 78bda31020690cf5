"""A deep RL baseline: Stable-Baselines3 DQN on the raw 8-number observation.

:func:`train_dqn` trains ``DQN("MlpPolicy", ...)`` on ``qlwr/TJPro-v0`` with a
preset's robot, sensors and rewards, on the CPU, with the fixed hyperparameters of
:data:`HYPERPARAMETERS`; :class:`DQNController` runs the trained network greedily as
a controller, so it goes through :func:`qlwr.control.evaluate.first_collision_runs`
and :func:`~qlwr.control.evaluate.recovery_run` like every other condition
(``load_controller("dqn:RUN_DIR")`` builds one). Both need the optional extra
``qlwr[deep]``; without it they raise :class:`~qlwr.baselines.MissingExtraError`.
From a shell: ``qlwr train --method dqn --out runs/dqn --steps 200000``.

What the network sees: the env's observation divided by its upper bounds
(:class:`ScaledObservation`; IR counts up to 255, switches 0 or 1), so every input
lies in ``[0, 1]``: unscaled, the IR inputs would be up to 255 times the switches',
and one learning rate could not suit the first layer's weights of both.

Episodes: the robot lives one long life (a collision is not terminal), so training
cuts it into episodes of :data:`EPISODE_STEPS` steps with
``gymnasium.wrappers.TimeLimit``, each starting from a random free pose. The cut is a
truncation, not a terminal state: SB3's replay buffer bootstraps through it, so the
learning target is that of the endless life; the restarts spread the replay buffer
over the whole arena instead of one trajectory, and give the episode statistics.
2,000 steps is the evaluation's stuck window (200 s of robot time, up to 20 m of
travel with the default preset): long enough to cross the arena many times.

Run folder:

``model.zip``
    The trained model (``DQN.save``), what :class:`DQNController` loads.
``run.json``
    ``method: "dqn"``, the preset, arena, seed, env steps, wall seconds, the
    hyperparameters, the observation bounds and the software versions.
``checkpoint.zip``
    Everything to continue the run (see :mod:`qlwr.baselines._sb3`): written every
    ``checkpoint_every`` steps and at the end, so a killed run resumes
    (``resume=True``) and a finished one can be extended to more steps.
``.qlwr.lock``
    Held while a process trains in the folder.

Resuming: the checkpoint holds the network, target network, optimiser, replay
buffer, step counters, the env (robot pose, noise stream, episode step) and every
random generator. A run killed and resumed with the same ``total_steps`` ends
bit-identical to an uninterrupted one (tested), on the same machine and software:
the steps after the last checkpoint are simply done again. Not identical: a run
*extended* to a larger ``total_steps``, because SB3's exploration schedule is a
fraction of the total (``exploration_fraction``), so the rate at a given step
depends on the planned total; and results across PyTorch versions or CPUs, whose
floating-point kernels may differ.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from qlwr._provenance import now_utc
from qlwr.baselines import require_deep
from qlwr.baselines.dqn_kind import MODEL_FILE
from qlwr.control.base import Controller

METHOD = "dqn"
"""The ``method`` recorded in ``run.json``."""

RUN_FILE = "run.json"
CHECKPOINT_FILE = "checkpoint.zip"
RUN_FORMAT = "qlwr-dqn-run"
RUN_VERSION = 1

EPISODE_STEPS = 2_000
"""Steps per training episode (the ``TimeLimit``; see the module docstring)."""

DEFAULT_STEPS = 200_000
"""Env steps of a run unless told: the budget measured in ``docs/baselines.md``."""

CHECKPOINT_EVERY = 25_000
"""Env steps between checkpoints."""

TORCH_THREADS = 1
"""PyTorch threads while training. The network and batches are so small that a
second thread only adds synchronisation: on this project's 2-core machine, under
load, a gradient step took 54 ms with 2 threads and 5.7 ms with one."""

REPORT_EVERY = 1_000
"""Env steps between calls of the ``progress`` callback."""

HYPERPARAMETERS: dict[str, Any] = {
    # Two hidden layers of 64: ample for 8 inputs and 4 actions, and cheap enough on
    # the CPU that the Python side of SB3, not the network, bounds the speed.
    "net_arch": [64, 64],
    "learning_rate": 5e-4,
    # Half of the default budget: the buffer holds the last 50 episodes.
    "buffer_size": 100_000,
    # Random steps before the first update: 2.5 episodes from random start poses.
    "learning_starts": 5_000,
    "batch_size": 64,
    "tau": 1.0,
    # A horizon of about 100 steps (1 m at the default preset's 1 cm steps): the
    # IR sensors see a wall well before it is reached, and the value of turning
    # early has to reach back that far.
    "gamma": 0.99,
    "train_freq": 4,
    "gradient_steps": 1,
    "target_update_interval": 1_000,
    # Epsilon falls from 1 to 0.05 over the first 20% of the run, then stays.
    "exploration_fraction": 0.2,
    "exploration_initial_eps": 1.0,
    "exploration_final_eps": 0.05,
    "max_grad_norm": 10.0,
}
"""The fixed hyperparameters of :func:`train_dqn` (SB3 ``DQN`` arguments, and
``net_arch`` of the Q-network); documented with their reasons in ``docs/baselines.md``."""


# --------------------------------------------------------------------------- env
def scale_observation(obs: Any, high: np.ndarray) -> np.ndarray:
    """``obs / high`` as float32: the network's input for an env observation.

    Parameters
    ----------
    obs
        The env's observation (IR counts, then switches), any float dtype.
    high
        The observation space's upper bounds (float32).

    Returns
    -------
    ndarray of float32
        Every entry in ``[0, 1]`` for an observation inside the space.
    """
    return np.asarray(obs, dtype=np.float32) / high


class ScaledObservation(gym.ObservationWrapper):
    """Divide a ``Box`` observation by its upper bounds, so it lies in ``[0, 1]``.

    Parameters
    ----------
    env
        An env with a ``Box`` observation space of finite, positive upper bounds.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or not np.all(
            np.isfinite(space.high) & (space.high > 0)
        ):
            raise ValueError(
                f"observation space: expected a Box with finite positive bounds, got {space}"
            )
        self.high = np.asarray(space.high, dtype=np.float32)
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=space.shape, dtype=np.float32)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The observation divided by the space's upper bounds."""
        return scale_observation(observation, self.high)


def make_env(
    preset: Any = "default",
    arena: str | os.PathLike[str] = "arena1",
    episode_steps: int = EPISODE_STEPS,
) -> gym.Env:
    """The training env: ``qlwr/TJPro-v0``, scaled observations, a time limit.

    Parameters
    ----------
    preset
        Preset name, file or :class:`~qlwr.presets.Preset` (robot, sensors, rewards).
    arena
        Shipped arena name or arena file.
    episode_steps
        Steps per episode (``gymnasium.wrappers.TimeLimit``).

    Returns
    -------
    gymnasium.Env
        Observations in ``[0, 1]`` (:class:`ScaledObservation`), 4 actions.
    """
    env = gym.make("qlwr/TJPro-v0", arena=os.fspath(arena), preset=preset)
    return gym.wrappers.TimeLimit(ScaledObservation(env), max_episode_steps=episode_steps)


# --------------------------------------------------------------------------- training
@dataclass(frozen=True)
class DQNProgress:
    """Progress of :func:`train_dqn`, passed to its ``progress`` callback."""

    step: int
    """Env steps done (the model's ``num_timesteps``)."""
    target: int
    """Env steps the run trains to."""
    steps_per_s: float
    """Env steps per wall second since this call started (training included)."""
    elapsed_s: float
    """Wall seconds since this call started."""
    eta_s: float
    """Estimated wall seconds left (``inf`` before the rate is known)."""
    episodes: int
    """Training episodes finished."""
    mean_return: float
    """Mean return of the last 100 finished episodes (NaN before the first)."""
    exploration_rate: float
    """The current epsilon."""


def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}: expected an integer >= {low:,}, got {value!r}")
    return int(value)


def _hyperparameters(overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    hp = dict(HYPERPARAMETERS)
    unknown = sorted(set(overrides or {}) - set(hp))
    if unknown:
        raise ValueError(
            f"hyperparameters: unknown name(s) {unknown}; known: {', '.join(sorted(hp))}"
        )
    hp.update(overrides or {})
    hp["net_arch"] = [int(n) for n in hp["net_arch"]]
    return hp


def _versions() -> dict[str, Any]:
    import stable_baselines3
    import torch

    from qlwr._provenance import software_versions

    info = software_versions()
    info.update(
        stable_baselines3=stable_baselines3.__version__,
        torch=torch.__version__,
        gymnasium=gym.__version__,
    )
    return info


def _now() -> str:
    return now_utc()


def train_dqn(
    out_dir: os.PathLike[str] | str,
    preset: Any = "default",
    arena: str | os.PathLike[str] = "arena1",
    total_steps: int = DEFAULT_STEPS,
    seed: int = 0,
    resume: bool = False,
    progress: Callable[[DQNProgress], None] | None = None,
    *,
    checkpoint_every: int = CHECKPOINT_EVERY,
    report_every: int = REPORT_EVERY,
    hyperparameters: Mapping[str, Any] | None = None,
) -> Path:
    """Train the DQN baseline into ``out_dir`` (resumable; see the module docstring).

    Parameters
    ----------
    out_dir
        The run folder (created if missing).
    preset
        Preset name, file or :class:`~qlwr.presets.Preset`: the robot, sensors and
        rewards of the env.
    arena
        Shipped arena name or arena file.
    total_steps
        Env steps to train for. SB3 collects ``train_freq`` (4) steps at a time, so
        the run may end up to 3 steps beyond a total that is not a multiple of 4.
    seed
        Seed of the network's initialisation, the env and exploration.
    resume
        Continue from ``out_dir/checkpoint.zip`` if there is one (a fresh run if
        not); a finished run with a larger ``total_steps`` is extended.
    progress
        Called with a :class:`DQNProgress` every ``report_every`` steps and at the end.
    checkpoint_every
        Env steps between checkpoints.
    report_every
        Env steps between calls of ``progress``.
    hyperparameters
        Overrides of :data:`HYPERPARAMETERS` by name (recorded in ``run.json``); the
        baseline's numbers are the defaults.

    Returns
    -------
    Path
        The run folder, holding ``model.zip`` and ``run.json``.

    Raises
    ------
    MissingExtraError
        Without the extra ``qlwr[deep]``.
    ValueError
        A count below its lowest value, an unknown hyperparameter, a folder that
        already holds a run while ``resume`` is false, or a resume with other
        parameters than the checkpoint's (the message names the first).
    qlwr._workers.FolderLockedError
        If another process trains in the folder.
    """
    require_deep()
    from qlwr._files import atomic_write_text
    from qlwr._workers import FolderLock
    from qlwr.baselines import _sb3
    from qlwr.presets import load_preset

    target = _check_int("total_steps", total_steps, 1)
    seed = _check_int("seed", seed, 0)
    checkpoint_every = _check_int("checkpoint_every", checkpoint_every, 1)
    report_every = _check_int("report_every", report_every, 1)
    hp = _hyperparameters(hyperparameters)
    p = load_preset(preset)
    arena_name = os.fspath(arena)
    config = {
        "preset": p.to_dict(),
        "arena": arena_name,
        "seed": seed,
        "episode_steps": EPISODE_STEPS,
        "hyperparameters": hp,
    }
    out = Path(out_dir)
    lock = FolderLock(out, "qlwr dqn")
    try:
        ckpt = out / CHECKPOINT_FILE
        if not resume and (ckpt.exists() or (out / RUN_FILE).exists()):
            raise ValueError(
                f"{out}: already holds a run; pass resume=True or choose another folder"
            )
        if resume and ckpt.exists():
            _check_same(ckpt, _sb3.read_meta(ckpt)["config"], config)
            model, meta = _sb3.load_checkpoint(ckpt)
        else:
            model = _sb3.new_model(lambda: make_env(p, arena_name), hp, seed)
            meta = {"config": config, "segments": []}
        segments: list[dict[str, Any]] = meta["segments"]
        started, start_step, t0 = _now(), int(model.num_timesteps), time.perf_counter()

        def segment(step: int) -> dict[str, Any]:
            seconds = time.perf_counter() - t0
            return {
                "started": started,
                "from_step": start_step,
                "to_step": step,
                "seconds": round(seconds, 3),
                "steps_per_s": round((step - start_step) / max(seconds, 1e-9), 1),
                "host": platform.node(),
            }

        def checkpoint(m: Any) -> None:
            step = int(m.num_timesteps)
            _sb3.save_checkpoint(
                ckpt, m, {**meta, "step": step, "segments": [*segments, segment(step)]}
            )

        def report(m: Any, elapsed: float) -> None:
            if progress is None:
                return
            step = int(m.num_timesteps)
            rate = (step - start_step) / elapsed if elapsed > 0 else 0.0
            episodes, mean_return = _sb3.episode_stats(m)
            progress(
                DQNProgress(
                    step=step,
                    target=target,
                    steps_per_s=rate,
                    elapsed_s=elapsed,
                    eta_s=max(target - step, 0) / rate if rate > 0 else math.inf,
                    episodes=episodes,
                    mean_return=mean_return,
                    exploration_rate=float(m.exploration_rate),
                )
            )

        if model.num_timesteps < target:
            callback = _sb3.RunCallback(checkpoint, checkpoint_every, report, report_every)
            # reset_num_timesteps=False: count on from the checkpoint's step, keep its
            # last observation (no new episode) and train to `target` in all.
            # SB3's own logger setup would leave an empty SB3-<date> folder in the temp
            # directory on every call; progress goes through `report` instead.
            model.set_logger(_sb3.silent_logger())
            with _sb3.torch_threads(TORCH_THREADS):
                model.learn(
                    target - model.num_timesteps, callback=callback, reset_num_timesteps=False
                )
            segments.append(segment(int(model.num_timesteps)))
            checkpoint_meta = {**meta, "step": int(model.num_timesteps), "segments": segments}
            _sb3.save_checkpoint(ckpt, model, checkpoint_meta)
        model.save(out / MODEL_FILE)
        episodes, mean_return = _sb3.episode_stats(model)
        obs_high = model.get_env().envs[0].unwrapped.observation_space.high
        wall = sum(s["seconds"] for s in segments)
        env_steps = int(model.num_timesteps)
        record = {
            "format": RUN_FORMAT,
            "version": RUN_VERSION,
            "method": METHOD,
            "preset": p.name,
            "arena": arena_name,
            "seed": seed,
            "total_steps": target,
            "env_steps": env_steps,
            "episode_steps": EPISODE_STEPS,
            "wall_seconds": round(wall, 3),
            "steps_per_s": round(env_steps / wall, 1) if wall > 0 else None,
            "episodes": episodes,
            "mean_return_last_100": None if math.isnan(mean_return) else round(mean_return, 3),
            "hyperparameters": hp,
            "device": "cpu",
            "obs_high": [float(h) for h in obs_high],
            "segments": segments,
            "software": _versions(),
            "preset_config": p.to_dict(),
            "finished": _now(),
        }
        atomic_write_text(out / RUN_FILE, json.dumps(record, indent=2) + "\n")
    finally:
        lock.release()
    return out


def _check_same(path: Path, saved: dict[str, Any], wanted: dict[str, Any]) -> None:
    """Refuse to resume a checkpoint with other parameters than it was started with."""
    # Through JSON, so tuples and lists, ints and floats compare as they were stored.
    wanted = json.loads(json.dumps(wanted))
    for key in wanted:
        if key == "hyperparameters":
            diff = sorted(k for k in wanted[key] if wanted[key][k] != saved[key].get(k))
            if diff:
                raise ValueError(
                    f"{path}: the run was started with other hyperparameters ({', '.join(diff)}); "
                    f"resume without changing them, e.g. {diff[0]}={saved[key].get(diff[0])!r}"
                )
        elif wanted[key] != saved.get(key):
            shown = saved.get(key, {}).get("name") if key == "preset" else saved.get(key)
            raise ValueError(
                f"{path}: the run was started with another {key} ({shown!r}); "
                "resume without changing it"
            )


# --------------------------------------------------------------------------- controller
def load_run_info(run_dir: os.PathLike[str] | str) -> dict[str, Any]:
    """The ``run.json`` of a finished DQN run, checked.

    Raises
    ------
    FileNotFoundError
        If the folder has no ``run.json`` or ``model.zip``.
    ValueError
        If ``run.json`` is unreadable or not that of a DQN run.
    """
    d = Path(run_dir)
    for name in (RUN_FILE, MODEL_FILE):
        if not (d / name).is_file():
            raise FileNotFoundError(
                f"{d}: no {name}; expected the folder of a finished DQN run (train_dqn)"
            )
    try:
        info = json.loads((d / RUN_FILE).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{d / RUN_FILE}: unreadable ({exc})") from exc
    if not isinstance(info, dict) or info.get("method") != METHOD:
        method = info.get("method") if isinstance(info, dict) else None
        raise ValueError(f"{d / RUN_FILE}: not a DQN run (method {method!r}, expected 'dqn')")
    return info


class DQNController(Controller):
    """The greedy policy of a trained DQN: the action of the largest Q-value.

    Runs through the evaluation's Python loop (one network call per step). Its
    observations are scaled as in training; ties go to the lowest action, as
    ``torch.argmax`` (and SB3's ``predict(deterministic=True)``) choose.

    Parameters
    ----------
    model_path
        A ``model.zip`` written by :func:`train_dqn`.
    obs_high
        The env observation's upper bounds the network's inputs were divided by.

    Raises
    ------
    MissingExtraError
        Without the extra ``qlwr[deep]``.
    """

    name = "dqn"
    # The viewer's panel files q_values under the continuous estimate's row.
    q_kind = "lwr"

    def __init__(self, model_path: os.PathLike[str] | str, obs_high: Sequence[float]) -> None:
        require_deep()
        import torch
        from stable_baselines3 import DQN

        self._torch = torch
        self.model = DQN.load(Path(model_path), device="cpu")
        """The Stable-Baselines3 model."""
        self.high = np.asarray(obs_high, dtype=np.float32)
        n = self.model.observation_space.shape[0]
        if self.high.shape != (n,):
            raise ValueError(f"obs_high: expected {n} bounds, got shape {self.high.shape}")
        self.model.policy.set_training_mode(False)
        self.source = str(model_path)

    @classmethod
    def from_run(cls, run_dir: os.PathLike[str] | str) -> DQNController:
        """Load the controller of a run folder written by :func:`train_dqn`.

        Raises
        ------
        FileNotFoundError
            If the folder holds no finished DQN run.
        ValueError
            If its ``run.json`` is not a DQN run's.
        MissingExtraError
            Without the extra ``qlwr[deep]``.
        """
        info = load_run_info(run_dir)
        controller = cls(Path(run_dir) / MODEL_FILE, info["obs_high"])
        controller.source = str(run_dir)
        return controller

    def _q(self, obs: Any) -> Any:
        x = np.asarray(obs)
        if x.shape != self.high.shape:
            raise ValueError(f"obs: expected shape {self.high.shape}, got {x.shape}")
        batch = self._torch.from_numpy(scale_observation(x, self.high)[None])
        with self._torch.inference_mode():
            return self.model.q_net(batch)[0]

    def __call__(self, obs: np.ndarray) -> int:
        """The action (``0..3``) of the largest Q-value on ``obs``."""
        return int(self._q(obs).argmax())

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """The network's Q-value of every action on ``obs`` (shape ``(4,)``)."""
        return self._q(obs).numpy().astype(np.float64)


# --------------------------------------------------------------------------- command line
def print_progress(p: DQNProgress) -> None:
    """The progress line of ``qlwr train --method dqn`` on stderr."""
    eta = "?" if not math.isfinite(p.eta_s) else f"{p.eta_s / 60:.1f} min"
    print(
        f"\r  {p.step:>10,}/{p.target:,} {100.0 * p.step / max(p.target, 1):5.1f}%  "
        f"{p.steps_per_s:,.0f} steps/s  ETA {eta}  episodes {p.episodes:,}  "
        f"return {p.mean_return:,.0f}  eps {p.exploration_rate:.2f} ",
        end="",
        file=sys.stderr,
        flush=True,
    )


__all__ = [
    "CHECKPOINT_FILE",
    "DEFAULT_STEPS",
    "EPISODE_STEPS",
    "HYPERPARAMETERS",
    "METHOD",
    "MODEL_FILE",
    "RUN_FILE",
    "DQNController",
    "DQNProgress",
    "ScaledObservation",
    "load_run_info",
    "make_env",
    "print_progress",
    "scale_observation",
    "train_dqn",
]
