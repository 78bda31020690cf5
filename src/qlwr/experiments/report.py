"""Assemble ``report.md`` and ``figures/*.png`` from a results store."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.experiments import compare as cmp
from qlwr.experiments import figures, stats
from qlwr.experiments.claims import (
    RNG_SEED,
    Claim,
    evaluate_claims,
    fmt,
    lwr_group,
    one,
    verdict_of,
)
from qlwr.experiments.results import STALL_EXTENT_M, ConditionGroup, find, load_groups
from qlwr.experiments.store import ResultsStore
from qlwr.study.acceptance import MAX_STALLED, MAX_STUCK, MIN_COVERAGE, accepted


def summarize_group(g: ConditionGroup, rng) -> dict[str, Any]:
    """Restricted mean with its seed-clustered interval (:mod:`~qlwr.experiments.compare`),
    median and censored fraction of a group."""
    steps, cens = g.all_steps()
    by_seed = [s for s in g.steps_by_seed() if len(s)]
    est = lo = hi = float("nan")
    if len(steps):
        s = cmp.sample_of(g)
        (rmst,), (boot,) = cmp.bootstrap_rmst([[s]], float(steps.max()), rng=rng)
        c = cmp.from_boot(s.label, "", "steps", rmst[0], boot[:, 0], s.n_seeds, runs=s.n_runs)
        est, (lo, hi) = c.estimate, c.interval()
        lo, hi = max(lo, 0.0), min(hi, float(steps.max()))  # a restricted mean lies in [0, cap]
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


def _arena_table(groups, arena: str, train_arena: str, rng) -> tuple[list[str], list[dict]]:
    rows_out: list[dict] = []
    table = one(groups, controller="table", arena=arena, train_arena=train_arena)
    table_sample = None if table is None else cmp.sample_of(table)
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
            c = cmp.compare(cmp.sample_of(g), table_sample, rng=RNG_SEED, cox=False)
            test = cmp.comparison_text(c)
        lines.append(
            f"| {s['label']} | {s['n']} | {s['seeds']} | {fmt(s['mean'])} | "
            f"{fmt(s['lo'])} to {fmt(s['hi'])} | {fmt(s['median'])} | "
            f"{s['censored']:.0%} | {_pct(s['stalled'])} | {fmt(s['metres'])} | {test} |"
        )
        rows_out.append({**s, "group": g})
    return lines, rows_out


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
            f"{_pct(_recovery_mean(g, 'coverage_fraction'))} |"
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
                one(groups, controller="table", arena=arena.name, train_arena=main),
            ),
            ("lwr", {"controller": "lwr", "power": 2.0}, lwr_group(groups, arena.name, main, 2.0)),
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
        "table. The training seed (one Q-table) is the unit of replication. Each "
        "condition's score is its restricted mean: the area under its Kaplan-Meier curve "
        "up to the cap, i.e. the mean of the step counts with a censored run counted at "
        "the cap. Intervals are a bootstrap clustered on the seed: seeds drawn with "
        "replacement, then start poses within each drawn seed (the same poses for both "
        "controllers of a comparison). Beside each difference, a hazard ratio from a Cox "
        "model with the seed as cluster (below 1: fewer collisions). A claim is "
        f"**{cmp.REPRODUCED}** when every interval of its family (Holm-corrected, e.g. "
        f"across arenas) excludes no effect in the thesis' direction, **{cmp.CONTRADICTED}"
        f"** when one excludes it the other way, **{cmp.NOT_SHOWN}** otherwise, and **"
        f"{cmp.NOT_JUDGED}** when the data cannot support a verdict: fewer than "
        f"{cmp.MIN_SEEDS} seeds, or the better condition reaching the cap in more than "
        f"{cmp.CEILING_CENSORED:.0%} of its runs (a ceiling: the difference is the cap's). "
        "The per-arena tables' differences are descriptive and not corrected for their "
        "number. A controller that stops moving never collides, so read the times "
        "together with the stalls, the recovery and coverage table (stuck windows, area "
        "covered), and the claim that scores stalls as failures.",
        "",
    ]
    lines += [f"> {n}" for n in notes or []]
    mechanism = inputs.mechanism
    claims = evaluate_claims(groups, arenas, main, (mechanism or {}).get("agreement"))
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
            g = one(groups, controller=name, arena=arena.name, train_arena=main)
            if g is not None:
                pts["Q-table"] = g.collisions()
        g = lwr_group(groups, arena.name, main, 2.0)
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
    lines += _thesis_checks_lines(inputs.figure_source)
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
