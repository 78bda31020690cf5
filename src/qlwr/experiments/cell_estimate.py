"""How long one thesis-scale cell takes on this machine, from measured rates.

A cell is the protocol's default (:class:`~qlwr.experiments.protocol.ProtocolConfig`):
5 seeds x 3 arenas of tables trained for 650 M updates, every controller of the
protocol evaluated from 300 start poses per table and arena with a 100,000-step cap,
and the recovery runs. :func:`cell_seconds` adds up the work of every planned
condition (:func:`~qlwr.experiments.protocol.build_conditions`) at the rates
``qlwr bench`` measured: the trainer's for training, the kernel's for the random and
forward controllers, the table controller's for tables, and the LWR controller's for
every regression controller and the network (whose rate is not measured; a forward
pass of its small network costs about what an LWR query does). The evaluation is an
upper bound: it counts every run as reaching the cap.
"""

from __future__ import annotations

from collections import Counter

RATE_KEYS = {
    "train": "train_updates_per_s",
    "random": "kernel_steps_per_s",
    "forward": "kernel_steps_per_s",
    "table": "table_controller_steps_per_s",
    "lwr": "lwr_controller_steps_per_s",
    "knn": "lwr_controller_steps_per_s",
    "kernel": "lwr_controller_steps_per_s",
    "nn": "lwr_controller_steps_per_s",
}
"""The benchmark whose rate stands for each kind of work."""


def cell_work() -> dict[str, float]:
    """Steps of work per kind (see :data:`RATE_KEYS`) in one thesis-scale cell."""
    from qlwr.experiments.protocol import ProtocolConfig, build_conditions, control_seeds

    cfg = ProtocolConfig()
    main = cfg.arenas[0]
    tables = [(main, s) for s in cfg.seeds]
    if cfg.train_in_each_arena:
        tables += [(a, s) for a in cfg.arenas[1:] for s in control_seeds(cfg)]
    work: Counter[str] = Counter()
    work["train"] = float(len(tables) * cfg.train_steps)
    planned = build_conditions(cfg, {t: "" for t in tables})
    for p in planned:
        if p.kind == "recovery":
            steps = cfg.recovery_steps * cfg.recovery_runs
        else:
            steps = cfg.runs * cfg.max_steps
        work[p.condition.controller] += float(steps)
    return dict(work)


def cell_seconds(rates: dict[str, float], cores: int = 2) -> dict[str, float]:
    """Wall seconds of one cell on ``cores`` cores at ``rates`` (per core).

    Parameters
    ----------
    rates
        ``qlwr bench`` results holding every key of :data:`RATE_KEYS`.
    cores
        Cores working in parallel (the tables and the evaluation chunks are independent).

    Returns
    -------
    dict
        ``train_s``, ``evaluate_s`` (an upper bound: every run at the cap) and
        ``total_s``.
    """
    missing = sorted({RATE_KEYS[k] for k in RATE_KEYS} - set(rates))
    if missing:
        raise ValueError(f"rates: expected the benchmarks {missing} as well")
    if cores < 1:
        raise ValueError(f"cores: expected >= 1, got {cores}")
    seconds = {k: w / rates[RATE_KEYS[k]] / cores for k, w in cell_work().items()}
    train = seconds.pop("train")
    evaluate = sum(seconds.values())
    return {"train_s": train, "evaluate_s": evaluate, "total_s": train + evaluate}
