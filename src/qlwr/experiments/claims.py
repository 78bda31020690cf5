"""The thesis' claims, one function each, judged with the training seed as the unit.

Every claim's verdict comes from intervals (:mod:`qlwr.analysis.compare`): a
restricted-mean contrast with a bootstrap clustered on the training seed, Holm-corrected
across the family the claim names (e.g. its arenas). The verdict is one of
``reproduced``, ``contradicted``, ``not shown`` and ``not judged``, and the row always
says why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from qlwr.analysis.bootstrap import N_BOOT, bootstrap_rmst
from qlwr.analysis.compare import Comparison, compare, from_boot
from qlwr.analysis.rules import ceiling_reason, seeds_reason, too_few_seeds
from qlwr.analysis.samples import NO_SEED, sample_of
from qlwr.analysis.text import comparison_text, level_text, seeds_text
from qlwr.analysis.verdicts import CONTRADICTED, NOT_JUDGED, NOT_SHOWN, REPRODUCED, Verdict, judge
from qlwr.experiments.results import ConditionGroup, find

RNG_SEED = 0
"""Seed of every bootstrap of the claims (a report renders the same twice)."""
NO_WORSE_MARGIN = 0.10
"""Non-inferiority margin of "no worse", as a share of the reference's restricted mean."""
MIN_POWERS = 5
"""Powers n a claim about the best n needs."""
AGREEMENT_FLOOR = 0.9
"""The agreement with the table that "tends to the table" needs at the largest n."""


@dataclass
class Claim:
    """One of the thesis' claims with what we measured."""

    text: str
    verdict: str
    """One of :data:`qlwr.analysis.verdicts.VERDICTS`."""
    evidence: str
    """The reason for the verdict, then the numbers."""


def fmt(x: float | None) -> str:
    """A number for the report: thousands separated, three digits below 100."""
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def one(groups: list[ConditionGroup], **kw) -> ConditionGroup | None:
    """The first first-collision group matching ``kw``."""
    found = [g for g in find(groups, **kw) if g.experiment != "recovery"]
    return found[0] if found else None


def lwr_group(groups, arena, train_arena, power, degree=0) -> ConditionGroup | None:
    """LWR with 1/d**power weights and a local model of ``degree``."""
    for g in find(groups, controller="lwr", arena=arena, train_arena=train_arena):
        if g.experiment == "recovery" or g.kernel != "inverse_distance":
            continue
        if g.params.get("input_map"):  # LWR on another scale of the readings
            continue
        if g.degree == degree and g.power is not None and abs(g.power - power) < 1e-9:
            return g
    return None


def _cap(*groups: ConditionGroup | None) -> float | None:
    """The longest run of the groups: the step cap when any run reached it."""
    longest = [float(r.steps.max()) for g in groups if g for r in g.seeds.values() if len(r.steps)]
    return max(longest) if longest else None


def _claim(text: str, verdict: Verdict, parts: list[str]) -> Claim:
    evidence = f"{verdict.reason}. " + "; ".join(parts)
    return Claim(text, verdict.verdict, evidence.rstrip())


def _member_text(arena: str, c: Comparison, level: float, unit: str) -> str:
    return (
        f"{arena}: {c.a} {fmt(c.rmst_a)}{unit} vs {c.b} {fmt(c.rmst_b)}{unit}, "
        f"{comparison_text(c, unit, level, reason=False)}"
    )


SCORINGS = ("censored", "window", "onset")
"""How a stalled run is scored: censored at the cap (the preregistered primary), a
failure where its last window began (``window``), or a failure at its recorded onset
(``onset``, the addendum's primary; :func:`qlwr.analysis.samples.sample_of`)."""


