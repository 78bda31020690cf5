"""The tables the thesis checks share: conditions, training, chattering.

A *condition* is the ``default`` preset, or the preset with one change a study asks
about (a negative back-up reward, no side IR sensors). Its tables live in
``ROOT/<condition>/<arena>__qlearning__seed<k>/`` (ordinary, resumable run folders), a
copy at each milestone in ``ROOT/<condition>/at-<updates>/...``, and the chattering
of each table over its last ``chatter_window`` updates in ``chatter.json`` next to
its outputs. Every study that needs the default arena1 tables reads the same ones.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import atomic_write_text
from qlwr.learn.trainer import TrainConfig, TrainResult, load_run, open_run
from qlwr.presets import Preset, load_preset
from qlwr.study.thesis_checks._budget import CheckBudget

CHATTER_FILE = "chatter.json"
NEGATIVE_BACKUP_REWARD = -1.0
"""The back-up reward of the negative schedule (the thesis gives no value: "set to be
negative"; -1 mirrors the default's +1)."""


def _changed(base: Preset, name: str, what: str, **parts: Any) -> Preset:
    return replace(base, name=name, description=f"default with {what}", **parts)


def negative_backup(base: Preset) -> Preset:
    """``base`` with the back-up reward set to :data:`NEGATIVE_BACKUP_REWARD` (thesis 4.1)."""
    rewards = {**base.qlearning.rewards, "backup": NEGATIVE_BACKUP_REWARD}
    return _changed(
        base,
        "negative-backup",
        f"a back-up reward of {NEGATIVE_BACKUP_REWARD:+g}",
        qlearning=replace(base.qlearning, rewards=rewards),
    )


def no_side_ir(base: Preset) -> Preset:
    """``base`` without the side IR sensors (thesis 3.2): the front pair only, so the
    table has ``4**2 * 2 = 32`` states instead of 512."""
    front = tuple(s for s in base.sensors.ir if not s.name.startswith("side"))
    if len(front) == len(base.sensors.ir):
        raise ValueError(f"preset {base.name}: has no IR sensor named side_*")
    return _changed(
        base,
        "no-side-ir",
        "the front IR sensors only",
        sensors=replace(base.sensors, ir=front),
        quantizer=replace(base.quantizer, n_ir=len(front)),
    )


CONDITIONS: dict[str, Callable[[Preset], Preset]] = {
    "default": lambda p: p,
    "negative-backup": negative_backup,
    "no-side-ir": no_side_ir,
}
"""The conditions by name, each a change of the default preset."""


def condition_preset(name: str) -> Preset:
    """The preset of condition ``name``."""
    if name not in CONDITIONS:
        raise ValueError(f"condition: unknown {name!r}; expected one of {list(CONDITIONS)}")
    return CONDITIONS[name](load_preset("default"))


def train_config(condition: str, arena: str, seed: int, budget: CheckBudget) -> TrainConfig:
    """The training run of one table. Checkpoints fall at multiples of the chattering
    window, so none falls inside the last window (a run killed there replays it)."""
    return TrainConfig.from_preset(
        condition_preset(condition),
        arena=arena,
        steps=budget.steps,
        seed=seed,
        checkpoint_every=budget.chatter_window,
    )


def table_dir(root: Path, condition: str, run_name: str) -> Path:
    """The run folder of a table (its final outputs, checkpoint and chattering)."""
    return Path(root) / condition / run_name


def milestone_dir(root: Path, condition: str, updates: int, run_name: str) -> Path:
    """The folder of a table's copy after ``updates`` (a milestone)."""
    return Path(root) / condition / f"at-{updates}" / run_name


def chatter(snapshots: np.ndarray, visits: np.ndarray) -> dict[str, float]:
    """How much the Q-values chatter over a window of saved tables.

    Parameters
    ----------
    snapshots
        ``(K, states, actions)``: the Q-table every 50,000 updates, K >= 2.
    visits
        ``(states,)``: how often each state was visited within the window.

    Returns
    -------
    dict
        ``chatter``: the mean absolute change of a Q-value between consecutive
        snapshots, averaged over the actions and weighted by the state's visits (the
        states the robot is in); ``scale``: the same weighting of ``|Q|`` at the last
        snapshot; ``relative``: their ratio; ``snapshots``: K.

    Examples
    --------
    >>> q = np.zeros((3, 2, 1)); q[1, 0, 0] = 1.0
    >>> chatter(q, np.array([1, 0]))["chatter"]
    1.0
    """
    q = np.asarray(snapshots, dtype=np.float64)
    v = np.asarray(visits, dtype=np.float64)
    if q.ndim != 3 or q.shape[0] < 2 or v.shape != q.shape[1:2]:
        raise ValueError(
            f"chatter: expected (K >= 2, states, actions) snapshots and (states,) visits, "
            f"got {q.shape} and {v.shape}"
        )
    if not v.sum() > 0:
        nan = math.nan
        return {"chatter": nan, "scale": nan, "relative": nan, "snapshots": int(q.shape[0])}
    w = v / v.sum()
    step = np.abs(np.diff(q, axis=0)).mean(axis=(0, 2))
    c = float(w @ step)
    scale = float(w @ np.abs(q[-1]).mean(axis=1))
    return {
        "chatter": c,
        "scale": scale,
        "relative": c / scale if scale > 0 else math.nan,
        "snapshots": int(q.shape[0]),
    }


def _complete(folder: Path, steps: int) -> bool:
    """Whether ``folder`` holds a finished table of ``steps`` updates."""
    info = folder / "run.json"
    if not info.exists() or not (folder / CHATTER_FILE).exists():
        return False
    record = json.loads(info.read_text())
    done = record.get("config", {}).get("steps")
    return record.get("status") == "complete" and done == steps


def train_table(
    condition: str,
    arena: str,
    seed: int,
    budget: CheckBudget,
    root: Path,
    log: Callable[[str], None] = print,
) -> TrainResult:
    """Train (or reuse, or resume) one table; keep its milestones and its chattering."""
    cfg = train_config(condition, arena, seed, budget)
    folder = table_dir(root, condition, cfg.run_name)
    if _complete(folder, budget.steps):
        return load_run(folder)
    log(f"thesis checks: training {condition} {cfg.run_name} ({budget.steps:,} updates)")
    trainer = open_run(cfg, folder, resume=True)
    for m in budget.milestones:
        if trainer.step < m:
            trainer.run(until=m)
        copy = milestone_dir(root, condition, m, cfg.run_name)
        if trainer.step == m and not (copy / "run.json").exists():
            trainer.write_outputs(copy)
    start = budget.steps - budget.chatter_window
    if trainer.step < start:
        trainer.run(until=start)
    snapshots: list[np.ndarray] = []
    at_start = trainer.learner.visits.copy()
    if trainer.step == start:
        snapshots.append(trainer.learner.q.copy())

    def keep(_progress: Any) -> None:
        snapshots.append(trainer.learner.q.copy())

    result = trainer.run(progress=keep)
    if len(snapshots) >= 2:
        stats = chatter(np.stack(snapshots), result.visits - at_start)
    else:  # the window's checkpointed end was reached before its chatter was written
        stats = {"chatter": None, "reason": "window lost on resume; delete the run to remeasure"}
    atomic_write_text(folder / CHATTER_FILE, json.dumps(stats, indent=1) + "\n")
    return result


def tables(
    condition: str,
    arena: str,
    budget: CheckBudget,
    root: Path,
    log: Callable[[str], None] = print,
) -> list[TrainResult]:
    """Every seed's final table of a condition in an arena (training what is missing)."""
    return [train_table(condition, arena, s, budget, root, log) for s in range(budget.seeds)]


def milestone_tables(
    condition: str, arena: str, updates: int, budget: CheckBudget, root: Path, log=print
) -> list[TrainResult]:
    """Every seed's table after ``updates`` (a milestone, or the end)."""
    final = tables(condition, arena, budget, root, log)
    if updates == budget.steps:
        return final
    if updates not in budget.milestones:
        raise ValueError(f"updates: {updates:,} is not a milestone of {budget.curve}")
    return [load_run(milestone_dir(root, condition, updates, r.config.run_name)) for r in final]


def chatter_of(run: TrainResult, root: Path, condition: str) -> dict[str, Any]:
    """The chattering recorded for a final table."""
    return json.loads((table_dir(root, condition, run.config.run_name) / CHATTER_FILE).read_text())
