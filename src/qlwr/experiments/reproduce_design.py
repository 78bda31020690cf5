"""``qlwr reproduce --design``: every cell of a design trained, evaluated in one store.

The cells' tables are trained in the design's order into ``OUT/runs/<cell>/<run>``
(the folders of :func:`qlwr.learn.parallel.run_dir_for`, so a folder that
``qlwr train --seeds N --preset PATH --out OUT/runs/<cell>`` trained is the cell's
table). A cell that ``extends`` another starts each shared seed from a copy of that
cell's finished run and trains it on to its own budget. Then one sweep evaluates
every cell's conditions, each tagged with its cell, into ``OUT/results.sqlite``; the
random and always-forward controllers, which use no table, are evaluated once per
arena for every cell with the first cell's robot. The report has one section per
cell (:mod:`qlwr.experiments.design_report`) and ``OUT/run.json`` records the design.
"""

from __future__ import annotations

import json
import shutil
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from qlwr._json import canonical_json, config_differences
from qlwr._workers import LOCK_FILE, FolderLock
from qlwr.experiments.design import Cell, Design
from qlwr.experiments.design_report import CELLS_DIR
from qlwr.experiments.protocol import (
    PlannedCondition,
    baseline_conditions,
    build_conditions,
    control_seeds,
)
from qlwr.experiments.reproduce import (
    ALREADY_DONE,
    CONTINUED,
    RAN,
    STORE_FILE,
    SWEEP_ID,
    RunRecord,
    _log,
    _stage,
    evaluate_stages,
    is_trained,
    mechanism_stage,
    refuse_other_config,
    refuse_without_resume,
    train_stage,
)
from qlwr.sweeps.runner import code_version
from qlwr.sweeps.store import ResultsStore

RUNS_DIR = "runs"
"""``OUT/runs/<cell>/``: each cell's run folders."""

RunDirs = dict[tuple[str, int], str]


def design_config(design: Design) -> dict[str, Any]:
    """The configuration stored with the design's sweep (and compared on resume)."""
    return {"design": design.to_dict()}


def wanted_runs(cell: Cell) -> dict[tuple[str, int], Any]:
    """``(arena, seed) -> TrainConfig`` of every table the cell learns."""
    from qlwr.learn.trainer import TrainConfig

    cfg = cell.protocol
    main = cfg.arenas[0]
    arenas = [main] + (list(cfg.arenas[1:]) if cfg.train_in_each_arena else [])
    out = {}
    for arena in arenas:
        base = TrainConfig.from_preset(cfg.preset, arena=arena, steps=cfg.train_steps)
        for seed in cfg.seeds if arena == main else control_seeds(cfg):
            out[(arena, seed)] = replace(base, seed=seed)
    return out


def check_run_folders(cells: Sequence[Cell], runs_root: Path) -> None:
    """Refuse, before any work, a run folder that holds a run of another configuration
    or that another process is training.

    A folder with a checkpoint must hold a run of its cell's parameters at most as
    long as the cell's budget (a shorter run is trained on); the message names the
    folder and every differing parameter with both values.

    Raises
    ------
    ValueError
        For a run of another configuration.
    qlwr._workers.FolderLockedError
        For a folder a live process holds (``qlwr train`` still running in it); the
        message names its PID.
    """
    from qlwr.learn.parallel import run_dir_for
    from qlwr.learn.trainer import saved_config

    for cell in cells:
        if cell.tables_from is not None:
            adopted_runs(cell)  # finished runs of the cell's parameters, or refused
            continue
        for wanted in wanted_runs(cell).values():
            d = run_dir_for(wanted, runs_root / cell.name)
            if (d / LOCK_FILE).exists():
                FolderLock(d, "qlwr reproduce").release()  # refused while held
            saved = saved_config(d)
            if saved is None:
                continue
            have, want = saved.to_dict(), wanted.to_dict()
            diff = config_differences(
                {k: v for k, v in have.items() if k != "steps"},
                {k: v for k, v in want.items() if k != "steps"},
            )
            if diff:
                raise ValueError(
                    f"{d}: holds a run of another configuration than cell {cell.name!r} "
                    f"({'; '.join(diff)}); move it away or use another --out"
                )
            if saved.steps > wanted.steps:
                raise ValueError(
                    f"{d}: holds a run of {saved.steps:,} updates, more than cell "
                    f"{cell.name!r}'s {wanted.steps:,}; a run is never shortened"
                )


