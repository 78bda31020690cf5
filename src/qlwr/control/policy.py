"""The one numba kernel that turns an observation into an action, for every controller.

:func:`_policy_action` dispatches over the controller kinds (random, forward, Q-table,
neighbour regression, neural network) so that the evaluation kernels of
:mod:`qlwr.control.evaluate` drive any built-in controller inside one compiled loop,
with no Python per step. A controller describes itself to the kernel by a
:class:`ControllerSpec`, a ``typing.NamedTuple`` of 19 arrays with the same types for
every kind (unused arrays are tiny placeholders), so one compiled evaluation kernel
serves all controllers::

    cparams, q, thresholds, X, Y, offsets, groups, X_fallback, mean, scale,
    mlp_sizes, mlp_w, y_mean, y_scale, points, XT, cell_edges, cell_starts, cell_rows

(``XT`` is ``X`` transposed, C-ordered, for the column-major neighbour search; the
``cell_*`` arrays are an LWR controller's candidate rows per reading cell,
:mod:`qlwr.control.cells`.)

``cparams`` is a float64 parameter vector indexed by the ``C_*`` constants below
(kind, number of actions, bump mode, group column, neighbours, regression kind,
weighting kernel and its parameter, local-fit degree, ridge, activation, the
lengths of the per-robot work arrays and where its distances start). The call is::

    action = _policy_action(obs, rng, spec, work, iwork)

with ``obs`` the observation (IR readings then bump switches), ``rng`` a xoshiro
state (``qlwr.sim.rng``; only the random controller draws from it) and ``work``
(float64, ``cparams[C_WORK]`` long) and ``iwork`` (int64, ``cparams[C_IWORK]``) the
robot's own scratch; ``work[:n_actions]`` receives the Q-values the action was
chosen from (left untouched by the random and forward controllers).

What each kind computes:

* ``KIND_RANDOM``: ``rand_int(rng, n_actions)``.
* ``KIND_FORWARD``: action 0.
* ``KIND_TABLE``: the row of ``q`` of the quantised state (``qlwr.learn.quantize``;
  with ``points`` of one row per state, the nearest-centroid mode).
* ``KIND_REGRESSION``: the query is the IR readings followed by the bump code of
  the quantised state (the sample-point layout of
  :meth:`qlwr.learn.trainer.TrainResult.sample_points`), standardised with
  ``mean`` and ``scale``; with a group column and groups it only sees the sample
  points of its own group (``X_fallback`` when its group is unknown); then LWR
  (``REG_LWR``), the uniform k-NN mean (``REG_KNN``) or Nadaraya-Watson kernel
  regression over all points (``REG_NW``), calling the very kernels of
  :mod:`qlwr.approx._kernels` the estimators use, so the Q-values are exactly the
  estimators' ``predict_one``. LWR with the bump code as its group column searches
  only its reading cell's candidate rows (:mod:`qlwr.control.cells`): the same
  neighbours, bit for bit.
* ``KIND_MLP``: the same query standardised, a forward pass through the layers
  (``mlp_sizes`` are the layer widths from input to output; ``mlp_w`` holds each
  layer's weights, row-major ``(n_in, n_out)``, then its biases), de-standardised
  with ``y_scale`` and ``y_mean``.
* ``KIND_NET``: a network on the whole observation (IR readings and switches, no
  quantiser): ``(obs - mean) / scale``, then the same forward pass; its outputs are
  the scores (a policy network's logits, a Q-network's values) as they are.

The action is the lowest-index action with the largest Q-value (ties broken
deterministically, as in the trainer's greedy policy).

Work layout: ``work[0:A]`` Q-values (``A`` actions), ``work[A:A + d]`` the query
(``d = n_ir + 1``; for ``KIND_NET`` the network's inputs), then
``2 * max(k, widest hidden layer)`` entries for neighbour distances and weights, or
the two activation buffers of the network, then (from ``cparams[C_D2]``) one squared
distance per sample point for the neighbour search; ``iwork`` holds ``k`` neighbour
indices.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import NamedTuple

import numpy as np

from qlwr._numba import jit, jit_inline, jit_step
from qlwr.approx._kernels import (
    ColumnPoints,
    LWRSettings,
    NeighbourScratch,
    _knn_mean_one,
    _lwr_cols_predict,
    _lwr_listed_predict,
    _lwr_neighbours_predict,
    _nw_predict_one,
)
from qlwr.control.cells import _reading_cell, cell_lists, no_cells
from qlwr.control.input_maps import MAP_COUNTS, InputMap, _map_reading
from qlwr.learn.quantize import _grid_state, _nearest_state
from qlwr.sim.rng import rand_int

# Controller kinds (cparams[C_KIND]).
KIND_RANDOM = 0
KIND_FORWARD = 1
KIND_TABLE = 2
KIND_REGRESSION = 3
KIND_MLP = 4
KIND_NET = 5

# Regression kinds (cparams[C_REG]).
REG_LWR = 0
REG_KNN = 1
REG_NW = 2

# Hidden-layer activations (cparams[C_ACTIVATION]), as scikit-learn names them.
ACT_IDENTITY = 0
ACT_LOGISTIC = 1
ACT_TANH = 2
ACT_RELU = 3
ACTIVATION_IDS: dict[str, int] = {
    "identity": ACT_IDENTITY,
    "logistic": ACT_LOGISTIC,
    "tanh": ACT_TANH,
    "relu": ACT_RELU,
}

# Entries of the float64 controller parameter vector.
C_KIND = 0
C_N_ACTIONS = 1
C_BUMP_EACH = 2  # 1.0: one bump bit per switch; 0.0: one bit for any switch
C_GROUP_COL = 3  # column with infinite feature weighting, -1 for none
C_K = 4  # neighbours
C_REG = 5
C_KERNEL = 6  # weighting kernel id of qlwr.approx._kernels
C_PARAM = 7  # its parameter (power or bandwidth)
C_DEGREE = 8  # 0 weighted mean, 1 local linear
C_RIDGE = 9
C_ACTIVATION = 10
C_WORK = 11  # length of the float64 work array
C_IWORK = 12  # length of the int64 work array
C_D2 = 13  # where the squared distances of the neighbour search start in the work array
C_INPUT_MAP = 14  # the map of the IR readings in the query (qlwr.control.input_maps)
C_MAP_GAIN = 15  # its IR gain, ray length and largest reading
C_MAP_RANGE = 16
C_MAP_TOP = 17
N_CPARAMS = 18


# --------------------------------------------------------------------------- kernels
@jit_step
def _argmax(values):
    """Index of the largest entry, the lowest index among ties."""
    best = values[0]
    a = 0
    for i in range(1, values.shape[0]):
        if values[i] > best:
            best = values[i]
            a = i
    return a


@jit_step
def _spec_settings(cparams):
    """The regression's :class:`~qlwr.approx._kernels.LWRSettings`, from ``cparams``.

    The packed settings are rebuilt from the parameter vector at each query rather
    than stored in the :class:`ControllerSpec`: the evaluation kernels run the
    policy inside ``prange`` loops, and numba cannot hand a spec holding a nested
    tuple of scalars to a parallel loop's body (numba issues #4846 and #10140).
    """
    return LWRSettings(
        int(cparams[C_K]),
        int(cparams[C_KERNEL]),
        cparams[C_PARAM],
        int(cparams[C_DEGREE]),
        cparams[C_RIDGE],
    )


@jit_step
def _regress(Xb, Yb, query, reg, settings, scratch, out):
    """Q-values at ``query`` from the sample points ``Xb``, ``Yb`` into ``out``.

    ``reg`` is the method (``REG_*``), ``settings`` its
    :class:`~qlwr.approx._kernels.LWRSettings` (k-NN reads ``k``, Nadaraya-Watson
    ``kernel_id`` and ``param``), ``scratch`` the robot's
    :class:`~qlwr.approx._kernels.NeighbourScratch` (``>= settings.k`` neighbours).
    The LWR kernels find ``min(settings.k, len(Xb))`` neighbours.
    """
    if reg == REG_LWR:
        _lwr_neighbours_predict(Xb, Yb, query, settings, scratch, out)
    elif reg == REG_KNN:
        _knn_mean_one(Xb, Yb, query, settings.k, out)
    else:
        _nw_predict_one(Xb, Yb, query, settings.kernel_id, settings.param, out)


@jit_inline
def _regress_rows(spec, lo, hi, skip, query, settings, scratch, out):
    """:func:`_regress` on rows ``lo:hi`` of the spec's sample points, with the spec's
    method; LWR searches them column-major (``spec.XT``, bit for bit the same
    neighbours, faster)."""
    reg = int(spec.cparams[C_REG])
    if reg == REG_LWR:
        points = ColumnPoints(spec.X, spec.XT, spec.Y)
        _lwr_cols_predict(points, lo, hi, skip, query, settings, scratch, out)
    else:
        _regress(spec.X[lo:hi], spec.Y[lo:hi], query, reg, settings, scratch, out)


@jit_step
def _activate(v, act):
    if act == ACT_TANH:
        return np.tanh(v)
    if act == ACT_LOGISTIC:
        return 1.0 / (1.0 + np.exp(-v))
    if act == ACT_RELU:
        return max(v, 0.0)
    return v


@jit_step
def _mlp_forward(x, sizes, wflat, act, buf_a, buf_b, out):
    """Forward pass of a fully connected network from ``x`` into ``out``."""
    n_layers = sizes.shape[0] - 1
    pos = 0
    cur = x
    for layer in range(n_layers):
        n_in = sizes[layer]
        n_out = sizes[layer + 1]
        bias = pos + n_in * n_out
        last = layer == n_layers - 1
        dst = out if last else (buf_a if layer % 2 == 0 else buf_b)
        for j in range(n_out):
            s = 0.0
            for i in range(n_in):
                s += cur[i] * wflat[pos + i * n_out + j]
            s += wflat[bias + j]
            dst[j] = s if last else _activate(s, act)
        cur = dst
        pos = bias + n_out


@jit_step
def _net_action(obs, spec, n_actions, work):
    """``KIND_NET``: the lowest action of the largest score of the network on ``obs``."""
    n_in = spec.mlp_sizes[0]
    query = work[n_actions : n_actions + n_in]
    for j in range(n_in):
        query[j] = (obs[j] - spec.mean[j]) / spec.scale[j]
    rest = work[n_actions + n_in : int(spec.cparams[C_D2])]
    half = rest.shape[0] // 2
    out = work[:n_actions]
    act = int(spec.cparams[C_ACTIVATION])
    _mlp_forward(query, spec.mlp_sizes, spec.mlp_w, act, rest[:half], rest[half:], out)
    return _argmax(out)


@jit_inline
def _policy_action(obs, rng, spec, work, iwork):
    """The controller's action on ``obs``; its Q-values go to ``work[:n_actions]``.

    ``spec`` is a :class:`ControllerSpec`; see the module docstring for the arguments
    and what every kind computes.
    """
    cparams = spec.cparams
    thresholds = spec.thresholds
    kind = int(cparams[C_KIND])
    n_actions = int(cparams[C_N_ACTIONS])
    if kind == KIND_RANDOM:
        return rand_int(rng, n_actions)
    if kind == KIND_FORWARD:
        return 0
    if kind == KIND_NET:
        return _net_action(obs, spec, n_actions, work)
    n_levels = thresholds.shape[1] + 1
    n_ir = thresholds.shape[0]
    n_ir_states = n_levels**n_ir
    state = _grid_state(obs, thresholds, n_levels, cparams[C_BUMP_EACH] != 0.0)
    out = work[:n_actions]
    if kind == KIND_TABLE:
        if spec.points.shape[0] > 0:
            state = _nearest_state(obs, spec.points, state, n_ir_states)
        for a in range(n_actions):
            out[a] = spec.q[state, a]
        return _argmax(out)
    d = n_ir + 1
    query = work[n_actions : n_actions + d]
    imap = int(cparams[C_INPUT_MAP])
    for i in range(n_ir):
        query[i] = obs[i]
        if imap != MAP_COUNTS:
            query[i] = _map_reading(
                obs[i],
                i,
                imap,
                thresholds,
                cparams[C_MAP_GAIN],
                cparams[C_MAP_RANGE],
                cparams[C_MAP_TOP],
            )
    query[n_ir] = float(state // n_ir_states)  # the bump code
    for j in range(d):
        query[j] = (query[j] - spec.mean[j]) / spec.scale[j]
    d2_at = int(cparams[C_D2])
    rest = work[n_actions + d : d2_at]
    half = rest.shape[0] // 2
    if kind == KIND_MLP:
        _mlp_forward(
            query,
            spec.mlp_sizes,
            spec.mlp_w,
            int(cparams[C_ACTIVATION]),
            rest[:half],
            rest[half:],
            out,
        )
        for a in range(n_actions):
            out[a] = out[a] * spec.y_scale[a] + spec.y_mean[a]
        return _argmax(out)
    reg = int(cparams[C_REG])
    settings = _spec_settings(cparams)
    scratch = NeighbourScratch(iwork, rest[:half], rest[half:], work[d2_at:])
    groups = spec.groups
    gc = int(cparams[C_GROUP_COL])
    lo = 0
    hi = spec.X.shape[0]
    skip = -1
    if gc >= 0 and groups.shape[0] > 0:
        j = -1
        for g in range(groups.shape[0]):
            if groups[g] == query[gc]:
                j = g
                break
        if j < 0:
            query[gc] = 0.0
            _regress(spec.X_fallback, spec.Y, query, reg, settings, scratch, out)
            return _argmax(out)
        # every point of group j has the query's value in column gc: skip it
        lo = spec.offsets[j]
        hi = spec.offsets[j + 1]
        skip = gc
        n_lists = spec.cell_starts.shape[0] - 1
        if n_lists > 0:
            cell = _reading_cell(obs, n_ir, spec.cell_edges)
            if cell >= 0:
                at = j * (n_lists // groups.shape[0]) + cell
                rows = spec.cell_rows[spec.cell_starts[at] : spec.cell_starts[at + 1]]
                Xg = spec.X[lo:hi]
                Yg = spec.Y[lo:hi]
                _lwr_listed_predict(Xg, Yg, rows, skip, query, settings, scratch, out)
                return _argmax(out)
    _regress_rows(spec, lo, hi, skip, query, settings, scratch, out)
    return _argmax(out)


@jit
def _policy_actions(obs, rng, spec, actions, q_out):
    """:func:`_policy_action` for every row of ``obs`` (``q_out`` is ``(n, n_actions)``),
    on work arrays allocated here (the rows run in :func:`_policy_rows`)."""
    work = np.zeros(int(spec.cparams[C_WORK]))
    iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
    _policy_rows(obs, rng, spec, actions, q_out, work, iwork)


@jit_step
def _policy_rows(obs, rng, spec, actions, q_out, work, iwork):
    """The rows of :func:`_policy_actions`, without reference counting."""
    n_actions = int(spec.cparams[C_N_ACTIONS])
    for m in range(obs.shape[0]):
        work[:n_actions] = np.nan
        actions[m] = _policy_action(obs[m], rng, spec, work, iwork)
        for a in range(n_actions):
            q_out[m, a] = work[a]


# --------------------------------------------------------------------------- packing
def _f64(a, ndim: int) -> np.ndarray:
    # A private, writeable copy: numba compiles read-only arrays as another type.
    arr = np.array(a, dtype=np.float64, order="C", copy=True)
    if arr.ndim != ndim:
        raise ValueError(f"expected a {ndim}-D array, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class SamplePoints:
    """The sample points a regression controller (``KIND_REGRESSION``) predicts from,
    as :meth:`qlwr.approx.LWRRegressor.export_arrays` gives them."""

    X: np.ndarray | None = None
    """Inputs, ``(n, n_ir + 1)``: IR readings, then the bump code."""
    Y: np.ndarray | None = None
    """Q-values, ``(n, n_actions)``."""
    offsets: np.ndarray | None = None
    """Start of each group's rows in ``X``, and the end (default: one group)."""
    groups: np.ndarray | None = None
    """Each group's value of column ``group_col``."""
    X_fallback: np.ndarray | None = None
    """Points searched when a query's group has none (default: ``X``)."""
    group_col: int = -1
    """Column with infinite feature weighting (the bump code), -1 for none."""
    mean: np.ndarray | None = None
    """Feature offsets of the distance (default: zeros)."""
    scale: np.ndarray | None = None
    """Feature scales of the distance (default: ones)."""


