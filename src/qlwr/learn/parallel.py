"""Several independent seeds trained at once, one process per local core or through Dask.

Each seed is an ordinary run (:func:`~qlwr.learn.trainer.open_run`) in its own folder
``<out>/<arena>__qlearning__seed<k>``, so any of them can be resumed, inspected or
loaded on its own. The workers are started with the ``spawn`` method (safe with numba
and threads on every platform); they load the compiled kernels from numba's cache.
Progress (:class:`~qlwr.learn.trainer.TrainProgress`) comes back through a queue
handed to the workers; :class:`SeedsAccount` turns the seeds' latest progress into
what the whole call has done and has left (:class:`SeedsProgress`).

With ``cluster`` (``"local-cluster"`` or ``"tcp://HOST:PORT"``, as for the evaluation
sweeps, :func:`qlwr.sweeps.cluster.get_executor`) each seed is one Dask task that
writes its run folder where the command says, so the workers must see that folder
(the same machine, or a shared file system). Progress then comes from the seeds'
checkpoints, read by the driver; Ctrl-C cancels the queued seeds and the running
ones keep their last checkpoint, from which ``resume`` continues.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import os
import queue as queue_mod
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

from qlwr._workers import pool_finish_s, stop_process_pool, worker_initializer
from qlwr.learn.trainer import TrainConfig, TrainProgress, checkpoint_step, open_run

_REPORT_EVERY_S = 0.5  # seconds between progress messages from one worker
_POLL_S = 2.0  # seconds between the driver's looks at the seeds' checkpoints (Dask)
_LOG = logging.getLogger(__name__)


def run_dir_for(config: TrainConfig, out_dir: os.PathLike[str] | str) -> Path:
    """The folder of ``config``'s run below ``out_dir``."""
    return Path(out_dir) / config.run_name


class SeedsProgress(NamedTuple):
    """What one call training several seeds has done and has left.

    Attributes
    ----------
    done
        Updates made by this call (a resumed seed counts from its checkpoint).
    total
        Updates this call makes for every seed, queued ones included.
    steps_per_s
        The running seeds' rates together.
    eta_s
        When the last seed ends if the queued seeds start, in order, on the first
        worker to come free: each running seed's remaining updates at its own rate,
        each queued seed's at the running seeds' mean rate (a seed runs on one core,
        however many are free at the end); NaN before any rate is known.
    running
        The latest progress of every seed still running, by seed.
    """

    done: int
    total: int
    steps_per_s: float
    eta_s: float
    running: dict[int, TrainProgress]

    @property
    def fraction(self) -> float:
        """``done / total`` (1 when nothing is to do)."""
        return self.done / self.total if self.total else 1.0


@dataclass(frozen=True)
class SeedsAccount:
    """The bookkeeping of one call training several seeds.

    Parameters
    ----------
    targets
        The update every seed trains to, by seed, in the order the seeds are started.
    start
        The update every seed starts from, by seed (0 for a fresh seed).
    workers
        The processes training the seeds (0: as many as are running at the moment).
    """

    targets: dict[int, int]
    start: dict[int, int] = field(default_factory=dict)
    workers: int = 0

    @classmethod
    def of_runs(
        cls,
        configs: Sequence[TrainConfig],
        out_dir: os.PathLike[str] | str,
        resume: bool,
        workers: int | None = None,
    ) -> SeedsAccount:
        """The account of training ``configs`` below ``out_dir`` on ``workers``
        processes (as :func:`train_many` counts them); on a resume each seed starts
        from its checkpoint (a finished seed has nothing left to do)."""
        targets = {c.seed: c.steps for c in configs}
        start = {
            c.seed: min(checkpoint_step(run_dir_for(c, out_dir)), c.steps) if resume else 0
            for c in configs
        }
        return cls(targets, start, n_workers(len(configs), workers))

    @property
    def total(self) -> int:
        """The updates this call makes."""
        return sum(t - self.start.get(s, 0) for s, t in self.targets.items())

    def __call__(self, latest: dict[int, TrainProgress]) -> SeedsProgress:
        """The progress of the whole call from every seed's latest progress."""
        done = sum(p.step - self.start.get(s, 0) for s, p in latest.items())
        running = {s: p for s, p in sorted(latest.items()) if p.step < p.target}
        rate = sum(p.steps_per_s for p in running.values())
        queued = [t - self.start.get(s, 0) for s, t in self.targets.items() if s not in latest]
        return SeedsProgress(done, self.total, rate, self._eta(running, queued), running)

    def _eta(self, running: dict[int, TrainProgress], queued: list[int]) -> float:
        """Seconds until the last seed ends: the queued seeds' updates (in start
        order) each go to the first worker to come free."""
        rates = [p.steps_per_s for p in running.values() if p.steps_per_s > 0]
        if not rates:
            return math.nan
        per_seed = sum(rates) / len(rates)
        busy = [(p.target - p.step) / (p.steps_per_s or per_seed) for p in running.values()]
        return pool_finish_s(busy, (left / per_seed for left in queued if left > 0), self.workers)


