"""Plain k-nearest-neighbour mean over the sample points (thesis section 2.11 baseline).

The thesis argues that k-NN with ``K > 1`` is unsuited to the irregular density of
Q-table sample points; :class:`KNNRegressor` is that baseline. It averages the
``n_neighbors`` nearest targets with uniform weights (no special rule for a query
that coincides with a sample point), like scikit-learn's ``KNeighborsRegressor``,
but reuses the numba neighbour kernel and shares the input scaling, grouping and
export of :class:`~qlwr.approx.LWRRegressor`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from qlwr.approx import _kernels as ak
from qlwr.approx.lwr import _check_int, _check_real, _SamplePointRegressor

__all__ = ["KNNRegressor"]


class KNNRegressor(_SamplePointRegressor):
    """Uniform-weight mean of the ``n_neighbors`` nearest sample points.

    Parameters
    ----------
    n_neighbors : int, default=5
        Number of neighbours averaged. More than the number of samples is an error at
        fit time; a smaller group uses all of its samples.
    group_column : int or None, default=None
        Index of a discrete feature (the bump flag), as in
        :class:`~qlwr.approx.LWRRegressor`.
    group_scale : float, default=np.inf
        ``np.inf``: separate neighbourhoods per group value (unseen values fall back
        to all points with that column ignored); finite: multiplies that column
        inside the distance.
    scale_inputs : bool, default=False
        Standardise every (non-group) feature first.

    Attributes
    ----------
    X_, y_, mean_, scale_, groups_, group_offsets_, group_column_, n_outputs_, n_features_in_
        As for :class:`~qlwr.approx.LWRRegressor`.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0.0], [1.0], [2.0], [10.0]])
    >>> knn = KNNRegressor(n_neighbors=2).fit(X, [0.0, 1.0, 2.0, 10.0])
    >>> knn.predict([[0.0], [9.0]]).tolist()
    [0.5, 6.0]
    """

    def __init__(
        self,
        n_neighbors: int = 5,
        group_column: int | None = None,
        group_scale: float = np.inf,
        scale_inputs: bool = False,
    ) -> None:
        self.n_neighbors = n_neighbors
        self.group_column = group_column
        self.group_scale = group_scale
        self.scale_inputs = scale_inputs

    def _check_params(self) -> None:
        _check_int("n_neighbors", self.n_neighbors, 1)
        _check_real("group_scale", self.group_scale, allow_inf=True)

    def _needed_neighbours(self) -> int:
        return int(self.n_neighbors)

    def _group_scale_value(self) -> float:
        return float(self.group_scale)

    def _predict_block(self, X: np.ndarray, Y: np.ndarray, Q: np.ndarray, out: np.ndarray) -> None:
        ak._knn_mean_batch(X, Y, Q, min(int(self.n_neighbors), X.shape[0]), out)

    def _predict_one_block(
        self, X: np.ndarray, Y: np.ndarray, q: np.ndarray, out: np.ndarray
    ) -> None:
        ak._knn_mean_one(X, Y, q, min(int(self.n_neighbors), X.shape[0]), out)

    def _export_params(self) -> dict[str, Any]:
        return {"n_neighbors": int(self.n_neighbors), "group_scale": float(self.group_scale)}

    @classmethod
    def _params_from_arrays(cls, arrays: Mapping[str, Any]) -> dict[str, Any]:
        return {
            "n_neighbors": int(arrays["n_neighbors"]),
            "group_scale": float(arrays["group_scale"]),
        }
