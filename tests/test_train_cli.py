"""``qlwr train`` on tiny budgets: outputs, numbers, resume after SIGKILL, many seeds."""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.cli.train_cmd import parse_count
from qlwr.learn.checkpoint import load_npz
from qlwr.learn.trainer import TrainConfig, Trainer, load_run

SMALL = ["--history-every", "10k", "--checkpoint-every", "50k", "--quiet"]


def assert_same_result(got, want) -> None:
    np.testing.assert_array_equal(got.q, want.q)
    np.testing.assert_array_equal(got.q_last, want.q_last)
    np.testing.assert_array_equal(got.centroids, want.centroids)
    np.testing.assert_array_equal(got.visits, want.visits)
    np.testing.assert_array_equal(got.history.step, want.history.step)
    np.testing.assert_array_equal(got.history.abs_q_sum, want.history.abs_q_sum)
    np.testing.assert_array_equal(got.history.collisions, want.history.collisions)
    np.testing.assert_array_equal(got.coverage, want.coverage)
    np.testing.assert_array_equal(got.collisions, want.collisions)
    assert got.collisions_total == want.collisions_total


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("650_000_000", 650_000_000),
        ("650,000,000", 650_000_000),
        ("650M", 650_000_000),
        ("6.5e8", 650_000_000),
        ("10k", 10_000),
        ("1.5M", 1_500_000),
        ("42", 42),
    ],
)
def test_parse_count(text, value):
    assert parse_count(text) == value


@pytest.mark.parametrize("text", ["", "ten", "1.5", "-3", "1e-3"])
def test_parse_count_rejects(text):
    with pytest.raises(argparse.ArgumentTypeError):
        parse_count(text)


