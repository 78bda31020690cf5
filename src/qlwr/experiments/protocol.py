"""The evaluation protocol of the thesis (4.4-4.6, 5.5): what is run, and how.

*Time until task failure*: the robot starts at a uniformly random collision-free pose
and a greedy controller drives it until its first collision; the number of steps is
the run's score. A run that reaches ``max_steps`` is recorded as censored, never as a
failure. Start poses come from one seed per arena shared by every condition, so that
run ``i`` of every condition starts from the same pose and comparisons are paired.

*Recovery and coverage*: the robot keeps running after collisions for a long run; we
count collisions per 10,000 steps, stuck windows (spinning in place, advance-retreat
loops) and the fraction of the reachable area it visits.

A :class:`ProtocolConfig` describes the whole experiment; :func:`build_conditions`
turns it and the trained runs into store conditions with their chunk payloads, and
:func:`work_first_collision` / :func:`work_recovery` are the work functions that the
runner sends to local processes or a Dask cluster.
"""

from __future__ import annotations

import functools
import json
import math
import os
import socket
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from qlwr.sweeps.runner import Chunk, ChunkResult, make_chunks, start_seed
from qlwr.sweeps.store_schema import Condition

ARENAS: tuple[str, ...] = ("arena1", "arena2", "arena3")
THESIS_POWERS: tuple[float, ...] = (
    0.5,
    1.0,
    1.25,
    1.5,
    1.75,
    2.0,
    2.25,
    2.5,
    2.75,
    3.0,
    4.0,
    6.0,
)


