"""numba kernels of the sample-point regressors: neighbours, weights, local fits.

Every kernel takes arrays, scalars and the packed arguments below, allocates at
most small scratch arrays (``O(n + k + d^2)`` floats per query) and can be called
from other numba code (the controllers call the one-query kernels directly).
:mod:`qlwr.approx.lwr`, :mod:`qlwr.approx.knn` and :mod:`qlwr.approx.kernel_regression`
wrap and validate them. Their plain-NumPy twins live in ``tests/reference/approx.py``;
the tests compare the two bit for bit, except the degree-1 solve (hand-written
Cholesky here, ``np.linalg`` there), which agrees to rounding.

Speed (n = 500, d = 5, k = 10): the squared distances are computed feature-outer
into a scratch buffer (vectorisable across rows of a C-ordered ``X``), then a
partial insertion sort keeps the k nearest; one degree-0 query takes a few
microseconds, about half of it neighbour selection. The controllers search
column-major instead (:func:`_knn_indices_cols`, ``X`` transposed, a group column
skipped), the same neighbours bit for bit in about 60% of the time.

Conventions shared by every kernel:

* ``X`` is a ``(n, d)`` float64 array of sample points (already standardised, see
  :func:`_standardise`), ``Y`` a ``(n, n_outputs)`` float64 array of their targets,
  ``query`` a ``(d,)`` float64 point, ``out`` a ``(n_outputs,)`` float64 array the
  prediction is written into. ``Q`` and batch ``out`` are ``(n_queries, d)`` and
  ``(n_queries, n_outputs)``. Callers guarantee ``n >= 1`` and ``k >= 1``; ``k`` is
  clipped to ``n``.
* Distances are Euclidean; the squared distance is summed feature by feature in
  order. Neighbours are sorted by distance, ties broken by the lower row index.
* A query closer than :data:`ZERO_DISTANCE` to a sample point returns that point's
  target exactly (the mean if several coincide); no weight is evaluated then.
* Weights are computed relative to the nearest neighbour, which always gets weight
  one for the inverse-distance and Gaussian kernels, so they cannot overflow or all
  underflow. Only the tricube kernel (or a user callable) can give all-zero weights;
  the prediction is then the mean of the neighbours tied at the nearest distance.
* Kernel ids: :data:`KERNEL_INVERSE_DISTANCE` (``param`` is the power ``n`` of
  ``w = 1/d^n``), :data:`KERNEL_GAUSSIAN` (``param`` is the bandwidth ``h`` of
  ``w = exp(-(d/h)^2/2)``), :data:`KERNEL_TRICUBE` (``param`` is the bandwidth, or
  a value ``<= 0`` to use ``1.0001`` times the distance to the k-th neighbour).

Grouped sample points (the bump flag with infinite feature weighting) are stored
sorted by group: group ``j`` owns rows ``offsets[j]:offsets[j + 1]`` of ``X`` and
``Y``, ``groups[j]`` is its value in column ``group_col``. A query whose group value
matches no group uses ``X_fallback`` (``X`` with column ``group_col`` zeroed) and
its own group value zeroed, i.e. all points with that column ignored.

Packed arguments (``typing.NamedTuple`` s, which numba passes by value and keeps in
its on-disk cache, as the simulator's :mod:`qlwr.sim.packed`):

* :class:`LWRSettings`: neighbours, kernel and its parameter, degree, ridge; built
  once per estimator call (a controller unpacks it from its parameter vector);
* :class:`NeighbourScratch`: the work arrays of one query (views of a robot's work
  arrays, or allocated once per batch);
* :class:`ColumnPoints`: sample points with their transpose (column-major search);
* :class:`GroupedPoints`: sample points sorted by group.

Packing changes no arithmetic: the kernels read the same values they were given one
by one before.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from qlwr._numba import jit, jit_inline, jit_step

ZERO_DISTANCE = 1e-12
"""A query nearer than this to a sample point reproduces the point's value exactly."""

KERNEL_INVERSE_DISTANCE = 0
KERNEL_GAUSSIAN = 1
KERNEL_TRICUBE = 2

TRICUBE_STRETCH = 1.0001
"""Automatic tricube bandwidth, as a multiple of the distance to the k-th neighbour."""

