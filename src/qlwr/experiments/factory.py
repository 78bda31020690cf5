"""Build the controller that a chunk payload names (in whichever process runs it)."""

from __future__ import annotations

import functools
from typing import Any


@functools.lru_cache(maxsize=8)
def _run(run_dir: str):
    from qlwr.learn.run_folder import load_run

    return load_run(run_dir)


def controller_from_payload(p: dict[str, Any]):
    """The controller of a protocol payload (see :mod:`qlwr.experiments.protocol`).

    Keys: ``controller`` (``random``, ``forward``, ``table``, ``lwr``, ``knn``,
    ``kernel``, ``nn``, ``dqn``), ``run_dir`` for learned controllers, and the controller's
    parameters (``power``, ``degree``, ``kernel``, ``bandwidth``, ``k``, ``size``,
    ``n_neighbors``); ``episode`` takes an iterated-VQ run as it stood at the end of
    that episode (:func:`qlwr.learn.iterated_vq.episode_result`).
    """
    from qlwr.control import (
        ForwardController,
        KernelRegressionController,
        KNNController,
        LWRController,
        NNController,
        RandomController,
        TableController,
    )

    name = p["controller"]
    if name == "random":
        return RandomController(seed=int(p.get("base_seed", 0)))
    if name == "forward":
        return ForwardController()
    if "run_dir" not in p:
        raise ValueError(f"payload: controller {name!r} needs run_dir, the trained Q-table")
    if name == "dqn":
        from qlwr.baselines.dqn import DQNController

        return DQNController.from_run(p["run_dir"])
    run = _run(str(p["run_dir"]))
    if p.get("episode") is not None:
        from qlwr.learn.iterated_vq import episode_result, load_episodes

        run = episode_result(run, load_episodes(p["run_dir"]), int(p["episode"]))
    if name == "table":
        return TableController.from_run(run)
    if name == "lwr":
        kernel = p.get("kernel", "inverse_distance")
        return LWRController.from_run(
            run,
            power=float(p.get("power") or 0.0) if kernel == "inverse_distance" else 2.0,
            degree=int(p.get("degree") or 0),
            n_neighbors=int(p.get("n_neighbors", 10)),
            kernel=kernel,
            bandwidth=p.get("bandwidth"),
        )
    if name == "knn":
        return KNNController.from_run(run, k=int(p.get("k", 5)))
    if name == "kernel":
        return KernelRegressionController.from_run(run, bandwidth=float(p.get("bandwidth", 10.0)))
    if name == "nn":
        return NNController.from_run(run, size=p.get("size", "rule_of_thumb"), random_state=0)
    raise ValueError(f"payload: unknown controller {name!r}")
