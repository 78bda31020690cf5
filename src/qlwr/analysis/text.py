"""Comparisons and seed lists in words: the cells of a report's tables and a verdict's
reasons."""

from __future__ import annotations

import math
from collections.abc import Iterable

from qlwr.analysis.compare import Comparison
from qlwr.analysis.rules import ALPHA


def _fmt(x: float) -> str:
    return f"{x:,.0f}" if abs(x) >= 100 else f"{x:.3g}"


def seeds_text(seeds: Iterable[int | str]) -> str:
    """Training seeds in words, singular for one.

    Examples
    --------
    >>> seeds_text([1]), seeds_text([1, 3])
    ('seed 1', 'seeds 1, 3')
    """
    names = [str(s) for s in seeds]
    return f"seed{'' if len(names) == 1 else 's'} {', '.join(names)}"


def level_text(level: float) -> str:
    """A confidence level as a percentage: ``95%``, ``98.3%``."""
    return f"{level:.1%}".replace(".0%", "%")


def interval_text(c: Comparison, level: float) -> str:
    """``a - b`` with its estimate and its interval at ``level``, for a verdict's reason."""
    lo, hi = c.interval(level)
    return f"{c.a} - {c.b} {_fmt(c.estimate)} ({level_text(level)} CI {_fmt(lo)} to {_fmt(hi)})"


def comparison_text(
    c: Comparison, unit: str = "", level: float = 1.0 - ALPHA, reason: bool = True
) -> str:
    """One cell of a report table: the difference with its interval, seeds and HR, and
    (with ``reason``) why it cannot be judged."""
    if c.reason is not None and not math.isfinite(c.estimate):
        return f"not judged: {c.reason}"
    lo, hi = c.interval(level)
    text = (
        f"{_signed(c.estimate)}{unit} ({level_text(level)} CI {_signed(lo)} to {_signed(hi)}), "
        f"{c.seeds} seeds"
    )
    if math.isfinite(c.hazard_ratio):
        text += f", HR {c.hazard_ratio:.2f} ({c.hr_low:.2f}-{c.hr_high:.2f})"
    if reason and c.reason is not None:
        text += f"; not judged: {c.reason}"
    return text


def _signed(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:+,.0f}" if abs(x) >= 100 else f"{x:+.3g}"
