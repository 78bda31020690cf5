"""Thesis 3.2: the side IR sensors were added "to reduce the amount of chattering in the
Q-values".

Tables of the ``default`` preset (two front and two side IR sensors, 512 states)
against the same preset with the front pair only (32 states), in arena1. The
chattering of a table is measured over the last ``chatter_window`` updates of its
training: the mean absolute change of a Q-value from one saved table to the next
(50,000 updates apart), weighted by how often the robot was in each state
(:func:`~qlwr.study.thesis_checks._tables.chatter`). Weighting by visits makes tables of
different sizes comparable: both are measured where the robot actually is.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qlwr.analysis.compare import compare
from qlwr.analysis.rules import ALPHA
from qlwr.control import TableController
from qlwr.study.thesis_checks import _measure as ms
from qlwr.study.thesis_checks._study import Context, Study
from qlwr.study.thesis_checks._tables import chatter_of, tables

ARENA = "arena1"
WITH, WITHOUT = "default", "no-side-ir"


def judge_chatter(without: list[float], with_side: list[float]) -> dict[str, Any]:
    """The verdict: chattering without the side sensors minus with them, claimed > 0."""
    c = ms.seed_mean("no side IR", "default", "chatter", without, minus=with_side)
    return ms.verdict_record([c], ["chattering rises without the side IR sensors"])


def run(ctx: Context) -> dict[str, Any]:
    """Train (or reuse) both conditions' tables; judge their chattering."""
    runs = {c: tables(c, ARENA, ctx.budget, ctx.runs, ctx.log) for c in (WITH, WITHOUT)}
    stats = {c: [chatter_of(r, ctx.runs, c) for r in runs[c]] for c in runs}

    def values(cond: str, key: str) -> list[float]:
        return [float("nan") if s.get(key) is None else float(s[key]) for s in stats[cond]]

    result = judge_chatter(values(WITHOUT, "chatter"), values(WITH, "chatter"))
    relative = ms.seed_mean(
        "no side IR",
        "default",
        "relative chatter",
        values(WITHOUT, "relative"),
        minus=values(WITH, "relative"),
    )
    samples, stalled = {}, {}
    for cond, label in ((WITH, "default table"), (WITHOUT, "no-side-IR table")):
        got = ms.first_collisions(
            ctx.evals,
            f"table__{cond}__{ARENA}__at{ctx.budget.steps}__in-{ARENA}",
            lambda i, cond=cond: runs[cond][i].config.world(),
            [lambda r=r: TableController.from_run(r) for r in runs[cond]],
            ctx.budget,
            tails=True,
        )
        samples[cond] = ms.sample(label, got)
        samples[cond + "/stalls"] = ms.sample(label, got, stalls_as_failures=True)
        stalled[cond] = float(np.mean(np.concatenate([ms.stalled(r) for r in got])))
    tau = float(ctx.budget.cap)
    perf = compare(samples[WITH], samples[WITHOUT], tau, rng=ms.BOOT_SEED)
    perf_stalls = compare(
        samples[WITH + "/stalls"], samples[WITHOUT + "/stalls"], tau, rng=ms.BOOT_SEED
    )
    result["measured"] = {
        "per_seed": {c: stats[c] for c in stats},
        "states": {c: int(runs[c][0].q.shape[0]) for c in runs},
        "relative_chatter": ms.member_record(relative, 1.0 - ALPHA, "relative chatter"),
        "first_collision": ms.member_record(perf, 1.0 - ALPHA, "default - no side IR"),
        "first_collision_stalls_failing": ms.member_record(
            perf_stalls, 1.0 - ALPHA, "default - no side IR, stalls as failures"
        ),
        "stalled": stalled,
    }
    return result


STUDY = Study(
    name="side-ir",
    section="3.2",
    statement=(
        "One addition to the platform, a pair of side-looking IR detectors, was made to the "
        "simulated TJ Pro. This was necessary to reduce the amount of chattering in the "
        "Q-values."
    ),
    hypothesis=(
        "Tables learned without the side IR sensors (front pair only, 32 states) chatter more "
        "than the default's (512 states): over the last updates of training, the visit-weighted "
        "mean absolute change of a Q-value between tables saved 50,000 updates apart is larger "
        "(difference of the seed means > 0, its interval excluding 0 for 'reproduced', lying "
        "wholly below 0 for 'contradicted'). Secondary: the same relative to the visit-weighted "
        "|Q|, and the two tables' steps to the first collision."
    ),
    run=run,
)
