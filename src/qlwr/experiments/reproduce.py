"""The reproduction, end to end: train, evaluate, measure recovery, report.

Every stage is resumable: training runs continue from their checkpoints, the sweep
skips the chunks already in the store, and the report is rebuilt from the store.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from qlwr._workers import FolderLock
from qlwr.experiments.protocol import (
    ProtocolConfig,
    build_conditions,
    plan_chunks,
    work_first_collision,
    work_recovery,
)
from qlwr.experiments.runner import ProgressPrinter, code_version, run_sweep
from qlwr.experiments.store import ResultsStore

SWEEP_ID = "reproduce"
STORE_FILE = "results.sqlite"


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def executor_for(cluster: str | None):
    """The executor context for ``--cluster``: a local process pool by default,
    ``"local"`` for a Dask cluster that qlwr starts on 127.0.0.1, or a scheduler address."""
    from qlwr.experiments.cluster import get_executor

    if cluster in (None, "", "processes"):
        return get_executor(None)
    if cluster == "local":
        return get_executor("local-cluster")
    return get_executor(cluster)


def train_stage(
    cfg: ProtocolConfig, runs_dir: Path, log: Callable[[str], None] = _log
) -> dict[tuple[str, int], str]:
    """Train (or resume, or reuse) every Q-table the protocol needs."""
    from qlwr.learn.parallel import run_dir_for, train_seeds
    from qlwr.learn.trainer import TrainConfig, load_run

    main = cfg.arenas[0]
    needed = [main] + ([a for a in cfg.arenas if a != main] if cfg.train_in_each_arena else [])
    run_dirs: dict[tuple[str, int], str] = {}
    for arena in needed:
        base = TrainConfig.from_preset(
            cfg.preset, arena=arena, steps=cfg.train_steps, seed=cfg.seeds[0]
        )
        todo = []
        for seed in cfg.seeds:
            wanted = replace(base, seed=seed)
            d = run_dir_for(wanted, runs_dir)
            run_dirs[(arena, seed)] = str(d)
            try:
                # A finished table is reused only if every parameter matches; a table
                # of another preset or budget is resumed (and refused if it differs).
                done = load_run(d).config.to_dict() == wanted.to_dict()
            except (FileNotFoundError, ValueError):
                done = False
            if not done:
                todo.append(seed)
        if not todo:
            log(f"training {arena}: {len(cfg.seeds)} tables already trained")
            continue
        log(f"training {arena}: seeds {todo}, {cfg.train_steps:,} updates each ...")
        start = time.perf_counter()
        last = [0.0]
        n_todo = len(todo)

        def progress(latest, arena=arena, last=last, n_todo=n_todo):
            now = time.perf_counter()
            if now - last[0] < 5.0:
                return
            last[0] = now
            done = sum(p.step for p in latest.values())
            total = cfg.train_steps * n_todo
            rate = sum(p.steps_per_s for p in latest.values())
            eta = (total - done) / rate if rate > 0 else float("nan")
            log(f"  {arena}: {done / total:5.1%}  {rate:,.0f} updates/s  ETA {eta:,.0f} s")

        train_seeds(base, todo, runs_dir, resume=True, progress=progress)
        log(f"  {arena}: done in {time.perf_counter() - start:.0f} s")
    return run_dirs


def mechanism_stage(
    out: Path, cfg: ProtocolConfig, run_dirs: dict, log: Callable[[str], None] = _log
) -> Path:
    """Switch points, turn moments and sample-point variants (5.6) of the first table
    of the main arena, into ``out/mechanism.json`` (kept if already there)."""
    import json

    from qlwr.learn.checkpoint import atomic_write_text
    from qlwr.learn.trainer import load_run
    from qlwr.study.mechanism import MECHANISM_FILE, measure_mechanism

    path = out / MECHANISM_FILE
    if path.exists():
        log("mechanism: already measured")
        return path
    log("mechanism: switch points, turn moments, sample-point variants ...")
    run = load_run(run_dirs[(cfg.arenas[0], cfg.seeds[0])])
    result = measure_mechanism(
        run, n_runs=min(cfg.runs, 100), max_steps=cfg.max_steps, seed=cfg.base_seed
    )
    atomic_write_text(path, json.dumps(result, indent=1) + "\n")
    return path


def reproduce(
    out_dir: str | Path,
    cfg: ProtocolConfig,
    cluster: str | None = None,
    resume: bool = False,
    log: Callable[[str], None] = _log,
    sensitivity: bool = False,
) -> Path:
    """Run the whole reproduction into ``out_dir``; return the report's path.

    With ``sensitivity`` a last stage retrains the variants of
    :mod:`qlwr.study.sensitivity` (the protocol's budget, its first two seeds) into
    ``out_dir/sensitivity`` and the report gains their verdicts.
    """
    from qlwr.experiments.cluster import check_cluster

    # Everything the work will need is checked before anything is written: the
    # arenas, the preset and the cluster.
    cfg.check_inputs()
    check_cluster(cluster)
    out = Path(out_dir)
    store_path = out / STORE_FILE
    if store_path.exists() and not resume:
        raise ValueError(
            f"{store_path}: already holds a reproduction; pass --resume to continue it "
            "or choose another --out"
        )
    # One reproduction per folder at a time; the OS frees the lock if this one dies.
    with FolderLock(out, "qlwr reproduce"):
        return _reproduce(out, cfg, cluster, resume, log, sensitivity)


def _reproduce(
    out: Path,
    cfg: ProtocolConfig,
    cluster: str | None,
    resume: bool,
    log: Callable[[str], None],
    sensitivity: bool,
) -> Path:
    from qlwr.experiments.report import write_report
    from qlwr.experiments.reproduce_figures import write_run_figures

    store_path = out / STORE_FILE
    started = time.perf_counter()
    run_dirs = train_stage(cfg, out / "runs", log)
    with ResultsStore(store_path) as store:
        store.create_sweep(SWEEP_ID, cfg.to_dict(), code_version(), resume=resume)
        planned = build_conditions(cfg, run_dirs)
        ids = [(store.add_condition(SWEEP_ID, pc.condition), pc) for pc in planned]
        chunks = plan_chunks(ids, cfg)
        n_runs = sum(c.n_runs for c in chunks["first_collision"])
        log(
            f"evaluating {len(ids)} conditions: {n_runs:,} runs in "
            f"{len(chunks['first_collision'])} chunks, {len(chunks['recovery'])} recovery runs"
        )
        with executor_for(cluster) as executor:
            run_sweep(
                store,
                SWEEP_ID,
                chunks["first_collision"],
                work_first_collision,
                executor=executor,
                progress=ProgressPrinter(every_s=5.0),
                resume=True,
            )
            log("recovery and coverage runs ...")
            run_sweep(
                store,
                SWEEP_ID,
                chunks["recovery"],
                work_recovery,
                executor=executor,
                progress=ProgressPrinter(every_s=5.0),
                resume=True,
            )
        store.set_sweep_status(SWEEP_ID, "done")
    mechanism_stage(out, cfg, run_dirs, log)
    if sensitivity:
        from qlwr.study.sensitivity import run_sensitivity

        log("sensitivity: retraining with each study choice reverted to the thesis ...")
        seeds = tuple(cfg.seeds[:2])
        run_sensitivity(out / "sensitivity", cfg.train_steps, seeds, log=log, base=cfg.preset)
    log("writing the report ...")
    extra = write_run_figures(out, cfg, run_dirs)
    elapsed = time.perf_counter() - started
    notes = [f"This run took {elapsed:,.0f} s on this machine (all stages, including any resumed)."]
    if cfg.train_steps < 650_000_000 or cfg.runs < 300:
        notes.append(
            "This is a reduced-budget run (`--quick` or custom flags): fewer training "
            "updates, runs and seeds than the thesis. Its verdicts say what this budget "
            "shows, not what the thesis-scale run shows."
        )
    report = write_report(store_path, SWEEP_ID, out, extra_figures=extra, notes=notes)
    return report
