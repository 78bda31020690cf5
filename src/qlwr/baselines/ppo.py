"""A deep RL baseline: Stable-Baselines3 PPO on the raw 8-number observation.

:func:`train_ppo` trains ``PPO("MlpPolicy", ...)`` on :data:`HYPERPARAMETERS`'
``n_envs`` (16) robots of the native vector env
(:func:`qlwr.baselines.sb3_vec_env.training_env`: one batch-kernel call per step of
all of them, observations divided by their upper bounds, episodes of 2,000 steps),
on the CPU, through :func:`qlwr.baselines.sb3_run.train_sb3`, like the DQN baseline;
:class:`PPOController` runs the trained policy greedily (its most probable action),
so it goes through the evaluation like every other condition
(``load_controller("ppo:RUN_DIR")``). Both need the optional extra ``qlwr[deep]``.
From a shell: ``qlwr train --method ppo --out runs/ppo --steps 1M``.

PPO is on-policy: it learns from each rollout (``n_steps`` x ``n_envs`` = 4,096 env
steps) a few epochs and discards it, so its cost per env step is a few gradient steps
per 4,096 steps against DQN's one per 4; the vector env is what feeds it.

Resuming: a checkpoint, written at the start of a rollout, holds the policy and value
networks, the optimiser, the step counter, the training env and every random
generator; nothing of the rollout buffer is needed there. With constant learning
rate and clip range the schedule does not depend on the planned total, so a run
killed and resumed ends bit-identical to an uninterrupted one, and a run extended to
more steps is the same as one planned for them (both tested).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from qlwr.baselines.ppo_kind import MODEL_FILE
from qlwr.baselines.sb3_run import (
    CHECKPOINT_EVERY,
    REPORT_EVERY,
    Algorithm,
    BaselineProgress,
    SB3Controller,
    train_sb3,
)

METHOD = "ppo"
"""The ``method`` recorded in ``run.json``."""

DEFAULT_STEPS = 1_000_000
"""Env steps of a run unless told."""

HYPERPARAMETERS: dict[str, Any] = {
    # The same two hidden layers of 64 as DQN's Q-network, for the policy and,
    # separately, the value function.
    "net_arch": [64, 64],
    # 16 robots stepped together: rollouts from 16 places in the arena at once.
    "n_envs": 16,
    # 256 steps per robot per rollout: 4,096 transitions, two episodes' worth.
    "n_steps": 256,
    # 8 minibatches of 512 per epoch, 4 epochs: 32 gradient steps per rollout.
    "batch_size": 512,
    "n_epochs": 4,
    "learning_rate": 3e-4,
    # The horizon of DQN's (about 100 steps, 1 m); lambda 0.95 is SB3's default.
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    # A small entropy bonus keeps turning tried while driving forward pays most.
    "ent_coef": 0.01,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
}
"""The fixed hyperparameters of :func:`train_ppo` (SB3 ``PPO`` arguments, the
networks' ``net_arch`` and the env's ``n_envs``); documented in ``docs/baselines.md``."""

ALGORITHM = Algorithm(
    method=METHOD, sb3_name="PPO", hyperparameters=HYPERPARAMETERS, model_file=MODEL_FILE
)
"""The PPO baseline as :func:`~qlwr.baselines.sb3_run.train_sb3` trains it."""


def train_ppo(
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
    """Train the PPO baseline into ``out_dir`` (resumable; see the module docstring).

    The parameters, return value and errors are those of
    :func:`qlwr.baselines.sb3_run.train_sb3` with :data:`ALGORITHM`; ``hyperparameters``
    overrides :data:`HYPERPARAMETERS` by name. A run ends at the first multiple of a
    rollout (``n_steps x n_envs`` env steps) at or beyond ``total_steps``.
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


class PPOController(SB3Controller):
    """The greedy policy of a trained PPO: the action of the largest logit.

    That is the most probable action of the policy, SB3's
    ``predict(deterministic=True)``; ties go to the lowest action. Runs inside the
    evaluation kernels (see :class:`SB3Controller`): the policy network and its
    action layer; the value network plays no part.

    Parameters
    ----------
    model_path
        A ``ppo_model.zip`` written by :func:`train_ppo`.
    obs_high
        The env observation's upper bounds the network's inputs were divided by.

    Raises
    ------
    MissingExtraError
        Without the extra ``qlwr[deep]``.
    """

    name = "ppo"
    algorithm = ALGORITHM

    def _layers(self) -> list[Any]:
        policy = self.model.policy
        return [*policy.mlp_extractor.policy_net, policy.action_net]

    def _torch_scores(self, batch: Any) -> Any:
        return self.model.policy.get_distribution(batch).distribution.logits[0]

    def probabilities(self, obs: Any) -> Any:
        """The policy's probability of every action on ``obs`` (shape ``(4,)``, float64):
        the softmax of its logits."""
        from scipy.special import softmax

        return softmax(self.scores(obs))


__all__ = [
    "ALGORITHM",
    "DEFAULT_STEPS",
    "HYPERPARAMETERS",
    "METHOD",
    "MODEL_FILE",
    "PPOController",
    "train_ppo",
]
