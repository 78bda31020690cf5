"""Assemble ``report.md`` and ``figures/*.png`` from a results store."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.experiments import figures, stats
from qlwr.experiments.results import ConditionGroup, find, load_groups
from qlwr.experiments.store import ResultsStore
from qlwr.study.acceptance import MAX_STALLED, MAX_STUCK, MIN_COVERAGE, accepted, judged_better


@dataclass
class Claim:
    """One of the thesis' claims with what we measured."""

    text: str
    verdict: str  # "reproduced", "not reproduced" or "inconclusive"
    evidence: str


def _fmt(x: float) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def summarize_group(g: ConditionGroup, rng) -> dict[str, Any]:
    """Mean, median, hierarchical-bootstrap CI and censored fraction of a group."""
    steps, cens = g.all_steps()
    by_seed = [s for s in g.steps_by_seed() if len(s)]
    if len(by_seed) > 1:
        est, lo, hi = stats.bootstrap_ci(by_seed, n_boot=2000, rng=rng)
    elif by_seed:
        est, lo, hi = stats.bootstrap_ci_flat(by_seed[0], n_boot=2000, rng=rng)
    else:
        est = lo = hi = float("nan")
    summary = stats.summarize(steps, cens) if len(steps) else {}
    metres, _ = g.all_metres()
    return {
        "label": g.label,
        "n": len(steps),
        "seeds": len(by_seed),
        "mean": float(est),
        "lo": float(lo),
        "hi": float(hi),
        "median": float(summary.get("median", float("nan"))),
        "censored": float(summary.get("censored_fraction", float("nan"))),
        "metres": float(np.mean(metres)) if len(metres) else float("nan"),
        "stalled": g.stalled_fraction(),
    }


def paired_vs(
    a: ConditionGroup, b: ConditionGroup, measure: str = "steps"
) -> dict[str, Any] | None:
    """Paired test of ``a`` against ``b`` over runs with the same seed and run index,
    on ``measure`` (``"steps"`` or ``"metres"`` to the first collision)."""
    xa, xb = [], []
    for seed in sorted(set(a.seeds) & set(b.seeds) or ({-1} & set(a.seeds))):
        ra, rb = a.seeds.get(seed), b.seeds.get(seed, b.seeds.get(-1))
        if ra is None or rb is None:
            continue
        _, ia, ib = np.intersect1d(ra.run_index, rb.run_index, return_indices=True)
        xa.append(getattr(ra, measure)[ia])
        xb.append(getattr(rb, measure)[ib])
    if not xa or sum(len(x) for x in xa) < 5:
        return None
    if not all(np.isfinite(x).all() for x in xa + xb):
        return None  # a store written before metres were recorded
    return stats.paired_test(np.concatenate(xa), np.concatenate(xb))


def _one(groups, **kw) -> ConditionGroup | None:
    found = [g for g in find(groups, **kw) if g.experiment != "recovery"]
    return found[0] if found else None


def _lwr(groups, arena, train_arena, power, degree=0) -> ConditionGroup | None:
    for g in find(groups, controller="lwr", arena=arena, train_arena=train_arena):
        if g.experiment == "recovery" or g.kernel != "inverse_distance":
            continue
        if g.degree == degree and g.power is not None and abs(g.power - power) < 1e-9:
            return g
    return None


def _arena_table(groups, arena: str, train_arena: str, rng) -> tuple[list[str], list[dict]]:
    rows_out: list[dict] = []
    table = _one(groups, controller="table", arena=arena, train_arena=train_arena)
    chosen = [g for g in groups if g.arena == arena and g.experiment != "recovery"]
    chosen = [g for g in chosen if g.train_arena in (None, train_arena)]
    order = {"random": 0, "forward": 1, "table": 2, "nn": 3, "knn": 4, "kernel": 5, "lwr": 6}
    chosen.sort(
        key=lambda g: (
            order.get(g.controller, 9),
            g.kernel or "",
            g.degree or 0,
            g.power or 0,
            str(g.params),
        )
    )
    lines = [
        "| controller | runs | seeds | mean steps | 95% CI | median | censored | stalled "
        "| mean metres | vs Q-table (paired, steps) |",
        "| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for g in chosen:
        s = summarize_group(g, rng)
        test = "" if table is None or g is table else _paired_text(paired_vs(g, table))
        lines.append(
            f"| {s['label']} | {s['n']} | {s['seeds']} | {_fmt(s['mean'])} | "
            f"{_fmt(s['lo'])} to {_fmt(s['hi'])} | {_fmt(s['median'])} | "
            f"{s['censored']:.0%} | {_pct(s['stalled'])} | {_fmt(s['metres'])} | {test} |"
        )
        rows_out.append({**s, "group": g})
    return lines, rows_out


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.0%}"


