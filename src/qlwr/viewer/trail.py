"""The robot's trail: its last positions in one array, for drawing."""

from __future__ import annotations

import numpy as np


class Trail:
    """The last ``capacity`` robot positions, kept in one array for drawing."""

    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self._buf = np.empty((2 * capacity, 2))
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        """Forget every position."""
        self._n = 0

    def extend(self, xy: np.ndarray) -> None:
        """Append positions ``(N, 2)`` (or one ``(2,)``), dropping the oldest beyond
        ``capacity``."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)[-self.capacity :]
        if self._n + len(xy) > len(self._buf):
            keep = self.capacity - len(xy)
            self._buf[:keep] = self._buf[self._n - keep : self._n]
            self._n = keep
        self._buf[self._n : self._n + len(xy)] = xy
        self._n += len(xy)

    def array(self) -> np.ndarray:
        """The positions, oldest first, as an ``(N, 2)`` view."""
        return self._buf[max(0, self._n - self.capacity) : self._n]
