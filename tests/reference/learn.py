"""NumPy/Python twins of the numba kernels in ``qlwr.learn``.

Slow and obvious on purpose: the quantiser with NumPy comparisons, and the training
loop as a plain Python loop over :class:`qlwr.sim.simulator.Simulator`, one step at a
time, drawing from the same xoshiro streams as the fused kernel (through the
numba-callable ``rand_uniform``/``rand_int``, which are tested in the simulator's tests).
"""

from __future__ import annotations

import math

import numpy as np

from qlwr.learn.qlearning import N_STREAMS, RNG_AGENT, RNG_PLACE, RNG_SAMPLE, RNG_SIM
from qlwr.learn.quantize import Quantizer
from qlwr.sim import kernels as K
from qlwr.sim.rng import make_states, rand_int, rand_uniform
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
    grid = int((levels * weights).sum()) + quantizer.n_ir_states * code
    if not quantizer.nearest:
        return grid
    # Voronoi cell among the states of the same bump code that have a point.
    lo = quantizer.n_ir_states * code
    cand = lo + np.flatnonzero(~np.isnan(quantizer.points[lo : lo + quantizer.n_ir_states, 0]))
    if cand.size == 0:
        return grid
    d2 = ((quantizer.points[cand] - obs[:n_ir]) ** 2).sum(axis=1)
    return int(cand[np.argmin(d2)])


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
        u = 1.0 - rand_uniform(rng)
        return int(min(math.floor(math.log(u) / math.log(1.0 - self.w)), float(2**62)))

    def offer(self, obs, s, rng) -> None:
        k = self.k
        i = self.seen
        slot = None
        if i < k:
            slot = i
        elif i == self.next:
            slot = rand_int(rng, k)
        if slot is not None:
            self.obs[slot] = obs
            self.state[slot] = s
            if i + 1 == k:
                self.w = math.exp(math.log(1.0 - rand_uniform(rng)) / k)
                self.next = i + 1 + self._skip(rng)
            elif i >= k:
                self.w *= math.exp(math.log(1.0 - rand_uniform(rng)) / k)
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
    obs = sim.robot.obs.copy()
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
        if rand_uniform(agent) < config.epsilon:
            a = rand_int(agent, 4)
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
        "pose": sim.robot.pose.copy(),
        "rng": rng,
        "state": s,
        "step": n_steps,
        "n_collisions": len(collisions),
        "samples_obs": reservoir.obs[:n_kept],
        "samples_state": reservoir.state[:n_kept],
    }


def train_sarsa(
    world, quantizer: Quantizer, config, lam: float, cutoff: float, seed: int, n_steps: int
) -> dict:
    """SARSA(lambda) with replacing traces as a Python loop over the simulator.

    The live traces are a dict in first-mark order (a pair that drops out and is marked
    again goes to the end), the order the kernel keeps its list in. Returns ``q``,
    ``trace`` (``(S, A)``), ``live`` (flat indices in order), ``action``, ``pose``,
    ``rng``, ``visits``, ``n_collisions``.
    """
    rng = make_states(seed, N_STREAMS)
    pose = np.zeros(3)
    seg = world.arena.segments
    assert K._sample_free_pose(rng[RNG_PLACE], world.bounds_array, world.robot.radius_m, seg, pose)
    sim = Simulator(world, seed=0)
    sim.rng_state[:] = rng[RNG_SIM]
    sim.place(*pose)
    rewards = config.reward_vector()
    n_actions = 4
    q = np.full((quantizer.n_states, n_actions), float(config.q_init))
    visits = np.zeros(quantizer.n_states, dtype=np.int64)
    traces: dict[tuple[int, int], float] = {}
    agent = rng[RNG_AGENT]
    decay = config.gamma * lam

    def choose(state: int) -> int:
        if rand_uniform(agent) < config.epsilon:
            return rand_int(agent, n_actions)
        return greedy(q[state])

    s = state_of(sim.observation, quantizer)
    a = choose(s)
    n_collisions = 0
    for _ in range(n_steps):
        obs, collided = sim.step(a)
        reward = rewards[4] if collided else rewards[a]
        s2 = state_of(obs, quantizer)
        a2 = choose(s2)
        delta = reward + config.gamma * q[s2, a2] - q[s, a]
        for b in range(n_actions):
            if b != a:
                traces.pop((s, b), None)
        traces.setdefault((s, a), 0.0)
        traces[(s, a)] = 1.0
        for pair in list(traces):
            q[pair] += config.alpha * delta * traces[pair]
            e = traces[pair] * decay
            if e >= cutoff:
                traces[pair] = e
            else:
                del traces[pair]
        visits[s2] += 1
        n_collisions += int(collided)
        s, a = s2, a2
    trace = np.zeros_like(q)
    for pair, e in traces.items():
        trace[pair] = e
    rng[RNG_SIM] = sim.rng_state
    return {
        "q": q,
        "trace": trace,
        "live": [st * n_actions + ac for st, ac in traces],
        "action": a,
        "pose": sim.robot.pose.copy(),
        "rng": rng,
        "visits": visits,
        "n_collisions": n_collisions,
    }


