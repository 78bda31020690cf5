"""Tabular Q-learning at thesis scale (thesis 2.4.4, 4.1, 4.2, 5.1, 5.2).

* :class:`Quantizer`: IR readings and bump switches to one of 512 discrete states.
* :class:`QLearner`: Eq. 2-22 fused with the simulator in one numba kernel.
* :class:`Trainer`: long runs in 50,000-step chunks with the convergence history,
  the averaged representative Q-table, centroids (vector quantisation), coverage,
  collision positions and bit-identical checkpoint/resume; :func:`load_run` reads
  a finished run.
* :func:`train_seeds`: several seeds in parallel on the local cores;
  :class:`SeedsAccount` sums their progress up (done, left, ETA).
* :class:`DiscreteStateWrapper`: the same states for any Gymnasium agent.
* :func:`kearns_singh_transitions`, :func:`levelling_off_step`,
  :func:`plot_convergence`: predicted vs. observed convergence (5.1).
* :func:`lloyd_iterations`: further vector-quantisation iterations (5.2).

See ``docs/training.md``.
"""

from __future__ import annotations

from qlwr.learn.checkpoint import CheckpointError, load_npz, save_npz
from qlwr.learn.convergence import (
    kearns_singh_transitions,
    levelling_off_step,
    plot_convergence,
)
from qlwr.learn.lloyd import LloydResult, lloyd_iterations
from qlwr.learn.parallel import SeedsAccount, SeedsProgress, train_seeds
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.learn.trainer import (
    History,
    TrainConfig,
    Trainer,
    TrainProgress,
    TrainResult,
    load_run,
    open_run,
)
from qlwr.learn.wrappers import DiscreteStateWrapper

__all__ = [
    "CheckpointError",
    "DiscreteStateWrapper",
    "History",
    "LloydResult",
    "QLearner",
    "QLearningConfig",
    "Quantizer",
    "SeedsAccount",
    "SeedsProgress",
    "TrainConfig",
    "TrainProgress",
    "TrainResult",
    "Trainer",
    "kearns_singh_transitions",
    "levelling_off_step",
    "lloyd_iterations",
    "load_npz",
    "load_run",
    "open_run",
    "plot_convergence",
    "save_npz",
    "train_seeds",
]