SINGULAR_PIVOT = 1e-14
"""A Cholesky pivot below this fraction of its diagonal entry counts as singular."""

FLAT_VARIANCE = float(np.finfo(np.float64).eps)
"""A local linear fit's weighted variance along a coordinate counts as zero at or below
this fraction of the squared weighted mean offset of the neighbours from the nearest
one: a spread of at most ``sqrt(eps)``, about 1.5e-8, of it (see :func:`_local_linear`)."""


# --------------------------------------------------------------------------- packed arguments
class LWRSettings(NamedTuple):
    """How an LWR query combines its neighbours; the scalars every LWR kernel reads.

    Build it with Python ``int`` and ``float`` values (as :func:`lwr_settings`
    does), so that every caller shares one compiled type. The controllers' k-NN
    mean reads ``k`` only and their Nadaraya-Watson regression ``kernel_id`` and
    ``param``.
    """

    k: int
    """Neighbours (``>= 1``); the kernels clip it to the number of sample points."""
    kernel_id: int
    """Weighting kernel (``KERNEL_*``; -1 for weights a caller computed itself)."""
    param: float
    """The kernel's parameter: the power or the bandwidth (see the module docstring)."""
    degree: int
    """0: weighted mean; 1: local linear fit."""
    ridge: float
    """Relative ridge of the local linear fit (see :func:`_local_linear`)."""


def lwr_settings(
    k: int, kernel_id: int, param: float, degree: int = 0, ridge: float = 0.0
) -> LWRSettings:
    """An :class:`LWRSettings` of Python scalars (one compiled type for every caller).

    Parameters
    ----------
    k
        Neighbours.
    kernel_id
        Weighting kernel (``KERNEL_*``, -1 for precomputed weights).
    param
        The kernel's power or bandwidth.
    degree
        0 (weighted mean) or 1 (local linear fit).
    ridge
        Relative ridge of the local linear fit.

    Returns
    -------
    LWRSettings
        The settings, ``int`` and ``float`` fields.
    """
    return LWRSettings(int(k), int(kernel_id), float(param), int(degree), float(ridge))


class NeighbourScratch(NamedTuple):
    """The work arrays of one neighbour query, owned by its caller (a robot, a batch)."""

    idx: np.ndarray
    """``(>= k,)`` int64: the neighbours' rows, nearest first."""
    dist: np.ndarray
    """``(>= k,)`` float64: their distances."""
    w: np.ndarray
    """``(>= k,)`` float64: their weights."""
    d2s: np.ndarray
    """float64, one squared distance per searched sample point (the column-major
    search, :func:`_knn_indices_cols`); unused, and may be empty, elsewhere."""


def new_scratch(k: int, n: int = 0) -> NeighbourScratch:
    """Fresh :class:`NeighbourScratch` for ``k`` neighbours among ``n`` sample points.

    Parameters
    ----------
    k
        Neighbours (length of ``idx``, ``dist`` and ``w``).
    n
        Sample points searched column-major (length of ``d2s``).

    Returns
    -------
    NeighbourScratch
        Zeroed arrays.
    """
    k = max(int(k), 1)
    return NeighbourScratch(
        np.zeros(k, dtype=np.int64), np.zeros(k), np.zeros(k), np.zeros(max(int(n), 0))
    )


class ColumnPoints(NamedTuple):
    """Sample points with their transpose, for the column-major neighbour search."""

    X: np.ndarray
    """``(n, d)`` sample points."""
    XT: np.ndarray
    """``(d, n)``: ``X`` transposed, C-ordered."""
    Y: np.ndarray
    """``(n, n_outputs)`` their targets."""


class GroupedPoints(NamedTuple):
    """Sample points sorted by group (see the module docstring), passed as one value."""

    X: np.ndarray
    """``(n, d)`` sample points, group after group."""
    Y: np.ndarray
    """``(n, n_outputs)`` their targets."""
    offsets: np.ndarray
    """``(n_groups + 1,)`` int64: group ``j`` owns rows ``offsets[j]:offsets[j + 1]``."""
    groups: np.ndarray
    """``(n_groups,)`` float64: each group's value in column ``group_col``."""
    group_col: int
    """The column the groups are formed on."""
    X_fallback: np.ndarray
    """``X`` with column ``group_col`` zeroed, for queries of an unknown group."""


