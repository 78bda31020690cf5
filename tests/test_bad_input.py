"""docs/bad-input.md stays true: every row fails as it says, and leaves nothing behind."""

from __future__ import annotations

import hashlib
import re
import shlex
from pathlib import Path

import pytest

from qlwr.cli import main
from qlwr.experiments.protocol import ProtocolConfig
from qlwr.experiments.reproduce import STORE_FILE, SWEEP_ID
from qlwr.sweeps.store import ResultsStore

DOC = Path(__file__).resolve().parents[1] / "docs" / "bad-input.md"
ROW = re.compile(r"^\| `(qlwr [^`]+)` \| `([^`]+)` \|$")
FIXTURES = {
    "empty.toml": "",
    "negative.toml": "[protocol]\nruns = -5\n",
    "fraction.toml": "[protocol]\nruns = 4.7\n",
    "no-seeds.toml": "[protocol]\nseeds = []\n",
    "bad-arena.toml": '[protocol]\narenas = ["nope"]\n',
    "bad-preset.toml": '[protocol]\npreset = "nope"\n',
    "wall.toml": "[wall]\nvertices = [[0, 0], [1, 0]]\n",
    "zero.sqlite": "",
    "damaged.sqlite": "not a database, just some text\n" * 4,
    "unknown-key.toml": "[protocol]\nrunz = 3\n",
    "zero-budget.toml": "[protocol]\ntrain_steps = 0\n",
    "zero-cap.toml": "[protocol]\nmax_steps = 0\n",
    "four-runs.toml": "[protocol]\nruns = 4\n",
    "text.png": "not an image\n",
    "twin-arenas.toml": '[protocol]\narenas = ["a/box.toml", "b/box.toml"]\n',
    "a/box.toml": "[wall]\nvertices = [[0, 0], [3, 0], [3, 3], [0, 3]]\n",
    "b/box.toml": "[wall]\nvertices = [[0, 0], [3, 0], [3, 3], [0, 3]]\n",
    "same-arena.toml": '[protocol]\narenas = ["arena1", "arena1"]\n',
    "same-power.toml": "[protocol]\npowers = [1.0, 1.0]\n",
    "huge-seed.toml": "[protocol]\nseeds = [9223372036854775808]\n",
    "many-neighbours.toml": "[protocol]\nn_neighbors = 100000\n",
    "many-rays.toml": "[[sensors.ir]]\nname = 'front'\nmount_deg = 0.0\ndirection_deg = 0.0\n"
    "fov_deg = 30.0\nn_rays = 100000000\n",
    "wide.toml": "[wall]\nvertices = [[0, 0], [10000, 0], [10000, 10000], [0, 10000]]\n",
    "latin1.toml": "[protocol]\n# caf\xe9\nruns = 3\n".encode("latin-1"),
}


def other_protocol(folder: Path) -> None:
    """A reproduction folder whose store holds the default protocol with 5 runs."""
    folder.mkdir()
    with ResultsStore(folder / STORE_FILE) as store:
        store.create_sweep(SWEEP_ID, ProtocolConfig(runs=5).to_dict(), "0.1.0")


def finished_run(folder: Path) -> None:
    """A run folder whose checkpoint is gone: its outputs, no checkpoint.npz."""
    folder.mkdir()
    for name in ("run.json", "qtable.npz", "history.csv"):
        (folder / name).write_text(f"{name} of a finished run\n")


def damaged_export(path: Path) -> None:
    """An export of a one-run sweep with one bit flipped in its rows."""
    import tempfile

    from qlwr.experiments.export import write_export
    from qlwr.sweeps.store_schema import Condition

    with tempfile.TemporaryDirectory() as tmp:
        store_path = Path(tmp) / STORE_FILE
        with ResultsStore(store_path) as store:
            store.create_sweep("demo", {"runs": 1}, "0.1.0")
            cid = store.add_condition("demo", Condition("random", "arena1"))
            row = dict(run_index=0, start_seed=0, x0=1.0, y0=1.0, theta0=0.0, steps=10)
            row.update(censored=0, collision_x=1.0, collision_y=2.0)
            store.write_chunk("demo", f"{cid}/0", [row], condition_id=cid, first_run=0)
        write_export(store_path, path, "demo")
    data = bytearray(path.read_bytes())
    data[200] ^= 0x10
    path.write_bytes(bytes(data))


