"""Assemble ``report.md`` and ``figures/*.png`` from a results store."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qlwr.analysis.rules import CEILING_CENSORED, MIN_SEEDS
from qlwr.analysis.verdicts import CONTRADICTED, NOT_JUDGED, NOT_SHOWN, REPRODUCED
from qlwr.experiments import figures
from qlwr.experiments.claims import (
    evaluate_claims,
    lwr_group,
    one,
)
from qlwr.experiments.report_inputs import (
    ReportInputs,
    inputs_from_export,
    inputs_from_store,
)
from qlwr.experiments.report_tables import (
    _acceptance_lines,
    _arena_table,
    _mechanism_lines,
    _recovery_lines,
    _sensitivity_lines,
    _thesis_checks_lines,
    acceptance_rows,
    mechanism_claim,
    network_fit_lines,
)
from qlwr.experiments.results import ConditionGroup
from qlwr.study.acceptance import MAX_STALLED, MAX_STUCK, MIN_COVERAGE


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


@dataclass
class ReportDraft:
    """A report being written: its inputs and what the sections so far produced.

    A section is a function ``section(draft) -> lines``: it reads ``inputs``, may draw
    figures into ``fig_dir`` (recording each in ``figs``, title -> file name), and
    returns the lines it adds. :data:`SECTIONS` lists them in the report's order.
    """

    inputs: ReportInputs
    fig_dir: Path
    rng: np.random.Generator
    """The generator of the per-arena tables' intervals (seed 0, drawn in order)."""
    figs: dict[str, str] = field(default_factory=dict)

    @property
    def main(self) -> str:
        """The main arena: the one the tables of the other arenas were learned in."""
        return self.inputs.arena_names[0]


def _header_section(d: ReportDraft) -> list[str]:
    inputs, main = d.inputs, d.main
    sweep, config = inputs.sweep, inputs.sweep.get("config", {})
    d.figs["arenas (Figs 4-1, 4-6, 4-7)"] = figures.fig_arenas(
        inputs.arenas, d.fig_dir / "arenas.png"
    ).name
    d.figs[f"steps to first collision against n, {main} (Fig. 4-4)"] = figures.fig_power(
        inputs.groups, main, main, d.fig_dir / "power_curve.png"
    ).name
    lines = [
        "# qlwr reproduction report",
        "",
        f"Sweep `{inputs.sweep_id}` in `{inputs.store_file}`, code version "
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
        f"**{REPRODUCED}** when every interval of its family (Holm-corrected, e.g. "
        f"across arenas) excludes no effect in the thesis' direction, **{CONTRADICTED}"
        f"** when one excludes it the other way, **{NOT_SHOWN}** otherwise, and **"
        f"{NOT_JUDGED}** when the data cannot support a verdict: fewer than "
        f"{MIN_SEEDS} seeds, or the better condition reaching the cap in more than "
        f"{CEILING_CENSORED:.0%} of its runs (a ceiling: the difference is the cap's). "
        "The per-arena tables' differences are descriptive and not corrected for their "
        "number. A controller that stops moving never collides, so read the times "
        "together with the stalls, the recovery and coverage table (stuck windows, area "
        "covered), and the claim that scores stalls as failures.",
        "",
    ]
    return lines + [f"> {n}" for n in inputs.notes or []]


def _claims_section(d: ReportDraft) -> list[str]:
    inputs = d.inputs
    mechanism = inputs.mechanism
    claims = evaluate_claims(
        inputs.groups, inputs.arenas, d.main, (mechanism or {}).get("agreement")
    )
    if mechanism is not None:
        claims.append(mechanism_claim(mechanism))
    lines = [
        "",
        "## The thesis' claims",
        "",
        "| claim | verdict | what we measured |",
        "| --- | --- | --- |",
    ]
    return lines + [f"| {c.text} | **{c.verdict}** | {c.evidence} |" for c in claims]


def _thesis_pair(g: ConditionGroup) -> bool:
    """The table, or the thesis' LWR (n = 2, degree 0, 1/d^n): the pair Fig. 4-5 compares."""
    return g.controller == "table" or (
        g.controller == "lwr"
        and g.power == 2.0
        and g.degree == 0
        and g.kernel == "inverse_distance"
    )


def _arena_sections(d: ReportDraft) -> list[str]:
    """A table per arena and training arena, and the comparison across arenas (Fig. 4-5)."""
    groups, main = d.inputs.groups, d.main
    lines: list[str] = []
    comparison_rows = []
    for arena in d.inputs.arena_names:
        for train_arena in dict.fromkeys([main, arena]):
            table_lines, rows = _arena_table(groups, arena, train_arena, d.rng)
            own = train_arena != main
            if not rows or (own and all(r["group"].train_arena is None for r in rows)):
                continue  # no tables learned in this arena: the baselines are shown above
            lines += ["", f"## {arena}, Q-tables learned in {train_arena}", "", *table_lines]
            comparison_rows += [
                {**r, "arena": arena, "label": f"{r['label']} (learned in {train_arena})"}
                for r in rows
                if _thesis_pair(r["group"])
            ]
    d.figs["per-arena comparison (Fig. 4-5)"] = figures.fig_arena_comparison(
        comparison_rows, d.fig_dir / "arena_comparison.png"
    ).name
    return lines


def _network_fits_section(d: ReportDraft) -> list[str]:
    """Whether each network's fit converged (thesis 4.3, 5.4), when networks ran."""
    lines = network_fit_lines(d.inputs.groups)
    if not lines:
        return []
    return [
        "",
        "## The networks' fits",
        "",
        "One network per size and Q-table, fitted by L-BFGS to the table's sample points; "
        "a fit converged when the solver met its tolerance before its iteration limit. "
        "not recorded: the store holds no record of the fit (its first chunk of runs is "
        "missing, or it was written by an older version).",
        "",
        *lines,
    ]


