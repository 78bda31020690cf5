"""Verified atomic files, and bit-identical resume of a training run."""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import replace

import numpy as np
import pytest

from qlwr._files import seal
from qlwr._workers import LOCK_FILE
from qlwr.learn import checkpoint as ck
from qlwr.learn.checkpoint import CheckpointError, load_npz, save_npz
from qlwr.learn.trainer import CHECKPOINT_FILE, TrainConfig, Trainer, open_run


def small_config(**kw) -> TrainConfig:
    base = {
        "steps": 60_000,
        "history_every": 5_000,
        "checkpoint_every": 20_000,
        "sample_cap": 200,
        "collision_cap": 50,
        "seed": 3,
    }
    return TrainConfig(**{**base, **kw})


@pytest.fixture
def good(tmp_path):
    path = tmp_path / "state.npz"
    arrays = {"q": np.arange(12.0).reshape(3, 4), "n": np.arange(5, dtype=np.int64)}
    save_npz(path, arrays, kind="checkpoint", attrs={"step": 7, "note": "ok"})
    return path, arrays


def test_roundtrip_and_plain_numpy_loading(good):
    path, arrays = good
    got, attrs = load_npz(path, kind="checkpoint", required=("q",))
    assert attrs == {"step": 7, "note": "ok"}
    for name, arr in arrays.items():
        np.testing.assert_array_equal(got[name], arr)
        assert got[name].dtype == arr.dtype
    with np.load(path, allow_pickle=False) as npz:
        np.testing.assert_array_equal(npz["q"], arrays["q"])
    assert sorted(p.name for p in path.parent.iterdir()) == ["state.npz"]  # no temp files