# --------------------------------------------------------------------------- neighbours
@jit_step
def _sq_dist(X, i, query):
    """Squared Euclidean distance between row ``i`` of ``X`` and ``query``."""
    s = 0.0
    for j in range(X.shape[1]):
        diff = X[i, j] - query[j]
        s += diff * diff
    return s


@jit_step
def _sq_dists(X, query, out):
    """Squared distances of every row of ``X`` to ``query`` into ``out`` (``(n,)``).

    Feature-outer loop: the same per-row summation order as :func:`_sq_dist`, but
    vectorisable across rows (about twice as fast for ``d = 5``).
    """
    n = X.shape[0]
    for i in range(n):
        out[i] = 0.0
    for j in range(X.shape[1]):
        qj = query[j]
        for i in range(n):
            diff = X[i, j] - qj
            out[i] += diff * diff


@jit_inline
def _insert_ranked(d2, i, pos, out_idx, out_dist):
    """Insert ``(d2, i)`` at slot ``pos`` or lower of the sorted ``out_dist``, ``out_idx``.

    Entries from ``pos`` on shift up by one; the entry at ``pos`` is overwritten. The
    order is by distance, then index, whatever the order the entries come in (rows
    offered in ascending order keep equal distances in that order).
    """
    while pos > 0 and (
        d2 < out_dist[pos - 1] or (d2 == out_dist[pos - 1] and i < out_idx[pos - 1])
    ):
        out_dist[pos] = out_dist[pos - 1]
        out_idx[pos] = out_idx[pos - 1]
        pos -= 1
    out_dist[pos] = d2
    out_idx[pos] = i


@jit_step
def _select_nearest(d2s, n, m, out_idx, out_dist):
    """The ``m`` smallest of ``d2s[:n]`` (squared distances) into ``out_idx`` and, as
    distances, ``out_dist``: sorted, ties broken by the lower index (a partial
    insertion sort). Returns ``m``."""
    for i in range(m):
        _insert_ranked(d2s[i], i, i, out_idx, out_dist)
    worst = out_dist[m - 1]
    for i in range(m, n):
        d2 = d2s[i]
        if d2 < worst:
            _insert_ranked(d2, i, m - 1, out_idx, out_dist)
            worst = out_dist[m - 1]
    for j in range(m):
        out_dist[j] = np.sqrt(out_dist[j])
    return m


@jit
def _knn_indices(X, query, k, out_idx, out_dist):
    """Write the ``min(k, n)`` nearest rows of ``X`` into ``out_idx`` and ``out_dist``.

    Brute force (all squared distances, then a partial insertion sort): sorted by
    distance, ties broken by the lower index. ``out_idx`` (int64) and ``out_dist``
    (float64) need at least ``min(k, n)`` entries; ``out_dist`` receives Euclidean
    distances. Returns the number of neighbours written.
    """
    n = X.shape[0]
    m = min(k, n)
    if m <= 0:
        return 0
    d2s = np.empty(n)
    _sq_dists(X, query, d2s)
    return _select_nearest(d2s, n, m, out_idx, out_dist)


@jit_inline
def _knn_indices_cols(XT, lo, hi, skip, query, k, scratch):
    """:func:`_knn_indices` over rows ``lo:hi`` of ``X``, given column-major as its
    transpose ``XT`` (``(d, n)``, C-ordered), into ``scratch.idx`` and ``scratch.dist``
    (a :class:`NeighbourScratch`, ``d2s`` of ``>= hi - lo`` entries); indices are
    relative to ``lo``.

    Column ``skip`` (-1 for none) is left out of the sums: the caller guarantees that
    it equals the query's there in every row (a group column), so its terms are exact
    zeros and leaving them out changes no bit. The sums run feature by feature over
    contiguous rows of ``XT``, the same order per point as :func:`_sq_dist`, which
    LLVM runs four points at a time: the same neighbours and distances as
    :func:`_knn_indices`, bit for bit, in about half the time for ``d = 5``.
    """
    n = hi - lo
    m = min(k, n)
    if m <= 0:
        return 0
    d2s = scratch.d2s
    for i in range(n):
        d2s[i] = 0.0
    for j in range(XT.shape[0]):
        if j == skip:
            continue
        qj = query[j]
        col = XT[j, lo:hi]
        for i in range(n):
            diff = col[i] - qj
            d2s[i] += diff * diff
    return _select_nearest(d2s, n, m, scratch.idx, scratch.dist)


