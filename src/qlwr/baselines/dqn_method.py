"""The DQN baseline as a registered method: ``qlwr train --method dqn``.

DQN learns no Q-table, so it has no learner for the trainer: it trains through
:func:`qlwr.baselines.dqn.train_dqn` into a run folder of its own, which
``dqn:DIR`` loads. The declaration imports neither Stable-Baselines3 nor PyTorch.
"""

from __future__ import annotations

from qlwr.baselines.sb3_method import DEFAULT_ARENA, TABULAR_OPTIONS, train_command_of
from qlwr.learn.methods.registry import Method

train_command = train_command_of("qlwr.baselines.dqn")
"""``qlwr train --method dqn``."""

METHOD = Method(
    name="dqn",
    summary="Stable-Baselines3 DQN on the raw observation; needs qlwr[deep]",
    train_command=train_command,
)
"""The DQN baseline (:mod:`qlwr.baselines.dqn`)."""

__all__ = ["DEFAULT_ARENA", "METHOD", "TABULAR_OPTIONS", "train_command"]
