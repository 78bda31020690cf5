"""The built-in controller kinds (:mod:`qlwr.control.registry`): random, forward, the
Q-table, and the approximators over a run (LWR, kernel regression, k-NN, network).

A kind built from a run accepts the keyword arguments of its class's ``from_run``
as options (``lwr:DIR?power=1.5&degree=1``); ``from_payload`` reads the same from a
protocol payload, with the defaults the protocol has always used.
"""

from __future__ import annotations

import inspect
from typing import Any

from qlwr.control.controllers import (
    ForwardController,
    KernelRegressionController,
    KNNController,
    LWRController,
    NNController,
    RandomController,
    TableController,
)
from qlwr.control.registry import ControllerKind

_NAMED = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)


def _from_run_options(cls: type, *extra: str):
    """The options of a kind built by ``cls.from_run``: its keyword arguments (and ``extra``)."""

    def options() -> frozenset[str]:
        params = inspect.signature(cls.from_run).parameters  # type: ignore[attr-defined]
        named = {n for n, p in params.items() if n != "run_or_dir" and p.kind in _NAMED}
        return frozenset(named | set(extra))

    return options


def _check_seed(label: str, options: dict[str, Any]) -> None:
    seed = options.get("seed")
    if "seed" in options and not (
        isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**64
    ):
        raise ValueError(
            f"controller {label!r}: seed: expected an integer in [0, 2**64), got {seed!r}"
        )


def _check_nn(label: str, options: dict[str, Any]) -> None:
    from qlwr.approx.mlp import MAX_ITERATIONS

    if "oversize_factor" in options and options.get("size") != "oversized":
        raise ValueError(f"controller {label!r}: oversize_factor only applies with size=oversized")
    limit = options.get("max_iter")
    if isinstance(limit, int) and not isinstance(limit, bool) and limit > MAX_ITERATIONS:
        raise ValueError(
            f"controller {label!r}: max_iter: expected an integer in [1, {MAX_ITERATIONS:,}], "
            f"got {limit:,}"
        )


def _nn_payload(p: dict[str, Any]) -> dict[str, Any]:
    """The network of a payload: its size, weights seeded with 0, and the solver's
    iteration limit when the payload sets one (``max_iter``)."""
    limit = {"max_iter": int(p["max_iter"])} if p.get("max_iter") is not None else {}
    return {"size": p.get("size", "rule_of_thumb"), "random_state": 0, **limit}


def _lwr_payload(p: dict[str, Any]) -> dict[str, Any]:
    kernel = p.get("kernel", "inverse_distance")
    return {
        "power": float(p.get("power") or 0.0) if kernel == "inverse_distance" else 2.0,
        "degree": int(p.get("degree") or 0),
        "n_neighbors": int(p.get("n_neighbors", 10)),
        "kernel": kernel,
        "bandwidth": p.get("bandwidth"),
        **({"input_map": str(p["input_map"])} if p.get("input_map") else {}),
    }


RANDOM = ControllerKind(
    name="random",
    summary="uniformly random actions",
    build=RandomController,
    options=lambda: frozenset({"seed"}),
    needs_run=False,
    from_payload=lambda p: {"seed": int(p.get("base_seed", 0))},
    check=_check_seed,
)
FORWARD = ControllerKind(
    name="forward", summary="always forward", build=ForwardController, needs_run=False
)
TABLE = ControllerKind(
    name="table",
    summary="the greedy action of a run's Q-table",
    build=TableController.from_run,
    options=_from_run_options(TableController),
)
LWR = ControllerKind(
    name="lwr",
    summary="the greedy action of LWR over a run's table (the thesis')",
    build=LWRController.from_run,
    options=_from_run_options(LWRController),
    from_payload=_lwr_payload,
)
KERNEL = ControllerKind(
    name="kernel",
    summary="kernel regression over a run's table",
    build=KernelRegressionController.from_run,
    options=_from_run_options(KernelRegressionController),
    from_payload=lambda p: {"bandwidth": float(p.get("bandwidth", 10.0))},
)
KNN = ControllerKind(
    name="knn",
    summary="k nearest neighbours over a run's table",
    build=KNNController.from_run,
    options=_from_run_options(KNNController),
    from_payload=lambda p: {"k": int(p.get("k", 5))},
)
NN = ControllerKind(
    name="nn",
    summary="a network fitted to a run's table",
    build=NNController.from_run,
    options=_from_run_options(
        NNController, "activation", "solver", "alpha", "max_iter", "tol", "oversize_factor"
    ),
    from_payload=_nn_payload,
    check=_check_nn,
)

__all__ = ["FORWARD", "KERNEL", "KNN", "LWR", "NN", "RANDOM", "TABLE"]
