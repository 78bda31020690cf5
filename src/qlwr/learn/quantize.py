"""Coarse quantisation of the sensor readings into the discrete states of the Q-table.

Each IR reading falls into one of ``L = len(thresholds) + 1`` levels. With the default
thresholds ``(8, 30, 100)`` the levels are::

    level 0: 0 <= v <= 8        nothing within about half a metre (thesis 5.2: "0 to 8")
    level 1: 8 < v <= 30        a wall at roughly 25 to 50 cm
    level 2: 30 < v <= 100      a wall at roughly 14 to 25 cm
    level 3: 100 < v <= 255     a wall closer than about 14 cm

(distances from the IR calibration in :mod:`qlwr.sim.sensors`: 195 at 10 cm, 49 at
20 cm, 12 at 40 cm). The level of sensor ``i`` is the number of its thresholds that the
reading exceeds, so a reading equal to a threshold belongs to the lower level.

The bump switches add a bump code ``b``: with ``bump="any"`` (the thesis' single
bump state) ``b`` is 1 when any switch is pressed and 0 otherwise; with
``bump="each"`` it is the bit pattern ``sum_j pressed_j * 2**j`` of the switches.

State index (the row of the Q-table)::

    state = sum_i level_i * L**i  +  L**n_ir * b

so sensor 0 (front left) is the fastest-varying digit. With the defaults (4 IR sensors,
4 levels, ``bump="any"``) there are ``4**4 * 2 = 512`` states; states 0..255 are
unbumped and 256..511 bumped. :meth:`Quantizer.decode` inverts the index.

In the nearest-centroid mode (``points``, for iterated vector quantisation,
:mod:`qlwr.learn.iterated_vq`) the bump code is found the same way, but the IR
readings go to the state of that code whose point is nearest: the states become the
Voronoi cells of the points, and the state indices keep their meaning as rows of
the Q-table.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from qlwr._numba import jit_inline, jit_step

BUMP_MODES: tuple[str, ...] = ("any", "each")
"""How the switches enter the state: one bit for any press, or one bit per switch."""

_PRESSED = 0.5  # a switch reads 0 or 1; anything above this counts as pressed


class QuantizerArrays(NamedTuple):
    """A quantiser as the one value the kernels read (:meth:`Quantizer.kernel_args`).

    ``thresholds`` is ``(n_ir, n_levels - 1)``, ascending along each row; ``points``
    is ``(0, n_ir)`` for the grid of levels, or ``(n_states, n_ir)`` in the
    nearest-centroid mode (a row of NaN: the state has no point); ``bump_each``
    selects one bit per switch instead of one bit for any switch.
    """

    thresholds: np.ndarray
    points: np.ndarray
    n_levels: int
    bump_each: bool


@jit_step
def _grid_state(obs, thresholds, n_levels, bump_each):
    """State of one observation (IR readings then switch states) on the grid of levels."""
    n_ir = thresholds.shape[0]
    n_thr = thresholds.shape[1]
    state = 0
    place = 1
    for i in range(n_ir):
        v = obs[i]
        level = 0
        for k in range(n_thr):
            if v > thresholds[i, k]:
                level += 1
        state += level * place
        place *= n_levels
    code = 0
    for j in range(obs.shape[0] - n_ir):
        if obs[n_ir + j] > _PRESSED:
            if bump_each:
                code |= 1 << j
            else:
                code = 1
                break
    return state + place * code


@jit_step
def _nearest_state(obs, points, grid_state, n_ir_states):
    """The state whose point is nearest to the IR readings (squared Euclidean distance,
    lowest index on ties) among the states of ``grid_state``'s bump code; the grid
    state itself when no state of that code has a point."""
    # A plain scan: an early exit from the distance sum once it exceeds the best so
    # far measured six times slower here (its branches mispredict).
    n_ir = points.shape[1]
    lo = grid_state // n_ir_states * n_ir_states
    best = -1
    best_d = np.inf
    for s in range(lo, lo + n_ir_states):
        if np.isnan(points[s, 0]):
            continue
        d = 0.0
        for i in range(n_ir):
            diff = obs[i] - points[s, i]
            d += diff * diff
        if d < best_d:
            best_d = d
            best = s
    return grid_state if best < 0 else best


@jit_inline
def _state_of(obs, quant):
    """State index of one observation under the quantiser ``quant`` (a
    :class:`QuantizerArrays`)."""
    s = _grid_state(obs, quant.thresholds, quant.n_levels, quant.bump_each)
    if quant.points.shape[0] == 0:
        return s
    return _nearest_state(obs, quant.points, s, quant.n_levels ** quant.thresholds.shape[0])


@jit_step
def _states_of(obs, quant, out):
    """Fill ``out[m]`` with the state of row ``m`` of ``obs``."""
    for m in range(obs.shape[0]):
        out[m] = _state_of(obs[m], quant)


MAX_STATES = 2_000_000
"""The most discrete states: the Q-table, centroids and visits are per state."""


@dataclass(frozen=True)
class Quantizer:
    """Maps an observation (IR readings, then bump switches) to a discrete state.

    Parameters
    ----------
    thresholds
        Upper bounds (inclusive) of every level but the top one, ascending. Either one
        sequence shared by all IR sensors, or one sequence per sensor (all of the same
        length). The number of levels is ``len(thresholds) + 1``.
    n_ir
        Number of IR readings at the start of the observation.
    n_bump
        Number of bump switches after the IR readings.
    bump
        ``"any"``: one bump bit, set when any switch is pressed (the thesis);
        ``"each"``: one bit per switch.
    ir_max
        Largest possible IR reading (the top of the top level), used for bin centres.
    points
        ``None`` (the default): the grid of levels above. Otherwise the
        nearest-centroid mode of iterated vector quantisation (thesis 6.2): an
        ``(n_states, n_ir)`` array of one point per state (a row of NaN for a state
        without one), and an observation belongs to the state of the nearest point
        (squared Euclidean distance over the IR readings, lowest index on ties) among
        the states of its bump code, i.e. to that point's Voronoi cell; to its grid
        state when no state of its bump code has a point. Not part of equality.

    Examples
    --------
    >>> q = Quantizer()
    >>> q.n_states
    512
    >>> q.encode([0, 9, 31, 200, 0, 0, 0, 0])
    228
    >>> q.decode(228)
    ((0, 1, 2, 3), 0)
    """

    thresholds: Sequence[float] | Sequence[Sequence[float]] = (8.0, 30.0, 100.0)
    n_ir: int = 4
    n_bump: int = 4
    bump: str = "any"
    ir_max: float = 255.0
    points: np.ndarray | None = field(default=None, repr=False, compare=False)
    table: np.ndarray = field(init=False, repr=False, compare=False)
    _points: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.n_ir < 1:
            raise ValueError(f"Quantizer.n_ir: expected >= 1, got {self.n_ir}")
        if self.n_bump < 0:
            raise ValueError(f"Quantizer.n_bump: expected >= 0, got {self.n_bump}")
        if self.bump not in BUMP_MODES:
            raise ValueError(f"Quantizer.bump: expected one of {BUMP_MODES}, got {self.bump!r}")
        table = np.asarray(self.thresholds, dtype=np.float64)
        if table.ndim == 1:
            table = np.tile(table, (self.n_ir, 1))
        if table.ndim != 2 or table.shape[0] != self.n_ir or table.shape[1] < 1:
            raise ValueError(
                "Quantizer.thresholds: expected one ascending sequence of >= 1 numbers, or one "
                f"such sequence per IR sensor ({self.n_ir}); got shape {table.shape}"
            )
        if not np.isfinite(table).all() or (np.diff(table, axis=1) <= 0).any():
            raise ValueError(
                f"Quantizer.thresholds: expected finite, strictly ascending values, got "
                f"{table.tolist()}"
            )
        if not (np.isfinite(self.ir_max) and self.ir_max > table.max()):
            raise ValueError(
                f"Quantizer.ir_max: expected a number above the largest threshold "
                f"({table.max()}), got {self.ir_max!r}"
            )
        codes = 1 if self.n_bump == 0 else (2**self.n_bump if self.bump == "each" else 2)
        n_states = (table.shape[1] + 1) ** self.n_ir * codes
        if n_states > MAX_STATES:
            raise ValueError(
                f"Quantizer: {table.shape[1] + 1} levels of {self.n_ir} IR sensors "
                f"with {codes} bump codes make {n_states:,} states; expected at most "
                f"{MAX_STATES:,}"
            )
        # Store plain tuples so the dataclass stays hashable and JSON-friendly.
        shared = bool((table == table[0]).all())
        thr = tuple(float(v) for v in table[0]) if shared else tuple(map(tuple, table.tolist()))
        object.__setattr__(self, "thresholds", thr)
        table = np.ascontiguousarray(table)
        table.setflags(write=False)
        object.__setattr__(self, "table", table)
        if self.points is None:
            pts = np.zeros((0, self.n_ir))
        else:
            pts = np.array(self.points, dtype=np.float64, order="C", copy=True)
            if pts.shape != (self.n_states, self.n_ir):
                raise ValueError(
                    f"Quantizer.points: expected shape ({self.n_states}, {self.n_ir}) (one point "
                    f"per state), got {pts.shape}"
                )
            nan = np.isnan(pts)
            if (nan.any(axis=1) & ~nan.all(axis=1)).any() or np.isinf(pts).any():
                raise ValueError(
                    "Quantizer.points: expected rows of finite numbers, or rows all NaN for "
                    "states without a point"
                )
            object.__setattr__(self, "points", pts)
        # Read-only in both modes, so that every kernel compiles once for both.
        pts.setflags(write=False)
        object.__setattr__(self, "_points", pts)

    @property
    def n_levels(self) -> int:
        """Number of levels per IR sensor."""
        return self.table.shape[1] + 1

    @property
    def n_bump_codes(self) -> int:
        """Number of distinct bump codes (2 for ``"any"``, ``2**n_bump`` for ``"each"``)."""
        if self.n_bump == 0:
            return 1
        return 2**self.n_bump if self.bump == "each" else 2

    @property
    def n_ir_states(self) -> int:
        """Number of IR level combinations, ``n_levels ** n_ir``."""
        return self.n_levels**self.n_ir

    @property
    def n_states(self) -> int:
        """Number of discrete states (rows of the Q-table)."""
        return self.n_ir_states * self.n_bump_codes

    @property
    def n_obs(self) -> int:
        """Length of the observation vector this quantiser reads."""
        return self.n_ir + self.n_bump

    @property
    def bump_each(self) -> bool:
        """Whether every switch has its own bit (the kernel flag)."""
        return self.bump == "each"

    @property
    def nearest(self) -> bool:
        """Whether states are the Voronoi cells of :attr:`points` (not the grid)."""
        return self.points is not None

    def with_points(self, points: np.ndarray | None) -> Quantizer:
        """The same quantiser in the nearest-centroid mode of ``points`` (``None``: the
        grid)."""
        return replace(self, points=points)

    def kernel_args(self) -> QuantizerArrays:
        """The quantiser as the kernels read it (:func:`_state_of`)."""
        return QuantizerArrays(self.table, self._points, self.n_levels, self.bump_each)

    def encode(self, obs) -> int | np.ndarray:
        """State index of one observation, or of every row of a 2-D array."""
        x = np.asarray(obs, dtype=np.float64)
        if x.shape[-1] != self.n_obs or x.ndim not in (1, 2):
            raise ValueError(
                f"obs: expected shape ({self.n_obs},) or (n, {self.n_obs}), got {x.shape}"
            )
        if x.ndim == 1:
            return int(_state_of(np.ascontiguousarray(x), self.kernel_args()))
        out = np.empty(x.shape[0], dtype=np.int64)
        _states_of(np.ascontiguousarray(x), self.kernel_args(), out)
        return out

    def decode(self, state: int) -> tuple[tuple[int, ...], int]:
        """The IR levels (one per sensor) and the bump code of ``state``."""
        s = int(state)
        if not 0 <= s < self.n_states:
            raise ValueError(f"state: expected an integer in 0..{self.n_states - 1}, got {state}")
        code, rest = divmod(s, self.n_ir_states)
        levels = []
        for _ in range(self.n_ir):
            rest, level = divmod(rest, self.n_levels)
            levels.append(level)
        return tuple(levels), code

    def levels(self) -> np.ndarray:
        """IR levels of every state, ``(n_states, n_ir)`` int64."""
        s = np.arange(self.n_states)
        ir = s % self.n_ir_states
        return np.stack([(ir // self.n_levels**i) % self.n_levels for i in range(self.n_ir)], 1)

    def bump_codes(self) -> np.ndarray:
        """Bump code of every state, ``(n_states,)`` int64."""
        return np.arange(self.n_states) // self.n_ir_states

    def level_edges(self) -> np.ndarray:
        """Edges of every sensor's levels, ``(n_ir, n_levels + 1)``: 0, thresholds, ir_max."""
        lo = np.zeros((self.n_ir, 1))
        hi = np.full((self.n_ir, 1), self.ir_max)
        return np.hstack([lo, self.table, hi])

    def bin_centres(self) -> np.ndarray:
        """Centre of every state's IR cell, ``(n_states, n_ir)``: the naive sample point
        the thesis replaced by centroids (e.g. 4 for the level 0..8)."""
        edges = self.level_edges()
        mid = 0.5 * (edges[:, :-1] + edges[:, 1:])  # (n_ir, n_levels)
        lv = self.levels()
        return np.stack([mid[i, lv[:, i]] for i in range(self.n_ir)], 1)

    def to_dict(self) -> dict:
        """The parameters as plain data (for run metadata); in the nearest-centroid
        mode also ``points``, one list per state (``None`` for a state without one)."""
        out = {
            "thresholds": [list(t) if isinstance(t, tuple) else t for t in self.thresholds],
            "n_ir": self.n_ir,
            "n_bump": self.n_bump,
            "bump": self.bump,
            "ir_max": self.ir_max,
        }
        if self.points is not None:
            out["points"] = [None if np.isnan(r[0]) else r.tolist() for r in self.points]
        return out

    @classmethod
    def from_dict(cls, data: dict) -> Quantizer:
        """Rebuild a quantiser from :meth:`to_dict` output."""
        thr = data["thresholds"]
        thr = tuple(tuple(t) if isinstance(t, list) else t for t in thr)
        n_ir = int(data["n_ir"])
        points = None
        if data.get("points") is not None:
            nan = [np.nan] * n_ir
            points = np.array([nan if r is None else r for r in data["points"]], dtype=float)
        return cls(thr, n_ir, int(data["n_bump"]), data["bump"], data["ir_max"], points)
