"""The PPO baseline's controller kind (``ppo:RUN_DIR``), found by the controller
registry through its entry-point string so that :mod:`qlwr.control` never imports
:mod:`qlwr.baselines`. Stable-Baselines3 and PyTorch are imported only when a
controller is built."""

from __future__ import annotations

import os

from qlwr.control.base import Controller
from qlwr.control.registry import ControllerKind

MODEL_FILE = "ppo_model.zip"
"""The trained policy in a PPO run folder; it marks the folder as a PPO run."""


def from_run(run_dir: os.PathLike[str] | str) -> Controller:
    """The policy of the PPO run in ``run_dir``
    (:meth:`~qlwr.baselines.ppo.PPOController.from_run`)."""
    from qlwr.baselines.ppo import PPOController

    return PPOController.from_run(run_dir)


KIND = ControllerKind(name="ppo", summary="a PPO run", build=from_run, own_runs=MODEL_FILE)
"""The greedy (most probable) action of a PPO run's policy network."""

__all__ = ["KIND", "MODEL_FILE", "from_run"]
