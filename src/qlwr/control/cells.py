"""Candidate rows per reading cell: the LWR controllers' neighbour search without a scan.

An LWR controller with the bump code as its group column (the thesis' infinite
feature weighting) looks for the ``k`` nearest sample points of the query's group on
every step. A brute-force scan reads every point of the group (about 250 for a
thesis-scale table). Here the IR readings' range is cut into cells, one bin per
reading, and each cell keeps, once per controller, the rows that can be among the
``k`` nearest of *any* query inside it; the search then reads only those (about 35 on
average along a drive, BENCHMARKS.md).

Exactness. For a cell (a box ``B`` in the standardised query space) and each point
``p`` of a group, ``near(p)`` is the squared distance from ``p`` to the box and
``far(p)`` to the box's farthest corner. Any query in ``B`` has at least ``k`` points
within ``U``, the ``k``-th smallest ``far``, so none of its ``k`` nearest can have
``near(p) > U``: the cell lists every ``p`` with ``near(p) <= U (1 + 1e-9)`` (the
margin covers the rounding of the sums). The listed search computes each squared
distance with the same operations in the same order as the scan and ranks equal
distances by row, so it finds the same neighbours and distances, bit for bit. A cell
lists its rows nearest its centre first: the running ``k`` nearest then fill early
and later rows rarely enter them, which keeps the search's branches predictable (half
the time of rows in ascending order). A query is inside its cell's box in floating point too:
the readings and the cell edges go through the same standardisation
``(v - mean) / scale``, whose rounding is monotone. Readings outside
``0 .. READING_MAX`` (or not a number) have no cell; the controller then scans.

Layout (:class:`CellLists`): ``edges`` are the bin edges in reading counts (the same
for every reading); bin ``b`` holds the readings ``v`` with
``edges[b] < v <= edges[b + 1]`` (the first bin also ``v = edges[0]``); cell
``sum_i b_i * n_bins**i`` of group ``j`` lists ``rows[starts[j * n_cells + c] :
starts[j * n_cells + c + 1]]``, rows relative to the group's first row.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from qlwr._numba import jit, jit_inline
from qlwr.approx._kernels import _insert_ranked
from qlwr.sim.sensors import SensorConfig

READING_MAX = SensorConfig().ir_max
"""The largest IR reading the cells cover (the 8-bit ADC's 255)."""

EDGE_SETS: tuple[tuple[float, ...], ...] = (
    (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 192.0, READING_MAX),
    (0.0, 2.0, 8.0, 32.0, 64.0, 128.0, READING_MAX),
    (0.0, 4.0, 32.0, 128.0, READING_MAX),
    (0.0, 16.0, 128.0, READING_MAX),
)
"""Bin edges from fine to coarse: octaves of the reading (an IR reading falls as the
inverse square of the distance), the top octave halved. A controller takes the finest
set with at most :data:`MAX_CELLS` cells per group."""

MAX_CELLS = 10_000
"""Cells per group at most (10 bins for 4 IR readings)."""

MARGIN = 1e-9
"""Relative margin of the candidate test over the rounding of its sums."""


class CellLists(NamedTuple):
    """Candidate rows per reading cell and group (see the module docstring)."""

    edges: np.ndarray
    """``(n_bins + 1,)`` float64: bin edges in reading counts; empty for no cells."""
    starts: np.ndarray
    """``(n_groups * n_cells + 1,)`` int64: where each cell's rows start."""
    rows: np.ndarray
    """int32: the candidate rows of every cell, nearest the cell's centre first."""


def no_cells() -> CellLists:
    """The placeholder of a controller that scans (no cells)."""
    return CellLists(np.zeros(0), np.zeros(1, dtype=np.int64), np.zeros(0, dtype=np.int32))


@jit_inline
def _reading_cell(obs, n_ir, edges):
    """The cell of the IR readings ``obs[:n_ir]``, or -1 when one is outside the edges
    (or not a number)."""
    n_bins = edges.shape[0] - 1
    lo = edges[0]
    hi = edges[n_bins]
    cell = 0
    place = 1
    for i in range(n_ir):
        v = obs[i]
        if not (v >= lo and v <= hi):
            return -1
        b = 0
        for e in range(1, n_bins):
            if v > edges[e]:
                b += 1
        cell += b * place
        place *= n_bins
    return cell


@jit
def _interval_d2(X, lo, hi, out_near, out_far, out_centre):
    """Per reading ``a``, bin ``b`` and row ``i`` of ``X``: the squared distance from
    ``X[i, a]`` to the bin's interval ``[lo[a, b], hi[a, b]]``, to its farther end and
    to its centre, into ``out_*[a, b, i]``."""
    for a in range(lo.shape[0]):
        for b in range(lo.shape[1]):
            blo = lo[a, b]
            bhi = hi[a, b]
            mid = 0.5 * (blo + bhi)
            for i in range(X.shape[0]):
                x = X[i, a]
                dn = 0.0
                if x < blo:
                    dn = blo - x
                elif x > bhi:
                    dn = x - bhi
                df = max(abs(x - blo), abs(x - bhi))
                dc = x - mid
                out_near[a, b, i] = dn * dn
                out_far[a, b, i] = df * df
                out_centre[a, b, i] = dc * dc


@jit
def _cell_rows(X, offsets, n_ir, box_lo, box_hi, k, bounds, starts, rows, fill):
    """Count (``fill`` False: into ``starts[1:]``, each cell's bound into ``bounds``)
    or write (into ``rows``, nearest the box's centre first) every cell's candidate
    rows; see the module docstring.

    A row's squared distance to a cell's box (and to its farthest corner, and its
    centre) is the sum over the readings of its distance to the bins' intervals, in
    reading order."""
    n_bins = box_lo.shape[1]
    n_cells = n_bins**n_ir
    n_groups = offsets.shape[0] - 1
    bins = np.zeros(n_ir, dtype=np.int64)
    pos = 0
    for g in range(n_groups):
        lo = offsets[g]
        n = offsets[g + 1] - lo
        m = min(k, n)
        Xg = X[lo : lo + n]
        near_a = np.empty((n_ir, n_bins, n))
        far_a = np.empty((n_ir, n_bins, n))
        centre_a = np.empty((n_ir, n_bins, n))
        _interval_d2(Xg, box_lo, box_hi, near_a, far_a, centre_a)
        near = np.empty(n)
        far = np.empty(n)
        centre = np.empty(n)
        worst = np.empty(max(m, 1))
        worst_rows = np.zeros(max(m, 1), dtype=np.int64)
        for cell in range(n_cells):
            c = cell
            for a in range(n_ir):
                bins[a] = c % n_bins
                c //= n_bins
            near[:] = 0.0
            for a in range(n_ir):
                near_ab = near_a[a, bins[a]]
                for i in range(n):
                    near[i] += near_ab[i]
            at = g * n_cells + cell
            if not fill:
                far[:] = 0.0
                for a in range(n_ir):
                    far_ab = far_a[a, bins[a]]
                    for i in range(n):
                        far[i] += far_ab[i]
                for j in range(m):  # the m smallest far distances, ascending
                    worst[j] = np.inf
                for i in range(n):
                    if m > 0 and far[i] < worst[m - 1]:
                        _insert_ranked(far[i], i, m - 1, worst_rows, worst)
                bounds[at] = worst[m - 1] * (1.0 + MARGIN) if m > 0 else -1.0
            bound = bounds[at]
            count = 0
            for i in range(n):
                if near[i] <= bound:
                    if fill:
                        rows[pos + count] = i
                    count += 1
            if fill:  # nearest the box's centre first, ties by row
                listed = rows[pos : pos + count].copy()
                for c in range(count):
                    s = 0.0
                    for a in range(n_ir):
                        s += centre_a[a, bins[a], listed[c]]
                    centre[c] = s
                order = np.argsort(centre[:count], kind="mergesort")
                for c in range(count):
                    rows[pos + c] = listed[order[c]]
            else:
                starts[at + 1] = count
            pos += count


def edges_for(n_ir: int) -> np.ndarray | None:
    """The finest of :data:`EDGE_SETS` with at most :data:`MAX_CELLS` cells, or None."""
    for edges in EDGE_SETS:
        if (len(edges) - 1) ** n_ir <= MAX_CELLS:
            return np.array(edges, dtype=np.float64)
    return None


def cell_lists(
    X: np.ndarray,
    offsets: np.ndarray,
    n_ir: int,
    mean: np.ndarray,
    scale: np.ndarray,
    k: int,
    edges: np.ndarray | None = None,
) -> CellLists:
    """Candidate rows per reading cell for grouped sample points.

    Parameters
    ----------
    X
        ``(n, n_ir + 1)`` standardised sample points, group after group (the IR
        readings, then the group column).
    offsets
        ``(n_groups + 1,)``: group ``j`` owns rows ``offsets[j]:offsets[j + 1]``.
    n_ir
        IR readings (the columns the cells cut).
    mean, scale
        The standardisation of the queries (``(v - mean) / scale``).
    k
        Neighbours per query.
    edges
        Bin edges in reading counts (default: :func:`edges_for`).

    Returns
    -------
    CellLists
        The lists, or :func:`no_cells` when the readings need too many cells or a
        scale is not positive and finite.
    """
    edges = edges_for(n_ir) if edges is None else np.asarray(edges, dtype=np.float64)
    scale = np.asarray(scale, dtype=np.float64)[:n_ir]
    mean = np.asarray(mean, dtype=np.float64)[:n_ir]
    if edges is None or not (np.isfinite(scale).all() and (scale > 0).all()):
        return no_cells()
    # the box of bin b along reading a, standardised as the queries are
    box_lo = (edges[None, :-1] - mean[:, None]) / scale[:, None]
    box_hi = (edges[None, 1:] - mean[:, None]) / scale[:, None]
    X = np.ascontiguousarray(X, dtype=np.float64)
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    n_cells = (edges.shape[0] - 1) ** n_ir
    n_lists = (offsets.shape[0] - 1) * n_cells
    bounds = np.zeros(n_lists)
    starts = np.zeros(n_lists + 1, dtype=np.int64)
    rows = np.zeros(0, dtype=np.int32)
    _cell_rows(X, offsets, n_ir, box_lo, box_hi, int(k), bounds, starts, rows, False)
    np.cumsum(starts, out=starts)
    rows = np.zeros(int(starts[-1]), dtype=np.int32)
    _cell_rows(X, offsets, n_ir, box_lo, box_hi, int(k), bounds, starts, rows, True)
    return CellLists(edges, starts, rows)
