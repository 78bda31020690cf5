"""Atomic writes and the checksummed .npz layout shared by run files and controllers."""

from __future__ import annotations

import io
import json
import os
import stat
import sys
import zipfile

import numpy as np
import pytest

from qlwr._files import (
    FileFormatError,
    NpzFormat,
    atomic_output,
    atomic_write_text,
    read_npz,
    write_npz,
)
from qlwr.control.controllers import TableController
from qlwr.control.io import HEADER_KEY, load_controller_file, save_controller
from qlwr.learn.quantize import Quantizer

DEMO = NpzFormat(name="demo", version=3, key="__meta__", what="a demo file")


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "out.txt"
    atomic_write_text(path, "old\n")
    with pytest.raises(RuntimeError, match="half-way"), atomic_output(path, "w") as f:
        f.write("new")
        raise RuntimeError("half-way")

    def refuse(tmp):
        assert tmp.parent == path.parent and ".tmp-" in tmp.name
        raise ValueError("does not verify")

    with pytest.raises(ValueError, match="verify"), atomic_output(path, verify=refuse) as f:
        f.write(b"new")
    assert path.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]
    with pytest.raises(FileNotFoundError, match="does not exist"):
        atomic_write_text(tmp_path / "no" / "such.txt", "x")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX permissions")
def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644


def test_write_and_read_back(tmp_path):
    path = tmp_path / "d.npz"
    arrays = {"a": np.arange(6.0).reshape(2, 3), "b": np.array([1, 2], dtype=np.int32)}
    write_npz(path, arrays, {"kind": "demo", "note": [1, 2]}, DEMO)
    got, header = read_npz(path, DEMO)
    assert header["format"] == "demo" and header["version"] == 3 and header["note"] == [1, 2]
    for name, arr in arrays.items():
        np.testing.assert_array_equal(got[name], arr)
    with zipfile.ZipFile(path) as z:
        assert len(z.comment) == 64  # the whole-file SHA-256
    with pytest.raises(ValueError, match="reserved"):
        write_npz(path, {"__meta__": np.zeros(1)}, {}, DEMO)
    with pytest.raises(ValueError, match="filled in"):
        write_npz(path, {}, {"version": 9}, DEMO)
    other = NpzFormat(name="other", version=3, key="__meta__", what="another file")
    with pytest.raises(FileFormatError, match=r"format 'demo', expected 'other'") as info:
        read_npz(path, other)
    assert info.value.path == path


def _legacy_controller_file(controller, path):
    """A controller file as qlwr wrote it before the whole-file checksum: the header
    first, no zip comment."""
    save_controller(controller, path)
    with np.load(path, allow_pickle=False) as npz:
        members = {name: npz[name] for name in npz.files}
    header = json.loads(members.pop(HEADER_KEY).tobytes().decode("utf-8"))
    text = json.dumps(header, sort_keys=True, allow_nan=False)
    buf = io.BytesIO()
    np.savez(buf, **{HEADER_KEY: np.frombuffer(text.encode(), dtype=np.uint8)}, **members)
    path.write_bytes(buf.getvalue())


def test_controller_files_without_the_seal_still_load(tmp_path):
    rng = np.random.default_rng(0)
    quantizer = Quantizer()
    table = TableController(rng.normal(size=(quantizer.n_states, 4)), quantizer)
    sealed, legacy = tmp_path / "sealed.npz", tmp_path / "legacy.npz"
    save_controller(table, sealed)
    _legacy_controller_file(table, legacy)
    with zipfile.ZipFile(legacy) as z:
        assert z.comment == b""
    obs = np.column_stack([rng.uniform(0, 255, (50, 4)), rng.integers(0, 2, (50, 4))])
    for path in (sealed, legacy):
        back = load_controller_file(path)
        assert [back(o) for o in obs] == [table(o) for o in obs]
    data = bytearray(sealed.read_bytes())
    data[len(data) // 2] ^= 0x01
    sealed.write_bytes(bytes(data))
    with pytest.raises(FileFormatError, match="SHA-256"):
        load_controller_file(sealed)


def test_an_output_is_never_an_input_or_a_file_of_another_kind(tmp_path):
    from qlwr._files import check_output

    store = tmp_path / "results.sqlite"
    store.write_bytes(b"SQLite format 3\x00 and more")
    link = tmp_path / "link.csv"
    link.symlink_to(store)
    hard = tmp_path / "hard.csv"
    os.link(store, hard)

    def is_csv(p):
        return p.read_bytes().startswith(b"a,b")

    for target in (store, link, hard):
        with pytest.raises(ValueError, match="is an input of this command"):
            check_output(target, option="--csv", kind="a CSV", is_kind=is_csv, inputs=[store])
    record = tmp_path / "run.json"
    record.write_text("{}")
    with pytest.raises(ValueError, match="an existing file that is not a CSV; refusing"):
        check_output(record, option="--csv", kind="a CSV", is_kind=is_csv, inputs=[store])
    with pytest.raises(ValueError, match="is a folder"):
        check_output(tmp_path, option="--csv", kind="a CSV", is_kind=is_csv)
    earlier = tmp_path / "earlier.csv"
    earlier.write_text("a,b\n1,2\n")
    for ok in (earlier, tmp_path / "new.csv"):
        assert check_output(ok, option="--csv", kind="a CSV", is_kind=is_csv, inputs=[store]) == ok
    assert store.read_bytes() == b"SQLite format 3\x00 and more" and record.read_text() == "{}"
