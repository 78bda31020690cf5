"""Killing a command kills its workers, and a run folder has one writer at a time."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qlwr._workers import FolderLock, FolderLockedError

QLWR = [sys.executable, "-c", "import sys; from qlwr.cli import main; sys.exit(main())"]


def children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            kids = (task / "children").read_text().split() if (task / "children").exists() else []
            for k in map(int, kids):
                out.append(k)
                todo.append(k)
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state != "Z"


def snapshot(folder: Path) -> dict[str, float]:
    return {str(p): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def kill_parent_once_workers_run(cmd: list[str], folder: Path, n_workers: int) -> list[int]:
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + 120
    kids: list[int] = []
    while time.monotonic() < deadline:
        kids = [k for k in children(proc.pid) if alive(k)]
        if len(kids) >= n_workers and any(folder.rglob(".qlwr.lock")):
            break
        time.sleep(0.2)
    assert len(kids) >= n_workers, "the workers did not start"
    time.sleep(2.0)  # let them get into their work
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return kids


@pytest.mark.parametrize("kind", ["train", "evaluate"])
def test_sigkill_of_the_parent_stops_every_worker(kind, tmp_path):
    out = tmp_path / "out"
    if kind == "train":
        cmd = [*QLWR, "train", "--seeds", "2", "--steps", "30M", "--out", str(out), "--quiet"]
    else:
        exp = tmp_path / "exp.toml"
        exp.write_text(
            '[protocol]\narenas = ["arena1"]\nseeds = [0, 1]\n'
            "train_steps = 30000000\ntrain_in_each_arena = false\n"
        )
        cmd = [*QLWR, "evaluate", str(exp), "--out", str(out)]
    kids = kill_parent_once_workers_run(cmd, out, n_workers=2)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(k) for k in kids):
        time.sleep(0.2)
    assert not any(alive(k) for k in kids), "a worker outlived its parent by 10 s"
    before = snapshot(out)
    time.sleep(3.0)
    assert snapshot(out) == before  # nothing written after the workers died


def test_ctrl_c_stops_the_training_and_starts_no_queued_seed(tmp_path):
    # Ctrl-C reaches the whole process group: the command must stop within seconds,
    # with no worker left and no seed started after it (the queue is not drained).
    out = tmp_path / "out"
    cmd = [*QLWR, "train", "--seeds", "3", "--workers", "1", "--steps", "50M"]
    cmd += ["--out", str(out), "--quiet"]
    # A child inherits an ignored SIGINT (pytest-xdist's workers ignore it), and Python
    # then keeps ignoring it: give the command a terminal's default, as a user has.
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any(out.rglob(".qlwr.lock")):
        time.sleep(0.2)
    kids = [k for k in children(proc.pid) if alive(k)]
    assert kids, "the worker did not start"
    time.sleep(2.0)
    os.killpg(proc.pid, signal.SIGINT)
    # Promptly means well before a queued seed could train (50 M updates take minutes);
    # the bound is generous because a loaded machine (a test suite on every core) can
    # stall the parent for a while.
    try:
        _, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        pytest.fail(f"qlwr train still ran 90 s after Ctrl-C; stderr: {err[-500:]!r}")
    assert proc.returncode != 0 and b"interrupted" in err
    # (the pool's resource tracker ends when it reads its parent's end of the pipe: give
    # every child a moment, as the kill -9 test does)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(alive(k) for k in kids):
        time.sleep(0.2)
    assert not any(alive(k) for k in kids), "a worker outlived the interrupted command by 10 s"
    started = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert started == ["arena1__qlearning__seed0"], started


def test_one_writer_per_folder(tmp_path):
    with FolderLock(tmp_path, "first"):
        with pytest.raises(FolderLockedError, match=rf"PID {os.getpid()}, first"):
            FolderLock(tmp_path, "second")
    FolderLock(tmp_path, "again").release()  # free once released


def test_a_second_train_on_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "run"
    cmd = [*QLWR, "train", "--steps", "30M", "--out", str(out), "--quiet"]
    first = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (out / ".qlwr.lock").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.0)
        second = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=120)
        assert second.returncode != 0
        assert f"PID {first.pid}" in second.stderr and "in use" in second.stderr
    finally:
        first.kill()
        first.wait()
    # the OS released the dead holder's lock: the folder can be resumed
    FolderLock(out, "after").release()
