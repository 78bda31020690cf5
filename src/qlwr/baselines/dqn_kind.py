"""The DQN baseline's controller kind (``dqn:RUN_DIR``), found by the controller
registry through its entry-point string so that :mod:`qlwr.control` never imports
:mod:`qlwr.baselines`. Stable-Baselines3 and PyTorch are imported only when a
controller is built."""

from __future__ import annotations

import os

from qlwr.control.base import Controller
from qlwr.control.registry import ControllerKind

MODEL_FILE = "model.zip"
"""The trained network in a DQN run folder; it marks the folder as a DQN run."""


def from_run(run_dir: os.PathLike[str] | str) -> Controller:
    """The policy of the DQN run in ``run_dir``
    (:meth:`~qlwr.baselines.dqn.DQNController.from_run`)."""
    from qlwr.baselines.dqn import DQNController

    return DQNController.from_run(run_dir)


KIND = ControllerKind(name="dqn", summary="a DQN run", build=from_run, own_runs=MODEL_FILE)
"""The greedy policy of a DQN run's Q-network."""

__all__ = ["KIND", "MODEL_FILE", "from_run"]
