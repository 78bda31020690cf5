"""Nadaraya-Watson kernel regression over all sample points (thesis section 2.11 baseline).

Unlike :class:`~qlwr.approx.LWRRegressor`, every sample point contributes to every
query, weighted by a Gaussian of the distance or by ``1/d^power``. The thesis argues
this suits the irregular density of Q-table sample points badly; it is here for the
comparison.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from qlwr.approx import _kernels as ak
from qlwr.approx.lwr import _check_real, _SamplePointRegressor

__all__ = ["NadarayaWatsonRegressor"]

_NW_KERNELS = {"gaussian": ak.KERNEL_GAUSSIAN, "inverse_distance": ak.KERNEL_INVERSE_DISTANCE}


class NadarayaWatsonRegressor(_SamplePointRegressor):
    """Weighted mean of *all* sample points' targets.

    Parameters
    ----------
    kernel : {"gaussian", "inverse_distance"}, default="gaussian"
        ``w = exp(-(d / bandwidth)^2 / 2)`` or ``w = 1 / d^power``.
    bandwidth : float, default=1.0
        Gaussian bandwidth (``> 0``); ignored by "inverse_distance".
    power : float, default=2.0
        Exponent (``>= 0``) of "inverse_distance"; ignored by "gaussian".
    scale_inputs : bool, default=False
        Standardise every (non-group) feature first.
    group_column : int or None, default=None
        Index of a discrete feature (the bump flag) given infinite feature weighting:
        a query only uses sample points of its own group value; a value not seen at
        fit time falls back to all points with that column ignored.

    Attributes
    ----------
    X_, y_, mean_, scale_, groups_, group_offsets_, group_column_, n_outputs_, n_features_in_
        As for :class:`~qlwr.approx.LWRRegressor`.

    Notes
    -----
    A query within ``1e-12`` of a sample point returns its value exactly (the mean if
    several coincide). Weights are computed relative to the nearest point, so a
    Gaussian far from all data gives the nearest point's value instead of ``0/0``.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0.0], [1.0], [2.0]])
    >>> nw = NadarayaWatsonRegressor(bandwidth=0.5).fit(X, [0.0, 1.0, 2.0])
    >>> nw.predict([[1.0], [0.5], [100.0]]).round(4).tolist()
    [1.0, 0.5136, 2.0]
    """

    def __init__(
        self,
        kernel: str = "gaussian",
        bandwidth: float = 1.0,
        power: float = 2.0,
        scale_inputs: bool = False,
        group_column: int | None = None,
    ) -> None:
        self.kernel = kernel
        self.bandwidth = bandwidth
        self.power = power
        self.scale_inputs = scale_inputs
        self.group_column = group_column

    def _check_params(self) -> None:
        if not isinstance(self.kernel, str) or self.kernel not in _NW_KERNELS:
            raise ValueError(
                f"unknown kernel {self.kernel!r}; expected one of {sorted(_NW_KERNELS)}"
            )
        _check_real("bandwidth", self.bandwidth, strict=True)
        _check_real("power", self.power)

    def _kernel_spec(self) -> tuple[int, float]:
        kid = _NW_KERNELS[self.kernel]
        if kid == ak.KERNEL_GAUSSIAN:
            return kid, float(self.bandwidth)
        return kid, float(self.power)

    def _predict_block(self, X: np.ndarray, Y: np.ndarray, Q: np.ndarray, out: np.ndarray) -> None:
        kid, param = self._kernel_spec()
        ak._nw_predict_batch(X, Y, Q, kid, param, out)

    def _predict_one_block(
        self, X: np.ndarray, Y: np.ndarray, q: np.ndarray, out: np.ndarray
    ) -> None:
        kid, param = self._kernel_spec()
        ak._nw_predict_one(X, Y, q, kid, param, out)

    def _export_params(self) -> dict[str, Any]:
        return {
            "kernel": str(self.kernel),
            "bandwidth": float(self.bandwidth),
            "power": float(self.power),
        }

    @classmethod
    def _params_from_arrays(cls, arrays: Mapping[str, Any]) -> dict[str, Any]:
        return {
            "kernel": str(arrays["kernel"]),
            "bandwidth": float(arrays["bandwidth"]),
            "power": float(arrays["power"]),
        }
