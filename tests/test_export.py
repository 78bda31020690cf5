"""The Parquet export of a sweep: every record round-trips, it stays small, and a file
that is not an export is refused with its name."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.experiments.export import METADATA_KEY, is_export, read_export, write_export
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import RUN_COLUMNS, Condition

pytest.importorskip("pyarrow")

SWEEP = "reproduce"
CONFIG = {"arenas": ["arena1"], "runs": 300, "max_steps": 100_000, "seeds": [0, 1]}


def _fill(path: Path, n_conditions: int, runs: int, seed: int = 1) -> None:
    """A store shaped like a reproduction's: paired start poses, random outcomes."""
    rng = np.random.default_rng(seed)
    poses = rng.uniform(0.0, 5.0, (runs, 3))
    with ResultsStore(path) as store:
        store.create_sweep(SWEEP, CONFIG, "0.1.0+gtest")
        for k in range(n_conditions):
            cond = Condition("lwr", "arena1", "arena1", k % 2, power=0.5 + k // 2, degree=0)
            cid = store.add_condition(SWEEP, cond)
            rows = []
            for i in range(runs):
                cens = bool(rng.random() < 0.3)
                rows.append(
                    {
                        "run_index": i,
                        "start_seed": 10_000 + i,
                        "x0": poses[i, 0],
                        "y0": poses[i, 1],
                        "theta0": poses[i, 2],
                        "steps": 100_000 if cens else int(rng.integers(1, 100_000)),
                        "censored": int(cens),
                        "collision_x": None if cens else float(rng.uniform(0, 5)),
                        "collision_y": None if cens else float(rng.uniform(0, 5)),
                        "elapsed_s": 0.01,
                        "worker": "host:1",
                        "metres": float(rng.uniform(0, 100)),
                        "tail_extent_m": float(rng.uniform(0, 1)) if cens else None,
                        "stall_onset": int(rng.choice([0, 0, 0, rng.integers(1, 100_000)])),
                    }
                )
            store.write_chunk(SWEEP, f"{cid}/0", rows, condition_id=cid, first_run=0)
        # A recovery condition has metrics and no runs: the export must keep it too.
        rec = Condition("lwr", "arena1", "arena1", 0, 2.0, 0, params={"experiment": "recovery"})
        rid = store.add_condition(SWEEP, rec)
        store.write_chunk(
            SWEEP, f"{rid}/recovery", [], condition_id=rid, first_run=0, metrics={"c": 0.5}
        )


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    for name in RUN_COLUMNS:
        x, y = a[name], b[name]
        if x.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


def test_export_round_trips_every_record(tmp_path: Path) -> None:
    store_path = tmp_path / "results.sqlite"
    _fill(store_path, n_conditions=4, runs=20)
    (tmp_path / "mechanism.json").write_text('{"runs": 3, "x": NaN}')
    path = tmp_path / "runs.parquet"
    assert write_export(store_path, path, SWEEP) == 80
    assert is_export(path) and not is_export(store_path)
    ex = read_export(path)
    with ResultsStore(store_path, readonly=True) as store:
        assert ex.sweep == store.sweep(SWEEP)
        assert ex.conditions == store.conditions(SWEEP)
        assert ex.metrics == store.metrics(SWEEP)
        assert _same(ex.runs, store.runs(SWEEP))
    assert (ex.runs["stall_onset"] > 0).any() and (ex.runs["stall_onset"] == 0).any()
    assert ex.store_file == "results.sqlite"
    assert ex.mechanism["runs"] == 3 and np.isnan(ex.mechanism["x"])
    assert ex.sensitivity is None and ex.notes == [] and ex.figures == {}
    assert ex.arenas["arena1"].startswith("# arena1")
    assert [a.name for a in ex.load_arenas(["arena1"])] == ["arena1"]


def test_export_stays_small(tmp_path: Path) -> None:
    """About 27 bytes a run: some 4 MB for the thesis-scale run's ~150,000 runs."""
    store_path = tmp_path / "results.sqlite"
    _fill(store_path, n_conditions=40, runs=300)
    path = tmp_path / "runs.parquet"
    n = write_export(store_path, path, SWEEP)
    assert n == 12_000
    assert path.stat().st_size / n < 32, path.stat().st_size


def test_files_that_are_not_exports_are_refused_by_name(tmp_path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    text = tmp_path / "notes.parquet"
    text.write_text("not parquet at all")
    with pytest.raises(ValueError, match=rf"{text}: not a readable Parquet file"):
        read_export(text)
    plain = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"a": [1, 2]}), plain)
    with pytest.raises(ValueError, match=rf"{plain}: a Parquet file without qlwr's sweep"):
        read_export(plain)
    other = tmp_path / "other.parquet"
    meta = {METADATA_KEY: '{"format": "qlwr sweep export", "version": 99}'}
    pq.write_table(pa.table({"a": [1]}).replace_schema_metadata(meta), other)
    with pytest.raises(ValueError, match="version 99; this qlwr reads"):
        read_export(other)
    with pytest.raises(FileNotFoundError, match="no such export file"):
        read_export(tmp_path / "missing.parquet")


def test_reading_an_export_without_pyarrow_names_the_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(ImportError, match=r"pip install qlwr\[parquet\]"):
        read_export(tmp_path / "x.parquet")


