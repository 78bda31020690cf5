"""Learning curves at equal experience: every learner's greedy controller after the
same numbers of env steps.

For each method of :data:`CURVE_METHODS` (Q-learning, SARSA(lambda), iterated VQ, DQN,
PPO) and each protocol seed, one training run goes to the method's largest budget
and leaves a snapshot at every budget on the way
(:func:`qlwr.learn.snapshots.train_with_snapshots`, the ``snapshots`` of
:func:`qlwr.baselines.sb3_run.train_sb3`). Each snapshot's controllers (the table
and LWR n = 2 over it; the network) drive the protocol's start poses to the first
collision and one long recovery run per seed, in a sweep of their own
(:data:`SWEEP_ID`) of the results store, with the protocol's work functions. The
result, :func:`curves_result`, gives per budget and controller the restricted mean
steps to the first collision with its seed-clustered interval
(:func:`qlwr.experiments.summaries.summarize_group`), collisions per 10,000 steps in
the recovery runs with a seed-level interval, and what goes furthest at that budget,
judged by :func:`qlwr.analysis.compare.judge` against every other controller.

An env step is one step of one robot: one update of a table, one transition of a
network's experience. The deep baselines are capped by ``limits`` (their steps cost
hundreds of times more), so they join the curves at the budgets they reach.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from qlwr._workers import pool_finish_s, worker_initializer
from qlwr.experiments.protocol import PlannedCondition, ProtocolConfig, main_arena_pair

SWEEP_ID = "curves"
CURVES_FILE = "curves.json"
"""The curves' result beside the store (a reproduction's ``extended.json`` holds it too)."""
FIGURE_FILE = "learning_curves.png"
LWR_PARAMS = {"power": 2.0, "degree": 0}
"""The thesis' LWR controller over a table (10 neighbours, 1/d^2)."""


@dataclass(frozen=True)
class CurveMethod:
    """A learner on the curves: its registered method and the controllers it yields."""

    label: str
    """The name in tables and figures."""
    method: str
    """The method of :mod:`qlwr.learn.methods` (``qlwr train --method``)."""
    controllers: tuple[str, ...]
    """Controller kinds evaluated per snapshot (``table`` and ``lwr``, or the network's)."""
    algorithm: str | None = None
    """For a deep baseline, its :class:`~qlwr.baselines.sb3_run.Algorithm` as an
    entry-point string (``"module:ATTRIBUTE"``); ``None`` for a tabular method."""

    @property
    def deep(self) -> bool:
        """A deep baseline (trained by Stable-Baselines3, needs ``qlwr[deep]``)."""
        return self.algorithm is not None


CURVE_METHODS: tuple[CurveMethod, ...] = (
    CurveMethod("Q-learning", "qlearning", ("table", "lwr")),
    CurveMethod("SARSA(lambda=0.9)", "sarsa-lambda", ("table", "lwr")),
    CurveMethod("iterated VQ (4 episodes)", "iterated-vq", ("table", "lwr")),
    CurveMethod("DQN", "dqn", ("dqn",), "qlwr.baselines.dqn:ALGORITHM"),
    CurveMethod("PPO", "ppo", ("ppo",), "qlwr.baselines.ppo:ALGORITHM"),
)
"""The learners on the curves, in the order of the tables."""

DEFAULT_LIMITS: Mapping[str, int] = {"dqn": 10_000_000, "ppo": 10_000_000}
"""The largest budget of each deep baseline unless told."""

CONTROLLER_LABELS = {"table": "table", "lwr": "LWR n=2", "dqn": "network", "ppo": "network"}


