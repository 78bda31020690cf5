"""The reproduction, end to end: train, evaluate, measure recovery, report.

Every stage is resumable: training runs continue from their checkpoints, the sweep
skips the chunks already in the store, and the report is rebuilt from the store.

Each stage is timed and the times are printed as the stages end; ``OUT/run.json``
(:data:`RUN_FILE`, see :class:`RunRecord`) records them with the command, the code
version, the protocol and the machine, rewritten after every stage.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from qlwr._json import canonical_json, config_differences
from qlwr._provenance import now_utc
from qlwr._workers import FolderLock
from qlwr.experiments.evaluation import evaluate_planned
from qlwr.experiments.extended import DQN_STEPS
from qlwr.experiments.protocol import PlannedCondition, ProtocolConfig, build_conditions
from qlwr.experiments.saved_results import RUN_FILE
from qlwr.sweeps.runner import ProgressPrinter, SweepSummary, code_version
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import StoreError

SWEEP_ID = "reproduce"
STORE_FILE = "results.sqlite"
RUN_FORMAT_VERSION = 1

RAN, CONTINUED, ALREADY_DONE = "ran", "continued", "already done"
"""How a stage's work was done by this invocation: all of it, the rest of what an
earlier invocation began, or none (finished earlier; recorded as 0 s)."""


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def executor_for(cluster: str | None):
    """The executor context for ``--cluster``: a local process pool by default,
    ``"local"`` for a Dask cluster that qlwr starts on 127.0.0.1, or a scheduler address."""
    from qlwr.sweeps.cluster import get_executor

    if cluster in (None, "", "processes"):
        return get_executor(None)
    if cluster == "local":
        return get_executor("local-cluster")
    return get_executor(cluster)


def train_stage(
    cfg: ProtocolConfig,
    runs_dir: Path,
    log: Callable[[str], None] = _log,
    record: RunRecord | None = None,
) -> dict[tuple[str, int], str]:
    """Train (or resume, or reuse) every Q-table the protocol needs.

    Each arena's training is one stage of ``record`` (``train_ARENA``; a cell's
    protocol prefixes its name, ``CELL/train_ARENA``).
    """
    from qlwr.experiments.protocol import control_seeds
    from qlwr.learn.parallel import SeedsAccount, run_dir_for, train_seeds
    from qlwr.learn.trainer import TrainConfig

    main = cfg.arenas[0]
    needed = [main] + ([a for a in cfg.arenas if a != main] if cfg.train_in_each_arena else [])
    run_dirs: dict[tuple[str, int], str] = {}
    prefix = "" if cfg.cell is None else f"{cfg.cell}/"
    for arena in needed:
        with _stage(record, f"{prefix}train_{Path(arena).stem}", log) as stage:
            base = TrainConfig.from_preset(
                cfg.preset, arena=arena, steps=cfg.train_steps, seed=cfg.seeds[0]
            )
            seeds = cfg.seeds if arena == main else control_seeds(cfg)
            todo = []
            for seed in seeds:
                wanted = replace(base, seed=seed)
                d = run_dir_for(wanted, runs_dir)
                run_dirs[(arena, seed)] = str(d)
                if not is_trained(wanted, d):
                    todo.append(seed)
            if not todo:
                log(f"training {prefix}{arena}: {len(seeds)} tables already trained")
                stage.status = ALREADY_DONE
                continue
            # Seeds resumed from a checkpoint count from it.
            account = SeedsAccount.of_runs(
                [replace(base, seed=s) for s in todo], runs_dir, resume=True
            )
            if any(account.start.values()) or len(todo) < len(seeds):
                stage.status = CONTINUED
            log(f"training {prefix}{arena}: seeds {todo}, {cfg.train_steps:,} updates each ...")
            last = [0.0]

            def progress(latest, arena=arena, last=last, account=account):
                now = time.perf_counter()
                if now - last[0] < 5.0:
                    return
                last[0] = now
                s = account(latest)
                log(
                    f"  {arena}: {s.fraction:5.1%}  {s.steps_per_s:,.0f} updates/s  "
                    f"ETA {s.eta_s:,.0f} s"
                )

            train_seeds(base, todo, runs_dir, resume=True, progress=progress)
    return run_dirs


def is_trained(wanted: Any, run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds the finished run of ``wanted`` (a ``TrainConfig``).

    A finished table is reused only if every parameter matches; a table of another
    preset or budget is resumed by the training (and refused if it differs).
    """
    from qlwr.learn.trainer import load_run

    try:
        return load_run(run_dir).config.to_dict() == wanted.to_dict()
    except (FileNotFoundError, ValueError):
        return False