def _lwr_beats_table(
    groups: list[ConditionGroup], arenas: list, main: str, measure: str, scoring: str
) -> Claim:
    members, names = [], []
    unit = " m" if measure == "metres" else ""
    text = "LWR (n = 2) beats the Q-table in every arena"
    if measure == "metres":
        text += ", in metres travelled before the first collision"
    if scoring == "window":
        text += " (stalled runs scored as failures)"
    elif scoring == "onset":
        text += " (stalled runs scored as failures from their onset)"
    for arena in arenas:
        table = one(groups, controller="table", arena=arena.name, train_arena=main)
        lwr = lwr_group(groups, arena.name, main, 2.0)
        if table is None or lwr is None:
            continue
        tau = _cap(table, lwr) if measure == "steps" else None
        try:
            a, b = (
                sample_of(
                    g,
                    measure,
                    stalls_as_failures=scoring == "window",
                    stalls_from_onset=scoring == "onset",
                )
                for g in (lwr, table)
            )
        except ValueError as exc:  # onsets the store did not record
            return _claim(text, Verdict(NOT_JUDGED, f"{arena.name}: {exc}"), [])
        cox = measure == "steps" and scoring == "censored"
        c = compare(a, b, tau, measure, rng=RNG_SEED, cox=cox)
        if c.reason is not None:  # say in which arena it cannot be judged
            c = replace(c, reason=f"{arena.name}: {c.reason}")
        members.append(c)
        names.append(arena.name)
    verdict = judge(members, +1)
    parts = [
        _member_text(n, c, lv, unit)
        for n, c, lv in zip(names, members, verdict.levels, strict=True)
    ]
    return _claim(text, verdict, parts)


