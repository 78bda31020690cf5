"""The evaluation of planned conditions, the one sequence every stage that evaluates
runs: the conditions registered in their sweep, cut into chunks, the first-collision
and the recovery sweep run on one executor, the sweep marked done.

The reproduction and a design (:func:`qlwr.experiments.reproduce.evaluate_stages`),
the extended stage and the learning curves call :func:`evaluate_planned`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor

from qlwr.experiments.protocol import (
    PlannedCondition,
    ProtocolConfig,
    plan_chunks,
    work_first_collision,
    work_recovery,
)
from qlwr.sweeps.chunks import WorkFn
from qlwr.sweeps.progress import Progress, SweepSummary
from qlwr.sweeps.runner import run_sweep
from qlwr.sweeps.store import ResultsStore

ProgressFn = Callable[[Progress], None]

EVALUATIONS: tuple[tuple[str, str, WorkFn], ...] = (
    ("first_collision", "first-collision runs", work_first_collision),
    ("recovery", "recovery and coverage runs", work_recovery),
)
"""The two sweeps of an evaluation, in the order they run: the kind of chunks
(:func:`~qlwr.experiments.protocol.plan_chunks`), what their runs are, and their
work function."""


def _count(n: int, noun: str) -> str:
    return f"{n:,} {noun}{'' if n == 1 else 's'}"


def _no_progress(what: str) -> ProgressFn | None:
    return None


def _run(kind: str, sweep: Callable[[], SweepSummary]) -> SweepSummary:
    return sweep()


def evaluate_planned(
    store: ResultsStore,
    sweep_id: str,
    planned: Sequence[PlannedCondition],
    cfg: ProtocolConfig,
    executor: Executor,
    progress: Callable[[str], ProgressFn | None] = _no_progress,
    log: Callable[[str], None] | None = None,
    *,
    label: str | None = None,
    stage: Callable[[str, Callable[[], SweepSummary]], SweepSummary] = _run,
) -> dict[str, SweepSummary]:
    """Register ``planned`` in ``sweep_id``, run its first-collision and recovery
    sweeps on ``executor`` (resuming what the store holds) and mark the sweep done.

    Parameters
    ----------
    store
        The results store; ``sweep_id`` must already be created in it.
    sweep_id
        The sweep the conditions belong to.
    planned
        The conditions with their payloads, in the order they are registered.
    cfg
        The protocol: its runs per condition and chunk size cut the chunks.
    executor
        Where the chunks run (both sweeps share it).
    progress
        Gives the progress callback of each sweep (or None, for no progress line)
        from what its runs are (``"first-collision runs"``, ``"recovery and coverage
        runs"``; see :data:`EVALUATIONS`). Default: no progress lines.
    log
        Told once, before the sweeps, how many conditions, runs and chunks there are
        (default: not told).
    label
        What the log line starts with (default: ``sweep_id``).
    stage
        Runs each sweep: called with its kind (``"first_collision"``,
        ``"recovery"``) and a function that runs it, returns that function's summary
        (e.g. after timing it as a stage of a reproduction's record).

    Returns
    -------
    dict
        The :class:`~qlwr.sweeps.progress.SweepSummary` of each kind.
    """
    ids = [(store.add_condition(sweep_id, pc.condition), pc) for pc in planned]
    chunks = plan_chunks(ids, cfg)
    if log is not None:
        n_runs = sum(c.n_runs for c in chunks["first_collision"])
        log(
            f"{label or sweep_id}: {_count(len(ids), 'condition')}, {_count(n_runs, 'run')} "
            f"in {_count(len(chunks['first_collision']), 'chunk')}, "
            f"{_count(len(chunks['recovery']), 'recovery chunk')}"
        )
    summaries: dict[str, SweepSummary] = {}
    for kind, what, work in EVALUATIONS:

        def sweep(kind: str = kind, what: str = what, work: WorkFn = work) -> SweepSummary:
            return run_sweep(
                store,
                sweep_id,
                chunks[kind],
                work,
                executor=executor,
                progress=progress(what),
                resume=True,
            )

        summaries[kind] = stage(kind, sweep)
    store.set_sweep_status(sweep_id, "done")
    return summaries


__all__ = ["EVALUATIONS", "evaluate_planned"]
