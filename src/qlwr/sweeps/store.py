"""The results store: one SQLite file that every experiment writes into.

The thesis ran copies of the simulator on several computers and used a "filename
progression" so their results landed in one place without overwriting each other
(3.4.6). Here the unit of work is a *chunk* (a block of consecutive runs of one
condition) and the store records, in one transaction, the chunk's runs and the fact
that the chunk is done. A chunk is therefore either fully stored or absent, a retried
chunk is a no-op, and an interrupted sweep resumes by skipping the done chunks.

Only the process that drives a sweep writes (workers send their rows back to it), so
the file never sees concurrent writers from many machines; several local processes may
still share one file safely (WAL journal, busy timeout). Nothing is ever pickled: the
sweep configuration and condition parameters are stored as JSON.

Tables
------
``sweeps``      one row per sweep: its configuration (JSON), code version and status.
``conditions``  one row per experimental condition (controller, arena, power n, ...);
                ``condition_id`` is a hash of the condition's canonical JSON.
``runs``        one row per evaluation run ("time until task failure", 4.4).
``chunks``      the chunks already done; the resume bookkeeping.
``metrics``     named per-condition measurements (collisions per 10k steps, coverage...).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import operator
import os
import sqlite3
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from qlwr._json import canonical_json, config_differences
from qlwr._provenance import now_utc
from qlwr.sweeps import store_export
from qlwr.sweeps.store_rows import (
    _check_id,
    _metric_value,
    _run_values,
    _runs_array,
    _short,
    _where,
)
from qlwr.sweeps.store_schema import (
    _SCHEMA,
    _SQLITE_MAGIC,
    _TABLES,
    APPLICATION_ID,
    CONDITION_COLUMNS,
    OLDEST_READABLE,
    RUN_COLUMNS,
    SCHEMA_VERSION,
    SWEEP_STATUSES,
    Condition,
    StoreError,
    migrate_runs,
    run_column_sql,
)

# --------------------------------------------------------------------------------------
# the store
# --------------------------------------------------------------------------------------


def _now() -> str:
    return now_utc("milliseconds")


def _check_sqlite_header(path: Path) -> None:
    """Refuse a non-empty file that is not a SQLite database, before SQLite touches it."""
    try:
        with path.open("rb") as fh:
            head = fh.read(len(_SQLITE_MAGIC))
    except FileNotFoundError:
        return
    except IsADirectoryError:
        raise StoreError(f"{path}: is a directory, expected a qlwr results store file") from None
    if head and head != _SQLITE_MAGIC:
        raise StoreError(
            f"{path}: not a SQLite database (expected a qlwr results store); "
            "the file was left untouched"
        )


def _folder_writable(folder: Path) -> bool:
    return os.access(folder, os.W_OK)


def _readonly_uri(path: Path) -> str:
    """The URI that opens ``path`` read-only, also on read-only media.

    In a folder this process cannot write, SQLite could not create the ``-shm`` file
    a WAL database needs, so the file is opened ``immutable`` (nothing can change it
    there anyway), unless writes not yet merged into it wait in its ``-wal`` file.
    """
    uri = f"{path.resolve().as_uri()}?mode=ro"
    if _folder_writable(path.parent):
        return uri
    wal = path.with_name(path.name + "-wal")
    shm = path.with_name(path.name + "-shm")
    if wal.is_file() and wal.stat().st_size:
        if shm.is_file():
            return uri  # SQLite reads a WAL database whose -shm file exists
        raise StoreError(
            f"{path}: its last writes wait in {wal.name}, which cannot be read without a "
            f"{shm.name} file in a folder that cannot be written; copy the folder to "
            "writable storage to read it (the files were left as they are)"
        )
    return uri + "&immutable=1"


class ResultsStore:
    """The SQLite results store of qlwr's experiments.

    Parameters
    ----------
    path
        The database file. It is created (with the schema) when missing or empty. An
        existing file must be a qlwr store of a schema version this code understands;
        anything else raises :class:`StoreError` naming the file and is not modified.
    timeout_s
        How long a write waits for another process holding the write lock.

    Examples
    --------
    >>> import tempfile, os
    >>> path = os.path.join(tempfile.mkdtemp(), "results.sqlite")
    >>> with ResultsStore(path) as store:
    ...     store.create_sweep("demo", {"runs": 2}, code_version="0.1.0")
    ...     cid = store.add_condition("demo", Condition("random", "arena1"))
    ...     rows = [dict(run_index=i, start_seed=i, x0=0.0, y0=0.0, theta0=0.0,
    ...                  steps=10 + i, censored=0, collision_x=1.0, collision_y=2.0)
    ...             for i in range(2)]
    ...     store.write_chunk("demo", f"{cid}/0", rows, condition_id=cid, first_run=0)
    ...     store.write_chunk("demo", f"{cid}/0", rows, condition_id=cid, first_run=0)
    ...     store.runs("demo")["steps"].tolist()
    True
    True
    False
    [10, 11]
    """

    def __init__(
        self, path: str | os.PathLike[str], *, timeout_s: float = 30.0, readonly: bool = False
    ) -> None:
        self.path = Path(path)
        self.readonly = bool(readonly)
        _check_sqlite_header(self.path)
        if not self.path.parent.is_dir():
            raise StoreError(f"{self.path}: directory {self.path.parent} does not exist")
        if self.readonly and not (self.path.is_file() and self.path.stat().st_size):
            what = "an empty file" if self.path.is_file() else "no such file"
            raise StoreError(
                f"{self.path}: {what}; expected a results store written by qlwr reproduce or "
                "qlwr evaluate (it was opened read-only and left as it is)"
            )
        target = _readonly_uri(self.path) if self.readonly else str(self.path)
        try:
            self._conn = sqlite3.connect(
                target,
                timeout=timeout_s,
                isolation_level=None,
                check_same_thread=True,
                uri=self.readonly,
            )
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot open as a results store: {exc}") from None
        try:
            self._open(timeout_s)
        except BaseException:
            self._conn.close()
            raise

    def _open(self, timeout_s: float) -> None:
        conn = self._conn
        try:
            app_id, version, n_objects = self._identity()
            if (app_id, version, n_objects) == (0, 0, 0) and not self.readonly:
                self._create_schema()
                app_id, version, _ = self._identity()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: not a usable SQLite database: {exc}") from None
        if app_id != APPLICATION_ID:
            raise StoreError(
                f"{self.path}: a SQLite database but not a qlwr results store "
                f"(application_id {app_id:#x}, expected {APPLICATION_ID:#x}); left untouched"
            )
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"{self.path}: results store schema version {version} is newer than this "
                f"qlwr understands ({SCHEMA_VERSION}); upgrade qlwr to read it"
            )
        if version < OLDEST_READABLE:
            raise StoreError(
                f"{self.path}: results store schema version {version} is older than "
                f"{OLDEST_READABLE} and cannot be migrated; export it with the qlwr that "
                "wrote it"
            )
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        missing = [t for t in _TABLES if t not in tables]
        if missing:
            raise StoreError(
                f"{self.path}: a qlwr results store without its table(s) {missing}; damaged, "
                f"expected the tables {list(_TABLES)}"
            )
        conn.execute("PRAGMA foreign_keys = ON")
        conn.execute(f"PRAGMA busy_timeout = {int(timeout_s * 1000)}")
        # WAL lets readers (a report, a progress watcher) work during writes. A store on
        # read-only media keeps its journal mode and can still be read.
        if not self.readonly:
            with contextlib.suppress(sqlite3.OperationalError):
                conn.execute("PRAGMA journal_mode = WAL")

    def _identity(self) -> tuple[int, int, int]:
        conn = self._conn
        app_id = conn.execute("PRAGMA application_id").fetchone()[0]
        version = conn.execute("PRAGMA user_version").fetchone()[0]
        n_objects = conn.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
        return int(app_id), int(version), int(n_objects)

    def _create_schema(self) -> None:
        with self._transaction() as conn:
            # Another process may have created the schema since we looked.
            if conn.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]:
                return
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    conn.execute(statement)
            conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    # ---- plumbing -------------------------------------------------------------------

    def close(self) -> None:
        """Close the database connection."""
        self._conn.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ResultsStore({str(self.path)!r})"

    @contextlib.contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction; rolled back on any exception, including Ctrl-C."""
        conn = self._conn
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    @property
    def schema_version(self) -> int:
        """The schema version of the open file (``PRAGMA user_version``)."""
        return int(self._conn.execute("PRAGMA user_version").fetchone()[0])

    # ---- sweeps ---------------------------------------------------------------------

    def create_sweep(
        self,
        sweep_id: str,
        config: Mapping[str, Any] | Any,
        code_version: str,
        *,
        resume: bool = False,
    ) -> bool:
        """Register a sweep, or confirm a resumed one.

        Parameters
        ----------
        sweep_id
            Name of the sweep, e.g. ``"arena1__lwr-power__s0-4__20260501T1200"``.
        config
            The sweep's parameters: a JSON-serialisable mapping or a dataclass.
        code_version
            Version of the code producing the results (see
            :func:`qlwr.sweeps.runner.code_version`).
        resume
            Accept an existing sweep of the same configuration (a resumed sweep).

        Returns
        -------
        bool
            True if the sweep was created, False if an existing one is resumed.

        Raises
        ------
        StoreError
            If the sweep exists with a different configuration, or exists and
            ``resume`` is False.
        """
        _check_id("sweep_id", sweep_id)
        if dataclasses.is_dataclass(config) and not isinstance(config, type):
            config = dataclasses.asdict(config)
        config_json = canonical_json(config)
        with self._transaction() as conn:
            row = conn.execute(
                "SELECT config_json, code_version FROM sweeps WHERE sweep_id = ?", (sweep_id,)
            ).fetchone()
            if row is None:
                conn.execute(
                    "INSERT INTO sweeps (sweep_id, created, config_json, code_version, status) "
                    "VALUES (?, ?, ?, ?, 'running')",
                    (sweep_id, _now(), config_json, str(code_version)),
                )
                return True
            if row[0] != config_json:
                differences = config_differences(json.loads(row[0]), json.loads(config_json))
                raise StoreError(
                    f"{self.path}: sweep {sweep_id!r} already exists with a different "
                    f"configuration ({'; '.join(differences)}); results of two protocols "
                    "are never mixed: use another output folder or a new sweep id"
                )
            if not resume:
                raise StoreError(
                    f"{self.path}: sweep {sweep_id!r} already exists; pass --resume to continue it"
                )
            conn.execute("UPDATE sweeps SET status = 'running' WHERE sweep_id = ?", (sweep_id,))
            return False

    def sweep(self, sweep_id: str) -> dict[str, Any]:
        """The stored record of one sweep, with ``config`` decoded from JSON."""
        row = self._conn.execute(
            "SELECT sweep_id, created, config_json, code_version, status FROM sweeps "
            "WHERE sweep_id = ?",
            (sweep_id,),
        ).fetchone()
        if row is None:
            raise StoreError(f"{self.path}: no sweep {sweep_id!r}")
        try:
            config = json.loads(row[2])
        except (TypeError, json.JSONDecodeError):
            config = None
        if not isinstance(config, dict):
            raise StoreError(
                f"{self.path}: sweeps.config_json of {sweep_id!r}: expected a JSON object (the "
                "sweep's configuration); the store is damaged"
            )
        return {
            "sweep_id": row[0],
            "created": row[1],
            "config": config,
            "code_version": row[3],
            "status": row[4],
        }

    def sweeps(self) -> list[dict[str, Any]]:
        """All sweeps in the store, oldest first (see :meth:`sweep`)."""
        ids = [r[0] for r in self._conn.execute("SELECT sweep_id FROM sweeps ORDER BY created")]
        return [self.sweep(s) for s in ids]

    def set_sweep_status(self, sweep_id: str, status: str) -> None:
        """Set a sweep's status: one of ``running``, ``done``, ``interrupted``, ``failed``."""
        if status not in SWEEP_STATUSES:
            raise ValueError(f"status: expected one of {SWEEP_STATUSES}, got {status!r}")
        with self._transaction() as conn:
            cur = conn.execute(
                "UPDATE sweeps SET status = ? WHERE sweep_id = ?", (status, sweep_id)
            )
            if cur.rowcount == 0:
                raise StoreError(f"{self.path}: no sweep {sweep_id!r}")

    # ---- conditions -----------------------------------------------------------------

    def add_condition(self, sweep_id: str, condition: Condition | Mapping[str, Any]) -> str:
        """Register a condition of a sweep (idempotent) and return its id.

        Parameters
        ----------
        sweep_id
            An existing sweep.
        condition
            A :class:`Condition`, or a mapping of its fields.

        Returns
        -------
        str
            ``condition.condition_id(sweep_id)``.
        """
        if not isinstance(condition, Condition):
            condition = Condition(**condition)
        cid = condition.condition_id(sweep_id)
        values = condition.to_dict()
        params_json = canonical_json(values.pop("params"))
        with self._transaction() as conn:
            if (
                conn.execute("SELECT 1 FROM sweeps WHERE sweep_id = ?", (sweep_id,)).fetchone()
                is None
            ):
                raise StoreError(f"{self.path}: no sweep {sweep_id!r}; create_sweep it first")
            conn.execute(
                "INSERT OR IGNORE INTO conditions (condition_id, sweep_id, "
                + ", ".join(CONDITION_COLUMNS)
                + ", params_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (cid, sweep_id, *(values[c] for c in CONDITION_COLUMNS), params_json),
            )
        return cid

    def conditions(self, sweep_id: str | None = None) -> list[dict[str, Any]]:
        """The conditions of one sweep (or of all), with ``params`` decoded from JSON."""
        sql = (
            "SELECT condition_id, sweep_id, "
            + ", ".join(CONDITION_COLUMNS)
            + ", params_json FROM conditions"
        )
        args: tuple[Any, ...] = ()
        if sweep_id is not None:
            sql += " WHERE sweep_id = ?"
            args = (sweep_id,)
        out = []
        for row in self._conn.execute(sql + " ORDER BY sweep_id, condition_id", args):
            d = dict(zip(("condition_id", "sweep_id", *CONDITION_COLUMNS), row[:-1], strict=True))
            d["params"] = json.loads(row[-1])
            out.append(d)
        return out

    # ---- chunks and runs ------------------------------------------------------------

    def write_chunk(
        self,
        sweep_id: str,
        chunk_id: str,
        rows: Sequence[Mapping[str, Any]],
        *,
        condition_id: str | None = None,
        first_run: int | None = None,
        n_runs: int | None = None,
        metrics: Mapping[str, float] | None = None,
    ) -> bool:
        """Store a chunk's runs and mark the chunk done, in one transaction.

        Parameters
        ----------
        sweep_id
            The sweep the chunk belongs to.
        chunk_id
            Unique id of the chunk (see :func:`qlwr.sweeps.runner.make_chunks`).
        rows
            One mapping per run: ``run_index``, ``start_seed``, ``x0``, ``y0``,
            ``theta0``, ``steps``, ``censored`` (0/1) and, unless censored,
            ``collision_x`` and ``collision_y``; optionally ``elapsed_s``, ``worker``
            and ``condition_id``.
        condition_id, first_run, n_runs
            The chunk's coordinates. When omitted they are taken from the rows (which
            must then be non-empty). The rows' ``run_index`` values must be exactly
            ``first_run .. first_run + n_runs - 1``.
        metrics
            Named per-condition measurements to store with the chunk (for chunks that
            measure e.g. recovery or coverage rather than, or besides, runs).

        Returns
        -------
        bool
            True if written; False if the chunk was already done (nothing changes).

        Raises
        ------
        StoreError
            For rows with missing, unknown or invalid fields, an unknown condition,
            or runs already stored by a different chunk; nothing is written then.
        """
        _check_id("chunk_id", chunk_id)
        if condition_id is None:
            if not rows or "condition_id" not in rows[0]:
                raise StoreError(f"chunk {chunk_id}: condition_id not given and not in the rows")
            condition_id = str(rows[0]["condition_id"])
        if first_run is None:
            if not rows:
                raise StoreError(f"chunk {chunk_id}: first_run not given and no rows")
            first_run = min(operator.index(r["run_index"]) for r in rows if "run_index" in r)
        n_runs = len(rows) if n_runs is None else operator.index(n_runs)
        values = [_run_values(sweep_id, condition_id, chunk_id, r) for r in rows]
        got = sorted(v[2] for v in values)
        if got != list(range(first_run, first_run + n_runs)):
            raise StoreError(
                f"chunk {chunk_id}: expected runs {first_run}..{first_run + n_runs - 1} "
                f"({n_runs} rows), got run_index {_short(got)}"
            )
        metric_items = [(str(k), _metric_value(chunk_id, k, v)) for k, v in (metrics or {}).items()]
        try:
            with self._transaction() as conn:
                done = conn.execute(
                    "SELECT sweep_id, condition_id, first_run, n_runs FROM chunks "
                    "WHERE chunk_id = ?",
                    (chunk_id,),
                ).fetchone()
                if done is not None:
                    if tuple(done) != (sweep_id, condition_id, first_run, n_runs):
                        raise StoreError(
                            f"{self.path}: chunk {chunk_id!r} is already stored for "
                            f"{tuple(done)}, not {(sweep_id, condition_id, first_run, n_runs)}"
                        )
                    return False
                self._check_condition(conn, sweep_id, condition_id)
                if conn.execute("PRAGMA user_version").fetchone()[0] < SCHEMA_VERSION:
                    migrate_runs(conn)  # the stored rows keep their values
                conn.executemany(
                    f"INSERT INTO runs ({', '.join(RUN_COLUMNS)}) "
                    f"VALUES ({', '.join('?' * len(RUN_COLUMNS))})",
                    values,
                )
                conn.execute(
                    "INSERT INTO chunks (sweep_id, chunk_id, condition_id, first_run, n_runs, "
                    "status, finished_at) VALUES (?, ?, ?, ?, ?, 'done', ?)",
                    (sweep_id, chunk_id, condition_id, first_run, n_runs, _now()),
                )
                conn.executemany(
                    "INSERT INTO metrics (condition_id, name, value, chunk_id) VALUES (?, ?, ?, ?)",
                    [(condition_id, k, v, chunk_id) for k, v in metric_items],
                )
        except sqlite3.IntegrityError as exc:
            raise StoreError(
                f"{self.path}: chunk {chunk_id!r} not written ({exc}); "
                "runs or metrics it contains are already stored by another chunk, or a "
                "value is out of range"
            ) from None
        return True

    def _check_condition(self, conn: sqlite3.Connection, sweep_id: str, condition_id: str) -> None:
        row = conn.execute(
            "SELECT sweep_id FROM conditions WHERE condition_id = ?", (condition_id,)
        ).fetchone()
        if row is None:
            raise StoreError(
                f"{self.path}: unknown condition {condition_id!r}; add_condition it first"
            )
        if row[0] != sweep_id:
            raise StoreError(
                f"{self.path}: condition {condition_id!r} belongs to sweep {row[0]!r}, "
                f"not {sweep_id!r}"
            )

    def done_chunks(self, sweep_id: str) -> set[str]:
        """Ids of the chunks of ``sweep_id`` already stored."""
        cur = self._conn.execute("SELECT chunk_id FROM chunks WHERE sweep_id = ?", (sweep_id,))
        return {r[0] for r in cur}

    def chunks(self, sweep_id: str | None = None) -> list[dict[str, Any]]:
        """The stored chunk records (``chunk_id``, ``condition_id``, ``first_run``, ...)."""
        sql = (
            "SELECT sweep_id, chunk_id, condition_id, first_run, n_runs, status, finished_at "
            "FROM chunks"
        )
        args: tuple[Any, ...] = ()
        if sweep_id is not None:
            sql += " WHERE sweep_id = ?"
            args = (sweep_id,)
        keys = ("sweep_id", "chunk_id", "condition_id", "first_run", "n_runs", "status")
        cur = self._conn.execute(sql + " ORDER BY condition_id, first_run", args)
        return [dict(zip((*keys, "finished_at"), r, strict=True)) for r in cur]

    def n_runs(self, sweep_id: str | None = None) -> int:
        """Number of stored runs (of one sweep, or of all).

        Parameters
        ----------
        sweep_id
            Count only this sweep's runs.

        Returns
        -------
        int
        """
        where, args = _where(sweep_id=sweep_id)
        return int(self._conn.execute("SELECT count(*) FROM runs" + where, args).fetchone()[0])

    def _select_runs(
        self, sweep_id: str | None, condition_id: str | None
    ) -> Iterator[tuple[Any, ...]]:
        sql = f"SELECT {', '.join(run_column_sql(self._conn))} FROM runs"
        where, args = _where(sweep_id=sweep_id, condition_id=condition_id)
        return self._conn.execute(sql + where + " ORDER BY sweep_id, condition_id, run_index", args)

    def runs(
        self,
        sweep_id: str | None = None,
        condition_id: str | None = None,
        *,
        as_dicts: bool = False,
    ) -> np.ndarray | list[dict[str, Any]]:
        """The stored runs, ordered by sweep, condition and ``run_index``.

        Parameters
        ----------
        sweep_id, condition_id
            Restrict to one sweep and/or one condition.
        as_dicts
            Return a list of dicts (NULL as None) instead of an array.

        Returns
        -------
        numpy.ndarray or list of dict
            A structured array with the fields of :data:`RUN_COLUMNS`: text fields as
            fixed-width unicode, ``censored`` as bool, NULL floats as NaN and a NULL
            ``worker`` as ``""``.
        """
        rows = list(self._select_runs(sweep_id, condition_id))
        if as_dicts:
            return [dict(zip(RUN_COLUMNS, r, strict=True)) for r in rows]
        return _runs_array(rows)

    # ---- metrics --------------------------------------------------------------------

    def write_metrics(
        self, condition_id: str, metrics: Mapping[str, float], *, replace: bool = False
    ) -> None:
        """Store named measurements of one condition (e.g. ``"collisions_per_10k"``).

        Parameters
        ----------
        condition_id
            An existing condition.
        metrics
            Name to value (a float, or None for "not measured").
        replace
            Overwrite existing values of the same names instead of raising.
        """
        items = [(str(k), _metric_value(condition_id, k, v)) for k, v in metrics.items()]
        verb = "INSERT OR REPLACE" if replace else "INSERT"
        try:
            with self._transaction() as conn:
                if (
                    conn.execute(
                        "SELECT 1 FROM conditions WHERE condition_id = ?", (condition_id,)
                    ).fetchone()
                    is None
                ):
                    raise StoreError(f"{self.path}: unknown condition {condition_id!r}")
                conn.executemany(
                    f"{verb} INTO metrics (condition_id, name, value) VALUES (?, ?, ?)",
                    [(condition_id, k, v) for k, v in items],
                )
        except sqlite3.IntegrityError as exc:
            raise StoreError(
                f"{self.path}: metrics of {condition_id!r} already stored ({exc}); "
                "pass replace=True to overwrite"
            ) from None

    def metrics(
        self, sweep_id: str | None = None, condition_id: str | None = None
    ) -> dict[str, dict[str, float | None]]:
        """Stored measurements as ``{condition_id: {name: value}}``."""
        sql = (
            "SELECT m.condition_id, m.name, m.value FROM metrics m "
            "JOIN conditions c ON c.condition_id = m.condition_id"
        )
        where, args = _where(**{"c.sweep_id": sweep_id, "m.condition_id": condition_id})
        out: dict[str, dict[str, float | None]] = {}
        for cid, name, value in self._conn.execute(sql + where + " ORDER BY 1, 2", args):
            out.setdefault(cid, {})[name] = value
        return out

    # ---- export and merge -----------------------------------------------------------

    def export_csv(self, path: str | os.PathLike[str], sweep_id: str | None = None) -> int:
        """Write the runs joined with their conditions to a CSV file
        (:func:`qlwr.sweeps.store_export.export_csv`); the number of runs written."""
        return store_export.export_csv(self._conn, path, sweep_id)

    def export_parquet(
        self,
        path: str | os.PathLike[str],
        sweep_id: str | None = None,
        *,
        metadata: Mapping[str, str] | None = None,
        checksum_key: str | None = None,
    ) -> int:
        """Write the runs joined with their conditions to a Parquet file (needs pyarrow;
        :func:`qlwr.sweeps.store_export.export_parquet`); the number of runs written."""
        return store_export.export_parquet(
            self._conn, path, sweep_id, metadata=metadata, checksum_key=checksum_key
        )

    def merge_from(self, other: str | os.PathLike[str], sweep_id: str | None = None) -> int:
        """Copy the done chunks of another store into this one.

        For machines that ran parts of a sweep into their own store files (the
        thesis' several computers writing to one place, 3.4.6): each chunk is copied
        in one transaction, chunks already here are skipped, and the sweeps must have
        the same configuration.

        Parameters
        ----------
        other
            Path of the other qlwr results store.
        sweep_id
            Copy only this sweep.

        Returns
        -------
        int
            Number of chunks copied.
        """
        copied = 0
        with ResultsStore(other) as src:
            if src.path.resolve() == self.path.resolve():
                raise StoreError(f"{self.path}: cannot merge a store into itself")
            sweeps = [src.sweep(sweep_id)] if sweep_id is not None else src.sweeps()
            for sw in sweeps:
                sid = sw["sweep_id"]
                self.create_sweep(sid, sw["config"], sw["code_version"], resume=True)
                for cond in src.conditions(sid):
                    cond = {k: cond[k] for k in (*CONDITION_COLUMNS, "params")}
                    self.add_condition(sid, cond)
                done = self.done_chunks(sid)
                for ch in src.chunks(sid):
                    if ch["chunk_id"] in done:
                        continue
                    rows = src._conn.execute(
                        f"SELECT {', '.join(run_column_sql(src._conn))} FROM runs "
                        "WHERE condition_id = ? "
                        "AND run_index >= ? AND run_index < ? ORDER BY run_index",
                        (ch["condition_id"], ch["first_run"], ch["first_run"] + ch["n_runs"]),
                    ).fetchall()
                    chunk_metrics = dict(
                        src._conn.execute(
                            "SELECT name, value FROM metrics WHERE chunk_id = ?", (ch["chunk_id"],)
                        ).fetchall()
                    )
                    copied += self.write_chunk(
                        sid,
                        ch["chunk_id"],
                        [dict(zip(RUN_COLUMNS[1:], r[1:], strict=True)) for r in rows],
                        condition_id=ch["condition_id"],
                        first_run=ch["first_run"],
                        n_runs=ch["n_runs"],
                        metrics=chunk_metrics,
                    )
        self._merge_loose_metrics(other, sweep_id)
        return copied

    def _merge_loose_metrics(self, other: str | os.PathLike[str], sweep_id: str | None) -> None:
        """Copy metrics written outside chunks, keeping values already here."""
        with ResultsStore(other) as src:
            where, args = _where(**{"c.sweep_id": sweep_id})
            where = (where + " AND" if where else " WHERE") + " m.chunk_id IS NULL"
            loose = src._conn.execute(
                "SELECT m.condition_id, m.name, m.value FROM metrics m JOIN conditions c "
                "ON c.condition_id = m.condition_id" + where,
                args,
            ).fetchall()
        with self._transaction() as conn:
            conn.executemany(
                "INSERT OR IGNORE INTO metrics (condition_id, name, value) VALUES (?, ?, ?)", loose
            )


def iter_condition_runs(
    store: ResultsStore, sweep_id: str
) -> Iterable[tuple[dict[str, Any], np.ndarray]]:
    """Yield ``(condition, runs)`` for each condition of a sweep (runs as an array)."""
    for cond in store.conditions(sweep_id):
        yield cond, cast(np.ndarray, store.runs(sweep_id, cond["condition_id"]))


__all__ = ["ResultsStore", "iter_condition_runs"]
