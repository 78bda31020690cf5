"""The neural-network approximator that failed in the thesis (sections 4.3 and 5.4).

:class:`MLPApproximator` wraps scikit-learn's ``MLPRegressor`` with the two network
sizes the thesis discusses: the rule of thumb of at least 10 sample points per
weight (``"rule_of_thumb"``, which cannot follow the jagged Q-function) and an
"unreasonably-sized" network with more weights than sample points
(``"oversized"``, which reproduces the samples but overfits between them). Inputs
and targets are standardised inside. The fitted network can be exported to plain
arrays and evaluated by a NumPy forward pass without scikit-learn or pickle.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Mapping, Sequence
from itertools import pairwise
from typing import Any

import numpy as np
from scipy.special import expit
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor
from sklearn.utils.validation import check_is_fitted, validate_data

from qlwr.approx.lwr import _check_real, _plain

__all__ = ["MLPApproximator", "count_weights"]

SAMPLES_PER_WEIGHT = 10
"""The thesis' rule of thumb: at least 10 sample points per network weight."""

MAX_WEIGHTS = 1_000_000
"""The most weights (biases included) a network may have: L-BFGS keeps some twenty
copies of them, and the thesis' networks have a few hundred."""

MAX_ITERATIONS = 100_000
"""The most solver iterations a fit may be given: the thesis' networks converge in a
few hundred, and a fit that cannot would otherwise run for hours before failing."""

_ACTIVATIONS = ("identity", "logistic", "tanh", "relu")


def count_weights(n_inputs: int, hidden_layer_sizes: Sequence[int], n_outputs: int) -> int:
    """Number of weights, biases included, of a fully connected network.

    Examples
    --------
    >>> count_weights(5, (3,), 4)
    34
    """
    sizes = [int(n_inputs), *map(int, hidden_layer_sizes), int(n_outputs)]
    return sum((a + 1) * b for a, b in pairwise(sizes))


def _activate(name: str, a: np.ndarray) -> np.ndarray:
    """Apply a hidden activation in place, exactly as scikit-learn does."""
    if name == "tanh":
        np.tanh(a, out=a)
    elif name == "logistic":
        expit(a, out=a)
    elif name == "relu":
        np.maximum(a, 0.0, out=a)
    return a


