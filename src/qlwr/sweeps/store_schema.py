"""The results store's format: its tables and columns, version and identity, the
:class:`Condition` row, :class:`StoreError`, and the export columns and checksum
(:mod:`qlwr.sweeps.store` opens and writes stores in this format)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import operator
import os
import re
from collections.abc import Iterable, Mapping
from typing import Any

from qlwr._json import canonical_json

SCHEMA_VERSION = 3
"""Stored in ``PRAGMA user_version``; bumped on every schema change. Version 3 adds
``runs.stall_onset``; a version 2 store is read with that column NULL and gains it
(:func:`migrate_runs`) before anything is written into it."""

OLDEST_READABLE = 2
"""The oldest schema version this qlwr reads."""

APPLICATION_ID = 0x71_6C_77_72  # the ASCII bytes "qlwr", in ``PRAGMA application_id``

SWEEP_STATUSES = ("running", "done", "interrupted", "failed")

_SQLITE_MAGIC = b"SQLite format 3\x00"  # the first 16 bytes of every SQLite 3 file
_EXPORT_BATCH_ROWS = 65_536

_SCHEMA = """
CREATE TABLE sweeps (
    sweep_id     TEXT PRIMARY KEY,
    created      TEXT NOT NULL,
    config_json  TEXT NOT NULL,
    code_version TEXT NOT NULL,
    status       TEXT NOT NULL DEFAULT 'running'
                 CHECK (status IN ('running', 'done', 'interrupted', 'failed'))
);
CREATE TABLE conditions (
    condition_id TEXT PRIMARY KEY,
    sweep_id     TEXT NOT NULL REFERENCES sweeps (sweep_id),
    controller   TEXT NOT NULL,
    arena        TEXT NOT NULL,
    train_arena  TEXT,
    train_seed   INTEGER,
    power        REAL,
    degree       INTEGER,
    kernel       TEXT,
    params_json  TEXT NOT NULL,
    UNIQUE (condition_id, sweep_id)
);
CREATE INDEX conditions_by_sweep ON conditions (sweep_id);
CREATE TABLE chunks (
    sweep_id     TEXT NOT NULL,
    chunk_id     TEXT PRIMARY KEY,
    condition_id TEXT NOT NULL,
    first_run    INTEGER NOT NULL CHECK (first_run >= 0),
    n_runs       INTEGER NOT NULL CHECK (n_runs >= 0),
    status       TEXT NOT NULL DEFAULT 'done' CHECK (status = 'done'),
    finished_at  TEXT NOT NULL,
    FOREIGN KEY (condition_id, sweep_id) REFERENCES conditions (condition_id, sweep_id)
);
CREATE INDEX chunks_by_sweep ON chunks (sweep_id);
CREATE TABLE runs (
    sweep_id     TEXT NOT NULL,
    condition_id TEXT NOT NULL,
    run_index    INTEGER NOT NULL CHECK (run_index >= 0),
    start_seed   INTEGER NOT NULL,
    x0           REAL NOT NULL,
    y0           REAL NOT NULL,
    theta0       REAL NOT NULL,
    steps        INTEGER NOT NULL CHECK (steps >= 0),
    censored     INTEGER NOT NULL CHECK (censored IN (0, 1)),
    collision_x  REAL,
    collision_y  REAL,
    elapsed_s    REAL,
    worker       TEXT,
    metres       REAL CHECK (metres >= 0),
    tail_extent_m REAL CHECK (tail_extent_m >= 0),
    stall_onset  INTEGER CHECK (stall_onset >= 0),
    PRIMARY KEY (condition_id, run_index),
    FOREIGN KEY (condition_id, sweep_id) REFERENCES conditions (condition_id, sweep_id),
    CHECK ((censored = 1 AND collision_x IS NULL AND collision_y IS NULL)
        OR (censored = 0 AND collision_x IS NOT NULL AND collision_y IS NOT NULL))
);
CREATE INDEX runs_by_sweep ON runs (sweep_id);
CREATE TABLE metrics (
    condition_id TEXT NOT NULL REFERENCES conditions (condition_id),
    name         TEXT NOT NULL,
    value        REAL,
    chunk_id     TEXT REFERENCES chunks (chunk_id),
    PRIMARY KEY (condition_id, name)
);
"""

RUN_COLUMNS: tuple[str, ...] = (
    "sweep_id",
    "condition_id",
    "run_index",
    "start_seed",
    "x0",
    "y0",
    "theta0",
    "steps",
    "censored",
    "collision_x",
    "collision_y",
    "elapsed_s",
    "worker",
    "metres",
    "tail_extent_m",
    "stall_onset",
)
"""Columns of the ``runs`` table, in order. ``metres`` is the distance travelled
before the first collision; ``tail_extent_m`` how far a censored run moved in its
last steps; ``stall_onset`` the first step of its first stall, 0 if it never stalled,
NULL where it was not recorded (a store of schema version 2; see
:class:`qlwr.control.FirstCollisions`)."""

_MIGRATIONS: dict[str, str] = {
    "stall_onset": "ALTER TABLE runs ADD COLUMN stall_onset INTEGER CHECK (stall_onset >= 0)"
}
"""The columns that stores of an older schema lack, and the statement that adds each."""


def run_column_sql(conn: Any, prefix: str = "") -> list[str]:
    """The SELECT expressions of :data:`RUN_COLUMNS` for the store on ``conn``: a
    column an older store lacks is selected as NULL.

    Parameters
    ----------
    conn
        An open ``sqlite3.Connection`` to a results store.
    prefix
        The ``runs`` table's alias in the query (``"r."``, say).

    Returns
    -------
    list of str
        One expression per column of :data:`RUN_COLUMNS`.
    """
    have = {row[1] for row in conn.execute("PRAGMA table_info(runs)")}
    return [f"{prefix}{c}" if c in have else f"NULL AS {c}" for c in RUN_COLUMNS]


def migrate_runs(conn: Any) -> list[str]:
    """Add the columns an older store's ``runs`` table lacks and set its schema version
    to :data:`SCHEMA_VERSION`; the names of the added columns (inside the caller's
    transaction; the rows already stored keep their values, the new columns NULL)."""
    have = {row[1] for row in conn.execute("PRAGMA table_info(runs)")}
    added = [c for c in _MIGRATIONS if c not in have]
    for c in added:
        conn.execute(_MIGRATIONS[c])
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
    return added


ROW_REQUIRED: tuple[str, ...] = ("run_index", "start_seed", "x0", "y0", "theta0", "steps")
ROW_OPTIONAL: tuple[str, ...] = tuple(
    c for c in RUN_COLUMNS if c != "sweep_id" and c not in ROW_REQUIRED
)

CONDITION_COLUMNS: tuple[str, ...] = (
    "controller",
    "arena",
    "train_arena",
    "train_seed",
    "power",
    "degree",
    "kernel",
)

EXPORT_COLUMNS: tuple[str, ...] = (
    "sweep_id",
    "condition_id",
    *CONDITION_COLUMNS,
    "params_json",
    *RUN_COLUMNS[2:],
)
"""Columns of :meth:`ResultsStore.export_csv` and :meth:`ResultsStore.export_parquet`."""


_TABLES: tuple[str, ...] = tuple(re.findall(r"CREATE TABLE (\w+)", _SCHEMA))
"""The tables every results store has."""


def is_csv_export(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a CSV file written by :meth:`ResultsStore.export_csv`.

    Parameters
    ----------
    path
        Any file.

    Returns
    -------
    bool
        True if its first line is the header of :data:`EXPORT_COLUMNS`.
    """
    header = ",".join(EXPORT_COLUMNS).encode("ascii")
    try:
        with open(path, "rb") as fh:
            return fh.read(len(header) + 2).rstrip(b"\r\n") == header
    except OSError:
        return False


