"""What a report is rendered from (:class:`ReportInputs`): a results store and its
folder, or an export."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from qlwr.experiments.results import ConditionGroup, load_groups
from qlwr.experiments.saved_results import folder_results
from qlwr.sweeps.store import ResultsStore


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
    from qlwr.experiments.design_report import is_design_sweep

    if is_design_sweep(ex.sweep):
        # Its cells' sections need the cells' folders beside the store, which the export
        # does not carry: refused before any figure is drawn.
        raise ValueError(
            f"{ex.path}: the export of a design; its report, a section per cell, is rendered "
            f"from the design's store: qlwr report {Path(ex.path).parent / ex.store_file}"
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
