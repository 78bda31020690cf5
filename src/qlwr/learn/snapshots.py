"""One tabular run that also leaves its outputs at earlier steps: snapshots.

A learning curve asks how good a method's table is after 10^5, 10^6, ... updates.
:func:`train_with_snapshots` trains one run to the largest of those steps and, on
the way, writes the run's outputs as they stand at each smaller one into
``DIR/snapshots/STEPS/`` (:func:`~qlwr.learn.run_folder.snapshot_dir`), a run folder
of its own that ``table:`` and ``lwr:`` load. For a method whose schedule does not
depend on the planned total (Q-learning, SARSA(lambda)), a snapshot's tables are
those of a run planned for its steps; iterated VQ's episodes are fractions of the
planned total, so its snapshots show one run's progress, not shorter runs.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

from qlwr.learn.run_folder import RUN_FILE, snapshot_dir
from qlwr.learn.train_config import TrainConfig


def check_budgets(budgets: Sequence[int], name: str = "budgets") -> tuple[int, ...]:
    """Step counts, sorted and distinct, each an integer >= 1.

    Raises
    ------
    ValueError
        A one-line message naming ``name`` and the first bad value.
    """
    if not len(budgets):
        raise ValueError(f"{name}: expected at least one step count")
    out = set()
    for b in budgets:
        if isinstance(b, bool) or not isinstance(b, int) or b < 1:
            raise ValueError(f"{name}: expected step counts >= 1, got {b!r}")
        out.add(int(b))
    return tuple(sorted(out))


def snapshot_done(run_dir: os.PathLike[str] | str, steps: int) -> bool:
    """True if the run's snapshot at ``steps`` is written (its ``run.json`` says so)."""
    record = snapshot_dir(run_dir, steps) / RUN_FILE
    try:
        return json.loads(record.read_text())["summary"]["steps"] == steps
    except (OSError, ValueError, KeyError, TypeError):
        return False


def train_with_snapshots(
    config: TrainConfig, run_dir: os.PathLike[str] | str, budgets: Sequence[int]
) -> dict[int, Path]:
    """Train ``config`` (resumably) into ``run_dir`` with a snapshot at every budget.

    Parameters
    ----------
    config
        The run; its ``steps`` must equal the largest budget.
    run_dir
        The run folder: its checkpoint makes the run resumable, and a snapshot
        already written is not written again.
    budgets
        Steps at which to write the run's outputs (see the module docstring).

    Returns
    -------
    dict
        Budget -> its snapshot folder.

    Raises
    ------
    ValueError
        Bad budgets, or ``config.steps`` other than the largest.
    """
    from qlwr.learn.trainer import open_run

    budgets = check_budgets(budgets)
    if config.steps != budgets[-1]:
        raise ValueError(
            f"budgets: the run's steps ({config.steps:,}) must be the largest budget "
            f"({budgets[-1]:,})"
        )
    out = {b: snapshot_dir(run_dir, b) for b in budgets}
    todo = [b for b in budgets if not snapshot_done(run_dir, b)]
    if not todo:
        return out
    trainer = open_run(config, run_dir, resume=True)
    for b in todo:
        trainer.run(until=max(b, trainer.step))  # releases the folder when it returns
        if trainer.step != b:  # snapshots are written in order, so never
            raise ValueError(f"{run_dir}: at step {trainer.step:,}, past the budget {b:,}")
        trainer.write_outputs(out[b])
    return out


__all__ = ["check_budgets", "snapshot_done", "train_with_snapshots"]