@jit_inline
def _knn_indices_listed(X, rows, skip, query, k, scratch):
    """:func:`_knn_indices` among the rows ``rows`` of ``X`` (in any order), into
    ``scratch.idx`` and ``scratch.dist`` (``d2s`` of ``>= len(rows)`` entries).

    The caller guarantees that the ``min(k, len(X))`` nearest rows are among ``rows``
    and that column ``skip`` (-1 for none) equals the query's in every row (see
    :func:`_knn_indices_cols`). Each squared distance is summed feature by feature in
    the same order as there, and the rows are ranked by distance, then row, so the
    neighbours and distances are those of the full scan, bit for bit. Rows that come
    nearest first make the later ones rarely enter the running ``k`` nearest, which
    keeps the branches predictable (:mod:`qlwr.control.cells` orders them so).
    """
    m = min(k, X.shape[0])
    if m <= 0:
        return 0
    d2s = scratch.d2s
    out_idx = scratch.idx
    out_dist = scratch.dist
    n = rows.shape[0]
    for c in range(n):
        i = rows[c]
        s = 0.0
        for j in range(X.shape[1]):
            if j == skip:
                continue
            diff = X[i, j] - query[j]
            s += diff * diff
        d2s[c] = s
    for c in range(m):
        _insert_ranked(d2s[c], rows[c], c, out_idx, out_dist)
    for c in range(m, n):
        d2 = d2s[c]
        worst = out_dist[m - 1]
        if d2 < worst or (d2 == worst and rows[c] < out_idx[m - 1]):
            _insert_ranked(d2, rows[c], m - 1, out_idx, out_dist)
    for j in range(m):
        out_dist[j] = np.sqrt(out_dist[j])
    return m


@jit
def _knn_indices_batch(X, Q, k, out_idx, out_dist):
    """:func:`_knn_indices` for every row of ``Q``; outputs are ``(n_queries, k)``."""
    m = 0
    for q in range(Q.shape[0]):
        m = _knn_indices(X, Q[q], k, out_idx[q], out_dist[q])
    return m


# --------------------------------------------------------------------------- weights
@jit_step
def _weight(d, kernel_id, param, d0):
    """Weight of a neighbour at distance ``d``, relative to the nearest one at ``d0``.

    ``d0 > 0`` for the inverse-distance kernel; for the tricube kernel ``param`` is
    the resolved bandwidth (``> 0``).
    """
    if kernel_id == KERNEL_INVERSE_DISTANCE:
        r = d0 / d
        if param == 2.0:  # the thesis' n = 2: ten times cheaper than pow, exactly rounded
            return r * r
        if param == 1.0:
            return r
        return r**param
    if kernel_id == KERNEL_GAUSSIAN:
        if d == d0:
            return 1.0
        return np.exp(-0.5 * (((d - d0) / param) * ((d + d0) / param)))
    u = d / param
    if u >= 1.0:
        return 0.0
    t = 1.0 - u * u * u
    return t * t * t


@jit_inline
def _lwr_weights(dist, m, kernel_id, param, out_w):
    """Weights of ``m`` sorted neighbour distances (``dist[0] > 0``) into ``out_w``."""
    h = param
    if kernel_id == KERNEL_TRICUBE and not param > 0.0:
        h = TRICUBE_STRETCH * dist[m - 1]
    d0 = dist[0]
    for j in range(m):
        out_w[j] = _weight(dist[j], kernel_id, h, d0)


