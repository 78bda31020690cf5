"""Plain NumPy twins of the numba kernels in ``qlwr.approx._kernels``.

Slow and obvious on purpose: every twin of a kernel named ``_thing`` is named
``thing``, takes the same inputs and *returns* what the kernel writes into ``out``
(plus the kernel's return value where it has one). Nothing here imports the kernels:
the packed arguments (``LWRSettings``, ``NeighbourScratch``, ``ColumnPoints``,
``GroupedPoints``) are read by field name; a twin returns what the kernel writes into
a scratch's ``idx`` and ``dist`` instead.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

ZERO_DISTANCE = 1e-12
TRICUBE_STRETCH = 1.0001
SINGULAR_PIVOT = 1e-14
FLAT_VARIANCE = float(np.finfo(np.float64).eps)
KERNEL_INVERSE_DISTANCE = 0
KERNEL_GAUSSIAN = 1
KERNEL_TRICUBE = 2


class Settings(NamedTuple):
    """The fields of the kernels' ``LWRSettings``, for twins called without the kernels."""

    k: int
    kernel_id: int
    param: float
    degree: int
    ridge: float


def seq_sum(rows, weights=None):
    """Sum of ``weights[j] * rows[j]`` one row after the other (the kernels' order).

    NumPy's own ``sum`` may use pairwise summation, which differs in the last bit.
    """
    total = np.zeros(rows.shape[1])
    for j in range(rows.shape[0]):
        total += rows[j] if weights is None else weights[j] * rows[j]
    return total


def seq_scalar_sum(values):
    total = 0.0
    for v in values:
        total += v
    return total


# --------------------------------------------------------------------------- neighbours
def sq_dist(X, i, query):
    """Squared distance of row ``i``, summed feature by feature."""
    s = 0.0
    for j in range(X.shape[1]):
        diff = X[i, j] - query[j]
        s += diff * diff
    return s


def sq_dists(X, query):
    """Squared distances of every row, summed feature by feature (same order)."""
    s = np.zeros(X.shape[0])
    for j in range(X.shape[1]):
        diff = X[:, j] - query[j]
        s += diff * diff
    return s


def insert_ranked(d2, i, pos, idx, dist):
    """Copies of ``idx``, ``dist`` with ``(d2, i)`` inserted at slot ``pos`` or lower,
    ordered by distance, then index."""
    idx, dist = np.array(idx), np.array(dist)
    keys = list(zip(dist[:pos].tolist(), idx[:pos].tolist(), strict=True))
    where = sum(1 for key in keys if key < (d2, i))
    dist[where + 1 : pos + 1] = dist[where:pos].copy()
    idx[where + 1 : pos + 1] = idx[where:pos].copy()
    dist[where], idx[where] = d2, i
    return idx, dist


def knn_indices(X, query, k):
    """``(indices, distances)`` of the ``min(k, n)`` nearest rows, stable in ties."""
    d2 = sq_dists(X, query)
    order = np.argsort(d2, kind="stable")[: min(k, X.shape[0])]
    return order.astype(np.int64), np.sqrt(d2[order])


def select_nearest(d2s, n, m):
    """``(indices, distances)`` of the ``m`` smallest of ``d2s[:n]``, stable in ties."""
    order = np.argsort(d2s[:n], kind="stable")[:m]
    return order.astype(np.int64), np.sqrt(d2s[order])


def knn_indices_cols(XT, lo, hi, skip, query, k, scratch=None):
    """:func:`knn_indices` on rows ``lo:hi`` of ``XT.T``; column ``skip`` (equal to the
    query's in every row) contributes exact zeros, so it is simply part of the sum.
    ``scratch`` is not read."""
    return knn_indices(np.ascontiguousarray(XT.T[lo:hi]), query, k)


def knn_indices_listed(X, rows, skip, query, k, scratch=None):
    """:func:`knn_indices` among ``rows`` of ``X``: the ``min(k, n)`` nearest of them by
    distance, then row (column ``skip`` contributes exact zeros). ``scratch`` is not
    read."""
    rows = np.asarray(rows, dtype=np.int64)
    d2 = sq_dists(X[rows], query)
    order = np.lexsort((rows, d2))[: min(k, X.shape[0])]
    return rows[order], np.sqrt(d2[order])


def knn_indices_batch(X, Q, k):
    pairs = [knn_indices(X, q, k) for q in Q]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


