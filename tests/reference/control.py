"""Plain NumPy/Python twins of the controller kernels in ``qlwr.control``.

The policy twins read a controller's public state (its Q-table, quantiser and
fitted estimator, never its packed kernel arrays) and compute the Q-values with the
NumPy twins of ``tests/reference/approx.py``; the run twins drive
:class:`qlwr.sim.Simulator` step by step with the controller's Python ``__call__``.
"""

from __future__ import annotations

import math

import numpy as np

from qlwr.approx import KNNRegressor, LWRRegressor, MLPApproximator, NadarayaWatsonRegressor
from qlwr.sim.rng import rand_int
from qlwr.sim.simulator import Simulator

from reference import approx as ref_approx
from reference import learn as ref_learn

KERNELS = {"inverse_distance": 0, "gaussian": 1, "tricube": 2}


def mapped(ir, input_map, thresholds) -> np.ndarray:
    """IR readings on the scale of ``input_map`` (written out from its definition)."""
    v = np.asarray(ir, dtype=np.float64)
    name = getattr(input_map, "name", "counts")
    if name == "log":
        return np.array([math.log1p(max(x, 0.0)) for x in v])
    if name == "distance":
        g, cap = input_map.ir_gain, input_map.ray_length_m
        return np.array([min(cap, math.sqrt(g / max(x, 0.5))) for x in v])
    if name == "levels":
        out = []
        for i, x in enumerate(v):
            knots = [0.0, *thresholds[i], input_map.ir_max]
            x = min(max(x, 0.0), input_map.ir_max)
            k = next(j for j in range(len(knots) - 1) if x <= knots[j + 1])
            out.append(k + (x - knots[k]) / (knots[k + 1] - knots[k]))
        return np.array(out)
    return v


def features(obs, quantizer, input_map=None) -> np.ndarray:
    """IR readings (on the controller's scale), then the bump code of the observation's
    state."""
    obs = np.asarray(obs, dtype=np.float64)
    code = ref_learn.state_of(obs, quantizer) // quantizer.n_ir_states
    ir = mapped(obs[: quantizer.n_ir], input_map, quantizer.table)
    return np.append(ir, float(code))


def _block(est, z):
    """The estimator's sample points a standardised query ``z`` sees, and ``z``."""
    if est.groups_.size:
        gc = est.group_column_
        j = ref_approx.group_slot(est.groups_, z[gc])
        if j < 0:
            z = z.copy()
            z[gc] = 0.0
            return est.X_fallback_, est.y_, z
        s, e = est.group_offsets_[j], est.group_offsets_[j + 1]
        return est.X_[s:e], est.y_[s:e], z
    return est.X_, est.y_, z


def regression_q(est, x) -> np.ndarray:
    """Q-values of a fitted sample-point regressor at the features ``x``."""
    z = ref_approx.standardise(x, est.mean_, est.scale_)
    X, Y, z = _block(est, z)
    if isinstance(est, LWRRegressor):
        k = min(est.n_neighbors, X.shape[0])
        kid = KERNELS[est.kernel]
        if kid == 0:
            param = est.power
        else:
            param = -1.0 if est.bandwidth is None else est.bandwidth
        settings = ref_approx.Settings(k, kid, param, est.degree, est.ridge)
        return ref_approx.lwr_kernel_predict_one(X, Y, z, settings)
    if isinstance(est, KNNRegressor):
        return ref_approx.knn_mean_one(X, Y, z, min(est.n_neighbors, X.shape[0]))
    assert isinstance(est, NadarayaWatsonRegressor)
    kid = KERNELS[est.kernel]
    param = est.bandwidth if kid == 1 else est.power
    return ref_approx.nw_predict_one(X, Y, z, kid, param)


def mlp_q(est: MLPApproximator, x) -> np.ndarray:
    """Forward pass of the network, layer by layer, with NumPy."""
    a = (np.asarray(x, dtype=np.float64) - est.x_mean_) / est.x_scale_
    layers = list(zip(est.coefs_, est.intercepts_, strict=True))
    return net_forward(layers, est.activation, a) * est.y_scale_ + est.y_mean_