# --------------------------------------------------------------------------- combining
@jit_inline
def _coincident_mean(X, Y, query, idx, dist, m, out):
    """Mean target of the sample points coinciding with ``query``; returns their count.

    Looks at the ``m`` sorted neighbours; if all of them coincide and ``X`` has more
    rows, every row is scanned so that all coinciding points are averaged. ``out`` is
    left untouched when the count is zero.
    """
    c = 0
    while c < m and dist[c] < ZERO_DISTANCE:
        c += 1
    if c == 0:
        return 0
    n_out = Y.shape[1]
    for o in range(n_out):
        out[o] = 0.0
    if c == m and m < X.shape[0]:
        c = 0
        for i in range(X.shape[0]):
            if np.sqrt(_sq_dist(X, i, query)) < ZERO_DISTANCE:
                c += 1
                for o in range(n_out):
                    out[o] += Y[i, o]
    else:
        for j in range(c):
            for o in range(n_out):
                out[o] += Y[idx[j], o]
    for o in range(n_out):
        out[o] /= c
    return c


@jit_step
def _nearest_mean(Y, idx, dist, m, out):
    """Mean target of the neighbours tied at the nearest distance ``dist[0]``."""
    n_out = Y.shape[1]
    for o in range(n_out):
        out[o] = 0.0
    c = 0
    for j in range(m):
        if dist[j] != dist[0]:
            break
        c += 1
        for o in range(n_out):
            out[o] += Y[idx[j], o]
    for o in range(n_out):
        out[o] /= c


@jit_step
def _weighted_mean(Y, idx, w, m, out):
    """Weighted mean of the neighbours' targets into ``out``; returns the weight sum.

    ``out`` is all zeros when the weight sum is zero.
    """
    n_out = Y.shape[1]
    for o in range(n_out):
        out[o] = 0.0
    sw = 0.0
    for j in range(m):
        wj = w[j]
        sw += wj
        for o in range(n_out):
            out[o] += wj * Y[idx[j], o]
    if sw > 0.0:
        for o in range(n_out):
            out[o] /= sw
    return sw


@jit
def _local_linear(X, Y, query, idx, w, m, ridge, out):
    """Local linear (degree 1) weighted least-squares value at ``query`` into ``out``.

    Fits ``y ~ a + b . (x - query)`` to the ``m`` neighbours with weights ``w``
    (positive sum). Solved in centred form: ``b`` from the weighted covariance ``C``
    of the neighbours plus a ridge ``ridge * (C_jj + trace(C) / d)`` on each diagonal
    entry (a small hand-written Cholesky), ``a = ybar + (query - xbar) . b``.
    Coordinates are taken relative to the nearest neighbour, ``u = x - x_ref``.

    The design is degenerate, and ``out`` the weighted mean, when the weighted
    neighbours spread along no coordinate: when for every coordinate ``a`` the
    weighted variance ``C_aa`` is at most :data:`FLAT_VARIANCE` (machine epsilon
    ``eps``) times ``t_a^2``, ``t_a`` the weighted mean of ``|u_a|``. Why: centring
    rounds. The computed ``xbar`` misses the exact one by up to about
    ``m * eps * t_a``, so if all weighted neighbours sit at one point other than the
    nearest neighbour (which then has weight zero, and is the origin of ``u``),
    ``C_aa`` is rounding noise of order ``(m * eps * t_a)^2`` instead of zero; the
    relative ridge scales with that noise and the slope fitted to it is arbitrary.
    The threshold ``eps * t_a^2`` lies a factor of about ``1 / (m^2 eps)`` above the
    noise, so the verdict does not depend on the order of summation (the NumPy twin
    reaches the same one), and a spread just above it, ``sqrt(eps) * t_a``, is still
    resolved (rounding perturbs such a variance by about ``2 m sqrt(eps)``,
    relative). When the nearest neighbour carries the largest weight, as with every
    built-in kernel, ``C_aa >= t_a^2 / m``: the test then never fires, only with
    weights a caller computed. A fit that spreads along some coordinates goes ahead
    (the ridge takes care of the flat ones). ``out`` is also the weighted mean if the
    system is singular (``ridge = 0``) or the result is not finite. Returns True
    when the linear fit was used.
    """
    d = X.shape[1]
    n_out = Y.shape[1]
    ref = idx[0]
    sw = 0.0
    for j in range(m):
        sw += w[j]
    ubar = np.zeros(d)
    scale = np.zeros(d)
    for o in range(n_out):
        out[o] = 0.0
    for j in range(m):
        wj = w[j]
        i = idx[j]
        for a in range(d):
            u = X[i, a] - X[ref, a]
            ubar[a] += wj * u
            scale[a] += wj * abs(u)
        for o in range(n_out):
            out[o] += wj * Y[i, o]
    for a in range(d):
        ubar[a] /= sw
        scale[a] /= sw
    for o in range(n_out):
        out[o] /= sw
    # weighted covariance C (lower triangle) and cross-covariance B
    C = np.zeros((d, d))
    B = np.zeros((d, n_out))
    dev = np.empty(d)
    for j in range(m):
        wj = w[j]
        i = idx[j]
        for a in range(d):
            dev[a] = (X[i, a] - X[ref, a]) - ubar[a]
        for a in range(d):
            wa = wj * dev[a]
            for b in range(a + 1):
                C[a, b] += wa * dev[b]
            for o in range(n_out):
                B[a, o] += wa * (Y[i, o] - out[o])
    trace = 0.0
    for a in range(d):
        for b in range(a + 1):
            C[a, b] /= sw
        for o in range(n_out):
            B[a, o] /= sw
        trace += C[a, a]
    if not trace > 0.0:
        return False
    flat = True
    for a in range(d):
        if C[a, a] > FLAT_VARIANCE * (scale[a] * scale[a]):
            flat = False
    if flat:
        return False
    shift = trace / d
    for a in range(d):
        C[a, a] += ridge * (C[a, a] + shift)
    # in-place Cholesky C = L L^T (lower triangle)
    for a in range(d):
        for b in range(a + 1):
            s = C[a, b]
            for c in range(b):
                s -= C[a, c] * C[b, c]
            if a == b:
                if not s > SINGULAR_PIVOT * C[a, a]:
                    return False
                C[a, a] = np.sqrt(s)
            else:
                C[a, b] = s / C[b, b]
    # B <- C^{-1} B by forward and back substitution
    for o in range(n_out):
        for a in range(d):
            s = B[a, o]
            for c in range(a):
                s -= C[a, c] * B[c, o]
            B[a, o] = s / C[a, a]
        for a in range(d - 1, -1, -1):
            s = B[a, o]
            for c in range(a + 1, d):
                s -= C[c, a] * B[c, o]
            B[a, o] = s / C[a, a]
    for a in range(d):
        dev[a] = (query[a] - X[ref, a]) - ubar[a]
    ok = True
    for o in range(n_out):
        v = out[o]
        for a in range(d):
            v += dev[a] * B[a, o]
        if not np.isfinite(v):
            ok = False
        B[0, o] = v  # park; B is no longer needed
    if not ok:
        return False
    for o in range(n_out):
        out[o] = B[0, o]
    return True


