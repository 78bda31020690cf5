"""The tables and lines the report's sections render: per-arena tables, recovery,
acceptance (4.1), sensitivity and the thesis' mechanism (5.6)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.analysis import stats
from qlwr.analysis.compare import compare
from qlwr.analysis.samples import sample_of
from qlwr.analysis.text import comparison_text
from qlwr.experiments.claims import (
    RNG_SEED,
    Claim,
    fmt,
    lwr_group,
    one,
    verdict_of,
)
from qlwr.experiments.results import FIT_ITERATIONS, STALL_EXTENT_M, ConditionGroup, find
from qlwr.experiments.summaries import recovery_mean, summarize_group
from qlwr.study.acceptance import accepted


def _arena_table(groups, arena: str, train_arena: str, rng) -> tuple[list[str], list[dict]]:
    rows_out: list[dict] = []
    table = one(groups, controller="table", arena=arena, train_arena=train_arena)
    table_sample = None if table is None else sample_of(table)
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
        "| controller | runs | seeds | restricted mean (steps) | 95% CI | median | censored "
        "| stalled | mean metres | vs Q-table: restricted-mean difference |",
        "| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | --- |",
    ]
    for g in chosen:
        s = summarize_group(g, rng)
        test = ""
        if table is not None and g is not table:
            c = compare(sample_of(g), table_sample, rng=RNG_SEED, cox=False)
            test = comparison_text(c)
        label = f"**{s['label']}**" if g.unconverged_seeds() else s["label"]
        lines.append(
            f"| {label} | {s['n']} | {s['seeds']} | {fmt(s['mean'])} | "
            f"{fmt(s['lo'])} to {fmt(s['hi'])} | {fmt(s['median'])} | "
            f"{s['censored']:.0%} | {_pct(s['stalled'])} | {fmt(s['metres'])} | {test} |"
        )
        rows_out.append({**s, "group": g})
    return lines, rows_out


def network_fit_lines(groups: list[ConditionGroup]) -> list[str]:
    """Per network and training seed, whether its fit converged (empty without networks).

    One network is fitted per size and table; the conditions that evaluate it in
    several arenas each record the fit, and a fit that did not converge in any of them
    counts as not converged.
    """
    fits: dict[tuple[str, str, int], list[bool | None]] = {}
    iterations: dict[tuple[str, str, int], set[int]] = {}
    for g in groups:
        for seed, ok in g.fit_converged().items():
            key = (str(g.params.get("size")), str(g.train_arena), seed)
            fits.setdefault(key, []).append(ok)
            n_iter = g.metrics.get(seed, {}).get(FIT_ITERATIONS)
            if n_iter is not None:
                iterations.setdefault(key, set()).add(int(n_iter))
    if not fits:
        return []
    lines = [
        "| network | tables learned in | seed | fit converged | solver iterations |",
        "| --- | --- | ---: | --- | ---: |",
    ]
    bad = 0
    for (size, train_arena, seed), values in sorted(fits.items()):
        known = [v for v in values if v is not None]
        if not known:
            verdict = "not recorded"
        elif all(known):
            verdict = "yes"
        else:
            verdict, bad = "**NO: stopped at its iteration limit**", bad + 1
        its = ", ".join(f"{n:,}" for n in sorted(iterations.get((size, train_arena, seed), ())))
        lines.append(f"| NN ({size}) | {train_arena} | {seed} | {verdict} | {its or 'n/a'} |")
    if bad:
        lines += [
            "",
            f"**{bad} of {len(fits)} network fits did not converge**: the solver stopped at "
            "its iteration limit, so these networks' rows (marked NOT CONVERGED) measure an "
            "unfinished fit, not what a network of that size can do.",
        ]
    return lines


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.0%}"


def _seed_interval(values: list[float]) -> str:
    """The mean of per-table values with a bootstrap interval over the tables."""
    if not values:
        return "n/a"
    if len(values) < 2:
        return f"{fmt(values[0])}"
    est, lo, hi = stats.bootstrap_ci_flat(np.asarray(values), n_boot=2000, rng=RNG_SEED)
    return f"{fmt(est)} ({fmt(lo)}-{fmt(hi)})"


def _recovery_lines(groups: list[ConditionGroup]) -> list[str]:
    rec = [g for g in groups if g.experiment == "recovery" and g.metrics]
    if not rec:
        return []
    lines = [
        "| arena | controller | tables | collisions / 10k steps (95% CI) | stuck windows "
        "(95% CI) | coverage of reachable area |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    rec.sort(key=lambda g: (g.arena, g.controller))
    for g in rec:

        def per_table(name: str, g: ConditionGroup = g) -> list[float]:
            return [m[name] for _, m in sorted(g.metrics.items()) if name in m]

        lines.append(
            f"| {g.arena} | {g.label} | {len(g.metrics)} | "
            f"{_seed_interval(per_table('collisions_per_10k'))} | "
            f"{_seed_interval(per_table('stuck_windows'))} | "
            f"{_pct(recovery_mean(g, 'coverage_fraction'))} |"
        )
    return lines


def acceptance_rows(groups: list[ConditionGroup], arenas: list, main: str) -> list[dict]:
    """Per arena, the thesis' acceptance measures (4.1) of the table and LWR n = 2."""
    out = []
    for arena in arenas:
        row: dict[str, Any] = {"arena": arena.name}
        for key, rec_kw, fc in (
            (
                "table",
                {"controller": "table"},
                one(groups, controller="table", arena=arena.name, train_arena=main),
            ),
            ("lwr", {"controller": "lwr", "power": 2.0}, lwr_group(groups, arena.name, main, 2.0)),
        ):
            rec = [
                g for g in find(groups, arena=arena.name, **rec_kw) if g.experiment == "recovery"
            ]
            r = rec[0] if rec else None
            row[key] = {
                "coverage": recovery_mean(r, "coverage_fraction"),
                "stuck_fraction": recovery_mean(r, "stuck_fraction"),
                "collisions_per_10k": recovery_mean(r, "collisions_per_10k"),
                "stalled_fraction": fc.stalled_fraction() if fc is not None else float("nan"),
            }
        measured = all(math.isfinite(v) for k in ("table", "lwr") for v in row[k].values())
        row["accepted"] = accepted(row["table"], row["lwr"]) if measured else None
        row["tables"] = _tables_accepted(groups, arena.name, main)
        out.append(row)
    return out


