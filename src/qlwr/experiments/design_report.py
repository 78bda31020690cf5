"""The report of a multi-cell design: one section per cell.

Each cell's section is the single-protocol report (:mod:`qlwr.experiments.report`)
rendered from that cell's groups and the shared random and always-forward groups,
written on its own to ``OUT/cells/<cell>/report.md`` (with its figures) and, with its
headings one level down and its figure paths relative to ``OUT``, into
``OUT/report.md``. Everything is read from the store and ``OUT/run.json``, so
``qlwr report OUT`` renders the same report again without the design file.
"""

from __future__ import annotations

import json
import os
import re
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.experiments.results import ConditionGroup, build_groups, table_and_lwr
from qlwr.sweeps.store import ResultsStore

CELLS_DIR = "cells"
"""``OUT/cells/<cell>/``: each cell's report, figures and mechanism results."""
CONTEXT_FILE = "report-context.json"
"""``OUT/cells/<cell>/report-context.json``: the cell's report notes and run figures."""
DEVIATIONS_FILE = "deviations.md"
"""``OUT/deviations.md``: the departures from the preregistration, kept by hand."""
_BASELINES = ("random", "forward")


def is_design_sweep(sweep: dict[str, Any]) -> bool:
    """Whether a stored sweep record is a design's (its config holds ``design``)."""
    config = sweep.get("config")
    return isinstance(config, dict) and isinstance(config.get("design"), dict)


def cell_groups(groups: list[ConditionGroup], cell: str) -> list[ConditionGroup]:
    """The groups of ``cell``: its own and the shared (cell-less) random and forward
    groups, unless the cell has random and forward groups of its own."""
    own = [g for g in groups if g.params.get("cell") == cell]
    has_baselines = any(g.controller in _BASELINES and g.train_arena is None for g in own)
    shared = [g for g in groups if "cell" not in g.params and not has_baselines]
    return shared + own


def cell_config(design: dict[str, Any], cell: str) -> dict[str, Any]:
    """The protocol fields a cell's report quotes: the shared ones and the cell's."""
    c = design["cells"][cell]
    return {
        **design["shared"],
        "seeds": c["seeds"],
        "train_steps": c["train_steps"],
        "preset": c["preset"],
        "cell": cell,
    }


def cell_notes(cell: Any) -> list[str]:
    """The notes of a cell's section: its preset, budget and what it continues.

    Parameters
    ----------
    cell
        A :class:`qlwr.experiments.design.Cell`.
    """
    budget = (
        "the thesis' budget" if cell.train_steps >= 650_000_000 else "fewer than the thesis' 650 M"
    )
    notes = [
        f"Cell `{cell.name}`: preset `{cell.preset}`, {len(cell.seeds)} tables of "
        f"{cell.train_steps:,} Q-learning updates ({budget}), seeds {list(cell.seeds)}."
    ]
    if cell.extends is not None:
        notes.append(
            f"Its seeds shared with cell `{cell.extends}` continue that cell's runs "
            f"to {cell.train_steps:,} updates."
        )
    return notes


def _stream(seed: int, *names: str) -> np.random.Generator:
    """A bootstrap stream of its own for ``names``, the same in every run."""
    return np.random.default_rng([seed, *(zlib.crc32(n.encode()) for n in names)])


def across_cells_lines(
    groups: list[ConditionGroup], design: dict[str, Any], seed: int = 0
) -> list[str]:
    """A table comparing the cells: per arena and cell, the table's and LWR n = 2's
    mean steps to the first collision (tables learned in the first arena, each with the
    interval of :func:`qlwr.experiments.summaries.summarize_group`) and their difference.

    Parameters
    ----------
    groups
        Every group of the design's sweep.
    design
        The stored design (:meth:`qlwr.experiments.design.Design.to_dict`).
    seed
        Seed of the bootstrap intervals; each interval draws from its own stream,
        named by arena, cell and controller, so a cell evaluated later leaves the
        others' intervals as they were.

    Returns
    -------
    list of str
        Markdown lines (empty when no cell has both groups).
    """
    from qlwr.experiments.summaries import summarize_group

    arenas = design["shared"]["arenas"]
    rows = []
    for arena in arenas:
        for name in design["order"]:
            table, lwr = table_and_lwr(cell_groups(groups, name), arena, arenas[0])
            if table is None or lwr is None:
                continue
            t = summarize_group(table, _stream(seed, arena, name, "table"))
            w = summarize_group(lwr, _stream(seed, arena, name, "lwr"))
            rows.append(
                f"| {arena} | {name} | {t['seeds']} | {_interval(t)} | {_interval(w)} | "
                f"{_number(w['mean'] - t['mean'], sign=True)} |"
            )
    if not rows:
        return []
    return [
        "## Across cells: LWR n = 2 against the table",
        "",
        f"Mean steps to the first collision (censored runs counted at the cap) with their "
        f"95% intervals, tables learned in {arenas[0]}. A descriptive comparison: each "
        "cell's section judges LWR against the table.",
        "",
        "| arena | cell | seeds | Q-table | LWR n=2 | LWR - table |",
        "| --- | --- | ---: | --- | --- | ---: |",
        *rows,
    ]


