"""Tests for qlwr.sweeps.store: schema, transactional chunk writes, refusal of
foreign files, exports and merging."""

from __future__ import annotations

import csv
import math
import sqlite3
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import (
    APPLICATION_ID,
    EXPORT_COLUMNS,
    RUN_COLUMNS,
    SCHEMA_VERSION,
    Condition,
    StoreError,
)

SWEEP = "arena1__lwr-power__s0-1__test"
CONFIG = {"runs_per_condition": 6, "chunk_size": 3, "step_cap": 100_000, "powers": [1.0, 2.0]}


def _row(i: int, *, censored: bool = False, **extra: Any) -> dict[str, Any]:
    return {
        "run_index": i,
        "start_seed": 1000 + i,
        "x0": 0.25 * i,
        "y0": 1.0 / 3.0 + i,
        "theta0": 0.1 * i,
        "steps": 100_000 if censored else 10 * i + 7,
        "censored": int(censored),
        "collision_x": None if censored else 2.0 + i,
        "collision_y": None if censored else -1.5 - i,
        "elapsed_s": 0.01 * i,
        "worker": f"host:{100 + i}",
        **extra,
    }


@pytest.fixture
def store(tmp_path: Path) -> ResultsStore:
    s = ResultsStore(tmp_path / "results.sqlite")
    s.create_sweep(SWEEP, CONFIG, code_version="0.1.0+gtest")
    yield s
    s.close()


@pytest.fixture
def cids(store: ResultsStore) -> list[str]:
    return [
        store.add_condition(
            SWEEP, Condition("lwr", "arena1", "arena1", train_seed=s, power=2.0, degree=0)
        )
        for s in (0, 1)
    ]


def _write(store: ResultsStore, cid: str, first: int, n: int, **kw: Any) -> bool:
    rows = [_row(i, censored=(i % 3 == 2)) for i in range(first, first + n)]
    return store.write_chunk(SWEEP, f"{cid}/{first}", rows, condition_id=cid, first_run=first, **kw)


def _count(store: ResultsStore, table: str) -> int:
    return store._conn.execute(f"SELECT count(*) FROM {table}").fetchone()[0]


# --------------------------------------------------------------------------------------
# schema and opening
# --------------------------------------------------------------------------------------


def test_new_store_has_schema_and_pragmas(tmp_path: Path) -> None:
    path = tmp_path / "new.sqlite"
    with ResultsStore(path) as s:
        assert s.schema_version == SCHEMA_VERSION
        tables = {
            r[0] for r in s._conn.execute("SELECT name FROM sqlite_master WHERE type='table'")
        }
        assert tables == {"sweeps", "conditions", "runs", "chunks", "metrics"}
        cols = [r[1] for r in s._conn.execute("PRAGMA table_info(runs)")]
        assert tuple(cols) == RUN_COLUMNS
        pk = [
            r[1]
            for r in sorted(s._conn.execute("PRAGMA table_info(runs)"), key=lambda r: r[5])
            if r[5]
        ]
        assert pk == ["condition_id", "run_index"]
        assert s._conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert s._conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1
        assert s._conn.execute("PRAGMA busy_timeout").fetchone()[0] > 0
        assert s._conn.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
    # Reopening an existing store works and keeps its content.
    with ResultsStore(path) as s:
        s.create_sweep("x", {}, "v")
    with ResultsStore(path) as s:
        assert [w["sweep_id"] for w in s.sweeps()] == ["x"]


def test_text_file_is_refused_and_left_untouched(tmp_path: Path) -> None:
    path = tmp_path / "notes.txt"
    content = b"these are my notes\nnot a database\n" * 50
    path.write_bytes(content)
    with pytest.raises(StoreError, match=r"notes\.txt.*not a SQLite database"):
        ResultsStore(path)
    assert path.read_bytes() == content
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_truncated_sqlite_file_is_refused_and_left_untouched(tmp_path: Path) -> None:
    path = tmp_path / "broken.sqlite"
    content = b"SQLite format 3\x00" + b"\x00garbage" * 20
    path.write_bytes(content)
    with pytest.raises(StoreError, match=r"broken\.sqlite"):
        ResultsStore(path)
    assert path.read_bytes() == content


