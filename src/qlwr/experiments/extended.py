"""``qlwr reproduce --extended``: the methods beyond the thesis on the same protocol.

For every extra learning method (SARSA(lambda), online LWR in both modes, iterated
vector quantisation) the stage trains one table per protocol seed in the main arena
with the protocol's budget and preset, then evaluates each table, and LWR over it,
exactly like the Q-tables of the main sweep: the same start poses, run cap, runs per
condition, recovery runs and work functions. Its conditions live in a sweep of their
own (``extended``) in the same store, so the thesis' claims, judged on the main
sweep, never see them; the report gains a section comparing every method's table and
LWR controller with the Q-learning ones of the main sweep. Iterated VQ's table is
also evaluated as it stood at the end of each of its episodes (to the first
collision), which shows whether redrawing the states helps, episode by episode.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._files import atomic_write_text
from qlwr.experiments.protocol import (
    PlannedCondition,
    ProtocolConfig,
    _condition,
    main_arena_pair,
    table_payload,
)

SWEEP_ID = "extended"
DQN_SWEEP_ID = "extended-dqn"
"""The DQN baseline's conditions: a sweep of their own, since they need the optional
extra ``qlwr[deep]`` and have a budget of their own (env steps)."""
DQN_STEPS = 200_000
"""Env steps per DQN seed (:data:`qlwr.baselines.dqn.DEFAULT_STEPS`, its documented
budget): the network learns about a thousand times slower per step than a table."""
EXTENDED_FILE = "extended.json"
"""The stage's result beside the store: the report's rows and each table's training summary."""


def extra_methods() -> list[tuple[str, str, Any]]:
    """``(method, label, method configuration)`` of every extra table the stage trains:
    the :attr:`~qlwr.learn.methods.Method.variants` of every registered method."""
    from qlwr.learn.methods import methods

    return [(m.name, v.label, v.config) for m in methods() for v in m.variants]


def method_configs(cfg: ProtocolConfig) -> list[tuple[str, Any]]:
    """``(label, TrainConfig)`` of every extra table: each method for each seed."""
    from qlwr.learn.train_config import TrainConfig

    main = cfg.arenas[0]
    out = []
    for method, label, config in extra_methods():
        base = TrainConfig.from_preset(
            cfg.preset, arena=main, steps=cfg.train_steps, method=method, method_config=config
        )
        out += [(label, replace(base, seed=seed)) for seed in cfg.seeds]
    return out


def train_methods(
    cfg: ProtocolConfig, runs_dir: Path, log: Callable[[str], None]
) -> dict[tuple[str, int], str]:
    """Train (or resume, or reuse) every extra table; ``(label, seed) -> run folder``."""
    from qlwr.learn.parallel import run_dir_for, train_many
    from qlwr.learn.trainer import load_run

    todo: dict[str, list[Any]] = {}
    dirs = {}
    for label, tc in method_configs(cfg):
        d = run_dir_for(tc, runs_dir)
        dirs[(label, tc.seed)] = str(d)
        try:
            done = load_run(d).config.to_dict() == tc.to_dict()
        except (FileNotFoundError, ValueError):
            done = False
        if not done:
            todo.setdefault(label, []).append(tc)
    for label, configs in todo.items():
        log(f"extended: training {label}, seeds {[c.seed for c in configs]} ...")
        train_many(configs, runs_dir, resume=True)  # distinct seeds per method
    if not todo:
        log("extended: every table already trained")
    return dirs


def dqn_label(steps: int) -> str:
    """The report's name of the DQN baseline trained for ``steps`` env steps."""
    return f"DQN ({steps:,} env steps)"


def _train_dqn_one(run_dir: str, preset: str, arena: str, steps: int, seed: int) -> str:
    from qlwr.baselines.dqn import train_dqn

    return str(
        train_dqn(run_dir, preset=preset, arena=arena, total_steps=steps, seed=seed, resume=True)
    )