def mechanism_stage(
    out: Path, cfg: ProtocolConfig, run_dirs: dict, log: Callable[[str], None] = _log
) -> Path:
    """Switch points, turn moments and sample-point variants (5.6) of the first table
    of the main arena, and the action agreement of LWR with every table of the main
    arena (4.4, :mod:`qlwr.study.agreement`), into ``out/mechanism.json`` (kept if
    already there)."""
    from qlwr._files import atomic_write_text
    from qlwr.learn.trainer import load_run
    from qlwr.study.agreement import AGREEMENT_POWERS, action_agreement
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
    log("mechanism: action agreement of LWR with the table, per seed ...")
    result["agreement"] = {
        str(seed): action_agreement(
            load_run(run_dirs[(cfg.arenas[0], seed)]),
            cfg.agreement_powers or AGREEMENT_POWERS,
            n_neighbors=cfg.n_neighbors,
            seed=cfg.base_seed,
        )
        for seed in cfg.seeds
    }
    atomic_write_text(path, json.dumps(result, indent=1) + "\n")
    return path


def evaluate_stages(
    store: ResultsStore,
    planned: Sequence[PlannedCondition],
    cfg: ProtocolConfig,
    cluster: str | None,
    record: RunRecord | None,
    log: Callable[[str], None] = _log,
    *,
    label: str = "evaluating",
) -> None:
    """Evaluate the reproduction's conditions on the executor of ``cluster``
    (:func:`~qlwr.experiments.evaluation.evaluate_planned`, into :data:`SWEEP_ID`),
    each of its two sweeps a stage of ``record``, resuming what the store holds."""

    def staged(name: str, sweep: Callable[[], SweepSummary]) -> SweepSummary:
        with _stage(record, name, log) as stage:
            summary = sweep()
            stage.status = _sweep_status(summary)
        return summary

    with executor_for(cluster) as executor:
        evaluate_planned(
            store,
            SWEEP_ID,
            planned,
            cfg,
            executor,
            lambda kind: ProgressPrinter(every_s=5.0, label=kind),
            log,
            label=label,
            stage=staged,
        )


def refuse_without_resume(store_path: Path, resume: bool) -> None:
    """Refuse to add to a folder that already holds a reproduction unless resuming."""
    if store_path.exists() and not resume:
        raise ValueError(
            f"{store_path}: already holds a reproduction; pass --resume to continue it "
            "or choose another --out"
        )