def export_digest(
    metadata: Mapping[str, str], tables: Iterable[Any], *, schema_per_table: bool = False
) -> str:
    """Hex SHA-256 of an export's metadata and rows, however the rows are batched.

    Parameters
    ----------
    metadata
        The file's schema metadata, without the checksum itself.
    tables
        The rows as pyarrow tables, in file order; the schema is hashed with the
        first one (a writer with no rows passes one empty table).
    schema_per_table
        Hash the schema with every table, as the writer of export version 2 did, one
        table per :data:`_EXPORT_BATCH_ROWS` rows: what reading such a file checks.

    Returns
    -------
    str
        64 hex digits.
    """
    h = hashlib.sha256()
    for key in sorted(metadata):
        h.update(json.dumps([key, metadata[key]]).encode("utf-8") + b"\n")
    first = True
    for table in tables:
        if first or schema_per_table:
            h.update(json.dumps([str(t) for t in table.schema]).encode("utf-8") + b"\n")
        first = False
        for row in table.to_pylist():
            h.update(json.dumps(list(row.values()), separators=(",", ":")).encode("utf-8"))
            h.update(b"\n")
    return h.hexdigest()


def legacy_batches(table: Any) -> list[Any]:
    """``table`` cut where the writer of export version 2 cut its batches."""
    step = _EXPORT_BATCH_ROWS
    return [table.slice(i, step) for i in range(0, table.num_rows, step)]