@dataclass(frozen=True)
class CurvesPlan:
    """The budgets of a curves study.

    Parameters
    ----------
    budgets
        Env steps at which every learner is measured (sorted, distinct).
    limits
        Method -> its largest budget; a method is measured at the budgets up to it.
    """

    budgets: tuple[int, ...]
    limits: Mapping[str, int] = field(default_factory=lambda: dict(DEFAULT_LIMITS))

    def __post_init__(self) -> None:
        from qlwr.learn.snapshots import check_budgets

        object.__setattr__(self, "budgets", check_budgets(self.budgets))
        known = {m.method for m in CURVE_METHODS}
        for method, limit in self.limits.items():
            if method not in known:
                raise ValueError(
                    f"limits: unknown method {method!r}; expected one of {', '.join(sorted(known))}"
                )
            if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
                raise ValueError(f"limits: {method}: expected a step count >= 1, got {limit!r}")
        object.__setattr__(self, "limits", dict(self.limits))

    def budgets_of(self, method: str) -> tuple[int, ...]:
        """The budgets at which ``method`` is measured (possibly none)."""
        limit = self.limits.get(method)
        return tuple(b for b in self.budgets if limit is None or b <= limit)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (the sweep's configuration)."""
        return {"budgets": list(self.budgets), "limits": dict(sorted(self.limits.items()))}


@dataclass(frozen=True)
class CurveJob:
    """One training run of the curves: a method, a seed, its budgets."""

    method: CurveMethod
    seed: int
    budgets: tuple[int, ...]
    run_dir: str


def plan_jobs(cfg: ProtocolConfig, plan: CurvesPlan, runs_dir: Path, deep: bool) -> list[CurveJob]:
    """Every training run (the deep baselines' only when ``deep``), cheapest first."""
    main = Path(cfg.arenas[0]).stem
    jobs = []
    for m in CURVE_METHODS:
        budgets = plan.budgets_of(m.method)
        if not budgets or (m.deep and not deep):
            continue
        for seed in cfg.seeds:
            name = f"{main}__{m.method}__{budgets[-1]}__seed{seed}"
            jobs.append(CurveJob(m, int(seed), budgets, str(runs_dir / name)))
    return jobs


def _train_job(job: CurveJob, preset: str, arena: str) -> dict[str, Any]:
    """Train one job with its snapshots (in a worker process); the env steps it
    trained in this call (0 for a run already finished) and its wall seconds."""
    t0 = time.perf_counter()
    target = job.budgets[-1]
    if job.method.algorithm is not None:
        import importlib

        from qlwr.baselines import _sb3
        from qlwr.baselines.sb3_run import CHECKPOINT_FILE, train_sb3

        ckpt = Path(job.run_dir) / CHECKPOINT_FILE
        start = int(_sb3.read_meta(ckpt).get("step", 0)) if ckpt.is_file() else 0
        module, _, attr = job.method.algorithm.partition(":")
        train_sb3(
            getattr(importlib.import_module(module), attr),
            job.run_dir,
            preset=preset,
            arena=arena,
            total_steps=target,
            seed=job.seed,
            resume=True,
            snapshots=job.budgets,
        )
    else:
        from qlwr.learn.snapshots import train_with_snapshots
        from qlwr.learn.train_config import TrainConfig
        from qlwr.learn.trainer import checkpoint_step

        start = checkpoint_step(job.run_dir) if Path(job.run_dir).is_dir() else 0
        config = TrainConfig.from_preset(
            preset, arena=arena, steps=target, method=job.method.method, seed=job.seed
        )
        train_with_snapshots(config, job.run_dir, job.budgets)
    return {"seconds": time.perf_counter() - t0, "steps": max(target - start, 0)}


def train_jobs(
    jobs: Sequence[CurveJob], cfg: ProtocolConfig, log: Callable[[str], None], workers: int = 2
) -> None:
    """Train every job, ``workers`` at a time, logging each with the rate and an ETA."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if not jobs:
        return
    t0 = time.perf_counter()
    n = max(1, min(workers, len(jobs), os.cpu_count() or 1))
    ctx = mp.get_context("spawn")
    pool = ProcessPoolExecutor(
        n, mp_context=ctx, initializer=worker_initializer, initargs=(os.getpid(),)
    )
    rates: dict[str, list[float]] = {}  # method -> [steps, seconds] trained in this call
    with pool:
        futures = {pool.submit(_train_job, j, cfg.preset, cfg.arenas[0]): j for j in jobs}
        # The pool starts the jobs in order, each when a worker comes free.
        started = {id(j): t0 for j in jobs[:n]}
        queued = list(jobs[n:])
        for k, f in enumerate(as_completed(futures), 1):
            job = futures[f]
            done = f.result()
            now = time.perf_counter()
            started.pop(id(job))
            if queued:
                started[id(queued.pop(0))] = now
            if done["steps"]:
                seen = rates.setdefault(job.method.method, [0.0, 0.0])
                seen[0] += done["steps"]
                seen[1] += done["seconds"]
                what = (
                    f"{done['steps']:,} steps in {done['seconds']:,.0f} s "
                    f"({done['steps'] / max(done['seconds'], 1e-9):,.0f} steps/s)"
                )
            else:
                what = f"already trained to {job.budgets[-1]:,} steps"
            running = [(j, now - started[id(j)]) for j in jobs if id(j) in started]
            per_s = {m: steps / max(sec, 1e-9) for m, (steps, sec) in rates.items()}
            eta, untimed = training_eta(running, queued, per_s, n)
            log(
                f"curves: trained {k}/{len(jobs)}: {job.method.label}, seed {job.seed}, "
                f"{what}; elapsed {(now - t0) / 60:.1f} min, ETA {_eta_text(eta, untimed)}"
            )


def training_eta(
    running: Sequence[tuple[CurveJob, float]],
    queued: Sequence[CurveJob],
    steps_per_s: Mapping[str, float],
    workers: int,
) -> tuple[float, dict[str, int]]:
    """Seconds until the last timed job ends, and the jobs of untimed methods.

    Parameters
    ----------
    running
        The jobs being trained, each with its seconds so far.
    queued
        The jobs not started, in the order the pool starts them.
    steps_per_s
        Method -> the env steps per wall second its jobs trained at so far (a method
        with none yet is missing).
    workers
        The pool's processes.

    Returns
    -------
    eta, untimed
        Each timed job takes its largest budget at its method's rate (a running one
        what is left of that, at least nothing; a queued one in full, though a resumed
        study may find it partly trained); the queued ones each go to the first worker
        to come free. A job of a method with no finished job cannot be timed: it is left out
        of ``eta`` and counted in ``untimed`` (method label -> jobs), so ``eta`` is
        then a lower bound.
    """
    untimed: dict[str, int] = {}

    def cost(job: CurveJob) -> float | None:
        rate = steps_per_s.get(job.method.method)
        if not rate:
            untimed[job.method.label] = untimed.get(job.method.label, 0) + 1
            return None
        return job.budgets[-1] / rate

    busy = []
    for job, elapsed in running:
        c = cost(job)
        busy.append(0.0 if c is None else max(c - elapsed, 0.0))
    waiting = [c for c in map(cost, queued) if c is not None]
    return pool_finish_s(busy, waiting, workers), untimed


def _eta_text(eta: float, untimed: Mapping[str, int]) -> str:
    """``12.5 min``, or ``at least 12.5 min + 5 DQN runs not yet timed``."""
    if not untimed:
        return f"{eta / 60:.1f} min"
    runs = ", ".join(f"{k} {label}" for label, k in untimed.items())
    return f"at least {eta / 60:.1f} min + {runs} run(s) not yet timed"


def build_curve_conditions(cfg: ProtocolConfig, jobs: Sequence[CurveJob]) -> list[PlannedCondition]:
    """Every snapshot's controllers, to the first collision and in a recovery run."""
    from qlwr.learn.run_folder import snapshot_dir

    planned = []
    for job in jobs:
        for budget in job.budgets:
            run_dir = str(snapshot_dir(job.run_dir, budget))
            tags = {"method": job.method.label, "budget": budget}
            for name in job.method.controllers:
                params = LWR_PARAMS if name == "lwr" else {}
                planned += main_arena_pair(cfg, name, run_dir, job.seed, params, tags)
    return planned


