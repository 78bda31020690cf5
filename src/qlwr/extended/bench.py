"""The extended methods' entries in ``qlwr bench``."""

from __future__ import annotations

from qlwr._benchmarks import benchmark
from qlwr.extended.online_lwr import OnlineLWRLearner
from qlwr.extended.online_lwr_method import OnlineLWRConfig
from qlwr.learn.bench import updates_per_s
from qlwr.learn.qlearning import QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim import World


@benchmark("online_lwr_updates_per_s")
def bench_online_lwr(world: World, scale: float = 1.0) -> float:
    """Q-learning acting on LWR (10 neighbours) with a refit every 100,000 steps, the
    refits included; one core."""
    learner = OnlineLWRLearner(world, Quantizer(), QLearningConfig(), 0, OnlineLWRConfig())
    return updates_per_s(learner, scale)