def contrast_lines(
    groups: list[ConditionGroup], design: dict[str, Any], seed: int = 0
) -> list[str]:
    """The design's contrasts of the cells' LWR-minus-table gains in the first arena
    (:func:`qlwr.analysis.compare.gain_contrasts`), Holm across them.

    Parameters
    ----------
    groups
        Every group of the design's sweep.
    design
        The stored design (:meth:`qlwr.experiments.design.Design.to_dict`).
    seed
        Seed of the bootstrap.

    Returns
    -------
    list of str
        Markdown lines (empty without contrasts).
    """
    from qlwr.analysis.compare import gain_contrasts
    from qlwr.analysis.samples import sample_of
    from qlwr.analysis.text import level_text
    from qlwr.analysis.verdicts import holm_levels

    contrasts = design.get("contrasts") or {}
    if not contrasts:
        return []
    first = design["shared"]["arenas"][0]
    cells = {}
    for name in dict.fromkeys(c for w in contrasts.values() for c in w):
        table, lwr = table_and_lwr(cell_groups(groups, name), first, first)
        if table is not None and lwr is not None:
            cells[name] = (sample_of(lwr), sample_of(table))
    tau = float(design["shared"].get("max_steps") or 0) or None
    if not cells or tau is None:
        found = []
    else:
        found = gain_contrasts(cells, contrasts, tau, rng=seed)
    by_name = {c.a: c for c in found}
    judged = [c for c in found if c.reason is None]
    levels, rejected = holm_levels([c.p_value for c in judged])
    holm = {c.a: (lv, r) for c, lv, r in zip(judged, levels, rejected, strict=True)}
    rows = []
    for name, weights in contrasts.items():
        terms = " ".join(f"{w:+g} x {c}" for c, w in weights.items())
        c = by_name.get(name)
        if c is None:
            rows.append(f"| {name} | {terms} | n/a | not judged: not evaluated yet |")
            continue
        if c.reason is not None:
            rows.append(
                f"| {name} | {terms} | {_number(c.estimate, True)} | not judged: {c.reason} |"
            )
            continue
        level, rej = holm[name]
        lo, hi = c.interval(level)
        shown = ("shown > 0" if c.estimate > 0 else "shown < 0") if rej else "not shown"
        rows.append(
            f"| {name} | {terms} | {_number(c.estimate, True)} ({level_text(level)} CI "
            f"{_number(lo, True)} to {_number(hi, True)}, {c.seeds} seeds) | {shown} |"
        )
    return [
        "## Across cells: contrasts of the LWR gain",
        "",
        f"The gain of a cell is LWR n = 2's restricted mean minus the table's, in {first}, "
        "steps to the first collision; each contrast weighs the cells' gains, the cells' "
        "seeds drawn independently (different tables), Holm across the contrasts.",
        "",
        "| contrast | cells | estimate (Holm-level CI) | verdict |",
        "| --- | --- | --- | --- |",
        *rows,
    ]


def _interval(summary: dict[str, Any]) -> str:
    return f"{_number(summary['mean'])} ({_number(summary['lo'])} to {_number(summary['hi'])})"


def _number(x: float, sign: bool = False) -> str:
    import math

    if not math.isfinite(x):
        return "n/a"
    return f"{x:+,.0f}" if sign else f"{x:,.0f}"


