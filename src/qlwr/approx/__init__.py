"""Continuous Q-value approximation over Q-table sample points.

After tabular Q-learning, each visited state's centroid of observed inputs becomes a
sample point whose targets are the Q-values of its actions. The estimators here are
scikit-learn compatible regressors over those points:

* :class:`LWRRegressor`: locally weighted regression over the nearest points, the
  thesis' approximator (weights ``1/d^n``, optional local linear fit, optional
  infinite feature weighting of the bump flag).
* :class:`NadarayaWatsonRegressor` and :class:`KNNRegressor`: the kernel-regression
  and k-NN baselines of thesis section 2.11.
* :class:`MLPApproximator`: the neural network that failed (thesis 4.3, 5.4).

The numba kernels in :mod:`qlwr.approx._kernels` can be called directly from other
numba code (controllers); see that module for the array layout.
"""

from __future__ import annotations

from qlwr.approx.kernel_regression import NadarayaWatsonRegressor
from qlwr.approx.knn import KNNRegressor
from qlwr.approx.lwr import LWRRegressor, knn_indices
from qlwr.approx.mlp import MLPApproximator, count_weights
from qlwr.approx.weights import KERNEL_IDS, get_weight_function, kernel_id

__all__ = [
    "KERNEL_IDS",
    "KNNRegressor",
    "LWRRegressor",
    "MLPApproximator",
    "NadarayaWatsonRegressor",
    "count_weights",
    "get_weight_function",
    "kernel_id",
    "knn_indices",
]