def reproduce(
    out_dir: str | Path,
    cfg: ProtocolConfig,
    cluster: str | None = None,
    resume: bool = False,
    log: Callable[[str], None] = _log,
    sensitivity: bool = False,
    command: Sequence[str] | None = None,
    extended: bool = False,
    dqn_steps: int = DQN_STEPS,
    curves: Any = None,
) -> Path:
    """Run the whole reproduction into ``out_dir``; return the report's path.

    With ``sensitivity`` a last stage retrains the variants of
    :mod:`qlwr.study.sensitivity` (the protocol's budget, its first two seeds) into
    ``out_dir/sensitivity`` and the report gains their verdicts. With ``extended``
    a stage trains and evaluates the methods beyond the thesis
    (:mod:`qlwr.experiments.extended`) and the report gains their comparison;
    ``dqn_steps`` is the DQN baseline's budget of env steps per seed (0, or a missing
    ``qlwr[deep]``, leaves it out), and ``curves`` (a
    :class:`~qlwr.experiments.curves.CurvesPlan`) adds the learning curves at equal
    experience to that stage (:mod:`qlwr.experiments.curves`).

    ``command`` is recorded in ``out_dir/run.json`` as the command that ran (default:
    ``sys.argv``).

    Raises
    ------
    ValueError
        Before any work: for a bad arena, preset or cluster; for a folder that already
        holds a reproduction without ``resume``; and with ``resume``, for a folder
        whose store holds a reproduction of another protocol (the message names each
        differing field with both values).
    """
    from qlwr.sweeps.cluster import check_cluster

    # Everything the work will need is checked before anything is written: the
    # arenas, the preset, the cluster and the store it would add to.
    cfg.check_inputs()
    check_cluster(cluster)
    out = Path(out_dir)
    store_path = out / STORE_FILE
    refuse_without_resume(store_path, resume)
    if store_path.exists():
        refuse_other_protocol(store_path, cfg)
    # One reproduction per folder at a time; the OS frees the lock if this one dies.
    with FolderLock(out, "qlwr reproduce"):
        record = RunRecord(out, cfg, list(sys.argv if command is None else command), cluster)
        return _reproduce(
            out, cfg, cluster, resume, log, sensitivity, record, extended, dqn_steps, curves
        )


def refuse_other_protocol(store_path: Path, cfg: ProtocolConfig) -> None:
    """Refuse to continue a store whose reproduction ran another protocol.

    Results of two protocols in one store would be reported as one experiment; the
    message names every differing field with the stored and the given value.

    Raises
    ------
    StoreError
        (a ValueError) if the store's reproduction sweep has another configuration.
    """
    refuse_other_config(store_path, cfg.to_dict(), "protocol")


def refuse_other_config(store_path: Path, config: dict[str, Any], what: str) -> None:
    """Refuse to continue a store whose reproduction sweep has another ``config``.

    Parameters
    ----------
    store_path
        The results store.
    config
        The configuration the reproduction would store (plain data).
    what
        What the configuration is, in the message (``protocol``, ``design``).

    Raises
    ------
    StoreError
        Naming every differing field with the stored and the given value.
    """
    if store_path.stat().st_size == 0:
        return  # created but never written: the writer makes it a store
    # Not read-only: a read-only connection to a WAL database leaves -shm and -wal files
    # behind, which a writable one removes again when it closes. Nothing is written.
    with ResultsStore(store_path) as store:
        try:
            stored = store.sweep(SWEEP_ID)["config"]
        except StoreError:
            return  # no reproduction in it yet
    given = json.loads(canonical_json(config))
    differences = config_differences(stored, given)
    if differences:
        raise StoreError(
            f"{store_path}: holds a reproduction of another {what} "
            f"({'; '.join(differences)}); --resume continues the same {what} only: "
            "use another --out, or the stored settings"
        )