_REPORT: Any = None  # a worker's progress queue (set by _init_worker)


def _init_worker(report, parent: int) -> None:
    """Pool initializer: keep the progress queue; die with ``parent``; leave Ctrl-C to
    the parent, which stops the workers (a run keeps its last checkpoint)."""
    global _REPORT
    _REPORT = report
    worker_initializer(parent, ignore_sigint=True)


def _train_one(config_dict: dict[str, Any], run_dir: str, resume: bool) -> dict:
    """Worker: train one seed to the end; top level so that ``spawn`` can import it.
    Also a Dask task, where no progress queue is set (the driver reads checkpoints)."""
    report = _REPORT
    config = TrainConfig.from_dict(config_dict)
    trainer = open_run(config, run_dir, resume)
    last = [0.0]

    def progress(p: TrainProgress) -> None:
        now = time.monotonic()
        if report is not None and (now - last[0] >= _REPORT_EVERY_S or p.step >= p.target):
            last[0] = now
            report.put((config.seed, p))

    result = trainer.run(progress=progress)
    return {
        "seed": config.seed,
        "run_dir": run_dir,
        "steps": trainer.step,
        "collisions": result.collisions_total,
        "seconds": result.info["timings"]["seconds"],
    }


def train_seeds(
    config: TrainConfig,
    seeds: Sequence[int],
    out_dir: os.PathLike[str] | str,
    resume: bool = False,
    workers: int | None = None,
    progress: Callable[[dict[int, TrainProgress]], None] | None = None,
) -> list[dict[str, Any]]:
    """Train ``config`` once per seed, in parallel, each in its own run folder.

    Parameters
    ----------
    config
        The parameters; its ``seed`` is replaced by each of ``seeds``.
    seeds
        The seeds (distinct).
    out_dir
        Parent folder of the run folders (see :func:`run_dir_for`).
    resume
        Continue runs that have a checkpoint.
    workers
        Processes to use; default ``min(len(seeds), os.cpu_count())``.
    progress
        Called in the parent, about twice a second, with the latest
        :class:`~qlwr.learn.trainer.TrainProgress` of every seed that reported (a
        :class:`SeedsAccount` sums them up).

    Returns
    -------
    list of dict
        Per seed: ``seed, run_dir, steps, collisions, seconds``, in the order of
        ``seeds``.

    Raises
    ------
    RuntimeError
        If any seed failed (the others still run to the end).
    """
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: expected distinct seeds, got {seeds}")
    configs = [replace(config, seed=s) for s in seeds]
    return train_many(configs, out_dir, resume, workers, progress)


def n_workers(n_seeds: int, workers: int | None = None) -> int:
    """The processes :func:`train_many` starts for ``n_seeds`` seeds: ``workers``, or
    one per core, and never more than the seeds."""
    return max(1, min(n_seeds, workers or os.cpu_count() or 1))


def train_many(
    configs: Sequence[TrainConfig],
    out_dir: os.PathLike[str] | str,
    resume: bool = False,
    workers: int | None = None,
    progress: Callable[[dict[int, TrainProgress]], None] | None = None,
    cluster: str | None = None,
) -> list[dict[str, Any]]:
    """Train every config (distinct seeds) in parallel; see :func:`train_seeds`.

    ``cluster`` ``None`` or ``"local"`` trains on local processes; ``"local-cluster"``
    or ``"tcp://HOST:PORT"`` through Dask (see the module docstring), ``workers``
    then being the ``LocalCluster``'s worker processes.
    """
    seeds = [c.seed for c in configs]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"configs: expected distinct seeds, got {seeds}")
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    if cluster not in (None, "local"):
        return _train_on_cluster(configs, out_dir, resume, workers, progress, cluster)
    ctx = mp.get_context("spawn")
    latest: dict[int, TrainProgress] = {}
    results: dict[int, dict] = {}
    errors: dict[int, BaseException] = {}
    # The progress queue reaches the workers through the initializer (no manager
    # process that could outlive a killed parent).
    report = ctx.Queue()
    pool = ProcessPoolExecutor(
        n_workers(len(seeds), workers),
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(report, os.getpid()),
    )
    try:
        futures = {}
        for cfg in configs:
            run_dir = str(run_dir_for(cfg, out_dir))
            futures[pool.submit(_train_one, cfg.to_dict(), run_dir, resume)] = cfg.seed
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=_REPORT_EVERY_S, return_when=FIRST_COMPLETED)
            _drain(report, latest)
            _collect(done, futures, results, errors)
            if progress is not None and latest:
                progress(dict(latest))
        _drain(report, latest)
    except BaseException:
        # Ctrl-C (or any failure of the parent): no queued seed may start afterwards.
        stop_process_pool(pool)
        raise
    pool.shutdown(wait=True)
    _raise_failures(errors, len(seeds))
    return [results[s] for s in seeds]