def _survival_groups(groups: list[ConditionGroup], main: str) -> list[ConditionGroup]:
    """The main arena's controllers whose survival curves the report draws."""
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
    return [g for g in surv if g.controller != "nn" or g.params.get("size") == "rule_of_thumb"]


def _survival_and_collision_figures(d: ReportDraft) -> list[str]:
    """Kaplan-Meier curves (steps, metres) and the collision positions per arena."""
    groups, main, fig_dir = d.inputs.groups, d.main, d.fig_dir
    surv = _survival_groups(groups, main)
    d.figs[f"Kaplan-Meier survival, {main}"] = figures.fig_survival(
        surv, fig_dir / "survival.png", f"time to first collision, {main}"
    ).name
    d.figs[f"Kaplan-Meier survival over metres travelled, {main}"] = figures.fig_survival(
        surv, fig_dir / "survival_metres.png", f"metres to first collision, {main}", "metres"
    ).name
    for arena in d.inputs.arenas:
        pts = {}
        g = one(groups, controller="table", arena=arena.name, train_arena=main)
        if g is not None:
            pts["Q-table"] = g.collisions()
        g = lwr_group(groups, arena.name, main, 2.0)
        if g is not None:
            pts["LWR n=2"] = g.collisions()
        d.figs[f"collision positions, {arena.name} (Figs 5-7 to 5-9)"] = figures.fig_collisions(
            arena, pts, fig_dir / f"collisions_{arena.name}.png"
        ).name
    return []


def _acceptance_section(d: ReportDraft) -> list[str]:
    acc = acceptance_rows(d.inputs.groups, d.inputs.arenas, d.main)
    return [
        "",
        "## Does the learned behaviour do the task? (4.1)",
        "",
        "The thesis accepted a configuration only once the robot covered the reachable "
        "area without spinning in place or advance-retreat loops. Accepted here means: "
        f"LWR n = 2 covers at least {MIN_COVERAGE:.0%} of the reachable area (5 cm cells) "
        f"in its recovery runs with at most {MAX_STUCK:.0%} stuck windows, and at most "
        f"{MAX_STALLED:.0%} of the first-collision runs of the table and of LWR stall "
        "(reach the cap while their last 2,000 steps stay within one body diameter).",
        *_no_recovery_note(acc),
        "",
        *_acceptance_lines(acc),
    ]


def _no_recovery_note(rows: list[dict]) -> list[str]:
    """Why the table has no coverage, stuck windows or verdict when no recovery run
    was made (a design may leave them out of a cell)."""
    if any(math.isfinite(r[k]["coverage"]) for r in rows for k in ("table", "lwr")):
        return []
    return [
        "",
        "No recovery runs were made here, so coverage, stuck windows, collisions per "
        "10,000 steps and acceptance are not measured (n/a); only the stalled share of "
        "the first-collision runs is.",
    ]


def _mechanism_section(d: ReportDraft) -> list[str]:
    mechanism = d.inputs.mechanism
    if mechanism is None:
        return []
    d.figs["where the greedy action leaves forward, per line, table and LWR (5.6)"] = (
        figures.fig_switch_points(mechanism, d.fig_dir / "switch_points.png").name
    )
    return [
        "",
        "## The thesis' mechanism (5.6): where the greedy action leaves forward",
        "",
        *_mechanism_lines(mechanism),
    ]


def _sensitivity_section(d: ReportDraft) -> list[str]:
    return [
        "",
        "## Sensitivity to the configuration",
        "",
        *_sensitivity_lines(d.inputs.sensitivity),
    ]


def _thesis_checks_section(d: ReportDraft) -> list[str]:
    """The verdicts of ``qlwr study`` when it wrote into the store's folder."""
    return _thesis_checks_lines(d.inputs.figure_source)


def _extended_section(d: ReportDraft) -> list[str]:
    """The extended stage's section (:func:`qlwr.experiments.extended.extended_section`)."""
    from qlwr.experiments.extended import extended_section

    return extended_section(d.inputs.extended, d.figs, d.fig_dir)


def _recovery_section(d: ReportDraft) -> list[str]:
    rec = _recovery_lines(d.inputs.groups)
    if not rec:
        return []
    return [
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


def _figures_section(d: ReportDraft) -> list[str]:
    return [
        "",
        "## Figures",
        "",
        *(f"- {title}: `figures/{name}`" for title, name in d.figs.items()),
        "",
    ]


SECTIONS: tuple[Callable[[ReportDraft], list[str]], ...] = (
    _header_section,
    _claims_section,
    _arena_sections,
    _network_fits_section,
    _survival_and_collision_figures,
    _acceptance_section,
    _mechanism_section,
    _sensitivity_section,
    _thesis_checks_section,
    _extended_section,
    _recovery_section,
    _figures_section,
)
"""The report's sections in order; each draws its figures before the next runs, and the
last lists every figure drawn."""


def render_report(inputs: ReportInputs, out_dir: str | Path) -> Path:
    """Write ``out_dir/report.md`` and ``out_dir/figures/*.png`` from ``inputs``, one
    section of :data:`SECTIONS` after the other."""
    out = Path(out_dir)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    _copy_extra_figures(inputs, fig_dir)
    draft = ReportDraft(inputs, fig_dir, np.random.default_rng(0), dict(inputs.extra_figures))
    lines = [line for section in SECTIONS for line in section(draft)]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report


__all__ = [
    "SECTIONS",
    "ReportDraft",
    "ReportInputs",
    "_thesis_checks_lines",
    "acceptance_rows",
    "inputs_from_export",
    "inputs_from_store",
    "mechanism_claim",
    "render_report",
    "write_report",
    "write_report_from_export",
]
