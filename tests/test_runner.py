"""Tests for qlwr.sweeps.runner and .cluster: chunked sweeps on a local process
pool and on Dask, interrupted and resumed, with identical results everywhere.

Dask schedulers, workers and dashboards are bound to 127.0.0.1 and torn down in
``finally`` blocks with timeouts.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.sweeps.cluster import dashboard_link, dask_client, get_executor, parse_spec
from qlwr.sweeps.runner import (
    MP_START_METHOD,
    Chunk,
    ChunkError,
    ChunkResult,
    Progress,
    SweepAborted,
    SweepInterrupted,
    dispatch_order,
    make_chunks,
    make_process_pool,
    run_sweep,
    start_seed,
)
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import Condition, StoreError

TESTS_DIR = Path(__file__).resolve().parent
SWEEP = "toy__random__s0__test"
STEP_CAP = 150  # steps; runs reaching it are censored
N_RUNS = 18  # per condition
CHUNK_SIZE = 3  # runs per chunk -> 6 chunks per condition, 12 in the sweep
BASE_SEED = 20260501
LOOPBACK = "127.0.0.1"


# --------------------------------------------------------------------------------------
# toy work functions (top level: the workers import them from this module)
# --------------------------------------------------------------------------------------


def toy_work(chunk: Chunk) -> list[dict[str, Any]]:
    """Seeded draws per run: results depend on the chunk only, never on the worker."""
    p = chunk.payload
    if p.get("sleep_s"):
        time.sleep(p["sleep_s"])
    trap = p.get("trap")
    if trap and chunk.first_run == p["trap_run"] and Path(trap).exists():
        if p["trap_kind"] == "interrupt":
            raise KeyboardInterrupt
        if p["trap_kind"] == "die":
            os._exit(3)  # a worker process dying: the pool breaks
        raise RuntimeError(f"trap in chunk {chunk.chunk_id}")
    rows = []
    for i in chunk.run_indices:
        seed = start_seed(p["base_seed"], i)
        pose = np.random.default_rng(seed).random(3)  # the start pose: same in all conditions
        rng = np.random.default_rng([seed, p["controller_skill"]])
        steps = int(rng.geometric(1.0 / (40.0 * p["controller_skill"])))
        censored = steps >= STEP_CAP
        rows.append(
            {
                "run_index": i,
                "start_seed": seed,
                "x0": float(pose[0]),
                "y0": float(pose[1]),
                "theta0": float(2 * np.pi * pose[2]),
                "steps": min(steps, STEP_CAP),
                "censored": int(censored),
                "collision_x": None if censored else float(rng.random()),
                "collision_y": None if censored else float(rng.random()),
            }
        )
    return rows


def numba_work(chunk: Chunk) -> list[dict[str, Any]]:
    """Like :func:`toy_work`, drawing with qlwr's numba generator kernels."""
    from qlwr.sim.rng import make_state, rand_uniform

    rows = toy_work(chunk)
    for row in rows:
        row["x0"] = float(rand_uniform(make_state(row["start_seed"])))
    return rows


def metrics_work(chunk: Chunk) -> ChunkResult:
    return ChunkResult(runs=toy_work(chunk), metrics={f"m{chunk.first_run}": 1.5})


def bad_rows_work(chunk: Chunk) -> list[dict[str, Any]]:
    return toy_work(chunk)[:-1]  # one run short


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


def setup_sweep(store: ResultsStore, **payload: Any) -> list[Chunk]:
    """Register the toy sweep (two controllers, paired start poses) and return its chunks."""
    store.create_sweep(SWEEP, {"runs": N_RUNS, "chunk_size": CHUNK_SIZE}, "test", resume=True)
    chunks = []
    for skill in (1, 3):
        cid = store.add_condition(SWEEP, Condition(f"skill{skill}", "toy", train_seed=0))
        chunks += make_chunks(
            cid, N_RUNS, CHUNK_SIZE, {"base_seed": BASE_SEED, "controller_skill": skill, **payload}
        )
    return chunks


