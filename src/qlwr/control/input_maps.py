"""How an approximating controller measures IR readings: the map applied to each reading
before the query meets the sample points.

The thesis' LWR measures distance in raw IR counts (4.4). The quantiser's levels are
spaced unevenly in counts (thresholds 8, 30 and 100 of 255), so nearest-centroid
boundaries in counts need not follow them. The maps here put a reading on another
scale; the controller maps its sample points (the states' centroids, stored as mean
counts) and every query the same way, and leaves the bump code, the weights and k as
they are:

* ``counts``: the reading itself (the thesis');
* ``log``: ``log(1 + v)``;
* ``distance``: the distance at which a wall straight ahead would give ``v`` under the
  inverse-square response, ``min(ray_length, sqrt(ir_gain / max(v, 0.5)))`` metres
  (a reading of 0.5 counts or less is as far as the rays reach, 2 m by default);
* ``levels``: the quantiser's level coordinate, piecewise linear through
  ``(0, 0), (t_1, 1), ..., (t_m, m), (ir_max, m + 1)`` for the sensor's thresholds
  ``t_1 < ... < t_m`` (with the defaults: (0, 0), (8, 1), (30, 2), (100, 3), (255, 4)).

:func:`_map_reading` is the kernels' version and :meth:`InputMap.apply` its NumPy twin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from qlwr._numba import jit_step

INPUT_MAPS: tuple[str, ...] = ("counts", "log", "distance", "levels")
"""The maps, by name; the index is the kernels' code."""

MAP_COUNTS, MAP_LOG, MAP_DISTANCE, MAP_LEVELS = range(len(INPUT_MAPS))

DISTANCE_FLOOR = 0.5
"""Counts below which the ``distance`` map reads as far as the rays reach."""


@jit_step
def _map_reading(v, i, code, thresholds, gain, length, top):
    """Reading ``v`` of IR sensor ``i`` under map ``code`` (``MAP_*``); ``thresholds``
    is the quantiser's ``(n_ir, m)`` array, ``gain``, ``length`` and ``top`` the IR
    gain, the rays' length and the largest reading."""
    if code == MAP_LOG:
        return math.log1p(max(v, 0.0))
    if code == MAP_DISTANCE:
        return min(length, math.sqrt(gain / max(v, DISTANCE_FLOOR)))
    if code == MAP_LEVELS:
        lo = 0.0
        x = max(v, 0.0)
        m = thresholds.shape[1]
        for k in range(m):
            hi = thresholds[i, k]
            if x <= hi:
                return k + (x - lo) / (hi - lo)
            lo = hi
        return m + (min(x, top) - lo) / (top - lo)
    return v


@dataclass(frozen=True)
class InputMap:
    """A map of the IR readings (see the module docstring).

    Parameters
    ----------
    name
        One of :data:`INPUT_MAPS`.
    ir_gain, ray_length_m, ir_max
        The sensors' gain (m^2), the rays' length (m) and the largest reading, for the
        ``distance`` and ``levels`` maps (:class:`qlwr.sim.sensors.SensorConfig`).

    Examples
    --------
    >>> thresholds = np.array([[8.0, 30.0, 100.0]] * 4)
    >>> InputMap("levels").apply(np.array([[0.0, 8.0, 65.0, 255.0]]), thresholds).tolist()
    [[0.0, 1.0, 2.5, 4.0]]
    """

    name: str = "counts"
    ir_gain: float = 2.0
    ray_length_m: float = 2.0
    ir_max: float = 255.0

    def __post_init__(self) -> None:
        if self.name not in INPUT_MAPS:
            raise ValueError(
                f"input_map: expected one of {', '.join(INPUT_MAPS)}, got {self.name!r}"
            )
        for key in ("ir_gain", "ray_length_m", "ir_max"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"input_map.{key}: expected a finite number > 0, got {value!r}")

    @classmethod
    def for_sensors(cls, name: str, sensors: Any) -> InputMap:
        """The map ``name`` with the gain, ray length and top reading of ``sensors``."""
        return cls(name, sensors.ir_gain, sensors.ray_length_m, sensors.ir_max)

    @property
    def code(self) -> int:
        """The kernels' code (``MAP_*``)."""
        return INPUT_MAPS.index(self.name)

    def apply(self, ir: np.ndarray, thresholds: np.ndarray) -> np.ndarray:
        """The mapped readings, a new array of ``ir``'s shape (rows of ``n_ir`` readings).

        Parameters
        ----------
        ir
            ``(..., n_ir)`` readings in counts.
        thresholds
            The quantiser's ``(n_ir, m)`` thresholds (for ``levels``).

        Returns
        -------
        numpy.ndarray
        """
        v = np.array(ir, dtype=np.float64)
        if self.name == "log":
            # libm's log1p, as the kernels call it (numpy's own can differ in the last bit).
            return np.vectorize(math.log1p, otypes=[np.float64])(np.maximum(v, 0.0))
        if self.name == "distance":
            return np.minimum(
                self.ray_length_m, np.sqrt(self.ir_gain / np.maximum(v, DISTANCE_FLOOR))
            )
        if self.name == "levels":
            # The kernel's arithmetic, segment by segment, so both give the same bits.
            thr = np.asarray(thresholds, dtype=np.float64)
            m = thr.shape[1]
            out = np.empty_like(v)
            for i in range(v.shape[-1]):
                x = np.maximum(v[..., i], 0.0)
                last = thr[i, m - 1] if m else 0.0
                level = m + (np.minimum(x, self.ir_max) - last) / (self.ir_max - last)
                for k in reversed(range(m)):
                    lo = thr[i, k - 1] if k else 0.0
                    level = np.where(x <= thr[i, k], k + (x - lo) / (thr[i, k] - lo), level)
                out[..., i] = level
            return out
        return v

    def to_dict(self) -> dict[str, Any]:
        """The map as JSON-ready values (read back by :meth:`from_dict`)."""
        return {
            "name": self.name,
            "ir_gain": self.ir_gain,
            "ray_length_m": self.ray_length_m,
            "ir_max": self.ir_max,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> InputMap:
        """The map :meth:`to_dict` wrote; ``None`` (a file from before maps): counts."""
        return cls() if data is None else cls(**data)


__all__ = ["INPUT_MAPS", "InputMap"]
