"""SARSA(lambda) with replacing traces as a registered method: ``sarsa-lambda``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qlwr.learn.methods.registry import CliOption, Method, Variant
from qlwr.learn.sarsa import SarsaConfig, SarsaLearner

if TYPE_CHECKING:
    from qlwr.learn.train_config import TrainConfig
    from qlwr.sim.world import World


def new_learner(config: TrainConfig, world: World) -> SarsaLearner:
    """The run's :class:`~qlwr.learn.sarsa.SarsaLearner`."""
    args = (world, config.quantizer, config.qlearning, config.seed)
    return SarsaLearner(*args, sarsa=config.method_config, **config.learner_options())


METHOD = Method(
    name="sarsa-lambda",
    summary="replacing eligibility traces",
    learner=new_learner,
    config_type=SarsaConfig,
    config_key="sarsa",
    options=(
        CliOption("--lambda", "lam", float, "trace decay lambda in [0, 1] (default 0.9)"),
        CliOption(
            "--trace-cutoff",
            "trace_cutoff",
            float,
            "traces below this are dropped, in (0, 1] (default 0.01)",
        ),
    ),
    benchmarks="qlwr.learn.bench",
    variants=(Variant("SARSA(lambda=0.9)"),),
)
"""SARSA(lambda) (:mod:`qlwr.learn.sarsa`)."""

__all__ = ["METHOD", "new_learner"]