@dataclass(frozen=True)
class Regression:
    """How a regression controller predicts from its :class:`SamplePoints`."""

    reg: int = REG_LWR
    """``REG_LWR``, ``REG_KNN`` or ``REG_NW``."""
    k: int = 1
    """Neighbours."""
    kernel_id: int = 0
    """Weighting kernel (``qlwr.approx.weights.KERNEL_IDS``)."""
    param: float = 0.0
    """The kernel's power or bandwidth."""
    degree: int = 0
    """0: weighted mean; 1: local linear fit."""
    ridge: float = 0.0
    """Ridge of the local linear fit."""


@dataclass(frozen=True)
class Network:
    """The layers of a network controller (``KIND_MLP``, ``KIND_NET``)."""

    sizes: np.ndarray | None = None
    """Units per layer, inputs first."""
    weights: np.ndarray | None = None
    """Each layer's weights then biases, flattened."""
    activation: int = ACT_IDENTITY
    """Hidden-layer activation (``ACTIVATION_IDS``)."""
    mean: np.ndarray | None = None
    """Input standardisation: offsets."""
    scale: np.ndarray | None = None
    """Input standardisation: scales."""
    y_mean: np.ndarray | None = None
    """Output standardisation: offsets."""
    y_scale: np.ndarray | None = None
    """Output standardisation: scales."""


