"""Thesis-scale Q-table generation (4.2): long runs in chunks, history, checkpoints.

A :class:`Trainer` drives one :class:`~qlwr.learn.qlearning.QLearner` in chunks of
``history_every`` steps (50,000, the thesis' save interval). After every chunk it
records a history row ``step, abs_q_sum, collisions`` (the absolute sum of the
Q-table, the convergence curve of Figure 4-3, and the collisions in that window) and
pushes a copy of the Q-table into a ring of the last ``n_average`` (10) saved tables.
Because the Q-values chatter (4.2, 5.3), the representative Q-table is the mean of
those saved tables; before the first save it is the current table.

Every ``checkpoint_every`` steps, and when a run ends, the complete state (learner
arrays including every random stream, history, the ring, timings) goes to
``DIR/checkpoint.npz`` through :func:`~qlwr.learn.checkpoint.save_npz`. A run killed
at any moment resumes from there with :meth:`Trainer.from_checkpoint` and ends
bit-identical to an uninterrupted run: the chunking never changes the arithmetic.

Run folder (all ``.npz`` load with ``allow_pickle=False`` and carry checksums):

``qtable.npz``
    ``q`` (states x actions, the representative table), ``q_last`` (the final
    table), ``centroids`` (states x IR sensors: mean IR readings observed in each
    state, NaN where never visited), ``visits`` (states, int64), ``ir_sum``,
    ``bin_centres`` (the cells' centres, the naive alternative to centroids),
    ``bump`` (bump code of every state) and ``thresholds`` (IR sensors x levels - 1).
``history.csv``
    Columns ``step,abs_q_sum,collisions``, one row per ``history_every`` steps.
``run.json``
    Every parameter, the software versions, timings and a summary.
``coverage.npz``
    ``counts`` (ny x nx, positions after each step; row 0 is the lowest y) and
    ``extent`` (``xmin, xmax, ymin, ymax`` in metres, for ``imshow(origin="lower")``).
``collisions.npz``
    ``xy`` (n x 2, metres) and ``step`` (n) of the latest ``collision_cap``
    collisions, oldest first, and ``total`` (all collisions of the run).
``samples.npz``
    Only with ``sample_cap > 0``: a uniform reservoir sample ``obs`` (IR readings)
    and ``state``, the data of further Lloyd iterations.
``vq.npz``
    Only for ``method="iterated-vq"``: every episode's partition, centroids, visits
    and final Q-table (:mod:`qlwr.learn.iterated_vq`); ``qtable.npz`` then also
    holds ``points``, the partition the final table was learned on.
``convergence.png``
    The convergence curve with the Kearns-Singh estimate.
``checkpoint.npz``
    Everything needed to resume.
``.qlwr.lock``
    An OS file lock held while a process trains in the folder (with its PID); a
    second ``qlwr train --resume`` on the folder is refused, and the OS frees the
    lock when its holder dies.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import atomic_write_text
from qlwr._json import config_differences
from qlwr._provenance import now_utc as _now
from qlwr._provenance import software_versions
from qlwr._workers import LOCK_FILE, FolderLock
from qlwr.learn.checkpoint import CheckpointError, load_npz, save_npz
from qlwr.learn.qlearning import ARRAY_NAMES
from qlwr.learn.run_folder import (
    CHECKPOINT_FILE,
    COLLISIONS_FILE,
    CONVERGENCE_FILE,
    COVERAGE_FILE,
    HISTORY_COLUMNS,
    HISTORY_FILE,
    QTABLE_FILE,
    RUN_FILE,
    SAMPLES_FILE,
    History,
    TrainResult,
    load_run,
    read_run_record,
)
from qlwr.learn.train_config import (
    MAX_CAP,
    MIN_COVERAGE_CELL_M,
    TrainConfig,
    parts_from_dict,
    sensors_from_dict,
)
from qlwr.sim.robot import N_ACTIONS, model_params


@dataclass(frozen=True)
class TrainProgress:
    """Progress of a training run, passed to its ``progress`` callback after every chunk."""

    step: int
    target: int
    steps_per_s: float
    elapsed_s: float
    eta_s: float
    window_collisions: int
    abs_q_sum: float
    collisions_total: int


class Trainer:
    """Runs, checkpoints and resumes one long Q-learning life.

    Parameters
    ----------
    config
        The run's parameters.
    out_dir
        Run folder for checkpoints and outputs; ``None`` keeps everything in memory.

    Examples
    --------
    >>> cfg = TrainConfig(steps=100_000, history_every=50_000, checkpoint_every=50_000)
    >>> result = Trainer(cfg).run()
    >>> len(result.history), result.q.shape
    (2, (512, 4))
    """

    def __init__(self, config: TrainConfig, out_dir: os.PathLike[str] | str | None = None):
        self.config = config
        self.out_dir = None if out_dir is None else Path(out_dir)
        self.world = config.world()
        self.learner = config.new_learner(self.world)
        self._hist_step: list[int] = []
        self._hist_absq: list[float] = []
        self._hist_coll: list[int] = []
        n_states = config.quantizer.n_states
        self._saved = np.zeros((config.n_average, n_states, N_ACTIONS))
        self._n_saved = 0
        self._segments: list[dict[str, Any]] = []
        self._created = _now()
        self._lock: FolderLock | None = None

    # ------------------------------------------------------------------ state
    @property
    def step(self) -> int:
        """Steps taken so far."""
        return self.learner.step

    @property
    def history(self) -> History:
        """The convergence record so far."""
        return History(
            np.array(self._hist_step, dtype=np.int64),
            np.array(self._hist_absq, dtype=np.float64),
            np.array(self._hist_coll, dtype=np.int64),
        )

    def representative_q(self) -> np.ndarray:
        """Mean of the last ``n_average`` saved Q-tables (the current table before any)."""
        n = min(self._n_saved, self.config.n_average)
        if n == 0:
            return self.learner.q.copy()
        return self._saved[:n].mean(axis=0)

    def _record(self) -> None:
        q = self.learner.q
        done = sum(self._hist_coll)
        self._hist_step.append(self.learner.step)
        self._hist_absq.append(float(np.abs(q).sum()))
        self._hist_coll.append(self.learner.collisions - done)
        self._saved[self._n_saved % self.config.n_average] = q
        self._n_saved += 1

    # ------------------------------------------------------------------ running
    def run(
        self,
        until: int | None = None,
        progress: Callable[[TrainProgress], None] | None = None,
    ) -> TrainResult:
        """Train up to step ``until`` (default: ``config.steps``) and return the result.

        With an ``out_dir`` it checkpoints every ``checkpoint_every`` steps and at the
        end; when the run reaches ``config.steps`` it also writes the output files.
        """
        cfg = self.config
        target = cfg.steps if until is None else int(until)
        if not 0 <= target <= cfg.steps:
            raise ValueError(f"until: expected a step in 0..{cfg.steps}, got {until}")
        if self.out_dir is not None and self._lock is None:
            # One writer per run folder; the OS releases the lock if this process dies.
            self._lock = FolderLock(self.out_dir, "qlwr train")
        try:
            return self._run(target, progress)
        finally:
            if self._lock is not None:
                self._lock.release()
                self._lock = None

    def _run(self, target: int, progress: Callable[[TrainProgress], None] | None) -> TrainResult:
        cfg = self.config
        self.learner.warmup()  # compile time is not training time
        run_step, run_t0 = self.step, time.perf_counter()
        started, start_step, t0 = _now(), run_step, run_t0
        while self.step < target:
            boundary = (self.step // cfg.history_every + 1) * cfg.history_every
            self.learner.run(min(boundary, target) - self.step)
            if self.step % cfg.history_every == 0:
                self._record()
                if self.out_dir is not None and self.step % cfg.checkpoint_every == 0:
                    self._add_segment(started, start_step, t0)
                    self.save_checkpoint()
                    started, start_step, t0 = _now(), self.step, time.perf_counter()
            if progress is not None:
                progress(self._progress(target, run_step, run_t0))
        self._add_segment(started, start_step, t0)
        if self.out_dir is not None:
            # A resume with nothing left to train leaves the folder as it was: its
            # files keep the commit and times of the code that trained them.
            ran = self.step > run_step
            if ran:
                self.save_checkpoint()
            if self.step == cfg.steps and (ran or not (self.out_dir / RUN_FILE).exists()):
                self.write_outputs(self.out_dir)
        return self.result()

    def _add_segment(self, started: str, start_step: int, t0: float) -> None:
        if self.step == start_step:
            return
        seconds = time.perf_counter() - t0
        self._segments.append(
            {
                "started": started,
                "from_step": int(start_step),
                "to_step": int(self.step),
                "seconds": round(seconds, 3),
                "steps_per_s": round((self.step - start_step) / max(seconds, 1e-9), 1),
                "host": platform.node(),
            }
        )

    def _progress(self, target: int, start_step: int, t0: float) -> TrainProgress:
        elapsed = time.perf_counter() - t0
        rate = (self.step - start_step) / elapsed if elapsed > 0 else 0.0
        eta = (target - self.step) / rate if rate > 0 else math.inf
        return TrainProgress(
            step=self.step,
            target=target,
            steps_per_s=rate,
            elapsed_s=elapsed,
            eta_s=eta,
            window_collisions=self._hist_coll[-1] if self._hist_coll else self.learner.collisions,
            abs_q_sum=float(np.abs(self.learner.q).sum()),
            collisions_total=self.learner.collisions,
        )

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, path: os.PathLike[str] | str | None = None) -> Path:
        """Write the complete state atomically (default ``out_dir/checkpoint.npz``)."""
        if path is None:
            if self.out_dir is None:
                raise ValueError("save_checkpoint: no path given and the trainer has no out_dir")
            path = self.out_dir / CHECKPOINT_FILE
        path = Path(path)
        h = self.history
        arrays = self.learner.state_arrays()
        arrays.update(
            history_step=h.step,
            history_abs_q_sum=h.abs_q_sum,
            history_collisions=h.collisions,
            saved_q=self._saved,
            world_params=self.world.params,
            arena_segments=self.world.arena.segments,
        )
        attrs = {
            "config": self.config.to_dict(),
            "n_saved": self._n_saved,
            "step": self.step,
            "segments": self._segments,
            "created": self._created,
            "code": software_versions(),
        }
        save_npz(path, arrays, kind="checkpoint", attrs=attrs)
        return path

    @classmethod
    def from_checkpoint(
        cls,
        path: os.PathLike[str] | str,
        steps: int | None = None,
        out_dir: os.PathLike[str] | str | None = None,
    ) -> Trainer:
        """Resume from a checkpoint file (or a run folder holding ``checkpoint.npz``).

        Parameters
        ----------
        path
            The checkpoint, or its run folder.
        steps
            New total of steps (to extend a finished run); default the saved one.
        out_dir
            Run folder of the resumed trainer; default the checkpoint's folder.

        Raises
        ------
        CheckpointError
            If the checkpoint is corrupt, or the arena or robot changed since it was
            written (a resumed run would no longer be the same run).
        """
        path = Path(path)
        if path.is_dir():
            path = path / CHECKPOINT_FILE
        required = (
            *ARRAY_NAMES,
            "history_step",
            "history_abs_q_sum",
            "history_collisions",
            "saved_q",
            "world_params",
            "arena_segments",
        )
        arrays, attrs = load_npz(path, kind="checkpoint", required=required)
        try:
            config = TrainConfig.from_dict(attrs["config"])
        except (KeyError, TypeError, ValueError) as exc:
            problem = f"config: cannot rebuild the run parameters: {exc}"
            raise CheckpointError(path, problem) from exc
        if steps is not None and int(steps) != config.steps:
            why = config.method_spec.fixed_steps
            if why:
                raise CheckpointError(
                    path,
                    f"steps: an {config.method} run cannot change its steps ({config.steps} to "
                    f"{steps}): {why}",
                )
            config = replace(config, steps=int(steps))
        trainer = cls(config, path.parent if out_dir is None else out_dir)
        world = trainer.world
        same_model = np.array_equal(
            model_params(arrays["world_params"]), model_params(world.params)
        )
        if not same_model or not np.array_equal(arrays["arena_segments"], world.arena.segments):
            raise CheckpointError(
                path,
                f"the arena {config.arena!r} or the robot/sensor model differs from the one "
                "the checkpoint was trained in; resuming would not continue the same run",
            )
        try:
            trainer.learner.load_state_arrays(arrays)
        except KeyError as exc:
            raise CheckpointError(path, f"missing array {exc} of a {config.method} run") from exc
        except ValueError as exc:
            raise CheckpointError(path, str(exc)) from exc
        if trainer.step > config.steps:
            raise ValueError(
                f"steps: the checkpoint is at step {trainer.step}, beyond {config.steps}"
            )
        if arrays["saved_q"].shape != trainer._saved.shape:
            raise CheckpointError(path, "saved_q: shape does not match n_average and the states")
        trainer._saved[...] = arrays["saved_q"]
        trainer._n_saved = int(attrs.get("n_saved", 0))
        trainer._hist_step = arrays["history_step"].tolist()
        trainer._hist_absq = arrays["history_abs_q_sum"].tolist()
        trainer._hist_coll = arrays["history_collisions"].tolist()
        trainer._segments = list(attrs.get("segments", []))
        trainer._created = attrs.get("created", trainer._created)
        return trainer

    # ------------------------------------------------------------------ outputs
    def result(self) -> TrainResult:
        """The run's results so far."""
        learner = self.learner
        samples = learner.samples() if self.config.sample_cap > 0 else None
        return TrainResult(
            q=self.representative_q(),
            q_last=learner.q.copy(),
            centroids=learner.centroids(),
            visits=learner.visits.copy(),
            history=self.history,
            coverage=learner.coverage.copy(),
            coverage_extent=learner.coverage_extent(),
            collisions=learner.collision_positions(),
            collisions_total=learner.collisions,
            config=self.config,
            info=self.run_info(),
            samples=samples,
            points=learner.quantizer.points,
        )

    def run_info(self) -> dict[str, Any]:
        """The contents of ``run.json``: parameters, software versions, timings, summary."""
        from qlwr.learn.convergence import kearns_singh_transitions, levelling_off_step

        seconds = sum(s["seconds"] for s in self._segments)
        steps_timed = sum(s["to_step"] - s["from_step"] for s in self._segments)
        h = self.history
        n_states = self.config.quantizer.n_states
        return {
            "name": self.config.run_name,
            "method": self.config.method,
            "status": "complete" if self.step >= self.config.steps else "partial",
            "config": self.config.to_dict(),
            "code": software_versions(),
            "timings": {
                "created": self._created,
                "updated": _now(),
                "seconds": round(seconds, 3),
                "steps_per_s": round(steps_timed / seconds, 1) if seconds > 0 else None,
                "segments": self._segments,
            },
            "summary": {
                "steps": self.step,
                "collisions": self.learner.collisions,
                "n_states": n_states,
                "states_visited": int((self.learner.visits > 0).sum()),
                "abs_q_sum": float(np.abs(self.learner.q).sum()),
                "abs_q_sum_representative": float(np.abs(self.representative_q()).sum()),
                "tables_averaged": min(self._n_saved, self.config.n_average),
                "levelling_off_step": levelling_off_step(h) if len(h) else None,
                "kearns_singh_log10": kearns_singh_transitions(n_states, log=np.log10),
                "kearns_singh_ln": kearns_singh_transitions(n_states, log=np.log),
                **self.learner.method_summary(),
            },
        }

    def write_outputs(self, out_dir: os.PathLike[str] | str | None = None) -> Path:
        """Write the output files (see the module docstring) into ``out_dir``."""
        out = Path(out_dir) if out_dir is not None else self.out_dir
        if out is None:
            raise ValueError("write_outputs: no folder given and the trainer has no out_dir")
        out.mkdir(parents=True, exist_ok=True)
        r = self.result()
        qz = self.config.quantizer
        save_npz(
            out / QTABLE_FILE,
            {
                "q": r.q,
                "q_last": r.q_last,
                "centroids": r.centroids,
                "visits": r.visits,
                "ir_sum": self.learner.ir_sum,
                "bin_centres": qz.bin_centres(),
                "bump": qz.bump_codes(),
                "thresholds": qz.table,
                **({} if r.points is None else {"points": r.points}),
            },
            kind="qtable",
            attrs={"step": self.step, "quantizer": qz.to_dict()},
        )
        for name, (kind, arrays) in self.learner.method_outputs().items():
            save_npz(out / name, arrays, kind=kind)
        save_npz(
            out / COVERAGE_FILE,
            {"counts": r.coverage, "extent": r.coverage_extent},
            kind="coverage",
            attrs={"cell_m": self.config.coverage_cell_m},
        )
        save_npz(
            out / COLLISIONS_FILE,
            {
                "xy": r.collisions[:, :2].copy(),
                "step": r.collisions[:, 2].astype(np.int64),
                "total": np.int64(r.collisions_total),
            },
            kind="collisions",
            attrs={"cap": self.config.collision_cap},
        )
        if r.samples is not None:
            save_npz(
                out / SAMPLES_FILE,
                {"obs": r.samples[0], "state": r.samples[1]},
                kind="samples",
                attrs={"seen": int(self.learner.counters[3])},
            )
        atomic_write_text(out / HISTORY_FILE, r.history.to_csv())
        atomic_write_text(out / RUN_FILE, json.dumps(r.info, indent=2) + "\n")
        if len(r.history):
            from qlwr.learn.convergence import plot_convergence

            plot_convergence(r.history, qz.n_states, out / CONVERGENCE_FILE)
        return out


