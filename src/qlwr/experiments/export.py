"""One sweep as one compact Parquet file from which its report can be rendered again.

``qlwr report STORE --parquet FILE`` writes it (:func:`write_export`); ``qlwr report
FILE`` renders the report from it alone (:func:`read_export`,
:func:`qlwr.experiments.report.write_report_from_export`). The file's rows are the
runs joined with their conditions (:data:`qlwr.sweeps.store_schema.EXPORT_COLUMNS`, any
Parquet reader opens them); its schema metadata, under :data:`METADATA_KEY`, holds the
rest of what the report is made of, as JSON:

``format``, ``version``
    :data:`EXPORT_FORMAT` and :data:`EXPORT_VERSION`.

Beside it, under :data:`CHECKSUM_KEY`, the SHA-256 of that JSON and of every row: a
flipped byte anywhere in the file makes :func:`read_export` refuse it, naming it.
The rest of the JSON:

``store_file``
    The file name of the store it came from (quoted in the report).
``sweep``
    The sweep's record: ``sweep_id``, ``created``, ``config`` (the protocol),
    ``code_version``, ``status``.
``conditions``
    Every condition of the sweep, including the recovery ones that have no runs.
``metrics``
    ``{condition_id: {name: value}}``: recovery, coverage and other measurements.
``arenas``
    ``{arena as the protocol names it: the arena's TOML text}``, so the report does
    not depend on the arena files of whoever renders it.
``mechanism``, ``sensitivity``, ``extended``
    The results of those stages of a reproduction (``mechanism.json``,
    ``sensitivity/sensitivity.json``, ``extended.json``), or null.
``notes``, ``figures``
    The notes of the reproduction's report and the figures drawn from its trained
    tables (titles and file names; the images stay in the run folder).
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_rows import runs_array
from qlwr.sweeps.store_schema import RUN_COLUMNS, export_digest, legacy_batches

EXPORT_FORMAT = "qlwr sweep export"
EXPORT_VERSION = 4
"""Bumped whenever a reader of an older version could misread the file. Version 2
adds the checksum (:data:`CHECKSUM_KEY`); version 3 hashes the schema once rather than
once per batch of 65,536 rows, so the checksum no longer depends on the batching;
version 4 adds the runs' ``stall_onset``. Versions 1 (no checksum), 2 (checked batch
by batch, as written) and 3 are still read, their stall onsets as not recorded."""

METADATA_KEY = "qlwr.sweep_export"
"""The key of the Parquet schema metadata that holds the export's JSON."""

CHECKSUM_KEY = "qlwr.sweep_export.sha256"
"""The key of the schema metadata that holds the SHA-256 of the export's JSON and rows
(:func:`qlwr.sweeps.store_schema.export_digest`), checked by :func:`read_export`."""

_PARQUET_MAGIC = b"PAR1"