def late_run(store: ResultsStore) -> int:
    """The ``first_run`` whose chunks (one per condition) are all dealt out late.

    A trap set on it fires only after other chunks of the toy sweep have been handed to
    the workers, whatever the dispatch order.
    """
    order = [c.first_run for c in dispatch_order(setup_sweep(store))]
    return max(set(order), key=lambda r: order.index(r))


def expected_rows(chunks: list[Chunk], work=toy_work) -> list[dict[str, Any]]:
    """The rows of an uninterrupted run, computed serially in this process."""
    quick = [dataclasses.replace(c, payload={**c.payload, "sleep_s": 0}) for c in chunks]
    # Optional columns a work function leaves out are stored as NULL.
    empty = {"metres": None, "tail_extent_m": None, "stall_onset": None}
    rows = [{**empty, **r, "condition_id": c.condition_id} for c in quick for r in work(c)]
    return sorted((_comparable(r) for r in rows), key=lambda r: (r["condition_id"], r["run_index"]))


def _comparable(row: dict[str, Any]) -> dict[str, Any]:
    """A run row without what legitimately depends on the executor (who, how long)."""
    drop = {"worker", "elapsed_s", "sweep_id"}
    return {k: v for k, v in row.items() if k not in drop}


def stored_rows(store: ResultsStore) -> list[dict[str, Any]]:
    rows = store.runs(SWEEP, as_dicts=True)
    keys = [(r["condition_id"], r["run_index"]) for r in rows]
    assert len(keys) == len(set(keys)), "duplicate runs"
    return [_comparable(r) for r in rows]


@pytest.fixture(scope="module")
def pool() -> Iterator[Any]:
    """One local pool of two spawned workers, shared by the tests that do not break it."""
    with get_executor("local", n_workers=2) as ex:
        yield ex


@pytest.fixture
def store(tmp_path: Path) -> Iterator[ResultsStore]:
    with ResultsStore(tmp_path / "results.sqlite") as s:
        yield s


def _listening_addresses(pids: list[int]) -> list[tuple[int, str]]:
    psutil = pytest.importorskip("psutil")
    out = []
    for pid in pids:
        with contextlib.suppress(psutil.NoSuchProcess):
            for conn in psutil.Process(pid).net_connections(kind="inet"):
                if conn.status == psutil.CONN_LISTEN:
                    out.append((pid, conn.laddr.ip))
    return out


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


# --------------------------------------------------------------------------------------
# building blocks
# --------------------------------------------------------------------------------------


def test_make_chunks_and_start_seed() -> None:
    chunks = make_chunks("cid", 7, 3, {"a": 1}, first_run=2)
    assert [(c.first_run, c.n_runs) for c in chunks] == [(2, 3), (5, 3), (8, 1)]
    assert [c.chunk_id for c in chunks] == ["cid/2-4", "cid/5-7", "cid/8-8"]
    assert list(chunks[1].run_indices) == [5, 6, 7]
    assert make_chunks("cid", 0, 3) == []
    with pytest.raises(TypeError, match="JSON"):
        make_chunks("cid", 3, 3, {"array": object()})
    seeds = [start_seed(BASE_SEED, i) for i in range(1000)]
    assert len(set(seeds)) == 1000 and all(0 <= s < 2**63 for s in seeds)
    assert start_seed(BASE_SEED, 5) == start_seed(BASE_SEED, 5) != start_seed(BASE_SEED + 1, 5)


def test_parse_spec() -> None:
    assert parse_spec(None) == parse_spec("local") == "local"
    assert parse_spec("local", dask=True) == parse_spec("local-cluster") == "local-cluster"
    assert parse_spec("tcp://127.0.0.1:8786") == "remote"
    for bad in ("cluster", "tcp://nohost", "127.0.0.1:8786"):
        with pytest.raises(ValueError, match="--cluster"):
            parse_spec(bad)