def train_dqn_seeds(
    cfg: ProtocolConfig, runs_dir: Path, steps: int, log: Callable[[str], None]
) -> tuple[dict[tuple[str, int], str], str | None]:
    """Train (or resume, or reuse) one DQN per protocol seed in the main arena, two at a
    time; ``((label, seed) -> run folder, None)``, or ``({}, why)`` when the optional
    extra is missing or ``steps`` is 0."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    from qlwr._workers import worker_initializer
    from qlwr.baselines import MissingExtraError, require_deep

    if steps <= 0:
        return {}, "not run (--dqn-steps 0)"
    try:
        require_deep()
    except MissingExtraError as exc:
        log(f"extended: DQN skipped: {exc}")
        return {}, f"not run: {exc}"
    main = cfg.arenas[0]
    label = dqn_label(steps)
    dirs = {(label, s): str(runs_dir / f"{Path(main).stem}__dqn__seed{s}") for s in cfg.seeds}
    log(f"extended: training {label}, seeds {list(cfg.seeds)} ...")
    workers = min(2, len(dirs), os.cpu_count() or 1)
    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=worker_initializer, initargs=(os.getpid(),)
    )
    with pool:
        futures = [
            pool.submit(_train_dqn_one, d, cfg.preset, main, steps, seed)
            for (_, seed), d in sorted(dirs.items())
        ]
        for f in futures:
            f.result()
    return dirs, None


def build_extended_conditions(
    cfg: ProtocolConfig, dirs: dict[tuple[str, int], str]
) -> list[PlannedCondition]:
    """The table and the thesis' LWR controller over every extra table, to the first
    collision and in recovery runs, in the main arena; for iterated VQ also the table
    at the end of every episode, to the first collision; a DQN run's network."""
    from qlwr.learn.train_config import TrainConfig

    main = cfg.arenas[0]
    planned = []
    for (label, seed), run_dir in sorted(dirs.items()):
        info = json.loads((Path(run_dir) / "run.json").read_text())
        if info["method"] == "dqn":
            planned += main_arena_pair(cfg, "dqn", run_dir, seed, {}, {"method": label})
            continue
        config = TrainConfig.from_dict(info["config"])
        count = config.method_spec.episodes
        for e in range(0 if count is None else count(config)):
            cond = _condition("table", main, main, seed, {"method": label, "episode": e})
            payload = table_payload(cfg, main, "table", run_dir, {"episode": e})
            planned.append(PlannedCondition(cond, payload))
        for name, params in (("table", {}), ("lwr", {"power": 2.0, "degree": 0})):
            planned += main_arena_pair(cfg, name, run_dir, seed, params, {"method": label})
    return planned


def extended_stage(
    store_path: Path,
    cfg: ProtocolConfig,
    runs_dir: Path,
    executor: Any,
    code: dict[str, Any],
    log: Callable[[str], None],
    progress: Any = None,
    dqn_steps: int = DQN_STEPS,
    curves: Any = None,
) -> None:
    """Train the extra tables (and the DQN baseline, ``dqn_steps`` env steps per seed; 0
    or a missing ``qlwr[deep]`` skips it) and run their sweeps into the store; with
    ``curves`` (a :class:`~qlwr.experiments.curves.CurvesPlan`) also the learning curves
    at equal experience (:func:`qlwr.experiments.curves.curves_stage`), whose result
    goes into ``extended.json`` under ``"curves"``."""
    from qlwr.experiments.evaluation import evaluate_planned
    from qlwr.sweeps.store import ResultsStore

    dirs = train_methods(cfg, runs_dir, log)
    dqn_dirs, dqn_note = train_dqn_seeds(cfg, runs_dir, dqn_steps, log)
    sweeps = [(SWEEP_ID, {**cfg.to_dict(), "extended": True}, dirs)]
    if dqn_dirs:
        sweeps.append((DQN_SWEEP_ID, {**cfg.to_dict(), "dqn_steps": dqn_steps}, dqn_dirs))
    with ResultsStore(store_path) as store:
        for sweep_id, sweep_config, sweep_dirs in sweeps:
            store.create_sweep(sweep_id, sweep_config, code, resume=True)
            planned = build_extended_conditions(cfg, sweep_dirs)
            evaluate_planned(store, sweep_id, planned, cfg, executor, lambda _: progress, log)
    summaries = {f"{label}|{seed}": _run_summary(d) for (label, seed), d in dirs.items()}
    summaries.update({f"{label}|{seed}": _dqn_summary(d) for (label, seed), d in dqn_dirs.items()})
    result = extended_result(store_path, summaries)
    result["dqn_note"] = dqn_note
    if curves is not None:
        from qlwr.experiments.curves import curves_stage

        result["curves"] = curves_stage(
            store_path, cfg, curves, runs_dir / "curves", executor, code, log, progress
        )
    atomic_write_text(store_path.parent / EXTENDED_FILE, json.dumps(result, indent=1) + "\n")


def _dqn_summary(run_dir: str) -> dict[str, Any]:
    info = json.loads((Path(run_dir) / "run.json").read_text())
    return {
        "env_steps": info["env_steps"],
        "wall_seconds": info["wall_seconds"],
        "env_steps_per_s": round(info["env_steps"] / max(info["wall_seconds"], 1e-9), 1),
    }


