"""NumPy/Python twins of the numba kernels in ``qlwr.learn``.

Slow and obvious on purpose: the quantiser with NumPy comparisons, and the training
loop as a plain Python loop over :class:`qlwr.sim.simulator.Simulator`, one step at a
time, drawing from the same xoshiro streams as the fused kernel (through the
numba-callable ``_uniform``/``_randint``, which are tested in the simulator's tests).
"""

from __future__ import annotations

import math

import numpy as np

from qlwr.learn.qlearning import N_STREAMS, RNG_AGENT, RNG_PLACE, RNG_SAMPLE, RNG_SIM
from qlwr.learn.quantize import Quantizer
from qlwr.sim import kernels as K
from qlwr.sim.rng import _randint, _uniform, make_states
from qlwr.sim.simulator import Simulator


def state_of(obs: np.ndarray, quantizer: Quantizer) -> int:
    """State of one observation: level digits in base L, then the bump code."""
    obs = np.asarray(obs, dtype=np.float64)
    n_ir = quantizer.n_ir
    levels = (obs[:n_ir, None] > quantizer.table).sum(axis=1)
    weights = quantizer.n_levels ** np.arange(n_ir)
    pressed = obs[n_ir:] > 0.5
    if quantizer.bump == "each":
        code = int((pressed * 2 ** np.arange(pressed.size)).sum())
    else:
        code = int(pressed.any())
    return int((levels * weights).sum()) + quantizer.n_ir_states * code


def greedy(row: np.ndarray) -> int:
    """Lowest index of the largest value."""
    return int(np.flatnonzero(row == row.max())[0])


class Reservoir:
    """Li's Algorithm L, written out plainly."""

    def __init__(self, k: int, n_ir: int) -> None:
        self.k = k
        self.obs = np.zeros((k, n_ir))
        self.state = np.zeros(k, dtype=np.int64)
        self.seen = 0
        self.next = 0
        self.w = 0.0

    def _skip(self, rng) -> int:
        u = 1.0 - _uniform(rng)
        return int(min(math.floor(math.log(u) / math.log(1.0 - self.w)), float(2**62)))

    def offer(self, obs, s, rng) -> None:
        k = self.k
        i = self.seen
        slot = None
        if i < k:
            slot = i
        elif i == self.next:
            slot = _randint(rng, k)
        if slot is not None:
            self.obs[slot] = obs
            self.state[slot] = s
            if i + 1 == k:
                self.w = math.exp(math.log(1.0 - _uniform(rng)) / k)
                self.next = i + 1 + self._skip(rng)
            elif i >= k:
                self.w *= math.exp(math.log(1.0 - _uniform(rng)) / k)
                self.next = i + 1 + self._skip(rng)
        self.seen = i + 1


def train(
    world,
    quantizer: Quantizer,
    config,
    seed: int,
    n_steps: int,
    start_pose=None,
    coverage_cell_m: float = 0.05,
    collision_cap: int = 100_000,
    sample_cap: int = 0,
) -> dict[str, np.ndarray]:
    """Epsilon-greedy Q-learning (Eq. 2-22) as a Python loop over the simulator.

    Returns the same quantities as :class:`qlwr.learn.qlearning.QLearner` holds, as a
    dict: ``q, ir_sum, visits, coverage, collisions (n, 3, oldest first), pose, rng,
    state, step, n_collisions, samples_obs, samples_state``.
    """
    rng = make_states(seed, N_STREAMS)
    r = world.robot.radius_m
    seg = world.arena.segments
    pose = np.zeros(3)
    if start_pose is None:
        assert K._sample_free_pose(rng[RNG_PLACE], world.bounds_array, r, seg, pose)
    else:
        pose[:] = start_pose
    sim = Simulator(world, seed=0)
    sim.rng_state[:] = rng[RNG_SIM]
    sim.place(*pose)
    obs = sim.obs_array.copy()
    s = state_of(obs, quantizer)

    rewards = config.reward_vector()
    n_states = quantizer.n_states
    q = np.full((n_states, 4), float(config.q_init))
    ir_sum = np.zeros((n_states, quantizer.n_ir))
    visits = np.zeros(n_states, dtype=np.int64)
    xmin, ymin, xmax, ymax = world.bounds_array
    if coverage_cell_m > 0:
        nx = math.ceil((xmax - xmin) / coverage_cell_m)
        ny = math.ceil((ymax - ymin) / coverage_cell_m)
    else:
        nx = ny = 0
    coverage = np.zeros((ny, nx), dtype=np.int64)
    collisions: list[tuple[float, float, float]] = []
    reservoir = Reservoir(sample_cap, quantizer.n_ir)
    agent = rng[RNG_AGENT]
    for t in range(1, n_steps + 1):
        if _uniform(agent) < config.epsilon:
            a = _randint(agent, 4)
        else:
            a = greedy(q[s])
        obs, collided = sim.step(a)
        reward = rewards[4] if collided else rewards[a]
        s2 = state_of(obs, quantizer)
        q[s, a] = q[s, a] + config.alpha * (reward + config.gamma * q[s2].max() - q[s, a])
        ir_sum[s2] += obs[: quantizer.n_ir]
        visits[s2] += 1
        x, y, _ = sim.pose
        if nx:
            ix = min(max(int((x - xmin) / coverage_cell_m), 0), nx - 1)
            iy = min(max(int((y - ymin) / coverage_cell_m), 0), ny - 1)
            coverage[iy, ix] += 1
        if collided:
            collisions.append((x, y, float(t)))
        if sample_cap:
            reservoir.offer(obs[: quantizer.n_ir], s2, rng[RNG_SAMPLE])
        s = s2
    rng[RNG_SIM] = sim.rng_state
    kept = np.array(collisions[-collision_cap:] if collision_cap else [], dtype=np.float64)
    n_kept = min(reservoir.seen, sample_cap)
    return {
        "q": q,
        "ir_sum": ir_sum,
        "visits": visits,
        "coverage": coverage,
        "collisions": kept.reshape(-1, 3),
        "pose": sim.pose_array.copy(),
        "rng": rng,
        "state": s,
        "step": n_steps,
        "n_collisions": len(collisions),
        "samples_obs": reservoir.obs[:n_kept],
        "samples_state": reservoir.state[:n_kept],
    }
