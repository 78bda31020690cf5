"""Q-learning (the thesis' Eq. 2-22) as a registered method: ``qlearning``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qlwr.learn.methods.registry import Method
from qlwr.learn.qlearning import QLearner

if TYPE_CHECKING:
    from qlwr.learn.train_config import TrainConfig
    from qlwr.sim.world import World


def new_learner(config: TrainConfig, world: World) -> QLearner:
    """The run's Q-learner (:class:`~qlwr.learn.qlearning.QLearner`)."""
    return QLearner(
        world, config.quantizer, config.qlearning, config.seed, **config.learner_options()
    )


METHOD = Method(
    name="qlearning",
    summary="default, the thesis'",
    learner=new_learner,
    benchmarks="qlwr.learn.bench",
)
"""Q-learning on the quantised states, the thesis' method."""

__all__ = ["METHOD", "new_learner"]
