"""Online LWR (thesis 6.2) as a registered method: ``online-lwr``, and its parameters.

The declaration stays light: the learner (:mod:`qlwr.extended.online_lwr`, which
builds on :mod:`qlwr.control` and :mod:`qlwr.approx`) is imported only when a run
builds one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from qlwr._counts import parse_count
from qlwr.learn.methods.registry import CliOption, Method, Variant

if TYPE_CHECKING:
    from qlwr.extended.online_lwr import OnlineLWRLearner
    from qlwr.learn.train_config import TrainConfig
    from qlwr.sim.world import World

MODES: tuple[str, ...] = ("control", "target")
"""What LWR replaces during learning: the greedy action, or also the bootstrap target."""


@dataclass(frozen=True)
class OnlineLWRConfig:
    """Parameters of online LWR.

    Raises
    ------
    ValueError
        If ``refit_every`` is below 1 or ``mode`` is unknown.
    """

    refit_every: int = 100_000
    """K: steps between refits of LWR to the current table."""
    mode: str = "control"
    """One of :data:`MODES`."""

    def __post_init__(self) -> None:
        k = self.refit_every
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"refit_every: expected an integer >= 1, got {k!r}")
        if self.mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {self.mode!r}")


def new_learner(config: TrainConfig, world: World) -> OnlineLWRLearner:
    """The run's :class:`~qlwr.extended.online_lwr.OnlineLWRLearner`."""
    from qlwr.extended.online_lwr import OnlineLWRLearner

    args = (world, config.quantizer, config.qlearning, config.seed)
    return OnlineLWRLearner(*args, online=config.method_config, **config.learner_options())


def check(config: TrainConfig) -> None:
    """Checkpoints fall on refit boundaries."""
    k = config.method_config.refit_every
    if config.checkpoint_every % k:
        # A resumed run refits to the table of its checkpoint, which is the fit of the
        # uninterrupted run only at a refit boundary.
        raise ValueError(
            f"TrainConfig.checkpoint_every: expected a multiple of refit_every ({k}) "
            f"for online-lwr, got {config.checkpoint_every}"
        )


def run_label(config: TrainConfig) -> str:
    """``online-lwr``, or ``online-lwr-target`` in the target mode."""
    return "online-lwr-target" if config.method_config.mode == "target" else "online-lwr"


METHOD = Method(
    name="online-lwr",
    summary="acts on LWR while learning",
    learner=new_learner,
    config_type=OnlineLWRConfig,
    config_key="online",
    options=(
        CliOption(
            "--refit-every",
            "refit_every",
            parse_count,
            "steps between refits of LWR to the table (default 100_000)",
            lowest=1,
        ),
        CliOption(
            "--online-mode",
            "mode",
            str,
            "LWR chooses the greedy action (control, default) or also gives the bootstrap "
            "target (target)",
            choices=MODES,
        ),
    ),
    check=check,
    run_label=run_label,
    benchmarks="qlwr.extended.bench",
    variants=(
        Variant("online LWR (control)", OnlineLWRConfig(mode="control")),
        Variant("online LWR (target)", OnlineLWRConfig(mode="target")),
    ),
    summary_keys=("refits", "refit_seconds", "max_abs_q", "q_bound", "diverged", "abs_q_sum"),
)
"""Online LWR (:mod:`qlwr.extended.online_lwr`)."""

__all__ = ["METHOD", "MODES", "OnlineLWRConfig", "check", "new_learner", "run_label"]