def adopted_runs(cell: Cell) -> RunDirs:
    """``(arena, seed) -> run folder`` of a cell that evaluates the finished tables in
    its ``tables_from`` folder (which it only reads).

    Raises
    ------
    ValueError
        If a run the cell needs is missing there or is not finished with the cell's
        preset and budget; the message names the folder and the design field.
    """
    from qlwr.learn.parallel import run_dir_for

    folder = cell.tables_from
    if folder is None:
        raise ValueError(f"cell {cell.name!r} has no tables_from")
    out: RunDirs = {}
    for key, wanted in wanted_runs(cell).items():
        d = run_dir_for(wanted, folder)
        if not is_trained(wanted, d):
            raise ValueError(
                f"{d}: cell {cell.name!r} (tables_from) needs a finished run of its preset "
                f"and {cell.train_steps:,} updates here"
            )
        out[key] = str(d)
    return out


def extend_runs(
    cell: Cell, design: Design, runs_root: Path, log: Callable[[str], None] = _log
) -> list[Path]:
    """Start each seed of ``cell`` shared with the cell it extends from a copy of that
    cell's finished run (same arena and seed); return the folders created.

    A seed whose folder exists already (copied or trained earlier) is left alone;
    the source folder is only read. The copy is written beside the target and renamed
    into place, so an interrupted copy leaves no half folder.

    Raises
    ------
    ValueError
        If a source run is not finished with its cell's parameters.
    """
    from qlwr.learn.parallel import run_dir_for

    if cell.extends is None:
        return []
    source = design.cell(cell.extends)
    theirs = wanted_runs(source)
    made = []
    for key, wanted in wanted_runs(cell).items():
        if key not in theirs:
            continue
        src = run_dir_for(theirs[key], runs_root / source.name)
        dst = run_dir_for(wanted, runs_root / cell.name)
        if dst.exists():
            continue
        if not is_trained(theirs[key], src):
            raise ValueError(
                f"{src}: cell {cell.name!r} extends this run, which is not finished with "
                f"cell {source.name!r}'s parameters"
            )
        partial = dst.with_name(f".{dst.name}.partial")
        shutil.rmtree(partial, ignore_errors=True)
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(src, partial, ignore=shutil.ignore_patterns(LOCK_FILE))
        partial.rename(dst)
        log(f"{cell.name}: {dst.name} continues {src} ({source.train_steps:,} updates)")
        made.append(dst)
    return made


def design_conditions(
    design: Design, run_dirs: dict[str, RunDirs], cells: Sequence[Cell] | None = None
) -> list[PlannedCondition]:
    """The conditions of ``cells`` (default: every cell), each tagged with its cell.

    The random and always-forward first-collision conditions use no table: one of
    each per arena, evaluated with the first cell's preset and carrying no cell,
    serves every cell whose robot is the first cell's (they are part of every
    invocation, whichever cells it runs); a cell with another robot has its own.

    Parameters
    ----------
    design
        The design.
    run_dirs
        ``cell name -> {(train_arena, seed): run folder}`` of the cells evaluated.
    cells
        The cells to evaluate (in the design's order).
    """
    from qlwr.presets import load_preset

    first = design.cells[0].protocol
    robot = load_preset(first.preset).robot
    shared = replace(first, cell=None)
    planned = [pc for arena in first.arenas for pc in baseline_conditions(shared, arena)]
    for cell in design.cells if cells is None else cells:
        shares = load_preset(cell.protocol.preset).robot == robot
        for pc in build_conditions(cell.protocol, run_dirs[cell.name]):
            c = pc.condition
            if shares and c.train_seed is None and c.controller in ("random", "forward"):
                continue
            planned.append(pc)
    return planned


