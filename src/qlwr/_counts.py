"""Whole counts as people type them (``650_000_000``, ``650M``, ``6.5e8``), for options."""

from __future__ import annotations

import argparse
import re

_SUFFIXES = {"k": 10**3, "m": 10**6, "g": 10**9, "b": 10**9}
_COUNT = re.compile(r"^\s*([0-9][0-9_]*(?:\.[0-9_]*)?(?:e[0-9]+)?)\s*([kmgb]?)\s*$", re.I)


def parse_count(text: str) -> int:
    """A step count such as ``650_000_000``, ``650,000,000``, ``650M`` or ``6.5e8``.

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not a whole number.

    Examples
    --------
    >>> parse_count("650M"), parse_count("6.5e8"), parse_count("200_000")
    (650000000, 650000000, 200000)
    """
    m = _COUNT.match(str(text).replace(",", "_"))
    if not m:
        raise argparse.ArgumentTypeError(
            f"expected a whole number such as 650_000_000, 650M or 6.5e8, got {text!r}"
        )
    value = float(m.group(1).replace("_", "")) * _SUFFIXES.get(m.group(2).lower(), 1)
    if value != int(value):
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(value)


__all__ = ["parse_count"]
