"""A reproduction killed during training and interrupted during evaluation, then
resumed, ends as an uninterrupted one: no row lost or duplicated, no finished table
trained again, the same report. Real processes and real signals, a reduced protocol."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from qlwr.experiments.reproduce import RUN_FILE, STORE_FILE, SWEEP_ID
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import StoreError

QLWR = [sys.executable, "-c", "import sys; from qlwr.cli import main; sys.exit(main())"]

# Two arenas, so that arena1's table is finished while arena3's is still training;
# chunks of two runs, so that the sweep is still running when Ctrl-C arrives.
PROTOCOL = """
[protocol]
arenas = ["arena1", "arena3"]
seeds = [0]
train_steps = 3000000
runs = 8
max_steps = 1500
chunk_size = 2
powers = [2.0]
degrees = [0]
gaussian_bandwidths = []
nn_sizes = []
recovery_steps = 1000
"""

TABLE = "runs/{arena}__qlearning__seed0"
TIMEOUT_S = 600


def start(exp: Path, out: Path, *extra: str) -> subprocess.Popen:
    log = (out.parent / f"{out.name}.log").open("a")
    return subprocess.Popen(
        [*QLWR, "evaluate", str(exp), "--out", str(out), *extra],
        stdout=log,
        stderr=log,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        start_new_session=True,  # its own process group, as a job in a terminal
    )


def wait_for(proc: subprocess.Popen, ready, what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    while not ready():
        assert proc.poll() is None, f"the run ended (status {proc.returncode}) before {what}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def finish(proc: subprocess.Popen) -> int:
    try:
        return proc.wait(timeout=TIMEOUT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def done_chunks(store_path: Path) -> int:
    if not store_path.exists():
        return 0
    try:
        with ResultsStore(store_path, readonly=True) as store:
            return len(store.done_chunks(SWEEP_ID))
    except StoreError:  # still being created by the run
        return 0


def mtimes(folder: Path) -> dict[str, int]:
    return {str(p): p.stat().st_mtime_ns for p in folder.rglob("*") if p.is_file()}


def rows(store_path: Path) -> np.ndarray:
    with ResultsStore(store_path, readonly=True) as store:
        runs = store.runs(SWEEP_ID)
    return runs[["condition_id", "run_index", "steps", "censored", "x0", "metres"]]


def without_timing(report: str) -> str:
    """The report without what depends on when and how fast it ran."""
    report = re.sub(r", created \S+\.", ", created (time).", report)
    return "\n".join(line for line in report.splitlines() if "This run took" not in line)


@pytest.mark.long
def test_sigkill_in_training_and_ctrl_c_in_evaluation_then_resume(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(PROTOCOL)
    ref, out = tmp_path / "uninterrupted", tmp_path / "interrupted"

    assert finish(start(exp, ref)) == 0

    # 1. SIGKILL to the command (not its workers) while arena3's table trains.
    proc = start(exp, out)
    wait_for(
        proc,
        lambda: (
            (out / TABLE.format(arena="arena1") / "qtable.npz").exists()
            and (out / TABLE.format(arena="arena3")).exists()
        ),
        "arena3's training",
    )
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / TABLE.format(arena="arena3") / "qtable.npz").exists()
    arena1 = mtimes(out / TABLE.format(arena="arena1"))
    time.sleep(2.0)  # the workers notice within a second that their parent is gone

    # 2. Resume; Ctrl-C (SIGINT to the process group) once the sweep has begun.
    proc = start(exp, out, "--resume")
    wait_for(proc, lambda: done_chunks(out / STORE_FILE) >= 3, "three stored chunks")
    os.killpg(proc.pid, signal.SIGINT)
    assert finish(proc) == 130
    tables = mtimes(out / "runs")
    with ResultsStore(out / STORE_FILE, readonly=True) as store:
        assert store.sweep(SWEEP_ID)["status"] == "interrupted"
    assert done_chunks(out / STORE_FILE) < 56  # 14 conditions x 4 chunks

    # 3. Resume to the end.
    assert finish(start(exp, out, "--resume")) == 0

    # No row lost or duplicated: the same rows as the uninterrupted run.
    got, want = rows(out / STORE_FILE), rows(ref / STORE_FILE)
    assert len(got) == len(want) == 14 * 8
    assert len({(c, i) for c, i in got[["condition_id", "run_index"]].tolist()}) == len(got)
    np.testing.assert_array_equal(got, want)
    # No finished table trained again: arena1's files survived the kill untouched, and
    # no table changed after step 2.
    assert mtimes(out / TABLE.format(arena="arena1")) == arena1
    assert mtimes(out / "runs") == tables
    # The same report, but for when and how fast it ran.
    report = (out / "report.md").read_text()
    assert without_timing(report) == without_timing((ref / "report.md").read_text())
    assert "done by an earlier, interrupted one" in report

    record = json.loads((out / RUN_FILE).read_text())
    assert record["complete"] and record["resumed"]
    status = record["stage_status"]
    assert status["train_arena1"] == status["train_arena3"] == "already done"
    assert status["first_collision"] == "continued" and status["report"] == "ran"
    assert record["stages"]["train_arena1"] == record["stages"]["train_arena3"] == 0
    # The two interrupted invocations are kept, each with the stages it finished.
    killed, interrupted = record["earlier_runs"]
    assert not killed["complete"] and list(killed["stages"]) == ["train_arena1"]
    assert not interrupted["complete"]
    assert interrupted["stage_status"] == {"train_arena1": "already done", "train_arena3": "ran"}