class StoreError(ValueError):
    """A results store that cannot be opened, or a write that violates its rules."""


# --------------------------------------------------------------------------------------
# canonical JSON and condition identity
# --------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Condition:
    """One experimental condition of a sweep: which controller, where, with what.

    Examples
    --------
    >>> c = Condition(controller="lwr", arena="arena1", train_seed=3, power=2, degree=0)
    >>> c.condition_id("demo") == Condition("lwr", "arena1", train_seed=3, power=2.0,
    ...                                     degree=0).condition_id("demo")
    True
    """

    controller: str
    """Controller name, e.g. ``"qtable"``, ``"lwr"``, ``"random"``, ``"mlp"``."""
    arena: str
    """Arena the runs are evaluated in."""
    train_arena: str | None = None
    """Arena the controller's Q-table was learned in (4.6); None for untrained ones."""
    train_seed: int | None = None
    """Seed of the Q-learning run that produced the Q-table."""
    power: float | None = None
    """Exponent n of the 1/distance**n weighting (4.4); None when not applicable."""
    degree: int | None = None
    """Degree of the local regression (0 = weighted average, 1 = local linear)."""
    kernel: str | None = None
    """Name of the weighting function (4.5), e.g. ``"inverse_power"``, ``"gaussian"``."""
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """Any further parameters (neighbours k, bump scaling, ...), JSON-serialisable."""

    def __post_init__(self) -> None:
        for name in ("controller", "arena"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ValueError(f"Condition.{name}: expected a non-empty string, got {value!r}")
        # Normalise numbers so that power=2 and power=2.0 are the same condition.
        if self.power is not None:
            object.__setattr__(self, "power", float(self.power))
        for name in ("train_seed", "degree"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, operator.index(value))
        object.__setattr__(self, "params", json.loads(canonical_json(dict(self.params))))

    def to_dict(self) -> dict[str, Any]:
        """The condition as a plain dict (``params`` as a nested dict)."""
        return {name: getattr(self, name) for name in (*CONDITION_COLUMNS, "params")}

    def condition_id(self, sweep_id: str) -> str:
        """The stable id of this condition within ``sweep_id``.

        A hash (16 hex digits of SHA-256) of the canonical JSON of the condition and
        its sweep, so the same condition always gets the same id and two sweeps never
        share one.
        """
        text = canonical_json({"sweep_id": sweep_id, **self.to_dict()})
        return hashlib.sha256(text.encode()).hexdigest()[:16]


__all__ = [
    "APPLICATION_ID",
    "CONDITION_COLUMNS",
    "EXPORT_COLUMNS",
    "OLDEST_READABLE",
    "ROW_OPTIONAL",
    "ROW_REQUIRED",
    "RUN_COLUMNS",
    "SCHEMA_VERSION",
    "SWEEP_STATUSES",
    "Condition",
    "StoreError",
    "export_digest",
    "is_csv_export",
    "legacy_batches",
    "migrate_runs",
    "run_column_sql",
]