def test_missing_dask_says_how_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ImportError, match=r"pip install qlwr\[cluster\]"):
        with get_executor("local-cluster"):
            pass


# --------------------------------------------------------------------------------------
# local process pool
# --------------------------------------------------------------------------------------


def test_default_pool_spawns_and_runs_numba(store: ResultsStore) -> None:
    """The default pool uses spawn, so numba work is safe even after numba ran here."""
    import numba

    @numba.njit(parallel=True)
    def parallel_sum(x):
        total = 0.0
        for i in numba.prange(x.shape[0]):
            total += x[i]
        return total

    assert parallel_sum(np.ones(1000)) == 1000.0  # numba's threading layer is now up
    probe = make_process_pool(1)
    try:
        assert probe._mp_context.get_start_method() == MP_START_METHOD == "spawn"
    finally:
        probe.shutdown()
    chunks = setup_sweep(store)
    progress: list[Progress] = []
    summary = run_sweep(store, SWEEP, chunks, numba_work, max_workers=2, progress=progress.append)
    assert (summary.total, summary.written, summary.skipped) == (12, 12, 0)
    assert summary.runs_written == 2 * N_RUNS
    assert stored_rows(store) == expected_rows(chunks, numba_work)
    workers = {r["worker"] for r in store.runs(SWEEP, as_dicts=True)}
    assert all(w.rsplit(":", 1)[1] != str(os.getpid()) for w in workers)  # not in-process
    assert [p.done for p in progress] == list(range(13))
    assert progress[-1].eta_s == 0.0 and progress[-1].runs_per_s > 0
    assert store.sweep(SWEEP)["status"] == "done"


def test_resume_skips_done_chunks(store: ResultsStore, pool: Any) -> None:
    chunks = setup_sweep(store)
    first = run_sweep(store, SWEEP, chunks[:5], toy_work, executor=pool)
    assert first.written == 5
    seen: list[str] = []

    class Spy:
        def submit(self, fn, work_fn, chunk):
            seen.append(chunk.chunk_id)
            return pool.submit(fn, work_fn, chunk)

    rest = run_sweep(store, SWEEP, chunks, toy_work, executor=Spy())  # type: ignore[arg-type]
    assert (rest.skipped, rest.written) == (5, 7)
    first_ids = {c.chunk_id for c in chunks[:5]}
    assert seen == [c.chunk_id for c in dispatch_order(chunks) if c.chunk_id not in first_ids]
    assert stored_rows(store) == expected_rows(chunks)
    again = run_sweep(store, SWEEP, chunks, toy_work, executor=Spy())  # type: ignore[arg-type]
    assert (again.skipped, again.written) == (12, 0) and len(seen) == 7
    with pytest.raises(StoreError, match="--resume"):
        run_sweep(store, SWEEP, chunks, toy_work, executor=pool, resume=False)


def test_interrupt_then_resume_gives_identical_rows(
    store: ResultsStore, pool: Any, tmp_path: Path
) -> None:
    trap = tmp_path / "trap"
    trap.touch()
    chunks = setup_sweep(store, trap=str(trap), trap_run=late_run(store), trap_kind="interrupt")
    with pytest.raises(SweepInterrupted, match="--resume") as info:
        run_sweep(store, SWEEP, chunks, toy_work, executor=pool, max_pending=3)
    assert isinstance(info.value, KeyboardInterrupt)
    done = store.done_chunks(SWEEP)
    assert 0 < len(done) < len(chunks)
    assert len(store.runs(SWEEP)) == CHUNK_SIZE * len(done)  # whole chunks only
    assert store.sweep(SWEEP)["status"] == "interrupted"
    trap.unlink()
    summary = run_sweep(store, SWEEP, chunks, toy_work, executor=pool)
    assert summary.skipped == len(done) and summary.written == len(chunks) - len(done)
    assert stored_rows(store) == expected_rows(chunks)
    assert store.sweep(SWEEP)["status"] == "done"


