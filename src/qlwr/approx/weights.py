"""Distance-weighting functions by name (thesis sections 4.4 and 4.5).

The functions here are the textbook, unnormalised forms, vectorised over any array
of distances. The fast numba path of the regressors computes the same weights
relative to the nearest neighbour (see :mod:`qlwr.approx._kernels`), which leaves
every weighted mean unchanged but cannot overflow. Any of these, or any other
callable mapping a distance array to a weight array of the same shape, can be passed
as ``kernel=`` to :class:`~qlwr.approx.LWRRegressor` (the slow path).

Examples
--------
>>> import numpy as np
>>> from qlwr.approx.weights import get_weight_function
>>> w = get_weight_function("inverse_distance", power=2.0)
>>> w(np.array([1.0, 2.0, 4.0]))
array([1.    , 0.25  , 0.0625])
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from qlwr.approx._kernels import KERNEL_GAUSSIAN, KERNEL_INVERSE_DISTANCE, KERNEL_TRICUBE

__all__ = [
    "KERNEL_IDS",
    "WEIGHT_FUNCTIONS",
    "gaussian",
    "get_weight_function",
    "inverse_distance",
    "kernel_id",
    "tricube",
]


def inverse_distance(distance: np.ndarray, power: float = 2.0) -> np.ndarray:
    """Thesis weighting ``w = 1 / d^power`` (``inf`` at ``d = 0``).

    Parameters
    ----------
    distance : ndarray
        Non-negative distances.
    power : float, default=2.0
        The exponent ``n`` of ``1/d^n``; the thesis investigated 1 to 3.

    Returns
    -------
    ndarray
        Weights, same shape as ``distance``.
    """
    d = np.asarray(distance, dtype=np.float64)
    with np.errstate(divide="ignore", over="ignore"):
        return 1.0 / d**power


def gaussian(distance: np.ndarray, bandwidth: float = 1.0) -> np.ndarray:
    """Gaussian weighting ``w = exp(-(d / bandwidth)^2 / 2)``.

    Parameters
    ----------
    distance : ndarray
        Non-negative distances.
    bandwidth : float, default=1.0
        Width ``h > 0`` of the Gaussian.

    Returns
    -------
    ndarray
        Weights in ``(0, 1]``, same shape as ``distance``.
    """
    d = np.asarray(distance, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore"):
        return np.exp(-0.5 * (d / bandwidth) ** 2)


def tricube(distance: np.ndarray, bandwidth: float = 1.0) -> np.ndarray:
    """Tricube weighting ``w = (1 - (d / bandwidth)^3)^3`` inside the bandwidth, else 0.

    Parameters
    ----------
    distance : ndarray
        Non-negative distances.
    bandwidth : float, default=1.0
        Support radius ``dmax > 0``.

    Returns
    -------
    ndarray
        Weights in ``[0, 1]``, same shape as ``distance``.
    """
    u = np.asarray(distance, dtype=np.float64) / bandwidth
    return np.where(u < 1.0, (1.0 - np.minimum(u, 1.0) ** 3) ** 3, 0.0)


WEIGHT_FUNCTIONS: dict[str, Callable[..., np.ndarray]] = {
    "inverse_distance": inverse_distance,
    "gaussian": gaussian,
    "tricube": tricube,
}
"""The built-in weighting functions by name."""

KERNEL_IDS: dict[str, int] = {
    "inverse_distance": KERNEL_INVERSE_DISTANCE,
    "gaussian": KERNEL_GAUSSIAN,
    "tricube": KERNEL_TRICUBE,
}
"""Integer ids of the built-in kernels, as the numba kernels take them."""


def kernel_id(name: str) -> int:
    """Integer id of the built-in kernel ``name`` for the numba kernels.

    Raises
    ------
    ValueError
        If ``name`` is not a built-in kernel.
    """
    try:
        return KERNEL_IDS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown kernel {name!r}; expected one of {sorted(KERNEL_IDS)} or a callable"
        ) from None


def get_weight_function(name: str, **params: float) -> Callable[[np.ndarray], np.ndarray]:
    """The weighting function ``name`` with its parameters bound.

    Parameters
    ----------
    name : {"inverse_distance", "gaussian", "tricube"}
        Which weighting function.
    **params
        ``power`` for "inverse_distance", ``bandwidth`` for the others.

    Returns
    -------
    callable
        Maps a distance array to a weight array of the same shape.
    """
    kernel_id(name)
    return partial(WEIGHT_FUNCTIONS[name], **params)