def _run_summary(run_dir: str) -> dict[str, Any]:
    info = json.loads((Path(run_dir) / "run.json").read_text())
    from qlwr.learn.methods import get_method

    keep = get_method(info["method"]).summary_keys
    out = {k: info["summary"][k] for k in keep if k in info["summary"]}
    out["steps_per_s"] = info["timings"].get("steps_per_s")
    return out


def extended_result(
    store_path: Path, summaries: dict[str, Any] | None = None, rng: Any = 0
) -> dict[str, Any]:
    """Every method's table and LWR controller against Q-learning's, as JSON-ready rows.

    Parameters
    ----------
    store_path
        The reproduction's store, holding the main and the ``extended`` sweeps.
    summaries
        ``"label|seed" -> `` the training summary of each extra table (refits, ``max
        |Q|``, divergence).
    rng
        Seed of the bootstrap of the confidence intervals.
    """
    from qlwr.experiments.results import load_groups
    from qlwr.experiments.summaries import recovery_mean, summarize_group
    from qlwr.sweeps.store import ResultsStore

    with ResultsStore(store_path, readonly=True) as store:
        main_groups = load_groups(store, "reproduce")
        ext_groups = load_groups(store, SWEEP_ID)
        if DQN_SWEEP_ID in {s["sweep_id"] for s in store.sweeps()}:
            ext_groups += load_groups(store, DQN_SWEEP_ID)
    gen = np.random.default_rng(rng)
    main = next((g.arena for g in ext_groups), None)
    rows = []
    for name, label in (("table", "Q-table"), ("lwr", "LWR n=2"), ("dqn", "Q-network")):
        pairs = []
        base = _thesis_group(main_groups, name, main, "first_collision")
        if base is not None:
            rec = _thesis_group(main_groups, name, main, "recovery")
            pairs.append(("Q-learning (thesis)", base, rec))
        for g in ext_groups:
            if "episode" in g.params:
                continue
            if g.controller == name and g.experiment == "first_collision":
                method = g.params.get("method", "?")
                rec = next(
                    (
                        r
                        for r in ext_groups
                        if (r.controller, r.experiment) == (name, "recovery")
                        and r.params.get("method") == method
                    ),
                    None,
                )
                pairs.append((method, g, rec))
        for method, g, rec in pairs:
            s = summarize_group(g, gen)
            rows.append(
                {
                    "method": method,
                    "controller": label,
                    **{k: s[k] for k in ("seeds", "n", "mean", "lo", "hi", "median")},
                    **{k: s[k] for k in ("censored", "metres", "stalled")},
                    "coverage": recovery_mean(rec, "coverage_fraction"),
                    "stuck": recovery_mean(rec, "stuck_fraction"),
                    "collisions_per_10k": recovery_mean(rec, "collisions_per_10k"),
                }
            )
    return {
        "arena": main,
        "rows": rows,
        "episodes": _episode_rows(ext_groups, summaries or {}, gen),
        "training": summaries or {},
    }


def _episode_rows(groups: list[Any], summaries: dict[str, Any], gen: Any) -> list[dict]:
    """Iterated VQ's table at the end of each episode, with the points' movement
    into that episode (mean over seeds of the mean distance, IR units)."""
    from qlwr.experiments.summaries import summarize_group

    rows = []
    for g in sorted(
        (g for g in groups if "episode" in g.params),
        key=lambda g: (g.params.get("method", ""), g.params["episode"]),
    ):
        method, e = g.params.get("method", "?"), int(g.params["episode"])
        mine = [v for k, v in summaries.items() if k.rsplit("|", 1)[0] == method]
        moved = [
            m["mean"]
            for v in mine
            for m in v.get("movement", [])
            if m["episode"] == e and m["mean"] is not None
        ]
        observed = [v["states_observed"][e] for v in mine if len(v.get("states_observed", [])) > e]
        s = summarize_group(g, gen)
        rows.append(
            {
                "method": method,
                "episode": e,
                **{k: s[k] for k in ("seeds", "n", "mean", "lo", "hi", "median", "stalled")},
                "movement": float(np.mean(moved)) if moved else None,
                "states_observed": float(np.mean(observed)) if observed else None,
            }
        )
    return rows