class ControllerSpec(NamedTuple):
    """A controller as the arrays :func:`_policy_action` reads, passed as one value.

    Build one with :meth:`make`; every array not needed by the kind is a small
    placeholder of the right type, so that all specs share one compiled kernel.
    """

    cparams: np.ndarray
    q: np.ndarray
    thresholds: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    offsets: np.ndarray
    groups: np.ndarray
    X_fallback: np.ndarray
    mean: np.ndarray
    scale: np.ndarray
    mlp_sizes: np.ndarray
    mlp_w: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray
    points: np.ndarray
    XT: np.ndarray
    cell_edges: np.ndarray
    cell_starts: np.ndarray
    cell_rows: np.ndarray

    @classmethod
    def make(
        cls,
        kind: int,
        thresholds: np.ndarray,
        bump_each: bool,
        n_actions: int = 4,
        *,
        q: np.ndarray | None = None,
        points: np.ndarray | None = None,
        samples: SamplePoints | None = None,
        regression: Regression | None = None,
        network: Network | None = None,
        input_map: InputMap | None = None,
    ) -> ControllerSpec:
        """Pack a controller; see the module docstring for what each kind reads.

        Parameters
        ----------
        kind
            A ``KIND_*`` constant.
        thresholds, bump_each
            The quantiser's thresholds (one row per IR sensor) and bump mode.
        n_actions
            Number of actions.
        q, points
            A table controller's Q-table and, for a nearest-centroid quantiser, its
            states' points (one per row of ``q``).
        samples, regression
            A regression controller's sample points and method.
        network
            A network controller's layers.
        input_map
            The map of the IR readings in a regression or ``KIND_MLP`` query (default:
            counts, the readings themselves); the sample points must be mapped alike.

        Raises
        ------
        ValueError
            If an array has the wrong shape for the kind.
        """
        smp = SamplePoints() if samples is None else samples
        reg = Regression() if regression is None else regression
        net = Network() if network is None else network
        X, Y, offsets, groups = smp.X, smp.Y, smp.offsets, smp.groups
        X_fallback, group_col = smp.X_fallback, smp.group_col
        on_net = kind in (KIND_MLP, KIND_NET)
        mean, scale = (net.mean, net.scale) if on_net else (smp.mean, smp.scale)
        mlp_sizes, mlp_w, activation = net.sizes, net.weights, net.activation
        y_mean, y_scale = net.y_mean, net.y_scale
        k = reg.k
        thr = _f64(thresholds, 2)
        n_ir = thr.shape[0]
        d = n_ir + 1
        n_actions = int(n_actions)
        if n_actions < 1:
            raise ValueError(f"n_actions: expected >= 1, got {n_actions}")
        q_arr = np.zeros((1, n_actions)) if q is None else _f64(q, 2)
        if kind == KIND_TABLE:
            n_states = (thr.shape[1] + 1) ** n_ir
            if q_arr.shape[1] != n_actions or q_arr.shape[0] < n_states:
                raise ValueError(
                    f"q: expected shape (>= {n_states}, {n_actions}) for the quantiser's "
                    f"states, got {q_arr.shape}"
                )
        X_arr = np.zeros((1, d)) if X is None else _f64(X, 2)
        Y_arr = np.zeros((1, n_actions)) if Y is None else _f64(Y, 2)
        off = np.array([0, X_arr.shape[0]]) if offsets is None else offsets
        off = np.array(off, dtype=np.int64, order="C", copy=True)
        grp = np.zeros(0) if groups is None else _f64(groups, 1)
        Xf = X_arr if X_fallback is None or X_fallback.size == 0 else _f64(X_fallback, 2)
        mean_arr = np.zeros(d) if mean is None else _f64(mean, 1)
        scale_arr = np.ones(d) if scale is None else _f64(scale, 1)
        sizes = np.array([d, n_actions]) if mlp_sizes is None else mlp_sizes
        sizes = np.array(sizes, dtype=np.int64, order="C", copy=True)
        w_arr = np.zeros(0) if mlp_w is None else _f64(mlp_w, 1)
        ym = np.zeros(n_actions) if y_mean is None else _f64(y_mean, 1)
        ys = np.ones(n_actions) if y_scale is None else _f64(y_scale, 1)
        if kind == KIND_NET:
            d = int(sizes[0])  # the network's inputs: the whole observation
            if mean_arr.shape != (d,) or scale_arr.shape != (d,):
                raise ValueError(f"mean, scale: expected shape ({d},) for {d} inputs")
        if kind in (KIND_REGRESSION, KIND_MLP):
            if mean_arr.shape != (d,) or scale_arr.shape != (d,):
                raise ValueError(f"mean, scale: expected shape ({d},) for {n_ir} IR readings")
        if kind == KIND_REGRESSION:
            if X_arr.shape[1] != d or Xf.shape[1] != d or X_arr.shape[0] < 1:
                raise ValueError(f"X: expected shape (>= 1, {d}), got {X_arr.shape}")
            if Y_arr.shape != (X_arr.shape[0], n_actions):
                raise ValueError(f"Y: expected shape ({X_arr.shape[0]}, {n_actions})")
            if off.shape != (grp.shape[0] + 1,) and grp.shape[0]:
                raise ValueError("offsets: expected one more entry than groups")
        if kind in (KIND_MLP, KIND_NET):
            n_w = int(sum((a + 1) * b for a, b in pairwise(sizes.tolist())))
            if sizes[0] != d or sizes[-1] != n_actions or w_arr.shape != (n_w,):
                raise ValueError(
                    f"mlp: expected layers from {d} inputs to {n_actions} outputs and "
                    f"{n_w} weights, got sizes {sizes.tolist()} and {w_arr.shape[0]} weights"
                )
        hidden = int(sizes[1:-1].max()) if sizes.shape[0] > 2 else 0
        k = max(int(k), 1)
        cparams = np.zeros(N_CPARAMS)
        cparams[C_KIND] = kind
        cparams[C_N_ACTIONS] = n_actions
        cparams[C_BUMP_EACH] = 1.0 if bump_each else 0.0
        cparams[C_GROUP_COL] = group_col
        cparams[C_K] = k
        cparams[C_REG] = reg.reg
        cparams[C_KERNEL] = reg.kernel_id
        cparams[C_PARAM] = reg.param
        cparams[C_DEGREE] = reg.degree
        cparams[C_RIDGE] = reg.ridge
        cparams[C_ACTIVATION] = activation
        imap = InputMap() if input_map is None else input_map
        cparams[C_INPUT_MAP] = imap.code
        cparams[C_MAP_GAIN] = imap.ir_gain
        cparams[C_MAP_RANGE] = imap.ray_length_m
        cparams[C_MAP_TOP] = imap.ir_max
        cparams[C_D2] = n_actions + d + 2 * max(k, hidden)
        n_d2 = X_arr.shape[0] if kind == KIND_REGRESSION else 0
        cparams[C_WORK] = cparams[C_D2] + n_d2
        cparams[C_IWORK] = k
        pts = np.zeros((0, n_ir)) if points is None else _f64(points, 2)
        if pts.shape[0] and (kind != KIND_TABLE or pts.shape != (q_arr.shape[0], n_ir)):
            raise ValueError(
                f"points: expected one point per row of q, shape ({q_arr.shape[0]}, {n_ir}), "
                f"for a table controller; got {pts.shape}"
            )
        arrays = (q_arr, thr, X_arr, Y_arr, off, grp, Xf, mean_arr, scale_arr, sizes, w_arr)
        XT = np.ascontiguousarray(X_arr.T)
        cells = no_cells()
        # The reading cells are drawn in counts: a mapped query searches every point.
        lwr = kind == KIND_REGRESSION and reg.reg == REG_LWR
        if lwr and group_col == n_ir and grp.size and imap.code == MAP_COUNTS:
            cells = cell_lists(X_arr, off, n_ir, mean_arr, scale_arr, k)
        return cls(cparams, *arrays, ym, ys, pts, XT, *cells)

    @property
    def kind(self) -> int:
        """The ``KIND_*`` constant."""
        return int(self.cparams[C_KIND])

    @property
    def n_actions(self) -> int:
        """Number of actions."""
        return int(self.cparams[C_N_ACTIONS])

    @property
    def settings(self) -> LWRSettings:
        """The regression's settings, as the kernels unpack them from ``cparams``."""
        return _spec_settings(self.cparams)

    def new_work(self) -> tuple[np.ndarray, np.ndarray]:
        """Fresh ``(work, iwork)`` scratch arrays for one robot."""
        return (
            np.zeros(int(self.cparams[C_WORK])),
            np.zeros(int(self.cparams[C_IWORK]), dtype=np.int64),
        )