@jit_inline
def _lwr_fit(X, Y, query, scratch, m, settings, out):
    """:func:`_lwr_combine` once the query is known to coincide with no neighbour (the
    callers that searched the neighbours have checked it before weighting them)."""
    idx = scratch.idx
    dist = scratch.dist
    w = scratch.w
    sw = 0.0
    for j in range(m):
        sw += w[j]
    if not sw > 0.0:
        _nearest_mean(Y, idx, dist, m, out)
    elif settings.degree == 0:
        _weighted_mean(Y, idx, w, m, out)
    else:
        _local_linear(X, Y, query, idx, w, m, settings.ridge, out)


@jit_inline
def _lwr_combine(X, Y, query, scratch, m, settings, out):
    """Combine ``m`` sorted neighbours into the prediction ``out``.

    ``scratch`` (a :class:`NeighbourScratch`) holds the neighbours' rows, distances
    and weights; ``settings`` (an :class:`LWRSettings`) the degree and ridge. Applies,
    in order: the coinciding-point rule, the all-zero-weight rule (mean of the nearest
    ties), then the weighted mean (``degree == 0``) or the local linear fit
    (``degree == 1``).
    """
    if _coincident_mean(X, Y, query, scratch.idx, scratch.dist, m, out) > 0:
        return
    _lwr_fit(X, Y, query, scratch, m, settings, out)


# --------------------------------------------------------------------------- LWR
@jit_inline
def _lwr_predict_from(X, Y, query, m, settings, scratch, out):
    """The LWR prediction from the ``m`` sorted neighbours a search left in
    ``scratch.idx`` and ``scratch.dist``: the coinciding-point rule, then the weights
    (into ``scratch.w``) and :func:`_lwr_fit`; the scan, the column-major and the listed
    search all end here."""
    if _coincident_mean(X, Y, query, scratch.idx, scratch.dist, m, out) > 0:
        return
    _lwr_weights(scratch.dist, m, settings.kernel_id, settings.param, scratch.w)
    _lwr_fit(X, Y, query, scratch, m, settings, out)