def _reproduce(
    out: Path,
    cfg: ProtocolConfig,
    cluster: str | None,
    resume: bool,
    log: Callable[[str], None],
    sensitivity: bool,
    record: RunRecord,
    extended: bool = False,
    dqn_steps: int = DQN_STEPS,
    curves: Any = None,
) -> Path:
    from qlwr.experiments.report import write_report
    from qlwr.experiments.reproduce_figures import write_run_figures

    store_path = out / STORE_FILE
    record.save()
    run_dirs = train_stage(cfg, out / "runs", log, record)
    with ResultsStore(store_path) as store:
        store.create_sweep(SWEEP_ID, cfg.to_dict(), code_version(), resume=resume)
        evaluate_stages(store, build_conditions(cfg, run_dirs), cfg, cluster, record, log)
    with _stage(record, "mechanism", log) as stage:
        if (out / _mechanism_file()).exists():
            stage.status = ALREADY_DONE
        mechanism_stage(out, cfg, run_dirs, log)
    if sensitivity:
        with _stage(record, "sensitivity", log) as stage:
            stage.status = _sensitivity_stage(out, cfg, log)
    if extended:
        from qlwr.experiments.extended import extended_stage

        with _stage(record, "extended", log), executor_for(cluster) as executor:
            extended_stage(
                store_path,
                cfg,
                out / "runs",
                executor,
                code_version(),
                log,
                ProgressPrinter(every_s=5.0, label="extended methods' runs"),
                dqn_steps,
                curves,
            )
    with _stage(record, "report", log):
        log("writing the report ...")
        extra = write_run_figures(out, cfg, run_dirs)
        notes = [record.timing_note()]
        if cfg.train_steps < 650_000_000 or cfg.runs < 300:
            notes.append(
                "This is a reduced-budget run (`--quick` or custom flags): fewer training "
                "updates, runs and seeds than the thesis. Its verdicts say what this budget "
                "shows, not what the thesis-scale run shows."
            )
        # Saved before the report, so that `qlwr report` and an export of the store
        # render the report with the same notes and figures.
        record.report = {"notes": notes, "figures": extra}
        record.save()
        report = write_report(store_path, SWEEP_ID, out, extra_figures=extra, notes=notes)
    record.save(complete=True)
    log(f"done in {record.wall_s():,.0f} s; stage times in {record.path}")
    return report


def _mechanism_file() -> str:
    from qlwr.study.mechanism import MECHANISM_FILE

    return MECHANISM_FILE


def _sensitivity_stage(out: Path, cfg: ProtocolConfig, log: Callable[[str], None]) -> str:
    """Run the sensitivity stage; return how much of it this call did."""
    from qlwr.study.sensitivity import SENSITIVITY_FILE, run_sensitivity

    folder = out / "sensitivity"
    path = folder / SENSITIVITY_FILE
    before = path.read_bytes() if path.exists() else None
    begun = folder.exists() and any(folder.iterdir())
    log("sensitivity: retraining with each study choice reverted to the thesis ...")
    seeds = tuple(cfg.seeds[:2])
    run_sensitivity(folder, cfg.train_steps, seeds, log=log, base=cfg.preset)
    if before is not None and path.read_bytes() == before:
        return ALREADY_DONE
    return CONTINUED if begun else RAN


def _sweep_status(summary: SweepSummary) -> str:
    if summary.total and summary.skipped == summary.total:
        return ALREADY_DONE
    return CONTINUED if summary.skipped else RAN


# --------------------------------------------------------------------------- run.json
class _Stage:
    """What the body of a :func:`_stage` block says about its work."""

    def __init__(self) -> None:
        self.status = RAN


@contextlib.contextmanager
def _stage(record: RunRecord | None, name: str, log: Callable[[str], None]) -> Iterator[_Stage]:
    """Time one stage, print its time when it ends and record it in ``record``.

    A stage that ends with an exception (an interruption) is not recorded: the
    record keeps the stages that finished.
    """
    stage = _Stage()
    start = time.perf_counter()
    yield stage
    seconds = 0.0 if stage.status == ALREADY_DONE else time.perf_counter() - start
    if stage.status == ALREADY_DONE:
        log(f"stage {name}: already done (resumed), 0 s")
    else:
        resumed = " (continued from an earlier run)" if stage.status == CONTINUED else ""
        log(f"stage {name}: {seconds:,.1f} s{resumed}")
    if record is not None:
        record.add_stage(name, seconds, stage.status)


def _cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux), else what Python knows."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith(("model name", "hardware", "cpu model")):
                return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """The machine a run ran on: what its wall times depend on.

    Returns
    -------
    dict
        ``platform``, ``cpu`` (model name), ``cores`` (logical CPUs), ``usable_cores``
        (those this process may run on), ``python``, ``numpy`` and ``numba`` versions.
    """
    import numba
    import numpy as np

    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable if usable is not None else os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }


def _now() -> str:
    return now_utc()