def test_foreign_sqlite_database_is_refused_and_left_untouched(tmp_path: Path) -> None:
    path = tmp_path / "other.db"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
    conn.execute("INSERT INTO customers VALUES (1, 'Ada')")
    conn.commit()
    conn.close()
    content = path.read_bytes()
    with pytest.raises(StoreError, match=r"other\.db.*not a qlwr results store"):
        ResultsStore(path)
    assert path.read_bytes() == content


def test_newer_schema_version_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "future.sqlite"
    ResultsStore(path).close()
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    conn.commit()
    conn.close()
    content = path.read_bytes()
    with pytest.raises(StoreError, match=rf"future\.sqlite.*version {SCHEMA_VERSION + 1}.*newer"):
        ResultsStore(path)
    assert path.read_bytes() == content


def test_missing_directory_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(StoreError, match="does not exist"):
        ResultsStore(tmp_path / "nope" / "results.sqlite")


# --------------------------------------------------------------------------------------
# sweeps and conditions
# --------------------------------------------------------------------------------------


def test_create_sweep_resume_rules(store: ResultsStore) -> None:
    rec = store.sweep(SWEEP)
    assert rec["config"] == CONFIG
    assert rec["code_version"] == "0.1.0+gtest"
    assert rec["status"] == "running"
    with pytest.raises(StoreError, match="already exists; pass --resume"):
        store.create_sweep(SWEEP, CONFIG, "0.1.0+gtest")
    # Same configuration, key order and tuple/list spelling do not matter.
    same = {"powers": (1.0, 2.0), "step_cap": 100_000, "chunk_size": 3, "runs_per_condition": 6}
    assert store.create_sweep(SWEEP, same, "0.1.0+gtest", resume=True) is False
    with pytest.raises(StoreError, match="different configuration"):
        store.create_sweep(SWEEP, {**CONFIG, "chunk_size": 4}, "0.1.0+gtest", resume=True)
    with pytest.raises(ValueError, match="JSON"):
        store.create_sweep("nan-sweep", {"x": math.nan}, "v")


def test_condition_id_is_stable_and_normalised(store: ResultsStore) -> None:
    a = Condition("lwr", "arena1", train_seed=np.int64(3), power=2, degree=1, params={"k": 10})
    b = Condition("lwr", "arena1", train_seed=3, power=2.0, degree=1, params={"k": np.int32(10)})
    assert a.condition_id(SWEEP) == b.condition_id(SWEEP)
    assert a.condition_id(SWEEP) != a.condition_id("another-sweep")
    assert a.condition_id(SWEEP) != Condition("lwr", "arena1", power=2.5).condition_id(SWEEP)
    cid = store.add_condition(SWEEP, a)
    assert store.add_condition(SWEEP, b.to_dict()) == cid  # idempotent
    (cond,) = store.conditions(SWEEP)
    assert cond["condition_id"] == cid
    assert cond["power"] == 2.0 and cond["degree"] == 1 and cond["params"] == {"k": 10}
    with pytest.raises(StoreError, match="no sweep"):
        store.add_condition("missing", a)
    with pytest.raises(ValueError, match="controller"):
        Condition("", "arena1")


# --------------------------------------------------------------------------------------
# chunk writes
# --------------------------------------------------------------------------------------


def test_write_chunk_and_read_back(store: ResultsStore, cids: list[str]) -> None:
    assert _write(store, cids[0], 0, 3) is True
    assert _write(store, cids[0], 3, 3) is True
    assert store.done_chunks(SWEEP) == {f"{cids[0]}/0", f"{cids[0]}/3"}
    runs = store.runs(SWEEP, cids[0])
    assert runs.dtype.names == RUN_COLUMNS
    assert runs["run_index"].tolist() == list(range(6))
    expected = [_row(i, censored=(i % 3 == 2)) for i in range(6)]
    assert runs["steps"].tolist() == [r["steps"] for r in expected]
    assert runs["censored"].tolist() == [bool(r["censored"]) for r in expected]
    assert np.isnan(runs["collision_x"][2]) and runs["collision_x"][0] == 2.0
    assert runs["y0"][1] == 1.0 / 3.0 + 1  # floats stored exactly
    dicts = store.runs(SWEEP, cids[0], as_dicts=True)
    assert dicts[2]["collision_x"] is None and dicts[0]["worker"] == "host:100"
    assert len(store.runs()) == 6 and len(store.runs(condition_id=cids[1])) == 0


