"""One Stable-Baselines3 algorithm trained into a run folder: what DQN and PPO share.

:func:`train_sb3` trains an :class:`Algorithm` (SB3's class, its fixed
hyperparameters, its model file) on the native vector env
(:func:`qlwr.baselines.sb3_vec_env.training_env`: ``n_envs`` robots stepped by one
batch-kernel call, observations divided by their upper bounds, episodes of
:data:`EPISODE_STEPS` steps), checkpointed and resumable; :class:`SB3Controller` runs
a trained policy greedily as a controller. The module imports neither SB3 nor
PyTorch; both come with the optional extra ``qlwr[deep]``.

Run folder:

``MODEL_FILE`` (``model.zip`` for DQN, ``ppo_model.zip`` for PPO)
    The trained model (the algorithm's ``save``); its name marks the folder's kind.
``run.json``
    ``method``, the preset, arena, seed, env steps, wall seconds, the
    hyperparameters, the observation bounds and the software versions.
``checkpoint.zip``
    Everything to continue the run (see :mod:`qlwr.baselines._sb3`).
``snapshots/STEPS/``
    With ``snapshots``: the model as it stood once it had collected ``STEPS`` env
    steps and learned from them (at the first rollout start at or beyond ``STEPS``:
    DQN after ``train_freq x n_envs`` steps, PPO after its ``n_steps x n_envs``;
    ``run.json``'s ``env_steps`` says where), with a ``run.json`` of its own, so
    each loads as a controller (``dqn:DIR/snapshots/STEPS``); the learning
    curves of :mod:`qlwr.experiments.curves` evaluate them.
``.qlwr.lock``
    Held while a process trains in the folder.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._provenance import now_utc
from qlwr.baselines import require_deep
from qlwr.control.base import KernelController
from qlwr.control.policy import (
    ACT_IDENTITY,
    ACT_RELU,
    ACT_TANH,
    KIND_NET,
    ControllerSpec,
    Network,
)
from qlwr.learn.run_folder import SNAPSHOT_DIR, snapshot_dir

RUN_FILE = "run.json"
CHECKPOINT_FILE = "checkpoint.zip"
RUN_FORMAT = "qlwr-dqn-run"
"""``run.json``'s format (the name from when DQN was the only deep baseline)."""
RUN_VERSION = 1

EPISODE_STEPS = 2_000
"""Steps per training episode (see ``docs/baselines.md``): the evaluation's stuck
window, 200 s of robot time, up to 20 m of travel with the default preset."""

CHECKPOINT_EVERY = 25_000
"""Env steps between checkpoints."""

REPORT_EVERY = 1_000
"""Env steps between calls of the ``progress`` callback."""

TORCH_THREADS = 1
"""PyTorch threads while training. The networks and batches are so small that a
second thread only adds synchronisation: on this project's 2-core machine, under
load, a DQN gradient step took 54 ms with 2 threads and 5.7 ms with one."""

ENV_KEYS = ("n_envs",)
"""Hyperparameters that shape the training env, not SB3's constructor."""


@dataclass(frozen=True)
class Algorithm:
    """A deep baseline: which SB3 algorithm, with what, saved where."""

    method: str
    """``run.json``'s ``method`` and ``qlwr train --method``."""
    sb3_name: str
    """The class in ``stable_baselines3`` (``"DQN"``, ``"PPO"``)."""
    hyperparameters: Mapping[str, Any]
    """The fixed hyperparameters: SB3's constructor arguments, the policy's
    ``net_arch`` and the env's ``n_envs``."""
    model_file: str
    """The trained model's file in a run folder (it marks the folder's kind)."""
    label: str = field(default="")
    """The name in messages (default: ``sb3_name``)."""

    @property
    def title(self) -> str:
        """The name in messages."""
        return self.label or self.sb3_name

    def sb3_class(self) -> Any:
        """SB3's algorithm class (needs the extra)."""
        return getattr(require_deep(), self.sb3_name)


@dataclass(frozen=True)
class BaselineProgress:
    """Progress of :func:`train_sb3`, passed to its ``progress`` callback."""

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
    """Training episodes finished (over all sub-envs)."""
    mean_return: float
    """Mean return of the last 100 finished episodes (NaN before the first)."""
    exploration_rate: float
    """The current epsilon (NaN for an algorithm without one)."""


