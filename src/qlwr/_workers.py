"""Worker processes that die with their parent, and folders with one writer.

* :func:`exit_with_parent`: a worker polls its parent's PID once a second and exits
  at once (``os._exit``) when the parent is gone, so a killed ``qlwr`` command
  leaves no worker writing into its folders. Every pool the package starts runs it
  as (part of) its initializer.
* :func:`stop_process_pool`: cancel a pool's pending work and terminate its workers
  at once, for a driver that was interrupted.
* :func:`pool_finish_s`: when a pool's last job ends, from what its busy workers
  have left and the queued jobs' lengths (the ETA of a pool that starts its jobs in
  order, each on the first worker to come free).
* :class:`FolderLock`: an OS file lock (``flock``) on ``FOLDER/.qlwr.lock`` held for as
  long as a command writes into the folder. The OS releases it when the holder
  dies, however it dies; a second writer is refused with the holder's PID.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import signal
import threading
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

LOCK_FILE = ".qlwr.lock"
POLL_S = 1.0


def pool_finish_s(busy: Sequence[float], queued: Iterable[float], workers: int) -> float:
    """Seconds until a pool's last job ends.

    Parameters
    ----------
    busy
        The seconds each running job has left.
    queued
        The seconds of each job not started, in the order the pool starts them: each
        goes to the first worker to come free.
    workers
        The pool's processes (at least as many as ``busy`` are taken).
    """
    free = list(busy) + [0.0] * (max(workers, len(busy)) - len(busy))
    heapq.heapify(free)
    for seconds in queued:
        heapq.heappush(free, heapq.heappop(free) + seconds)
    return max(free, default=0.0)


def exit_with_parent(parent: int | None = None, poll_s: float = POLL_S) -> None:
    """Exit this process within ``poll_s`` seconds of ``parent``'s death (default:
    the current parent)."""
    parent = os.getppid() if parent is None else parent

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(poll_s)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def worker_initializer(parent: int, ignore_sigint: bool = False) -> None:
    """Pool initializer: die with ``parent``; optionally leave Ctrl-C to the parent.

    ``parent`` is the PID of the process that created the pool, passed in
    ``initargs``: a worker that is still starting when its parent dies would otherwise
    take the process it was re-parented to for its parent and never exit.
    """
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent(parent)


def stop_process_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel pending work and terminate the pool's workers without waiting for them."""
    # ProcessPoolExecutor has no public way to stop running work before Python 3.14.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(timeout=5)


class FolderLockedError(RuntimeError):
    """Another live process writes into the folder."""

    def __init__(self, folder: os.PathLike[str] | str, holder: str) -> None:
        self.folder = str(folder)
        self.holder = holder
        super().__init__(
            f"{folder}: in use by another qlwr process ({holder}); wait for it to finish, "
            "stop it, or use another folder"
        )

    def __reduce__(self):
        return (type(self), (self.folder, self.holder))


class FolderLock:
    """Hold ``FOLDER/.qlwr.lock`` while writing into ``folder``.

    Parameters
    ----------
    folder
        The folder (created if missing).
    what
        What holds it, recorded beside the PID for the message a second writer gets.

    Raises
    ------
    FolderLockedError
        If a live process holds the lock; the message names its PID.
    """

    def __init__(self, folder: os.PathLike[str] | str, what: str = "qlwr") -> None:
        import fcntl

        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / LOCK_FILE
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown PID"
            os.close(fd)
            raise FolderLockedError(self.folder, holder) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"PID {os.getpid()}, {what}".encode(), 0)
        self._fd: int | None = fd

    def release(self) -> None:
        """Give the folder up (also done by the OS when the process ends)."""
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, 0)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
