"""The LWR controllers' candidate rows per reading cell (qlwr.control.cells).

The lists must give the neighbours of a full scan bit for bit, for every query a
cell can hold: on bin edges, at box corners, on sample points, between coinciding
points. The lists themselves are compared with their NumPy twin.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from qlwr.approx import KNNRegressor, LWRRegressor
from qlwr.approx import _kernels as K
from qlwr.control import KNNController, LWRController
from qlwr.control.cells import (
    EDGE_SETS,
    MAX_CELLS,
    READING_MAX,
    _reading_cell,
    cell_lists,
    edges_for,
    no_cells,
)
from qlwr.control.policy import _policy_actions
from qlwr.learn import Quantizer
from qlwr.sim.rng import make_state

from reference import approx as ref_approx
from reference import control as ref

FINE = np.array(EDGE_SETS[0])
COARSE = np.array([0.0, 8.0, 30.0, 100.0, READING_MAX])


def grouped(rng, n_ir, sizes, integer=True):
    """Sample points of ``len(sizes)`` groups (the group code in the last column),
    with coinciding points and points on bin edges among them."""
    blocks = []
    for g, n in enumerate(sizes):
        x = rng.uniform(0, READING_MAX, size=(n, n_ir)) * rng.random((n, 1)) ** 2
        if integer:
            x = np.rint(x)
        x[: n // 8] = rng.choice(FINE, size=(n // 8, n_ir))  # on the edges
        if n >= 12:
            x[n // 8 : n // 8 + 3] = x[n // 8 + 3]  # four coinciding points
        blocks.append(np.column_stack([x, np.full(n, float(g))]))
    X = np.vstack(blocks)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    return X, offsets


def queries(rng, X, n_ir, n):
    """Raw readings: integers, edges, box corners, sample points, and in between."""
    q = np.rint(rng.uniform(0, READING_MAX, size=(n, n_ir)) * rng.random((n, 1)) ** 2)
    q[: n // 5] = rng.choice(FINE, size=(n // 5, n_ir))
    q[n // 5 : 2 * n // 5] = X[rng.integers(0, len(X), n // 5), :n_ir]
    q[2 * n // 5 : 3 * n // 5] += rng.uniform(-0.5, 0.5, size=(n // 5, n_ir))
    return np.clip(q, 0.0, READING_MAX)


@pytest.mark.parametrize(
    ("n_ir", "edges", "sizes", "k"),
    [(3, COARSE, (40, 25), 10), (2, FINE, (60, 7, 1), 10), (3, COARSE, (30,), 1)],
)
def test_lists_match_twin(n_ir, edges, sizes, k):
    rng = np.random.default_rng(n_ir + len(sizes))
    X, offsets = grouped(rng, n_ir, sizes)
    mean = np.append(rng.uniform(-5, 5, n_ir), 0.0)
    scale = np.append(rng.uniform(0.5, 40, n_ir), 1.0)
    Xs = (X - mean) / scale
    cells = cell_lists(Xs, offsets, n_ir, mean, scale, k, edges)
    starts, rows = ref.cell_lists(Xs, offsets, n_ir, mean, scale, k, edges)
    assert_array_equal(cells.starts, starts)
    assert_array_equal(cells.rows, rows)
    assert cells.rows.dtype == np.int32
    n_cells = (len(edges) - 1) ** n_ir
    counts = np.diff(cells.starts).reshape(len(sizes), n_cells)
    # every cell lists at least k rows of its group (or the whole group)
    assert (counts >= np.minimum(k, np.array(sizes))[:, None]).all()
    assert (counts <= np.array(sizes)[:, None]).all()


@pytest.mark.parametrize("standardised", [False, True])
@pytest.mark.parametrize("k", [1, 3, 10])
def test_listed_search_is_the_scan(standardised, k):
    rng = np.random.default_rng(k + 10 * standardised)
    n_ir = 4
    X, offsets = grouped(rng, n_ir, (120, 45, 9), integer=not standardised)
    if standardised:
        mean = np.append(X[:, :n_ir].mean(axis=0), 0.0)
        scale = np.append(X[:, :n_ir].std(axis=0), 1.0)
    else:
        mean, scale = np.zeros(n_ir + 1), np.ones(n_ir + 1)
    Xs = (X - mean) / scale
    XT = np.ascontiguousarray(Xs.T)
    cells = cell_lists(Xs, offsets, n_ir, mean, scale, k)
    n_cells = (len(cells.edges) - 1) ** n_ir
    listed_sizes = []
    for g in range(len(offsets) - 1):
        lo, hi = offsets[g], offsets[g + 1]
        Xg = np.ascontiguousarray(Xs[lo:hi])
        for raw in queries(rng, X[lo:hi], n_ir, 300):
            cell = _reading_cell(raw, n_ir, cells.edges)
            assert cell >= 0
            q = (np.append(raw, float(g)) - mean) / scale
            at = g * n_cells + cell
            rows = cells.rows[cells.starts[at] : cells.starts[at + 1]]
            listed_sizes.append(len(rows))
            listed = K.new_scratch(k, hi - lo)
            scan = K.new_scratch(k, hi - lo)
            m1 = K._knn_indices_listed(Xg, rows, n_ir, q, k, listed)
            m2 = K._knn_indices_cols(XT, lo, hi, n_ir, q, k, scan)
            assert m1 == m2 == min(k, hi - lo)
            assert_array_equal(listed.idx[:m1], scan.idx[:m2])
            assert_array_equal(listed.dist[:m1], scan.dist[:m2])
            twin_idx, twin_dist = ref_approx.knn_indices_listed(Xg, rows, n_ir, q, k)
            assert_array_equal(listed.idx[:m1], twin_idx)
            assert_array_equal(listed.dist[:m1], twin_dist)
    # the lists are much shorter than the groups they replace a scan of
    assert np.mean(listed_sizes) < 0.6 * np.mean(np.diff(offsets))


def test_insert_ranked_matches_twin():
    rng = np.random.default_rng(2)
    for _ in range(200):
        m = int(rng.integers(1, 8))
        d = rng.choice([0.0, 1.0, 2.0, 4.0], size=m).tolist()
        keys = sorted(zip(d, rng.permutation(50)[:m].tolist(), strict=True))  # ties by row
        dist = np.array([d for d, _ in keys])
        idx = np.array([i for _, i in keys], dtype=np.int64)
        d2, i, pos = float(rng.choice([0.0, 1.0, 2.0, 3.0])), int(rng.integers(0, 60)), m - 1
        want_idx, want_dist = ref_approx.insert_ranked(d2, i, pos, idx, dist)
        K._insert_ranked(d2, i, pos, idx, dist)
        assert_array_equal(idx, want_idx)
        assert_array_equal(dist, want_dist)


@pytest.mark.parametrize("degree", [0, 1])
def test_listed_prediction_is_the_scans(degree):
    rng = np.random.default_rng(degree)
    X, offsets = grouped(rng, 4, (90, 30))
    Y = rng.normal(size=(len(X), 4))
    points = K.ColumnPoints(X, np.ascontiguousarray(X.T), Y)
    cells = cell_lists(X, offsets, 4, np.zeros(5), np.ones(5), 10)
    settings = K.lwr_settings(10, K.KERNEL_INVERSE_DISTANCE, 2.0, degree, 1e-6)
    n_cells = (len(cells.edges) - 1) ** 4
    for g in range(2):
        lo, hi = offsets[g], offsets[g + 1]
        for raw in queries(rng, X[lo:hi], 4, 100):
            q = np.append(raw, float(g))
            at = g * n_cells + _reading_cell(raw, 4, cells.edges)
            rows = cells.rows[cells.starts[at] : cells.starts[at + 1]]
            listed, scan = np.empty(4), np.empty(4)
            Xg, Yg = X[lo:hi], Y[lo:hi]
            K._lwr_listed_predict(Xg, Yg, rows, 4, q, settings, K.new_scratch(10, hi - lo), listed)
            K._lwr_cols_predict(points, lo, hi, 4, q, settings, K.new_scratch(10, hi - lo), scan)
            assert_array_equal(listed, scan)
            twin = ref_approx.lwr_listed_predict(Xg, Yg, rows, 4, q, settings)
            tol = 0.0 if degree == 0 else 1e-6
            np.testing.assert_allclose(listed, twin, rtol=tol, atol=tol * (1 + np.abs(twin).max()))


def test_a_list_missing_a_neighbour_gives_other_neighbours():
    # the search trusts its list: drop the nearest row and the answer changes
    rng = np.random.default_rng(5)
    X, offsets = grouped(rng, 4, (80,))
    cells = cell_lists(X, offsets, 4, np.zeros(5), np.ones(5), 3)
    raw = X[20, :4]
    q = np.append(raw, 0.0)
    cell = _reading_cell(raw, 4, cells.edges)
    rows = cells.rows[cells.starts[cell] : cells.starts[cell + 1]]
    full, cut = K.new_scratch(3, 80), K.new_scratch(3, 80)
    K._knn_indices_listed(X, rows, 4, q, 3, full)
    K._knn_indices_listed(X, rows[rows != full.idx[0]], 4, q, 3, cut)
    assert full.idx[0] not in cut.idx


def test_reading_cell_bins():
    edges = FINE
    n_bins = len(edges) - 1
    for v in [0.0, 0.5, 1.0, 1.0000001, 7.9, 8.0, 191.0, 192.0, 192.5, READING_MAX]:
        want = max(int(np.searchsorted(edges, v, side="left")) - 1, 0)
        obs = np.array([v, 0.0, 0.0, 0.0])
        assert _reading_cell(obs, 4, edges) == want
        obs = np.array([0.0, 0.0, 0.0, v])
        assert _reading_cell(obs, 4, edges) == want * n_bins**3
    for bad in [-1e-9, READING_MAX + 0.5, np.nan, np.inf]:
        assert _reading_cell(np.array([3.0, bad, 3.0, 3.0]), 4, edges) == -1


def test_edges_for_the_number_of_readings():
    assert len(edges_for(4)) - 1 == 10
    for n_ir in range(1, 9):
        edges = edges_for(n_ir)
        assert edges is not None and (len(edges) - 1) ** n_ir <= MAX_CELLS
    assert edges_for(20) is None
    X, offsets = grouped(np.random.default_rng(0), 4, (20,))
    bad = np.ones(5)
    bad[2] = 0.0
    assert cell_lists(X, offsets, 4, np.zeros(5), bad, 3).starts.shape == (1,)


def fitted_lwr(degree, scale_inputs, group="separate"):
    rng = np.random.default_rng(degree + 2 * scale_inputs)
    X, _ = grouped(rng, 4, (200, 60))
    Y = rng.normal(size=(len(X), 4)) + X[:, :4] @ rng.normal(size=(4, 4)) / 100
    kw = {"group_column": 4} if group == "separate" else {"group_column": None}
    est = LWRRegressor(n_neighbors=10, degree=degree, scale_inputs=scale_inputs, **kw)
    return LWRController(est.fit(X, Y), Quantizer())


@pytest.mark.parametrize(("degree", "scale_inputs"), [(0, False), (1, False), (0, True)])
def test_controller_with_cells_acts_as_the_scan(degree, scale_inputs):
    ctrl = fitted_lwr(degree, scale_inputs)
    spec = ctrl.kernel_spec()
    assert spec.cell_starts.shape[0] > 1  # the lists are there
    none = no_cells()
    scan = spec._replace(cell_edges=none.edges, cell_starts=none.starts, cell_rows=none.rows)
    rng = np.random.default_rng(1)
    obs = np.zeros((600, 8))
    obs[:, :4] = queries(rng, ctrl.estimator.X_[:, :4], 4, 600)
    obs[::3, 4:] = rng.random((200, 4)) < 0.3
    obs[:8, 1] = [-1.0, 256.0, 300.0, -0.25, 1e3, 1e6, 254.5, 255.0]  # no cell: a scan
    out = []
    for s in (spec, scan):
        actions = np.zeros(len(obs), dtype=np.int64)
        q = np.zeros((len(obs), 4))
        _policy_actions(obs, make_state(0), s, actions, q)
        out.append((actions, q))
    assert_array_equal(out[0][0], out[1][0])
    assert_array_equal(out[0][1], out[1][1])


def test_only_grouped_lwr_has_cells():
    assert fitted_lwr(0, False, group=None).kernel_spec().cell_starts.shape == (1,)
    rng = np.random.default_rng(0)
    X, _ = grouped(rng, 4, (50, 20))
    knn = KNNController(
        KNNRegressor(n_neighbors=3, group_column=4).fit(X, rng.normal(size=(70, 4)))
    )
    assert knn.kernel_spec().cell_starts.shape == (1,)