def test_dead_worker_then_resume_gives_identical_rows(store: ResultsStore, tmp_path: Path) -> None:
    trap = tmp_path / "trap"
    trap.touch()
    chunks = setup_sweep(store, trap=str(trap), trap_run=6, trap_kind="die")
    t0 = time.monotonic()
    with pytest.raises(SweepAborted, match=r"worker process died.*--resume"):
        run_sweep(store, SWEEP, chunks, toy_work, max_workers=2, max_pending=4)
    assert time.monotonic() - t0 < 30
    done = store.done_chunks(SWEEP)
    assert len(done) < len(chunks)
    assert len(store.runs(SWEEP)) == CHUNK_SIZE * len(done)
    trap.unlink()
    run_sweep(store, SWEEP, chunks, toy_work, max_workers=2)
    assert stored_rows(store) == expected_rows(chunks)


def test_work_error_names_chunk_and_keeps_results(
    store: ResultsStore, pool: Any, tmp_path: Path
) -> None:
    trap = tmp_path / "trap"
    trap.touch()
    run = late_run(store)
    chunks = setup_sweep(store, trap=str(trap), trap_run=run, trap_kind="error")
    failing = rf"/{run}-{run + CHUNK_SIZE - 1}: RuntimeError: trap"
    with pytest.raises(ChunkError, match=failing) as info:
        run_sweep(store, SWEEP, chunks, toy_work, executor=pool, max_pending=2)
    assert "toy_work" in info.value.worker_traceback
    assert store.sweep(SWEEP)["status"] == "failed"
    assert 0 < len(store.done_chunks(SWEEP)) < len(chunks)