def test_duplicate_chunk_is_a_noop(store: ResultsStore, cids: list[str]) -> None:
    assert _write(store, cids[0], 0, 3)
    before = store.runs(SWEEP, as_dicts=True)
    assert _write(store, cids[0], 0, 3) is False
    # A retried chunk with different (e.g. non-deterministic timing) values is ignored too.
    rows = [_row(i, elapsed_s=99.0) for i in range(3)]
    assert store.write_chunk(SWEEP, f"{cids[0]}/0", rows, condition_id=cids[0]) is False
    assert store.runs(SWEEP, as_dicts=True) == before
    assert _count(store, "runs") == 3 and _count(store, "chunks") == 1


def test_second_store_handle_sees_done_chunk(store: ResultsStore, cids: list[str]) -> None:
    """Two drivers sharing one file: the chunk check runs inside the write lock."""
    with ResultsStore(store.path) as other:
        assert _write(other, cids[0], 0, 3) is True
        assert _write(store, cids[0], 0, 3) is False
    assert _count(store, "runs") == 3


def test_overlapping_chunk_writes_nothing(store: ResultsStore, cids: list[str]) -> None:
    assert _write(store, cids[0], 0, 3)
    rows = [_row(i) for i in range(2, 5)]  # run 2 is already stored by chunk /0
    with pytest.raises(StoreError, match="already stored by another chunk"):
        store.write_chunk(SWEEP, f"{cids[0]}/2", rows, condition_id=cids[0], first_run=2)
    assert _count(store, "runs") == 3
    assert store.done_chunks(SWEEP) == {f"{cids[0]}/0"}


def test_failure_mid_transaction_leaves_no_partial_rows(
    store: ResultsStore, cids: list[str]
) -> None:
    # Make the very last statement of the transaction (marking the chunk done) fail,
    # after every run row was inserted.
    store._conn.execute(
        "CREATE TEMP TRIGGER fail_chunk BEFORE INSERT ON chunks "
        "BEGIN SELECT RAISE(ABORT, 'simulated crash'); END"
    )
    with pytest.raises((StoreError, sqlite3.DatabaseError), match="simulated crash"):
        _write(store, cids[0], 0, 3)
    assert _count(store, "runs") == 0 and _count(store, "chunks") == 0
    store._conn.execute("DROP TRIGGER fail_chunk")
    assert _write(store, cids[0], 0, 3) is True
    assert _count(store, "runs") == 3