def _checkpoint_attrs(run_dir: os.PathLike[str] | str) -> tuple[Path, dict[str, Any] | None]:
    """The checkpoint file of ``run_dir`` and its attributes (``None`` without one)."""
    ckpt = Path(run_dir) / CHECKPOINT_FILE
    if not ckpt.exists():
        return ckpt, None
    return ckpt, load_npz(ckpt, kind="checkpoint")[1]


def saved_config(run_dir: os.PathLike[str] | str) -> TrainConfig | None:
    """The parameters of the run checkpointed in ``run_dir``, or ``None`` if it has none.

    Raises
    ------
    CheckpointError
        If the checkpoint is corrupt.
    """
    ckpt, attrs = _checkpoint_attrs(run_dir)
    if attrs is None:
        return None
    try:
        return TrainConfig.from_dict(attrs["config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(ckpt, f"config: cannot rebuild the run parameters: {exc}") from exc


def checkpoint_step(run_dir: os.PathLike[str] | str) -> int:
    """The update the run in ``run_dir`` was checkpointed at (0 without a checkpoint).

    Raises
    ------
    CheckpointError
        If the checkpoint is corrupt.
    """
    _, attrs = _checkpoint_attrs(run_dir)
    return 0 if attrs is None else int(attrs.get("step", 0))


def open_run(config: TrainConfig, run_dir: os.PathLike[str] | str, resume: bool) -> Trainer:
    """A trainer for ``run_dir``: resumed from its checkpoint, or new.

    Parameters
    ----------
    config
        The run's parameters. When resuming, everything but ``steps`` must equal the
        checkpoint's (``steps`` may grow, to extend a run).
    run_dir
        The run folder.
    resume
        Continue from ``run_dir/checkpoint.npz`` if it exists; without one, start a
        fresh run, but only in an empty or new folder.

    Raises
    ------
    ValueError
        If the folder already holds a run and ``resume`` is false, holds files but no
        checkpoint and ``resume`` is true, or the parameters differ from the
        checkpoint's (each differing field is named with both values).
    CheckpointError
        If the checkpoint is corrupt (nothing is overwritten).
    qlwr._workers.FolderLockedError
        If another live process trains in the folder (the message names its PID).
        The returned trainer holds the folder until its :meth:`Trainer.run` ends.
    """
    d = Path(run_dir)
    _refuse_a_held_folder(d, resume)  # before the lock file is written; again under it
    created = not d.exists()
    lock = FolderLock(d, "qlwr train")  # taken before the checkpoint is read
    try:
        trainer = _open_locked(config, d, resume)
    except BaseException:
        lock.release()
        if created:  # a folder made for this run holds only the lock: leave nothing
            with contextlib.suppress(OSError):
                lock.path.unlink()
                d.rmdir()
        raise
    trainer._lock = lock
    return trainer


def _held_files(d: Path) -> list[str]:
    """What a run folder holds besides its lock and temporaries left by a killed write."""
    return sorted(
        p.name
        for p in d.iterdir()
        if p.name != LOCK_FILE and not (p.name.startswith(".") and ".tmp-" in p.name)
    )


def _refuse_a_held_folder(d: Path, resume: bool) -> None:
    """Refuse a fresh run in a folder that holds a run (finished, or its checkpoint lost)."""
    ckpt = d / CHECKPOINT_FILE
    if not d.is_dir() or ckpt.exists():
        return
    if not resume and (d / RUN_FILE).exists():
        raise ValueError(f"{d}: already holds a run; pass --resume or choose another --out")
    held = _held_files(d) if resume else []
    if held:
        broken = " (a link to nothing)" if ckpt.is_symlink() else ""
        raise ValueError(
            f"{d}: holds {', '.join(held)} but no {CHECKPOINT_FILE}{broken} to resume "
            "from; --resume starts a fresh run only in an empty or new folder "
            "(choose another --out)"
        )


def _open_locked(config: TrainConfig, d: Path, resume: bool) -> Trainer:
    ckpt = d / CHECKPOINT_FILE
    if not ckpt.exists():
        _refuse_a_held_folder(d, resume)
        return Trainer(config, d)
    if not resume:
        raise ValueError(
            f"{d}: already holds a run ({CHECKPOINT_FILE}); pass --resume to continue it or "
            "choose another --out"
        )
    trainer = Trainer.from_checkpoint(ckpt, steps=config.steps)
    saved = {k: v for k, v in trainer.config.to_dict().items() if k != "steps"}
    wanted = {k: v for k, v in config.to_dict().items() if k != "steps"}
    diff = config_differences(saved, wanted)  # by value, every field of every part
    if diff:
        raise ValueError(
            f"{ckpt}: the run was started with other parameters ({'; '.join(diff)}); "
            "resume without changing them, or choose another --out"
        )
    return trainer


__all__ = [
    "CHECKPOINT_FILE",
    "COLLISIONS_FILE",
    "CONVERGENCE_FILE",
    "COVERAGE_FILE",
    "HISTORY_COLUMNS",
    "HISTORY_FILE",
    "MAX_CAP",
    "MIN_COVERAGE_CELL_M",
    "QTABLE_FILE",
    "RUN_FILE",
    "SAMPLES_FILE",
    "History",
    "TrainConfig",
    "TrainProgress",
    "TrainResult",
    "Trainer",
    "load_run",
    "open_run",
    "parts_from_dict",
    "read_run_record",
    "saved_config",
    "sensors_from_dict",
    "software_versions",
]