def curves_stage(
    store_path: Path,
    cfg: ProtocolConfig,
    plan: CurvesPlan,
    runs_dir: Path,
    executor: Any,
    code: dict[str, Any],
    log: Callable[[str], None],
    progress: Any = None,
) -> dict[str, Any]:
    """Train the curves' runs, evaluate their snapshots into the store, and return
    (and write beside the store, :data:`CURVES_FILE`) :func:`curves_result`.

    Resumable: runs resume from their checkpoints, written snapshots are kept, and the
    sweep continues where it stopped.
    """
    from qlwr._files import atomic_write_text
    from qlwr.baselines import MissingExtraError, require_deep
    from qlwr.experiments.evaluation import evaluate_planned
    from qlwr.sweeps.store import ResultsStore

    t0 = time.perf_counter()
    note = None
    try:
        require_deep()
        deep = True
    except MissingExtraError as exc:
        deep, note = False, f"the deep baselines were not run: {exc}"
        log(f"curves: {note}")
    jobs = plan_jobs(cfg, plan, runs_dir, deep)
    with ResultsStore(store_path) as store:  # other stored settings: refused before training
        store.create_sweep(SWEEP_ID, {**cfg.to_dict(), **plan.to_dict()}, code, resume=True)
    log(f"curves: {len(jobs)} training runs, budgets {', '.join(f'{b:,}' for b in plan.budgets)}")
    train_jobs(jobs, cfg, log)
    train_s = time.perf_counter() - t0
    with ResultsStore(store_path) as store:
        planned = build_curve_conditions(cfg, jobs)
        evaluate_planned(store, SWEEP_ID, planned, cfg, executor, lambda _: progress, log)
    result = curves_result(store_path, jobs)
    result["note"] = note
    result["wall_seconds"] = {
        "training": round(train_s, 1),
        "evaluation": round(time.perf_counter() - t0 - train_s, 1),
    }
    atomic_write_text(store_path.parent / CURVES_FILE, json.dumps(result, indent=1) + "\n")
    return result


