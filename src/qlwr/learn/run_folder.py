"""A run folder's files: their names, the convergence record and the results, read back.

The files that :class:`~qlwr.learn.trainer.Trainer` writes (see its module) are the
interface between training and everything after it (controllers, evaluation, the
viewer): this module holds their names, :class:`History`, :class:`TrainResult` and
:func:`load_run`, and imports nothing of the trainer.
"""

from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import FileFormatError
from qlwr.learn.checkpoint import load_npz
from qlwr.learn.quantize import Quantizer
from qlwr.learn.train_config import TrainConfig

CHECKPOINT_FILE = "checkpoint.npz"
QTABLE_FILE = "qtable.npz"
HISTORY_FILE = "history.csv"
RUN_FILE = "run.json"
SNAPSHOT_DIR = "snapshots"
"""Where a run keeps its snapshots: ``snapshots/STEPS/``, each a run folder of its own."""
COVERAGE_FILE = "coverage.npz"
COLLISIONS_FILE = "collisions.npz"
SAMPLES_FILE = "samples.npz"
CONVERGENCE_FILE = "convergence.png"
HISTORY_COLUMNS = ("step", "abs_q_sum", "collisions")


@dataclass
class History:
    """The convergence record: one row per ``history_every`` steps."""

    step: np.ndarray
    """Steps taken when the row was recorded (int64)."""
    abs_q_sum: np.ndarray
    """Sum of ``|Q|`` over the whole table at that step (float64)."""
    collisions: np.ndarray
    """Collisions in the window that ended at that step (int64)."""

    def __len__(self) -> int:
        return int(self.step.shape[0])

    def to_csv(self) -> str:
        """The rows as CSV text with a header; floats in full precision."""
        out = io.StringIO()
        out.write(",".join(HISTORY_COLUMNS) + "\n")
        rows = zip(
            self.step.tolist(), self.abs_q_sum.tolist(), self.collisions.tolist(), strict=True
        )
        for s, a, c in rows:
            out.write(f"{s},{a!r},{c}\n")
        return out.getvalue()

    @classmethod
    def from_csv(cls, path: os.PathLike[str] | str) -> History:
        """Read ``history.csv``."""
        path = Path(path)
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        if not rows or tuple(rows[0]) != HISTORY_COLUMNS:
            raise ValueError(f"{path}: expected the header {','.join(HISTORY_COLUMNS)}")
        try:
            step = np.array([int(r[0]) for r in rows[1:]], dtype=np.int64)
            absq = np.array([float(r[1]) for r in rows[1:]], dtype=np.float64)
            coll = np.array([int(r[2]) for r in rows[1:]], dtype=np.int64)
        except (ValueError, IndexError) as exc:
            raise ValueError(f"{path}: malformed row: {exc}") from exc
        return cls(step, absq, coll)