def _tables_accepted(groups: list[ConditionGroup], arena: str, main: str) -> tuple[int, int]:
    """``(accepted, judged)``: the acceptance bar applied to each table on its own (its
    recovery runs and its first-collision runs)."""
    from qlwr.control.evaluate import stalled_runs

    fc = {
        "table": one(groups, controller="table", arena=arena, train_arena=main),
        "lwr": lwr_group(groups, arena, main, 2.0),
    }
    rec = {}
    for key, kw in (
        ("table", {"controller": "table"}),
        ("lwr", {"controller": "lwr", "power": 2.0}),
    ):
        found = [g for g in find(groups, arena=arena, **kw) if g.experiment == "recovery"]
        rec[key] = found[0] if found else None
    if any(v is None for v in (*fc.values(), *rec.values())):
        return 0, 0
    k = n = 0
    for seed in sorted(set(rec["lwr"].metrics) & set(rec["table"].metrics)):
        parts = {}
        for key in ("table", "lwr"):
            m, runs = rec[key].metrics[seed], fc[key].seeds.get(seed)
            if runs is None or "coverage_fraction" not in m or "stuck_fraction" not in m:
                break
            stalled = stalled_runs(runs.censored, runs.tail_extent_m, STALL_EXTENT_M)
            parts[key] = {
                "coverage": m["coverage_fraction"],
                "stuck_fraction": m["stuck_fraction"],
                "stalled_fraction": float(stalled.mean()) if len(stalled) else math.nan,
            }
        if len(parts) == 2:
            n += 1
            k += bool(accepted(parts["table"], parts["lwr"]))
    return k, n


