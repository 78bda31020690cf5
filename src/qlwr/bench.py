"""What ``qlwr bench`` measures: steps per second of the hot paths on this machine.

Each benchmark warms its kernels up first (compilation is not timed) and then times
a fixed amount of work with ``time.perf_counter``. The simulator's, trainer's and LWR
controller's benchmarks run twice in a row, the second time on the reference
simulator without the IR scan's candidate lists, so each rate has its reference from
the same run. Further benchmarks register
themselves in :data:`BENCHMARKS` from the modules that own the hot path.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np

from qlwr._benchmarks import BENCHMARKS, benchmark
from qlwr.sim.simulator import BatchSimulator, Simulator
from qlwr.sim.world import World


def _timed(func: Callable[[], object]) -> float:
    start = time.perf_counter()
    func()
    return time.perf_counter() - start


@benchmark("kernel_steps_per_s")
def bench_kernel(world: World, scale: float = 1.0) -> float:
    """One robot, random actions, full IR and collision, inside one kernel call."""
    sim = Simulator(world, seed=0)
    sim.run_random(1000)
    n = max(1000, int(3_000_000 * scale))
    return n / _timed(lambda: sim.run_random(n))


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

    return n / _timed(run)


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

    rate = n * n_envs / _timed(run)
    envs.close()
    return rate


@benchmark("batched_steps_per_s")
def bench_batched(world: World, scale: float = 1.0) -> float:
    """Many robots stepped in parallel on all cores, random actions inside the kernel."""
    n_robots = 64 * (os.cpu_count() or 1)
    batch = BatchSimulator(world, n_robots=n_robots, seed=0)
    batch.run_random(100)
    n = max(100, int(40_000 * scale))
    return n_robots * n / _timed(lambda: batch.run_random(n))


def run_benchmarks(
    arena: str = "arena1",
    names: list[str] | None = None,
    scale: float = 1.0,
    preset: str | None = None,
) -> dict[str, float]:
    """Run the named benchmarks (all by default) on ``arena`` with the robot and sensors
    of ``preset`` (default: the ``default`` preset); return the results, with the
    reference rate of every benchmark in :data:`REFERENCED` beside it."""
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
    for name in wanted:
        results[name] = float(BENCHMARKS[name](world, scale))
        if name in REFERENCED:
            results[name + REFERENCE_SUFFIX] = float(BENCHMARKS[name](reference, scale))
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