def _training(jobs: Sequence[CurveJob]) -> list[dict[str, Any]]:
    """Each run's steps, wall seconds and steps per second (from its ``run.json``)."""
    rows = []
    for job in jobs:
        try:
            info = json.loads((Path(job.run_dir) / "run.json").read_text())
        except (OSError, ValueError):
            continue
        if job.method.deep:
            steps, seconds = info["env_steps"], info["wall_seconds"]
        else:
            steps, seconds = info["summary"]["steps"], info["timings"]["seconds"]
        rows.append(
            {
                "method": job.method.label,
                "seed": job.seed,
                "steps": int(steps),
                "seconds": float(seconds),
                "steps_per_s": float(steps) / max(float(seconds), 1e-9),
            }
        )
    return rows


def _seed_interval(values: np.ndarray, label: str, gen: np.random.Generator) -> tuple:
    """The mean of per-seed values with its seed-level t interval (bootstrap over seeds)."""
    from qlwr.analysis.bootstrap import N_BOOT
    from qlwr.analysis.compare import from_boot

    k = len(values)
    if k == 0:
        return math.nan, math.nan, math.nan
    mean = float(values.mean())
    if k < 2:
        return mean, math.nan, math.nan
    boot = values[gen.integers(0, k, (N_BOOT, k))].mean(axis=1)
    lo, hi = from_boot(label, "", "collisions", mean, boot, k).interval()
    return mean, max(float(lo), 0.0), float(hi)


def curves_result(store_path: Path, jobs: Sequence[CurveJob] = (), rng: Any = 0) -> dict[str, Any]:
    """The curves as JSON-ready rows: per budget and controller, the restricted mean
    steps (seed-clustered 95% CI), collisions per 10,000 steps (seed-level 95% CI),
    and per budget what goes furthest, judged (see the module docstring)."""
    from qlwr.experiments.results import load_groups
    from qlwr.experiments.summaries import summarize_group
    from qlwr.sweeps.store import ResultsStore

    with ResultsStore(store_path, readonly=True) as store:
        groups = load_groups(store, SWEEP_ID)
    gen = np.random.default_rng(rng)
    order = {m.label: i for i, m in enumerate(CURVE_METHODS)}
    first = [g for g in groups if g.experiment == "first_collision"]
    first.sort(key=lambda g: (g.params["budget"], order.get(g.params["method"], 99), g.controller))
    rows = []
    for g in first:
        method, budget = g.params["method"], int(g.params["budget"])
        rec = next(
            (
                r
                for r in groups
                if r.experiment == "recovery"
                and r.controller == g.controller
                and (r.params["method"], int(r.params["budget"])) == (method, budget)
            ),
            None,
        )
        per_seed = np.array(
            [m["collisions_per_10k"] for m in (rec.metrics if rec else {}).values()]
        )
        s = summarize_group(g, gen)
        c_mean, c_lo, c_hi = _seed_interval(per_seed, g.label, gen)
        rows.append(
            {
                "budget": budget,
                "method": method,
                "controller": CONTROLLER_LABELS.get(g.controller, g.controller),
                **{k: s[k] for k in ("seeds", "n", "mean", "lo", "hi", "median", "censored")},
                "stalled": s["stalled"],
                "collisions_per_10k": c_mean,
                "collisions_lo": c_lo,
                "collisions_hi": c_hi,
            }
        )
    return {
        "arena": first[0].arena if first else None,
        "budgets": sorted({r["budget"] for r in rows}),
        "rows": rows,
        "winners": [
            _winner(b, [g for g in first if g.params["budget"] == b], gen)
            for b in sorted({int(g.params["budget"]) for g in first})
        ],
        "training": _training(jobs),
    }