def select_cells(design: Design, names: Sequence[str] | None) -> list[Cell]:
    """The cells named (in the design's order; ``None``: every cell).

    Raises
    ------
    ValueError
        For a name that is no cell of the design, or a cell that extends one left out
        whose runs are not finished yet.
    """
    if names is None:
        return list(design.cells)
    known = [c.name for c in design.cells]
    for name in names:
        if name not in known:
            raise ValueError(
                f"--cells: {name!r} is no cell of {design.path}; expected some of "
                f"{', '.join(known)}"
            )
    return [c for c in design.cells if c.name in names]


def _check_sources(design: Design, cells: Sequence[Cell], runs_root: Path) -> None:
    """Every cell extended by one of ``cells`` but left out of them is trained already."""
    from qlwr.learn.parallel import run_dir_for

    chosen = {c.name for c in cells}
    for cell in cells:
        if cell.extends is None or cell.extends in chosen:
            continue
        source = design.cell(cell.extends)
        for wanted in wanted_runs(source).values():
            d = run_dir_for(wanted, runs_root / source.name)
            if not is_trained(wanted, d):
                raise ValueError(
                    f"--cells: cell {cell.name!r} extends {source.name!r}, whose run {d} is "
                    f"not finished; add {source.name} to --cells"
                )


def reproduce_design(
    out_dir: str | Path,
    design: Design,
    cluster: str | None = None,
    resume: bool = False,
    log: Callable[[str], None] = _log,
    command: Sequence[str] | None = None,
    cells: Sequence[str] | None = None,
    train_only: bool = False,
) -> Path:
    """Train, evaluate and report the cells of ``design`` into ``out_dir``.

    Parameters
    ----------
    out_dir
        The output folder: ``results.sqlite``, ``report.md``, ``run.json``,
        ``runs/<cell>/`` and ``cells/<cell>/``.
    design
        The design (:func:`qlwr.experiments.design.load_design`).
    cluster
        ``None``: local processes; ``"local"``: a Dask cluster on 127.0.0.1; a
        scheduler address ``tcp://HOST:PORT``.
    resume
        Continue a reproduction of the same design in ``out_dir``.
    log
        Where progress lines go.
    command
        Recorded in ``run.json`` (default ``sys.argv``).
    cells
        The names of the cells to train and evaluate now (default: every cell); the
        store keeps the whole design, so later invocations add the others.
    train_only
        Train (or resume) the chosen cells' tables and stop before the evaluation; a
        later invocation with ``resume`` finds them trained and evaluates them.

    Returns
    -------
    Path
        The report, or with ``train_only`` the folder's ``run.json``.

    Raises
    ------
    ValueError
        Before any work: for a bad cluster; a folder holding a reproduction without
        ``resume``; with ``resume``, a store of another design or protocol (naming
        each differing field with both values); a run folder of another configuration;
        an unknown cell in ``cells``.
    qlwr._workers.FolderLockedError
        Before any work, for a run folder another process is training.
    """
    from qlwr.sweeps.cluster import check_cluster

    chosen = select_cells(design, cells)
    for cell in design.cells:
        cell.protocol.check_inputs()
    check_cluster(cluster)
    out = Path(out_dir)
    store_path = out / STORE_FILE
    refuse_without_resume(store_path, resume)
    if store_path.exists():
        refuse_other_config(store_path, design_config(design), "design")
    check_run_folders(chosen, out / RUNS_DIR)
    _check_sources(design, chosen, out / RUNS_DIR)
    with FolderLock(out, "qlwr reproduce"):
        argv = list(sys.argv if command is None else command)
        record = DesignRunRecord(out, design, argv, cluster, [c.name for c in chosen])
        return _reproduce_design(out, design, chosen, cluster, resume, log, record, train_only)


