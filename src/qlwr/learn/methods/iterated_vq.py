"""Iterated vector quantisation (thesis 6.2) as a registered method: ``iterated-vq``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from qlwr._counts import parse_count
from qlwr.learn.iterated_vq import IteratedVQConfig, IteratedVQLearner
from qlwr.learn.methods.registry import CliOption, Method, Variant

if TYPE_CHECKING:
    from qlwr.learn.train_config import TrainConfig
    from qlwr.sim.world import World


def new_learner(config: TrainConfig, world: World) -> IteratedVQLearner:
    """The run's :class:`~qlwr.learn.iterated_vq.IteratedVQLearner`."""
    args = (world, config.quantizer, config.qlearning, config.seed)
    return IteratedVQLearner(
        *args, steps=config.steps, vq=config.method_config, **config.learner_options()
    )


def check(config: TrainConfig) -> None:
    """Every episode needs at least one step."""
    episodes = config.method_config.episodes
    if config.steps < episodes:
        raise ValueError(
            f"TrainConfig.steps: expected at least one step per episode ({episodes}), "
            f"got {config.steps}"
        )


def episodes(config: TrainConfig) -> int:
    """The episodes whose tables a run keeps (``vq.npz``)."""
    return int(config.method_config.episodes)


METHOD = Method(
    name="iterated-vq",
    summary="episodes with the states redrawn as Voronoi cells of the centroids between them",
    learner=new_learner,
    config_type=IteratedVQConfig,
    config_key="vq",
    options=(
        CliOption(
            "--episodes",
            "episodes",
            parse_count,
            "learning episodes the steps are cut into (default 4)",
            lowest=1,
        ),
    ),
    check=check,
    fixed_steps="its episodes are fixed fractions of them",
    benchmarks="qlwr.learn.bench",
    variants=(Variant("iterated VQ (4 episodes)", IteratedVQConfig(episodes=4)),),
    episodes=episodes,
    summary_keys=("abs_q_sum", "episodes", "episode_ends", "states_observed", "movement"),
)
"""Iterated vector quantisation (:mod:`qlwr.learn.iterated_vq`)."""

__all__ = ["METHOD", "check", "episodes", "new_learner"]
