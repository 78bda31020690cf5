"""Thesis 4.1: a negative back-up reward gives fast early results, worse long-term ones.

Tables of the ``default`` preset and of the same preset with a back-up reward of
-1 (:data:`~qlwr.study.thesis_checks._tables.NEGATIVE_BACKUP_REWARD`) are measured at
every point of the learning curve (:attr:`CheckBudget.curve`) by their greedy runs
to the first collision in arena1, from the same start poses. The claim holds when the
negative schedule goes further early (the first point) and less far late (the last).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from qlwr.analysis.compare import compare, gain_contrasts
from qlwr.analysis.rules import ALPHA
from qlwr.analysis.samples import Sample
from qlwr.control import TableController
from qlwr.study.thesis_checks import _measure as ms
from qlwr.study.thesis_checks._study import Context, Study
from qlwr.study.thesis_checks._tables import NEGATIVE_BACKUP_REWARD, milestone_tables

ARENA = "arena1"
CONDITIONS = {"default": "default (back-up +1)", "negative-backup": "negative back-up"}


def curve_samples(
    ctx: Context, stalls_as_failures: bool = False
) -> tuple[dict[int, dict[str, Sample]], dict[int, dict[str, float]]]:
    """The tables' runs at every point of the curve (with stalled runs scored as failures
    if asked): ``{updates: {condition: Sample}}``, and the share of stalled runs
    ``{updates: {condition: share}}``."""
    out: dict[int, dict[str, Sample]] = {}
    stalls: dict[int, dict[str, float]] = {}
    for updates in ctx.budget.curve:
        out[updates], stalls[updates] = {}, {}
        for cond, label in CONDITIONS.items():
            runs = milestone_tables(cond, ARENA, updates, ctx.budget, ctx.runs, ctx.log)
            got = ms.first_collisions(
                ctx.evals,
                f"table__{cond}__{ARENA}__at{updates}__in-{ARENA}",
                lambda i, runs=runs: runs[i].config.world(),
                [lambda r=r: TableController.from_run(r) for r in runs],
                ctx.budget,
                tails=True,
            )
            out[updates][cond] = ms.sample(label, got, stalls_as_failures=stalls_as_failures)
            stalls[updates][cond] = float(np.mean(np.concatenate([ms.stalled(r) for r in got])))
    return out, stalls


def judge_curve(
    early: tuple[Sample, Sample], late: tuple[Sample, Sample], tau: float
) -> dict[str, Any]:
    """The verdict from the first and last points of the curve.

    Parameters
    ----------
    early, late
        ``(negative, default)`` samples at the first and the last point.
    tau
        The cap.

    Returns
    -------
    dict
        :func:`~qlwr.study.thesis_checks._measure.verdict_record` of the two members
        "negative minus default, early" and "default minus negative, late", both
        claimed above 0 (Holm across the two).
    """
    members = [
        compare(early[0], early[1], tau, rng=ms.BOOT_SEED),
        compare(late[1], late[0], tau, rng=ms.BOOT_SEED),
    ]
    return ms.verdict_record(
        members,
        [
            "early: the negative schedule goes further",
            "late: the all-positive schedule goes further",
        ],
    )


def run(ctx: Context) -> dict[str, Any]:
    """Train (or reuse) both schedules' tables, measure the curve, judge."""
    samples, _ = curve_samples(ctx)
    tau = float(ctx.budget.cap)
    curve = ctx.budget.curve
    first, last = curve[0], curve[-1]
    neg, dflt = "negative-backup", "default"
    result = judge_curve(
        (samples[first][neg], samples[first][dflt]),
        (samples[last][neg], samples[last][dflt]),
        tau,
    )
    gain = gain_contrasts(
        {
            neg: (samples[last][neg], samples[first][neg]),
            dflt: (samples[last][dflt], samples[first][dflt]),
        },
        {"gain of the negative schedule minus gain of the default": {neg: 1.0, dflt: -1.0}},
        tau,
        rng=ms.BOOT_SEED,
    )[0]
    points = []
    for u in curve:
        c = compare(samples[u][neg], samples[u][dflt], tau, rng=ms.BOOT_SEED)
        points.append(
            {
                "updates": u,
                "negative": ms.rmst_of(samples[u][neg], tau),
                "default": ms.rmst_of(samples[u][dflt], tau),
                "difference": ms.member_record(c, 1.0 - ALPHA, "negative - default"),
            }
        )
    failing, stall_share = curve_samples(ctx, stalls_as_failures=True)
    for p in points:
        for key, cond in (("negative", neg), ("default", dflt)):
            p[key]["stalled"] = stall_share[p["updates"]][cond]
    stalls_verdict = judge_curve(
        (failing[first][neg], failing[first][dflt]),
        (failing[last][neg], failing[last][dflt]),
        tau,
    )
    result["measured"] = {
        "stalls_as_failures": {k: stalls_verdict[k] for k in ("verdict", "reason", "members")},
        "backup_reward": NEGATIVE_BACKUP_REWARD,
        "curve": points,
        "gain_contrast": ms.member_record(gain, 1.0 - ALPHA, "gain(negative) - gain(default)"),
    }
    _figure(ctx, points)
    return result


def _figure(ctx: Context, points: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    updates = [p["updates"] / 1e6 for p in points]
    for key, label, colour, shift in (
        ("default", CONDITIONS["default"], "tab:blue", 0.97),
        ("negative", CONDITIONS["negative-backup"], "tab:red", 1.03),
    ):
        x = [u * shift for u in updates]  # side by side, so the intervals do not overlap
        y = [p[key]["rmst"] for p in points]
        lo = [p[key]["rmst"] - p[key]["low"] for p in points]
        hi = [p[key]["high"] - p[key]["rmst"] for p in points]
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, label=label, color=colour)
    ax.axhline(ctx.budget.cap, color="grey", lw=0.8, ls="--", label="cap")
    ax.set_ylim(0, ctx.budget.cap * 1.15)
    ax.set_xscale("log")
    ax.minorticks_off()
    ax.set_xticks(updates, [f"{u:g}" for u in updates])
    ax.set_xlabel("Q-updates (millions)")
    ax.set_ylabel("restricted mean steps to first collision")
    ax.set_title(f"Back-up reward, arena1 ({ctx.budget.seeds} seeds, 95% CI)")
    ax.legend()
    fig.tight_layout()
    ctx.figures.mkdir(parents=True, exist_ok=True)
    fig.savefig(ctx.figures / "backup.png", dpi=110)
    plt.close(fig)


STUDY = Study(
    name="backup",
    section="4.1",
    statement=(
        "At first, attempting to avoid generating the backup-forward behavior, the reward for "
        "backing up was set to be negative. However, though the generated behavior appeared to "
        "be acceptable at first, the collision-avoidance performance ceased to improve "
        "noticeably as the experiment wore on. In general, it was noticed that reinforcement "
        "schedules that had penalties for any particular action resulted in quick "
        "collision-avoidance results, the long-term performance suffered in comparison to the "
        "schedules with all-positive rewards."
    ),
    hypothesis=(
        "With the back-up reward at -1 instead of +1 (the rest of the default preset kept), "
        "the greedy table goes further to its first collision in arena1 than the default's at "
        "the first point of the learning curve (restricted mean difference negative - default "
        "> 0), and less far at the last point (default - negative > 0); both intervals must "
        "exclude 0 (Holm across the two) for 'reproduced'; either lying wholly on the other "
        "side is 'contradicted'. Secondary: the gain from the first to the last point is "
        "smaller under the negative schedule; the same verdict with stalled runs scored as "
        "failures."
    ),
    run=run,
)