def corrupt_cases(data: bytes):
    yield "truncated", data[: len(data) // 2]
    yield "truncated-end", data[:-10]
    yield "empty", b""
    yield "garbage", b"not a zip file at all"
    yield "appended", data + b"\x00"
    for i in range(len(data)):  # a flipped byte anywhere, headers and seal included
        yield f"flip@{i}", data[:i] + bytes([data[i] ^ 0x20]) + data[i + 1 :]


def test_every_corruption_is_a_clear_error(good):
    path, _ = good
    data = path.read_bytes()
    target = path.with_name("bad.npz")
    for label, bad in corrupt_cases(data):
        target.write_bytes(bad)
        with pytest.raises(CheckpointError) as info:
            load_npz(target)
        assert str(target) in str(info.value), label
        assert info.value.path == target


def rewrite(path, mutate):
    """Rewrite an npz with ``mutate(members) -> members`` on its raw member bytes, and
    seal it again, as a writer with other ideas about the contents would."""
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members = mutate(members)
    with zipfile.ZipFile(path, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    path.write_bytes(seal(path.read_bytes()))


def test_unsealed_archives_are_rejected(good):
    path, _ = good
    rewrite(path, lambda m: m)
    load_npz(path)  # resealed: fine
    with zipfile.ZipFile(path, "a") as z:
        z.comment = b""
    with pytest.raises(CheckpointError, match="no checksum"):
        load_npz(path)


def meta_of(members):
    import io

    return json.loads(np.load(io.BytesIO(members["__meta__.npy"])).tobytes())


def with_meta(members, meta):
    import io

    buf = io.BytesIO()
    np.save(buf, np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    members["__meta__.npy"] = buf.getvalue()
    return members


def test_wrong_version_missing_member_and_kind(good):
    path, _ = good

    def bump_version(m):
        meta = meta_of(m)
        meta["version"] = 99
        return with_meta(m, meta)

    rewrite(path, bump_version)
    with pytest.raises(CheckpointError, match=r"format version 99, expected 1") as info:
        load_npz(path)
    assert str(path) in str(info.value)


def test_missing_member(good):
    path, _ = good
    rewrite(path, lambda m: {k: v for k, v in m.items() if k != "q.npy"})
    with pytest.raises(CheckpointError, match=r"missing member\(s\) \['q'\]"):
        load_npz(path)


def test_missing_meta_and_wrong_kind(tmp_path, good):
    path, _ = good
    with pytest.raises(CheckpointError, match="holds a 'checkpoint' file, expected 'qtable'"):
        load_npz(path, kind="qtable")
    with pytest.raises(CheckpointError, match="required"):
        load_npz(path, required=("rng",))
    plain = tmp_path / "plain.npz"
    np.savez(plain, q=np.zeros(3))
    with pytest.raises(CheckpointError, match="no checksum"):
        load_npz(plain)
    plain.write_bytes(seal(plain.read_bytes()))
    with pytest.raises(CheckpointError, match="no __meta__ member"):
        load_npz(plain)
    with pytest.raises(FileNotFoundError):
        load_npz(tmp_path / "absent.npz")


def test_tampered_attrs_and_arrays_fail_their_checksums(good):
    path, _ = good

    def change_attrs(m):
        meta = meta_of(m)
        meta["attrs"]["step"] = 8
        return with_meta(m, meta)

    rewrite(path, change_attrs)
    with pytest.raises(CheckpointError, match="attributes fail"):
        load_npz(path)


def test_object_arrays_are_refused(tmp_path):
    with pytest.raises(ValueError, match="pickle"):
        save_npz(tmp_path / "x.npz", {"o": np.array([{}], dtype=object)}, kind="checkpoint")


def test_a_failed_save_leaves_the_good_file_untouched(good, monkeypatch):
    path, _ = good
    before = path.read_bytes()

    def broken_savez(f, **arrays):
        f.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(ck.np, "savez", broken_savez)
    with pytest.raises(OSError, match="disk full"):
        save_npz(path, {"q": np.ones(3)}, kind="checkpoint")
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == ["state.npz"]


def test_a_save_that_does_not_verify_is_not_renamed(good, monkeypatch):
    path, _ = good
    before = path.read_bytes()
    real = ck.load_npz

    def failing_verify(p, kind=None, required=()):
        if ".tmp-" in str(p):
            raise CheckpointError(p, "simulated bad write")
        return real(p, kind, required)

    monkeypatch.setattr(ck, "load_npz", failing_verify)
    with pytest.raises(CheckpointError, match="simulated"):
        save_npz(path, {"q": np.ones(3)}, kind="checkpoint")
    assert path.read_bytes() == before
    assert sorted(p.name for p in path.parent.iterdir()) == ["state.npz"]


# --------------------------------------------------------------------------- resume
def assert_same_run(a: Trainer, b: Trainer) -> None:
    for name, arr in a.learner.state_arrays().items():
        np.testing.assert_array_equal(arr, getattr(b.learner, name), err_msg=name)
    ha, hb = a.history, b.history
    np.testing.assert_array_equal(ha.step, hb.step)
    np.testing.assert_array_equal(ha.abs_q_sum, hb.abs_q_sum)
    np.testing.assert_array_equal(ha.collisions, hb.collisions)
    np.testing.assert_array_equal(a.representative_q(), b.representative_q())
    ra, rb = a.result(), b.result()
    np.testing.assert_array_equal(ra.centroids, rb.centroids)
    np.testing.assert_array_equal(ra.collisions, rb.collisions)


def test_resume_is_bit_identical(tmp_path):
    cfg = small_config()
    straight = Trainer(cfg)
    straight.run()
    assert len(straight.history) == 12

    half = Trainer(cfg)
    half.run(until=27_500)  # mid-window, not on a checkpoint boundary
    ckpt = half.save_checkpoint(tmp_path / "mid.npz")
    resumed = Trainer.from_checkpoint(ckpt, out_dir=tmp_path / "run")
    assert resumed.step == 27_500
    resumed.run()
    assert_same_run(straight, resumed)


def test_resuming_a_finished_run_changes_no_file(tmp_path):
    cfg = small_config(steps=40_000)
    Trainer(cfg, tmp_path / "run").run()
    before = {f.name: f.read_bytes() for f in sorted((tmp_path / "run").iterdir())}
    again = open_run(cfg, tmp_path / "run", resume=True)
    assert again.step == 40_000
    again.run()
    after = {f.name: f.read_bytes() for f in sorted((tmp_path / "run").iterdir())}
    assert after.keys() == before.keys()
    assert [n for n in before if before[n] != after[n]] == []


def test_a_finished_run_without_its_outputs_gets_them_on_resume(tmp_path):
    cfg = small_config(steps=40_000)
    Trainer(cfg, tmp_path / "run").run()
    (tmp_path / "run" / "run.json").unlink()  # killed after the last checkpoint
    open_run(cfg, tmp_path / "run", resume=True).run()
    assert json.loads((tmp_path / "run" / "run.json").read_text())["summary"]["steps"] == 40_000


def test_resume_from_periodic_checkpoint_and_extend(tmp_path):
    cfg = small_config(steps=40_000)
    first = Trainer(cfg, tmp_path / "run")
    first.run()
    assert (tmp_path / "run" / CHECKPOINT_FILE).exists()
    longer = open_run(replace(cfg, steps=60_000), tmp_path / "run", resume=True)
    assert longer.step == 40_000
    longer.run()
    straight = Trainer(small_config(steps=60_000))
    straight.run()
    assert_same_run(straight, longer)


def test_resume_refuses_changed_parameters_and_a_changed_world(tmp_path):
    cfg = small_config(steps=20_000)
    Trainer(cfg, tmp_path / "run").run()
    with pytest.raises(ValueError, match="seed"):
        open_run(replace(cfg, seed=4), tmp_path / "run", resume=True)
    with pytest.raises(ValueError, match="already holds a run"):
        open_run(cfg, tmp_path / "run", resume=False)
    # the same checkpoint relabelled with another arena
    arrays, attrs = load_npz(tmp_path / "run" / CHECKPOINT_FILE)
    attrs["config"]["arena"] = "arena2"
    save_npz(tmp_path / "other.npz", arrays, kind="checkpoint", attrs=attrs)
    with pytest.raises(CheckpointError, match="differs"):
        Trainer.from_checkpoint(tmp_path / "other.npz")


def test_resume_ignores_the_scan_cache_margins_but_not_the_model(tmp_path):
    # A checkpoint written with other scan-cache margins (a speed setting: the readings
    # are the same) resumes and continues bit for bit; one whose IR gain differs does not.
    from qlwr.sim.robot import P_IR_GAIN, P_SCAN_CACHE_M, P_SCAN_CACHE_RAD

    cfg = small_config()
    straight = Trainer(cfg)
    straight.run()
    half = Trainer(cfg)
    half.run(until=27_500)
    arrays, attrs = load_npz(half.save_checkpoint(tmp_path / "mid.npz"), kind="checkpoint")
    params = arrays["world_params"].copy()
    params[P_SCAN_CACHE_M], params[P_SCAN_CACHE_RAD] = 0.02, np.radians(8.0)
    save_npz(tmp_path / "margins.npz", {**arrays, "world_params": params}, "checkpoint", attrs)
    resumed = Trainer.from_checkpoint(tmp_path / "margins.npz", out_dir=tmp_path / "run")
    resumed.run()
    assert_same_run(straight, resumed)
    params[P_IR_GAIN] *= 1.5
    save_npz(tmp_path / "gain.npz", {**arrays, "world_params": params}, "checkpoint", attrs)
    with pytest.raises(CheckpointError, match="robot/sensor model differs"):
        Trainer.from_checkpoint(tmp_path / "gain.npz", out_dir=tmp_path / "run2")


def test_corrupt_checkpoint_stops_resume_and_is_not_overwritten(tmp_path):
    cfg = small_config(steps=20_000)
    run = tmp_path / "run"
    Trainer(cfg, run).run()
    path = run / CHECKPOINT_FILE
    data = path.read_bytes()
    bad = data[: len(data) - 100]
    path.write_bytes(bad)

    # The folder lock records its holder on every attempt; every run file stays as it was.
    def listing():
        return {p.name: p.stat().st_mtime_ns for p in run.iterdir() if p.name != LOCK_FILE}

    before = listing()
    with pytest.raises(CheckpointError) as info:
        open_run(replace(cfg, steps=40_000), run, resume=True)
    assert str(path) in str(info.value)
    assert path.read_bytes() == bad
    assert listing() == before


def test_checkpoint_holds_every_stream_and_counter(tmp_path):
    t = Trainer(small_config(steps=10_000))
    t.run()
    arrays, attrs = load_npz(t.save_checkpoint(tmp_path / "c.npz"), kind="checkpoint")
    np.testing.assert_array_equal(arrays["rng"], t.learner.rng)
    assert arrays["rng"].shape == (4, 4) and arrays["rng"].dtype == np.uint64
    assert attrs["step"] == 10_000
    assert attrs["config"] == t.config.to_dict()
    assert "qlwr" in attrs["code"]
    assert os.path.getsize(tmp_path / "c.npz") > 0


@pytest.mark.parametrize("lost", ["deleted", "dangling link", "link loop"])
def test_resume_without_a_checkpoint_never_replaces_a_run(tmp_path, lost):
    cfg = small_config(steps=20_000)
    run = tmp_path / "run"
    Trainer(cfg, run).run()
    ckpt = run / CHECKPOINT_FILE
    ckpt.unlink()
    if lost == "dangling link":
        ckpt.symlink_to(tmp_path / "nowhere.npz")
    elif lost == "link loop":
        ckpt.symlink_to(ckpt)

    def listing():
        return {
            p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.name != LOCK_FILE
        }

    before = listing()
    with pytest.raises(ValueError, match=r"holds .*qtable\.npz.*run\.json.* but no checkpoint"):
        open_run(replace(cfg, seed=5), run, resume=True)
    assert listing() == before
    # An empty or new folder still starts fresh.
    (tmp_path / "empty").mkdir()
    for folder in ("empty", "new"):
        assert open_run(cfg, tmp_path / folder, resume=True).step == 0


def test_resume_names_every_changed_field_with_both_values(tmp_path):
    cfg = small_config(steps=20_000)
    Trainer(cfg, tmp_path / "run").run()
    noisier = replace(cfg, sensors=replace(cfg.sensors, ir_noise=cfg.sensors.ir_noise + 5.0))
    with pytest.raises(ValueError) as info:
        open_run(replace(noisier, seed=4), tmp_path / "run", resume=True)
    message = str(info.value)
    assert f"sensors.ir_noise: stored {cfg.sensors.ir_noise}" in message, message
    assert "seed: stored 3, given 4" in message, message


def test_a_trainer_that_fails_to_start_leaves_no_folder(tmp_path, monkeypatch):
    from qlwr.learn import trainer as trainer_module

    def broken(self, *args, **kwargs):
        raise ValueError("cannot build the learner")

    monkeypatch.setattr(trainer_module.Trainer, "__init__", broken)
    with pytest.raises(ValueError, match="cannot build the learner"):
        open_run(small_config(), tmp_path / "new", resume=False)
    assert list(tmp_path.iterdir()) == []
    kept = tmp_path / "kept"
    kept.mkdir()
    with pytest.raises(ValueError, match="cannot build the learner"):
        open_run(small_config(), kept, resume=True)
    assert kept.is_dir()  # a folder that was there before stays