def test_keyboard_interrupt_mid_transaction_rolls_back(
    store: ResultsStore, cids: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    real = store._check_condition

    def interrupted(*args: Any) -> None:
        real(*args)
        store._conn.execute(  # a partial write, then Ctrl-C
            "INSERT INTO runs (sweep_id, condition_id, run_index, start_seed, x0, y0, theta0, "
            "steps, censored, collision_x, collision_y) VALUES (?, ?, 0, 0, 0, 0, 0, 1, 0, 0, 0)",
            (SWEEP, cids[0]),
        )
        raise KeyboardInterrupt

    monkeypatch.setattr(store, "_check_condition", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _write(store, cids[0], 0, 3)
    assert _count(store, "runs") == 0 and store.done_chunks(SWEEP) == set()


@pytest.mark.parametrize(
    ("rows", "match"),
    [
        ([_row(0), _row(1), {**_row(2), "censored": 2}], "censored must be 0 or 1"),
        ([_row(0), _row(1), {k: v for k, v in _row(2).items() if k != "steps"}], "missing"),
        ([_row(0), _row(1), {**_row(2), "collison_x": 1.0}], "unknown fields"),
        ([_row(0), _row(1), _row(2, collision_x=None)], "required unless censored"),
        ([_row(0), _row(1), _row(2, censored=True, collision_x=1.0)], "no collision position"),
        ([_row(0), _row(1), _row(3)], r"expected runs 0\.\.2"),
        ([_row(0), _row(1), _row(2, steps=1.5)], "steps must be an integer"),
        ([_row(0), _row(1), _row(2, x0=math.nan)], "x0 is NaN"),
    ],
)
def test_invalid_rows_are_rejected_whole(
    store: ResultsStore, cids: list[str], rows: list[dict[str, Any]], match: str
) -> None:
    with pytest.raises(StoreError, match=match):
        store.write_chunk(SWEEP, f"{cids[0]}/0", rows, condition_id=cids[0], first_run=0)
    assert _count(store, "runs") == 0 and _count(store, "chunks") == 0


def test_unknown_condition_and_wrong_sweep(store: ResultsStore, cids: list[str]) -> None:
    with pytest.raises(StoreError, match="unknown condition"):
        store.write_chunk(SWEEP, "x/0", [_row(0)], condition_id="0123456789abcdef")
    store.create_sweep("other", {}, "v")
    with pytest.raises(StoreError, match="belongs to sweep"):
        store.write_chunk("other", "x/0", [_row(0)], condition_id=cids[0])
    assert _count(store, "runs") == 0


def test_numpy_values_are_accepted(store: ResultsStore, cids: list[str]) -> None:
    rows = [
        {
            **_row(i),
            "run_index": np.int64(i),
            "steps": np.int32(5),
            "x0": np.float32(0.5),
            "censored": np.bool_(False),
        }
        for i in range(2)
    ]
    assert store.write_chunk(SWEEP, "np/0", rows, condition_id=cids[0])
    assert store.runs(SWEEP)["steps"].tolist() == [5, 5]


def test_metrics(store: ResultsStore, cids: list[str]) -> None:
    store.write_metrics(cids[0], {"collisions_per_10k": 3.5, "stuck": 0, "coverage": None})
    with pytest.raises(StoreError, match="replace=True"):
        store.write_metrics(cids[0], {"stuck": 1})
    store.write_metrics(cids[0], {"stuck": 1}, replace=True)
    assert store.write_chunk(
        SWEEP,
        f"{cids[1]}/recovery",
        [],
        condition_id=cids[1],
        first_run=0,
        metrics={"collisions_per_10k": 1.25},
    )
    assert store.metrics(SWEEP) == {
        cids[0]: {"collisions_per_10k": 3.5, "coverage": None, "stuck": 1.0},
        cids[1]: {"collisions_per_10k": 1.25},
    }
    assert store.metrics(condition_id=cids[1]) == {cids[1]: {"collisions_per_10k": 1.25}}


# --------------------------------------------------------------------------------------
# export and merge
# --------------------------------------------------------------------------------------


def _filled(store: ResultsStore, cids: list[str]) -> None:
    for cid in cids:
        _write(store, cid, 0, 3)
        _write(store, cid, 3, 3)


def test_export_csv_round_trip(store: ResultsStore, cids: list[str], tmp_path: Path) -> None:
    _filled(store, cids)
    out = tmp_path / "runs.csv"
    assert store.export_csv(out, SWEEP) == 12
    with out.open(newline="") as fh:
        table = list(csv.DictReader(fh))
    assert tuple(table[0]) == EXPORT_COLUMNS
    assert len(table) == 12
    runs = store.runs(SWEEP)
    assert [int(r["steps"]) for r in table] == runs["steps"].tolist()
    assert [float(r["y0"]) for r in table] == runs["y0"].tolist()  # exact float round trip
    assert [r["collision_x"] == "" for r in table] == runs["censored"].tolist()
    assert {r["train_seed"] for r in table} == {"0", "1"}
    assert {r["controller"] for r in table} == {"lwr"}
    assert store.export_csv(tmp_path / "none.csv", "missing-sweep") == 0
    assert not list(tmp_path.glob(".*.tmp-*"))


def test_export_parquet_round_trip(store: ResultsStore, cids: list[str], tmp_path: Path) -> None:
    pq = pytest.importorskip("pyarrow.parquet")
    _filled(store, cids)
    out = tmp_path / "runs.parquet"
    assert store.export_parquet(out) == 12
    table = pq.read_table(out)
    assert tuple(table.column_names) == EXPORT_COLUMNS
    assert table.num_rows == 12
    runs = store.runs(SWEEP)
    assert table.column("steps").to_pylist() == runs["steps"].tolist()
    assert table.column("censored").to_pylist() == runs["censored"].tolist()
    assert table.column("y0").to_pylist() == runs["y0"].tolist()
    cx = table.column("collision_x").to_pylist()
    assert [v is None for v in cx] == runs["censored"].tolist()
    assert table.column("power").to_pylist() == [2.0] * 12
    assert store.export_parquet(tmp_path / "empty.parquet", "missing-sweep") == 0
    assert pq.read_table(tmp_path / "empty.parquet").num_rows == 0


def test_export_parquet_without_pyarrow_says_how_to_install(
    store: ResultsStore, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(ImportError, match=r"pip install qlwr\[parquet\]"):
        store.export_parquet(tmp_path / "x.parquet")
    assert not (tmp_path / "x.parquet").exists()


def test_merge_from_another_machine(store: ResultsStore, cids: list[str], tmp_path: Path) -> None:
    _write(store, cids[0], 0, 3)
    store.write_metrics(cids[0], {"coverage": 0.5})
    with ResultsStore(tmp_path / "machine2.sqlite") as other:
        other.create_sweep(SWEEP, CONFIG, "0.1.0+gtest")
        for s in (0, 1):
            other.add_condition(
                SWEEP, Condition("lwr", "arena1", "arena1", train_seed=s, power=2.0, degree=0)
            )
        _write(other, cids[0], 0, 3)  # done on both machines
        _write(other, cids[1], 0, 3)
        _write(other, cids[1], 3, 3, metrics={"stuck": 0.0})
        other.write_metrics(cids[0], {"coverage": 0.9})  # kept as is here
    assert store.merge_from(tmp_path / "machine2.sqlite") == 2
    assert store.merge_from(tmp_path / "machine2.sqlite") == 0
    assert len(store.runs(SWEEP, cids[1])) == 6 and _count(store, "runs") == 9
    assert store.metrics(SWEEP) == {cids[0]: {"coverage": 0.5}, cids[1]: {"stuck": 0.0}}
    with ResultsStore(tmp_path / "different.sqlite") as other:
        other.create_sweep(SWEEP, {"something": "else"}, "v")
    with pytest.raises(StoreError, match="different configuration"):
        store.merge_from(tmp_path / "different.sqlite")


def test_report_never_writes_to_the_store_it_reads(tmp_path, capsys):
    from qlwr.cli import main

    empty = tmp_path / "results.sqlite"
    empty.write_bytes(b"")
    assert main(["report", str(empty)]) == 2
    assert "empty file" in capsys.readouterr().err
    assert empty.read_bytes() == b"" and sorted(p.name for p in tmp_path.iterdir()) == [
        "results.sqlite"
    ]
    with pytest.raises(StoreError, match="no such file"):
        ResultsStore(tmp_path / "missing.sqlite", readonly=True)
    assert not (tmp_path / "missing.sqlite").exists()


def test_a_store_on_read_only_media_is_read_without_side_files(tmp_path, monkeypatch):
    from qlwr.sweeps import store as store_module

    path = tmp_path / "results.sqlite"
    with ResultsStore(path) as s:
        assert s._conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        s.create_sweep("demo", {"runs": 1}, "0.1.0")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]
    monkeypatch.setattr(store_module, "_folder_writable", lambda folder: False)
    with ResultsStore(path, readonly=True) as s:
        assert [w["sweep_id"] for w in s.sweeps()] == ["demo"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]  # no -shm, -wal
    # Writes still waiting in the -wal file cannot be read there without a -shm file.
    (tmp_path / "results.sqlite-wal").write_bytes(b"pending")
    with pytest.raises(StoreError, match=r"results.sqlite-wal, which cannot be read without"):
        ResultsStore(path, readonly=True)


def test_a_store_missing_a_table_is_named_in_one_line(tmp_path):
    path = tmp_path / "results.sqlite"
    with ResultsStore(path) as s:
        s.create_sweep("demo", {"runs": 1}, "0.1.0")
    with sqlite3.connect(path) as conn:
        conn.execute("DROP TABLE metrics")
    for readonly in (True, False):
        with pytest.raises(StoreError, match=r"results store without its table\(s\) \['metrics'\]"):
            ResultsStore(path, readonly=readonly)


def test_n_runs_counts_a_sweeps_runs(tmp_path):
    with ResultsStore(tmp_path / "results.sqlite") as s:
        s.create_sweep("demo", {"runs": 2}, "0.1.0")
        assert s.n_runs("demo") == s.n_runs() == 0
        cid = s.add_condition("demo", Condition("random", "arena1"))
        rows = [
            dict(
                run_index=i,
                start_seed=i,
                x0=0.0,
                y0=0.0,
                theta0=0.0,
                steps=5,
                censored=0,
                collision_x=1.0,
                collision_y=1.0,
            )
            for i in range(2)
        ]
        s.write_chunk("demo", f"{cid}/0", rows, condition_id=cid, first_run=0)
        assert s.n_runs("demo") == s.n_runs() == 2 and s.n_runs("other") == 0


# --------------------------------------------------------------------------------------
# stall onsets, and stores of schema version 2 (before them)
# --------------------------------------------------------------------------------------


def _version2_store(path: Path) -> None:
    """A store as schema version 2 made it: ``runs`` without ``stall_onset``."""
    from qlwr.sweeps.store_schema import _SCHEMA

    old = "\n".join(line for line in _SCHEMA.splitlines() if "stall_onset" not in line)
    assert old != _SCHEMA
    conn = sqlite3.connect(path)
    conn.executescript(old)
    conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
    conn.execute("PRAGMA user_version = 2")
    conn.commit()
    conn.close()


def test_stall_onsets_are_stored_and_read_back(store: ResultsStore, cids: list[str]) -> None:
    rows = [_row(0, stall_onset=0), _row(1, stall_onset=4_321), _row(2, censored=True)]
    store.write_chunk(SWEEP, "c", rows, condition_id=cids[0], first_run=0)
    got = store.runs(SWEEP, cids[0])
    assert got["stall_onset"].tolist() == [0, 4_321, -1]  # -1: not recorded (NULL)
    assert [r["stall_onset"] for r in store.runs(SWEEP, cids[0], as_dicts=True)] == [0, 4_321, None]
    with pytest.raises(StoreError, match="stall_onset must be >= 0"):
        store.write_chunk(SWEEP, "d", [_row(3, stall_onset=-2)], condition_id=cids[1])


def test_a_version_2_store_is_read_then_migrated_when_written(tmp_path: Path) -> None:
    path = tmp_path / "old.sqlite"
    _version2_store(path)
    with ResultsStore(path) as old:
        old.create_sweep(SWEEP, CONFIG, code_version="0.1.0+gtest")
        cid = old.add_condition(SWEEP, Condition("qtable", "arena1", "arena1", train_seed=0))
        # Rows as version 2 wrote them, straight into its table.
        old._conn.execute(
            "INSERT INTO runs (sweep_id, condition_id, run_index, start_seed, x0, y0, theta0,"
            " steps, censored) VALUES (?, ?, 0, 1, 0.5, 0.5, 0.0, 100000, 1)",
            (SWEEP, cid),
        )
        old._conn.commit()
        assert old.schema_version == 2
        assert old.runs(SWEEP)["stall_onset"].tolist() == [-1]
        old.write_chunk(SWEEP, "c1", [_row(1, stall_onset=7)], condition_id=cid)
        assert old.schema_version == SCHEMA_VERSION
        assert old.runs(SWEEP)["stall_onset"].tolist() == [-1, 7]  # the old row kept
    with ResultsStore(path) as again:
        assert again.schema_version == SCHEMA_VERSION and again.n_runs(SWEEP) == 2


def test_a_version_1_store_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "v1.sqlite"
    _version2_store(path)
    conn = sqlite3.connect(path)
    conn.execute("PRAGMA user_version = 1")
    conn.commit()
    conn.close()
    with pytest.raises(StoreError, match="version 1 is older than 2 and cannot be migrated"):
        ResultsStore(path)


def test_the_published_version_2_store_reads_without_onsets() -> None:
    path = Path(__file__).resolve().parents[1] / "docs/results/thesis-scale/results.sqlite"
    before = path.read_bytes()[:100]
    with ResultsStore(path, readonly=True) as published:
        assert published.schema_version == 2
        runs = published.runs(published.sweeps()[0]["sweep_id"])
        assert len(runs) > 100_000 and (runs["stall_onset"] == -1).all()
    assert path.read_bytes()[:100] == before