def test_dispatch_order_spreads_every_condition_so_its_start_samples_the_sweep() -> None:
    cheap = make_chunks("cheap", 300, 1)
    costly = make_chunks("costly", 300, 1)
    planned = cheap + costly  # planned condition by condition
    order = dispatch_order(planned)
    assert sorted(c.chunk_id for c in order) == sorted(c.chunk_id for c in planned)
    assert [c.chunk_id for c in dispatch_order(list(planned))] == [c.chunk_id for c in order]
    assert [c.chunk_id for c in dispatch_order(planned[1:])] != [c.chunk_id for c in order[1:]]

    def cost(chunks: list[Chunk]) -> float:  # a costly chunk takes 100 times longer
        return float(np.mean([100.0 if c.condition_id == "costly" else 1.0 for c in chunks]))

    tenth = len(planned) // 10
    # Every stretch holds each condition's share to within a chunk: paced by the first
    # tenth, the ETA is within 5% (a plain shuffle: within 20% only most of the time)...
    for k in (tenth, 2 * tenth, 5 * tenth):
        assert sum(c.condition_id == "costly" for c in order[:k]) in (k // 2, k // 2 + 1)
    assert abs(cost(order[:tenth]) / cost(planned) - 1) < 0.05
    # ...and off by almost 100% in the planned order.
    assert cost(planned[:tenth]) / cost(planned) < 0.05


def test_dispatch_order_mixes_conditions_planned_side_by_side() -> None:
    # 60 conditions of 6 chunks, planned as a protocol plans them: a cheap controller,
    # then a costly one, table after table. The first tenth (36 chunks) takes one chunk
    # from 36 conditions; the golden-ratio offsets make about half of them costly.
    planned = []
    for k in range(60):
        planned += make_chunks(f"{'costly' if k % 2 else 'cheap'}{k}", 6, 1)
    order = dispatch_order(planned)
    tenth = order[: len(order) // 10]
    costly = sum(c.condition_id.startswith("costly") for c in tenth)
    assert abs(costly - len(tenth) / 2) <= 2, costly
    assert len({c.condition_id for c in tenth}) == len(tenth)  # one chunk per condition


def test_bad_rows_and_unknown_conditions(store: ResultsStore) -> None:
    chunks = setup_sweep(store)
    with ThreadPoolExecutor(2) as ex, pytest.raises(StoreError, match="expected runs"):
        run_sweep(store, SWEEP, chunks[:2], bad_rows_work, executor=ex)
    stray = Chunk("stray/0-2", "0123456789abcdef", 0, 3, {})
    with pytest.raises(StoreError, match="add_condition"):
        run_sweep(store, SWEEP, [stray], toy_work, executor=ThreadPoolExecutor(1))
    overlapping = [chunks[0], Chunk("other", chunks[0].condition_id, 1, 3, chunks[0].payload)]
    with pytest.raises(ValueError, match="overlapping"):
        run_sweep(store, SWEEP, overlapping, toy_work, executor=ThreadPoolExecutor(1))


def test_chunk_metrics_reach_the_store(store: ResultsStore) -> None:
    chunks = setup_sweep(store)[:2]
    with ThreadPoolExecutor(2) as ex:
        run_sweep(store, SWEEP, chunks, metrics_work, executor=ex)
    assert store.metrics(SWEEP) == {chunks[0].condition_id: {"m0": 1.5, "m3": 1.5}}


DRIVER = """
import signal
import sys
import test_runner
from qlwr.sweeps.runner import ProgressPrinter, SweepInterrupted, run_sweep
from qlwr.sweeps.store import ResultsStore

if __name__ == "__main__":
    # A terminal job starts with Python's Ctrl-C handler; a process started from a
    # test worker may inherit SIGINT ignored, which Python then keeps.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    store = ResultsStore(sys.argv[1])
    # Slow enough chunks that the 9 left after the watcher's 3rd cannot all finish before
    # the signal even on a loaded machine.
    chunks = test_runner.setup_sweep(store, sleep_s=0.8)
    try:
        run_sweep(store, test_runner.SWEEP, chunks, test_runner.toy_work, max_workers=2,
                  progress=ProgressPrinter(0.0, sys.stdout))
    except SweepInterrupted:
        sys.exit(130)
"""


def test_ctrl_c_on_a_driver_process(tmp_path: Path, pool: Any) -> None:
    """A real SIGINT to the process group of a running sweep, then resume."""
    psutil = pytest.importorskip("psutil")
    path = tmp_path / "results.sqlite"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), *sys.path])}
    with (tmp_path / "out.txt").open("w") as out, (tmp_path / "err.txt").open("w") as err:
        proc = subprocess.Popen(
            [sys.executable, "-c", DRIVER, str(path)],
            env=env,
            stdout=out,
            stderr=err,
            start_new_session=True,  # its own process group, like a terminal job
        )
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists():
                # A watcher only reads; while the driver is still creating the store
                # it is not one yet, so look again.
                try:
                    with ResultsStore(path, readonly=True) as watch:
                        if len(watch.done_chunks(SWEEP)) >= 3:
                            break
                except StoreError:
                    pass
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        children = psutil.Process(proc.pid).children(recursive=True)
        os.killpg(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=30) == 130
    finally:
        _stop(proc)
    err = (tmp_path / "err.txt").read_text()
    assert "interrupted" in err and "--resume" in err, err
    assert "Traceback" not in err, err  # workers ignore SIGINT, the driver reports once
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, alive  # no orphaned workers keep computing
    with ResultsStore(path) as store:
        done = store.done_chunks(SWEEP)
        assert 3 <= len(done) < 12
        chunks = setup_sweep(store, sleep_s=0.3)
        assert store.sweep(SWEEP)["status"] == "running"  # resumed by setup_sweep
        summary = run_sweep(store, SWEEP, chunks, toy_work, executor=pool)
        assert summary.skipped == len(done)
        assert stored_rows(store) == expected_rows(chunks)