def train_online_lwr(
    world, quantizer: Quantizer, config, seed: int, n_steps: int, refit_every: int, mode: str
) -> dict:
    """Online LWR as a Python loop: Q-learning whose greedy action (and in ``"target"``
    mode whose bootstrap target) comes from ``LWRRegressor.predict`` over the table,
    refitted every ``refit_every`` steps. Returns ``q``, ``pose``, ``rng``, ``visits``."""
    from qlwr.approx import LWRRegressor

    rng = make_states(seed, N_STREAMS)
    pose = np.zeros(3)
    seg = world.arena.segments
    assert K._sample_free_pose(rng[RNG_PLACE], world.bounds_array, world.robot.radius_m, seg, pose)
    sim = Simulator(world, seed=0)
    sim.rng_state[:] = rng[RNG_SIM]
    sim.place(*pose)
    rewards = config.reward_vector()
    n_ir = quantizer.n_ir
    q = np.zeros((quantizer.n_states, 4))
    ir_sum = np.zeros((quantizer.n_states, n_ir))
    visits = np.zeros(quantizer.n_states, dtype=np.int64)
    agent = rng[RNG_AGENT]
    est = None

    def lwr_q(obs: np.ndarray) -> np.ndarray:
        code = state_of(obs, quantizer) // quantizer.n_ir_states
        return est.predict(np.append(obs[:n_ir], code)[None, :])[0]

    obs = sim.observation
    s = state_of(obs, quantizer)
    for t in range(n_steps):
        if t and t % refit_every == 0:
            seen = np.flatnonzero(visits > 0)
            x = np.column_stack([ir_sum[seen] / visits[seen, None], seen // quantizer.n_ir_states])
            k = min(10, len(seen))
            est = LWRRegressor(n_neighbors=k, power=2.0, group_column=n_ir, group_scale=np.inf)
            est.fit(x, q[seen])
        if rand_uniform(agent) < config.epsilon:
            a = rand_int(agent, 4)
        elif est is None:
            a = greedy(q[s])
        else:
            a = greedy(lwr_q(obs))
        obs, collided = sim.step(a)
        reward = rewards[4] if collided else rewards[a]
        s2 = state_of(obs, quantizer)
        target = lwr_q(obs).max() if (est is not None and mode == "target") else q[s2].max()
        q[s, a] = q[s, a] + config.alpha * (reward + config.gamma * target - q[s, a])
        ir_sum[s2] += obs[:n_ir]
        visits[s2] += 1
        s = s2
    rng[RNG_SIM] = sim.rng_state
    return {"q": q, "pose": sim.robot.pose.copy(), "rng": rng, "visits": visits}


def train_iterated_vq(
    world, quantizer: Quantizer, config, seed: int, n_steps: int, episodes: int
) -> dict:
    """Q-learning in ``episodes`` episodes; between them every state observed in the
    episode moves its point to the mean of its observations there, the states become
    the Voronoi cells of the points, and the sums restart. A plain Python loop.

    Returns ``q, ir_sum, visits`` (of the last episode), ``points`` (the last
    episode's partition), ``episode_q`` (the table at each episode's end), ``pose``
    and ``rng``.
    """
    rng = make_states(seed, N_STREAMS)
    pose = np.zeros(3)
    r = world.robot.radius_m
    assert K._sample_free_pose(rng[RNG_PLACE], world.bounds_array, r, world.arena.segments, pose)
    sim = Simulator(world, seed=0)
    sim.rng_state[:] = rng[RNG_SIM]
    sim.place(*pose)
    obs = sim.robot.obs.copy()
    qz = quantizer
    s = state_of(obs, qz)
    rewards = config.reward_vector()
    q = np.full((qz.n_states, 4), float(config.q_init))
    points = np.full((qz.n_states, qz.n_ir), np.nan)
    episode_q = []
    agent = rng[RNG_AGENT]
    length = n_steps // episodes
    for e in range(episodes):
        ir_sum = np.zeros((qz.n_states, qz.n_ir))
        visits = np.zeros(qz.n_states, dtype=np.int64)
        for _ in range(length if e < episodes - 1 else n_steps - length * e):
            a = rand_int(agent, 4) if rand_uniform(agent) < config.epsilon else greedy(q[s])
            obs, collided = sim.step(a)
            reward = rewards[4] if collided else rewards[a]
            s2 = state_of(obs, qz)
            q[s, a] = q[s, a] + config.alpha * (reward + config.gamma * q[s2].max() - q[s, a])
            ir_sum[s2] += obs[: qz.n_ir]
            visits[s2] += 1
            s = s2
        episode_q.append(q.copy())
        if e < episodes - 1:
            seen = visits > 0
            points[seen] = ir_sum[seen] / visits[seen, None]
            qz = quantizer.with_points(points.copy())
            s = state_of(obs, qz)
    rng[RNG_SIM] = sim.rng_state
    return {
        "q": q,
        "ir_sum": ir_sum,
        "visits": visits,
        "points": points if episodes > 1 else None,
        "episode_q": np.array(episode_q),
        "pose": sim.robot.pose.copy(),
        "rng": rng,
    }
