"""The DQN baseline as a registered method: ``qlwr train --method dqn``.

DQN learns no Q-table, so it has no learner for the trainer: it trains through
:func:`qlwr.baselines.dqn.train_dqn` into a run folder of its own, which
``dqn:DIR`` loads. The declaration imports neither Stable-Baselines3 nor PyTorch.
"""

from __future__ import annotations

import argparse

from qlwr.learn.methods.registry import Method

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


def train_command(args: argparse.Namespace) -> int:
    """``qlwr train --method dqn``: the Stable-Baselines3 baseline (``qlwr[deep]``) on the env.

    Raises
    ------
    ValueError
        If a tabular option is given, or the run cannot start (a missing extra, a
        folder of another run).
    """
    from qlwr.baselines.dqn import CHECKPOINT_EVERY, DEFAULT_STEPS, print_progress, train_dqn

    given = [
        f"--{n.replace('_', '-')}" for n in TABULAR_OPTIONS if getattr(args, n, None) is not None
    ]
    if given:
        raise ValueError(f"{', '.join(given)}: do not apply to --method dqn")
    out = train_dqn(
        args.out,
        preset=args.preset or "default",
        arena=args.arena or DEFAULT_ARENA,
        total_steps=args.steps or DEFAULT_STEPS,
        seed=args.seed or 0,
        resume=args.resume,
        progress=None if args.quiet else print_progress,
        checkpoint_every=args.checkpoint_every or CHECKPOINT_EVERY,
    )
    print(f"wrote {out}")
    return 0


METHOD = Method(
    name="dqn",
    summary="Stable-Baselines3 on the raw observation; needs qlwr[deep]",
    train_command=train_command,
)
"""The deep baseline (:mod:`qlwr.baselines.dqn`)."""

__all__ = ["METHOD", "train_command"]