def net_scores(controller, obs) -> np.ndarray:
    """A Stable-Baselines3 controller's scores with NumPy, from its PyTorch modules
    (``controller._layers()``) in float64, on ``obs`` divided by its bounds."""
    from torch import nn

    layers, activation = [], None
    for m in controller._layers():
        if isinstance(m, nn.Linear):
            W = m.weight.detach().numpy().astype(np.float64).T
            layers.append((W, m.bias.detach().numpy().astype(np.float64)))
        else:
            activation = {nn.Tanh: "tanh", nn.ReLU: "relu"}[type(m)]
    x = np.asarray(obs, dtype=np.float64) / np.asarray(controller.high, dtype=np.float64)
    return net_forward(layers, activation, x)


def net_forward(layers, activation, x) -> np.ndarray:
    """``x`` through ``layers`` (``(W, b)`` pairs, ``W`` of shape ``(n_in, n_out)``)
    with ``activation`` (``"relu"``, ``"tanh"``, ``"logistic"``, or ``None`` or
    ``"identity"`` for none) between them."""
    a = np.asarray(x, dtype=np.float64)
    for i, (W, b) in enumerate(layers):
        a = a @ W + b
        if i == len(layers) - 1:
            break
        if activation == "tanh":
            a = np.tanh(a)
        elif activation == "logistic":
            a = 1.0 / (1.0 + np.exp(-a))
        elif activation == "relu":
            a = np.maximum(a, 0.0)
    return a


def greedy(q) -> int:
    """Lowest index of the largest value."""
    return ref_learn.greedy(np.asarray(q))


def policy(controller, obs, rng) -> tuple[int, np.ndarray | None]:
    """``(action, Q-values or None)`` of a built-in controller on ``obs``.

    ``rng`` is the xoshiro state the random controller draws from.
    """
    if hasattr(controller, "torch_scores"):  # a Stable-Baselines3 policy
        q = net_scores(controller, obs)
        return greedy(q), q
    kind = controller.kind
    if kind == "random":
        return rand_int(rng, controller.n_actions), None
    if kind == "forward":
        return 0, None
    qz = controller.quantizer
    if kind == "table":
        q = controller.q[ref_learn.state_of(obs, qz)]
    elif kind == "nn":
        q = mlp_q(controller.estimator, features(obs, qz, controller.input_map))
    else:
        q = regression_q(controller.estimator, features(obs, qz, controller.input_map))
    return greedy(q), np.asarray(q, dtype=np.float64)


def first_collision(world, controller, pose, max_steps, rng_state, tail_steps=2000):
    """One run to the first collision with :class:`Simulator` and ``controller(obs)``.

    The simulator draws from ``rng_state`` (a copy); a random controller draws from
    the same generator, before the simulator, as in the kernels.

    Returns
    -------
    steps, censored, xy, metres, tail_extent_m, stall_onset
    """
    sim = Simulator(world, seed=0)
    sim.reset(tuple(pose))
    sim.rng_state[:] = rng_state
    sim.sense()
    if getattr(controller, "kind", None) == "random":
        controller.rng_state = sim.rng_state  # one stream for the controller and the robot
    obs = sim.observation
    path = [np.array(sim.pose[:2])]
    for t in range(max_steps):
        obs, hit = sim.step(controller(obs))
        path.append(np.array(sim.pose[:2]))
        if hit:
            metres = float(np.hypot(*np.diff(np.array(path), axis=0).T).sum())
            onset = stall_onset(np.array(path[1:]), tail_steps)
            return t + 1, False, np.array(sim.pose[:2]), metres, math.nan, onset
    xy = np.array(path)
    metres = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    tail = xy[-min(tail_steps, max_steps) :]
    extent = float(max(np.ptp(tail[:, 0]), np.ptp(tail[:, 1])))
    return (
        max_steps,
        True,
        np.array([math.nan, math.nan]),
        metres,
        extent,
        stall_onset(xy[1:], tail_steps),
    )