def is_export(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a Parquet file (by its first bytes; an export or not)."""
    try:
        with open(path, "rb") as fh:
            return fh.read(len(_PARQUET_MAGIC)) == _PARQUET_MAGIC
    except OSError:
        return False


def _arena_text(name: str) -> str:
    """The TOML text of a shipped arena (by name) or of an arena file (by path)."""
    from importlib import resources

    from qlwr.sim.arena import list_arenas

    if name in list_arenas():
        return (resources.files("qlwr.arenas") / f"{name}.toml").read_text(encoding="utf-8")
    try:
        return Path(name).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FileNotFoundError(
            f"arena {name!r} of the sweep: cannot read it to put it in the export ({exc}); "
            "expected a shipped arena name or a readable arena file"
        ) from None


def write_export(
    store_path: str | os.PathLike[str],
    path: str | os.PathLike[str],
    sweep_id: str,
) -> int:
    """Export one sweep of a store, with everything its report needs, to ``path``.

    Parameters
    ----------
    store_path
        The results store; the files a reproduction wrote beside it (``run.json``,
        ``mechanism.json``, ``sensitivity/``) are read from its folder.
    path
        The Parquet file to write (atomically).
    sweep_id
        The sweep.

    Returns
    -------
    int
        Number of runs written.
    """
    from qlwr.experiments.saved_results import folder_results, saved_report_context

    store_path = Path(store_path)
    folder = store_path.parent
    with ResultsStore(store_path, readonly=True) as store:
        sweep = store.sweep(sweep_id)
        conditions = store.conditions(sweep_id)
        metrics = store.metrics(sweep_id)
        names = list(sweep["config"].get("arenas") or sorted({c["arena"] for c in conditions}))
        meta = {
            "format": EXPORT_FORMAT,
            "version": EXPORT_VERSION,
            "store_file": store_path.name,
            "sweep": sweep,
            "conditions": conditions,
            "metrics": metrics,
            "arenas": {name: _arena_text(name) for name in names},
            **folder_results(folder),
            **saved_report_context(folder, sweep_id),
        }
        # Plain json (not canonical_json): the stages' results may hold NaN, which
        # JSON spells NaN and reads back as NaN.
        return store.export_parquet(
            path, sweep_id, metadata={METADATA_KEY: json.dumps(meta)}, checksum_key=CHECKSUM_KEY
        )


@dataclass
class SweepExport:
    """An export read back (see :func:`read_export`)."""

    path: Path
    store_file: str
    sweep: dict[str, Any]
    conditions: list[dict[str, Any]]
    metrics: dict[str, dict[str, float | None]]
    runs: np.ndarray
    """The runs as :meth:`qlwr.sweeps.store.ResultsStore.runs` returns them."""
    arenas: dict[str, str] = field(default_factory=dict)
    mechanism: dict[str, Any] | None = None
    sensitivity: dict[str, Any] | None = None
    extended: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)
    figures: dict[str, str] = field(default_factory=dict)

    def groups(self) -> list[Any]:
        """The conditions grouped over training seeds, as from the store."""
        from qlwr.experiments.results import build_groups

        return build_groups(self.conditions, self.runs, self.metrics)

    def load_arenas(self, names: list[str]) -> list[Any]:
        """The arenas ``names``, built from the TOML texts the export carries."""
        from qlwr.sim.arena import load_arena

        missing = [n for n in names if n not in self.arenas]
        if missing:
            raise ValueError(
                f"{self.path}: arenas {missing} of the sweep are not in the export; expected "
                f"one of {sorted(self.arenas)}"
            )
        with tempfile.TemporaryDirectory(prefix="qlwr-export-arenas-") as tmp:
            out = []
            for name in names:
                # The file's stem is the arena's name unless its TOML sets one, as
                # when it was loaded for the sweep.
                arena_file = Path(tmp) / f"{Path(name).stem}.toml"
                arena_file.write_text(self.arenas[name], encoding="utf-8")
                out.append(load_arena(arena_file))
            return out


def read_export(path: str | os.PathLike[str]) -> SweepExport:
    """Read an export written by :func:`write_export`.

    Raises
    ------
    ImportError
        Without pyarrow (``pip install qlwr[parquet]``).
    ValueError
        If the file is not Parquet, has no qlwr sweep metadata, is of another export
        version, or fails its checksum (damaged); the message names the file.
    """
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise ImportError(
            "reading a Parquet export needs pyarrow: pip install qlwr[parquet]"
        ) from None
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such export file")
    expected = "expected an export written by `qlwr report STORE --parquet FILE`"
    damaged = "damaged (it fails its checksum); export it again from its store"
    try:
        pf = pq.ParquetFile(path)
        file_meta = dict(pf.schema_arrow.metadata or {})
        raw = file_meta.get(METADATA_KEY.encode())
    except Exception as exc:  # pyarrow raises its own types for a damaged file
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ValueError(f"{path}: not a readable Parquet file ({reason}); {expected}") from None
    if raw is None:
        raise ValueError(f"{path}: a Parquet file without qlwr's sweep metadata; {expected}")
    try:
        meta = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: its {METADATA_KEY} metadata is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: its {METADATA_KEY} metadata is not a JSON object; {damaged}")
    if meta.get("format") != EXPORT_FORMAT or meta.get("version") not in (1, 2, 3, EXPORT_VERSION):
        raise ValueError(
            f"{path}: export format {meta.get('format')!r} version {meta.get('version')!r}; "
            f"this qlwr reads {EXPORT_FORMAT!r} versions 1 to {EXPORT_VERSION}"
        )
    try:
        table = pf.read()
    except Exception:  # a damaged page: pyarrow's errors span several lines
        raise ValueError(f"{path}: {damaged}") from None
    if meta["version"] >= 2:
        stored = file_meta.pop(CHECKSUM_KEY.encode(), b"").decode("ascii", "replace")
        text = {
            k.decode("utf-8", "replace"): v.decode("utf-8", "replace") for k, v in file_meta.items()
        }
        # Version 2's writer hashed the schema once per batch of rows, version 3's once.
        legacy = meta["version"] == 2
        tables = legacy_batches(table) if legacy else [table]
        if stored != export_digest(text, tables, schema_per_table=legacy):
            raise ValueError(f"{path}: {damaged}")
    # Exports before version 4 have no stall_onset: not recorded.
    columns = [
        table.column(c).to_pylist() if c in table.column_names else [None] * table.num_rows
        for c in RUN_COLUMNS
    ]
    censored = RUN_COLUMNS.index("censored")
    columns[censored] = [int(v) for v in columns[censored]]
    return SweepExport(
        path=path,
        store_file=str(meta["store_file"]),
        sweep=meta["sweep"],
        conditions=meta["conditions"],
        metrics=meta["metrics"],
        runs=runs_array(list(zip(*columns, strict=True))),
        arenas=dict(meta.get("arenas", {})),
        mechanism=meta.get("mechanism"),
        sensitivity=meta.get("sensitivity"),
        extended=meta.get("extended"),
        notes=list(meta.get("notes", [])),
        figures=dict(meta.get("figures", {})),
    )