@dataclass(frozen=True)
class ProtocolConfig:
    """Every parameter of a reproduction sweep.

    The defaults are the thesis-scale experiment; :meth:`quick` is the same pipeline
    on a budget that finishes in minutes.
    """

    arenas: tuple[str, ...] = ARENAS
    """Arenas to evaluate in; the first is the one the main Q-tables are learned in."""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """Training seeds: the unit of replication (one Q-table each)."""
    train_steps: int = 650_000_000
    """Q-learning updates per training run (thesis 4.2: 650 million)."""
    train_in_each_arena: bool = True
    """Also learn a table in every other arena, as a control for generalisation (4.6)."""
    runs: int = 300
    """Runs per condition (thesis 4.4: at least 300)."""
    max_steps: int = 100_000
    """Cap of a run; a run reaching it is censored."""
    chunk_size: int = 50
    """Runs per work chunk."""
    base_seed: int = 20_240_611
    """Seed of the start poses (shared by all conditions) and of random controllers."""
    powers: tuple[float, ...] = THESIS_POWERS
    """LWR weighting exponents n of w = 1/d^n."""
    degrees: tuple[int, ...] = (0, 1)
    """LWR local model degrees: 0 weighted average, 1 local linear."""
    control_powers: tuple[float, ...] = (2.0,)
    """LWR exponents evaluated with tables learned in the evaluation arena itself."""
    n_neighbors: int = 10
    """Neighbours of the LWR controller (thesis 4.4: 10)."""
    gaussian_bandwidths: tuple[float, ...] = (5.0, 20.0)
    """Gaussian-kernel spot checks (4.5): bandwidths in IR counts, 10 neighbours."""
    knn_k: int = 5
    """k of the plain k-NN baseline (2.11)."""
    kernel_bandwidth: float = 10.0
    """Bandwidth (IR counts) of Nadaraya-Watson kernel regression over all points."""
    nn_sizes: tuple[str, ...] = ("rule_of_thumb", "oversized")
    """Neural-network approximators (4.3, 5.4)."""
    recovery_steps: int = 300_000
    """Length of each recovery/coverage run (Fig. 4-2 uses 300,000 steps)."""
    preset: str = "default"
    """Robot, sensors, learner and quantiser: a shipped preset name or a preset file
    (see :mod:`qlwr.presets`); every table is trained and evaluated with it."""
    approximators: tuple[str, ...] = ("knn", "kernel")
    """Approximators over the main tables besides LWR and the network: ``knn`` (plain
    k-NN, :attr:`knn_k`) and ``kernel`` (Nadaraya-Watson, :attr:`kernel_bandwidth`)."""
    linear_powers: tuple[float, ...] | None = None
    """The powers evaluated with degree 1 when :attr:`degrees` holds 1 (``None``: every
    power of :attr:`powers`)."""
    control_seeds: tuple[int, ...] | None = None
    """Seeds of the tables learned in the other arenas with :attr:`train_in_each_arena`
    (``None``: every seed of :attr:`seeds`)."""
    recovery_arenas: tuple[str, ...] | None = None
    """Arenas of the recovery and coverage runs (``None``: every arena; empty: none)."""
    full_arenas: tuple[str, ...] | None = None
    """Arenas where the main tables are evaluated with every controller above; in the
    others, with the table and :attr:`control_powers` only (``None``: every arena)."""
    recovery_runs: int = 1
    """Recovery runs per table and controller, from start poses 0, 1, ...; the stored
    metrics are their means."""
    agreement_powers: tuple[float, ...] = ()
    """Powers whose action agreement with the table the mechanism stage measures (empty:
    :data:`qlwr.study.agreement.AGREEMENT_POWERS`)."""
    cell: str | None = None
    """The cell of a multi-cell design (:mod:`qlwr.experiments.design`) this protocol
    belongs to: every condition's ``params["cell"]`` (``None``: a single protocol)."""
    input_maps: tuple[str, ...] = ()
    """Input maps besides counts (:data:`qlwr.control.input_maps.INPUT_MAPS`) of extra
    LWR conditions at :attr:`control_powers`, degree 0, in every arena."""
    eval_preset: str | None = None
    """The preset whose robot and sensors the runs are evaluated with, when it is not
    :attr:`preset` (the tables' own); ``None``: :attr:`preset`."""

    @property
    def world_preset(self) -> str:
        """The preset the evaluation runs use: :attr:`eval_preset` or :attr:`preset`."""
        return self.preset if self.eval_preset is None else self.eval_preset

    def __post_init__(self) -> None:
        """Check every field before anything is trained, stored or connected."""

        def fail(name: str, expected: str) -> None:
            raise ValueError(f"protocol.{name}: expected {expected}, got {getattr(self, name)!r}")

        def is_int(v: Any) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        def is_num(v: Any) -> bool:
            return (is_int(v) or isinstance(v, float)) and math.isfinite(v)

        for name, low in (
            ("train_steps", 1),
            ("runs", 1),
            ("max_steps", 1),
            ("chunk_size", 1),
            ("n_neighbors", 1),
            ("knn_k", 1),
            ("recovery_steps", 0),
            ("base_seed", 0),
        ):
            if not is_int(getattr(self, name)) or getattr(self, name) < low:
                fail(name, f"an integer >= {low}")
        for name in (
            "arenas",
            "seeds",
            "powers",
            "degrees",
            "control_powers",
            "gaussian_bandwidths",
            "nn_sizes",
            "approximators",
            "agreement_powers",
            "input_maps",
        ):
            if not isinstance(getattr(self, name), tuple):
                fail(name, "a list")
        for name in ("linear_powers", "control_seeds", "recovery_arenas", "full_arenas"):
            if getattr(self, name) is not None and not isinstance(getattr(self, name), tuple):
                fail(name, "a list, or none")
        if not self.arenas or not all(isinstance(a, str) and a for a in self.arenas):
            fail("arenas", "a non-empty list of arena names or paths")
        if not self.seeds or not all(is_int(v) and v >= 0 for v in self.seeds):
            fail("seeds", "a non-empty list of integers >= 0")
        if len(set(self.seeds)) != len(self.seeds):
            fail("seeds", "distinct seeds")
        if not all(v < 2**63 for v in (*self.seeds, self.base_seed)):
            fail("seeds" if any(v >= 2**63 for v in self.seeds) else "base_seed", "seeds < 2**63")
        for name in (
            "arenas",
            "powers",
            "degrees",
            "control_powers",
            "gaussian_bandwidths",
            "nn_sizes",
            "agreement_powers",
        ):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                fail(name, "distinct values (each condition once)")
        if not self.powers or not all(is_num(v) and v > 0 for v in self.powers):
            fail("powers", "a non-empty list of numbers > 0")
        if not all(is_num(v) and v > 0 for v in self.control_powers):
            fail("control_powers", "numbers > 0")
        if not all(is_num(v) and v > 0 for v in self.gaussian_bandwidths):
            fail("gaussian_bandwidths", "numbers > 0 (IR counts)")
        if not self.degrees or not all(is_int(v) and v in (0, 1) for v in self.degrees):
            fail("degrees", "a non-empty list of 0 and/or 1")
        if not all(v in ("rule_of_thumb", "oversized") for v in self.nn_sizes):
            fail("nn_sizes", "'rule_of_thumb' and/or 'oversized'")
        if not (is_num(self.kernel_bandwidth) and self.kernel_bandwidth > 0):
            fail("kernel_bandwidth", "a number > 0")
        if not isinstance(self.train_in_each_arena, bool):
            fail("train_in_each_arena", "true or false")
        if not (isinstance(self.preset, str) and self.preset):
            fail("preset", "a preset name or path")
        if not all(v in ("knn", "kernel") for v in self.approximators):
            fail("approximators", "'knn' and/or 'kernel'")
        if not all(is_num(v) and v > 0 for v in self.agreement_powers):
            fail("agreement_powers", "numbers > 0")
        if self.linear_powers is not None and not all(
            is_num(v) and v > 0 for v in self.linear_powers
        ):
            fail("linear_powers", "numbers > 0, or none for every power")
        if self.control_seeds is not None and not (
            self.control_seeds and set(self.control_seeds) <= set(self.seeds)
        ):
            fail("control_seeds", "a non-empty list of seeds among seeds, or none for all")
        if self.recovery_arenas is not None and not set(self.recovery_arenas) <= set(self.arenas):
            fail("recovery_arenas", "arenas among arenas, or none for all")
        if self.full_arenas is not None and not set(self.full_arenas) <= set(self.arenas):
            fail("full_arenas", "arenas among arenas, or none for all")
        if not is_int(self.recovery_runs) or self.recovery_runs < 1:
            fail("recovery_runs", "an integer >= 1")
        if self.cell is not None and not (isinstance(self.cell, str) and self.cell):
            fail("cell", "a cell name, or none")
        from qlwr.control.input_maps import INPUT_MAPS

        maps = self.input_maps
        if not all(m in INPUT_MAPS[1:] for m in maps) or len(set(maps)) != len(maps):
            fail("input_maps", f"distinct maps among {', '.join(INPUT_MAPS[1:])}")
        if self.eval_preset is not None and not (
            isinstance(self.eval_preset, str) and self.eval_preset
        ):
            fail("eval_preset", "a preset name or path, or none")

    def check_inputs(self) -> None:
        """Load every arena and the preset: what the work will read, read first."""
        from qlwr.presets import load_preset
        from qlwr.sim.arena import load_arena

        preset = load_preset(self.preset)
        if self.eval_preset is not None:
            evaluated = load_preset(self.eval_preset)
            if evaluated.quantizer != preset.quantizer or evaluated.sensors.n_ir != (
                preset.sensors.n_ir
            ):
                raise ValueError(
                    f"protocol.eval_preset: {self.eval_preset!r} reads the sensors or quantises "
                    f"them otherwise than {self.preset!r}; expected the same sensors and states "
                    "(only the robot's motion and the readings' noise may differ)"
                )
        names: dict[str, str] = {}
        for arena in self.arenas:
            name = load_arena(arena).name
            if name in names:
                raise ValueError(
                    f"protocol.arenas: {names[name]!r} and {arena!r} are both named {name!r}; "
                    "expected arenas of distinct names (their runs share folders by name)"
                )
            names[name] = arena
        states = preset.quantizer.n_states
        for field_name in ("n_neighbors", "knn_k"):
            if getattr(self, field_name) > states:
                raise ValueError(
                    f"protocol.{field_name}: expected at most the {states:,} states of preset "
                    f"{preset.name!r} (the most sample points a table has), got "
                    f"{getattr(self, field_name):,}"
                )

    @classmethod
    def quick(cls) -> ProtocolConfig:
        """The same pipeline on a budget that runs in a few minutes on two cores."""
        # 40 M updates: the default preset's tables stall in a quarter of their runs
        # after 20 M and pass the acceptance bar after 40 M (docs/configuration.md); the
        # control tables learned in arena2 and arena3 are left to the full protocol.
        return cls(
            seeds=(0, 1),
            train_steps=40_000_000,
            train_in_each_arena=False,
            runs=60,
            max_steps=20_000,
            chunk_size=30,
            powers=(0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 6.0),
            degrees=(0, 1),
            gaussian_bandwidths=(10.0,),
            nn_sizes=("rule_of_thumb",),
            # the acceptance bar is defined on 300,000-step runs (Fig. 4-2); four per
            # table give each table its own long-run measures
            recovery_steps=300_000,
            recovery_runs=4,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (stored with the sweep).

        The fields added for multi-cell designs (:data:`OPTIONAL_FIELDS`) are left out
        at their defaults, so a single protocol's record is what it always was.
        """
        data = asdict(self)
        for name in OPTIONAL_FIELDS:
            if data[name] == self.__dataclass_fields__[name].default:
                del data[name]
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ProtocolConfig:
        """Rebuild from :meth:`to_dict` output (lists become tuples)."""
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"protocol: unknown keys {unknown}; expected some of {sorted(known)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


OPTIONAL_FIELDS: tuple[str, ...] = (
    "approximators",
    "linear_powers",
    "control_seeds",
    "recovery_arenas",
    "full_arenas",
    "recovery_runs",
    "agreement_powers",
    "cell",
    "input_maps",
    "eval_preset",
)
"""Fields of :class:`ProtocolConfig` that :meth:`~ProtocolConfig.to_dict` writes only
when they differ from their defaults."""


@dataclass(frozen=True)
class PlannedCondition:
    """A condition with the payload its chunks carry to the workers."""

    condition: Condition
    payload: dict[str, Any] = field(default_factory=dict)
    kind: str = "first_collision"


def _controller_conditions(cfg: ProtocolConfig, main: bool) -> list[tuple[str, dict]]:
    """(controller name, parameters) evaluated with one Q-table."""
    mapped = [
        ("lwr", {"power": p, "degree": 0, "input_map": m})
        for m in cfg.input_maps
        for p in cfg.control_powers
    ]
    if not main:
        out: list[tuple[str, dict]] = [("table", {})]
        out += [("lwr", {"power": p, "degree": 0}) for p in cfg.control_powers]
        return out + mapped
    out = [("table", {})]
    for d in cfg.degrees:
        powers = cfg.powers if d == 0 or cfg.linear_powers is None else cfg.linear_powers
        out += [("lwr", {"power": p, "degree": d}) for p in powers]
    out += [
        ("lwr", {"power": 0.0, "degree": 0, "kernel": "gaussian", "bandwidth": b})
        for b in cfg.gaussian_bandwidths
    ]
    if "knn" in cfg.approximators:
        out.append(("knn", {"k": cfg.knn_k}))
    if "kernel" in cfg.approximators:
        out.append(("kernel", {"bandwidth": cfg.kernel_bandwidth}))
    out += [("nn", {"size": s}) for s in cfg.nn_sizes]
    return out + mapped


def _condition(controller: str, arena: str, train_arena, seed, params: dict) -> Condition:
    return Condition(
        controller=controller,
        arena=arena,
        train_arena=train_arena,
        train_seed=seed,
        power=params.get("power"),
        degree=params.get("degree"),
        kernel=params.get("kernel", "inverse_distance" if controller == "lwr" else None),
        params={k: v for k, v in params.items() if k not in ("power", "degree", "kernel")},
    )


def table_payload(
    cfg: ProtocolConfig, arena: str, name: str, run_dir: str, params: dict
) -> dict[str, Any]:
    """The chunk payload of first-collision runs of controller ``name`` over a table."""
    return {
        "max_steps": cfg.max_steps,
        "base_seed": cfg.base_seed,
        "preset": cfg.world_preset,
        "arena": arena,
        "controller": name,
        "run_dir": run_dir,
        "n_neighbors": cfg.n_neighbors,
        **params,
    }


def recovery_payload(
    cfg: ProtocolConfig, arena: str, name: str, run_dir: str, seed: int, params: dict
) -> dict[str, Any]:
    """The payload of the recovery run of controller ``name`` over seed ``seed``'s table."""
    return {
        "arena": arena,
        "controller": name,
        "run_dir": run_dir,
        "n_neighbors": cfg.n_neighbors,
        "recovery_steps": cfg.recovery_steps,
        "base_seed": cfg.base_seed,
        "preset": cfg.world_preset,
        "seed": seed,
        **({} if cfg.recovery_runs == 1 else {"recovery_runs": cfg.recovery_runs}),
        **params,
    }


def main_arena_pair(
    cfg: ProtocolConfig,
    name: str,
    run_dir: str,
    seed: int,
    params: dict[str, Any],
    tags: dict[str, Any],
) -> list[PlannedCondition]:
    """Controller ``name`` over the run in ``run_dir``, in the main arena: its
    first-collision condition and its recovery condition.

    Both conditions carry ``params`` (the controller's) and ``tags`` (what tells the
    run apart: its method, budget...); the recovery one also ``experiment =
    "recovery"``.
    """
    main = cfg.arenas[0]
    tagged = {**params, **tags}
    return [
        PlannedCondition(
            _condition(name, main, main, seed, tagged),
            table_payload(cfg, main, name, run_dir, params),
        ),
        PlannedCondition(
            _condition(name, main, main, seed, {**tagged, "experiment": "recovery"}),
            recovery_payload(cfg, main, name, run_dir, seed, params),
            kind="recovery",
        ),
    ]


def build_conditions(
    cfg: ProtocolConfig, run_dirs: dict[tuple[str, int], str]
) -> list[PlannedCondition]:
    """Every condition of the sweep, with the payload of its chunks.

    Parameters
    ----------
    cfg
        The protocol.
    run_dirs
        ``(train_arena, seed) -> run folder`` of the trained Q-tables.
    """
    main = cfg.arenas[0]
    # A cell's conditions carry its name, so that groups of two cells never mix.
    tag = {} if cfg.cell is None else {"cell": cfg.cell}
    planned: list[PlannedCondition] = []
    for arena in cfg.arenas:
        planned += baseline_conditions(cfg, arena)
        sources = [main] + ([arena] if cfg.train_in_each_arena and arena != main else [])
        for train_arena in sources:
            for seed in cfg.seeds if train_arena == main else control_seeds(cfg):
                run_dir = run_dirs[(train_arena, seed)]
                full = cfg.full_arenas is None or arena in cfg.full_arenas
                for name, params in _controller_conditions(cfg, train_arena == main and full):
                    cond = _condition(name, arena, train_arena, seed, {**params, **tag})
                    payload = table_payload(cfg, arena, name, run_dir, params)
                    planned.append(PlannedCondition(cond, payload))
    # Recovery and coverage (5.5, 4.1): long runs that continue after collisions.
    recovery_arenas = cfg.arenas if cfg.recovery_arenas is None else cfg.recovery_arenas
    for arena in recovery_arenas:
        for seed in cfg.seeds:
            run_dir = run_dirs[(main, seed)]
            for name, params in (
                ("random", {}),
                ("forward", {}),
                ("table", {}),
                ("lwr", {"power": 2.0, "degree": 0}),
            ):
                tagged = {**params, "experiment": "recovery", **tag}
                cond = _condition(name, arena, main, seed, tagged)
                payload = recovery_payload(cfg, arena, name, run_dir, seed, params)
                planned.append(PlannedCondition(cond, payload, kind="recovery"))
    return planned


def baseline_conditions(cfg: ProtocolConfig, arena: str) -> list[PlannedCondition]:
    """The first-collision conditions of the random and always-forward controllers in
    ``arena``, which use no table (tagged with ``cfg.cell`` when it is set)."""
    common = {"max_steps": cfg.max_steps, "base_seed": cfg.base_seed, "preset": cfg.world_preset}
    tag = {} if cfg.cell is None else {"cell": cfg.cell}
    return [
        PlannedCondition(
            _condition(name, arena, None, None, tag),
            {**common, "arena": arena, "controller": name},
        )
        for name in ("random", "forward")
    ]


def control_seeds(cfg: ProtocolConfig) -> tuple[int, ...]:
    """The seeds of the tables learned in each arena other than the first."""
    return cfg.seeds if cfg.control_seeds is None else cfg.control_seeds


def plan_chunks(planned: list[tuple[str, PlannedCondition]], cfg: ProtocolConfig) -> dict:
    """Chunks per kind: ``{"first_collision": [...], "recovery": [...]}``."""
    out: dict[str, list[Chunk]] = {"first_collision": [], "recovery": []}
    for condition_id, pc in planned:
        if pc.kind == "recovery":
            out["recovery"].append(
                Chunk(f"{condition_id}/recovery", condition_id, 0, 0, pc.payload)
            )
        else:
            out["first_collision"].extend(
                make_chunks(condition_id, cfg.runs, cfg.chunk_size, pc.payload)
            )
    return out


# --------------------------------------------------------------------------- workers
def _payload_key(payload: dict[str, Any]) -> str:
    keep = {k: v for k, v in payload.items() if k not in ("max_steps", "recovery_steps")}
    return json.dumps(keep, sort_keys=True)


@functools.lru_cache(maxsize=16)
def _world(arena: str, preset: str | None = None):
    """The preset's robot and sensors in ``arena`` (``None``: the default preset)."""
    from qlwr.presets import load_preset

    return load_preset(preset).world(arena)


@functools.lru_cache(maxsize=64)
def _controller(key: str):
    """Build (once per worker process) the controller a payload describes."""
    from qlwr.experiments.factory import controller_from_payload

    return controller_from_payload(json.loads(key))


def start_poses(
    arena: str, base_seed: int, run_indices: range, radius_m: float, preset: str | None = None
) -> np.ndarray:
    """Start pose of each run: drawn from ``start_seed(base_seed, i)`` for run ``i``.

    The pose of run ``i`` depends only on the arena, the base seed and ``i``, so every
    condition (and every chunking of the runs) starts run ``i`` from the same pose.
    """
    world = _world(arena, preset)
    poses = np.empty((len(run_indices), 3))
    for j, i in enumerate(run_indices):
        rng = np.random.default_rng(start_seed(base_seed, i))
        poses[j] = world.arena.sample_free_poses(rng, 1, radius_m)[0]
    return poses


def work_first_collision(chunk: Chunk) -> list[dict[str, Any]] | ChunkResult:
    """Run a chunk of time-until-failure runs (a runner work function); the chunk of a
    network's first runs also returns the fit's :func:`fit_metrics`."""
    from qlwr.control.evaluate import first_collision_runs

    p = chunk.payload
    world = _world(p["arena"], p.get("preset"))
    controller = _controller(_payload_key(p))
    runs = chunk.run_indices
    radius = world.robot.radius_m
    poses = start_poses(p["arena"], int(p["base_seed"]), runs, radius, p.get("preset"))
    seed = start_seed(int(p["base_seed"]) + 1, chunk.first_run)
    start = time.perf_counter()
    res = first_collision_runs(world, controller, poses, max_steps=int(p["max_steps"]), seed=seed)
    steps, censored, xy = res.steps, res.censored, res.collision_xy
    elapsed = (time.perf_counter() - start) / max(1, len(runs))
    host = f"{socket.gethostname()}:{os.getpid()}"
    rows = []
    for j, i in enumerate(runs):
        cens = bool(censored[j])
        rows.append(
            {
                "run_index": i,
                "start_seed": start_seed(int(p["base_seed"]), i),
                "x0": float(poses[j, 0]),
                "y0": float(poses[j, 1]),
                "theta0": float(poses[j, 2]),
                "steps": int(steps[j]),
                "censored": int(cens),
                "collision_x": None if cens else float(xy[j, 0]),
                "collision_y": None if cens else float(xy[j, 1]),
                "elapsed_s": elapsed,
                "worker": host,
                "metres": float(res.metres[j]),
                "tail_extent_m": None if not cens else float(res.tail_extent_m[j]),
                "stall_onset": int(res.stall_onset[j]),
            }
        )
    # The network is fitted the same way in every chunk: the first one records the fit.
    fit = fit_metrics(controller) if chunk.first_run == 0 else {}
    return ChunkResult(runs=rows, metrics=fit) if fit else rows


def fit_metrics(controller: Any) -> dict[str, float]:
    """What the fit of a controller's approximator leaves to report.

    Parameters
    ----------
    controller
        A built controller.

    Returns
    -------
    dict
        For a network fitted here (:class:`~qlwr.approx.MLPApproximator` with
        ``converged_``): :data:`~qlwr.experiments.results.FIT_CONVERGED` (1 or 0) and
        :data:`~qlwr.experiments.results.FIT_ITERATIONS`; empty otherwise.
    """
    from qlwr.experiments.results import FIT_CONVERGED, FIT_ITERATIONS

    est = getattr(controller, "estimator", None)
    if getattr(est, "converged_", None) is None:
        return {}
    return {FIT_CONVERGED: float(bool(est.converged_)), FIT_ITERATIONS: float(est.n_iter_)}


def work_recovery(chunk: Chunk) -> ChunkResult:
    """A long run that continues after collisions: recovery and coverage metrics."""
    from qlwr.control.evaluate import recovery_run

    p = chunk.payload
    world = _world(p["arena"], p.get("preset"))
    controller = _controller(_payload_key(p))
    radius = world.robot.radius_m
    n_runs = int(p.get("recovery_runs", 1))
    poses = start_poses(p["arena"], int(p["base_seed"]), range(n_runs), radius, p.get("preset"))
    per_run: list[dict[str, float]] = []
    for r, pose in enumerate(poses):
        # Run 0 is the single run of a protocol with one recovery run per table.
        seed = int(p["seed"]) if r == 0 else start_seed(int(p["seed"]), r)
        res = recovery_run(world, controller, tuple(pose), int(p["recovery_steps"]), seed=seed)
        per_run.append(
            {
                "steps": float(res.steps),
                "collisions": float(res.collisions),
                "collisions_per_10k": float(res.collisions_per_10k),
                "coverage_fraction": float(res.coverage_fraction),
                "stuck_windows": float(res.stuck_windows),
                "stuck_fraction": float(res.stuck_fraction),
            }
        )
    metrics = {}
    for name in per_run[0]:
        values = [m[name] for m in per_run if math.isfinite(m[name])]
        if values:
            metrics[name] = float(np.mean(values)) if len(values) > 1 else values[0]
    return ChunkResult(runs=[], metrics=metrics)