class RunRecord:
    """``OUT/run.json``: what ran, on what, and how long each stage took.

    Rewritten atomically at the start, after every stage and at the end (with
    ``complete`` true), so an interrupted reproduction leaves the record of the stages
    it finished. A resumed one records its own invocation: the stages that were
    already complete count 0 s (status ``already done``), ``resumed`` says whether any
    part came from an earlier invocation, and ``earlier_runs`` keeps the records of
    those invocations (same protocol only). The fields are documented in
    ``docs/guide.md``.

    Parameters
    ----------
    out
        The reproduction's folder.
    cfg
        Its protocol.
    command
        The command as run (argv).
    cluster
        The ``--cluster`` spec (None: the local process pool).
    """

    def __init__(
        self, out: Path, cfg: ProtocolConfig, command: list[str], cluster: str | None
    ) -> None:
        self.path = Path(out) / RUN_FILE
        self.cfg = cfg
        self.command = [str(c) for c in command]
        self.cluster = cluster or "processes"
        self.started = _now()
        self._t0 = time.perf_counter()
        self.stages: dict[str, float] = {}
        self.stage_status: dict[str, str] = {}
        self.report: dict[str, Any] = {"notes": [], "figures": {}}
        self.machine = machine_info()
        self.code_version = code_version()
        self.earlier_runs = self._earlier_runs()

    def _earlier_runs(self) -> list[dict[str, Any]]:
        """The records of earlier invocations of this protocol in the folder."""
        try:
            old = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return []
        if not isinstance(old, dict) or old.get("protocol") != self._protocol():
            return []
        earlier = [r for r in old.pop("earlier_runs", []) if isinstance(r, dict)]
        old.pop("report", None)
        return [*earlier, old]

    def _protocol(self) -> dict[str, Any]:
        return json.loads(canonical_json(self.cfg.to_dict()))

    def add_stage(self, name: str, seconds: float, status: str) -> None:
        """Record a finished stage and rewrite the file."""
        self.stages[name] = round(float(seconds), 3)
        self.stage_status[name] = status
        self.save()

    def wall_s(self) -> float:
        """Seconds since this invocation started."""
        return time.perf_counter() - self._t0

    @property
    def resumed(self) -> bool:
        """Whether any stage was finished, or begun, by an earlier invocation."""
        return any(s != RAN for s in self.stage_status.values())

    def timing_note(self) -> str:
        """The report's note on how long this run took."""
        took = f"This run took {self.wall_s():,.0f} s on this machine"
        if self.resumed:
            return (
                f"{took} in its last invocation; parts of it were done by an earlier, "
                f"interrupted one ({RUN_FILE} has the time of each stage)."
            )
        return f"{took} ({RUN_FILE} has the time of each stage)."

    def to_dict(self, complete: bool = False) -> dict[str, Any]:
        """The record as written to ``run.json``."""
        cfg = self.cfg
        return {
            "format": "qlwr reproduction run",
            "version": RUN_FORMAT_VERSION,
            "complete": complete,
            "command": self.command,
            "code_version": self.code_version,
            "preset": cfg.preset,
            "train_steps": cfg.train_steps,
            "seeds": list(cfg.seeds),
            "runs": cfg.runs,
            "max_steps": cfg.max_steps,
            "arenas": list(cfg.arenas),
            "cluster": self.cluster,
            "started": self.started,
            "finished": _now() if complete else None,
            "wall_s": round(self.wall_s(), 3),
            "stages": dict(self.stages),
            "stage_status": dict(self.stage_status),
            "resumed": self.resumed,
            "machine": self.machine,
            "sweep_id": SWEEP_ID,
            "store": STORE_FILE,
            "protocol": self._protocol(),
            "report": self.report,
            "earlier_runs": self.earlier_runs,
        }

    def save(self, complete: bool = False) -> None:
        """Write ``run.json`` atomically."""
        from qlwr._files import atomic_write_text

        atomic_write_text(self.path, json.dumps(self.to_dict(complete), indent=1) + "\n")