def stall_onset(xy, window, extent_m=0.17) -> int:
    """First step (from 1) of the first ``window`` positions within a box with sides
    below ``extent_m``, every window measured whole; 0 if none."""
    xy = np.asarray(xy, dtype=np.float64)
    if len(xy) < window:
        return 0
    for lo in range(0, len(xy) - window + 1, 256):  # blocks of windows, in order
        starts = np.arange(lo, min(lo + 256, len(xy) - window + 1))
        idx = starts[:, None] + np.arange(window)[None, :]
        x, y = xy[idx, 0], xy[idx, 1]
        side = np.maximum(x.max(axis=1) - x.min(axis=1), y.max(axis=1) - y.min(axis=1))
        hit = np.flatnonzero(side < extent_m)
        if hit.size:
            return int(starts[hit[0]]) + 1
    return 0


def positions(world, controller, pose, n_steps, rng_state):
    """Positions after every step and whether it collided, with :class:`Simulator`."""
    sim = Simulator(world, seed=0)
    sim.reset(tuple(pose))
    sim.rng_state[:] = rng_state
    sim.sense()
    if getattr(controller, "kind", None) == "random":
        controller.rng_state = sim.rng_state
    obs = sim.observation
    xy = np.zeros((n_steps, 2))
    hits = np.zeros(n_steps, dtype=bool)
    for t in range(n_steps):
        obs, hits[t] = sim.step(controller(obs))
        xy[t] = sim.pose[:2]
    return xy, hits


def visited_observations(world, controller, high, n_steps=400, n_random=200, seed=0):
    """Observations a controller meets: ``n_steps`` of it driving from a free pose
    (:class:`Simulator`), then ``n_random`` drawn over the whole observation range
    (each entry an integer from 0 to its bound in ``high``: IR counts, switches), so
    every part of a network's input is seen."""
    sim = Simulator(world, seed=seed)
    sim.reset()
    sim.sense()
    seen = [np.array(sim.observation)]
    for _ in range(n_steps - 1):
        obs, _ = sim.step(controller(seen[-1]))
        seen.append(np.array(obs))
    rng = np.random.default_rng(seed)
    high = np.asarray(high)
    drawn = rng.integers(0, high.astype(np.int64) + 1, (n_random, high.shape[0]))
    return np.concatenate([np.array(seen), drawn.astype(np.float64)])


def stuck_windows(xy, window_steps, extent_m) -> tuple[np.ndarray, int]:
    """Largest bounding-box side of every full window of positions, and the stuck count."""
    n = xy.shape[0] // window_steps
    ext = np.array(
        [np.ptp(xy[w * window_steps : (w + 1) * window_steps], axis=0).max() for w in range(n)]
    )
    return ext, int((ext < extent_m).sum())


def cell_lists(X, offsets, n_ir, mean, scale, k, edges):
    """``(starts, rows)`` of the candidate rows per reading cell
    (:mod:`qlwr.control.cells`), cell by cell with NumPy."""
    edges = np.asarray(edges, dtype=np.float64)
    n_bins = len(edges) - 1
    lo = (edges[None, :-1] - mean[:n_ir, None]) / scale[:n_ir, None]
    hi = (edges[None, 1:] - mean[:n_ir, None]) / scale[:n_ir, None]
    counts, rows = [0], []
    for g in range(len(offsets) - 1):
        Xg = X[offsets[g] : offsets[g + 1], :n_ir]
        m = min(k, len(Xg))
        for cell in range(n_bins**n_ir):
            b = [(cell // n_bins**a) % n_bins for a in range(n_ir)]
            near = np.zeros(len(Xg))
            far = np.zeros(len(Xg))
            centre = np.zeros(len(Xg))
            for a in range(n_ir):  # summed reading by reading, as the kernel does
                x, blo, bhi = Xg[:, a], lo[a, b[a]], hi[a, b[a]]
                near += np.where(x < blo, blo - x, np.where(x > bhi, x - bhi, 0.0)) ** 2
                far += np.maximum(np.abs(x - blo), np.abs(x - bhi)) ** 2
                centre += (x - 0.5 * (blo + bhi)) ** 2
            bound = np.sort(far)[m - 1] * (1.0 + 1e-9) if m else -1.0
            listed = np.flatnonzero(near <= bound)
            rows.extend(listed[np.argsort(centre[listed], kind="stable")])
            counts.append(len(listed))
    return np.cumsum(counts), np.array(rows, dtype=np.int32)