@jit_step
def _lwr_neighbours_predict(X, Y, query, settings, scratch, out):
    """One LWR query with the caller's ``scratch`` (``idx``, ``dist``, ``w`` of
    ``>= min(settings.k, n)`` entries)."""
    m = _knn_indices(X, query, settings.k, scratch.idx, scratch.dist)
    _lwr_predict_from(X, Y, query, m, settings, scratch, out)


@jit_inline
def _lwr_cols_predict(points, lo, hi, skip, query, settings, scratch, out):
    """:func:`_lwr_neighbours_predict` on rows ``lo:hi`` of a :class:`ColumnPoints`,
    the neighbours found by :func:`_knn_indices_cols` (same result, bit for bit)."""
    Xg = points.X[lo:hi]
    Yg = points.Y[lo:hi]
    m = _knn_indices_cols(points.XT, lo, hi, skip, query, settings.k, scratch)
    _lwr_predict_from(Xg, Yg, query, m, settings, scratch, out)


@jit_inline
def _lwr_listed_predict(X, Y, rows, skip, query, settings, scratch, out):
    """:func:`_lwr_neighbours_predict` with the neighbours searched among ``rows`` of
    ``X`` by :func:`_knn_indices_listed`; the same result, bit for bit, when the
    nearest rows are among them."""
    m = _knn_indices_listed(X, rows, skip, query, settings.k, scratch)
    _lwr_predict_from(X, Y, query, m, settings, scratch, out)


@jit_inline
def _clipped(settings, n):
    """``settings`` with ``k`` clipped to ``1 .. n`` sample points, and fresh scratch
    for that many neighbours (no column-major buffer)."""
    kk = max(min(settings.k, n), 1)
    s = LWRSettings(kk, settings.kernel_id, settings.param, settings.degree, settings.ridge)
    scratch = NeighbourScratch(
        np.empty(kk, dtype=np.int64), np.empty(kk), np.empty(kk), np.empty(0)
    )
    return s, scratch


@jit
def _lwr_kernel_predict_one(X, Y, query, settings, out):
    """LWR value at one ``query`` over its ``settings.k`` nearest points, any built-in
    kernel (``settings`` an :class:`LWRSettings`)."""
    s, scratch = _clipped(settings, X.shape[0])
    _lwr_neighbours_predict(X, Y, query, s, scratch, out)


@jit
def _lwr_predict_one(X, Y, query, k, power, degree, ridge, out):
    """LWR value at one ``query`` with inverse-distance weights ``1/d^power``.

    ``k`` int, ``power`` float, ``degree`` 0 (weighted mean) or 1 (local linear),
    ``ridge`` float (relative ridge of the local linear fit).
    """
    settings = LWRSettings(k, KERNEL_INVERSE_DISTANCE, power, degree, ridge)
    _lwr_kernel_predict_one(X, Y, query, settings, out)


@jit
def _lwr_kernel_predict_batch(X, Y, Q, settings, out):
    """:func:`_lwr_kernel_predict_one` for every row of ``Q`` into the rows of ``out``."""
    s, scratch = _clipped(settings, X.shape[0])
    for q in range(Q.shape[0]):
        _lwr_neighbours_predict(X, Y, Q[q], s, scratch, out[q])


@jit
def _lwr_predict_batch(X, Y, Q, k, power, degree, ridge, out):
    """:func:`_lwr_predict_one` for every row of ``Q`` into the rows of ``out``."""
    settings = LWRSettings(k, KERNEL_INVERSE_DISTANCE, power, degree, ridge)
    _lwr_kernel_predict_batch(X, Y, Q, settings, out)


@jit
def _lwr_combine_batch(X, Y, Q, idx, dist, w, settings, out):
    """:func:`_lwr_combine` for precomputed ``(n_queries, k)`` neighbours and weights."""
    m = idx.shape[1]
    none = np.empty(0)
    for q in range(Q.shape[0]):
        scratch = NeighbourScratch(idx[q], dist[q], w[q], none)
        _lwr_combine(X, Y, Q[q], scratch, m, settings, out[q])