def test_train_writes_every_output(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--steps", "200_000", "--seed", "2", "--out", str(out), *SMALL]) == 0
    printed = capsys.readouterr().out
    assert "200,000 steps" in printed and "Kearns-Singh" in printed
    for name in (
        "qtable.npz",
        "history.csv",
        "run.json",
        "coverage.npz",
        "collisions.npz",
        "checkpoint.npz",
        "convergence.png",
    ):
        assert (out / name).stat().st_size > 0, name
    with np.load(out / "qtable.npz", allow_pickle=False) as z:
        assert z["q"].shape == (512, 4) and z["q"].dtype == np.float64
        assert z["centroids"].shape == (512, 4)
        assert z["visits"].shape == (512,) and z["visits"].dtype == np.int64
        assert z["visits"].sum() == 200_000
        np.testing.assert_array_equal(z["thresholds"][0], [8, 30, 100])
    lines = (out / "history.csv").read_text().splitlines()
    assert lines[0] == "step,abs_q_sum,collisions"
    assert len(lines) == 21 and lines[1].startswith("10000,")

    run = load_run(out)
    assert run.config.seed == 2 and run.config.steps == 200_000
    assert run.history.collisions.sum() == run.collisions_total > 0
    assert run.coverage.sum() == 200_000
    assert run.collisions.shape == (run.collisions_total, 3)
    # the representative table is the mean of the last 10 saved tables
    assert not np.array_equal(run.q, run.q_last)
    x, qv, states = run.sample_points()
    assert x.shape == (states.size, 5) and qv.shape == (states.size, 4)
    assert (x[:, 4] == (states >= 256)).all()

    info = json.loads((out / "run.json").read_text())
    assert info["status"] == "complete"
    assert info["config"]["qlearning"]["alpha"] == 0.4
    assert info["config"]["quantizer"]["thresholds"] == [8.0, 30.0, 100.0]
    assert info["code"]["qlwr"]
    assert info["timings"]["steps_per_s"] > 0
    assert info["summary"]["kearns_singh_log10"] == pytest.approx(3.082e7, rel=1e-3)

    # the same run in memory gives the same numbers
    cfg = TrainConfig.from_preset(
        "default", steps=200_000, seed=2, history_every=10_000, checkpoint_every=50_000
    )
    assert_same_result(run, Trainer(cfg).run())


def test_train_refuses_to_overwrite_and_resume_extends(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--steps", "60k", "--out", str(out), *SMALL]) == 0
    assert main(["train", "--steps", "60k", "--out", str(out), *SMALL]) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert (
        main(["train", "--steps", "60k", "--seed", "1", "--out", str(out), "--resume", *SMALL]) == 2
    )
    assert "seed" in capsys.readouterr().err
    assert main(["train", "--steps", "120k", "--out", str(out), "--resume", *SMALL]) == 0
    assert "resuming" in capsys.readouterr().out
    cfg = TrainConfig.from_preset(
        "default", steps=120_000, seed=0, history_every=10_000, checkpoint_every=50_000
    )
    assert_same_result(load_run(out), Trainer(cfg).run())


def test_corrupt_checkpoint_is_reported_by_the_cli(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--steps", "20k", "--out", str(out), *SMALL]) == 0
    ckpt = out / "checkpoint.npz"
    ckpt.write_bytes(ckpt.read_bytes()[:-1000])
    before = ckpt.read_bytes()
    assert main(["train", "--steps", "40k", "--out", str(out), "--resume", *SMALL]) == 2
    err = capsys.readouterr().err
    assert str(ckpt) in err and "truncated" in err
    assert ckpt.read_bytes() == before


def test_killed_run_resumes_bit_identical(tmp_path):
    out = tmp_path / "run"
    steps = 1_500_000
    args = [
        "train",
        "--steps",
        str(steps),
        "--seed",
        "5",
        "--out",
        str(out),
        "--history-every",
        "10k",
        "--checkpoint-every",
        "100k",
        "--quiet",
    ]
    code = "import sys; from qlwr.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    ckpt = out / "checkpoint.npz"
    deadline = time.monotonic() + 120
    try:
        while not ckpt.exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no checkpoint within 120 s"
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    _, attrs = load_npz(ckpt, kind="checkpoint")
    assert 0 < attrs["step"] < steps
    assert not (out / "qtable.npz").exists()

    assert main([*args, "--resume"]) == 0
    cfg = TrainConfig.from_preset(
        "default", steps=steps, seed=5, history_every=10_000, checkpoint_every=100_000
    )
    straight = Trainer(cfg)
    want = straight.run()
    assert_same_result(load_run(out), want)
    arrays, _ = load_npz(ckpt, kind="checkpoint")
    np.testing.assert_array_equal(arrays["rng"], straight.learner.rng)
    segments = json.loads((out / "run.json").read_text())["timings"]["segments"]
    assert segments[0]["from_step"] == 0 and segments[-1]["to_step"] == steps


def test_parallel_seeds_match_single_runs(tmp_path, capsys):
    out = tmp_path / "many"
    argv = [
        "train",
        "--steps",
        "40k",
        "--seeds",
        "2",
        "--seed",
        "3",
        "--out",
        str(out),
        "--sample-cap",
        "500",
        "--lloyd-iters",
        "2",
        *SMALL,
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "2 seeds" in printed
    dirs = sorted(p.name for p in out.iterdir())
    assert dirs == ["arena1__qlearning__seed3", "arena1__qlearning__seed4"]
    for seed in (3, 4):
        run_dir = out / f"arena1__qlearning__seed{seed}"
        cfg = TrainConfig.from_preset(
            "default",
            steps=40_000,
            seed=seed,
            history_every=10_000,
            checkpoint_every=50_000,
            sample_cap=500,
        )
        got = load_run(run_dir)
        assert_same_result(got, Trainer(cfg).run())
        assert got.samples[0].shape == (500, 4)
        lloyd, _ = load_npz(run_dir / "lloyd.npz", kind="lloyd")
        assert lloyd["distortion"].shape == (3,)
        assert lloyd["distortion"][2] <= lloyd["distortion"][0]


def test_lloyd_needs_a_sample(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--steps", "20k", "--out", str(out), "--lloyd-iters", "1", *SMALL]) == 2
    assert "--sample-cap" in capsys.readouterr().err


def test_resume_compares_an_edited_preset_by_value(tmp_path, capsys):
    from importlib import resources

    preset = tmp_path / "mine.toml"
    text = (resources.files("qlwr.presets") / "default.toml").read_text()
    preset.write_text(text)
    out = tmp_path / "run"
    argv = ["train", "--steps", "20k", "--out", str(out), "--preset", str(preset), *SMALL]
    assert main(argv) == 0
    preset.write_text(text.replace("ir_noise = 4.0", "ir_noise = 9.0"))
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".qlwr.lock"}
    capsys.readouterr()
    assert main([*argv, "--resume", "--steps", "40k"]) == 2
    err = capsys.readouterr().err
    assert "sensors.ir_noise: stored 4.0, given 9.0" in err and len(err.splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".qlwr.lock"} == before


def test_parallel_eta_counts_the_queued_seeds():
    # Two seeds of 100 running at 10 updates/s each, two more queued: each worker is
    # free after 8 s and trains a queued seed for 10 s, so 18 s, not the running
    # seeds' 8 s.
    from qlwr.cli.train_cmd import parallel_progress
    from qlwr.learn.parallel import SeedsAccount
    from qlwr.learn.trainer import TrainProgress

    def p(step, target=100):
        return TrainProgress(step, target, 10.0, 1.0, (target - step) / 10.0, 3, 0.0, 0)

    four = SeedsAccount(dict.fromkeys(range(4), 100))
    line = parallel_progress(four({0: p(20), 1: p(20)}))
    assert "ETA 0m18s" in line and "s0:20% s1:20%" in line and " 10.0%" in line
    # A finished seed adds its updates but neither rate nor a progress entry. Seed 3
    # waits for one of the two workers (5 s), then runs alone at 10/s: 15 s, though
    # the 200 updates left at today's 20/s would take 10.
    line = parallel_progress(four({0: p(100), 1: p(50), 2: p(50)}))
    assert "ETA 0m15s" in line and "s0:" not in line and "s1:50% s2:50%" in line
    assert "ETA ?" in parallel_progress(four({0: p(100)}))
    # The last seed started late: 99 updates at its own 10/s, though both run at 20/s.
    three = SeedsAccount(dict.fromkeys(range(3), 100))
    assert three({0: p(100), 1: p(88), 2: p(1)}).eta_s == pytest.approx(9.9)
    # Resumed seeds count from their checkpoints: seeds 0 and 1 resume at 60 of 100,
    # seed 2 (queued) at 60 too, so this call trains 120 updates and has made 20; seed 2
    # starts when a worker is free (3 s) and needs 4 s more.
    resumed = SeedsAccount(dict.fromkeys(range(3), 100), dict.fromkeys(range(3), 60))
    s = resumed({0: p(70), 1: p(70)})
    assert (s.done, s.total) == (20, 120) and s.eta_s == pytest.approx(7.0)
    assert " 16.7%" in parallel_progress(s)
    # With a third worker seed 2 runs beside them (not yet reported): 4 s.
    three_workers = SeedsAccount(dict.fromkeys(range(3), 100), dict.fromkeys(range(3), 60), 3)
    assert three_workers({0: p(70), 1: p(70)}).eta_s == pytest.approx(4.0)


def test_a_resume_counts_each_seed_from_its_checkpoint(tmp_path):
    # Seed 0 is finished and seed 1 checkpointed half-way before the resume, so the
    # resume trains seed 1's last 10,000 updates and seed 2's 20,000: 30,000 in all.
    from qlwr.learn.parallel import SeedsAccount, train_seeds

    cfg = TrainConfig.from_preset(
        "default", steps=20_000, history_every=10_000, checkpoint_every=10_000
    )
    train_seeds(cfg, [0], tmp_path, workers=1)
    train_seeds(dataclasses.replace(cfg, steps=10_000), [1], tmp_path, workers=1)
    configs = [dataclasses.replace(cfg, seed=s) for s in (0, 1, 2)]
    account = SeedsAccount.of_runs(configs, tmp_path, resume=True)
    assert account.start == {0: 20_000, 1: 10_000, 2: 0} and account.total == 30_000
    assert SeedsAccount.of_runs(configs, tmp_path, resume=False).total == 60_000
    seen: list = []
    train_seeds(cfg, [0, 1, 2], tmp_path, resume=True, workers=1, progress=seen.append)
    last = account(seen[-1])
    assert (last.done, last.total, last.fraction, last.running) == (30_000, 30_000, 1.0, {})


@pytest.mark.parametrize(("cores", "eta"), [(1, "25 s"), (2, "20 s")])
def test_the_reproduction_counts_a_resumed_table_from_its_checkpoint(
    tmp_path, monkeypatch, cores, eta
):
    # The training stage of `qlwr reproduce` resumes seed 0 at 10,000 of 20,000 updates
    # and trains seed 1 afresh: 30,000 updates, so 5,000 more of seed 0 are a sixth.
    # On one core seed 1 waits for seed 0 (5 s at 1,000/s) and then takes 20 s; on two
    # it trains beside seed 0 (not yet reported), so 20 s.
    from qlwr.experiments import reproduce
    from qlwr.experiments.protocol import ProtocolConfig
    from qlwr.learn import parallel
    from qlwr.learn.trainer import TrainProgress

    cfg = ProtocolConfig(arenas=("arena1",), seeds=(0, 1), train_steps=20_000)
    base = TrainConfig.from_preset(
        "default", arena="arena1", steps=10_000, history_every=10_000, checkpoint_every=10_000
    )
    parallel.train_seeds(base, [0], tmp_path, workers=1)

    def fake(config, seeds, out_dir, resume=False, workers=None, progress=None):
        assert list(seeds) == [0, 1] and resume
        progress({0: TrainProgress(15_000, 20_000, 1000.0, 1.0, 5.0, 0, 0.0, 0)})
        return []

    monkeypatch.setattr(parallel, "train_seeds", fake)
    monkeypatch.setattr(parallel.os, "cpu_count", lambda: cores)
    lines: list[str] = []
    reproduce.train_stage(cfg, tmp_path, log=lines.append)
    assert any(f"arena1: 16.7%  1,000 updates/s  ETA {eta}" in x for x in lines), lines
    # The checkpoint makes the stage one that continues an earlier run; without it, not.
    assert any("(continued from an earlier run)" in x for x in lines), lines
    lines.clear()
    reproduce.train_stage(cfg, tmp_path / "fresh", log=lines.append)
    assert not any("continued" in x for x in lines) and any(
        "stage train_arena1" in x for x in lines
    )


def test_a_failed_seed_is_reported_while_the_others_train(tmp_path, caplog):
    # Seed 1's folder is held by another writer, so it fails at once; the failure is
    # logged before seed 0 has finished (its run folder's run.json is written last),
    # and raised with its reason at the end. Timing seed 0's end by its file, not by
    # a progress message, holds however fast seed 0 trains.
    from qlwr._workers import FolderLock
    from qlwr.learn.parallel import run_dir_for, train_seeds

    cfg = TrainConfig.from_preset(
        "default", steps=60_000, history_every=10_000, checkpoint_every=10_000
    )
    lock = FolderLock(run_dir_for(dataclasses.replace(cfg, seed=1), tmp_path), "a test")
    try:
        with pytest.raises(RuntimeError, match="seed 1: FolderLockedError"):
            train_seeds(cfg, [1, 0], tmp_path, workers=1)
    finally:
        lock.release()
    failed = [r.created for r in caplog.records if "seed 1 failed" in r.getMessage()]
    assert len(failed) == 1
    seed0_done = (run_dir_for(dataclasses.replace(cfg, seed=0), tmp_path) / "run.json").stat()
    assert failed[0] < seed0_done.st_mtime
