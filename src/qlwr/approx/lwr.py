"""Locally weighted regression over Q-table sample points (thesis sections 2.11, 4.4, 5.5).

After Q-learning, every visited state's centroid of observed inputs is a sample point
whose targets are the Q-values of its actions. :class:`LWRRegressor` turns those
points into Q-values over the continuous input space: the ``n_neighbors`` nearest
sample points, weighted ``1/d^power``, are averaged (``degree=0``) or fitted by a
local linear model (``degree=1``). The bump flag can be given infinite feature
weighting (``group_column``): bumped queries only see bumped sample points.

This module also holds :class:`_SamplePointRegressor`, the fitting machinery shared
with :class:`~qlwr.approx.KNNRegressor` and
:class:`~qlwr.approx.NadarayaWatsonRegressor` (validation, input scaling, grouping,
export to plain arrays).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted, validate_data

from qlwr.approx import _kernels as ak
from qlwr.approx.weights import KERNEL_IDS

__all__ = ["LWRRegressor", "knn_indices"]

_NO_GROUP = -1


# --------------------------------------------------------------------------- validation helpers
def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _check_real(
    name: str, value: Any, *, low: float = 0.0, strict: bool = False, allow_inf: bool = False
) -> float:
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if ok:
        v = float(value)
        ok = not np.isnan(v) and (allow_inf or np.isfinite(v)) and (v > low if strict else v >= low)
    if not ok:
        bound = f"> {low}" if strict else f">= {low}"
        kind = "a real number" if allow_inf else "a finite real number"
        raise ValueError(f"{name} must be {kind} {bound}, got {value!r}")
    return float(value)


def _plain(value: Any) -> Any:
    """0-d arrays (as read back by ``np.load``) to Python scalars; arrays unchanged."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.item()
    if isinstance(value, np.generic):
        return value.item()
    return value