def _winner(budget: int, groups: Sequence[Any], gen: np.random.Generator) -> dict[str, Any]:
    """What goes furthest at ``budget``: the largest restricted mean, compared with
    every other controller (seed-clustered, Holm across them), and the verdict."""
    from qlwr.analysis.compare import compare
    from qlwr.analysis.rmst import rmst
    from qlwr.analysis.samples import sample_of
    from qlwr.analysis.verdicts import NOT_JUDGED, judge

    def name(g: Any) -> str:
        return f"{g.params['method']}, {CONTROLLER_LABELS.get(g.controller, g.controller)}"

    samples = [(name(g), replace(sample_of(g), label=name(g))) for g in groups]
    samples = [(n, s) for n, s in samples if s.n_runs]
    if not samples:
        return {"budget": budget, "best": None, "verdict": NOT_JUDGED, "reason": "no runs"}
    tau = max(float(v[1].max()) for _, s in samples for v in s.seeds.values())
    means = [rmst(*_pooled(s), tau) for _, s in samples]
    best = int(np.argmax(means))
    best_name, best_sample = samples[best]
    members = [
        compare(best_sample, s, tau=tau, rng=gen, cox=False)
        for i, (_, s) in enumerate(samples)
        if i != best
    ]
    verdict = judge(members)
    return {
        "budget": budget,
        "best": best_name,
        "verdict": verdict.verdict,
        "reason": verdict.reason,
        "runner_up": samples[int(np.argsort(means)[-2])][0] if len(samples) > 1 else None,
    }


def _pooled(s: Any) -> tuple[np.ndarray, np.ndarray]:
    t = np.concatenate([v[1] for v in s.seeds.values()])
    e = np.concatenate([v[2] for v in s.seeds.values()])
    return t, e


def winner_text(w: dict[str, Any]) -> str:
    """One line of the section: what goes furthest at a budget, and the verdict."""
    head = f"- {w['budget']:,} env steps: "
    if w["best"] is None:
        return head + f"not judged ({w['reason']})"
    if w["verdict"] == "reproduced":
        return (
            head + f"**{w['best']}** goes furthest, ahead of every other controller ({w['reason']})"
        )
    if w["verdict"] == "not judged":
        return head + f"{w['best']} has the largest mean; not judged: {w['reason']}"
    return head + f"{w['best']} has the largest mean; not shown ahead of all: {w['reason']}"


def curves_lines(result: dict[str, Any]) -> list[str]:
    """The report section rendered from :func:`curves_result`."""
    from qlwr.experiments.claims import fmt as _fmt

    lines = [
        "## Learning curves at equal experience",
        "",
        "Each learner trained one run per seed in the main arena; its controllers were "
        "measured as they stood after each budget of env steps (one step of one robot: an "
        "update of a table, a transition of a network), on the protocol's start poses. Steps "
        "are the restricted mean to the first collision with a seed-clustered 95% CI; "
        "collisions per 10,000 steps come from one recovery run per seed (mean over seeds, "
        "seed-level 95% CI).",
        "",
        "| env steps | method | controller | seeds | mean steps (95% CI) | censored | "
        "stalled | collisions per 10k steps (95% CI) |",
        "| ---: | --- | --- | ---: | --- | ---: | ---: | --- |",
    ]
    for r in result["rows"]:
        lines.append(
            f"| {r['budget']:,} | {r['method']} | {r['controller']} | {r['seeds']} | "
            f"{_fmt(r['mean'])} ({_fmt(r['lo'])}-{_fmt(r['hi'])}) | {_pct(r['censored'])} | "
            f"{_pct(r['stalled'])} | {_fmt(r['collisions_per_10k'])} "
            f"({_fmt(r['collisions_lo'])}-{_fmt(r['collisions_hi'])}) |"
        )
    lines += [
        "",
        "What goes furthest at each budget (restricted mean steps to the first collision):",
        "",
    ]
    lines += [winner_text(w) for w in result["winners"]]
    training = result.get("training") or []
    if training:
        lines += ["", "Training, mean over seeds:", ""]
        for label in dict.fromkeys(t["method"] for t in training):
            mine = [t for t in training if t["method"] == label]
            lines.append(
                f"- {label}: {mine[0]['steps']:,} steps per seed, "
                f"{np.mean([t['seconds'] for t in mine]):,.0f} s "
                f"({np.mean([t['steps_per_s'] for t in mine]):,.0f} steps/s), {len(mine)} seeds"
            )
    if result.get("note"):
        lines += ["", f"Note: {result['note']}."]
    return [*lines, ""]


def curves_section(result: dict[str, Any] | None, figs: dict[str, str], fig_dir: Path) -> list[str]:
    """The curves' report section and figure (nothing when they did not run)."""
    if not result or not result.get("rows"):
        return []
    from qlwr.experiments import figures

    figs["learning curves at equal experience"] = figures.fig_curves(
        result, fig_dir / FIGURE_FILE
    ).name
    return ["", *curves_lines(result)]


def _pct(x: float) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.0%}"


__all__ = [
    "CURVES_FILE",
    "CURVE_METHODS",
    "SWEEP_ID",
    "CurveJob",
    "CurveMethod",
    "CurvesPlan",
    "build_curve_conditions",
    "curves_lines",
    "curves_result",
    "curves_section",
    "curves_stage",
    "plan_jobs",
]