def check_int(name: str, value: Any, low: int) -> int:
    """``value`` as an int, or a one-line ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}: expected an integer >= {low:,}, got {value!r}")
    return int(value)


def check_snapshots(snapshots: Sequence[int], total_steps: int) -> tuple[int, ...]:
    """The snapshot steps, sorted; each an integer in ``1..total_steps``.

    Raises
    ------
    ValueError
        Naming the first step out of range or not an integer.
    """
    out = sorted({check_int("snapshots", s, 1) for s in snapshots})
    if out and out[-1] > total_steps:
        raise ValueError(f"snapshots: {out[-1]:,} is beyond total_steps {total_steps:,}")
    return tuple(out)


def _hyperparameters(defaults: Mapping[str, Any], overrides: Mapping[str, Any] | None):
    hp = dict(defaults)
    unknown = sorted(set(overrides or {}) - set(hp))
    if unknown:
        raise ValueError(
            f"hyperparameters: unknown name(s) {unknown}; known: {', '.join(sorted(hp))}"
        )
    hp.update(overrides or {})
    hp["net_arch"] = [int(n) for n in hp["net_arch"]]
    hp["n_envs"] = check_int("n_envs", hp["n_envs"], 1)
    return hp


def _versions() -> dict[str, Any]:
    import gymnasium
    import stable_baselines3
    import torch

    from qlwr._provenance import software_versions

    info = software_versions()
    info.update(
        stable_baselines3=stable_baselines3.__version__,
        torch=torch.__version__,
        gymnasium=gymnasium.__version__,
    )
    return info


def train_sb3(
    algorithm: Algorithm,
    out_dir: os.PathLike[str] | str,
    preset: Any = "default",
    arena: str | os.PathLike[str] = "arena1",
    total_steps: int = 200_000,
    seed: int = 0,
    resume: bool = False,
    progress: Callable[[BaselineProgress], None] | None = None,
    *,
    checkpoint_every: int = CHECKPOINT_EVERY,
    report_every: int = REPORT_EVERY,
    hyperparameters: Mapping[str, Any] | None = None,
    snapshots: Sequence[int] = (),
) -> Path:
    """Train ``algorithm`` into ``out_dir`` on the native vector env (resumable).

    Parameters
    ----------
    algorithm
        The baseline (:data:`qlwr.baselines.dqn.ALGORITHM`, :data:`qlwr.baselines.ppo.ALGORITHM`).
    out_dir
        The run folder (created if missing).
    preset
        Preset name, file or :class:`~qlwr.presets.Preset`: the robot, sensors and
        rewards of the env.
    arena
        Shipped arena name or arena file.
    total_steps
        Env steps to train for, over all sub-envs. SB3 collects its steps in
        batches (DQN ``train_freq x n_envs``, PPO ``n_steps x n_envs``), so a run may
        end beyond a total that is not a multiple of the batch.
    seed
        Seed of the network's initialisation, the env (sub-env ``i``: ``seed + i``)
        and the algorithm's own draws.
    resume
        Continue from ``out_dir/checkpoint.zip`` if there is one (a fresh run if
        not); a finished run with a larger ``total_steps`` is extended.
    progress
        Called with a :class:`BaselineProgress` every ``report_every`` steps and at the end.
    checkpoint_every
        Env steps between checkpoints.
    report_every
        Env steps between calls of ``progress``.
    hyperparameters
        Overrides of ``algorithm.hyperparameters`` by name (recorded in ``run.json``).
    snapshots
        Env steps after which the model is also saved as a run folder of its own
        (``snapshots/STEPS/``; see the module docstring); each in ``1..total_steps``.

    Returns
    -------
    Path
        The run folder, holding the model and ``run.json``.

    Raises
    ------
    MissingExtraError
        Without the extra ``qlwr[deep]``.
    ValueError
        A count below its lowest value, an unknown hyperparameter, a snapshot beyond
        the total or already passed, a folder that already holds a run while
        ``resume`` is false, or a resume with other parameters than the
        checkpoint's (the message names the first).
    qlwr._workers.FolderLockedError
        If another process trains in the folder.
    """
    require_deep()
    from qlwr._files import atomic_write_text
    from qlwr._workers import FolderLock
    from qlwr.baselines import _sb3
    from qlwr.baselines.sb3_vec_env import training_env
    from qlwr.presets import load_preset

    target = check_int("total_steps", total_steps, 1)
    seed = check_int("seed", seed, 0)
    checkpoint_every = check_int("checkpoint_every", checkpoint_every, 1)
    report_every = check_int("report_every", report_every, 1)
    wanted_snapshots = check_snapshots(snapshots, target)
    hp = _hyperparameters(algorithm.hyperparameters, hyperparameters)
    p = load_preset(preset)
    arena_name = os.fspath(arena)
    config = {
        "preset": p.to_dict(),
        "arena": arena_name,
        "seed": seed,
        "episode_steps": EPISODE_STEPS,
        "hyperparameters": hp,
    }
    sb3_class = algorithm.sb3_class()
    out = Path(out_dir)
    lock = FolderLock(out, f"qlwr {algorithm.method}")
    try:
        ckpt = out / CHECKPOINT_FILE
        if not resume and (ckpt.exists() or (out / RUN_FILE).exists()):
            raise ValueError(
                f"{out}: already holds a run; pass resume=True or choose another folder"
            )
        if resume and ckpt.exists():
            _check_same(ckpt, _sb3.read_meta(ckpt)["config"], config)
            model, meta = _sb3.load_checkpoint(ckpt, sb3_class)
        else:
            venv = training_env(hp["n_envs"], EPISODE_STEPS, preset=p, arena=arena_name)
            sb3_hp = {k: v for k, v in hp.items() if k not in ENV_KEYS}
            model = _sb3.new_model(sb3_class, venv, sb3_hp, seed)
            meta = {"config": config, "segments": []}
        todo = [s for s in wanted_snapshots if not (snapshot_dir(out, s) / RUN_FILE).is_file()]
        passed = [s for s in todo if s <= model.num_timesteps]
        if passed:
            raise ValueError(
                f"snapshots: the run in {out} is already at step {model.num_timesteps:,}, "
                f"past {passed[0]:,}; ask for later snapshots or train into a new folder"
            )
        segments: list[dict[str, Any]] = meta["segments"]
        started, start_step, t0 = now_utc(), int(model.num_timesteps), time.perf_counter()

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

        def record(m: Any, folder: Path, done: list[dict[str, Any]]) -> None:
            folder.mkdir(parents=True, exist_ok=True)
            m.save(folder / algorithm.model_file)
            info = _record(algorithm, m, p.name, config, target, done)
            if folder != out:
                info["snapshot_of"] = str(out)
            atomic_write_text(folder / RUN_FILE, json.dumps(info, indent=2) + "\n")

        def snapshot(m: Any, steps: int) -> None:
            record(m, snapshot_dir(out, steps), [*segments, segment(int(m.num_timesteps))])

        def report(m: Any, elapsed: float) -> None:
            if progress is None:
                return
            step = int(m.num_timesteps)
            rate = (step - start_step) / elapsed if elapsed > 0 else 0.0
            episodes, mean_return = _sb3.episode_stats(m, EPISODE_STEPS)
            progress(
                BaselineProgress(
                    step=step,
                    target=target,
                    steps_per_s=rate,
                    elapsed_s=elapsed,
                    eta_s=max(target - step, 0) / rate if rate > 0 else math.inf,
                    episodes=episodes,
                    mean_return=mean_return,
                    exploration_rate=float(getattr(m, "exploration_rate", math.nan)),
                )
            )

        if model.num_timesteps < target:
            callback = _sb3.RunCallback(
                checkpoint, checkpoint_every, report, report_every, snapshot, tuple(todo)
            )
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
        record(model, out, segments)
    finally:
        lock.release()
    return out


def _record(
    algorithm: Algorithm,
    model: Any,
    preset_name: str,
    config: dict[str, Any],
    target: int,
    segments: list[dict[str, Any]],
) -> dict[str, Any]:
    """The ``run.json`` of a run (or a snapshot of one) with ``model`` as it stands."""
    from qlwr.baselines import _sb3

    episodes, mean_return = _sb3.episode_stats(model, EPISODE_STEPS)
    wall = sum(s["seconds"] for s in segments)
    env_steps = int(model.num_timesteps)
    return {
        "format": RUN_FORMAT,
        "version": RUN_VERSION,
        "method": algorithm.method,
        "preset": preset_name,
        "arena": config["arena"],
        "seed": config["seed"],
        "total_steps": target,
        "env_steps": env_steps,
        "episode_steps": EPISODE_STEPS,
        "wall_seconds": round(wall, 3),
        "steps_per_s": round(env_steps / wall, 1) if wall > 0 else None,
        "episodes": episodes,
        "mean_return_last_100": None if math.isnan(mean_return) else round(mean_return, 3),
        "hyperparameters": config["hyperparameters"],
        "device": "cpu",
        "obs_high": [float(h) for h in _sb3.unscaled_high(model.get_env())],
        "segments": segments,
        "software": _versions(),
        "preset_config": config["preset"],
        "finished": now_utc(),
    }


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
def load_run_info(run_dir: os.PathLike[str] | str, algorithm: Algorithm) -> dict[str, Any]:
    """The ``run.json`` of a finished run (or snapshot) of ``algorithm``, checked.

    Raises
    ------
    FileNotFoundError
        If the folder has no ``run.json`` or model file.
    ValueError
        If ``run.json`` is unreadable or not that of an ``algorithm`` run.
    """
    d = Path(run_dir)
    for name in (RUN_FILE, algorithm.model_file):
        if not (d / name).is_file():
            raise FileNotFoundError(
                f"{d}: no {name}; expected the folder of a finished {algorithm.title} run"
            )
    try:
        info = json.loads((d / RUN_FILE).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{d / RUN_FILE}: unreadable ({exc})") from exc
    if not isinstance(info, dict) or info.get("method") != algorithm.method:
        method = info.get("method") if isinstance(info, dict) else None
        raise ValueError(
            f"{d / RUN_FILE}: not a {algorithm.title} run (method {method!r}, "
            f"expected {algorithm.method!r})"
        )
    return info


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


def network_of(modules: Sequence[Any], high: np.ndarray) -> Network:
    """The layers of a policy as a ``KIND_NET`` :class:`~qlwr.control.policy.Network`.

    Parameters
    ----------
    modules
        The PyTorch modules from the (flattened) observation to the scores, in order:
        ``Linear``, then an activation and a ``Linear`` per further layer; every
        activation ``ReLU`` or every one ``Tanh``.
    high
        The observation bounds the network's inputs are divided by.

    Raises
    ------
    ValueError
        If the modules are not such a stack.
    """
    from torch import nn

    linear, acts = list(modules[0::2]), list(modules[1::2])
    kinds = {type(m) for m in acts}
    if (
        not linear
        or not all(isinstance(m, nn.Linear) for m in linear)
        or len(acts) != len(linear) - 1
        or len(kinds) > 1
        or not kinds <= {nn.ReLU, nn.Tanh}
    ):
        names = ", ".join(type(m).__name__ for m in modules)
        raise ValueError(
            "policy: expected Linear layers with ReLU or Tanh between them, got " + names
        )
    weights = []
    for m in linear:
        w = m.weight.detach().cpu().numpy().astype(np.float64)  # (n_out, n_in)
        weights += [w.T.ravel(), m.bias.detach().cpu().numpy().astype(np.float64)]
    sizes = [linear[0].in_features] + [m.out_features for m in linear]
    act = ACT_TANH if kinds == {nn.Tanh} else ACT_RELU if kinds else ACT_IDENTITY
    n = sizes[0]
    return Network(
        sizes=np.array(sizes),
        weights=np.concatenate(weights),
        activation=act,
        mean=np.zeros(n),
        scale=np.asarray(high, dtype=np.float64),
    )


class SB3Controller(KernelController):
    """The greedy policy of a trained SB3 model, run inside the kernels.

    At load the policy's layers are copied out of PyTorch into a ``KIND_NET``
    :class:`~qlwr.control.policy.ControllerSpec` (:func:`network_of`), so the
    evaluation runs the network in its compiled loops, in parallel over runs, as it
    runs the tables. The forward pass is the network's on ``obs / high`` (the
    observation scaled as in training), in float64; the action is the lowest one of
    the largest score. PyTorch's own float32 pass, SB3's ``predict(deterministic=True)``,
    stays as the reference (:meth:`torch_scores`): the two choose the same action
    except where two scores lie within float32 rounding of each other.
    Subclasses set ``algorithm`` and :meth:`_layers`.

    Parameters
    ----------
    model_path
        A model file written by :func:`train_sb3`.
    obs_high
        The env observation's upper bounds the network's inputs were divided by.

    Raises
    ------
    MissingExtraError
        Without the extra ``qlwr[deep]``.
    """

    algorithm: Algorithm

    def __init__(self, model_path: os.PathLike[str] | str, obs_high: Sequence[float]) -> None:
        require_deep()
        import torch

        self._torch = torch
        self.model = self.algorithm.sb3_class().load(Path(model_path), device="cpu")
        """The Stable-Baselines3 model."""
        self.high = np.asarray(obs_high, dtype=np.float32)
        n = self.model.observation_space.shape[0]
        if self.high.shape != (n,):
            raise ValueError(f"obs_high: expected {n} bounds, got shape {self.high.shape}")
        self.model.policy.set_training_mode(False)
        net = network_of(self._layers(), self.high)
        n_actions = int(self.model.action_space.n)
        # A network reads no quantiser: the spec's thresholds are a placeholder.
        spec = ControllerSpec.make(KIND_NET, np.zeros((1, 1)), False, n_actions, network=net)
        super().__init__(spec, n_obs=n)
        self.source = str(model_path)

    @classmethod
    def from_run(cls, run_dir: os.PathLike[str] | str) -> SB3Controller:
        """Load the controller of a run folder (or snapshot) written by :func:`train_sb3`.

        Raises
        ------
        FileNotFoundError
            If the folder holds no finished run of the algorithm.
        ValueError
            If its ``run.json`` is another method's.
        MissingExtraError
            Without the extra ``qlwr[deep]``.
        """
        info = load_run_info(run_dir, cls.algorithm)
        controller = cls(Path(run_dir) / cls.algorithm.model_file, info["obs_high"])
        controller.source = str(run_dir)
        return controller

    def _layers(self) -> list[Any]:
        """The PyTorch modules from the observation to the scores (see :func:`network_of`)."""
        raise NotImplementedError

    def scores(self, obs: np.ndarray) -> np.ndarray:
        """The network's score of every action on ``obs`` (shape ``(4,)``, float64):
        what the action is the largest of."""
        self._run(obs)
        return self._work[: self.n_actions].copy()

    def torch_scores(self, obs: np.ndarray) -> np.ndarray:
        """The same scores from PyTorch's float32 forward pass (the reference)."""
        x = np.asarray(obs)
        if x.shape != self.high.shape:
            raise ValueError(f"obs: expected shape {self.high.shape}, got {x.shape}")
        batch = self._torch.from_numpy(scale_observation(x, self.high)[None])
        with self._torch.inference_mode():
            return self._torch_scores(batch).numpy().astype(np.float64)

    def _torch_scores(self, batch: Any) -> Any:
        """The scores of a batch of one, as a tensor of 4."""
        raise NotImplementedError


def print_progress(p: BaselineProgress) -> None:
    """The progress line of ``qlwr train --method dqn|ppo`` on stderr."""
    eta = "?" if not math.isfinite(p.eta_s) else f"{p.eta_s / 60:.1f} min"
    eps = "" if math.isnan(p.exploration_rate) else f"  eps {p.exploration_rate:.2f}"
    print(
        f"\r  {p.step:>10,}/{p.target:,} {100.0 * p.step / max(p.target, 1):5.1f}%  "
        f"{p.steps_per_s:,.0f} steps/s  ETA {eta}  episodes {p.episodes:,}  "
        f"return {p.mean_return:,.0f}{eps} ",
        end="",
        file=sys.stderr,
        flush=True,
    )


__all__ = [
    "CHECKPOINT_EVERY",
    "CHECKPOINT_FILE",
    "EPISODE_STEPS",
    "RUN_FILE",
    "SNAPSHOT_DIR",
    "Algorithm",
    "BaselineProgress",
    "SB3Controller",
    "check_snapshots",
    "load_run_info",
    "print_progress",
    "scale_observation",
    "snapshot_dir",
    "train_sb3",
]