def claim_lwr_beats_table(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """LWR (n = 2) beats the Q-table in every arena, in steps (the thesis' measure).

    The restricted-mean difference per arena, Holm across the arenas.

    Parameters
    ----------
    groups
        The store's conditions (:func:`~qlwr.experiments.results.load_groups`).
    arenas
        The arenas evaluated, the main one first.
    main
        Name of the main arena, where the Q-tables were learned.

    Returns
    -------
    Claim
    """
    return _lwr_beats_table(groups, arenas, main, "steps", "censored")


def claim_lwr_beats_table_in_metres(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """LWR (n = 2) beats the Q-table in every arena, in metres before the first collision
    (which a robot turning in place cannot win).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim
    """
    return _lwr_beats_table(groups, arenas, main, "metres", "censored")


def claim_lwr_beats_table_stalls_failing(
    groups: list[ConditionGroup], arenas: list, main: str
) -> Claim:
    """The steps claim again with every stalled run scored as a failure where its stall
    window began (a sensitivity analysis: a controller that stops moving loses).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim
    """
    return _lwr_beats_table(groups, arenas, main, "steps", "window")


def claim_lwr_beats_table_stalls_from_onset(
    groups: list[ConditionGroup], arenas: list, main: str
) -> Claim:
    """The steps claim again with every stalled run scored as a failure at its recorded
    onset, or at its collision if that came first (the addendum's primary scoring,
    ``docs/preregistration-robustness.md``); "not judged" for runs whose onsets the
    store did not record.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim
    """
    return _lwr_beats_table(groups, arenas, main, "steps", "onset")


def _powers(groups: list[ConditionGroup], main: str) -> list[tuple[float, ConditionGroup]]:
    """``(n, group)`` of LWR (degree 0, 1/distance**n) in the main arena, by n."""
    out = [
        (float(g.power), g)
        for g in find(groups, controller="lwr", arena=main, train_arena=main)
        if g.experiment != "recovery" and g.kernel == "inverse_distance" and g.degree == 0
    ]
    return sorted(out, key=lambda x: x[0])


def claim_best_power(groups: list[ConditionGroup], arenas: list, main: str) -> Claim | None:
    """The best power n lies in 1.5 to 2.5 (in the main arena).

    The contrast: the best restricted mean of the powers in 1.5-2.5 minus the best of
    the others, bootstrapped jointly over seeds and start poses. Needs
    :data:`MIN_POWERS` powers, some inside the range and some outside.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim or None
        None if no power was measured.
    """
    curve = _powers(groups, main)
    if not curve:
        return None
    text = "the best power n lies in 1.5 to 2.5"
    ns = np.array([n for n, _ in curve])
    inside = (ns >= 1.5) & (ns <= 2.5)
    samples = [sample_of(g) for _, g in curve]
    if len(curve) < MIN_POWERS or inside.all() or not inside.any():
        why = (
            f"{len(curve)} power{'s' if len(curve) != 1 else ''} evaluated (n = "
            + ", ".join(f"{n:g}" for n in ns)
            + f"; at least {MIN_POWERS}, inside and outside 1.5-2.5, needed)"
        )
        return Claim(text, NOT_JUDGED, why)
    tau = _cap(*(g for _, g in curve))
    try:
        (est,), (boot,) = bootstrap_rmst([samples], tau, rng=RNG_SEED)
    except ValueError as exc:
        return Claim(text, NOT_JUDGED, str(exc))
    best = samples[int(np.argmax(est))]
    reason = seeds_reason(*samples) or ceiling_reason(best)
    stat = est[inside].max() - est[~inside].max()
    dist = boot[:, inside].max(axis=1) - boot[:, ~inside].max(axis=1)
    c = from_boot("best of 1.5-2.5", "best other n", "steps", stat, dist, best.n_seeds, reason)
    verdict = judge([c], +1)
    curve_text = ", ".join(f"n={n:g}: {fmt(m)}" for n, m in zip(ns, est, strict=True))
    return _claim(
        text,
        verdict,
        [f"best n = {ns[int(np.argmax(est))]:g}; {comparison_text(c)}; {curve_text}"],
    )


def claim_high_power_tends_to_table(
    groups: list[ConditionGroup], arenas: list, main: str, agreement: dict | None = None
) -> Claim | None:
    """n above 3 tends to the table: the share of visited states in which LWR's greedy
    action equals the table's (:mod:`qlwr.study.agreement`) rises from n = 2 to the
    largest n measured, towards 1.

    Reproduced when the seed-level interval of agreement(largest n) - agreement(2) lies
    above 0 and that of agreement(largest n) above :data:`AGREEMENT_FLOOR`;
    contradicted when the difference's interval lies below 0.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.
    agreement
        ``{seed: {"powers": [...], "agreement": [...], "states": n}}``; None when not
        measured.

    Returns
    -------
    Claim or None
        None without an n above 3, in the evaluation or the agreement.
    """
    text = "n above 3 tends to the table (the greedy actions agree)"
    if not agreement:
        if not [n for n, _ in _powers(groups, main) if n > 3]:
            return None
        return Claim(
            text,
            NOT_JUDGED,
            "the share of visited states in which LWR's greedy action equals the table's "
            "is not measured by this run; steps to the first collision do not say whether "
            "the actions agree",
        )
    per_seed = {
        int(s): dict(zip(r["powers"], r["agreement"], strict=True)) for s, r in agreement.items()
    }
    powers = sorted(set.intersection(*(set(v) for v in per_seed.values())))
    high = [n for n in powers if n > 3]
    if not high or 2.0 not in powers:
        return Claim(text, NOT_JUDGED, "the agreement was not measured at n = 2 and n > 3")
    n_hi = high[-1]
    seeds = sorted(per_seed)
    diff = np.array([per_seed[s][n_hi] - per_seed[s][2.0] for s in seeds])
    top = np.array([per_seed[s][n_hi] for s in seeds])
    gen = np.random.default_rng(RNG_SEED)
    draws = gen.integers(0, len(seeds), (N_BOOT, len(seeds)))
    reason = too_few_seeds(len(seeds))
    c_diff = from_boot(
        f"n={n_hi:g}", "n=2", "agreement", diff.mean(), diff[draws].mean(axis=1), len(seeds), reason
    )
    c_top = from_boot(
        f"n={n_hi:g}", "", "agreement", top.mean(), top[draws].mean(axis=1), len(seeds), reason
    )
    lo_d, hi_d = c_diff.interval()
    lo_t, hi_t = c_top.interval()
    curve = ", ".join(f"n={n:g}: {np.mean([per_seed[s][n] for s in seeds]):.0%}" for n in powers)
    numbers = (
        f"agreement at n={n_hi:g} {top.mean():.1%} (95% CI {lo_t:.1%} to {hi_t:.1%}), minus "
        f"n=2: {diff.mean():+.1%} (95% CI {lo_d:+.1%} to {hi_d:+.1%}), {len(seeds)} seeds; " + curve
    )
    if reason is not None:
        return Claim(text, NOT_JUDGED, f"{reason}. {numbers}")
    low_n = powers[0]
    at_low = float(np.mean([per_seed[s][low_n] for s in seeds]))
    if low_n < 2.0 and at_low >= AGREEMENT_FLOOR:
        return Claim(
            text,
            NOT_JUDGED,
            f"the agreement is {at_low:.0%} already at n={low_n:g}: high at every n, it "
            f"does not tell the powers apart (judged by performance instead). {numbers}",
        )
    if hi_d < 0:
        return Claim(text, CONTRADICTED, f"the agreement falls as n grows. {numbers}")
    if lo_d > 0 and lo_t >= AGREEMENT_FLOOR:
        return Claim(
            text,
            REPRODUCED,
            f"the agreement rises and stays above {AGREEMENT_FLOOR:.0%}. {numbers}",
        )
    return Claim(text, NOT_SHOWN, f"the intervals do not show it. {numbers}")


def claim_high_power_equivalent_to_table(
    groups: list[ConditionGroup], arenas: list, main: str
) -> Claim | None:
    """n above 3 tends to the table, as performance: LWR at the largest n above 3 goes as
    far as the table, within a margin of :data:`NO_WORSE_MARGIN` of the table's
    restricted mean, in the main arena (stalls scored from their onset where the runs
    record it).

    Reproduced when the difference's 95% interval lies inside the margin on both sides
    (equivalence); contradicted when it lies wholly outside it; not shown otherwise.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim or None
        None without an n above 3 and the table in the main arena.
    """
    high = [(n, g) for n, g in _powers(groups, main) if n > 3]
    table = one(groups, controller="table", arena=main, train_arena=main)
    if not high or table is None:
        return None
    n_hi, lwr = high[-1]
    text = f"n above 3 tends to the table (n = {n_hi:g} goes as far, margin {NO_WORSE_MARGIN:.0%})"
    scoring = "stalls scored from their onset"
    try:
        a = sample_of(lwr, stalls_from_onset=True)
        b = sample_of(table, stalls_from_onset=True)
    except ValueError:
        a, b, scoring = sample_of(lwr), sample_of(table), "stalls censored (onsets not recorded)"
    c = compare(a, b, _cap(table, lwr), rng=RNG_SEED, cox=False)
    margin = NO_WORSE_MARGIN * c.rmst_b if math.isfinite(c.rmst_b) else math.nan
    numbers = (
        f"{main}, {scoring}: LWR n={n_hi:g} {fmt(c.rmst_a)} vs table {fmt(c.rmst_b)}, "
        f"difference {fmt(c.estimate)} (95% CI {fmt(c.low)} to {fmt(c.high)}, {c.seeds} seeds), "
        f"margin +-{fmt(margin)}"
    )
    if c.reason is not None:
        return Claim(text, NOT_JUDGED, f"{c.reason}. {numbers}")
    if -margin < c.low and c.high < margin:
        return Claim(text, REPRODUCED, f"the interval lies inside the margin. {numbers}")
    if c.high < -margin or c.low > margin:
        return Claim(text, CONTRADICTED, f"the interval lies outside the margin. {numbers}")
    return Claim(text, NOT_SHOWN, f"the interval reaches beyond the margin. {numbers}")


def claim_low_power_degrades(groups: list[ConditionGroup], arenas: list, main: str) -> Claim | None:
    """n below 1 degrades: the restricted mean of the smallest n below 1 minus that of
    n = 1 (or the smallest n in 1 to 2.5) is below 0.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim or None
        None without an n below 1 and one in 1 to 2.5.
    """
    curve = _powers(groups, main)
    low = [(n, g) for n, g in curve if n < 1]
    ref = [(n, g) for n, g in curve if 1 <= n <= 2.5]
    if not (low and ref):
        return None
    (n_lo, g_lo), (n_ref, g_ref) = low[0], ref[0]
    c = compare(sample_of(g_lo), sample_of(g_ref), _cap(g_lo, g_ref), rng=RNG_SEED)
    verdict = judge([c], -1)
    return _claim(
        "n below 1 degrades",
        verdict,
        [f"n={n_lo:g} {fmt(c.rmst_a)} vs n={n_ref:g} {fmt(c.rmst_b)}: {comparison_text(c)}"],
    )


def _in_range(text: str, g: ConditionGroup, low: float, high: float, unit_note: str) -> Claim:
    """A claim that a condition's restricted mean lies in ``[low, high)``: reproduced
    when its interval does, contradicted when the interval lies wholly outside."""
    s = sample_of(g)
    reason = seeds_reason(s)
    try:
        (est,), (boot,) = bootstrap_rmst([[s]], _cap(g), rng=RNG_SEED)
    except ValueError as exc:
        return Claim(text, NOT_JUDGED, str(exc))
    c = from_boot(s.label, "", "steps", est[0], boot[:, 0], s.n_seeds, runs=s.n_runs)
    lo, hi = c.interval()
    lo, hi = max(lo, 0.0), min(hi, float(_cap(g) or hi))  # a restricted mean lies in [0, cap]
    numbers = f"{fmt(est[0])} steps (95% CI {fmt(lo)} to {fmt(hi)}; {unit_note})"
    if reason is not None:
        return Claim(text, NOT_JUDGED, f"{reason}. {numbers}")
    if lo >= low and hi < high:
        return Claim(text, REPRODUCED, f"the interval lies in {fmt(low)}-{fmt(high)}. {numbers}")
    if hi < low or lo >= high:
        return Claim(
            text, CONTRADICTED, f"the interval lies outside {fmt(low)}-{fmt(high)}. {numbers}"
        )
    return Claim(text, NOT_SHOWN, f"the interval straddles {fmt(low)}-{fmt(high)}. {numbers}")


def claim_nn_hundreds(groups: list[ConditionGroup], arenas: list, main: str) -> Claim | None:
    """The neural network (rule of thumb) manages hundreds of steps, [100, 1,000).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim or None
        None unless the rule-of-thumb network ran.
    """
    nn = one(groups, controller="nn", arena=main, train_arena=main, size="rule_of_thumb")
    if nn is None:
        return None
    text = "the neural network manages hundreds of steps"
    bad = nn.unconverged_seeds()
    # A network whose fit stopped at its iteration limit is not the network the claim is
    # about: it is left out, and the claim is judged on the converged fits only.
    kept = replace(nn, seeds={s: r for s, r in nn.seeds.items() if s not in bad})
    per_seed = ", ".join(
        f"seed {s}: {fmt(float(np.mean(r.steps)))}" for s, r in sorted(kept.seeds.items())
    )
    note = ""
    if bad:
        fits = "that network's fit" if len(bad) == 1 else "those networks' fits"
        limit = "its" if len(bad) == 1 else "their"
        note = (
            f". **NOT CONVERGED on {seeds_text(bad)}**: {fits} stopped at {limit} iteration "
            "limit and are left out"
        )
    if too_few_seeds(len(kept.seeds)) is not None:
        return Claim(
            text,
            NOT_JUDGED,
            f"{len(kept.seeds)} of {len(nn.seeds)} networks converged; "
            f"{too_few_seeds(len(kept.seeds))}{note}",
        )
    claim = _in_range(text, kept, 100, 1000, f"{len(kept.seeds)} converged seeds; {per_seed}")
    claim.evidence += note
    return claim


def claim_random_thousands(groups: list[ConditionGroup], arenas: list, main: str) -> Claim | None:
    """A random controller manages thousands of steps, [1,000, 10,000).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim or None
        None unless the random controller ran.
    """
    rnd = one(groups, controller="random", arena=main)
    if rnd is None:
        return None
    n = sum(len(r.steps) for r in rnd.seeds.values())
    return _in_range(
        "a random controller manages thousands of steps",
        rnd,
        1000,
        10000,
        f"{n} runs; no training seed, so the runs are the unit",
    )


def near_corner_fraction(arena, xy: np.ndarray, dist_m: float = 0.1) -> tuple[np.ndarray, float]:
    """Which contacts lie near a corner, against how much of the wall does.

    Returns
    -------
    near, base
        Per collision position (the wall point nearest the robot's centre), whether it
        lies within ``dist_m`` of a polygon vertex; and the fraction of the total wall
        length within ``dist_m`` of a vertex, which contacts spread uniformly along the
        walls would give.
    """
    verts = np.vstack([arena.wall, *arena.obstacles])
    seg = arena.segments
    s = np.linspace(0.0, 1.0, 400)
    pts = seg[:, None, :2] + s[None, :, None] * (seg[:, None, 2:] - seg[:, None, :2])
    lengths = np.repeat(np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]), s.size)
    dv = np.min(np.linalg.norm(pts.reshape(-1, 1, 2) - verts[None], axis=-1), axis=1)
    base = float(lengths[dv < dist_m].sum() / lengths.sum())
    if not len(xy):
        return np.zeros(0, bool), base
    a, e = seg[None, :, :2], seg[None, :, 2:] - seg[None, :, :2]
    w = xy[:, None, :] - a
    t = np.clip((w * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-300), 0.0, 1.0)
    foot = a + t[..., None] * e
    nearest = np.argmin(np.linalg.norm(xy[:, None, :] - foot, axis=-1), axis=1)
    contact = foot[np.arange(len(xy)), nearest]
    d = np.min(np.linalg.norm(contact[:, None, :] - verts[None, :, :], axis=-1), axis=1)
    return d < dist_m, base