# --------------------------------------------------------------------------- weights
def weight(d, kernel_id, param, d0):
    """One weight; Python floats and ``math`` (libm, like numba), not NumPy's SIMD math."""
    d, d0, param = float(d), float(d0), float(param)
    if kernel_id == KERNEL_INVERSE_DISTANCE:
        r = d0 / d
        if param == 2.0:  # r * r is exactly rounded; libm pow is not always
            return r * r
        return r if param == 1.0 else math.pow(r, param)
    if kernel_id == KERNEL_GAUSSIAN:
        if d == d0:
            return 1.0
        return math.exp(-0.5 * (((d - d0) / param) * ((d + d0) / param)))
    u = d / param
    if u >= 1.0:
        return 0.0
    t = 1.0 - u * u * u
    return t * t * t


def lwr_weights(dist, kernel_id, param):
    h = param
    if kernel_id == KERNEL_TRICUBE and not param > 0.0:
        h = TRICUBE_STRETCH * dist[-1]
    return np.array([weight(d, kernel_id, h, dist[0]) for d in dist])


# --------------------------------------------------------------------------- combining
def coincident_mean(X, Y, query, idx, dist):
    """``(count, mean)`` of the points coinciding with ``query`` (``mean`` None if 0)."""
    close = dist < ZERO_DISTANCE
    c = 0
    while c < len(dist) and close[c]:
        c += 1
    if c == 0:
        return 0, None
    if c == len(dist) and len(dist) < X.shape[0]:
        rows = np.flatnonzero(np.sqrt(sq_dists(X, query)) < ZERO_DISTANCE)
    else:
        rows = idx[:c]
    return len(rows), seq_sum(Y[rows]) / len(rows)


def nearest_mean(Y, idx, dist):
    rows = idx[dist == dist[0]]
    return seq_sum(Y[rows]) / len(rows)


def weighted_mean(Y, idx, w):
    """``(mean, weight_sum)``; the mean is zeros when the weight sum is zero."""
    sw = seq_scalar_sum(w)
    total = seq_sum(Y[idx], w)
    return (total / sw if sw > 0 else total), sw


def local_linear(X, Y, query, idx, w, ridge):
    """``(value, used_linear)``: centred ridge WLS, weighted mean when degenerate
    (no weighted variance above ``FLAT_VARIANCE`` times the square of its
    coordinate's weighted mean offset from the nearest neighbour)."""
    d = X.shape[1]
    ref = X[idx[0]]
    u = X[idx] - ref
    sw = np.sum(w)
    ubar = (w[:, None] * u).sum(axis=0) / sw
    ybar = (w[:, None] * Y[idx]).sum(axis=0) / sw
    dev = u - ubar
    C = (w[:, None] * dev).T @ dev / sw
    B = (w[:, None] * dev).T @ (Y[idx] - ybar) / sw
    trace = np.trace(C)
    if not trace > 0:
        return ybar, False
    scale = (w[:, None] * np.abs(u)).sum(axis=0) / sw
    if np.all(np.diag(C) <= FLAT_VARIANCE * (scale * scale)):
        return ybar, False
    M = C + np.diag(ridge * (np.diag(C) + trace / d))
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return ybar, False
    if np.any(~(np.diag(L) ** 2 > SINGULAR_PIVOT * np.diag(M))):
        return ybar, False
    beta = np.linalg.solve(M, B)
    value = ybar + (query - ref - ubar) @ beta
    if not np.all(np.isfinite(value)):
        return ybar, False
    return value, True


def _combine(X, Y, query, idx, dist, w, degree, ridge):
    c, mean = coincident_mean(X, Y, query, idx, dist)
    if c:
        return mean
    if not seq_scalar_sum(w) > 0:
        return nearest_mean(Y, idx, dist)
    if degree == 0:
        return weighted_mean(Y, idx, w)[0]
    return local_linear(X, Y, query, idx, w, ridge)[0]


def lwr_fit(X, Y, query, scratch, m, settings):
    """:func:`lwr_combine` for a query that coincides with no neighbour."""
    idx, dist, w = scratch.idx[:m], scratch.dist[:m], scratch.w[:m]
    if not seq_scalar_sum(w) > 0:
        return nearest_mean(Y, idx, dist)
    if settings.degree == 0:
        return weighted_mean(Y, idx, w)[0]
    return local_linear(X, Y, query, idx, w, settings.ridge)[0]


def lwr_combine(X, Y, query, scratch, m, settings):
    """The first ``m`` neighbours of ``scratch`` combined with ``settings``' degree."""
    idx, dist, w = scratch.idx[:m], scratch.dist[:m], scratch.w[:m]
    return _combine(X, Y, query, idx, dist, w, settings.degree, settings.ridge)


# --------------------------------------------------------------------------- LWR
def _from_neighbours(X, Y, query, idx, dist, kernel_id, param, degree, ridge):
    c, mean = coincident_mean(X, Y, query, idx, dist)
    if c:
        return mean
    w = lwr_weights(dist, kernel_id, param)
    return _combine(X, Y, query, idx, dist, w, degree, ridge)


