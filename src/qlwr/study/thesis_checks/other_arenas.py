"""Thesis 4.6: a table learned in arena1 still serves in arena2 and arena3.

The thesis used arena1's table in the other arenas and argued that a good memoryless
policy "though probably not perfectly adapted for other environments, will still
usefully serve as a controller without having to re-do the computationally expensive
Q-learning step". Here each other arena gets its own default tables, and arena1's
tables are judged against them in that arena, from the same start poses: no worse
than the native tables by more than a margin.
"""

from __future__ import annotations

from typing import Any

from qlwr.analysis.compare import compare
from qlwr.analysis.samples import Sample
from qlwr.control import TableController
from qlwr.sim import World
from qlwr.study.thesis_checks import _measure as ms
from qlwr.study.thesis_checks._study import Context, Study
from qlwr.study.thesis_checks._tables import tables

MAIN = "arena1"
OTHERS = ("arena2", "arena3")
MARGIN = 0.10
"""Non-inferiority margin: a share of the native tables' restricted mean."""


def table_runs(ctx: Context, trained: str, arena: str) -> Sample:
    """The greedy tables learned in ``trained``, run in ``arena``."""
    runs = tables("default", trained, ctx.budget, ctx.runs, ctx.log)
    got = ms.first_collisions(
        ctx.evals,
        f"table__default__{trained}__at{ctx.budget.steps}__in-{arena}",
        lambda i: World(arena, runs[i].config.robot, runs[i].config.sensors),
        [lambda r=r: TableController.from_run(r) for r in runs],
        ctx.budget,
    )
    return ms.sample(f"{trained} table", got)


def judge_transfer(pairs: dict[str, tuple[Sample, Sample]], tau: float) -> dict[str, Any]:
    """The verdict over the arenas: ``{arena: (transferred, native)}``, the difference
    transferred - native claimed above ``-MARGIN x native`` (Holm across arenas)."""
    members, nulls, claims = [], [], []
    for arena, (moved, native) in pairs.items():
        c = compare(moved, native, tau, rng=ms.BOOT_SEED)
        members.append(c)
        nulls.append(-MARGIN * c.rmst_b if c.rmst_b == c.rmst_b else 0.0)
        claims.append(f"{arena}: {MAIN}'s table no worse than {arena}'s by {MARGIN:.0%}")
    return ms.verdict_record(members, claims, null=nulls, against=nulls)


def run(ctx: Context) -> dict[str, Any]:
    """Train (or reuse) every arena's tables, run them, judge."""
    tau = float(ctx.budget.cap)
    pairs = {a: (table_runs(ctx, MAIN, a), table_runs(ctx, a, a)) for a in OTHERS}
    result = judge_transfer(pairs, tau)
    home = table_runs(ctx, MAIN, MAIN)
    result["measured"] = {
        "margin": MARGIN,
        "rmst": {
            f"{MAIN} table in {MAIN}": ms.rmst_of(home, tau),
            **{f"{MAIN} table in {a}": ms.rmst_of(p[0], tau) for a, p in pairs.items()},
            **{f"{a} table in {a}": ms.rmst_of(p[1], tau) for a, p in pairs.items()},
        },
    }
    return result


STUDY = Study(
    name="other-arenas",
    section="4.6",
    statement=(
        "If the Q-learning step has learned a good memoryless policy, then this policy, though "
        "probably not perfectly adapted for other environments, will still usefully serve as a "
        "controller without having to re-do the computationally expensive Q-learning step. As "
        "can be seen in Figure 4-5, the controller performed quite well in comparison to the "
        "original performance in the learned environment."
    ),
    hypothesis=(
        "In arena2 and in arena3, the default tables learned in arena1 go no less far to the "
        "first collision than tables learned in that arena itself, up to a margin of "
        f"{MARGIN:.0%} of the native tables' restricted mean (difference arena1 table - native "
        f"table > -{MARGIN:.0%} x native, from the same start poses; Holm across the two "
        "arenas). 'Reproduced' when both intervals lie above the margin; 'contradicted' when "
        "one lies wholly below it."
    ),
    run=run,
)