def _corner_member(arena, table: ConditionGroup) -> tuple[Comparison, float, float] | None:
    """Near-corner share minus 1.5 x the uniform share, bootstrapped over seeds and
    contacts."""
    flags = {}
    for s, r in sorted(table.seeds.items()):
        xy = r.collision_xy[np.isfinite(r.collision_xy[:, 0])]
        flags[s], base = near_corner_fraction(arena, xy)
    flags = {s: f for s, f in flags.items() if len(f)}
    if not flags or base <= 0:
        return None
    pooled = np.concatenate(list(flags.values()))
    frac = float(pooled.mean())
    gen = np.random.default_rng(RNG_SEED)
    keys = list(flags)
    boot = np.empty(N_BOOT)
    for i in range(N_BOOT):
        drawn = [flags[keys[j]] for j in gen.integers(0, len(keys), len(keys))]
        boot[i] = np.mean(np.concatenate([f[gen.integers(0, len(f), len(f))] for f in drawn]))
    n_seeds = sum(1 for s in flags if s != NO_SEED)
    reason = too_few_seeds(n_seeds)
    c = from_boot(
        "near-corner share",
        "1.5 x uniform",
        "contacts",
        frac - 1.5 * base,
        boot - 1.5 * base,
        n_seeds,
        reason,
        len(pooled),
    )
    return c, frac, base


