"""Rows in and out of the results store: the checks a run row and a metric pass before
they are written, and the structured arrays runs are read back as."""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from qlwr.sweeps.store_schema import ROW_OPTIONAL, ROW_REQUIRED, RUN_COLUMNS, StoreError


def _check_id(field: str, value: Any) -> None:
    if not isinstance(value, str) or not value or value != value.strip():
        raise StoreError(
            f"{field}: expected a non-empty string without surrounding spaces, got {value!r}"
        )


def _short(values: Sequence[int], limit: int = 8) -> str:
    if len(values) <= limit:
        return str(list(values))
    return f"[{', '.join(map(str, values[: limit // 2]))}, ..., {values[-1]}] ({len(values)})"


def _where(**filters: Any) -> tuple[str, tuple[Any, ...]]:
    parts = [(k, v) for k, v in filters.items() if v is not None]
    if not parts:
        return "", ()
    return " WHERE " + " AND ".join(f"{k} = ?" for k, _ in parts), tuple(v for _, v in parts)


def _metric_value(owner: str, name: Any, value: Any) -> float | None:
    if value is None:
        return None
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise StoreError(f"{owner}: metric {name!r} must be a number, got {value!r}") from None
    return None if math.isnan(out) else out


def _run_values(
    sweep_id: str, condition_id: str, chunk_id: str, row: Mapping[str, Any]
) -> tuple[Any, ...]:
    """Validate one run row and return it as a tuple in :data:`RUN_COLUMNS` order."""
    where = f"chunk {chunk_id}, run {row.get('run_index', '?')}"
    unknown = set(row) - set(ROW_REQUIRED) - set(ROW_OPTIONAL) - {"sweep_id"}
    if unknown:
        raise StoreError(f"{where}: unknown fields {sorted(unknown)}")
    missing = [k for k in ROW_REQUIRED if k not in row]
    if missing:
        raise StoreError(f"{where}: missing fields {missing}")
    if row.get("condition_id", condition_id) != condition_id:
        raise StoreError(f"{where}: condition_id {row['condition_id']!r} != {condition_id!r}")
    if row.get("sweep_id", sweep_id) != sweep_id:
        raise StoreError(f"{where}: sweep_id {row['sweep_id']!r} != {sweep_id!r}")

    def as_int(key: str) -> int:
        try:
            return operator.index(row[key])
        except TypeError:
            raise StoreError(f"{where}: {key} must be an integer, got {row[key]!r}") from None

    def as_float(key: str, *, nullable: bool = False) -> float | None:
        value = row.get(key)
        if value is None and nullable:
            return None
        try:
            out = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise StoreError(f"{where}: {key} must be a number, got {value!r}") from None
        if math.isnan(out):
            if nullable:
                return None
            raise StoreError(f"{where}: {key} is NaN")
        return out

    censored = row.get("censored", 0)
    if censored not in (0, 1) or isinstance(censored, float):
        raise StoreError(f"{where}: censored must be 0 or 1 (or a bool), got {censored!r}")
    censored = int(censored)
    cx = as_float("collision_x", nullable=True)
    cy = as_float("collision_y", nullable=True)
    if censored and (cx is not None or cy is not None):
        raise StoreError(f"{where}: a censored run has no collision position")
    if not censored and (cx is None or cy is None):
        raise StoreError(f"{where}: collision_x and collision_y are required unless censored")
    worker = row.get("worker")
    return (
        sweep_id,
        condition_id,
        as_int("run_index"),
        as_int("start_seed"),
        as_float("x0"),
        as_float("y0"),
        as_float("theta0"),
        as_int("steps"),
        censored,
        cx,
        cy,
        as_float("elapsed_s", nullable=True),
        None if worker is None else str(worker),
        _non_negative(where, "metres", as_float("metres", nullable=True)),
        _non_negative(where, "tail_extent_m", as_float("tail_extent_m", nullable=True)),
        _onset(where, row.get("stall_onset")),
    )


def _onset(where: str, value: Any) -> int | None:
    """``stall_onset``: None (not recorded), 0 (no stall) or the onset step."""
    if value is None:
        return None
    try:
        out = operator.index(value)
    except TypeError:
        raise StoreError(f"{where}: stall_onset must be an integer, got {value!r}") from None
    if out < 0:
        raise StoreError(f"{where}: stall_onset must be >= 0, got {value!r}")
    return out


def _non_negative(where: str, key: str, value: float | None) -> float | None:
    if value is not None and value < 0:
        raise StoreError(f"{where}: {key} must be >= 0, got {value!r}")
    return value


_RUN_FIELD_TYPES: dict[str, Any] = {
    "run_index": np.int64,
    "start_seed": np.int64,
    "steps": np.int64,
    "stall_onset": np.int64,
    "censored": np.bool_,
    **{
        c: np.float64
        for c in (
            *("x0", "y0", "theta0", "collision_x", "collision_y"),
            *("elapsed_s", "metres", "tail_extent_m"),
        )
    },
}
_TEXT_FIELDS = ("sweep_id", "condition_id", "worker")
_NULLABLE_FLOATS = tuple(
    RUN_COLUMNS.index(c)
    for c in ("collision_x", "collision_y", "elapsed_s", "metres", "tail_extent_m")
)
_WORKER = RUN_COLUMNS.index("worker")
_ONSET = RUN_COLUMNS.index("stall_onset")
NO_ONSET = -1
"""``stall_onset`` in a runs array where the store did not record it (NULL)."""


def runs_array(rows: Sequence[tuple[Any, ...]]) -> np.ndarray:
    """Rows in :data:`RUN_COLUMNS` order as the structured array of
    :meth:`ResultsStore.runs` (NULL floats as NaN, a NULL ``worker`` as ``""``)."""
    return _runs_array(rows)


def _runs_array(rows: Sequence[tuple[Any, ...]]) -> np.ndarray:
    """Rows of :data:`RUN_COLUMNS` as a structured numpy array (NULL -> NaN or "")."""
    fields = []
    for i, name in enumerate(RUN_COLUMNS):
        if name in _TEXT_FIELDS:
            width = max([1, *(len(r[i]) for r in rows if r[i] is not None)])
            fields.append((name, f"U{width}"))
        else:
            fields.append((name, _RUN_FIELD_TYPES[name]))
    nan = float("nan")

    def clean(r: tuple[Any, ...]) -> tuple[Any, ...]:
        out = list(r)
        for i in _NULLABLE_FLOATS:
            if out[i] is None:
                out[i] = nan
        out[_WORKER] = out[_WORKER] or ""
        if out[_ONSET] is None:
            out[_ONSET] = NO_ONSET
        return tuple(out)

    return np.array([clean(r) for r in rows], dtype=np.dtype(fields))


__all__ = ["NO_ONSET", "runs_array"]
