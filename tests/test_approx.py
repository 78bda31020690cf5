"""Tests of qlwr.approx: the numba kernels against their NumPy twins, and the estimators."""

from __future__ import annotations

import io
import warnings
from itertools import pairwise

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numba.core.registry import CPUDispatcher
from numpy.testing import assert_allclose, assert_array_equal
from sklearn.exceptions import ConvergenceWarning, NotFittedError
from sklearn.neighbors import KNeighborsRegressor
from sklearn.utils.estimator_checks import parametrize_with_checks

from qlwr.approx import (
    KNNRegressor,
    LWRRegressor,
    MLPApproximator,
    NadarayaWatsonRegressor,
    count_weights,
    get_weight_function,
    kernel_id,
    knn_indices,
)
from qlwr.approx import _kernels as K

from reference import approx as ref

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
KERNEL_PARAMS = [  # (kernel id, param) as the kernels take them
    (K.KERNEL_INVERSE_DISTANCE, 2.0),
    (K.KERNEL_INVERSE_DISTANCE, 0.7),
    (K.KERNEL_GAUSSIAN, 1.5),
    (K.KERNEL_TRICUBE, -1.0),
    (K.KERNEL_TRICUBE, 2.5),
]
ESTIMATOR_KERNELS = [
    {"kernel": "inverse_distance", "power": 2.0},
    {"kernel": "inverse_distance", "power": 1.3},
    {"kernel": "gaussian", "bandwidth": 40.0},
    {"kernel": "tricube"},
    {"kernel": "tricube", "bandwidth": 60.0},
    {"kernel": get_weight_function("inverse_distance", power=3.0)},
]
ESTIMATOR_KERNEL_IDS = ["idw2", "idw1.3", "gaussian", "tricube-auto", "tricube-60", "callable"]


def thesis_like(n=300, n_outputs=4, seed=0):
    """Centroid-like sample points: 4 IR readings in 0..255 plus a 0/1 bump flag."""
    rng = np.random.default_rng(seed)
    X = np.empty((n, 5))
    X[:, :4] = rng.uniform(0, 255, size=(n, 4))
    X[:, 4] = rng.integers(0, 2, size=n)
    y = rng.normal(size=(n, n_outputs)) * 10
    return X, y


def query_points(n=200, seed=1):
    rng = np.random.default_rng(seed)
    Q = np.empty((n, 5))
    Q[:, :4] = rng.uniform(0, 255, size=(n, 4))
    Q[:, 4] = rng.integers(0, 2, size=n)
    return Q