# --------------------------------------------------------------------------- groups
@jit
def _standardise(x, mean, scale, out):
    """``out = (x - mean) / scale``: the input transform of every fitted regressor."""
    for j in range(x.shape[0]):
        out[j] = (x[j] - mean[j]) / scale[j]


@jit
def _group_slot(groups, value):
    """Index ``j`` with ``groups[j] == value``, or -1 when no group has that value."""
    for j in range(groups.shape[0]):
        if groups[j] == value:
            return j
    return -1


@jit
def _lwr_kernel_predict_one_grouped(points, query, settings, out):
    """:func:`_lwr_kernel_predict_one` on the query's own group of a
    :class:`GroupedPoints` (see the module docstring)."""
    gc = points.group_col
    j = _group_slot(points.groups, query[gc])
    if j < 0:
        q = query.copy()
        q[gc] = 0.0
        _lwr_kernel_predict_one(points.X_fallback, points.Y, q, settings, out)
        return
    s = points.offsets[j]
    e = points.offsets[j + 1]
    _lwr_kernel_predict_one(points.X[s:e], points.Y[s:e], query, settings, out)


@jit
def _lwr_predict_one_grouped(points, query, k, power, degree, ridge, out):
    """:func:`_lwr_predict_one` on the query's own group (see module docstring)."""
    settings = LWRSettings(k, KERNEL_INVERSE_DISTANCE, power, degree, ridge)
    _lwr_kernel_predict_one_grouped(points, query, settings, out)


# --------------------------------------------------------------------------- k-NN mean
@jit
def _knn_mean_one(X, Y, query, k, out):
    """Plain (uniform-weight) mean of the ``k`` nearest points' targets."""
    kk = max(min(k, X.shape[0]), 1)
    idx = np.empty(kk, dtype=np.int64)
    dist = np.empty(kk)
    m = _knn_indices(X, query, kk, idx, dist)
    n_out = Y.shape[1]
    for o in range(n_out):
        out[o] = 0.0
    for j in range(m):
        for o in range(n_out):
            out[o] += Y[idx[j], o]
    for o in range(n_out):
        out[o] /= m


@jit
def _knn_mean_batch(X, Y, Q, k, out):
    """:func:`_knn_mean_one` for every row of ``Q`` into the rows of ``out``."""
    for q in range(Q.shape[0]):
        _knn_mean_one(X, Y, Q[q], k, out[q])


# --------------------------------------------------------------------------- kernel regression
@jit_step
def _nw_predict_one(X, Y, query, kernel_id, param, out):
    """Nadaraya-Watson value at ``query``: weighted mean over *all* sample points.

    ``kernel_id`` is :data:`KERNEL_INVERSE_DISTANCE` (``param`` = power) or
    :data:`KERNEL_GAUSSIAN` (``param`` = bandwidth). Two passes over ``X`` (nearest
    distance, then weights) so that nothing is allocated.
    """
    n = X.shape[0]
    n_out = Y.shape[1]
    d0 = np.inf
    for i in range(n):
        d = np.sqrt(_sq_dist(X, i, query))
        if d < d0:
            d0 = d
    for o in range(n_out):
        out[o] = 0.0
    if d0 < ZERO_DISTANCE:
        c = 0
        for i in range(n):
            if np.sqrt(_sq_dist(X, i, query)) < ZERO_DISTANCE:
                c += 1
                for o in range(n_out):
                    out[o] += Y[i, o]
        for o in range(n_out):
            out[o] /= c
        return
    sw = 0.0
    for i in range(n):
        wi = _weight(np.sqrt(_sq_dist(X, i, query)), kernel_id, param, d0)
        sw += wi
        for o in range(n_out):
            out[o] += wi * Y[i, o]
    for o in range(n_out):
        out[o] /= sw


@jit
def _nw_predict_batch(X, Y, Q, kernel_id, param, out):
    """:func:`_nw_predict_one` for every row of ``Q`` into the rows of ``out``."""
    for q in range(Q.shape[0]):
        _nw_predict_one(X, Y, Q[q], kernel_id, param, out[q])
