"""What a sweep reports while it runs (:class:`Progress`, printed by
:class:`ProgressPrinter`) and when it ends (:class:`SweepSummary`)."""

from __future__ import annotations

import dataclasses
import sys
import time
from typing import Any

import numpy as np


def _fmt_seconds(s: float) -> str:
    s = round(s)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m}:{sec:02d}"


class ProgressPrinter:
    """A ``progress`` callback that prints a line to stderr at most every ``every_s``.

    With a ``label`` the line names it instead of the sweep (a stage's own name).
    """

    def __init__(self, every_s: float = 2.0, stream: Any = None, label: str | None = None) -> None:
        self.every_s = every_s
        self.stream = stream
        self.label = label
        self._last = -float("inf")

    def __call__(self, p: Progress) -> None:
        now = time.monotonic()
        if p.done == p.total or now - self._last >= self.every_s:
            self._last = now
            if self.label is not None:
                p = dataclasses.replace(p, sweep_id=self.label)
            print(p, file=self.stream or sys.stderr, flush=True)


@dataclasses.dataclass(frozen=True)
class Progress:
    """Progress of a sweep, passed to the ``progress`` callback of :func:`run_sweep`."""

    sweep_id: str
    done: int
    """Chunks stored, including those skipped as already done."""
    total: int
    """Chunks in the sweep."""
    skipped: int
    """Chunks already done before this call (resumed)."""
    runs_done: int
    """Runs written by this call."""
    elapsed_s: float
    """Seconds since this call started."""
    runs_per_s: float
    """Runs written per second by this call."""
    eta_s: float
    """Estimated seconds to finish (``inf`` before the first chunk)."""

    def __str__(self) -> str:
        eta = "?" if not np.isfinite(self.eta_s) else _fmt_seconds(self.eta_s)
        chunks = self.done - self.skipped
        if self.runs_done == 0 and chunks > 0:  # chunks that only measure metrics
            per_s = chunks / self.elapsed_s if self.elapsed_s > 0 else 0.0
            rate = f"{per_s:,.2f} chunks/s"
        else:
            rate = f"{self.runs_done} runs, {self.runs_per_s:,.1f} runs/s"
        return f"{self.sweep_id}: {self.done}/{self.total} chunks ({rate}, ETA {eta})"


@dataclasses.dataclass(frozen=True)
class SweepSummary:
    """What :func:`run_sweep` did."""

    sweep_id: str
    total: int
    """Chunks in the sweep."""
    skipped: int
    """Chunks already done before the call."""
    written: int
    """Chunks computed and written by the call."""
    runs_written: int
    elapsed_s: float


__all__ = ["Progress", "ProgressPrinter", "SweepSummary"]