def roundtrip_npz(arrays):
    """Write with np.savez and read back without pickle."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    buf.seek(0)
    with np.load(buf, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


# --------------------------------------------------------------------------- scikit-learn
@parametrize_with_checks(
    [
        LWRRegressor(),
        LWRRegressor(degree=1),
        LWRRegressor(group_column=0, n_neighbors=3),
        NadarayaWatsonRegressor(),
        KNNRegressor(),
        MLPApproximator(max_iter=50, random_state=0),
    ]
)
def test_sklearn_compatible(estimator, check):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        check(estimator)


# --------------------------------------------------------------------------- kernels vs twins
def test_every_kernel_has_a_twin():
    kernels = [name for name, obj in vars(K).items() if isinstance(obj, CPUDispatcher)]
    assert len(kernels) > 15
    missing = [name for name in kernels if not callable(getattr(ref, name[1:], None))]
    assert not missing


@pytest.mark.parametrize(("k", "n"), [(10, 395), (10, 3), (1, 1), (10, 0), (0, 5)])
def test_clipped_settings_and_scratch_match_the_twin(k, n):
    settings = K.lwr_settings(k, K.KERNEL_INVERSE_DISTANCE, 2.0, 1, 1e-6)
    got_s, got_scratch = K._clipped(settings, n)
    want_s, want_scratch = ref.clipped(settings, n)
    assert tuple(got_s) == tuple(want_s)
    assert [(a.shape, a.dtype) for a in got_scratch] == [(b.shape, b.dtype) for b in want_scratch]


@st.composite
def sample_problem(draw, max_n=30, max_d=5):
    """Sample points on a coarse integer grid (many ties and coincidences) and queries."""
    n = draw(st.integers(1, max_n))
    d = draw(st.integers(1, max_d))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    levels = draw(st.sampled_from([2, 3, 6, 50]))
    X = rng.integers(0, levels, size=(n, d)).astype(np.float64)
    if draw(st.booleans()):
        X[rng.integers(0, n, size=n // 2)] = X[0]  # duplicates of one point
    Y = rng.normal(size=(n, draw(st.integers(1, 4)))) * 5
    Q = np.concatenate(
        [
            X[rng.integers(0, n, size=3)],  # exactly on sample points
            rng.integers(0, levels, size=(3, d)) + 0.5 * rng.integers(0, 2, size=(3, d)),
            rng.uniform(-1, levels, size=(3, d)),
        ]
    )
    k = draw(st.integers(1, n + 2))  # also k >= n
    return X, Y, Q, k


@SETTINGS
@given(sample_problem())
def test_knn_indices_matches_reference(problem):
    X, _, Q, k = problem
    m = min(k, X.shape[0])
    idx = np.empty((len(Q), m), dtype=np.int64)
    dist = np.empty((len(Q), m))
    K._knn_indices_batch(X, Q, k, idx, dist)
    for q in range(len(Q)):
        r_idx, r_dist = ref.knn_indices(X, Q[q], k)
        assert_array_equal(idx[q], r_idx)
        assert_array_equal(dist[q], r_dist)
        o_idx, o_dist = np.empty(m, dtype=np.int64), np.empty(m)
        assert K._knn_indices(X, Q[q], k, o_idx, o_dist) == m
        assert_array_equal(o_idx, r_idx)
        assert K._sq_dist(X, 0, Q[q]) == ref.sq_dist(X, 0, Q[q])
        d2 = np.empty(len(X))
        K._sq_dists(X, Q[q], d2)
        assert_array_equal(d2, ref.sq_dists(X, Q[q]))


@SETTINGS
@given(sample_problem(), st.data())
def test_column_major_knn_matches_reference(problem, data):
    # The controllers' search: rows lo:hi of X given as X.T, a group column skipped
    # where every row holds the query's value there.
    X, _, Q, k = problem
    n, d = X.shape
    lo = data.draw(st.integers(0, n - 1))
    hi = data.draw(st.integers(lo + 1, n))
    skip = data.draw(st.integers(-1, d - 1))
    Xg = X.copy()
    XT = np.ascontiguousarray(Xg.T)
    m = min(k, hi - lo)
    d2s = np.full(n, np.nan)
    for q in range(len(Q)):
        query = Q[q].copy()
        if skip >= 0:
            query[skip] = 0.5
            Xg[:, skip] = 0.5
            XT = np.ascontiguousarray(Xg.T)
        o_idx, o_dist = np.empty(m, dtype=np.int64), np.empty(m)
        scratch = K.NeighbourScratch(o_idx, o_dist, np.empty(m), d2s)
        assert K._knn_indices_cols(XT, lo, hi, skip, query, k, scratch) == m
        r_idx, r_dist = ref.knn_indices_cols(XT, lo, hi, skip, query, k, scratch)
        assert_array_equal(o_idx, r_idx)
        assert_array_equal(o_dist, r_dist)
        # the selection alone, on the distances the search left in its scratch
        s_idx, s_dist = np.empty(m, dtype=np.int64), np.empty(m)
        K._select_nearest(d2s.copy(), hi - lo, m, s_idx, s_dist)
        assert_array_equal(s_idx, ref.select_nearest(d2s.copy(), hi - lo, m)[0])
        assert_array_equal(s_idx, r_idx)


@SETTINGS
@given(sample_problem(), st.sampled_from(KERNEL_PARAMS), st.sampled_from([0, 1]), st.data())
def test_column_major_lwr_matches_reference(problem, kernel, degree, data):
    X, Y, Q, k = problem
    lo = data.draw(st.integers(0, X.shape[0] - 1))
    hi = data.draw(st.integers(lo + 1, X.shape[0]))
    kid, param = kernel
    kk = max(min(k, hi - lo), 1)
    settings = K.lwr_settings(kk, kid, param, degree, 1e-6)
    points = K.ColumnPoints(X, np.ascontiguousarray(X.T), Y)
    tol = 0.0 if degree == 0 else 1e-6
    for q in Q:
        out = np.empty(Y.shape[1])
        scratch = K.new_scratch(kk, X.shape[0])
        K._lwr_cols_predict(points, lo, hi, -1, q, settings, scratch, out)
        rows = np.empty(Y.shape[1])  # the row-major kernel on the same rows: every bit
        K._lwr_kernel_predict_one(X[lo:hi], Y[lo:hi], q, settings, rows)
        assert_array_equal(out, rows)
        expect = ref.lwr_cols_predict(points, lo, hi, -1, q, settings, scratch)
        assert_allclose(out, expect, rtol=tol, atol=tol * (1 + np.abs(expect).max()))


@SETTINGS
@given(sample_problem(), st.sampled_from(KERNEL_PARAMS), st.sampled_from([0, 1]))
def test_lwr_kernels_match_reference(problem, kernel, degree):
    X, Y, Q, k = problem
    kid, param = kernel
    ridge = 1e-6
    settings = K.lwr_settings(k, kid, param, degree, ridge)
    out = np.empty((len(Q), Y.shape[1]))
    K._lwr_kernel_predict_batch(X, Y, Q, settings, out)
    expected = ref.lwr_kernel_predict_batch(X, Y, Q, settings)
    tol = 0.0 if degree == 0 else 1e-6
    assert np.isfinite(out).all()
    assert_allclose(out, expected, rtol=tol, atol=tol * (1 + np.abs(expected).max()))
    one = np.empty(Y.shape[1])
    K._lwr_kernel_predict_one(X, Y, Q[0], settings, one)
    assert_array_equal(one, out[0])
    if kid == K.KERNEL_INVERSE_DISTANCE:
        K._lwr_predict_batch(X, Y, Q, k, param, degree, ridge, out)
        assert_allclose(
            out,
            ref.lwr_predict_batch(X, Y, Q, k, param, degree, ridge),
            rtol=tol,
            atol=tol * (1 + np.abs(expected).max()),
        )
        K._lwr_predict_one(X, Y, Q[-1], k, param, degree, ridge, one)
        assert_array_equal(one, out[-1])


@SETTINGS
@given(sample_problem(), st.sampled_from([0, 1]), st.integers(0, 2**32 - 1))
def test_lwr_combine_matches_reference(problem, degree, seed):
    """Precomputed (callable-kernel) weights, including zero rows and zero entries."""
    X, Y, Q, k = problem
    m = min(k, len(X))
    idx = np.empty((len(Q), m), dtype=np.int64)
    dist = np.empty((len(Q), m))
    K._knn_indices_batch(X, Q, m, idx, dist)
    rng = np.random.default_rng(seed)
    w = rng.uniform(size=dist.shape) * (rng.uniform(size=dist.shape) < 0.7)
    w[0] = 0.0
    out = np.empty((len(Q), Y.shape[1]))
    settings = K.lwr_settings(m, -1, np.nan, degree, 1e-6)
    expected = ref.lwr_combine_batch(X, Y, Q, idx, dist, w, settings)
    K._lwr_combine_batch(X, Y, Q, idx, dist, w, settings, out)
    tol = 0.0 if degree == 0 else 1e-6
    scale = 1 + np.abs(expected).max(initial=0.0)
    assert_allclose(out, expected, rtol=tol, atol=tol * scale)


def _one_point_problem(spread: float):
    """Neighbours of a query: the nearest (weight zero) apart from four weighted ones
    that sit at one point (``spread = 0``) or spread by ``spread`` around it."""
    X = np.array([[0.0, 0.0], [3.0, 7.0], [3.0, 7.0], [3.0, 7.0], [3.0, 7.0]])
    X[2:] += spread * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    Y = np.array([[1.0, 3.0], [2.0, 0.0], [-4.0, 1.0], [5.0, 2.0], [0.5, -1.0]])
    query = np.array([0.3, 0.1])
    idx, dist = ref.knn_indices(X, query, 5)
    w = np.array([0.0, 0.3, 0.7, 0.11, 0.37])
    return X, Y, query, idx, dist, w


@pytest.mark.parametrize("spread", [0.0, 1e-13, 1e-11])
def test_local_linear_on_one_point_is_the_weighted_mean(spread):
    # Centring the duplicates rounds (the nearest neighbour, weight zero, is the
    # origin of the coordinates), so their covariance is noise, not zero; a spread far
    # below sqrt(eps) of the offsets is no spread either. Both twins give the mean.
    X, Y, query, idx, dist, w = _one_point_problem(spread)
    mean = np.empty(2)
    K._weighted_mean(Y, idx, w, 5, mean)
    out = np.empty(2)
    assert not K._local_linear(X, Y, query, idx, w, 5, 1e-6, out)
    assert_array_equal(out, mean)
    value, used = ref.local_linear(X, Y, query, idx, w, 1e-6)
    assert not used
    assert_allclose(value, mean, rtol=1e-12)
    settings = K.lwr_settings(5, -1, np.nan, 1, 1e-6)
    K._lwr_combine(X, Y, query, K.NeighbourScratch(idx, dist, w, np.empty(0)), 5, settings, out)
    assert_array_equal(out, mean)
    lwr = ref.lwr_combine_batch(X, Y, query[None], idx[None], dist[None], w[None], settings)
    assert_allclose(lwr[0], mean, rtol=1e-12)


@pytest.mark.parametrize("spread", [1e-6, 0.5])
def test_local_linear_on_spread_points_fits_the_slope(spread):
    # The same neighbours spread out (by 1e-6 too, far above sqrt(eps) of their
    # offsets): the fit is used, and on targets linear in x it returns the line.
    X, _, query, idx, dist, w = _one_point_problem(spread)
    Y = np.column_stack([1.0 + X @ [2.0, -3.0], -X[:, 0]])
    line = np.array([1.0 + query @ [2.0, -3.0], -query[0]])
    mean = np.empty(2)
    K._weighted_mean(Y, idx, w, 5, mean)
    out = np.empty(2)
    assert K._local_linear(X, Y, query, idx, w, 5, 0.0, out)
    value, used = ref.local_linear(X, Y, query, idx, w, 0.0)
    assert used
    assert_allclose(out, value, rtol=1e-6)
    assert_allclose(out, line, rtol=1e-6)
    assert not np.allclose(out, mean, rtol=1e-3)
    settings = K.lwr_settings(5, -1, np.nan, 1, 0.0)
    combined = np.empty(2)
    scratch = K.NeighbourScratch(idx, dist, w, np.empty(0))
    K._lwr_combine(X, Y, query, scratch, 5, settings, combined)
    assert_array_equal(combined, out)


def test_local_linear_is_never_flat_when_the_nearest_weighs_most():
    # A query 1e-9 from a sample point: inverse-distance weights of 1e-18 for the
    # others, a weighted variance of about 1e-18, yet a real spread; the scale of the
    # test is the weighted mean offset, so the fit goes ahead (as with every built-in
    # kernel, whose nearest neighbour carries the largest weight).
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [2.0, 1.0]])
    Y = (1.0 + X @ [2.0, -3.0])[:, None]
    query = np.array([1e-9, 0.0])
    idx, dist = ref.knn_indices(X, query, 5)
    w = ref.lwr_weights(dist, K.KERNEL_INVERSE_DISTANCE, 2.0)
    assert w[1:].max() < 1e-17
    out = np.empty(1)
    assert K._local_linear(X, Y, query, idx, w, 5, 0.0, out)
    assert ref.local_linear(X, Y, query, idx, w, 0.0)[1]
    assert_allclose(out, [1.0 + 2e-9], rtol=1e-12)


@SETTINGS
@given(sample_problem(), st.sampled_from([(0, 2.0), (0, 4.0), (1, 0.8), (1, 3.0)]))
def test_nw_and_knn_mean_match_reference(problem, kernel):
    X, Y, Q, k = problem
    out = np.empty((len(Q), Y.shape[1]))
    K._nw_predict_batch(X, Y, Q, *kernel, out)
    assert_array_equal(out, ref.nw_predict_batch(X, Y, Q, *kernel))
    K._knn_mean_batch(X, Y, Q, k, out)
    assert_array_equal(out, ref.knn_mean_batch(X, Y, Q, k))
    one = np.empty(Y.shape[1])
    K._nw_predict_one(X, Y, Q[1], *kernel, one)
    assert_array_equal(one, ref.nw_predict_one(X, Y, Q[1], *kernel))
    K._knn_mean_one(X, Y, Q[1], k, one)
    assert_array_equal(one, ref.knn_mean_one(X, Y, Q[1], k))


@SETTINGS
@given(sample_problem(max_d=3), st.sampled_from([0, 1]))
def test_helper_kernels_match_reference(problem, degree):
    X, Y, Q, k = problem
    m = min(k, len(X))
    for q in Q:
        idx, dist = ref.knn_indices(X, q, m)
        out = np.full(Y.shape[1], np.nan)
        c, mean = ref.coincident_mean(X, Y, q, idx, dist)
        assert K._coincident_mean(X, Y, q, idx, dist, m, out) == c
        if c:
            assert_array_equal(out, mean)
            continue
        K._nearest_mean(Y, idx, dist, m, out)
        assert_array_equal(out, ref.nearest_mean(Y, idx, dist))
        w = np.empty(m)
        K._lwr_weights(dist, m, K.KERNEL_TRICUBE, -1.0, w)
        assert_array_equal(w, ref.lwr_weights(dist, K.KERNEL_TRICUBE, -1.0))
        for kid, param in KERNEL_PARAMS:
            h = param if param > 0 else 2 * dist[-1]
            assert K._weight(dist[-1], kid, h, dist[0]) == ref.weight(dist[-1], kid, h, dist[0])
        K._lwr_weights(dist, m, K.KERNEL_INVERSE_DISTANCE, 2.0, w)
        mean, sw = ref.weighted_mean(Y, idx, w)
        assert K._weighted_mean(Y, idx, w, m, out) == sw
        assert_array_equal(out, mean)
        value, used = ref.local_linear(X, Y, q, idx, w, 1e-6)
        assert K._local_linear(X, Y, q, idx, w, m, 1e-6, out) == used
        assert_allclose(out, value, rtol=1e-6, atol=1e-6 * (1 + np.abs(value).max()))
        settings = K.lwr_settings(m, K.KERNEL_INVERSE_DISTANCE, 2.0, degree, 1e-6)
        scratch = K.NeighbourScratch(idx, dist, w, np.empty(0))
        K._lwr_combine(X, Y, q, scratch, m, settings, out)
        expected = ref.lwr_combine(X, Y, q, scratch, m, settings)
        assert_allclose(out, expected, rtol=1e-6, atol=1e-6 * (1 + np.abs(expected).max()))
        if ref.coincident_mean(X, Y, q, idx[:m], dist[:m])[0] == 0:
            fit = np.empty_like(out)
            K._lwr_fit(X, Y, q, scratch, m, settings, fit)
            assert_array_equal(fit, out)  # no coinciding point: the fit is the combination
            expected = ref.lwr_fit(X, Y, q, scratch, m, settings)
            assert_allclose(fit, expected, rtol=1e-6, atol=1e-6 * (1 + np.abs(expected).max()))
        scratch = K.new_scratch(m)
        K._lwr_neighbours_predict(X, Y, q, settings, scratch, out)
        found = K.NeighbourScratch(
            scratch.idx.copy(), scratch.dist.copy(), np.empty(m), np.empty(0)
        )
        again = np.empty_like(out)
        K._lwr_predict_from(X, Y, q, m, settings, found, again)
        assert_array_equal(again, out)  # the search's neighbours give its prediction
        expected = ref.lwr_predict_from(X, Y, q, m, settings, found)
        assert_allclose(again, expected, rtol=1e-6, atol=1e-6 * (1 + np.abs(expected).max()))
        expected = ref.lwr_neighbours_predict(X, Y, q, settings, scratch)
        assert_allclose(out, expected, rtol=1e-6, atol=1e-6 * (1 + np.abs(expected).max()))
        sorted_idx, sorted_d = np.zeros(m, dtype=np.int64), np.zeros(m)
        r_idx, r_d = sorted_idx.copy(), sorted_d.copy()
        for i, d2 in enumerate(ref.sq_dists(X, q)[::-1]):
            pos = min(i, m - 1)
            if i >= m and not d2 < sorted_d[-1]:
                continue
            K._insert_ranked(d2, i, pos, sorted_idx, sorted_d)
            r_idx, r_d = ref.insert_ranked(d2, i, pos, r_idx, r_d)
            assert_array_equal(sorted_idx, r_idx)
            assert_array_equal(sorted_d, r_d)


def test_grouped_kernels_match_reference():
    X, y = thesis_like(120)
    lwr = LWRRegressor(group_column=4).fit(X, y)
    Q = query_points(20)
    Q[:3, 4] = 0.5  # unseen group value: fallback to all points
    Q[3] = X[7]
    points = K.GroupedPoints(lwr.X_, lwr.y_, lwr.group_offsets_, lwr.groups_, 4, lwr.X_fallback_)
    gaussian = K.lwr_settings(10, K.KERNEL_GAUSSIAN, 30.0, 1, 1e-6)
    out = np.empty(4)
    for q in Q:
        qs = np.empty(5)
        K._standardise(q, lwr.mean_, lwr.scale_, qs)
        assert_array_equal(qs, ref.standardise(q, lwr.mean_, lwr.scale_))
        assert K._group_slot(lwr.groups_, qs[4]) == ref.group_slot(lwr.groups_, qs[4])
        K._lwr_predict_one_grouped(points, qs, 10, 2.0, 0, 1e-6, out)
        assert_allclose(out, ref.lwr_predict_one_grouped(points, qs, 10, 2.0, 0, 1e-6), rtol=1e-10)
        assert_allclose(out, lwr.predict_one(q), rtol=1e-12)
        K._lwr_kernel_predict_one_grouped(points, qs, gaussian, out)
        expected = ref.lwr_kernel_predict_one_grouped(points, qs, gaussian)
        assert_allclose(out, expected, rtol=1e-6, atol=1e-6)


def test_kernels_are_callable_from_numba():
    from qlwr._numba import jit

    @jit
    def controller_step(X, Y, offsets, groups, X_fallback, mean, scale, x, out):
        q = np.empty(x.shape[0])
        K._standardise(x, mean, scale, q)
        points = K.GroupedPoints(X, Y, offsets, groups, 4, X_fallback)
        K._lwr_predict_one_grouped(points, q, 10, 2.0, 0, 1e-6, out)
        best = 0
        for a in range(out.shape[0]):
            if out[a] > out[best]:
                best = a
        return best

    X, y = thesis_like(100)
    lwr = LWRRegressor(group_column=4, scale_inputs=True).fit(X, y)
    a = lwr.export_arrays()
    out = np.empty(4)
    for x in query_points(5):
        best = controller_step(
            a["X"],
            a["y"],
            a["group_offsets"],
            a["groups"],
            a["X_fallback"],
            a["mean"],
            a["scale"],
            x,
            out,
        )
        assert best == int(np.argmax(lwr.predict_one(x)))


# --------------------------------------------------------------------------- LWR behaviour
@pytest.mark.parametrize("degree", [0, 1])
@pytest.mark.parametrize("params", ESTIMATOR_KERNELS, ids=ESTIMATOR_KERNEL_IDS)
@pytest.mark.parametrize("extra", [{}, {"scale_inputs": True}, {"group_column": 4}])
def test_sample_values_reproduced_exactly(degree, params, extra):
    X, y = thesis_like(200)
    lwr = LWRRegressor(degree=degree, **params, **extra).fit(X, y)
    assert_array_equal(lwr.predict(X), y)
    assert_array_equal(lwr.predict_one(X[5]), y[5])


@pytest.mark.parametrize("n_dup", [3, 15])
@pytest.mark.parametrize("degree", [0, 1])
def test_coinciding_points_give_their_mean(n_dup, degree):
    X, y = thesis_like(60, n_outputs=2)
    X[10 : 10 + n_dup] = X[3]  # more duplicates than neighbours when n_dup = 15
    lwr = LWRRegressor(degree=degree).fit(X, y)
    expected = y[[3, *range(10, 10 + n_dup)]].mean(axis=0)
    assert_allclose(lwr.predict(X[3:4])[0], expected, rtol=1e-12)
    nw = NadarayaWatsonRegressor(bandwidth=5.0).fit(X, y)
    assert_allclose(nw.predict(X[3:4])[0], expected, rtol=1e-12)


def test_high_power_approaches_nearest_neighbour():
    X, y = thesis_like(300)
    Q = query_points(400)
    table = KNNRegressor(n_neighbors=1).fit(X, y).predict(Q)
    errors = []
    for power in (1, 2, 4, 8, 16, 50):
        pred = LWRRegressor(power=power).fit(X, y).predict(Q)
        errors.append(np.abs(pred - table).mean())
    assert all(a > b for a, b in pairwise(errors))
    assert errors[-1] < 0.15 * errors[0]
    pred = LWRRegressor(power=400.0).fit(X, y).predict(Q)
    assert np.median(np.abs(pred - table)) < 1e-6


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(1, 5), st.booleans())
def test_degree_one_recovers_linear_functions(seed, d, scale_inputs):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 255, size=(80, d))
    A = rng.normal(size=(d, 3))
    b = rng.normal(size=3) * 10
    y = X @ A + b
    Q = rng.uniform(60, 195, size=(30, d))  # well inside the hull
    exact = Q @ A + b
    scale = 1 + np.abs(exact).max()
    fit = LWRRegressor(degree=1, ridge=0.0, scale_inputs=scale_inputs).fit(X, y)
    assert_allclose(fit.predict(Q), exact, atol=1e-8 * scale)
    fit = LWRRegressor(degree=1, scale_inputs=scale_inputs).fit(X, y)  # default ridge
    assert_allclose(fit.predict(Q), exact, atol=1e-3 * scale)
    gauss = LWRRegressor(degree=1, kernel="gaussian", bandwidth=50.0, ridge=0.0).fit(X, y)
    assert_allclose(gauss.predict(Q), exact, atol=1e-8 * scale)


@pytest.mark.parametrize("ridge", [1e-6, 0.0])
def test_degree_one_stable_with_degenerate_neighbours(ridge):
    rng = np.random.default_rng(3)
    t = rng.uniform(0, 1, size=30)
    on_line = np.outer(t, [1.0, 2.0, -1.0, 0.5]) + 7.0
    y = np.column_stack([3 * t + 1, np.sin(5 * t)])
    Q = rng.uniform(0, 10, size=(50, 4))
    pred = LWRRegressor(degree=1, ridge=ridge).fit(on_line, y).predict(Q)
    assert np.isfinite(pred).all()
    assert np.abs(pred).max() < 1e6
    # along the line, the (linear) first target is recovered; with ridge=0 the
    # singular system falls back to the weighted mean instead
    Q_line = np.outer([0.25, 0.5, 0.75], [1.0, 2.0, -1.0, 0.5]) + 7.0
    assert_allclose(
        LWRRegressor(degree=1, ridge=ridge).fit(on_line, y).predict(Q_line)[:, 0],
        [1.75, 2.5, 3.25],
        atol=1e-3 if ridge > 0 else 0.1,
    )
    # all identical but one
    same = np.tile([1.0, 2.0, 3.0, 4.0], (12, 1))
    same[5] = [2.0, 2.0, 3.0, 4.0]
    y_same = rng.normal(size=(12, 2))
    pred = LWRRegressor(degree=1, ridge=ridge).fit(same, y_same).predict(Q)
    assert np.isfinite(pred).all()
    # all identical: the mean of the 10 (equally near) neighbours is the only answer
    ident = np.tile([1.0, 2.0, 3.0, 4.0], (12, 1))
    pred = LWRRegressor(degree=1, ridge=ridge).fit(ident, y_same).predict(Q)
    assert_allclose(pred, np.tile(y_same[:10].mean(axis=0), (len(Q), 1)), rtol=1e-12)


def test_callable_kernel_matches_builtin():
    X, y = thesis_like(150)
    Q = np.concatenate([query_points(50), X[:5]])
    for degree in (0, 1):
        fast = LWRRegressor(power=3.0, degree=degree).fit(X, y).predict(Q)
        slow_est = LWRRegressor(
            kernel=get_weight_function("inverse_distance", power=3.0), degree=degree
        )
        assert_allclose(slow_est.fit(X, y).predict(Q), fast, rtol=1e-9, atol=1e-9)
        fast = LWRRegressor(kernel="gaussian", bandwidth=30.0, degree=degree).fit(X, y)
        slow = LWRRegressor(kernel=get_weight_function("gaussian", bandwidth=30.0), degree=degree)
        assert_allclose(slow.fit(X, y).predict(Q), fast.predict(Q), rtol=1e-9, atol=1e-9)


def test_all_zero_weights_fall_back_to_nearest_neighbour():
    X, y = thesis_like(100)
    Q = query_points(50)
    nearest = KNNRegressor(n_neighbors=1).fit(X, y).predict(Q)
    for degree in (0, 1):
        tiny = LWRRegressor(kernel="tricube", bandwidth=1e-3, degree=degree).fit(X, y)
        assert_allclose(tiny.predict(Q), nearest, rtol=1e-12)
        narrow = LWRRegressor(kernel="gaussian", bandwidth=1e-6, degree=degree).fit(X, y)
        assert_allclose(narrow.predict(Q), nearest, rtol=1e-12)
        zero = LWRRegressor(kernel=lambda d: np.zeros_like(d), degree=degree).fit(X, y)
        assert_allclose(zero.predict(Q), nearest, rtol=1e-12)
    far = NadarayaWatsonRegressor(bandwidth=1e-3).fit(X, y).predict(Q + 1e4)
    assert np.isfinite(far).all()


def test_grouped_regression_uses_only_same_group():
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(0, 255, size=(200, 4)), np.repeat([0.0, 1.0], 100)])
    y = np.where(X[:, 4:] == 1.0, 1000.0, 0.0) + rng.uniform(0, 1, size=(200, 2))
    Q = query_points(100)
    for est in (
        LWRRegressor(group_column=4),
        LWRRegressor(group_column=-1, degree=1),
        KNNRegressor(group_column=4),
        NadarayaWatsonRegressor(group_column=4, bandwidth=100.0),
    ):
        pred = est.fit(X, y).predict(Q)
        bumped = Q[:, 4] == 1.0
        assert (np.abs(pred[bumped] - 1000) < 10).all(), type(est).__name__
        assert (np.abs(pred[~bumped]) < 10).all(), type(est).__name__
        assert_allclose([est.predict_one(q) for q in Q[:5]], pred[:5], rtol=1e-12)
    # without grouping, bumped and unbumped neighbours mix
    mixed = LWRRegressor().fit(X, y).predict(Q)
    assert ((mixed > 10) & (mixed < 990)).any()
    # an unseen group value falls back to all points with that column ignored
    lwr = LWRRegressor(group_column=4).fit(X, y)
    Qu = Q.copy()
    Qu[:, 4] = 0.5
    no_col = LWRRegressor().fit(X[:, :4], y).predict(Q[:, :4])
    assert_allclose(lwr.predict(Qu), no_col, rtol=1e-12)


def test_group_scale_weights_the_column():
    X, y = thesis_like(150)
    Q = query_points(60)
    ignored = LWRRegressor(group_column=4, group_scale=0.0).fit(X, y).predict(Q)
    assert_allclose(ignored, LWRRegressor().fit(X[:, :4], y).predict(Q[:, :4]), rtol=1e-12)
    same = LWRRegressor(group_column=4, group_scale=1.0).fit(X, y).predict(Q)
    assert_allclose(same, LWRRegressor().fit(X, y).predict(Q), rtol=1e-12)
    huge = LWRRegressor(group_column=4, group_scale=1e6).fit(X, y).predict(Q)
    split = LWRRegressor(group_column=4).fit(X, y).predict(Q)
    assert_allclose(huge, split, rtol=1e-6, atol=1e-6)


def test_small_group_uses_all_of_its_points():
    X, y = thesis_like(50)
    X[:, 4] = 0.0
    X[:3, 4] = 1.0  # only three bumped sample points, n_neighbors=10
    lwr = LWRRegressor(group_column=4, power=0.0).fit(X, y)
    q = X[0].copy()
    q[:4] += 1.0
    assert_allclose(lwr.predict_one(q), y[:3].mean(axis=0), rtol=1e-12)


def test_scale_inputs_makes_predictions_unit_free():
    X, y = thesis_like(150)
    Q = query_points(40)
    factors = np.array([1.0, 1000.0, 0.001, 7.0, 1.0])
    a = LWRRegressor(scale_inputs=True, group_column=4).fit(X, y).predict(Q)
    b = LWRRegressor(scale_inputs=True, group_column=4).fit(X * factors, y).predict(Q * factors)
    assert_allclose(a, b, rtol=1e-9, atol=1e-9)


def test_knn_matches_scikit_learn():
    X, y = thesis_like(200)
    Q = query_points(50)
    ours = KNNRegressor(n_neighbors=5).fit(X, y).predict(Q)
    theirs = KNeighborsRegressor(n_neighbors=5, algorithm="brute").fit(X, y).predict(Q)
    assert_allclose(ours, theirs, rtol=1e-12)


def test_nadaraya_watson_limits():
    X, y = thesis_like(100)
    Q = query_points(20)
    wide = NadarayaWatsonRegressor(bandwidth=1e9).fit(X, y).predict(Q)
    assert_allclose(wide, np.tile(y.mean(axis=0), (len(Q), 1)), rtol=1e-6, atol=1e-9)
    idw = NadarayaWatsonRegressor(kernel="inverse_distance", power=0.0).fit(X, y).predict(Q)
    assert_allclose(idw, np.tile(y.mean(axis=0), (len(Q), 1)), rtol=1e-9, atol=1e-12)
    assert_array_equal(NadarayaWatsonRegressor(kernel="inverse_distance").fit(X, y).predict(X), y)


def test_single_output_shapes():
    X, y = thesis_like(60)
    for est in (LWRRegressor(), NadarayaWatsonRegressor(), KNNRegressor()):
        est.fit(X, y[:, 0])
        assert est.predict(X[:4]).shape == (4,)
        assert isinstance(est.predict_one(X[0]), float)
        est.fit(X, y[:, :1])
        assert est.predict(X[:4]).shape == (4, 1)
        assert est.predict_one(X[0]).shape == (1,)


# --------------------------------------------------------------------------- errors
def test_bad_inputs_raise_clear_errors():
    X, y = thesis_like(30)
    lwr = LWRRegressor()
    with pytest.raises(NotFittedError):
        lwr.predict(X)
    with pytest.raises(NotFittedError):
        lwr.predict_one(X[0])
    with pytest.raises(ValueError, match=r"n_neighbors=10.*n_samples=5"):
        LWRRegressor().fit(X[:5], y[:5])
    with pytest.raises(ValueError, match=r"n_neighbors=6.*n_samples=5"):
        KNNRegressor(n_neighbors=6).fit(X[:5], y[:5])
    with pytest.raises(ValueError, match="2D array"):
        lwr.fit(X[:, 0], y)
    bad = X.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        lwr.fit(bad, y)
    bad_y = y.copy()
    bad_y[0, 0] = np.inf
    with pytest.raises(ValueError, match="infinity"):
        lwr.fit(X, bad_y)
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        lwr.fit(X, y[:-1])
    lwr.fit(X, y)
    with pytest.raises(ValueError, match="X has 4 features, but LWRRegressor is expecting 5"):
        lwr.predict(X[:, :4])
    with pytest.raises(ValueError, match=r"x has shape \(4,\).*expecting \(5,\)"):
        lwr.predict_one(X[0, :4])
    with pytest.raises(ValueError, match="NaN"):
        lwr.predict(bad)
    with pytest.raises(ValueError, match="NaN"):
        lwr.predict_one(bad[3])


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"power": -1.0}, "power"),
        ({"power": np.nan}, "power"),
        ({"degree": 2}, "degree"),
        ({"n_neighbors": 0}, "n_neighbors"),
        ({"n_neighbors": 2.5}, "n_neighbors"),
        ({"kernel": "epanechnikov"}, "kernel"),
        ({"kernel": "gaussian"}, "bandwidth"),
        ({"kernel": "tricube", "bandwidth": -1.0}, "bandwidth"),
        ({"ridge": -1e-3}, "ridge"),
        ({"group_column": 5}, "group_column"),
        ({"group_column": 1.5}, "group_column"),
        ({"group_column": 4, "group_scale": -1.0}, "group_scale"),
    ],
)
def test_bad_parameters_raise_at_fit(params, match):
    X, y = thesis_like(30)
    with pytest.raises(ValueError, match=match):
        LWRRegressor(**params).fit(X, y)


def test_bad_estimator_parameters_of_baselines():
    X, y = thesis_like(30)
    with pytest.raises(ValueError, match="kernel"):
        NadarayaWatsonRegressor(kernel="tricube").fit(X, y)
    with pytest.raises(ValueError, match="bandwidth"):
        NadarayaWatsonRegressor(bandwidth=0.0).fit(X, y)
    with pytest.raises(ValueError, match="hidden_layer_sizes"):
        MLPApproximator(hidden_layer_sizes="huge").fit(X, y)
    with pytest.raises(ValueError, match="hidden_layer_sizes"):
        MLPApproximator(hidden_layer_sizes=(3, 0)).fit(X, y)
    with pytest.raises(ValueError, match="negative, NaN or infinite"):
        LWRRegressor(kernel=lambda d: -d).fit(X, y).predict(X + 0.5)
    with pytest.raises(ValueError, match="shape"):
        LWRRegressor(kernel=lambda d: d[:, :1]).fit(X, y).predict(X + 0.5)
    with pytest.raises(ValueError, match="callable kernel cannot be exported"):
        LWRRegressor(kernel=np.exp).fit(X, y).export_arrays()
    with pytest.raises(ValueError, match="unknown kernel"):
        kernel_id("box")


def test_knn_indices_wrapper():
    X = np.array([[0.0, 0.0], [3.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    idx, dist = knn_indices(X, np.array([1.0, 0.0]), 3)
    assert idx.tolist() == [2, 3, 0]
    assert dist.tolist() == [0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="k=5 is larger"):
        knn_indices(X, np.zeros(2), 5)
    with pytest.raises(ValueError, match="matching length"):
        knn_indices(X, np.zeros(3), 1)


# --------------------------------------------------------------------------- export
@pytest.mark.parametrize(
    "est",
    [
        LWRRegressor(),
        LWRRegressor(degree=1, kernel="tricube", scale_inputs=True, group_column=4),
        LWRRegressor(kernel="gaussian", bandwidth=20.0, group_column=-1, group_scale=3.0),
        NadarayaWatsonRegressor(kernel="inverse_distance", power=3.0, group_column=4),
        KNNRegressor(n_neighbors=4, scale_inputs=True),
    ],
    ids=lambda e: type(e).__name__,
)
def test_export_roundtrip_gives_identical_predictions(est):
    X, y = thesis_like(120)
    Q = query_points(80)
    Q[:4, 4] = 2.0  # unseen group value
    est.fit(X, y)
    back = type(est).from_arrays(roundtrip_npz(est.export_arrays()))
    assert_array_equal(back.predict(Q), est.predict(Q))
    assert_array_equal(back.predict_one(Q[0]), est.predict_one(Q[0]))
    params, back_params = est.get_params(), back.get_params()
    assert back_params.pop("group_column") in (None, est.group_column_)  # made non-negative
    params.pop("group_column")
    assert back_params == params
    with pytest.raises(ValueError, match="exported by"):
        MLPApproximator.from_arrays(est.export_arrays())


# --------------------------------------------------------------------------- MLP
def _fit_quietly(est, X, y):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return est.fit(X, y)


@pytest.mark.parametrize("n", [300, 1000])
def test_mlp_sizes_follow_the_thesis(n):
    X, y = thesis_like(n)
    small = _fit_quietly(MLPApproximator(max_iter=30, random_state=0), X, y)
    assert small.n_weights_ <= n / 10
    assert len(small.hidden_layer_sizes_) == 1
    bigger = (small.hidden_layer_sizes_[0] + 1,)
    assert count_weights(5, bigger, 4) > n / 10  # the largest such network
    assert small.n_weights_ == sum(c.size for c in small.coefs_) + sum(
        b.size for b in small.intercepts_
    )
    big = _fit_quietly(MLPApproximator("oversized", max_iter=30, random_state=0), X, y)
    assert big.n_weights_ > n
    assert big.n_weights_ <= 1.5 * n + count_weights(5, (1,), 4)
    explicit = _fit_quietly(MLPApproximator((4, 3), max_iter=30, random_state=0), X, y)
    assert explicit.hidden_layer_sizes_ == (4, 3)
    assert explicit.n_weights_ == count_weights(5, (4, 3), 4)
    tiny = _fit_quietly(MLPApproximator(max_iter=30, random_state=0), X[:20], y[:20])
    assert tiny.hidden_layer_sizes_ == (1,)


@pytest.mark.parametrize("single", [False, True])
def test_mlp_export_roundtrip(single):
    X, y = thesis_like(200)
    if single:
        y = y[:, 0]
    Q = query_points(50)
    net = _fit_quietly(MLPApproximator(max_iter=100, random_state=1), X, y)
    sk = net.mlp_.predict((Q - net.x_mean_) / net.x_scale_).reshape(len(Q), -1)
    assert_allclose(
        net.predict(Q).reshape(len(Q), -1), sk * net.y_scale_ + net.y_mean_, rtol=1e-12, atol=1e-12
    )
    back = MLPApproximator.from_arrays(roundtrip_npz(net.export_arrays()))
    assert_array_equal(back.predict(Q), net.predict(Q))
    assert back.n_weights_ == net.n_weights_
    assert not hasattr(back, "mlp_")


def test_oversized_mlp_reproduces_samples_better_than_rule_of_thumb():
    X, y = thesis_like(150, n_outputs=1)
    y = y[:, 0]
    small = _fit_quietly(MLPApproximator(max_iter=400, random_state=0), X, y)
    big = _fit_quietly(MLPApproximator("oversized", max_iter=400, random_state=0), X, y)
    assert big.score(X, y) > small.score(X, y)


def test_an_unconverged_network_is_recorded_not_warned():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 255, size=(200, 5))
    y = rng.normal(size=(200, 4))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        short = MLPApproximator(random_state=0, max_iter=3).fit(X, y)
    assert short.converged_ is False and short.n_iter_ == 3
    line = 2.0 * X[:, 0] + 1.0
    easy = MLPApproximator(1, activation="identity", random_state=0, max_iter=5000).fit(X, line)
    assert easy.converged_ is True and easy.n_iter_ < 5000


def test_the_iteration_limit_of_a_fit_is_bounded_before_work():
    from qlwr.approx.mlp import MAX_ITERATIONS

    rng = np.random.default_rng(0)
    X, y = rng.uniform(0, 255, size=(50, 5)), rng.normal(size=(50, 4))
    with pytest.raises(ValueError, match=r"max_iter: expected an integer in \[1, 100,000\]"):
        MLPApproximator(max_iter=MAX_ITERATIONS + 1).fit(X, y)
    assert MLPApproximator(random_state=0, max_iter=2).fit(X, y).n_iter_ == 2