def _paired_text(t: dict | None, unit: str = "") -> str:
    if t is None:
        return "n/a"
    d = t["median_difference"]
    diff = f"{d:+,.0f}" if abs(d) >= 100 or not unit else f"{d:+.3g}"
    return f"median diff {diff}{unit}, Wilcoxon p = {t['p_value']:.2g}"


def _near_corner_fraction(arena, xy: np.ndarray, dist_m: float = 0.1) -> tuple[float, float]:
    """Where the robot touched the wall at its collisions, against where it could have.

    Returns the fraction of contact points (the wall point nearest the robot's centre
    at each collision) within ``dist_m`` of a polygon vertex, and the fraction of the
    total wall length within ``dist_m`` of a vertex, which is what contacts spread
    uniformly along the walls would give.
    """
    if not len(xy):
        return float("nan"), float("nan")
    verts = np.vstack([arena.wall, *arena.obstacles])
    seg = arena.segments
    a, e = seg[None, :, :2], seg[None, :, 2:] - seg[None, :, :2]
    w = xy[:, None, :] - a
    t = np.clip((w * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-300), 0.0, 1.0)
    foot = a + t[..., None] * e
    nearest = np.argmin(np.linalg.norm(xy[:, None, :] - foot, axis=-1), axis=1)
    contact = foot[np.arange(len(xy)), nearest]
    d = np.min(np.linalg.norm(contact[:, None, :] - verts[None, :, :], axis=-1), axis=1)
    s = np.linspace(0.0, 1.0, 400)
    pts = seg[:, None, :2] + s[None, :, None] * (seg[:, None, 2:] - seg[:, None, :2])
    lengths = np.repeat(np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1]), s.size)
    dv = np.min(np.linalg.norm(pts.reshape(-1, 1, 2) - verts[None], axis=-1), axis=1)
    return float(np.mean(d < dist_m)), float(lengths[dv < dist_m].sum() / lengths.sum())


def _mean_of(g: ConditionGroup | None, measure: str = "steps") -> float:
    """The point estimate of :func:`summarize_group`: the mean of all runs pooled (no
    resampling needed for a verdict)."""
    if g is None:
        return float("nan")
    x, _ = g.all_steps() if measure == "steps" else g.all_metres()
    return float(x.mean()) if len(x) else float("nan")


def _lwr_beats_table(
    groups: list[ConditionGroup], arenas: list, main: str, measure: str, unit: str
) -> Claim:
    # A comparison in which either controller stalls in more than MAX_STALLED of its
    # runs is judged on neither measure: in steps both "survive" by not moving, and an
    # advance-retreat loop piles up metres (a centimetre forward, a centimetre back)
    # while going nowhere.
    parts, ok = [], []
    for arena in arenas:
        table = _one(groups, controller="table", arena=arena.name, train_arena=main)
        lwr = _lwr(groups, arena.name, main, 2.0)
        if table is None or lwr is None:
            continue
        t = paired_vs(lwr, table, measure)
        if t is None:
            continue
        mt, ml = _mean_of(table, measure), _mean_of(lwr, measure)
        stalls = max(table.stalled_fraction(), lwr.stalled_fraction())
        better = judged_better(ml, mt, t, stalls)
        ok.append(better)
        note = "" if better is not None else f", not judged: {stalls:.0%} of runs stall"
        parts.append(
            f"{arena.name}: LWR n=2 {_fmt(ml)}{unit} vs table {_fmt(mt)}{unit} "
            f"({_paired_text(t, unit)}{note})"
        )
    text = "LWR (n = 2) beats the Q-table in every arena"
    if measure == "metres":
        text += ", in metres travelled before the first collision"
    return Claim(text, _verdict(ok), "; ".join(parts))


