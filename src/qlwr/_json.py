"""Canonical JSON, and the differences between two configurations field by field.

Shared by the results store (a sweep's configuration, condition identities) and the
trainer (a resumed run's configuration against the one given), so that both compare
configurations by value and name each differing field the same way.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def canonical_json(value: Any) -> str:
    """Serialise ``value`` as canonical JSON: sorted keys, no spaces, no NaN.

    Two configurations are the same exactly when their canonical JSON is. numpy
    scalars and arrays, paths and dataclasses are converted to plain JSON values.

    Parameters
    ----------
    value
        A JSON-like value (mappings, sequences, strings, numbers, booleans, None).

    Returns
    -------
    str
        The canonical JSON text.
    """
    try:
        return json.dumps(
            value, sort_keys=True, separators=(",", ":"), allow_nan=False, default=_json_default
        )
    except ValueError as exc:  # NaN or infinity
        raise ValueError(f"cannot store {value!r} as JSON: {exc}") from None


def config_differences(stored: Any, given: Any, prefix: str = "") -> list[str]:
    """The fields in which two JSON-like configurations differ, each with both values.

    Nested mappings are compared field by field (``"a.b: stored 1, given 2"``); any
    other value is compared whole, through its canonical JSON, so ``(1, 2)`` and
    ``[1, 2]`` are the same.

    Parameters
    ----------
    stored, given
        The two configurations (mappings of JSON-like values).
    prefix
        Prepended to every field name (used for nested mappings).

    Returns
    -------
    list of str
        ``"FIELD: stored X, given Y"`` per differing field, in sorted field order;
        ``"FIELD: missing"`` on the side that lacks it. Empty if they are the same.

    Examples
    --------
    >>> config_differences({"runs": 300, "seeds": [0, 1]}, {"runs": 60, "seeds": (0, 1)})
    ['runs: stored 300, given 60']
    """
    if not (isinstance(stored, Mapping) and isinstance(given, Mapping)):
        if canonical_json(stored) == canonical_json(given):
            return []
        return [f"{prefix or 'configuration'}: stored {_shown(stored)}, given {_shown(given)}"]
    out: list[str] = []
    for key in sorted(set(stored) | set(given), key=str):
        name = f"{prefix}.{key}" if prefix else str(key)
        if key not in stored:
            out.append(f"{name}: stored missing, given {_shown(given[key])}")
        elif key not in given:
            out.append(f"{name}: stored {_shown(stored[key])}, given missing")
        else:
            out.extend(config_differences(stored[key], given[key], name))
    return out


def _shown(value: Any) -> str:
    """A configuration value as written in a message: JSON, long lists shortened."""
    text = canonical_json(value)
    return text if len(text) <= 120 else text[:100] + f"... ({len(text)} characters)"


__all__ = ["canonical_json", "config_differences"]
