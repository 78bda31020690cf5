"""``qlwr train --method dqn|ppo``: the deep baselines' train command, shared.

A deep baseline learns no Q-table, so it has no learner for the trainer: it trains
through :func:`qlwr.baselines.sb3_run.train_sb3` into a run folder of its own. Its
method declaration (:mod:`~qlwr.baselines.dqn_method`,
:mod:`~qlwr.baselines.ppo_method`) takes :func:`train_command_of`; nothing here
imports Stable-Baselines3 or PyTorch.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable

DEFAULT_ARENA = "arena1"

TABULAR_OPTIONS = (
    "seeds",
    "alpha",
    "gamma",
    "epsilon",
    "q_init",
    "thresholds",
    "bump",
    "sample_cap",
)
"""``qlwr train`` options that only a Q-table has."""


def train_command_of(module: str) -> Callable[[argparse.Namespace], int]:
    """``qlwr train --method NAME`` for the baseline of ``module`` (which defines
    ``ALGORITHM`` and ``DEFAULT_STEPS``), imported when the command runs."""

    def train_command(args: argparse.Namespace) -> int:
        from qlwr.baselines.sb3_run import CHECKPOINT_EVERY, print_progress, train_sb3

        baseline = importlib.import_module(module)
        method = baseline.ALGORITHM.method
        given = [
            f"--{n.replace('_', '-')}"
            for n in TABULAR_OPTIONS
            if getattr(args, n, None) is not None
        ]
        if given:
            raise ValueError(f"{', '.join(given)}: do not apply to --method {method}")
        out = train_sb3(
            baseline.ALGORITHM,
            args.out,
            preset=args.preset or "default",
            arena=args.arena or DEFAULT_ARENA,
            total_steps=args.steps or baseline.DEFAULT_STEPS,
            seed=args.seed or 0,
            resume=args.resume,
            progress=None if args.quiet else print_progress,
            checkpoint_every=args.checkpoint_every or CHECKPOINT_EVERY,
        )
        print(f"wrote {out}")
        return 0

    train_command.__doc__ = (
        f"``qlwr train``: the Stable-Baselines3 baseline of :mod:`{module}` (``qlwr[deep]``)."
    )
    return train_command


__all__ = ["DEFAULT_ARENA", "TABULAR_OPTIONS", "train_command_of"]