def test_an_export_is_not_exported_again(tmp_path: Path, capsys) -> None:
    store_path = tmp_path / "results.sqlite"
    _fill(store_path, n_conditions=1, runs=5)
    write_export(store_path, tmp_path / "runs.parquet", SWEEP)
    argv = ["report", str(tmp_path / "runs.parquet"), "--csv", str(tmp_path / "x.csv")]
    assert main(argv) == 2
    assert "is already an export" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--csv", "results.sqlite"], "--csv results.sqlite: is an input of this command"),
        (["--parquet", "results.sqlite"], "--parquet results.sqlite: is an input"),
        (["--csv", "link.csv"], "--csv link.csv: is an input"),
        (["--csv", "run.json"], "--csv run.json: an existing file that is not a CSV export"),
        (["--parquet", "run.json"], "--parquet run.json: an existing file that is not a Parquet"),
        (["--csv", "x.out", "--parquet", "x.out"], "--parquet x.out: is also the --csv file"),
    ],
)
def test_an_export_never_replaces_its_store_or_another_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys, flags, message
) -> None:
    monkeypatch.chdir(tmp_path)
    _fill(tmp_path / "results.sqlite", n_conditions=1, runs=5)
    (tmp_path / "run.json").write_text('{"config": {}}')
    (tmp_path / "link.csv").symlink_to(tmp_path / "results.sqlite")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    assert main(["report", "results.sqlite", "--out", "out", *flags]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
    assert not (tmp_path / "out").exists()


def test_a_damaged_export_is_refused_in_one_line_naming_it(tmp_path: Path, capsys) -> None:
    store_path = tmp_path / "results.sqlite"
    _fill(store_path, n_conditions=4, runs=5)
    path = tmp_path / "runs.parquet"
    write_export(store_path, path, SWEEP)
    good = path.read_bytes()
    want = read_export(path)
    refused = 0
    for at in [*range(4, len(good) - 8, max(1, len(good) // 60)), 200]:
        bad = bytearray(good)
        bad[at] ^= 0x10
        path.write_bytes(bytes(bad))
        try:
            got = read_export(path)
        except ValueError as exc:
            assert str(exc).startswith(f"{path}: ") and "\n" not in str(exc), (at, exc)
            refused += 1
            continue
        # A byte the reader never uses (statistics, padding) may change: nothing else.
        assert _same(got.runs, want.runs), at
        assert (got.sweep, got.conditions, got.metrics) == (
            want.sweep,
            want.conditions,
            want.metrics,
        )
    assert refused >= 20  # the footer holds the metadata twice: one copy is never read
    path.write_bytes(good)
    bad = bytearray(good)
    bad[200] ^= 0x10
    path.write_bytes(bytes(bad))
    assert main(["report", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()


def test_a_report_of_a_store_without_runs_says_so_and_writes_nothing(
    tmp_path: Path, capsys
) -> None:
    store_path = tmp_path / "results.sqlite"
    with ResultsStore(store_path) as store:
        store.create_sweep(SWEEP, CONFIG, "0.1.0")
        store.add_condition(SWEEP, Condition("lwr", "arena1", "arena1", 0, power=1.0, degree=0))
    out = tmp_path / "out"
    argv = ["report", str(store_path), "--out", str(out), "--csv", str(tmp_path / "x.csv")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"{store_path}: sweep 'reproduce' holds no runs yet" in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "x.csv").exists()
    assert main(["report", str(store_path), "--sweep", "nope"]) == 2
    assert "--sweep 'nope': not a sweep of" in capsys.readouterr().err


def test_the_checksum_does_not_depend_on_the_batches(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import qlwr.sweeps.store_export as store_export

    store_path = tmp_path / "results.sqlite"
    _fill(store_path, n_conditions=2, runs=4)
    monkeypatch.setattr(store_export, "_EXPORT_BATCH_ROWS", 3)  # 8 runs: three batches
    path = tmp_path / "runs.parquet"
    assert write_export(store_path, path, SWEEP) == 8
    with ResultsStore(store_path, readonly=True) as store:
        assert _same(read_export(path).runs, store.runs(SWEEP))


def test_a_version_2_export_is_checked_batch_by_batch() -> None:
    import pyarrow as pa

    from qlwr.sweeps.store_schema import _EXPORT_BATCH_ROWS, export_digest, legacy_batches

    table = pa.table({"steps": list(range(2 * _EXPORT_BATCH_ROWS + 5))})
    written = [table.slice(0, _EXPORT_BATCH_ROWS), table.slice(_EXPORT_BATCH_ROWS)]
    written = [written[0], *legacy_batches(written[1])]  # as the writer's fetchmany cut it
    assert [t.num_rows for t in written] == [_EXPORT_BATCH_ROWS, _EXPORT_BATCH_ROWS, 5]
    v2 = export_digest({}, written, schema_per_table=True)
    assert export_digest({}, legacy_batches(table), schema_per_table=True) == v2
    assert export_digest({}, [table], schema_per_table=True) != v2  # one schema line
    assert export_digest({}, [table]) == export_digest({}, written)  # version 3: any batches


COMMITTED_EXPORT = Path(__file__).parents[1] / "docs/results/thesis-scale/results.parquet"


def test_the_committed_thesis_scale_export_reads_back() -> None:
    if not COMMITTED_EXPORT.exists():
        pytest.skip("not in this checkout")
    ex = read_export(COMMITTED_EXPORT)
    assert len(ex.runs) == 198_600 and ex.sweep["sweep_id"] == "reproduce"
    assert (ex.runs["stall_onset"] == -1).all()  # version 2: onsets not recorded


def test_a_design_export_is_refused_in_one_line_before_any_figure(tmp_path: Path, capsys) -> None:
    if not COMMITTED_EXPORT.exists():
        pytest.skip("not in this checkout")
    out = tmp_path / "report"
    assert main(["report", str(COMMITTED_EXPORT), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the export of a design" in err[0]
    assert "results.sqlite" in err[0]
    assert not out.exists()