def _collect(
    done: set, futures: dict, results: dict[int, dict], errors: dict[int, BaseException]
) -> None:
    """The result or the error of every finished seed (``futures``: future -> seed)."""
    for fut in done:
        seed = futures[fut]
        try:
            results[seed] = fut.result()
        except Exception as exc:  # report every failed seed, not just the first
            errors[seed] = exc
            # Said now, not only when the other seeds are done hours later.
            _LOG.error("seed %d failed: %s: %s", seed, type(exc).__name__, exc)


def _raise_failures(errors: dict[int, BaseException], n_seeds: int) -> None:
    if errors:
        lines = "; ".join(f"seed {s}: {type(e).__name__}: {e}" for s, e in sorted(errors.items()))
        raise RuntimeError(f"{len(errors)} of {n_seeds} seeds failed: {lines}")


def _checkpointed(run_dir: str, default: int) -> int:
    """The step of ``run_dir``'s checkpoint, or ``default`` while it cannot be read (not
    there yet, or being replaced this moment)."""
    try:
        return checkpoint_step(run_dir)
    except Exception:
        return default


def _checkpoint_progress(
    config: TrainConfig, run_dir: str, start: tuple[int, float], seen: tuple[int, float], now: float
) -> tuple[TrainProgress | None, tuple[int, float]]:
    """A seed's progress as its latest checkpoint tells it, and the new ``seen``.

    ``start`` is the checkpointed step and the time when the call began, ``seen`` the
    last checkpointed step the driver saw and when it first saw it. The rate is that of
    the checkpoints (from ``start`` to ``seen``), the ETA counts from when the latest
    one appeared; ``None`` before the first checkpoint of this call.
    """
    step = _checkpointed(run_dir, seen[0])
    if step > seen[0]:
        seen = (step, now)
    first, t0 = start
    step, t_seen = seen
    if step <= first:
        return None, seen
    rate = (step - first) / max(t_seen - t0, 1e-9)
    eta = max((config.steps - step) / rate - (now - t_seen), 0.0)
    return TrainProgress(step, config.steps, rate, now - t0, eta, 0, math.nan, 0), seen


def _train_on_cluster(
    configs: Sequence[TrainConfig],
    out_dir: os.PathLike[str] | str,
    resume: bool,
    workers: int | None,
    progress: Callable[[dict[int, TrainProgress]], None] | None,
    cluster: str,
) -> list[dict[str, Any]]:
    """:func:`train_many` through a Dask cluster: one task per seed."""
    from qlwr.sweeps.cluster import get_executor

    by_seed = {c.seed: c for c in configs}
    runs = {c.seed: str(run_dir_for(c, out_dir)) for c in configs}
    now = time.monotonic()
    start = {seed: (_checkpointed(d, 0), now) for seed, d in runs.items()}
    seen = dict(start)
    results: dict[int, dict] = {}
    errors: dict[int, BaseException] = {}
    with get_executor(cluster, n_workers=workers) as executor:
        # On a Dask worker _train_one has no progress queue: the driver reads checkpoints.
        futures = {
            executor.submit(_train_one, c.to_dict(), runs[c.seed], resume): c.seed for c in configs
        }
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=_POLL_S, return_when=FIRST_COMPLETED)
            _collect(done, futures, results, errors)
            if progress is not None:
                t = time.monotonic()
                latest = {}
                for seed in (futures[fut] for fut in pending):
                    p, seen[seed] = _checkpoint_progress(
                        by_seed[seed], runs[seed], start[seed], seen[seed], t
                    )
                    if p is not None:
                        latest[seed] = p
                if latest:
                    progress(latest)
    _raise_failures(errors, len(configs))
    return [results[c.seed] for c in configs]


def _drain(report, latest: dict[int, TrainProgress]) -> None:
    while True:
        try:
            seed, p = report.get_nowait()
        except queue_mod.Empty:
            return
        latest[seed] = p