# --------------------------------------------------------------------------------------
# Dask
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory: pytest.TempPathFactory, pool: Any) -> list[dict[str, Any]]:
    """Rows of the toy sweep run on the local pool, for comparison with Dask."""
    with ResultsStore(tmp_path_factory.mktemp("local") / "results.sqlite") as store:
        run_sweep(store, SWEEP, setup_sweep(store), toy_work, executor=pool)
        return stored_rows(store)


def test_dask_scheduler_and_worker_processes(tmp_path: Path, local_rows: list) -> None:
    pytest.importorskip("distributed")
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.exists():
        pytest.skip("the dask command line is not installed next to this python")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS_DIR), *sys.path])}
    scheduler_file = tmp_path / "scheduler.json"
    logs = tmp_path / "logs.txt"
    procs: list[subprocess.Popen[Any]] = []
    try:
        with logs.open("w") as log:
            procs.append(
                subprocess.Popen(
                    [
                        str(dask_cli),
                        "scheduler",
                        "--host",
                        LOOPBACK,
                        "--port",
                        "0",
                        "--no-dashboard",
                        "--dashboard-address",  # the health/metrics server, even without it
                        f"{LOOPBACK}:0",
                        "--scheduler-file",
                        str(scheduler_file),
                    ],
                    env=env,
                    stdout=log,
                    stderr=log,
                )
            )
            deadline = time.monotonic() + 30
            address = None
            while address is None and time.monotonic() < deadline:
                with contextlib.suppress(FileNotFoundError, json.JSONDecodeError):
                    address = json.loads(scheduler_file.read_text())["address"]
                time.sleep(0.05)
            assert address and address.startswith(f"tcp://{LOOPBACK}:"), logs.read_text()
            procs.append(
                subprocess.Popen(
                    [
                        str(dask_cli),
                        "worker",
                        address,
                        "--host",
                        LOOPBACK,
                        "--nthreads",
                        "2",
                        "--no-nanny",
                        "--no-dashboard",
                        "--dashboard-address",
                        f"{LOOPBACK}:0",
                    ],
                    env=env,
                    stdout=log,
                    stderr=log,
                )
            )
        with get_executor(address) as ex, ResultsStore(tmp_path / "results.sqlite") as store:
            client = dask_client(ex)
            client.wait_for_workers(1, timeout=30)
            info = client.scheduler_info()
            assert all(w.startswith(f"tcp://{LOOPBACK}:") for w in info["workers"])
            summary = run_sweep(store, SWEEP, setup_sweep(store), toy_work, executor=ex)
            assert summary.written == 12
            assert stored_rows(store) == local_rows
            workers = {r["worker"] for r in store.runs(SWEEP, as_dicts=True)}
            assert {w.rsplit(":", 1)[1] for w in workers} == {str(procs[1].pid)}
        listeners = _listening_addresses([p.pid for p in procs])
        assert listeners and all(ip == LOOPBACK for _, ip in listeners), listeners
    finally:
        for proc in reversed(procs):
            _stop(proc)


def test_local_cluster_binds_loopback_only(tmp_path: Path, local_rows: list) -> None:
    pytest.importorskip("distributed")
    psutil = pytest.importorskip("psutil")
    me = psutil.Process()
    before = {p.pid for p in me.children(recursive=True)}  # e.g. the module's pool
    with get_executor("local", dask=True, n_workers=2) as ex:
        client = dask_client(ex)
        assert client.scheduler.address.startswith(f"tcp://{LOOPBACK}:")
        link = dashboard_link(ex)
        assert link and link.startswith(f"http://{LOOPBACK}:"), link
        info = client.scheduler_info()
        assert len(info["workers"]) == 2
        for addr, w in info["workers"].items():
            assert addr.startswith(f"tcp://{LOOPBACK}:")
            assert w["nanny"].startswith(f"tcp://{LOOPBACK}:")
        with ResultsStore(tmp_path / "results.sqlite") as store:
            run_sweep(store, SWEEP, setup_sweep(store), toy_work, executor=ex)
            assert stored_rows(store) == local_rows
        children = [p for p in me.children(recursive=True) if p.pid not in before]
        listeners = _listening_addresses([me.pid, *(p.pid for p in children)])
        assert len(listeners) >= 4  # scheduler, dashboard, nannies, workers
        assert all(ip == LOOPBACK for _, ip in listeners), listeners
    _, alive = psutil.wait_procs(children, timeout=10)
    assert not alive, alive  # the cluster's processes are gone


