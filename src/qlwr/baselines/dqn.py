"""A deep RL baseline: Stable-Baselines3 DQN on the raw 8-number observation.

:func:`train_dqn` trains ``DQN("MlpPolicy", ...)`` on the native vector env
(:func:`qlwr.baselines.sb3_vec_env.training_env`, one robot unless ``n_envs`` says
otherwise) with a preset's robot, sensors and rewards, on the CPU, with the fixed
hyperparameters of :data:`HYPERPARAMETERS`, through
:func:`qlwr.baselines.sb3_run.train_sb3`; :class:`DQNController` runs the trained
network greedily as a controller, so it goes through
:func:`qlwr.control.evaluate.first_collision_runs` and
:func:`~qlwr.control.evaluate.recovery_run` like every other condition
(``load_controller("dqn:RUN_DIR")`` builds one). Both need the optional extra
``qlwr[deep]``; without it they raise :class:`~qlwr.baselines.MissingExtraError`.
From a shell: ``qlwr train --method dqn --out runs/dqn --steps 200000``.

What the network sees: the env's observation divided by its upper bounds
(:class:`~qlwr.baselines.sb3_vec_env.ScaledVecEnv`; IR counts up to 255, switches
0 or 1), so every input lies in ``[0, 1]``: unscaled, the IR inputs would be up to
255 times the switches', and one learning rate could not suit the first layer's
weights of both.

Episodes: the robot lives one long life (a collision is not terminal), so training
cuts it into episodes of :data:`EPISODE_STEPS` steps (the vector env's episode
limit), each starting from a random free pose. The cut is a
truncation, not a terminal state: SB3's replay buffer bootstraps through it, so the
learning target is that of the endless life; the restarts spread the replay buffer
over the whole arena instead of one trajectory, and give the episode statistics.
2,000 steps is the evaluation's stuck window (200 s of robot time, up to 20 m of
travel with the default preset): long enough to cross the arena many times.

With one robot the vector env gives exactly the observations and rewards of the
single env ``qlwr/TJPro-v0`` under a ``TimeLimit`` in SB3's ``DummyVecEnv``, on which
the baseline was first trained, so the networks are the same (tested) and the results
in ``docs/baselines.md`` stand.

The run folder (``model.zip``, ``run.json``, ``checkpoint.zip``, ``snapshots/``) is
described in :mod:`qlwr.baselines.sb3_run`.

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

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from qlwr.baselines.dqn_kind import MODEL_FILE
from qlwr.baselines.sb3_run import (
    CHECKPOINT_EVERY,
    CHECKPOINT_FILE,
    EPISODE_STEPS,
    REPORT_EVERY,
    RUN_FILE,
    Algorithm,
    BaselineProgress,
    SB3Controller,
    print_progress,
    scale_observation,
    train_sb3,
)

METHOD = "dqn"
"""The ``method`` recorded in ``run.json``."""

DEFAULT_STEPS = 200_000
"""Env steps of a run unless told: the budget measured in ``docs/baselines.md``."""

DQNProgress = BaselineProgress
"""Progress of :func:`train_dqn` (:class:`~qlwr.baselines.sb3_run.BaselineProgress`)."""

HYPERPARAMETERS: dict[str, Any] = {
    # Two hidden layers of 64: ample for 8 inputs and 4 actions, and cheap enough on
    # the CPU that the Python side of SB3, not the network, bounds the speed.
    "net_arch": [64, 64],
    # One robot: the gradient steps, not the env, bound the speed, and the replay
    # ratio (one gradient step per 4 transitions) stays SB3's default.
    "n_envs": 1,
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
"""The fixed hyperparameters of :func:`train_dqn` (SB3 ``DQN`` arguments, the
Q-network's ``net_arch`` and the env's ``n_envs``); documented with their reasons in
``docs/baselines.md``."""

ALGORITHM = Algorithm(
    method=METHOD, sb3_name="DQN", hyperparameters=HYPERPARAMETERS, model_file=MODEL_FILE
)
"""The DQN baseline as :func:`~qlwr.baselines.sb3_run.train_sb3` trains it."""


def train_dqn(
    out_dir: os.PathLike[str] | str,
    preset: Any = "default",
    arena: str | os.PathLike[str] = "arena1",
    total_steps: int = DEFAULT_STEPS,
    seed: int = 0,
    resume: bool = False,
    progress: Callable[[BaselineProgress], None] | None = None,
    *,
    checkpoint_every: int = CHECKPOINT_EVERY,
    report_every: int = REPORT_EVERY,
    hyperparameters: Mapping[str, Any] | None = None,
    snapshots: Sequence[int] = (),
) -> Path:
    """Train the DQN baseline into ``out_dir`` (resumable; see the module docstring).

    The parameters, return value and errors are those of
    :func:`qlwr.baselines.sb3_run.train_sb3` with :data:`ALGORITHM`; ``hyperparameters``
    overrides :data:`HYPERPARAMETERS` by name.

    Notes
    -----
    Resuming: the checkpoint holds the network, target network, optimiser, replay
    buffer, step counters, the env (robot pose, noise stream, episode step) and every
    random generator. A run killed and resumed with the same ``total_steps`` ends
    bit-identical to an uninterrupted one (tested). Not identical: a run *extended*
    to a larger ``total_steps``, because the exploration schedule is a fraction of
    the total (``exploration_fraction``).
    """
    return train_sb3(
        ALGORITHM,
        out_dir,
        preset,
        arena,
        total_steps,
        seed,
        resume,
        progress,
        checkpoint_every=checkpoint_every,
        report_every=report_every,
        hyperparameters=hyperparameters,
        snapshots=snapshots,
    )


def load_run_info(run_dir: os.PathLike[str] | str) -> dict[str, Any]:
    """The ``run.json`` of a finished DQN run, checked
    (:func:`qlwr.baselines.sb3_run.load_run_info`)."""
    from qlwr.baselines.sb3_run import load_run_info as load

    return load(run_dir, ALGORITHM)


class DQNController(SB3Controller):
    """The greedy policy of a trained DQN: the action of the largest Q-value.

    Runs inside the evaluation kernels (see :class:`SB3Controller`). Its observations
    are scaled as in training; ties go to the lowest action, as ``torch.argmax`` (and
    SB3's ``predict(deterministic=True)``) choose.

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
    algorithm = ALGORITHM

    def _layers(self) -> list[Any]:
        return list(self.model.q_net.q_net)

    def _torch_scores(self, batch: Any) -> Any:
        return self.model.q_net(batch)[0]


__all__ = [
    "ALGORITHM",
    "CHECKPOINT_FILE",
    "DEFAULT_STEPS",
    "EPISODE_STEPS",
    "HYPERPARAMETERS",
    "METHOD",
    "MODEL_FILE",
    "RUN_FILE",
    "DQNController",
    "DQNProgress",
    "load_run_info",
    "print_progress",
    "scale_observation",
    "train_dqn",
]