def claim_lwr_beats_table(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """LWR (n = 2) beats the Q-table in every arena, in steps (the thesis' measure).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim
    """
    return _lwr_beats_table(groups, arenas, main, "steps", "")


def claim_lwr_beats_table_in_metres(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """LWR (n = 2) beats the Q-table in every arena, in metres before the first collision
    (which a robot turning in place cannot win).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim
    """
    return _lwr_beats_table(groups, arenas, main, "metres", " m")


def _power_curve(groups: list[ConditionGroup], main: str) -> list[tuple[float, float]]:
    """``(n, mean steps)`` of LWR (degree 0, 1/distance**n) in the main arena, by n."""
    curve = []
    for g in find(groups, controller="lwr", arena=main, train_arena=main):
        if g.experiment != "recovery" and g.kernel == "inverse_distance" and g.degree == 0:
            curve.append((g.power, _mean_of(g)))
    curve.sort()
    return curve


def claim_best_power(groups: list[ConditionGroup], arenas: list, main: str) -> Claim | None:
    """The best power n lies in 1.5 to 2.5 (in the main arena).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim or None
        None if no power was measured.
    """
    curve = _power_curve(groups, main)
    if not curve:
        return None
    ns, ms = np.array(curve).T
    best = float(ns[int(np.nanargmax(ms))])
    return Claim(
        "the best power n lies in 1.5 to 2.5",
        _verdict([1.5 <= best <= 2.5]),
        f"best n = {best:g} ({_fmt(float(np.nanmax(ms)))} steps); "
        + ", ".join(f"n={n:g}: {_fmt(m)}" for n, m in curve),
    )


def claim_high_power_tends_to_table(
    groups: list[ConditionGroup], arenas: list, main: str
) -> Claim | None:
    """n above 3 tends to the table: the largest n is nearer the table than the best of
    1.5 to 2.5.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim or None
        None without an n above 3, an n in 1.5 to 2.5 or a table result.
    """
    curve = _power_curve(groups, main)
    table_mean = _mean_of(_one(groups, controller="table", arena=main, train_arena=main))
    high = [(n, m) for n, m in curve if n > 3]
    mid = [(n, m) for n, m in curve if 1.5 <= n <= 2.5]
    if not (high and mid and math.isfinite(table_mean)):
        return None
    n_hi, m_hi = high[-1]
    m_mid = max(m for _, m in mid)
    closer = abs(m_hi - table_mean) < abs(m_mid - table_mean)
    return Claim(
        "n above 3 tends to the table",
        _verdict([closer]),
        f"n={n_hi:g}: {_fmt(m_hi)}, best of 1.5-2.5: {_fmt(m_mid)}, table: {_fmt(table_mean)}",
    )


def claim_low_power_degrades(groups: list[ConditionGroup], arenas: list, main: str) -> Claim | None:
    """n below 1 degrades: the smallest n does worse than every n in 1 to 2.5.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim or None
        None without an n below 1 and one in 1 to 2.5.
    """
    curve = _power_curve(groups, main)
    low = [(n, m) for n, m in curve if n < 1]
    ref = [(n, m) for n, m in curve if 1 <= n <= 2.5]
    if not (low and ref):
        return None
    n_lo, m_lo = low[0]
    degrade = m_lo < min(m for _, m in ref)
    return Claim(
        "n below 1 degrades",
        _verdict([degrade]),
        f"n={n_lo:g}: {_fmt(m_lo)} vs " + ", ".join(f"n={n:g}: {_fmt(m)}" for n, m in ref),
    )


def claim_nn_hundreds_random_thousands(
    groups: list[ConditionGroup], arenas: list, main: str
) -> Claim | None:
    """The neural network manages hundreds of steps, a random controller thousands.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim or None
        None unless both the rule-of-thumb network and the random controller ran.
    """
    nn = _one(groups, controller="nn", arena=main, train_arena=main, size="rule_of_thumb")
    rnd = _one(groups, controller="random", arena=main)
    if nn is None or rnd is None:
        return None
    m_nn, m_rnd = _mean_of(nn), _mean_of(rnd)
    return Claim(
        "the neural network manages hundreds of steps, a random controller thousands",
        _verdict([100 <= m_nn < 1000, 1000 <= m_rnd < 10000]),
        f"NN (rule of thumb): {_fmt(m_nn)}; random: {_fmt(m_rnd)}",
    )


def claim_collisions_at_corners(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """Collisions happen at corners: the Q-table's contacts lie within 10 cm of a vertex
    at 1.5 times or more the rate of contacts spread uniformly along the walls.

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim
    """
    parts, ok = [], []
    for arena in arenas:
        table = _one(groups, controller="table", arena=arena.name, train_arena=main)
        if table is None:
            continue
        frac, base = _near_corner_fraction(arena, table.collisions())
        if math.isfinite(frac) and base > 0:
            ok.append(frac >= 1.5 * base)
            parts.append(
                f"{arena.name}: {frac:.0%} of Q-table contacts within 10 cm of a corner, "
                f"{frac / base:.1f}x the {base:.0%} of wall length there"
            )
    return Claim(
        "collisions happen at corners (contacts near a vertex at 1.5x or more "
        "the rate of uniform contacts)",
        _verdict(ok),
        "; ".join(parts),
    )


def claim_other_arenas_no_worse(groups: list[ConditionGroup], arenas: list, main: str) -> Claim:
    """The other arenas do no worse than the main one (LWR n = 2, table from the main
    arena).

    Parameters
    ----------
    groups, arenas, main
        As for :func:`evaluate_claims`.

    Returns
    -------
    Claim
    """
    main_lwr = _mean_of(_lwr(groups, main, main, 2.0))
    parts, ok = [], []
    for arena in arenas[1:]:
        m = _mean_of(_lwr(groups, arena.name, main, 2.0))
        if math.isfinite(m) and math.isfinite(main_lwr):
            ok.append(m >= main_lwr)
            parts.append(f"{arena.name}: {_fmt(m)} vs {main}: {_fmt(main_lwr)}")
    return Claim(
        "the other arenas do no worse than arena1 (LWR n = 2, table from arena1)",
        _verdict(ok),
        "; ".join(parts),
    )


ClaimCheck = Callable[[list[ConditionGroup], list, str], Claim | None]
"""A claim's check: ``(groups, arenas, main) -> Claim``, or None when nothing measured
bears on it."""

CLAIMS: tuple[ClaimCheck, ...] = (
    claim_lwr_beats_table,
    claim_lwr_beats_table_in_metres,
    claim_best_power,
    claim_high_power_tends_to_table,
    claim_low_power_degrades,
    claim_nn_hundreds_random_thousands,
    claim_collisions_at_corners,
    claim_other_arenas_no_worse,
)
"""The thesis' claims in the order of the report."""


def evaluate_claims(groups: list[ConditionGroup], arenas: list, main: str) -> list[Claim]:
    """Check each of the thesis' claims (:data:`CLAIMS`) against the measurements.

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
    list of Claim
        One per claim that the measurements bear on, in the order of :data:`CLAIMS`.
    """
    claims = (check(groups, arenas, main) for check in CLAIMS)
    return [c for c in claims if c is not None]


def _verdict(oks: list[bool | None]) -> str:
    """``not reproduced`` if any part fails, ``reproduced`` if every part holds,
    else (no parts, or parts that could not be judged) ``inconclusive``."""
    if any(ok is False for ok in oks):
        return "not reproduced"
    if oks and all(ok is True for ok in oks):
        return "reproduced"
    return "inconclusive"


def _recovery_lines(groups: list[ConditionGroup]) -> list[str]:
    rec = [g for g in groups if g.experiment == "recovery" and g.metrics]
    if not rec:
        return []
    lines = [
        "| arena | controller | seeds | collisions / 10k steps | stuck windows "
        "| coverage of reachable area |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    rec.sort(key=lambda g: (g.arena, g.controller))
    for g in rec:
        avg = functools.partial(_recovery_mean, g)
        lines.append(
            f"| {g.arena} | {g.label} | {len(g.metrics)} | {avg('collisions_per_10k'):.1f} | "
            f"{avg('stuck_windows'):.1f} | {avg('coverage_fraction'):.0%} |"
        )
    return lines


def _recovery_mean(g: ConditionGroup | None, name: str) -> float:
    if g is None:
        return float("nan")
    vals = [m[name] for m in g.metrics.values() if name in m]
    return float(np.mean(vals)) if vals else float("nan")


def acceptance_rows(groups: list[ConditionGroup], arenas: list, main: str) -> list[dict]:
    """Per arena, the thesis' acceptance measures (4.1) of the table and LWR n = 2."""
    out = []
    for arena in arenas:
        row: dict[str, Any] = {"arena": arena.name}
        for key, rec_kw, fc in (
            (
                "table",
                {"controller": "table"},
                _one(groups, controller="table", arena=arena.name, train_arena=main),
            ),
            ("lwr", {"controller": "lwr", "power": 2.0}, _lwr(groups, arena.name, main, 2.0)),
        ):
            rec = [
                g for g in find(groups, arena=arena.name, **rec_kw) if g.experiment == "recovery"
            ]
            r = rec[0] if rec else None
            row[key] = {
                "coverage": _recovery_mean(r, "coverage_fraction"),
                "stuck_fraction": _recovery_mean(r, "stuck_fraction"),
                "collisions_per_10k": _recovery_mean(r, "collisions_per_10k"),
                "stalled_fraction": fc.stalled_fraction() if fc is not None else float("nan"),
            }
        measured = all(math.isfinite(v) for k in ("table", "lwr") for v in row[k].values())
        row["accepted"] = accepted(row["table"], row["lwr"]) if measured else None
        out.append(row)
    return out


def _acceptance_lines(rows: list[dict]) -> list[str]:
    lines = [
        "| arena | controller | coverage | stuck windows | collisions / 10k steps "
        "| stalled first-collision runs | accepted |",
        "| --- | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for row in rows:
        verdict = {True: "**yes**", False: "**no**", None: "n/a"}[row["accepted"]]
        for key, label in (("table", "Q-table"), ("lwr", "LWR n=2")):
            m = row[key]
            lines.append(
                f"| {row['arena']} | {label} | {_pct(m['coverage'])} | "
                f"{_pct(m['stuck_fraction'])} | {_fmt(m['collisions_per_10k'])} | "
                f"{_pct(m['stalled_fraction'])} | {verdict if key == 'lwr' else ''} |"
            )
    return lines


def _sensitivity_lines(results: dict[str, Any] | None) -> list[str]:
    """The sensitivity stage's table if it ran, else where to get it."""
    from qlwr.study.sensitivity import sensitivity_lines

    if results is None:
        return [
            "Not run here (`qlwr reproduce --sensitivity` adds it: each choice of the "
            "configuration study put back to the thesis' value, retrained, re-judged). The "
            "project's own measurement is in `docs/configuration.md`."
        ]
    return [
        "Each variant is the preset with one group of settings as in the thesis, "
        "retrained in arena1 and judged there (acceptance, and LWR n = 2 against the "
        "table paired over the same start poses).",
        "",
        *sensitivity_lines(results),
    ]


def _read_json(path: Path) -> Any:
    """A JSON file of the run folder, or None when it is not there."""
    import json

    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(
            f"{path}: not readable as JSON ({exc}); expected a file qlwr wrote"
        ) from None


def folder_results(folder: str | Path) -> dict[str, Any]:
    """What the report reads from a run folder besides its store.

    Parameters
    ----------
    folder
        The folder of the results store (a reproduction's ``--out``).

    Returns
    -------
    dict
        ``mechanism``: the content of ``mechanism.json`` (5.6), ``sensitivity``: that
        of ``sensitivity/sensitivity.json``, ``extended``: that of ``extended.json``
        (``--extended``); each None when the stage did not run.
    """
    from qlwr.experiments.extended import EXTENDED_FILE
    from qlwr.study.mechanism import MECHANISM_FILE
    from qlwr.study.sensitivity import SENSITIVITY_FILE

    folder = Path(folder)
    return {
        "mechanism": _read_json(folder / MECHANISM_FILE),
        "sensitivity": _read_json(folder / "sensitivity" / SENSITIVITY_FILE),
        "extended": _read_json(folder / EXTENDED_FILE),
    }


def saved_report_context(folder: str | Path, sweep_id: str) -> dict[str, Any]:
    """The notes and run figures a reproduction gave its report, from its ``run.json``.

    ``qlwr report`` uses them to render the same report the reproduction wrote, and
    an export carries them so that its report is that one too.

    Returns
    -------
    dict
        ``notes`` (list of str) and ``figures`` (``{title: file name}`` of the figures
        drawn from the trained tables, in ``figures/``); empty without a ``run.json``
        of this sweep.
    """
    from qlwr.experiments.reproduce import RUN_FILE

    record = _read_json(Path(folder) / RUN_FILE)
    if not isinstance(record, dict) or record.get("sweep_id") != sweep_id:
        return {"notes": [], "figures": {}}
    report = record.get("report") or {}
    return {"notes": list(report.get("notes", [])), "figures": dict(report.get("figures", {}))}


def mechanism_claim(result: dict[str, Any]) -> Claim:
    """ "LWR turns away earlier than the table" (5.6), from the switch points."""
    from qlwr.study.mechanism import earlier_than_table

    lwr = "LWR n=2 (centroids)"
    oks = earlier_than_table(result, lwr)
    parts = [
        f"{line}: LWR {_fmt(row[lwr])} vs table {_fmt(row['table'])}"
        for line, row in result["switch_points"].items()
    ]
    n_yes = sum(ok is True for ok in oks)
    n_judged = sum(ok is not None for ok in oks)
    t, w = result["turns"]["table"], result["turns"][lwr]
    behaviour = (
        f"in runs, median larger front reading when turning away: LWR "
        f"{_fmt(w['median_front_reading_at_turn'])} vs table "
        f"{_fmt(t['median_front_reading_at_turn'])}, gap to the wall "
        f"{_fmt(100 * w['median_gap_at_turn_m'])} vs {_fmt(100 * t['median_gap_at_turn_m'])} cm"
    )
    return Claim(
        "LWR turns away earlier than the table (boundary smoothing, 5.6): the reading at "
        "which the greedy action leaves forward, along lines through input space",
        _verdict(oks),
        f"earlier on {n_yes} of {n_judged} lines; " + "; ".join(parts) + f"; {behaviour}",
    )


def _mechanism_lines(result: dict[str, Any]) -> list[str]:
    names = list(next(iter(result["switch_points"].values())))
    thr = ", ".join(f"{v:g}" for v in result["thresholds"][0])
    lines = [
        "The reading (IR counts) at which the greedy action first stops being forward, "
        "along lines through input space (the named readings rise together from 0 to 255, "
        f"the others stay at 0 unless a wall alongside reads 60, no switch pressed; "
        f"thresholds {thr}). n/a: forward never wins, or never loses.",
        "",
        "| line | " + " | ".join(names) + " |",
        "| --- | " + " | ".join("---:" for _ in names) + " |",
    ]
    for line, row in result["switch_points"].items():
        lines.append(f"| {line} | " + " | ".join(_fmt(row[n]) for n in names) + " |")
    lines += [
        "",
        f"The same controllers to the first collision ({result['runs']} start poses, cap "
        f"{result['max_steps']:,} steps, one table):",
        "",
        "| controller | mean steps | mean metres | stalled |",
        "| --- | ---: | ---: | ---: |",
    ]
    for name, r in result["first_collision"].items():
        lines.append(
            f"| {name} | {_fmt(r['mean_steps'])} | {_fmt(r['mean_metres'])} | "
            f"{_pct(r['stalled_fraction'])} |"
        )
    lines += [
        "",
        "Where the robot actually turns (runs through collisions): the larger front "
        "reading and the gap between body and wall at each step that turns after driving "
        "forward, and at the step before each collision.",
        "",
        "| controller | turns | front reading at turn: median (quartiles) | gap at turn (cm): "
        "median (quartiles) | collisions | median front reading before collision "
        "| median gap before (cm) |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, t in result["turns"].items():
        reading = (
            f"{_fmt(t['median_front_reading_at_turn'])} ({_fmt(t['q25_front_reading_at_turn'])}"
            f" to {_fmt(t['q75_front_reading_at_turn'])})"
        )
        gap = (
            f"{_fmt(100 * t['median_gap_at_turn_m'])} ({_fmt(100 * t['q25_gap_at_turn_m'])} to "
            f"{_fmt(100 * t['q75_gap_at_turn_m'])})"
        )
        lines.append(
            f"| {name} | {_fmt(t['turns'])} | {reading} | {gap} | {_fmt(t['collisions'])} | "
            f"{_fmt(t['median_front_reading_before_collision'])} | "
            f"{_fmt(100 * t['median_gap_before_collision_m'])} |"
        )
    return lines


@dataclass
class ReportInputs:
    """Everything a report is rendered from: one sweep's records and what came with it.

    Built from a results store and its folder (:func:`inputs_from_store`) or from an
    export (:func:`inputs_from_export`); the same inputs render the same report.
    """

    store_file: str
    """File name of the results store, quoted in the report's first line."""
    sweep_id: str
    sweep: dict[str, Any]
    """The sweep's record (``config``, ``code_version``, ``created``...)."""
    groups: list[ConditionGroup]
    arena_names: list[str]
    """The arenas as the protocol names them (names or files), main arena first."""
    arenas: list[Any]
    """Those arenas loaded (:class:`qlwr.sim.arena.Arena`), in the same order."""
    mechanism: dict[str, Any] | None = None
    sensitivity: dict[str, Any] | None = None
    extended: dict[str, Any] | None = None
    """The ``--extended`` stage's result (:func:`qlwr.experiments.extended.extended_result`)."""
    notes: list[str] = field(default_factory=list)
    extra_figures: dict[str, str] = field(default_factory=dict)
    """``{title: file name}`` of figures drawn elsewhere (from the trained tables)."""
    figure_source: Path | None = None
    """Folder whose ``figures/`` holds :attr:`extra_figures`, copied when rendering
    into another folder."""


def _arena_names(config: dict[str, Any], groups: list[ConditionGroup]) -> list[str]:
    return list(config.get("arenas") or sorted({g.arena for g in groups}))


def inputs_from_store(
    store_path: str | Path,
    sweep_id: str,
    extra_figures: dict | None = None,
    notes: list[str] | None = None,
) -> ReportInputs:
    """The report's inputs from a results store and the files beside it (the mechanism
    and sensitivity stages' results)."""
    from qlwr.sim.arena import load_arena

    store_path = Path(store_path)
    with ResultsStore(store_path, readonly=True) as store:
        sweep = store.sweep(sweep_id)
        groups = load_groups(store, sweep_id)
    found = folder_results(store_path.parent)
    names = _arena_names(sweep.get("config", {}), groups)
    return ReportInputs(
        store_file=store_path.name,
        sweep_id=sweep_id,
        sweep=sweep,
        groups=groups,
        arena_names=names,
        arenas=[load_arena(a) for a in names],
        mechanism=found["mechanism"],
        sensitivity=found["sensitivity"],
        extended=found["extended"],
        notes=list(notes or []),
        extra_figures=dict(extra_figures or {}),
        figure_source=store_path.parent,
    )


def inputs_from_export(export_path: str | Path, sweep_id: str | None = None) -> ReportInputs:
    """The report's inputs from an export (:func:`qlwr.experiments.export.read_export`)
    alone: its runs, conditions, metrics, arenas and the results that came with them."""
    from qlwr.experiments.export import read_export

    ex = read_export(export_path)
    if sweep_id is not None and sweep_id != ex.sweep["sweep_id"]:
        raise ValueError(
            f"{ex.path}: holds sweep {ex.sweep['sweep_id']!r}, not the --sweep {sweep_id!r}"
        )
    groups = ex.groups()
    names = _arena_names(ex.sweep.get("config", {}), groups)
    return ReportInputs(
        store_file=ex.store_file,
        sweep_id=ex.sweep["sweep_id"],
        sweep=ex.sweep,
        groups=groups,
        arena_names=names,
        arenas=ex.load_arenas(names),
        mechanism=ex.mechanism,
        sensitivity=ex.sensitivity,
        extended=ex.extended,
        notes=list(ex.notes),
        extra_figures=dict(ex.figures),
        figure_source=ex.path.parent,
    )


def write_report(
    store_path: str | Path,
    sweep_id: str,
    out_dir: str | Path,
    extra_figures: dict | None = None,
    notes: list[str] | None = None,
) -> Path:
    """Render ``out_dir/report.md`` and the figures that come from the store."""
    return render_report(inputs_from_store(store_path, sweep_id, extra_figures, notes), out_dir)


def write_report_from_export(
    export_path: str | Path, out_dir: str | Path, sweep_id: str | None = None
) -> Path:
    """Render ``out_dir/report.md`` and its figures from an export alone."""
    return render_report(inputs_from_export(export_path, sweep_id), out_dir)


def _copy_extra_figures(inputs: ReportInputs, fig_dir: Path) -> None:
    """Bring the figures drawn from the trained tables along to another folder."""
    import shutil

    if inputs.figure_source is None:
        return
    src_dir = inputs.figure_source / "figures"
    for name in inputs.extra_figures.values():
        src, dst = src_dir / name, fig_dir / name
        if src.is_file() and (not dst.exists() or not dst.samefile(src)):
            shutil.copy2(src, dst)


def render_report(inputs: ReportInputs, out_dir: str | Path) -> Path:
    """Write ``out_dir/report.md`` and ``out_dir/figures/*.png`` from ``inputs``."""
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    sweep_id, sweep, groups, arenas = inputs.sweep_id, inputs.sweep, inputs.groups, inputs.arenas
    config = sweep.get("config", {})
    arena_names = inputs.arena_names
    main = arena_names[0]
    _copy_extra_figures(inputs, fig_dir)
    notes = inputs.notes
    rng = np.random.default_rng(0)
    figs: dict[str, str] = dict(inputs.extra_figures)
    figs["arenas (Figs 4-1, 4-6, 4-7)"] = figures.fig_arenas(arenas, fig_dir / "arenas.png").name
    figs[f"steps to first collision against n, {main} (Fig. 4-4)"] = figures.fig_power(
        groups, main, main, fig_dir / "power_curve.png"
    ).name

    lines = [
        "# qlwr reproduction report",
        "",
        f"Sweep `{sweep_id}` in `{inputs.store_file}`, code version "
        f"`{sweep.get('code_version')}`, created {sweep.get('created')}.",
        "",
        f"Protocol: {config.get('runs')} runs per condition, capped at "
        f"{config.get('max_steps'):,} steps (a capped run is censored), training seeds "
        f"{config.get('seeds')}, {config.get('train_steps'):,} Q-learning updates per "
        "table. Means are over runs with censored runs counted at the cap (a restricted "
        "mean); confidence intervals are a hierarchical bootstrap over training seeds, "
        "then runs. Paired tests compare runs with the same start pose. A controller "
        "that stops moving never collides, so read the times together with the recovery "
        "and coverage table (stuck windows, area covered).",
        "",
    ]
    lines += [f"> {n}" for n in notes or []]
    claims = evaluate_claims(groups, arenas, main)
    mechanism = inputs.mechanism
    if mechanism is not None:
        claims.append(mechanism_claim(mechanism))
    lines += [
        "",
        "## The thesis' claims",
        "",
        "| claim | verdict | what we measured |",
        "| --- | --- | --- |",
    ]
    lines += [f"| {c.text} | **{c.verdict}** | {c.evidence} |" for c in claims]

    comparison_rows = []
    for arena in arena_names:
        for train_arena in dict.fromkeys([main, arena]):
            table_lines, rows = _arena_table(groups, arena, train_arena, rng)
            if not rows:
                continue
            lines += ["", f"## {arena}, Q-tables learned in {train_arena}", "", *table_lines]
            for r in rows:
                g = r["group"]
                if g.controller == "table" or (
                    g.controller == "lwr"
                    and g.power == 2.0
                    and g.degree == 0
                    and g.kernel == "inverse_distance"
                ):
                    comparison_rows.append(
                        {**r, "arena": arena, "label": f"{r['label']} (learned in {train_arena})"}
                    )
    figs["per-arena comparison (Fig. 4-5)"] = figures.fig_arena_comparison(
        comparison_rows, fig_dir / "arena_comparison.png"
    ).name
    surv = [
        g
        for g in groups
        if g.arena == main
        and g.train_arena in (None, main)
        and g.experiment != "recovery"
        and (
            g.controller in ("random", "forward", "table", "nn", "knn", "kernel")
            or (g.controller == "lwr" and g.power == 2.0 and g.kernel == "inverse_distance")
        )
    ]
    surv = [g for g in surv if g.controller != "nn" or g.params.get("size") == "rule_of_thumb"]
    figs[f"Kaplan-Meier survival, {main}"] = figures.fig_survival(
        surv, fig_dir / "survival.png", f"time to first collision, {main}"
    ).name
    figs[f"Kaplan-Meier survival over metres travelled, {main}"] = figures.fig_survival(
        surv, fig_dir / "survival_metres.png", f"metres to first collision, {main}", "metres"
    ).name
    for arena in arenas:
        pts = {}
        for name in ("table",):
            g = _one(groups, controller=name, arena=arena.name, train_arena=main)
            if g is not None:
                pts["Q-table"] = g.collisions()
        g = _lwr(groups, arena.name, main, 2.0)
        if g is not None:
            pts["LWR n=2"] = g.collisions()
        figs[f"collision positions, {arena.name} (Figs 5-7 to 5-9)"] = figures.fig_collisions(
            arena, pts, fig_dir / f"collisions_{arena.name}.png"
        ).name

    acc = acceptance_rows(groups, arenas, main)
    lines += [
        "",
        "## Does the learned behaviour do the task? (4.1)",
        "",
        "The thesis accepted a configuration only once the robot covered the reachable "
        "area without spinning in place or advance-retreat loops. Accepted here means: "
        f"LWR n = 2 covers at least {MIN_COVERAGE:.0%} of the reachable area (5 cm cells) "
        f"in its recovery runs with at most {MAX_STUCK:.0%} stuck windows, and at most "
        f"{MAX_STALLED:.0%} of the first-collision runs of the table and of LWR stall "
        "(reach the cap while their last 2,000 steps stay within one body diameter).",
        "",
        *_acceptance_lines(acc),
    ]
    if mechanism is not None:
        lines += ["", "## The thesis' mechanism (5.6): where the greedy action leaves forward"]
        lines += ["", *_mechanism_lines(mechanism)]
        figs["where the greedy action leaves forward, per line, table and LWR (5.6)"] = (
            figures.fig_switch_points(mechanism, fig_dir / "switch_points.png").name
        )
    lines += [
        "",
        "## Sensitivity to the configuration",
        "",
        *_sensitivity_lines(inputs.sensitivity),
    ]
    if inputs.extended is not None:
        from qlwr.experiments.extended import extended_lines

        lines += ["", *extended_lines(inputs.extended)]
        if inputs.extended.get("rows"):
            figs["learning methods beyond the thesis, and iterated VQ per episode"] = (
                figures.fig_methods(inputs.extended, fig_dir / "extended_methods.png").name
            )
    rec = _recovery_lines(groups)
    if rec:
        lines += [
            "",
            "## Recovery and coverage (5.5, 4.1)",
            "",
            "Long runs that continue after collisions; bumped and un-bumped states are "
            "regressed separately (infinite feature weighting of the bump flag). A stuck "
            "window is one in which the robot barely moves (spinning in place, "
            "advance-retreat loops).",
            "",
            *rec,
        ]
    lines += ["", "## Figures", ""]
    lines += [f"- {title}: `figures/{name}`" for title, name in figs.items()]
    lines += [""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report