def _standardiser(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = A.mean(axis=0)
    std = A.std(axis=0)
    tiny = 10.0 * np.finfo(np.float64).eps * np.maximum(np.abs(mean), 1.0)
    return mean, np.where(std > tiny, std, 1.0)


class MLPApproximator(RegressorMixin, BaseEstimator):
    """Multi-layer perceptron value-function approximator with thesis-style sizing.

    Parameters
    ----------
    hidden_layer_sizes : "rule_of_thumb", "oversized", int or tuple of int, default="rule_of_thumb"
        "rule_of_thumb": one hidden layer with as many units as keep the total number
        of weights (biases included) at most ``n_samples / 10``, but at least one unit
        (so tiny data sets can exceed the budget). "oversized": one hidden layer with
        about ``oversize_factor * n_samples`` weights, always more than ``n_samples``.
        An int or tuple gives the hidden layers explicitly.
    activation : {"tanh", "logistic", "relu", "identity"}, default="tanh"
        Hidden-layer activation.
    solver : {"lbfgs", "adam", "sgd"}, default="lbfgs"
        ``MLPRegressor`` solver; L-BFGS suits a few hundred samples.
    alpha : float, default=1e-4
        L2 penalty.
    max_iter : int, default=1000
        Maximum solver iterations, at most :data:`MAX_ITERATIONS`.
    tol : float, default=1e-4
        Solver tolerance.
    oversize_factor : float, default=1.5
        Weights per sample point for "oversized" (``> 1``).
    random_state : int, RandomState or None, default=None
        Seed of the weight initialisation.

    Attributes
    ----------
    hidden_layer_sizes_ : tuple of int
        The hidden layer sizes used.
    n_weights_ : int
        Total number of weights and biases.
    coefs_, intercepts_ : list of ndarray
        Layer weights and biases (standardised units).
    x_mean_, x_scale_ : ndarray of shape (n_features,)
        Input standardisation.
    y_mean_, y_scale_ : ndarray of shape (n_outputs,)
        Target standardisation.
    n_outputs_ : int
        Number of targets.
    n_iter_ : int
        Solver iterations run (absent after :meth:`from_arrays`).
    converged_ : bool
        Whether the solver met its tolerance within ``max_iter`` iterations (absent
        after :meth:`from_arrays`); scikit-learn's ``ConvergenceWarning`` is not
        shown, this flag records it for the caller to report.
    mlp_ : MLPRegressor
        The fitted network (absent after :meth:`from_arrays`).
    n_features_in_ : int
        Number of input features.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(0, 255, size=(400, 5))
    >>> y = rng.normal(size=(400, 4))
    >>> net = MLPApproximator(random_state=0, max_iter=50).fit(X, y)
    >>> net.hidden_layer_sizes_, net.n_weights_, net.n_weights_ <= len(X) / 10
    ((3,), 34, True)
    >>> big = MLPApproximator("oversized", random_state=0, max_iter=50).fit(X, y)
    >>> big.n_weights_ > len(X)
    True
    """

    def __init__(
        self,
        hidden_layer_sizes: str | int | tuple[int, ...] = "rule_of_thumb",
        activation: str = "tanh",
        solver: str = "lbfgs",
        alpha: float = 1e-4,
        max_iter: int = 1000,
        tol: float = 1e-4,
        oversize_factor: float = 1.5,
        random_state: int | np.random.RandomState | None = None,
    ) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.activation = activation
        self.solver = solver
        self.alpha = alpha
        self.max_iter = max_iter
        self.tol = tol
        self.oversize_factor = oversize_factor
        self.random_state = random_state

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags

    def _resolve_sizes(self, n_samples: int, n_inputs: int, n_outputs: int) -> tuple[int, ...]:
        sizes = self._sizes(n_samples, n_inputs, n_outputs)
        n_weights = count_weights(n_inputs, sizes, n_outputs)
        if n_weights > MAX_WEIGHTS:
            raise ValueError(
                f"hidden_layer_sizes: {sizes} makes {n_weights:,} weights; expected at most "
                f"{MAX_WEIGHTS:,}"
            )
        return sizes

    def _sizes(self, n_samples: int, n_inputs: int, n_outputs: int) -> tuple[int, ...]:
        hls = self.hidden_layer_sizes
        per_unit = n_inputs + 1 + n_outputs
        if isinstance(hls, str):
            if hls == "rule_of_thumb":
                budget = n_samples / SAMPLES_PER_WEIGHT
                return (max(1, int((budget - n_outputs) // per_unit)),)
            if hls == "oversized":
                factor = _check_real("oversize_factor", self.oversize_factor, low=1.0, strict=True)
                h = max(1, math.ceil((factor * n_samples - n_outputs) / per_unit))
                while count_weights(n_inputs, (h,), n_outputs) <= n_samples:
                    h += 1
                return (h,)
            raise ValueError(
                "hidden_layer_sizes must be 'rule_of_thumb', 'oversized', an int or a "
                f"tuple of ints, got {hls!r}"
            )
        sizes = (hls,) if isinstance(hls, numbers.Integral) else tuple(hls)
        if not sizes or any(
            isinstance(s, bool) or not isinstance(s, numbers.Integral) or s < 1 for s in sizes
        ):
            raise ValueError(f"hidden_layer_sizes must contain positive integers, got {hls!r}")
        return tuple(int(s) for s in sizes)

    def fit(self, X: Any, y: Any) -> MLPApproximator:
        """Standardise ``X`` and ``y`` and train the network.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Sample points.
        y : array-like of shape (n_samples,) or (n_samples, n_outputs)
            Targets.

        Returns
        -------
        self
        """
        if self.activation not in _ACTIVATIONS:
            raise ValueError(
                f"activation must be one of {list(_ACTIVATIONS)}, got {self.activation!r}"
            )
        limit = self.max_iter
        if isinstance(limit, numbers.Integral) and not isinstance(limit, bool):
            if limit > MAX_ITERATIONS:
                raise ValueError(
                    f"max_iter: expected an integer in [1, {MAX_ITERATIONS:,}], got {limit:,}"
                )
        X, y = validate_data(self, X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        n, d = X.shape
        Y = np.asarray(y, dtype=np.float64).reshape(n, -1)
        sizes = self._resolve_sizes(n, d, Y.shape[1])
        self.x_mean_, self.x_scale_ = _standardiser(X)
        self.y_mean_, self.y_scale_ = _standardiser(Y)
        Xs = (X - self.x_mean_) / self.x_scale_
        Ys = (Y - self.y_mean_) / self.y_scale_
        mlp = MLPRegressor(
            hidden_layer_sizes=sizes,
            activation=self.activation,
            solver=self.solver,
            alpha=self.alpha,
            max_iter=self.max_iter,
            tol=self.tol,
            random_state=self.random_state,
        )
        # Stopping at max_iter is recorded (converged_), not printed as a warning.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            mlp.fit(Xs, Ys if Ys.shape[1] > 1 else Ys[:, 0])
        for w in caught:
            if not issubclass(w.category, ConvergenceWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        self.converged_ = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
        self.mlp_ = mlp
        self.coefs_ = [np.array(c, dtype=np.float64) for c in mlp.coefs_]
        self.intercepts_ = [np.array(b, dtype=np.float64) for b in mlp.intercepts_]
        self.n_iter_ = int(mlp.n_iter_)
        self.hidden_layer_sizes_ = sizes
        self.n_weights_ = count_weights(d, sizes, Y.shape[1])
        self.n_outputs_ = int(Y.shape[1])
        self._single_output = y.ndim == 1
        return self

    def _forward(self, X: np.ndarray) -> np.ndarray:
        a = (X - self.x_mean_) / self.x_scale_
        last = len(self.coefs_) - 1
        for i, (W, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            a = a @ W
            a += b
            if i < last:
                _activate(self.activation, a)
        return a * self.y_scale_ + self.y_mean_

    def predict(self, X: Any) -> np.ndarray:
        """Predict with a NumPy forward pass of the fitted network.

        Parameters
        ----------
        X : array-like of shape (n_queries, n_features)

        Returns
        -------
        ndarray of shape (n_queries,) or (n_queries, n_outputs)
            Same target layout as the ``y`` given to :meth:`fit`.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        out = self._forward(X)
        return out[:, 0] if self._single_output else out

    def export_arrays(self) -> dict[str, Any]:
        """Weights, biases and scalers as plain arrays and scalars (no pickle).

        Returns
        -------
        dict
            ``coef_i`` and ``intercept_i`` for every layer ``i < n_layers``, the
            scalers ``x_mean``, ``x_scale``, ``y_mean``, ``y_scale`` and the
            activation name; :meth:`from_arrays` rebuilds the forward pass.
        """
        check_is_fitted(self)
        arrays: dict[str, Any] = {
            "estimator": type(self).__name__,
            "n_layers": len(self.coefs_),
            "activation": str(self.activation),
            "hidden_layer_sizes": np.array(self.hidden_layer_sizes_, dtype=np.int64),
            "x_mean": self.x_mean_.copy(),
            "x_scale": self.x_scale_.copy(),
            "y_mean": self.y_mean_.copy(),
            "y_scale": self.y_scale_.copy(),
            "single_output": bool(self._single_output),
            "n_features_in": int(self.n_features_in_),
        }
        for i, (W, b) in enumerate(zip(self.coefs_, self.intercepts_, strict=True)):
            arrays[f"coef_{i}"] = W.copy()
            arrays[f"intercept_{i}"] = b.copy()
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, Any]) -> MLPApproximator:
        """Rebuild a fitted approximator (NumPy forward pass) from :meth:`export_arrays`.

        Parameters
        ----------
        arrays : mapping
            As returned by :meth:`export_arrays`, or as read back by ``np.load``.

        Returns
        -------
        MLPApproximator
            Gives predictions identical to the exported one; has no ``mlp_``.
        """
        a = {key: _plain(arrays[key]) for key in arrays}
        name = a.get("estimator", cls.__name__)
        if name != cls.__name__:
            raise ValueError(f"arrays were exported by {name}, not {cls.__name__}")
        sizes = tuple(int(s) for s in np.asarray(a["hidden_layer_sizes"]).ravel())
        est = cls(hidden_layer_sizes=sizes, activation=str(a["activation"]))
        n_layers = int(a["n_layers"])
        est.coefs_ = [np.array(a[f"coef_{i}"], dtype=np.float64) for i in range(n_layers)]
        est.intercepts_ = [np.array(a[f"intercept_{i}"], dtype=np.float64) for i in range(n_layers)]
        est.x_mean_ = np.array(a["x_mean"], dtype=np.float64)
        est.x_scale_ = np.array(a["x_scale"], dtype=np.float64)
        est.y_mean_ = np.array(a["y_mean"], dtype=np.float64)
        est.y_scale_ = np.array(a["y_scale"], dtype=np.float64)
        est.hidden_layer_sizes_ = sizes
        est.n_features_in_ = int(a["n_features_in"])
        est.n_outputs_ = int(est.coefs_[-1].shape[1])
        est.n_weights_ = count_weights(est.n_features_in_, sizes, est.n_outputs_)
        est._single_output = bool(a["single_output"])
        return est
