"""A results store's runs written out as CSV or Parquet, joined with their conditions."""

from __future__ import annotations

import csv
import os
import sqlite3
from collections.abc import Iterator, Mapping
from typing import Any

from qlwr._files import atomic_output
from qlwr.sweeps.store_rows import _where
from qlwr.sweeps.store_schema import (
    _EXPORT_BATCH_ROWS,
    CONDITION_COLUMNS,
    EXPORT_COLUMNS,
    RUN_COLUMNS,
    export_digest,
    run_column_sql,
)


def select_export(conn: sqlite3.Connection, sweep_id: str | None) -> sqlite3.Cursor:
    """The runs joined with their conditions, in export order."""
    runs = dict(zip(RUN_COLUMNS, run_column_sql(conn, "r."), strict=True))
    cols = ", ".join(
        f"c.{c}" if c in (*CONDITION_COLUMNS, "params_json") else runs[c] for c in EXPORT_COLUMNS
    )
    where, args = _where(**{"r.sweep_id": sweep_id})
    return conn.execute(
        f"SELECT {cols} FROM runs r JOIN conditions c ON c.condition_id = r.condition_id"
        + where
        + " ORDER BY r.sweep_id, r.condition_id, r.run_index",
        args,
    )


def export_csv(
    conn: sqlite3.Connection, path: str | os.PathLike[str], sweep_id: str | None = None
) -> int:
    """Write the runs joined with their conditions to a CSV file.

    Columns are :data:`EXPORT_COLUMNS`; NULL is written as an empty field and
    floats with ``repr`` precision, so values round-trip exactly. The file is
    written to a temporary name and renamed, never left half-written.

    Returns
    -------
    int
        Number of runs written.
    """
    n = 0
    with atomic_output(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(EXPORT_COLUMNS)
        cur = select_export(conn, sweep_id)
        while batch := cur.fetchmany(_EXPORT_BATCH_ROWS):
            writer.writerows(["" if v is None else v for v in row] for row in batch)
            n += len(batch)
    return n


def export_parquet(
    conn: sqlite3.Connection,
    path: str | os.PathLike[str],
    sweep_id: str | None = None,
    *,
    metadata: Mapping[str, str] | None = None,
    checksum_key: str | None = None,
) -> int:
    """Write the runs joined with their conditions to a Parquet file (needs pyarrow).

    Columns are :data:`EXPORT_COLUMNS` with ``censored`` as a boolean and NULL as
    Parquet null; every value round-trips exactly. The file is compressed with
    zstd: the columns that repeat (condition fields, start poses, seeds) are
    dictionary-encoded, and the continuous measurements (collision positions,
    metres) byte-stream-split, so 300 runs of some 500 conditions take about
    3.5 MB.

    Parameters
    ----------
    path
        The Parquet file (written to a temporary name and renamed).
    sweep_id
        Export only this sweep.
    metadata
        Key-value metadata of the file's schema (see
        :mod:`qlwr.experiments.export`, which stores what a report needs there).
    checksum_key
        If given, the schema metadata also holds, under this key, the
        :func:`export_digest` of ``metadata`` and the rows (computed in a first
        pass over them), so a reader can tell a damaged file.

    Returns
    -------
    int
        Number of runs written.
    """
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError("exporting to Parquet needs pyarrow: pip install qlwr[parquet]") from None
    types = {
        "run_index": pa.int64(),
        "start_seed": pa.int64(),
        "steps": pa.int64(),
        "train_seed": pa.int64(),
        "degree": pa.int64(),
        "censored": pa.bool_(),
        "power": pa.float64(),
        **{c: pa.float64() for c in ("x0", "y0", "theta0", "collision_x", "collision_y")},
        "elapsed_s": pa.float64(),
        "metres": pa.float64(),
        "tail_extent_m": pa.float64(),
        "stall_onset": pa.int64(),
    }
    schema = pa.schema([(c, types.get(c, pa.string())) for c in EXPORT_COLUMNS])

    def tables() -> Iterator[Any]:
        cur = select_export(conn, sweep_id)
        any_rows = False
        while batch := cur.fetchmany(_EXPORT_BATCH_ROWS):
            any_rows = True
            columns = dict(zip(EXPORT_COLUMNS, map(list, zip(*batch, strict=True)), strict=True))
            columns["censored"] = [bool(v) for v in columns["censored"]]
            yield pa.table(columns, schema=schema)
        if not any_rows:  # the digest hashes the schema with the first table
            yield schema.empty_table()

    meta = {str(k): str(v) for k, v in (metadata or {}).items()}
    if checksum_key is not None:
        meta[checksum_key] = export_digest(meta, tables())
    if meta:
        schema = schema.with_metadata(meta)
    # Nearly every value of these is distinct: a dictionary would only grow.
    continuous = ["collision_x", "collision_y", "metres", "tail_extent_m"]
    options = {
        "compression": "zstd",
        "use_dictionary": [c for c in EXPORT_COLUMNS if c not in continuous],
        "use_byte_stream_split": continuous,
    }
    n = 0
    with (
        atomic_output(path, "wb") as fh,
        pq.ParquetWriter(fh, schema, **options) as writer,
    ):
        for table in tables():
            writer.write_table(table.replace_schema_metadata(schema.metadata))
            n += table.num_rows
    return n


__all__ = ["export_csv", "export_parquet", "select_export"]