def test_lost_dask_scheduler_keeps_results(tmp_path: Path) -> None:
    """Killing the scheduler mid-sweep: a clear error, the written chunks stay."""
    distributed = pytest.importorskip("distributed")
    scheduler = distributed.LocalCluster(
        host=LOOPBACK,
        protocol="tcp://",
        scheduler_port=0,
        dashboard_address=None,
        n_workers=1,
        threads_per_worker=2,
        processes=False,
    )
    store = ResultsStore(tmp_path / "results.sqlite")
    try:
        chunks = setup_sweep(store, sleep_s=0.2)
        killer = threading.Thread(target=_close_when_done, args=(store.path, scheduler))
        killer.start()
        with pytest.raises(SweepAborted, match="--resume"):
            with get_executor(scheduler.scheduler_address) as ex:
                run_sweep(store, SWEEP, chunks, toy_work, executor=ex)
        killer.join(timeout=30)
        done = store.done_chunks(SWEEP)
        assert 2 <= len(done) < len(chunks)
        assert len(store.runs(SWEEP)) == CHUNK_SIZE * len(done)
    finally:
        store.close()
        with contextlib.suppress(Exception):
            scheduler.close(timeout=10)


def _close_when_done(path: Path, cluster: Any, n_done: int = 2) -> None:
    deadline = time.monotonic() + 30
    with ResultsStore(path) as watch:
        while len(watch.done_chunks(SWEEP)) < n_done and time.monotonic() < deadline:
            time.sleep(0.02)
    cluster.close(timeout=10)


def test_progress_eta_is_paced_by_the_chunks_after_the_first(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The first chunk also pays for starting workers and compiling their kernels."""
    from qlwr.sweeps import runner

    clock = [0.0]
    monkeypatch.setattr(runner.time, "perf_counter", lambda: clock[0])
    seen: list[Any] = []
    state = runner._DriverState("sweep", total=12, skipped=2, n_todo=10, progress=seen.append)
    clock[0] = 100.0  # a slow first chunk
    state.written((True, 5))
    assert seen[-1].eta_s == pytest.approx(100.0 * 9)
    clock[0] = 102.0
    state.written((True, 5))
    clock[0] = 104.0
    state.written((True, 5))
    assert seen[-1].eta_s == pytest.approx(2.0 * 7)  # 2 s a chunk since the first
    assert str(seen[-1]) == "sweep: 5/12 chunks (15 runs, 0.1 runs/s, ETA 0:14)"
    metrics_only = dataclasses.replace(seen[-1], runs_done=0, runs_per_s=0.0)
    assert str(metrics_only) == "sweep: 5/12 chunks (0.03 chunks/s, ETA 0:14)"


def test_a_labelled_progress_line_names_its_stage_not_the_sweep():
    import io

    from qlwr.sweeps.progress import Progress, ProgressPrinter

    p = Progress("reproduce", 3, 10, 0, 150, 30.0, 5.0, 42.0)
    plain, labelled = io.StringIO(), io.StringIO()
    ProgressPrinter(0.0, plain)(p)
    ProgressPrinter(0.0, labelled, label="first-collision runs")(p)
    assert plain.getvalue().startswith("reproduce:")
    assert labelled.getvalue().startswith("first-collision runs:")
    assert "reproduce" not in labelled.getvalue()