def _read(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _saved_context(folder: Path) -> dict[str, Any]:
    """The report notes the reproduction recorded in ``run.json``."""
    from qlwr.experiments.reproduce import RUN_FILE

    return _read(folder / RUN_FILE).get("report") or {}


def evaluating_versions(folder: Path) -> dict[str, list[str]]:
    """``{cell: [code version, ...]}``: per cell, the code versions of the invocations
    recorded in ``folder/run.json`` (the last one and ``earlier_runs``) whose
    first-collision stage ran, or continued, with the cell among their cells, oldest
    first."""
    from qlwr.experiments.reproduce import RUN_FILE

    record = _read(folder / RUN_FILE)
    out: dict[str, list[str]] = {}
    for rec in [*record.get("earlier_runs", []), record]:
        if (rec.get("stage_status") or {}).get("first_collision") not in ("ran", "continued"):
            continue
        version = rec.get("code_version")
        for cell in rec.get("cells_run") or []:
            if version and version not in out.setdefault(cell, []):
                out[cell].append(version)
    return out


def save_cell_context(folder: Path, notes: list[str], figures: dict[str, str]) -> Path:
    """Write a cell's report notes and run figures (``{title: file name}`` in
    ``folder/figures``) to ``folder/CONTEXT_FILE``, read when its section is rendered."""
    from qlwr._files import atomic_write_text

    path = folder / CONTEXT_FILE
    text = json.dumps({"notes": notes, "figures": figures}, indent=1)
    atomic_write_text(path, text + "\n")
    return path


def demote(text: str, cell: str) -> list[str]:
    """A cell's report as a section of the design's: its title replaced by the cell's,
    headings one level down, figure paths from the design's folder."""
    lines = text.splitlines()
    out = [f"## Cell `{cell}`"]
    for line in lines[1:]:
        if line.startswith("#"):
            line = "#" + line
        out.append(re.sub(r"`figures/", f"`{CELLS_DIR}/{cell}/figures/", line))
    return out


def evaluation_progress(
    conds: list[dict[str, Any]],
    runs: np.ndarray,
    metrics: dict[str, dict[str, float | None]],
    runs_per_condition: int,
) -> dict[str, tuple[int, int]]:
    """How far each cell's evaluation has come: ``{cell: (complete, conditions)}``.

    A first-collision condition is complete with all its ``runs_per_condition`` runs
    stored, a recovery condition with its measurements. The shared conditions (random
    and always-forward, tagged with no cell) count in every cell, since every cell's
    section uses them.

    Parameters
    ----------
    conds, runs, metrics
        The sweep's conditions, runs and measurements, as the store returns them.
    runs_per_condition
        The design's ``runs``.

    Returns
    -------
    dict
        For every cell with conditions in the store.
    """
    ids, counts = np.unique(runs["condition_id"], return_counts=True)
    n_runs = dict(zip(ids.tolist(), counts.tolist(), strict=True))

    def complete(c: dict[str, Any]) -> bool:
        if c["params"].get("experiment") == "recovery":
            return bool(metrics.get(c["condition_id"]))
        return n_runs.get(c["condition_id"], 0) >= runs_per_condition

    shared = [complete(c) for c in conds if "cell" not in c["params"]]
    out: dict[str, tuple[int, int]] = {}
    for c in conds:
        cell = c["params"].get("cell")
        if cell is not None:
            done, total = out.get(cell, (sum(shared), len(shared)))
            out[cell] = (done + complete(c), total + 1)
    return out


def deviation_lines(folder: Path) -> list[str]:
    """The report's section of departures from the preregistration.

    A design is preregistered: whatever departs from the written plan while or after it
    runs (an interim look, a change of machine or code, a cell cut short) is recorded by
    hand, as Markdown, in ``folder/DEVIATIONS_FILE`` and shown here verbatim, so that
    the report never reads as if the plan had been followed when it was not.
    """
    path = folder / DEVIATIONS_FILE
    if path.is_symlink() and not path.exists():
        raise ValueError(
            f"{path}: a link to {os.readlink(path)}, which does not exist; expected the "
            "deviations from the preregistration (a Markdown file), or no file for none"
        )
    try:
        body = path.read_text(encoding="utf-8").strip().splitlines()
    except FileNotFoundError:
        body = []
    if not body:
        body = [f"None recorded (`{DEVIATIONS_FILE}` next to the store lists them)."]
    return ["## Deviations from the preregistration", "", *body]


def write_design_report(store_path: str | Path, out_dir: str | Path | None = None) -> Path:
    """Render ``OUT/report.md`` and ``OUT/cells/<cell>/report.md`` of a design's store.

    Parameters
    ----------
    store_path
        The design's results store (``OUT/results.sqlite``).
    out_dir
        Where to write (default: the store's folder, whose ``cells/<cell>/`` give the
        cells' figures, notes and mechanism results and ``run.json`` the design's notes).
        A cell with no conditions in the store yet is listed as not evaluated, and a
        cell whose evaluation is not complete (:func:`evaluation_progress`) as in
        progress: its results are left out of every table until all its runs are in,
        as the preregistration says ("nothing is analysed before its cell's evaluation
        is complete").

    Returns
    -------
    Path
        ``out_dir/report.md``.

    Raises
    ------
    ValueError
        If the store holds no design.
    """
    from qlwr.experiments.report import ReportInputs, render_report
    from qlwr.experiments.reproduce import SWEEP_ID
    from qlwr.experiments.saved_results import folder_results
    from qlwr.sim.arena import load_arena

    store_path = Path(store_path)
    out = Path(out_dir) if out_dir is not None else store_path.parent
    with ResultsStore(store_path, readonly=True) as store:
        sweep = store.sweep(SWEEP_ID)
        conds, runs, metrics = (
            store.conditions(SWEEP_ID),
            store.runs(SWEEP_ID),
            store.metrics(SWEEP_ID),
        )
    if not is_design_sweep(sweep):
        raise ValueError(f"{store_path}: sweep {SWEEP_ID!r} is not a design's")
    design = sweep["config"]["design"]
    progress = evaluation_progress(conds, runs, metrics, int(design["shared"]["runs"]))
    shown = {cell for cell, (done, total) in progress.items() if done == total}
    groups = [
        g
        for g in build_groups(conds, runs, metrics)
        if "cell" not in g.params or g.params["cell"] in shown
    ]
    context = _saved_context(store_path.parent)
    names = list(design["shared"]["arenas"])
    arenas = [load_arena(a) for a in names]
    lines = [
        f"# qlwr design report: {design['name']}",
        "",
        f"Sweep `{SWEEP_ID}` in `{store_path.name}`, code version `{sweep.get('code_version')}`, "
        f"created {sweep.get('created')}. {len(design['order'])} cells, each a section below "
        "(and on its own in `cells/<cell>/report.md`); the random and always-forward "
        "controllers use no table and are shared by the cells with the same robot.",
        "",
        *[f"> {n}" for n in context.get("notes", [])],
        "",
        "| cell | preset | updates per table | seeds |",
        "| --- | --- | ---: | --- |",
    ]
    for name in design["order"]:
        c = design["cells"][name]
        lines.append(f"| {name} | `{c['preset']}` | {c['train_steps']:,} | {c['seeds']} |")
    lines += ["", *deviation_lines(store_path.parent)]
    across = across_cells_lines(groups, design)
    if across:
        lines += ["", *across]
    contrasts = contrast_lines(groups, design)
    if contrasts:
        lines += ["", *contrasts]
    running = [n for n in design["order"] if n in progress and n not in shown]
    if running:
        lines += [
            "",
            "Evaluation in progress, so not shown until it is complete (the "
            "preregistration: nothing is analysed before its cell's evaluation is "
            "complete): "
            + ", ".join(f"`{n}` ({progress[n][0]} of {progress[n][1]} conditions)" for n in running)
            + ".",
        ]
    waiting = [n for n in design["order"] if n not in shown]
    not_started = [n for n in waiting if n not in progress]
    if not_started:
        lines += ["", f"Not evaluated yet: {', '.join(f'`{n}`' for n in not_started)}."]
    versions = evaluating_versions(store_path.parent)
    for name in design["order"]:
        if name in waiting:
            continue
        evaluated = (
            [
                "Evaluated by the invocations on code version "
                + ", ".join(f"`{v}`" for v in versions[name])
                + " (run.json: those whose first-collision runs ran with this cell among theirs)."
            ]
            if versions.get(name)
            else []
        )
        source = store_path.parent / CELLS_DIR / name
        saved = _read(source / CONTEXT_FILE)
        target = out / CELLS_DIR / name
        inputs = ReportInputs(
            store_file=store_path.name,
            sweep_id=SWEEP_ID,
            sweep={**sweep, "config": cell_config(design, name)},
            groups=cell_groups(groups, name),
            arena_names=names,
            arenas=arenas,
            mechanism=folder_results(source)["mechanism"],
            notes=[*evaluated, *saved.get("notes", [])],
            extra_figures=dict(saved.get("figures", {})),
            figure_source=source,
        )
        cell_report = render_report(inputs, target)
        lines += ["", *demote(cell_report.read_text(encoding="utf-8"), name)]
    out.mkdir(parents=True, exist_ok=True)  # also when no cell has a section yet
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return report