def _share_interval(k: int, n: int) -> str:
    """``k of n`` with its Clopper-Pearson 95% interval."""
    if not n:
        return "n/a"
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(0.95, method="exact")
    return f"{k} of {n} ({ci.low:.0%}-{ci.high:.0%})"


def _acceptance_lines(rows: list[dict]) -> list[str]:
    lines = [
        "| arena | controller | coverage | stuck windows | collisions / 10k steps "
        "| stalled first-collision runs | accepted | tables accepted (95% CI) |",
        "| --- | --- | ---: | ---: | ---: | ---: | --- | --- |",
    ]
    for row in rows:
        verdict = {True: "**yes**", False: "**no**", None: "n/a"}[row["accepted"]]
        tables = _share_interval(*row.get("tables", (0, 0)))
        for key, label in (("table", "Q-table"), ("lwr", "LWR n=2")):
            m = row[key]
            lines.append(
                f"| {row['arena']} | {label} | {_pct(m['coverage'])} | "
                f"{_pct(m['stuck_fraction'])} | {fmt(m['collisions_per_10k'])} | "
                f"{_pct(m['stalled_fraction'])} | {verdict if key == 'lwr' else ''} | "
                f"{tables if key == 'lwr' else ''} |"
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


def _thesis_checks_lines(folder: Path | None) -> list[str]:
    """The verdicts of ``qlwr study`` if it wrote into ``FOLDER/thesis-checks``."""
    from qlwr.study.thesis_checks import load_results, summary_lines

    found = load_results(Path(folder) / "thesis-checks") if folder is not None else {}
    if not found:
        return []
    return [
        "",
        "## The thesis' further experiments (`qlwr study`, docs/thesis-checks.md)",
        "",
        *summary_lines(found),
    ]


def mechanism_claim(result: dict[str, Any]) -> Claim:
    """ "LWR turns away earlier than the table" (5.6), from the switch points."""
    from qlwr.study.mechanism import earlier_than_table

    lwr = "LWR n=2 (centroids)"
    oks = earlier_than_table(result, lwr)
    parts = [
        f"{line}: LWR {fmt(row[lwr])} vs table {fmt(row['table'])}"
        for line, row in result["switch_points"].items()
    ]
    n_yes = sum(ok is True for ok in oks)
    n_judged = sum(ok is not None for ok in oks)
    t, w = result["turns"]["table"], result["turns"][lwr]
    behaviour = (
        f"in runs, median larger front reading when turning away: LWR "
        f"{fmt(w['median_front_reading_at_turn'])} vs table "
        f"{fmt(t['median_front_reading_at_turn'])}, gap to the wall "
        f"{fmt(100 * w['median_gap_at_turn_m'])} vs {fmt(100 * t['median_gap_at_turn_m'])} cm"
    )
    return Claim(
        "LWR turns away earlier than the table (boundary smoothing, 5.6): the reading at "
        "which the greedy action leaves forward, along lines through input space",
        verdict_of(oks),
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
        lines.append(f"| {line} | " + " | ".join(fmt(row[n]) for n in names) + " |")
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
            f"| {name} | {fmt(r['mean_steps'])} | {fmt(r['mean_metres'])} | "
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
            f"{fmt(t['median_front_reading_at_turn'])} ({fmt(t['q25_front_reading_at_turn'])}"
            f" to {fmt(t['q75_front_reading_at_turn'])})"
        )
        gap = (
            f"{fmt(100 * t['median_gap_at_turn_m'])} ({fmt(100 * t['q25_gap_at_turn_m'])} to "
            f"{fmt(100 * t['q75_gap_at_turn_m'])})"
        )
        lines.append(
            f"| {name} | {fmt(t['turns'])} | {reading} | {gap} | {fmt(t['collisions'])} | "
            f"{fmt(t['median_front_reading_before_collision'])} | "
            f"{fmt(100 * t['median_gap_before_collision_m'])} |"
        )
    return lines
