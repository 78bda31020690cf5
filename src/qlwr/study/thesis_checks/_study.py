"""What a thesis check is: a name, the statement it tests, and the function that runs it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qlwr.study.thesis_checks._budget import CheckBudget


@dataclass(frozen=True)
class Context:
    """Where a study reads and writes, and how much it may spend."""

    out: Path
    """The output folder: ``runs/`` (tables), ``evals/`` (cached runs), ``figures/``."""
    budget: CheckBudget
    log: Callable[[str], None] = print

    @property
    def runs(self) -> Path:
        """The tables' folder (:mod:`qlwr.study.thesis_checks._tables`)."""
        return self.out / "runs"

    @property
    def evals(self) -> Path:
        """Cached runs of controllers."""
        return self.out / "evals"

    @property
    def figures(self) -> Path:
        """The studies' figures."""
        return self.out / "figures"


@dataclass(frozen=True)
class Study:
    """One of the thesis' experiments that the reproduction lacked."""

    name: str
    """The CLI name (``qlwr study NAME``)."""
    section: str
    """The thesis section it tests."""
    statement: str
    """The thesis' words, quoted."""
    hypothesis: str
    """What is tested, written before it ran: the estimand, the direction, the rule."""
    run: Callable[[Context], dict[str, Any]]
    """Measures and judges; returns ``measured`` (plain data) plus the ``verdict``,
    ``reason`` and ``members`` of :func:`~qlwr.study.thesis_checks._measure.verdict_record`."""
    warnings: Callable[[dict[str, Any]], list[str]] | None = None
    """What a reader of the verdict must know from a stored result (e.g. a fit that
    did not converge), shown beside the verdict; None: nothing to say."""