@dataclass
class TrainResult:
    """Everything a finished (or checkpointed) run produced.

    The next stages (function approximation, evaluation) read the sample points
    from here: :meth:`sample_points` gives the visited states' centroids with their
    representative Q-values.
    """

    q: np.ndarray
    """Representative Q-table (states x actions): mean of the last saved tables."""
    q_last: np.ndarray
    """The Q-table at the end of the run."""
    centroids: np.ndarray
    """Mean IR readings observed per state (states x IR sensors); NaN if unvisited."""
    visits: np.ndarray
    """Observations per state (int64)."""
    history: History
    """The convergence record."""
    coverage: np.ndarray
    """Visit counts of the robot's position on a grid (ny x nx, row 0 lowest y)."""
    coverage_extent: np.ndarray
    """``xmin, xmax, ymin, ymax`` of the coverage grid in metres."""
    collisions: np.ndarray
    """Latest collision positions, oldest first: ``(n, 3)`` rows ``x_m, y_m, step``."""
    collisions_total: int
    """All collisions of the run (the buffer keeps only the latest)."""
    config: TrainConfig
    """The run's parameters."""
    info: dict[str, Any] = field(default_factory=dict)
    """The contents of ``run.json`` (software versions, timings, summary)."""
    samples: tuple[np.ndarray, np.ndarray] | None = None
    """Reservoir sample ``(IR readings, states)`` if the run kept one."""
    points: np.ndarray | None = None
    """The points whose Voronoi cells were the states the table was learned on
    (iterated VQ); ``None`` for the grid of levels."""

    @property
    def quantizer(self) -> Quantizer:
        """The run's state quantiser: the configured grid, or the Voronoi cells of
        :attr:`points`."""
        if self.points is None:
            return self.config.quantizer
        return self.config.quantizer.with_points(self.points)

    def sample_points(self, min_visits: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Regression sample points of the states visited at least ``min_visits`` times.

        Returns
        -------
        x : ndarray, shape (n, n_ir + 1)
            The state's centroid (mean IR readings) followed by its bump code.
        q : ndarray, shape (n, n_actions)
            The representative Q-values of the state.
        states : ndarray of int64, shape (n,)
            The state indices.
        """
        states = np.flatnonzero(self.visits >= max(1, int(min_visits)))
        bump = self.quantizer.bump_codes()[states].astype(np.float64)
        x = np.column_stack([self.centroids[states], bump])
        return x, self.q[states].copy(), states


def read_run_record(path: os.PathLike[str] | str) -> dict[str, Any]:
    """The JSON object of a run's ``run.json``, checked to hold its ``config``.

    Parameters
    ----------
    path
        The ``run.json`` file.

    Returns
    -------
    dict
        The record.

    Raises
    ------
    FileFormatError
        If the file is not UTF-8, not JSON (truncated?), not an object, or has no
        ``config`` object; the message names the file and the field.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileFormatError(path, f"not UTF-8 text (byte {exc.start}); damaged?") from None
    try:
        info = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FileFormatError(
            path, f"not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno}); truncated?"
        ) from None
    if not isinstance(info, dict):
        raise FileFormatError(path, f"expected a JSON object, got {type(info).__name__}")
    if not isinstance(info.get("config"), dict):
        raise FileFormatError(path, "config: missing; expected the run's parameters as an object")
    return info


def load_run(run_dir: os.PathLike[str] | str) -> TrainResult:
    """Load a finished run's outputs (every file is verified).

    Raises
    ------
    FileNotFoundError
        If a required file is missing (is the run finished?).
    CheckpointError
        If a file is corrupt.
    FileFormatError
        If ``run.json`` is damaged (:func:`read_run_record`).
    """
    d = Path(run_dir)
    for name in (RUN_FILE, QTABLE_FILE, HISTORY_FILE):
        if not (d / name).exists():
            raise FileNotFoundError(f"{d / name}: missing; expected the outputs of `qlwr train`")
    info = read_run_record(d / RUN_FILE)
    try:
        config = TrainConfig.from_dict(info["config"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(
            d / RUN_FILE, f"config: not the parameters of a run ({exc})"
        ) from None
    qt, _ = load_npz(
        d / QTABLE_FILE, kind="qtable", required=("q", "q_last", "centroids", "visits")
    )
    cov, _ = load_npz(d / COVERAGE_FILE, kind="coverage", required=("counts", "extent"))
    col, _ = load_npz(d / COLLISIONS_FILE, kind="collisions", required=("xy", "step", "total"))
    samples = None
    if (d / SAMPLES_FILE).exists():
        sm, _ = load_npz(d / SAMPLES_FILE, kind="samples", required=("obs", "state"))
        samples = (sm["obs"], sm["state"])
    collisions = np.column_stack([col["xy"], col["step"].astype(np.float64)])
    return TrainResult(
        q=qt["q"],
        q_last=qt["q_last"],
        centroids=qt["centroids"],
        visits=qt["visits"],
        history=History.from_csv(d / HISTORY_FILE),
        coverage=cov["counts"],
        coverage_extent=cov["extent"],
        collisions=collisions.reshape(-1, 3),
        collisions_total=int(col["total"]),
        config=config,
        info=info,
        samples=samples,
        points=qt.get("points"),
    )


def snapshot_dir(run_dir: os.PathLike[str] | str, steps: int) -> Path:
    """The folder of a run's snapshot after ``steps`` steps: a run folder of its own,
    as the run's outputs would have been had it stopped there."""
    return Path(run_dir) / SNAPSHOT_DIR / str(int(steps))


__all__ = [
    "CHECKPOINT_FILE",
    "COLLISIONS_FILE",
    "CONVERGENCE_FILE",
    "COVERAGE_FILE",
    "HISTORY_COLUMNS",
    "HISTORY_FILE",
    "QTABLE_FILE",
    "RUN_FILE",
    "SAMPLES_FILE",
    "SNAPSHOT_DIR",
    "History",
    "TrainResult",
    "load_run",
    "read_run_record",
    "snapshot_dir",
]