def claim_collisions_at_corners(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """Collisions happen at corners: the Q-table's contacts lie within 10 cm of a vertex
    at 1.5 times or more the rate of contacts spread uniformly along the walls, in
    every arena (Holm across arenas).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim
    """
    members, found = [], []
    for arena in arenas:
        table = one(groups, controller="table", arena=arena.name, train_arena=main)
        got = None if table is None else _corner_member(arena, table)
        if got is not None:
            members.append(got[0])
            found.append((arena.name, *got))
    verdict = judge(members, +1)
    parts = []
    for (name, c, frac, base), level in zip(found, verdict.levels, strict=True):
        lo, hi = c.interval(level)
        parts.append(
            f"{name}: {frac:.0%} of Q-table contacts within 10 cm of a corner, "
            f"{frac / base:.1f}x the {base:.0%} of wall length there (share minus 1.5x: "
            f"{c.estimate:+.2f}, {level_text(level)} CI {lo:+.2f} to {hi:+.2f}, "
            f"{c.seeds} seeds)"
        )
    return _claim(
        "collisions happen at corners (contacts near a vertex at 1.5x or more "
        "the rate of uniform contacts)",
        verdict,
        parts,
    )


def claim_other_arenas_no_worse(
    groups: list[ConditionGroup], arenas: list, main: str
) -> Claim | None:
    """The other arenas do no worse than the main one (LWR n = 2, tables from the main
    arena): non-inferiority with a margin of :data:`NO_WORSE_MARGIN` of the main
    arena's restricted mean, the seeds drawn together, the start poses apart.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`claim_lwr_beats_table`.

    Returns
    -------
    Claim or None
        None without LWR n = 2 in the main arena and another.
    """
    ref = lwr_group(groups, main, main, 2.0)
    members: list[Comparison] = []
    nulls: list[float] = []
    names: list[str] = []
    for arena in arenas[1:]:
        g = lwr_group(groups, arena.name, main, 2.0)
        if g is None or ref is None:
            continue
        c = compare(
            replace(sample_of(g), label=arena.name),
            replace(sample_of(ref), label=main),
            _cap(g, ref),
            rng=RNG_SEED,
            paired=False,
            cox=False,
        )
        members.append(c)
        nulls.append(-NO_WORSE_MARGIN * c.rmst_b if math.isfinite(c.rmst_b) else 0.0)
        names.append(arena.name)
    if not members:
        return None
    verdict = judge(members, +1, null=nulls, against=nulls)
    parts = [
        f"{n}: {fmt(c.rmst_a)} vs {main}: {fmt(c.rmst_b)}, "
        f"{comparison_text(c, '', lv, reason=False)}"
        for n, c, lv in zip(names, members, verdict.levels, strict=True)
    ]
    return _claim(
        f"the other arenas do no worse than {main} (LWR n = 2, table from {main}; margin "
        f"{NO_WORSE_MARGIN:.0%})",
        verdict,
        parts,
    )


ClaimCheck = Callable[[list[ConditionGroup], list, str], Claim | None]
"""A claim's check: ``(groups, arenas, main) -> Claim``, or None when nothing measured
bears on it."""

CLAIMS: tuple[ClaimCheck, ...] = (
    claim_lwr_beats_table,
    claim_lwr_beats_table_in_metres,
    claim_lwr_beats_table_stalls_failing,
    claim_lwr_beats_table_stalls_from_onset,
    claim_best_power,
    claim_high_power_tends_to_table,
    claim_high_power_equivalent_to_table,
    claim_low_power_degrades,
    claim_nn_hundreds,
    claim_random_thousands,
    claim_collisions_at_corners,
    claim_other_arenas_no_worse,
)
"""The thesis' claims in the order of the report."""


def evaluate_claims(
    groups: list[ConditionGroup], arenas: list, main: str, agreement: dict | None = None
) -> list[Claim]:
    """Check each of the thesis' claims (:data:`CLAIMS`) against the measurements.

    Parameters
    ----------
    groups
        The store's conditions (:func:`~qlwr.experiments.results.load_groups`).
    arenas
        The arenas evaluated, the main one first.
    main
        Name of the main arena, where the Q-tables were learned.
    agreement
        The action agreement per seed (:func:`qlwr.study.agreement.action_agreement`),
        for :func:`claim_high_power_tends_to_table`; None when not measured.

    Returns
    -------
    list of Claim
        One per claim that the measurements bear on, in the order of :data:`CLAIMS`.
    """
    out = []
    for check in CLAIMS:
        if check is claim_high_power_tends_to_table:
            c = claim_high_power_tends_to_table(groups, arenas, main, agreement)
        else:
            c = check(groups, arenas, main)
        if c is not None:
            out.append(c)
    return out


def verdict_of(oks: list[bool | None]) -> str:
    """The verdict of a claim judged part by part without intervals (the mechanism's
    switch points): ``reproduced`` if every part holds, ``not shown`` if some part
    fails, ``not judged`` when nothing could be judged or some part could not."""
    if any(ok is False for ok in oks):
        return NOT_SHOWN
    if oks and all(ok is True for ok in oks):
        return REPRODUCED
    return NOT_JUDGED