def _reproduce_design(
    out: Path,
    design: Design,
    chosen: list[Cell],
    cluster: str | None,
    resume: bool,
    log: Callable[[str], None],
    record: DesignRunRecord,
    train_only: bool = False,
) -> Path:
    from qlwr.experiments.design_report import (
        cell_notes,
        save_cell_context,
        write_design_report,
    )
    from qlwr.experiments.reproduce_figures import write_run_figures

    store_path = out / STORE_FILE
    record.save()
    run_dirs: dict[str, RunDirs] = {}
    for cell in chosen:
        if cell.tables_from is not None:
            run_dirs[cell.name] = adopted_runs(cell)
            log(f"{cell.name}: evaluating the tables in {cell.tables_from}")
            continue
        folder = out / RUNS_DIR / cell.name
        before = folder.is_dir() and any(folder.iterdir())
        copied = extend_runs(cell, design, out / RUNS_DIR, log)
        run_dirs[cell.name] = train_stage(cell.protocol, folder, log, record)
        stage = f"{cell.name}/train_{Path(cell.protocol.arenas[0]).stem}"
        if copied and not before and record.stage_status.get(stage) == CONTINUED:
            # Continued from the copies made just now, not from an earlier invocation.
            record.add_stage(stage, record.stages[stage], RAN)
    if train_only:
        record.save()
        log(f"trained {len(chosen)} cells; --resume without --train-only evaluates them")
        return record.path
    first = design.cells[0].protocol
    with ResultsStore(store_path) as store:
        store.create_sweep(SWEEP_ID, design_config(design), code_version(), resume=resume)
        planned = design_conditions(design, run_dirs, chosen)
        label = f"evaluating {len(chosen)} of {len(design.cells)} cells"
        evaluate_stages(store, planned, first, cluster, record, log, label=label)
    for cell in chosen:
        if "powers" not in cell.fields:
            continue  # the mechanism (5.6) is measured where the n-curve is
        folder = out / CELLS_DIR / cell.name
        folder.mkdir(parents=True, exist_ok=True)
        with _stage(record, f"{cell.name}/mechanism", log) as stage:
            from qlwr.study.mechanism import MECHANISM_FILE

            if (folder / MECHANISM_FILE).exists():
                stage.status = ALREADY_DONE
            mechanism_stage(folder, cell.protocol, run_dirs[cell.name], log)
    with _stage(record, "report", log):
        log("writing the report ...")
        for cell in chosen:
            folder = out / CELLS_DIR / cell.name
            figures = write_run_figures(folder, cell.protocol, run_dirs[cell.name])
            # Beside the cell's figures, so a later invocation of other cells keeps them.
            save_cell_context(folder, cell_notes(cell), figures)
        record.report = {"notes": [record.timing_note()]}
        record.save()
        report = write_design_report(store_path, out)
    record.save(complete=True)
    log(f"done in {record.wall_s():,.0f} s; stage times in {record.path}")
    return report


class DesignRunRecord(RunRecord):
    """``OUT/run.json`` of a design: :class:`~qlwr.experiments.reproduce.RunRecord`
    with ``design`` (the file), ``cells`` (each with its preset's values, budget and
    seeds) in place of the single protocol's ``preset``, ``train_steps`` and ``seeds``,
    and the stored design as ``protocol``."""

    def __init__(
        self,
        out: Path,
        design: Design,
        command: list[str],
        cluster: str | None,
        cells_run: list[str] | None = None,
    ) -> None:
        self.design = design  # before the base class reads the earlier records
        self.cells_run = list(cells_run or [c.name for c in design.cells])
        super().__init__(out, design.cells[0].protocol, command, cluster)

    def _protocol(self) -> dict[str, Any]:
        return json.loads(canonical_json(design_config(self.design)))

    def to_dict(self, complete: bool = False) -> dict[str, Any]:
        """The record as written to ``run.json``."""
        data = super().to_dict(complete)
        for key in ("preset", "train_steps", "seeds"):
            data.pop(key)
        cells = [
            {
                "name": c.name,
                "preset": c.preset,
                "preset_values": c.preset_values,
                "train_steps": c.train_steps,
                "seeds": list(c.seeds),
                "extends": c.extends,
                "train_in": c.fields.get("train_in"),
            }
            for c in self.design.cells
        ]
        return {
            "design": str(self.design.path),
            "name": self.design.name,
            "cells": cells,
            "cells_run": self.cells_run,
            **data,
        }