def extended_lines(result: dict[str, Any]) -> list[str]:
    """The report section rendered from :func:`extended_result`."""
    from qlwr.experiments.claims import fmt as _fmt

    lines = [
        "## Beyond the thesis: other learning methods on the same protocol",
        "",
        "Each method learned one table per seed in the main arena with the same budget and "
        "preset as the Q-tables above; each table, and LWR (10 neighbours, 1/d^2) over it, "
        "drove the same start poses (`qlwr reproduce --extended`). Steps and metres are to "
        "the first collision (mean with a hierarchical bootstrap 95% CI over seeds and runs); "
        "a stalled run reached the cap without moving one body length in its last 2,000 "
        "steps. Coverage, stuck windows and collisions come from the long recovery runs.",
        "",
        "| method | controller | seeds | mean steps (95% CI) | median | censored | "
        "mean metres | stalled | coverage | stuck windows | collisions per 10k steps |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['method']} | {r['controller']} | {r['seeds']} | {_fmt(r['mean'])} "
            f"({_fmt(r['lo'])}-{_fmt(r['hi'])}) | {_fmt(r['median'])} | {_pct(r['censored'])} | "
            f"{_fmt(r['metres'])} | {_pct(r['stalled'])} | {_pct(r['coverage'])} | "
            f"{_pct(r['stuck'])} | {_fmt(r['collisions_per_10k'])} |"
        )
    online = {k: v for k, v in result.get("training", {}).items() if "refits" in v}
    if online:
        lines += ["", "Online LWR while learning, per table:", ""]
        for key, v in sorted(online.items()):
            label, seed = key.rsplit("|", 1)
            flag = "**diverged**" if v["diverged"] else "bounded"
            lines.append(
                f"- {label}, seed {seed}: refits: {v['refits']}, taking {v['refit_seconds']:.2f} s "
                f"in all; max |Q| {v['max_abs_q']:.1f} against the tabular bound "
                f"{v['q_bound']:.1f}: {flag}"
            )
    dqn = {k: v for k, v in result.get("training", {}).items() if "env_steps" in v}
    if dqn:
        lines += ["", "DQN training, per seed (one PyTorch thread on this machine):", ""]
        for key, v in sorted(dqn.items()):
            label, seed = key.rsplit("|", 1)
            lines.append(
                f"- {label}, seed {seed}: {v['env_steps']:,} env steps in "
                f"{v['wall_seconds']:,.0f} s ({v['env_steps_per_s']:,.0f} env steps/s)"
            )
    elif result.get("dqn_note"):
        lines += ["", f"DQN baseline: {result['dqn_note']}."]
    episodes = result.get("episodes") or []
    if episodes:
        lines += [
            "",
            "Iterated vector quantisation, episode by episode: the table as it stood at the "
            "end of each episode (its last Q-values, not the average of saved tables the "
            "rows above use) drove the same start poses. Episode 0 learned on the grid of IR "
            "levels; each later one on the Voronoi cells of the centroids observed in the "
            "episode before it. Movement is the mean distance (IR units) from a state's "
            "centroid in the previous episode to its centroid in this one.",
            "",
            "| method | episode | seeds | mean steps (95% CI) | median | stalled | "
            "states observed | movement of the points |",
            "| --- | ---: | ---: | --- | ---: | ---: | ---: | ---: |",
        ]
        for r in episodes:
            lines.append(
                f"| {r['method']} | {r['episode']} | {r['seeds']} | {_fmt(r['mean'])} "
                f"({_fmt(r['lo'])}-{_fmt(r['hi'])}) | {_fmt(r['median'])} | "
                f"{_pct(r['stalled'])} | {_fmt(r['states_observed'])} | "
                f"{'-' if r['movement'] is None else _fmt(r['movement'])} |"
            )
    return [*lines, ""]


def extended_section(
    result: dict[str, Any] | None, figs: dict[str, str], fig_dir: Path
) -> list[str]:
    """The report's section of the extended stage (nothing when it did not run), and its
    figure, recorded in ``figs`` (title -> file name in ``fig_dir``)."""
    if result is None:
        return []
    if result.get("rows"):
        from qlwr.experiments import figures

        figs["learning methods beyond the thesis, and iterated VQ per episode"] = (
            figures.fig_methods(result, fig_dir / "extended_methods.png").name
        )
    from qlwr.experiments.curves import curves_section

    return ["", *extended_lines(result), *curves_section(result.get("curves"), figs, fig_dir)]


def _pct(x: float) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.0%}"


def _thesis_group(groups: list[Any], name: str, arena: str, experiment: str) -> Any:
    """The main sweep's Q-table or LWR n=2 (degree 0) group of the main arena's tables."""
    for g in groups:
        if (g.controller, g.arena, g.train_arena, g.experiment) != (name, arena, arena, experiment):
            continue
        if name == "table" or (g.power == 2.0 and g.degree == 0 and g.kernel != "gaussian"):
            return g
    return None


__all__ = [
    "EXTENDED_FILE",
    "SWEEP_ID",
    "extended_lines",
    "extended_result",
    "extended_section",
    "extended_stage",
    "extra_methods",
    "method_configs",
]