def _predict(X, Y, query, k, kernel_id, param, degree, ridge):
    idx, dist = knn_indices(X, query, k)
    return _from_neighbours(X, Y, query, idx, dist, kernel_id, param, degree, ridge)


def _predict_with(X, Y, query, s):
    return _predict(X, Y, query, s.k, s.kernel_id, s.param, s.degree, s.ridge)


def clipped(settings, n):
    """``settings`` with ``k`` clipped to ``1 .. n``, and zeroed scratch of that size."""
    kk = max(min(settings.k, n), 1)
    s = Settings(kk, settings.kernel_id, settings.param, settings.degree, settings.ridge)
    return s, (np.zeros(kk, dtype=np.int64), np.zeros(kk), np.zeros(kk), np.zeros(0))


def lwr_kernel_predict_one(X, Y, query, settings):
    return _predict_with(X, Y, query, settings)


def lwr_neighbours_predict(X, Y, query, settings, scratch=None):
    return _predict_with(X, Y, query, settings)


def lwr_cols_predict(points, lo, hi, skip, query, settings, scratch=None):
    return _predict_with(points.X[lo:hi], points.Y[lo:hi], query, settings)


def lwr_listed_predict(X, Y, rows, skip, query, settings, scratch=None):
    """:func:`lwr_neighbours_predict`: the listed rows hold the neighbours, so the
    prediction over all of ``X``."""
    return _predict_with(X, Y, query, settings)


def lwr_predict_from(X, Y, query, m, settings, scratch):
    """The prediction from the first ``m`` neighbours of ``scratch`` (its rows and
    distances): the coinciding-point rule, then weights and the fit."""
    s = settings
    idx, dist = scratch.idx[:m], scratch.dist[:m]
    return _from_neighbours(X, Y, query, idx, dist, s.kernel_id, s.param, s.degree, s.ridge)


def lwr_predict_one(X, Y, query, k, power, degree, ridge):
    return _predict(X, Y, query, k, KERNEL_INVERSE_DISTANCE, power, degree, ridge)


def lwr_kernel_predict_batch(X, Y, Q, settings):
    return np.array([_predict_with(X, Y, q, settings) for q in Q])


def lwr_predict_batch(X, Y, Q, k, power, degree, ridge):
    return np.array([lwr_predict_one(X, Y, q, k, power, degree, ridge) for q in Q])


def lwr_combine_batch(X, Y, Q, idx, dist, w, settings):
    s = settings
    return np.array(
        [_combine(X, Y, Q[i], idx[i], dist[i], w[i], s.degree, s.ridge) for i in range(len(Q))]
    )


# --------------------------------------------------------------------------- groups
def standardise(x, mean, scale):
    return (np.asarray(x) - mean) / scale


def group_slot(groups, value):
    hits = np.flatnonzero(np.asarray(groups) == value)
    return int(hits[0]) if hits.size else -1


def _grouped(points, query, k, kernel_id, param, degree, ridge):
    gc = points.group_col
    j = group_slot(points.groups, query[gc])
    if j < 0:
        q = np.array(query, dtype=np.float64)
        q[gc] = 0.0
        return _predict(points.X_fallback, points.Y, q, k, kernel_id, param, degree, ridge)
    s, e = points.offsets[j], points.offsets[j + 1]
    return _predict(points.X[s:e], points.Y[s:e], query, k, kernel_id, param, degree, ridge)


def lwr_kernel_predict_one_grouped(points, query, settings):
    s = settings
    return _grouped(points, query, s.k, s.kernel_id, s.param, s.degree, s.ridge)


def lwr_predict_one_grouped(points, query, k, power, degree, ridge):
    return _grouped(points, query, k, KERNEL_INVERSE_DISTANCE, power, degree, ridge)


# --------------------------------------------------------------------------- k-NN mean
def knn_mean_one(X, Y, query, k):
    idx, _ = knn_indices(X, query, k)
    return seq_sum(Y[idx]) / len(idx)


def knn_mean_batch(X, Y, Q, k):
    return np.array([knn_mean_one(X, Y, q, k) for q in Q])


# --------------------------------------------------------------------------- kernel regression
def nw_predict_one(X, Y, query, kernel_id, param):
    dist = np.sqrt(sq_dists(X, query))
    d0 = dist.min()
    if d0 < ZERO_DISTANCE:
        rows = dist < ZERO_DISTANCE
        return seq_sum(Y[rows]) / rows.sum()
    w = np.array([weight(d, kernel_id, param, d0) for d in dist])
    return seq_sum(Y, w) / seq_scalar_sum(w)


def nw_predict_batch(X, Y, Q, kernel_id, param):
    return np.array([nw_predict_one(X, Y, q, kernel_id, param) for q in Q])
