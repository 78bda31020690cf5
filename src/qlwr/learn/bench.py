"""The trainer's entry in ``qlwr bench``: Q-updates per second of the fused kernel."""

from __future__ import annotations

from qlwr._benchmarks import benchmark, cpu_seconds
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.learn.sarsa import SarsaLearner
from qlwr.sim.world import World

_WARMUP_STEPS = 200_000  # compile, then let the policy leave its all-zero start


def updates_per_s(learner: QLearner, scale: float) -> float:
    """Updates per second of the thread's CPU time of ``learner`` over 3 M steps (times
    ``scale``), after a warm-up that compiles the kernel and lets the policy leave its
    all-zero start."""
    learner.run(max(1000, int(_WARMUP_STEPS * scale)))
    n = max(10_000, int(3_000_000 * scale))
    return n / cpu_seconds(lambda: learner.run(n))


@benchmark("train_updates_per_s")
def bench_train(world: World, scale: float = 1.0) -> float:
    """One robot, epsilon-greedy Q-learning with all recording on, one core."""
    return updates_per_s(QLearner(world, Quantizer(), QLearningConfig(), seed=0), scale)


@benchmark("sarsa_updates_per_s")
def bench_sarsa(world: World, scale: float = 1.0) -> float:
    """The same with SARSA(lambda) (lambda 0.9, cutoff 0.01: about 10 live traces)."""
    return updates_per_s(SarsaLearner(world, Quantizer(), QLearningConfig(), seed=0), scale)


@benchmark("iterated_vq_updates_per_s")
def bench_iterated_vq(world: World, scale: float = 1.0) -> float:
    """Q-learning on the Voronoi cells of centroids (the later episodes of iterated VQ:
    a nearest-point search over the 256 states of the bump code every step), one core."""
    grid = QLearner(world, Quantizer(), QLearningConfig(), seed=1)
    grid.run(max(1000, int(_WARMUP_STEPS * scale)))
    voronoi = Quantizer().with_points(grid.centroids())
    return updates_per_s(QLearner(world, voronoi, QLearningConfig(), seed=0), scale)
