"""What ``qlwr bench`` measures: steps per second of the hot paths on this machine.

Each benchmark warms its kernels up first (compilation is not timed) and then times
a fixed amount of work: by the thread's CPU time for the benchmarks on one thread
(:func:`~qlwr._benchmarks.cpu_seconds`), by wall time for those on all cores. The
simulator's, trainer's and LWR controller's benchmarks also run on the reference
simulator without the IR scan's candidate lists, so each rate has its reference from
the same process. Every benchmark runs ``repeats`` times, interleaved (all
benchmarks and references once, then all again), and each key is the best of its
repeats: a burst of load on the machine slows one repeat of every key alike rather
than all repeats of one key. Further benchmarks register themselves in
:data:`BENCHMARKS` from the modules that own the hot path.
"""

from __future__ import annotations

import os

import numpy as np

from qlwr._benchmarks import BENCHMARKS, benchmark, cpu_seconds, wall_seconds
from qlwr.sim.simulator import BatchSimulator, Simulator
from qlwr.sim.world import World


@benchmark("kernel_steps_per_s")
def bench_kernel(world: World, scale: float = 1.0) -> float:
    """One robot, random actions, full IR and collision, inside one kernel call."""
    sim = Simulator(world, seed=0)
    sim.run_random(1000)
    n = max(1000, int(3_000_000 * scale))
    return n / cpu_seconds(lambda: sim.run_random(n))


@benchmark("env_steps_per_s")
def bench_env(world: World, scale: float = 1.0) -> float:
    """One robot through ``gymnasium.make`` (with its default wrappers) and ``step``."""
    import gymnasium as gym

    env = gym.make("qlwr/TJPro-v0", arena=world.arena, robot=world.robot, sensors=world.sensors)
    env.reset(seed=0)
    n = max(1000, int(200_000 * scale))
    actions = np.random.default_rng(0).integers(0, 4, n).tolist()
    for a in actions[:1000]:
        env.step(a)

    def run():
        step = env.step
        for a in actions:
            step(a)

    return n / cpu_seconds(run)


@benchmark("vector_env_steps_per_s")
def bench_vector_env(world: World, scale: float = 1.0) -> float:
    """256 robots through ``gymnasium.make_vec`` (the native vector env), random actions
    drawn beforehand; robot-steps per second, on all cores."""
    import gymnasium as gym

    n_envs = 256
    envs = gym.make_vec(
        "qlwr/TJPro-v0",
        num_envs=n_envs,
        arena=world.arena,
        robot=world.robot,
        sensors=world.sensors,
    )
    envs.reset(seed=0)
    n = max(20, int(2_000 * scale))
    actions = np.random.default_rng(0).integers(0, 4, (n, n_envs))
    for a in actions[:10]:
        envs.step(a)

    def run():
        step = envs.step
        for a in actions:
            step(a)

    rate = n * n_envs / wall_seconds(run)
    envs.close()
    return rate


@benchmark("batched_steps_per_s")
def bench_batched(world: World, scale: float = 1.0) -> float:
    """Many robots stepped in parallel on all cores, random actions inside the kernel."""
    n_robots = 64 * (os.cpu_count() or 1)
    batch = BatchSimulator(world, n_robots=n_robots, seed=0)
    batch.run_random(100)
    n = max(100, int(40_000 * scale))
    return n_robots * n / wall_seconds(lambda: batch.run_random(n))


def run_benchmarks(
    arena: str = "arena1",
    names: list[str] | None = None,
    scale: float = 1.0,
    preset: str | None = None,
    repeats: int = 3,
) -> dict[str, float]:
    """Run the named benchmarks (all by default) on ``arena`` with the robot and sensors
    of ``preset`` (default: the ``default`` preset); return the results, with the
    reference rate of every benchmark in :data:`REFERENCED` beside it.

    Each key is the best of ``repeats`` interleaved runs; with more than one, the
    key ``<name>_spread`` beside it is ``(best - worst) / best`` of its runs.
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats: expected an integer >= 1, got {repeats!r}")
    from qlwr.presets import load_preset

    _load_optional_benchmarks()
    world = load_preset(preset).world(arena)
    results: dict[str, float] = {
        "rays_per_step": float(world.sensors.n_rays),
        "segments": float(world.arena.n_segments),
    }
    wanted = list(names or [*BENCHMARKS, THESIS_CELL])
    known = sorted([*BENCHMARKS, THESIS_CELL])
    for name in wanted:
        if name not in known:
            raise ValueError(f"benchmark: unknown name {name!r}; expected one of {known}")
    cell = THESIS_CELL in wanted
    if cell:  # its rates come from this run
        from qlwr.experiments.cell_estimate import RATE_KEYS

        wanted = [n for n in wanted if n != THESIS_CELL]
        wanted += [k for k in dict.fromkeys(RATE_KEYS.values()) if k not in wanted]
    reference = World(world.arena, world.robot, world.sensors, scan_cache=False)
    runs: dict[str, list[float]] = {}
    for _ in range(repeats):
        for name in wanted:
            runs.setdefault(name, []).append(float(BENCHMARKS[name](world, scale)))
            if name in REFERENCED:
                key = name + REFERENCE_SUFFIX
                runs.setdefault(key, []).append(float(BENCHMARKS[name](reference, scale)))
    for key, rates in runs.items():
        results[key] = max(rates)
        if repeats > 1:
            results[key + SPREAD_SUFFIX] = (max(rates) - min(rates)) / max(rates)
    if cell:
        from qlwr.experiments.cell_estimate import cell_seconds

        results[THESIS_CELL] = cell_seconds(results, cores=2)["total_s"]
    return results


REFERENCED = (
    "kernel_steps_per_s",
    "batched_steps_per_s",
    "train_updates_per_s",
    "lwr_controller_steps_per_s",
)
"""The benchmarks also run, right after, on the reference simulator: the same kernels
on a :class:`~qlwr.sim.world.World` with ``scan_cache=False`` (every segment tested
against every sensor on every step), as ``<name>_reference``."""

REFERENCE_SUFFIX = "_reference"

SPREAD_SUFFIX = "_spread"
"""Suffix of the key that gives the relative spread of a benchmark's repeats."""

THESIS_CELL = "thesis_cell_s"
"""The estimated wall time of one thesis-scale cell on 2 cores, from this run's rates
(:mod:`qlwr.experiments.cell_estimate`); lower is better."""


def _load_optional_benchmarks() -> None:
    """Import the modules that register benchmarks of their own hot paths: the
    controllers' and every learning method's (:attr:`Method.benchmarks
    <qlwr.learn.methods.Method.benchmarks>`)."""
    import importlib

    from qlwr.learn.methods import methods

    found = [m.benchmarks for m in methods() if m.benchmarks]
    # The controllers' entries after the thesis' trainer's, the order `qlwr bench` lists.
    for module in dict.fromkeys((*found[:1], "qlwr.control.bench", *found[1:])):
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name != module:
                raise
