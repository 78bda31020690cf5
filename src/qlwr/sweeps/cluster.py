"""Executors for :func:`qlwr.sweeps.runner.run_sweep`: local processes or Dask.

``get_executor(spec)`` turns a ``--cluster`` value into a context manager that yields
a :class:`concurrent.futures.Executor` and closes whatever it started:

=====================  ================================================================
spec                   executor
=====================  ================================================================
``None``, ``"local"``  a pool of ``spawn``-ed processes on this machine
``"local-cluster"``    a Dask ``LocalCluster`` (also ``"local"`` with ``dask=True``):
                       processes on this machine, with the Dask dashboard
``"tcp://HOST:PORT"``  the Dask scheduler at that address (``dask scheduler`` started by
                       hand, workers on any number of machines); see docs/cluster.md
=====================  ================================================================

Dask is an optional dependency (``pip install qlwr[cluster]``). Every listener of a
``LocalCluster`` (scheduler, workers, nannies, dashboard) binds to 127.0.0.1 only:
Dask's wire protocol runs whatever it is sent, so it must not face a network.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import threading
from collections.abc import Iterator
from concurrent.futures import Executor
from typing import Any

from qlwr._workers import stop_process_pool
from qlwr.sweeps.runner import make_process_pool

LOOPBACK = "127.0.0.1"
CLIENT_TIMEOUT_S = 30.0  # seconds to wait for a remote scheduler to answer
CLOSE_TIMEOUT_S = 10.0  # seconds allowed for closing a client or cluster


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ImportError(
            "running on a Dask cluster needs dask.distributed: pip install qlwr[cluster]"
        ) from None
    return distributed


def parse_spec(spec: str | None, *, dask: bool = False) -> str:
    """Classify a ``--cluster`` value: ``"local"``, ``"local-cluster"`` or ``"remote"``.

    Examples
    --------
    >>> parse_spec(None), parse_spec("local", dask=True), parse_spec("tcp://10.0.0.2:8786")
    ('local', 'local-cluster', 'remote')
    """
    if spec is None or spec == "local":
        return "local-cluster" if dask else "local"
    if spec == "local-cluster":
        return "local-cluster"
    if spec.startswith(("tcp://", "tls://")):
        host_port = spec.split("://", 1)[1]
        host, _, port = host_port.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"--cluster {spec!r}: expected tcp://HOST:PORT")
        return "remote"
    raise ValueError(
        f"--cluster {spec!r}: expected 'local', 'local-cluster' or a scheduler address "
        "tcp://HOST:PORT"
    )


def check_cluster(spec: str | None, timeout_s: float = 30.0) -> None:
    """Refuse a bad ``--cluster`` before any work: the spec must parse, and a remote
    scheduler must accept a connection within ``timeout_s``.

    Raises
    ------
    ValueError
        Naming the spec or the address and what was expected.
    """
    import socket

    if spec in (None, "", "processes"):
        return
    kind = parse_spec("local-cluster" if spec == "local" else spec)
    if kind != "remote":
        return
    host, _, port = spec.split("://", 1)[1].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except OSError as exc:
        raise ValueError(
            f"--cluster {spec!r}: no scheduler answers at {host}:{port} within "
            f"{timeout_s:g} s ({exc}); start one with `dask scheduler` or check the address"
        ) from None


@contextlib.contextmanager
def get_executor(
    spec: str | None = None,
    *,
    n_workers: int | None = None,
    dask: bool = False,
    dashboard: bool = True,
) -> Iterator[Executor]:
    """A context manager yielding the executor that ``spec`` names.

    Parameters
    ----------
    spec
        ``None`` or ``"local"`` (process pool), ``"local-cluster"`` (Dask
        ``LocalCluster``) or ``"tcp://HOST:PORT"`` (a running Dask scheduler).
    n_workers
        Worker processes of a local pool or ``LocalCluster`` (default: all cores);
        ignored for a remote scheduler, whose workers are started separately.
    dask
        With ``spec`` ``None``/``"local"``: use a ``LocalCluster`` instead of a plain
        process pool.
    dashboard
        Serve the ``LocalCluster``'s dashboard (on 127.0.0.1, a free port; see
        :func:`dashboard_link`).

    Yields
    ------
    concurrent.futures.Executor
        On leaving the context the executor is shut down and any client or cluster
        it started is closed; on an exception the local pool's workers are
        terminated instead of waited for.

    Examples
    --------
    >>> with get_executor("local", n_workers=1) as ex:
    ...     ex.submit(abs, -3).result()
    3
    """
    kind = parse_spec(spec, dask=dask)
    if kind == "local":
        pool = make_process_pool(n_workers)
        try:
            yield pool
        except BaseException:
            stop_process_pool(pool)
            raise
        pool.shutdown(wait=True)
        return
    distributed = _import_distributed()
    cluster = client = None
    try:
        if kind == "local-cluster":
            # Workers started while SIGINT is ignored keep ignoring it, so Ctrl-C reaches
            # only the driver, which cancels the work and closes the cluster.
            with _sigint_ignored():
                cluster = distributed.LocalCluster(
                    host=LOOPBACK,
                    scheduler_port=0,
                    dashboard_address=f"{LOOPBACK}:0" if dashboard else None,
                    n_workers=n_workers or os.cpu_count() or 1,
                    threads_per_worker=1,
                    processes=True,
                    silence_logs=logging.WARNING,
                )
            client = distributed.Client(cluster, set_as_default=False)
        else:
            client = distributed.Client(spec, timeout=CLIENT_TIMEOUT_S, set_as_default=False)
        executor = client.get_executor(pure=False)
        try:
            yield executor
        except BaseException:
            _quietly(executor.shutdown, wait=False)
            raise
        executor.shutdown(wait=True)
    finally:
        # Bounded and quiet, so that a lost scheduler cannot hide the error that
        # brought us here behind a connection timeout.
        if client is not None:
            _quietly(client.close, timeout=CLOSE_TIMEOUT_S)
        if cluster is not None:
            _quietly(cluster.close, timeout=CLOSE_TIMEOUT_S)


def _quietly(fn: Any, *args: Any, timeout: float | None = None, **kwargs: Any) -> None:
    """Call ``fn`` in a helper thread, for at most ``timeout`` seconds, ignoring errors."""
    if timeout is not None:
        kwargs["timeout"] = timeout

    def call() -> None:
        with contextlib.suppress(Exception):
            fn(*args, **kwargs)

    thread = threading.Thread(target=call, name="qlwr-cluster-cleanup", daemon=True)
    thread.start()
    thread.join(CLOSE_TIMEOUT_S + 1.0 if timeout is None else timeout + 1.0)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def dask_client(executor: Executor) -> Any | None:
    """The ``distributed.Client`` behind an executor from :func:`get_executor`, or None."""
    return getattr(executor, "_client", None)


def dashboard_link(executor: Executor) -> str | None:
    """The Dask dashboard URL of an executor from :func:`get_executor`, if it has one."""
    client = dask_client(executor)
    if client is None:
        return None
    try:
        return client.dashboard_link
    except Exception:  # no dashboard, or the scheduler is gone
        return None


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--store``, ``--cluster``, ``--workers`` and ``--resume`` to a subcommand.

    For commands that run sweeps; pass the parsed values on as
    ``ResultsStore(args.store)``, ``get_executor(args.cluster, n_workers=args.workers)``
    and ``run_sweep(..., resume=args.resume)``.
    """
    parser.add_argument(
        "--store",
        default="results/qlwr.sqlite",
        help="results store (SQLite file, created if missing; default: %(default)s)",
    )
    parser.add_argument(
        "--cluster",
        default="local",
        metavar="SPEC",
        help="where to run: 'local' (processes on this machine, default), 'local-cluster' "
        "(Dask on this machine, with dashboard) or a Dask scheduler tcp://HOST:PORT",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local worker processes (default: all cores)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue a sweep already in the store, skipping the chunks it has",
    )
