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

    Keys: ``controller`` (a kind of :mod:`qlwr.control.registry`: ``random``,
    ``forward``, ``table``, ``lwr``, ``knn``, ``kernel``, ``nn``, ``dqn``), ``run_dir``
    for learned controllers, and the controller's parameters, read by the kind's
    ``from_payload`` (``power``, ``degree``, ``kernel``, ``bandwidth``, ``k``, ``size``,
    ``n_neighbors``, ``base_seed``); ``episode`` takes an iterated-VQ run as it stood
    at the end of that episode (:func:`qlwr.learn.iterated_vq.episode_result`).
    """
    from qlwr.control.registry import build_controller, get_controller_kind

    name = p["controller"]
    try:
        kind = get_controller_kind(name)
    except ValueError:
        raise ValueError(f"payload: unknown controller {name!r}") from None
    options = kind.from_payload(p)
    if not kind.needs_run:
        return build_controller(name, **options)
    if "run_dir" not in p:
        raise ValueError(f"payload: controller {name!r} needs run_dir, the trained Q-table")
    if kind.own_runs is not None:
        return build_controller(name, p["run_dir"], **options)
    run = _run(str(p["run_dir"]))
    if p.get("episode") is not None:
        from qlwr.learn.iterated_vq import episode_result, load_episodes

        run = episode_result(run, load_episodes(p["run_dir"]), int(p["episode"]))
    return build_controller(name, run, **options)
