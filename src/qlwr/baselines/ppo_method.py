"""The PPO baseline as a registered method: ``qlwr train --method ppo``.

Like DQN (:mod:`qlwr.baselines.dqn_method`), PPO trains outside the trainer, through
:func:`qlwr.baselines.ppo.train_ppo`, into a run folder that ``ppo:DIR`` loads. The
declaration imports neither Stable-Baselines3 nor PyTorch.
"""

from __future__ import annotations

from qlwr.baselines.sb3_method import train_command_of
from qlwr.learn.methods.registry import Method

train_command = train_command_of("qlwr.baselines.ppo")
"""``qlwr train --method ppo``."""

METHOD = Method(
    name="ppo",
    summary="Stable-Baselines3 PPO on the raw observation, 16 robots; needs qlwr[deep]",
    train_command=train_command,
)
"""The PPO baseline (:mod:`qlwr.baselines.ppo`)."""

__all__ = ["METHOD", "train_command"]