def knn_indices(X: np.ndarray, query: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest rows of ``X`` to ``query`` (validating wrapper of the kernel).

    Parameters
    ----------
    X : ndarray of shape (n_samples, n_features)
        Sample points.
    query : ndarray of shape (n_features,)
        Query point.
    k : int
        Number of neighbours, ``1 <= k <= n_samples``.

    Returns
    -------
    indices : ndarray of shape (k,), int64
        Row indices sorted by distance, ties broken by the lower index.
    distances : ndarray of shape (k,)
        Their Euclidean distances.

    Examples
    --------
    >>> import numpy as np
    >>> idx, dist = knn_indices(np.array([[0.0], [3.0], [1.0]]), np.array([0.4]), 2)
    >>> idx.tolist(), dist.round(2).tolist()
    ([0, 2], [0.4, 0.6])
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    query = np.ascontiguousarray(query, dtype=np.float64)
    if X.ndim != 2 or query.shape != (X.shape[1],):
        raise ValueError(
            f"X must be 2-D and query 1-D of matching length; got {X.shape} and {query.shape}"
        )
    if not (np.isfinite(X).all() and np.isfinite(query).all()):
        raise ValueError("X and query must not contain NaN or infinity")
    k = _check_int("k", k, 1)
    if k > X.shape[0]:
        raise ValueError(f"k={k} is larger than the number of samples, n_samples={X.shape[0]}")
    idx = np.empty(k, dtype=np.int64)
    dist = np.empty(k)
    ak._knn_indices(X, query, k, idx, dist)
    return idx, dist


# --------------------------------------------------------------------------- shared base
class _SamplePointRegressor(RegressorMixin, BaseEstimator):
    """Shared machinery of the sample-point regressors (not public).

    Subclasses define ``__init__`` (storing ``scale_inputs`` and ``group_column`` among
    their parameters), :meth:`_check_params`, :meth:`_predict_block` and
    :meth:`_predict_one_block`, and may override :meth:`_needed_neighbours`,
    :meth:`_group_scale_value`, :meth:`_export_params` and :meth:`_params_from_arrays`.

    Fitted layout (also what :meth:`export_arrays` returns): ``X_`` holds the
    transformed inputs ``(x - mean_) / scale_`` in group order, ``y_`` the targets as
    ``(n_samples, n_outputs_)``; with infinite group weighting group ``j`` owns rows
    ``group_offsets_[j]:group_offsets_[j + 1]`` and has value ``groups_[j]``; without
    it ``groups_`` is empty and ``group_offsets_ == [0, n_samples]``.
    """

    # ----------------------------------------------------------------- hooks
    def _check_params(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def _needed_neighbours(self) -> int | None:
        return None

    def _group_scale_value(self) -> float:
        return np.inf

    def _predict_block(self, X: np.ndarray, Y: np.ndarray, Q: np.ndarray, out: np.ndarray) -> None:
        raise NotImplementedError  # pragma: no cover

    def _predict_one_block(
        self, X: np.ndarray, Y: np.ndarray, q: np.ndarray, out: np.ndarray
    ) -> None:
        self._predict_block(X, Y, q[None, :], out[None, :])

    def _export_params(self) -> dict[str, Any]:  # pragma: no cover - overridden
        raise NotImplementedError

    @classmethod
    def _params_from_arrays(cls, arrays: Mapping[str, Any]) -> dict[str, Any]:
        raise NotImplementedError  # pragma: no cover

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    # ----------------------------------------------------------------- fitting
    def _resolve_group_column(self, n_features: int) -> int | None:
        gc = self.group_column
        if gc is None:
            return None
        if isinstance(gc, bool) or not isinstance(gc, numbers.Integral):
            raise ValueError(f"group_column must be None or an integer, got {gc!r}")
        if not -n_features <= gc < n_features:
            raise ValueError(f"group_column={gc} is out of range for X with {n_features} features")
        return int(gc) % n_features

    def fit(self, X: Any, y: Any) -> _SamplePointRegressor:
        """Store the sample points ``X`` and their targets ``y``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Sample points (e.g. state centroids of the IR inputs and the bump flag).
        y : array-like of shape (n_samples,) or (n_samples, n_outputs)
            Targets (e.g. the Q-values of every action).

        Returns
        -------
        self
        """
        self._check_params()
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        n, d = X.shape
        Y = np.asarray(y, dtype=np.float64).reshape(n, -1)
        gc = self._resolve_group_column(d)
        k = self._needed_neighbours()
        if k is not None and k > n:
            raise ValueError(
                f"n_neighbors={k} is larger than the number of samples, n_samples={n}; "
                "use fewer neighbours or more sample points"
            )
        group_scale = self._group_scale_value()
        mean = np.zeros(d)
        scale = np.ones(d)
        if self.scale_inputs:
            mean = X.mean(axis=0)
            std = X.std(axis=0)
            tiny = 10.0 * np.finfo(np.float64).eps * np.maximum(np.abs(mean), 1.0)
            scale = np.where(std > tiny, std, 1.0)
        split = gc is not None and np.isinf(group_scale)
        if gc is not None:
            mean[gc] = 0.0
            scale[gc] = 1.0 if split else 1.0 / group_scale if group_scale > 0 else np.inf
        Xs = (X - mean) / scale
        if split:
            order = np.argsort(Xs[:, gc], kind="stable")
            Xs = Xs[order]
            Y = Y[order]
            groups, starts = np.unique(Xs[:, gc], return_index=True)
            offsets = np.append(starts, n)
        else:
            groups = np.empty(0)
            offsets = np.array([0, n])
        self._set_learned(
            X=Xs,
            y=Y,
            mean=mean,
            scale=scale,
            groups=groups,
            group_offsets=offsets,
            group_column=gc,
            single_output=y.ndim == 1,
        )
        return self

    def _set_learned(
        self,
        *,
        X: np.ndarray,
        y: np.ndarray,
        mean: np.ndarray,
        scale: np.ndarray,
        groups: np.ndarray,
        group_offsets: np.ndarray,
        group_column: int | None,
        single_output: bool,
    ) -> None:
        self.X_ = np.array(X, dtype=np.float64, order="C")
        self.y_ = np.array(y, dtype=np.float64, order="C")
        self.mean_ = np.array(mean, dtype=np.float64)
        self.scale_ = np.array(scale, dtype=np.float64)
        self.groups_ = np.array(groups, dtype=np.float64)
        self.group_offsets_ = np.array(group_offsets, dtype=np.int64)
        self.group_column_ = group_column
        self.n_outputs_ = int(self.y_.shape[1])
        self._single_output = bool(single_output)
        self.X_fallback_ = None
        if self.groups_.size:
            self.X_fallback_ = self.X_.copy()
            self.X_fallback_[:, group_column] = 0.0

    # ----------------------------------------------------------------- predicting
    def _group_slots(self, values: np.ndarray) -> np.ndarray:
        groups = self.groups_
        pos = np.minimum(np.searchsorted(groups, values), groups.size - 1)
        return np.where(groups[pos] == values, pos, -1)

    def _block_arrays(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        if slot < 0:
            return self.X_fallback_, self.y_
        s, e = self.group_offsets_[slot], self.group_offsets_[slot + 1]
        return self.X_[s:e], self.y_[s:e]

    def _predict_transformed(self, Q: np.ndarray) -> np.ndarray:
        out = np.empty((Q.shape[0], self.n_outputs_))
        if not self.groups_.size:
            self._predict_block(self.X_, self.y_, Q, out)
            return out
        gc = self.group_column_
        slots = self._group_slots(Q[:, gc])
        for slot in np.unique(slots):
            rows = slots == slot
            Qg = np.ascontiguousarray(Q[rows])
            if slot < 0:
                Qg[:, gc] = 0.0
            res = np.empty((Qg.shape[0], self.n_outputs_))
            Xg, Yg = self._block_arrays(int(slot))
            self._predict_block(Xg, Yg, Qg, res)
            out[rows] = res
        return out

    def predict(self, X: Any) -> np.ndarray:
        """Predict the targets at the query points ``X``.

        Parameters
        ----------
        X : array-like of shape (n_queries, n_features)
            Query points in the original (untransformed) input space.

        Returns
        -------
        ndarray of shape (n_queries,) or (n_queries, n_outputs)
            Same target layout as the ``y`` given to :meth:`fit`.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        Q = np.ascontiguousarray((X - self.mean_) / self.scale_)
        out = self._predict_transformed(Q)
        return out[:, 0] if self._single_output else out

    def predict_one(self, x: Any) -> float | np.ndarray:
        """Predict at a single query with minimal overhead (for controllers).

        Parameters
        ----------
        x : array-like of shape (n_features,)
            One query point in the original input space.

        Returns
        -------
        float or ndarray of shape (n_outputs,)
            A float when fitted on 1-D ``y``.
        """
        if getattr(self, "X_", None) is None:
            raise NotFittedError(
                f"This {type(self).__name__} instance is not fitted yet; call 'fit' first."
            )
        q = np.array(x, dtype=np.float64)
        if q.shape != (self.n_features_in_,):
            raise ValueError(
                f"x has shape {q.shape}, but {type(self).__name__} is expecting "
                f"({self.n_features_in_},)"
            )
        if not np.isfinite(q).all():
            raise ValueError("x contains NaN or infinity")
        q -= self.mean_
        q /= self.scale_
        out = np.empty(self.n_outputs_)
        slot = 0
        if self.groups_.size:
            gc = self.group_column_
            slot = int(self._group_slots(q[gc : gc + 1])[0])
            if slot < 0:
                q[gc] = 0.0
            X, Y = self._block_arrays(slot)
        else:
            X, Y = self.X_, self.y_
        self._predict_one_block(X, Y, q, out)
        return float(out[0]) if self._single_output else out

    # ----------------------------------------------------------------- export
    def export_arrays(self) -> dict[str, Any]:
        """Everything needed to rebuild the fitted predictor, as plain arrays and scalars.

        The dict can be stored with ``np.savez`` (no pickle needed) and read back with
        :meth:`from_arrays`. A controller written in numba can use ``X``, ``y``,
        ``mean``, ``scale``, ``groups`` and ``group_offsets`` directly with the kernels
        of :mod:`qlwr.approx._kernels`.

        Returns
        -------
        dict
        """
        check_is_fitted(self)
        gc = self.group_column_
        fallback = self.X_fallback_
        arrays: dict[str, Any] = {
            "estimator": type(self).__name__,
            "X": self.X_.copy(),
            "y": self.y_.copy(),
            "mean": self.mean_.copy(),
            "scale": self.scale_.copy(),
            "groups": self.groups_.copy(),
            "group_offsets": self.group_offsets_.copy(),
            "X_fallback": (
                np.empty((0, self.X_.shape[1])) if fallback is None else fallback.copy()
            ),
            "group_column": _NO_GROUP if gc is None else int(gc),
            "scale_inputs": bool(self.scale_inputs),
            "single_output": bool(self._single_output),
            "n_features_in": int(self.n_features_in_),
        }
        arrays.update(self._export_params())
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, Any]) -> _SamplePointRegressor:
        """Rebuild a fitted predictor from :meth:`export_arrays` output.

        Parameters
        ----------
        arrays : mapping
            As returned by :meth:`export_arrays`, or as read back by ``np.load``.

        Returns
        -------
        estimator
            A fitted instance giving identical predictions.
        """
        a = {key: _plain(arrays[key]) for key in arrays}
        name = a.get("estimator", cls.__name__)
        if name != cls.__name__:
            raise ValueError(f"arrays were exported by {name}, not {cls.__name__}")
        params = cls._params_from_arrays(a)
        gc = int(a["group_column"])
        params["group_column"] = None if gc == _NO_GROUP else gc
        params["scale_inputs"] = bool(a["scale_inputs"])
        est = cls(**params)
        est._check_params()
        X = np.asarray(a["X"], dtype=np.float64)
        y = np.asarray(a["y"], dtype=np.float64)
        n_features = int(a["n_features_in"])
        if X.ndim != 2 or X.shape[1] != n_features or y.ndim != 2 or y.shape[0] != X.shape[0]:
            raise ValueError(f"inconsistent arrays: X {X.shape}, y {y.shape}")
        est._set_learned(
            X=X,
            y=y,
            mean=a["mean"],
            scale=a["scale"],
            groups=a["groups"],
            group_offsets=a["group_offsets"],
            group_column=params["group_column"],
            single_output=bool(a["single_output"]),
        )
        est.n_features_in_ = n_features
        return est


# --------------------------------------------------------------------------- LWR
class LWRRegressor(_SamplePointRegressor):
    """Locally weighted regression over the ``n_neighbors`` nearest sample points.

    The thesis' approximator (section 4.4): the 10 nearest sample points weighted
    ``w = 1 / d^power``; ``power`` 1 to 3 smooths the Q-table, larger powers reproduce
    the table's nearest-state values.

    Parameters
    ----------
    n_neighbors : int, default=10
        Number of nearest sample points used per query. More than the number of
        samples is an error at fit time; a group (see ``group_column``) with fewer
        samples uses all of its samples, i.e. ``min(n_neighbors, group size)``.
    power : float, default=2.0
        Exponent ``n >= 0`` of the inverse-distance weights ``1 / d^n``.
    degree : {0, 1}, default=0
        0: weighted average of the neighbours' targets. 1: local linear fit, weighted
        least squares of ``y`` on ``[1, x - query]``; the prediction is the intercept.
    kernel : {"inverse_distance", "gaussian", "tricube"} or callable, default="inverse_distance"
        Weighting function. "gaussian" is ``exp(-(d / bandwidth)^2 / 2)``
        (``bandwidth`` required); "tricube" is ``(1 - (d / dmax)^3)^3`` with
        ``dmax = bandwidth``, or ``1.0001`` times the distance to the k-th neighbour
        when ``bandwidth`` is None. A callable maps a ``(n_queries, k)`` distance
        array to weights of the same shape (slow path); weights must be finite and
        non-negative. If all weights of a query are zero, the nearest neighbour's
        value (mean of the nearest ties) is returned.
    bandwidth : float or None, default=None
        Bandwidth of the "gaussian" and "tricube" kernels; ignored otherwise.
    group_column : int or None, default=None
        Index of a discrete feature (the bump flag; negative counts from the end).
        Its values are never standardised.
    group_scale : float, default=np.inf
        With ``group_column`` set: ``np.inf`` is infinite feature weighting (thesis
        5.5), a query only uses sample points of its own group value; a finite value
        multiplies that column inside the distance. A query whose group value was not
        seen at fit time falls back to all sample points with that column ignored.
    scale_inputs : bool, default=False
        Standardise every (non-group) feature to zero mean and unit variance first.
    ridge : float, default=1e-6
        Relative ridge on the slopes of the degree-1 fit: ``ridge * (C_jj +
        trace(C) / d)`` is added to each diagonal entry of the neighbours' weighted
        covariance ``C``, which keeps degenerate neighbourhoods (collinear or
        identical points) finite. It biases exactly linear data by about ``ridge``;
        ``ridge=0`` is plain weighted least squares (singular systems then fall back
        to the weighted mean).

    Attributes
    ----------
    X_ : ndarray of shape (n_samples, n_features)
        Transformed sample points ``(x - mean_) / scale_``, in group order.
    y_ : ndarray of shape (n_samples, n_outputs_)
        Targets, in the same row order as ``X_``.
    mean_, scale_ : ndarray of shape (n_features,)
        Input transform (zeros and ones when ``scale_inputs=False``; the group column
        gets ``0`` and ``1`` or ``1 / group_scale``).
    groups_ : ndarray of shape (n_groups,)
        Sorted group values with infinite weighting, else empty.
    group_offsets_ : ndarray of shape (n_groups + 1,)
        Row ranges of the groups in ``X_`` and ``y_``.
    group_column_ : int or None
        Non-negative group column index.
    X_fallback_ : ndarray of shape (n_samples, n_features) or None
        ``X_`` with the group column zeroed, used for queries whose group value was
        not seen at fit time (None without infinite group weighting).
    n_outputs_ : int
        Number of targets.
    n_features_in_ : int
        Number of input features.

    Notes
    -----
    A query within ``1e-12`` of a sample point (after the transform) returns that
    point's targets exactly, the mean if several coincide, for every kernel and
    degree. Ties in distance are broken by the lower row of ``X_``.

    From numba code (a controller), standardise the query with
    ``_kernels._standardise(x, mean_, scale_, q)`` and call
    ``_kernels._lwr_predict_one(X_, y_, q, n_neighbors, power, degree, ridge, out)``,
    or with infinite group weighting ``_kernels._lwr_predict_one_grouped(points, q,
    n_neighbors, power, degree, ridge, out)`` with ``points =
    _kernels.GroupedPoints(X_, y_, group_offsets_, groups_, group_column_,
    X_fallback_)``; :meth:`export_arrays` holds all of these arrays. The other
    kernels take their settings packed: ``_kernels.lwr_settings(n_neighbors,
    kernel_id, param, degree, ridge)``.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0.0, 0], [1, 0], [0, 1], [1, 1]])
    >>> y = np.array([0.0, 1, 2, 3])
    >>> lwr = LWRRegressor(n_neighbors=4, power=2.0).fit(X, y)
    >>> lwr.predict([[1.0, 0.0], [0.5, 0.5]]).tolist()
    [1.0, 1.5]
    >>> round(lwr.predict_one([0.9, 0.1]), 4)
    1.0346
    """

    def __init__(
        self,
        n_neighbors: int = 10,
        power: float = 2.0,
        degree: int = 0,
        kernel: str | Callable[[np.ndarray], np.ndarray] = "inverse_distance",
        bandwidth: float | None = None,
        group_column: int | None = None,
        group_scale: float = np.inf,
        scale_inputs: bool = False,
        ridge: float = 1e-6,
    ) -> None:
        self.n_neighbors = n_neighbors
        self.power = power
        self.degree = degree
        self.kernel = kernel
        self.bandwidth = bandwidth
        self.group_column = group_column
        self.group_scale = group_scale
        self.scale_inputs = scale_inputs
        self.ridge = ridge

    def _check_params(self) -> None:
        _check_int("n_neighbors", self.n_neighbors, 1)
        _check_real("power", self.power)
        if isinstance(self.degree, bool) or self.degree not in (0, 1):
            raise ValueError(f"degree must be 0 or 1, got {self.degree!r}")
        if not callable(self.kernel) and self.kernel not in KERNEL_IDS:
            raise ValueError(
                f"unknown kernel {self.kernel!r}; expected one of {sorted(KERNEL_IDS)} "
                "or a callable"
            )
        if self.bandwidth is not None:
            _check_real("bandwidth", self.bandwidth, strict=True)
        elif self.kernel == "gaussian":
            raise ValueError("bandwidth must be given (> 0) for kernel='gaussian'")
        _check_real("ridge", self.ridge)
        _check_real("group_scale", self.group_scale, allow_inf=True)

    def _needed_neighbours(self) -> int:
        return int(self.n_neighbors)

    def _group_scale_value(self) -> float:
        return float(self.group_scale)

    def _kernel_spec(self) -> tuple[int, float]:
        """``(kernel_id, param)`` for the numba kernels (``-1`` for a callable)."""
        if callable(self.kernel):
            return -1, np.nan
        kid = KERNEL_IDS[self.kernel]
        if kid == ak.KERNEL_INVERSE_DISTANCE:
            return kid, float(self.power)
        if self.bandwidth is None:
            return kid, -1.0
        return kid, float(self.bandwidth)

    def _settings(self, n: int) -> ak.LWRSettings:
        """The kernels' settings for a block of ``n`` sample points."""
        kid, param = self._kernel_spec()
        k = min(int(self.n_neighbors), n)
        return ak.lwr_settings(k, kid, param, int(self.degree), float(self.ridge))

    def _predict_block(self, X: np.ndarray, Y: np.ndarray, Q: np.ndarray, out: np.ndarray) -> None:
        settings = self._settings(X.shape[0])
        if settings.kernel_id < 0:
            self._predict_callable(X, Y, Q, settings, out)
        else:
            ak._lwr_kernel_predict_batch(X, Y, Q, settings, out)

    def _predict_one_block(
        self, X: np.ndarray, Y: np.ndarray, q: np.ndarray, out: np.ndarray
    ) -> None:
        settings = self._settings(X.shape[0])
        if settings.kernel_id < 0:
            self._predict_callable(X, Y, q[None, :], settings, out[None, :])
        else:
            ak._lwr_kernel_predict_one(X, Y, q, settings, out)

    def _predict_callable(
        self, X: np.ndarray, Y: np.ndarray, Q: np.ndarray, settings: ak.LWRSettings, out: np.ndarray
    ) -> None:
        k = settings.k
        idx = np.empty((Q.shape[0], k), dtype=np.int64)
        dist = np.empty((Q.shape[0], k))
        ak._knn_indices_batch(X, Q, k, idx, dist)
        with np.errstate(all="ignore"):
            w = np.asarray(self.kernel(dist.copy()), dtype=np.float64)
        if w.shape != dist.shape:
            raise ValueError(
                f"kernel callable returned shape {w.shape} for distances of shape {dist.shape}"
            )
        coincide = dist[:, :1] < ak.ZERO_DISTANCE
        bad = ~(np.isfinite(w) & (w >= 0.0))
        if (bad & ~coincide).any():
            raise ValueError("kernel callable returned negative, NaN or infinite weights")
        w = np.ascontiguousarray(np.where(bad, 0.0, w))
        ak._lwr_combine_batch(X, Y, Q, idx, dist, w, settings, out)

    def _export_params(self) -> dict[str, Any]:
        if callable(self.kernel):
            raise ValueError("an LWRRegressor with a callable kernel cannot be exported")
        return {
            "n_neighbors": int(self.n_neighbors),
            "power": float(self.power),
            "degree": int(self.degree),
            "kernel": str(self.kernel),
            "bandwidth": np.nan if self.bandwidth is None else float(self.bandwidth),
            "group_scale": float(self.group_scale),
            "ridge": float(self.ridge),
        }

    @classmethod
    def _params_from_arrays(cls, arrays: Mapping[str, Any]) -> dict[str, Any]:
        bandwidth = float(arrays["bandwidth"])
        return {
            "n_neighbors": int(arrays["n_neighbors"]),
            "power": float(arrays["power"]),
            "degree": int(arrays["degree"]),
            "kernel": str(arrays["kernel"]),
            "bandwidth": None if np.isnan(bandwidth) else bandwidth,
            "group_scale": float(arrays["group_scale"]),
            "ridge": float(arrays["ridge"]),
        }