def list_record(folder: Path) -> None:
    """A run folder whose run.json is a JSON list."""
    finished_run(folder)
    (folder / "run.json").write_text("[]\n")


def no_metrics(folder: Path) -> None:
    """A reproduction folder whose store lost its metrics table."""
    import sqlite3

    other_protocol(folder)
    conn = sqlite3.connect(folder / STORE_FILE)
    conn.execute("DROP TABLE metrics")
    conn.commit()
    conn.close()


def odd_sweep(folder: Path) -> None:
    """A reproduction folder whose sweep's configuration is a JSON list."""
    import sqlite3

    other_protocol(folder)
    conn = sqlite3.connect(folder / STORE_FILE)
    conn.execute("UPDATE sweeps SET config_json = '[]'")
    conn.commit()
    conn.close()


def low_max(path: Path) -> None:
    """The thesis-literal preset with ir_max 150: trials with doubled thresholds fail."""
    from importlib import resources

    text = (resources.files("qlwr.presets") / "thesis-literal.toml").read_text()
    path.write_text(text.replace("ir_max = 255.0", "ir_max = 150.0"))


FOLDERS = {
    "other-protocol": other_protocol,
    "finished-run": finished_run,
    "damaged.parquet": damaged_export,
    "list-record": list_record,
    "no-metrics": no_metrics,
    "odd-sweep": odd_sweep,
    "low-max.toml": low_max,
}


def _sqlite_side_file(p: Path) -> bool:
    """SQLite's shared-memory index of a store opened for reading, or its empty journal:
    written by SQLite itself for a reader, they hold none of the store's data."""
    for suffix in ("-shm", "-wal"):
        store = p.with_name(p.name.removesuffix(suffix))
        if p.name.endswith(suffix) and store.suffix == ".sqlite" and store.is_file():
            return suffix == "-shm" or p.stat().st_size == 0
    return False


def snapshot(root: Path) -> dict[str, str]:
    """Every folder and file under ``root``, files by the SHA-256 of their bytes."""
    out = {}
    for p in root.rglob("*"):
        if p.is_dir():
            out[str(p.relative_to(root))] = "folder"
        elif not _sqlite_side_file(p):
            out[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def rows() -> list[tuple[str, str]]:
    found = [m.groups() for line in DOC.read_text().splitlines() if (m := ROW.match(line))]
    assert len(found) >= 15, "the table of docs/bad-input.md was not found"
    return found


@pytest.mark.parametrize(("command", "message"), rows())
def test_documented_bad_input(command, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name, text in FIXTURES.items():
        (tmp_path / name).parent.mkdir(exist_ok=True)
        if isinstance(text, bytes):
            (tmp_path / name).write_bytes(text)
        else:
            (tmp_path / name).write_text(text)
    for name, build in FOLDERS.items():
        build(tmp_path / name)
    before = snapshot(tmp_path)
    argv = shlex.split(command)[1:]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert snapshot(tmp_path) == before  # nothing written, nothing changed


def test_readers_never_write(tmp_path, monkeypatch):
    """load_run, load_controller, qlwr view --controller and qlwr report only read."""
    from qlwr.control import load_controller
    from qlwr.learn.trainer import load_run

    run = tmp_path / "run"
    assert main(["train", "--steps", "100k", "--out", str(run), "--quiet"]) == 0

    def snapshot():
        return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in run.iterdir()}

    before = snapshot()
    load_run(run)
    for spec in (f"table:{run}", f"lwr:{run}", f"lwr:{run}?power=1"):
        load_controller(spec)
    monkeypatch.chdir(tmp_path)
    argv = ["view", "--headless", "--steps", "50", "--controller", f"lwr:{run}", "--run", str(run)]
    assert main(argv) == 0
    assert snapshot() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no stray output either
