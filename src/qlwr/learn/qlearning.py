"""Tabular Q-learning (thesis Eq. 2-22) fused with the simulator in one numba kernel.

One call of :func:`_train_chunk` runs ``n`` steps of the robot's one long life: pick an
action epsilon-greedily from the Q-table, step the simulator (:func:`qlwr.sim.step_robot`),
take the reward, quantise the new observation and apply

    Q(s, a) <- Q(s, a) + alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))       (2-22)

A collision is not terminal and nothing is ever reset, as in the thesis (4.2). On the
way the kernel accumulates what the later stages need: the sum of the IR readings and
the visit count per state (the centroids of vector quantisation, thesis 5.2), a
coverage grid of the robot's positions (Figure 4-2), a ring of the latest collision
positions (Figures 5-7 to 5-9) and, optionally, a reservoir sample of observations
for further Lloyd iterations (:mod:`qlwr.learn.lloyd`).

All of a learner's state lives in the arrays of :class:`QLearner`, so a chunk of
``n`` steps followed by a chunk of ``m`` steps is bit-identical to one chunk of
``n + m`` steps, and a checkpoint of those arrays resumes a run exactly.

Random streams (rows of :attr:`QLearner.rng`, all spawned from the seed):

* ``RNG_AGENT``: exploration. Every step draws one uniform ``u``; when ``u < epsilon``
  it draws the random action with ``rand_int(rng, n_actions)`` (uniform over all
  actions, so a random move may coincide with the greedy one). Otherwise the greedy
  action is the lowest-index action among those with the largest Q-value.
* ``RNG_SIM``: the simulator's motion and sensor noise (unused without noise).
* ``RNG_PLACE``: the random start pose.
* ``RNG_SAMPLE``: the reservoir sample, so turning it on never changes the learning.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from qlwr._numba import jit_inline, jit_step
from qlwr.learn.quantize import Quantizer, _state_of
from qlwr.learn.rewards import DEFAULT_REWARDS, R_COLLISION, reward_vector
from qlwr.sim import World, place, step_robot
from qlwr.sim.rng import make_states, rand_int, rand_uniform
from qlwr.sim.robot import N_ACTIONS

# Rows of the (4, 4) uint64 generator state.
RNG_AGENT = 0
RNG_SIM = 1
RNG_PLACE = 2
RNG_SAMPLE = 3
N_STREAMS = 4

# Entries of the int64 counter vector.
CNT_STEP = 0  # steps taken so far (= Q-updates)
CNT_STATE = 1  # current state s
CNT_COLLISIONS = 2  # collisions so far
CNT_SEEN = 3  # observations offered to the reservoir so far
CNT_NEXT = 4  # index of the next observation the reservoir takes once full
N_CNT = 5

# Entries of the float64 learning-parameter vector.
L_ALPHA = 0
L_GAMMA = 1
L_EPSILON = 2
N_LEARN = 3

_MAX_SKIP = float(2**62)  # reservoir skips are clipped here before the int conversion


MAX_ABS_Q = 1e15
"""The largest Q-value a configuration may lead to (float64 sums stay exact to 0.1)."""


@dataclass(frozen=True)
class QLearningConfig:
    """Parameters of the Q-learning update and its exploration (thesis 4.1)."""

    alpha: float = 0.4
    """Learning rate of Eq. 2-22."""
    gamma: float = 0.7
    """Discount factor of Eq. 2-22."""
    epsilon: float = 0.1
    """Fraction of steps whose action is drawn uniformly at random (10 % in the thesis)."""
    rewards: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_REWARDS))
    """Reward per outcome: ``collision`` (-20), ``forward`` (+5), ``turn`` (+2, either
    direction), ``backup`` (+1). A collision's reward replaces the action's."""
    q_init: float = 0.0
    """Initial value of every Q-table entry."""

    def __post_init__(self) -> None:
        for name, lo, hi in (("alpha", 0.0, 1.0), ("gamma", 0.0, 1.0), ("epsilon", 0.0, 1.0)):
            v = getattr(self, name)
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ValueError(f"QLearningConfig.{name}: expected a number in [0, 1], got {v!r}")
        if not math.isfinite(self.q_init):
            raise ValueError(f"QLearningConfig.q_init: expected a finite number, got {self.q_init}")
        vec = reward_vector(self.rewards)  # validates the keys
        if not np.isfinite(vec).all():
            raise ValueError(
                f"QLearningConfig.rewards: expected finite numbers, got {self.rewards}"
            )
        full = dict(DEFAULT_REWARDS)
        full.update({k: float(v) for k, v in self.rewards.items()})
        # |Q| never exceeds max |r| / (1 - gamma) (and q_init): keep it far from overflow.
        largest = max(abs(v) for v in full.values())
        bound = largest / (1.0 - self.gamma) if self.gamma < 1 else largest * 1e12
        if bound > MAX_ABS_Q:
            raise ValueError(
                f"QLearningConfig.rewards: max |r| / (1 - gamma) = {bound:.3g}; expected at "
                f"most {MAX_ABS_Q:.0e} (with gamma = 1, |r| x 1e12 updates)"
            )
        if abs(self.q_init) > MAX_ABS_Q:
            raise ValueError(
                f"QLearningConfig.q_init: expected a number in [-{MAX_ABS_Q:.0e}, "
                f"{MAX_ABS_Q:.0e}], got {self.q_init!r}"
            )
        object.__setattr__(self, "rewards", full)

    def reward_vector(self) -> np.ndarray:
        """Rewards as the kernel reads them: forward, left, right, back up, collision."""
        return reward_vector(self.rewards)

    def learn_vector(self) -> np.ndarray:
        """``alpha, gamma, epsilon`` as a float64 vector."""
        v = np.zeros(N_LEARN)
        v[L_ALPHA] = self.alpha
        v[L_GAMMA] = self.gamma
        v[L_EPSILON] = self.epsilon
        return v

    def to_dict(self) -> dict:
        """The parameters as plain data."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> QLearningConfig:
        """Rebuild from :meth:`to_dict` output."""
        return cls(**data)


# --------------------------------------------------------------------------- kernels
@jit_step
def _greedy(q, s):
    """The lowest-index action with the largest Q-value in row ``s``."""
    best = q[s, 0]
    a = 0
    for k in range(1, q.shape[1]):
        if q[s, k] > best:
            best = q[s, k]
            a = k
    return a


@jit_step
def _row_max(q, s):
    best = q[s, 0]
    for k in range(1, q.shape[1]):
        if q[s, k] > best:
            best = q[s, k]
    return best


@jit_step
def _reservoir_skip(rng, w):
    """Observations to pass over before the next one the reservoir takes (Algorithm L)."""
    u = 1.0 - rand_uniform(rng)  # (0, 1]
    skip = math.floor(math.log(u) / math.log(1.0 - w))
    return int(min(skip, _MAX_SKIP))


@jit_step
def _reservoir_offer(obs, s, counters, fstate, rng, sample_obs, sample_state):
    """Offer one observation to the reservoir of ``sample_obs.shape[0]`` slots.

    Li's Algorithm L: the first ``k`` observations fill the slots; afterwards only the
    observations at random skips are taken, each into a uniformly random slot, so the
    reservoir is always a uniform sample of everything offered, at the cost of a
    compare for most steps. ``fstate[0]`` holds the algorithm's ``W``.
    """
    k = sample_obs.shape[0]
    seen = counters[CNT_SEEN]
    slot = -1
    if seen < k:
        slot = seen
    elif seen == counters[CNT_NEXT]:
        slot = rand_int(rng, k)
    if slot >= 0:
        for i in range(sample_obs.shape[1]):
            sample_obs[slot, i] = obs[i]
        sample_state[slot] = s
        if seen + 1 == k:
            fstate[0] = math.exp(math.log(1.0 - rand_uniform(rng)) / k)
            counters[CNT_NEXT] = seen + 1 + _reservoir_skip(rng, fstate[0])
        elif seen >= k:
            fstate[0] *= math.exp(math.log(1.0 - rand_uniform(rng)) / k)
            counters[CNT_NEXT] = seen + 1 + _reservoir_skip(rng, fstate[0])
    counters[CNT_SEEN] = seen + 1


class LearnerArrays(NamedTuple):
    """A learner's state and settings as the one value :func:`_train_chunk` reads.

    Updated in place by the kernel: ``counters`` (see ``CNT_*``), ``fstate``
    (reservoir ``W``), ``rng`` (``(4, 4)``, rows ``RNG_*``), ``q`` (``(S, A)``),
    ``ir_sum`` (``(S, n_ir)`` sum of IR readings per observed state), ``visits``
    (``(S,)`` observations per state), ``coverage`` (``(ny, nx)`` counts of the
    positions after each step), ``col_buf`` (``(C, 3)`` ring of ``x, y, step`` of the
    latest ``C`` collisions) and the reservoir ``sample_obs`` (``(k, n_ir)``) and
    ``sample_state`` (``(k,)``; ``k = 0`` turns it off). Read only: ``learn``
    (``alpha, gamma, epsilon``, see ``L_*``), ``rewards`` (forward, left, right, back
    up, collision) and ``cov_geom`` (``x0, y0, cell_m`` of the coverage grid; a cell
    of 0 turns it off).
    """

    counters: np.ndarray
    fstate: np.ndarray
    rng: np.ndarray
    q: np.ndarray
    learn: np.ndarray
    rewards: np.ndarray
    ir_sum: np.ndarray
    visits: np.ndarray
    coverage: np.ndarray
    cov_geom: np.ndarray
    col_buf: np.ndarray
    sample_obs: np.ndarray
    sample_state: np.ndarray


@jit_inline
def _record(lrn, obs, pose, s2, collided, step, n_collisions, n_ir):
    """What every learning kernel keeps of a step that ended in state ``s2``: the IR sum
    and visit count of ``s2`` (its centroid), the coverage cell, the collision ring
    and the reservoir sample. Returns the collision count after the step."""
    for i in range(n_ir):
        lrn.ir_sum[s2, i] += obs[i]
    lrn.visits[s2] += 1
    cell = lrn.cov_geom[2]
    ny = lrn.coverage.shape[0]
    nx = lrn.coverage.shape[1]
    if cell > 0.0 and nx > 0 and ny > 0:
        ix = min(max(int((pose[0] - lrn.cov_geom[0]) / cell), 0), nx - 1)
        iy = min(max(int((pose[1] - lrn.cov_geom[1]) / cell), 0), ny - 1)
        lrn.coverage[iy, ix] += 1
    if collided:
        n_col = lrn.col_buf.shape[0]
        if n_col > 0:
            slot = n_collisions % n_col
            lrn.col_buf[slot, 0] = pose[0]
            lrn.col_buf[slot, 1] = pose[1]
            lrn.col_buf[slot, 2] = step
        n_collisions += 1
    if lrn.sample_obs.shape[0] > 0:
        _reservoir_offer(
            obs,
            s2,
            lrn.counters,
            lrn.fstate,
            lrn.rng[RNG_SAMPLE],
            lrn.sample_obs,
            lrn.sample_state,
        )
    return n_collisions


@jit_step
def _train_chunk(n_steps, world, robot, lrn, quant):
    """Run ``n_steps`` of epsilon-greedy Q-learning on the simulated robot.

    ``world`` and ``robot`` are the simulator's packed arrays (:mod:`qlwr.sim.packed`;
    ``robot.rng`` is the ``RNG_SIM`` row of ``lrn.rng``), ``lrn`` a
    :class:`LearnerArrays` and ``quant`` the quantiser's
    ``(thresholds, n_levels, bump_each)``.
    """
    pose = robot.pose
    obs = robot.obs
    counters = lrn.counters
    q = lrn.q
    rewards = lrn.rewards
    n_ir = world.ir_origin.shape[0]
    n_actions = q.shape[1]
    alpha = lrn.learn[L_ALPHA]
    gamma = lrn.learn[L_GAMMA]
    epsilon = lrn.learn[L_EPSILON]
    r_collision = rewards[R_COLLISION]
    r_agent = lrn.rng[RNG_AGENT]
    s = counters[CNT_STATE]
    step = counters[CNT_STEP]
    n_collisions = counters[CNT_COLLISIONS]
    for _ in range(n_steps):
        if rand_uniform(r_agent) < epsilon:
            a = rand_int(r_agent, n_actions)
        else:
            a = _greedy(q, s)
        collided = step_robot(world, robot, a)
        step += 1
        r = r_collision if collided else rewards[a]
        s2 = _state_of(obs, quant)
        q[s, a] = q[s, a] + alpha * (r + gamma * _row_max(q, s2) - q[s, a])
        n_collisions = _record(lrn, obs, pose, s2, collided, step, n_collisions, n_ir)
        s = s2
    counters[CNT_STATE] = s
    counters[CNT_STEP] = step
    counters[CNT_COLLISIONS] = n_collisions


# --------------------------------------------------------------------------- Python API
ARRAY_NAMES: tuple[str, ...] = (
    "pose",
    "obs",
    "counters",
    "fstate",
    "rng",
    "q",
    "ir_sum",
    "visits",
    "coverage",
    "cov_geom",
    "col_buf",
    "sample_obs",
    "sample_state",
)
"""The arrays that make up a learner's complete state (what a checkpoint stores)."""


class QLearner:
    """One robot learning a Q-table in one long life; all state in arrays.

    Parameters
    ----------
    world
        Arena, robot and sensors.
    quantizer
        Maps observations to states; must match the world's sensors.
    config
        Learning rate, discount, exploration, rewards, initial Q.
    seed
        Seed of the four random streams (see the module docstring).
    start_pose
        ``(x_m, y_m, theta_rad)`` to start from; default a random free pose drawn
        from the ``RNG_PLACE`` stream.
    coverage_cell_m
        Cell size of the coverage grid in metres; 0 turns the grid off.
    collision_cap
        Number of latest collision positions kept in the ring; 0 keeps none.
    sample_cap
        Size of the reservoir sample of ``(IR readings, state)``; 0 turns it off.

    Examples
    --------
    >>> from qlwr.sim.world import World
    >>> learner = QLearner(World("arena1"), Quantizer(), QLearningConfig(), seed=0)
    >>> learner.run(1000)
    >>> learner.step, int(learner.visits.sum())
    (1000, 1000)
    """

    array_names: tuple[str, ...] = ARRAY_NAMES
    """The arrays of this learner's complete state (what a checkpoint stores)."""

    def __init__(
        self,
        world: World,
        quantizer: Quantizer,
        config: QLearningConfig,
        seed: int,
        start_pose: tuple[float, float, float] | None = None,
        coverage_cell_m: float = 0.05,
        collision_cap: int = 100_000,
        sample_cap: int = 0,
    ) -> None:
        sensors = world.sensors
        if quantizer.n_ir != sensors.n_ir or quantizer.n_bump != sensors.n_bump:
            raise ValueError(
                f"quantizer: reads {quantizer.n_ir} IR and {quantizer.n_bump} bump values, but "
                f"the robot has {sensors.n_ir} IR sensors and {sensors.n_bump} switches"
            )
        if coverage_cell_m < 0 or not math.isfinite(coverage_cell_m):
            raise ValueError(f"coverage_cell_m: expected a number >= 0, got {coverage_cell_m}")
        if collision_cap < 0 or sample_cap < 0:
            raise ValueError("collision_cap, sample_cap: expected integers >= 0")
        self.world = world
        self.quantizer = quantizer
        self.config = config
        n_states = quantizer.n_states
        self.counters = np.zeros(N_CNT, dtype=np.int64)
        self.fstate = np.zeros(1)
        self.rng = make_states(seed, N_STREAMS)
        self.q = np.full((n_states, N_ACTIONS), float(config.q_init))
        self.ir_sum = np.zeros((n_states, sensors.n_ir))
        self.visits = np.zeros(n_states, dtype=np.int64)
        xmin, ymin, xmax, ymax = (float(v) for v in world.bounds_array)
        if coverage_cell_m > 0:
            nx = math.ceil((xmax - xmin) / coverage_cell_m)
            ny = math.ceil((ymax - ymin) / coverage_cell_m)
        else:
            nx = ny = 0
        self.coverage = np.zeros((ny, nx), dtype=np.int64)
        self.cov_geom = np.array([xmin, ymin, float(coverage_cell_m)])
        self.col_buf = np.zeros((int(collision_cap), 3))
        self.sample_obs = np.zeros((int(sample_cap), sensors.n_ir))
        self.sample_state = np.zeros(int(sample_cap), dtype=np.int64)
        # The robot's noise stream is a view of the RNG_SIM row, so checkpoints of
        # ``rng`` hold it.
        self.robot = world.new_robot(self.rng[RNG_SIM])
        self.arrays = LearnerArrays(
            counters=self.counters,
            fstate=self.fstate,
            rng=self.rng,
            q=self.q,
            learn=config.learn_vector(),
            rewards=config.reward_vector(),
            ir_sum=self.ir_sum,
            visits=self.visits,
            coverage=self.coverage,
            cov_geom=self.cov_geom,
            col_buf=self.col_buf,
            sample_obs=self.sample_obs,
            sample_state=self.sample_state,
        )
        place(self.world, self.robot, start_pose, rng=self.rng[RNG_PLACE], name="start_pose")
        self.counters[CNT_STATE] = self.quantizer.encode(self.obs)

    @property
    def pose(self) -> np.ndarray:
        """The robot's pose ``x_m, y_m, theta_rad`` (the kernel's own array)."""
        return self.robot.pose

    @property
    def obs(self) -> np.ndarray:
        """The latest observation (the kernel's own array)."""
        return self.robot.obs

    # ------------------------------------------------------------------ running
    def warmup(self) -> None:
        """Compile (or load from numba's cache) the kernel without taking a step."""
        self._call(0)

    def run(self, n_steps: int) -> None:
        """Take ``n_steps`` more steps (and Q-updates) in one kernel call."""
        n = int(n_steps)
        if n < 0:
            raise ValueError(f"n_steps: expected >= 0, got {n_steps}")
        if n:
            self._call(n)

    def _call(self, n: int) -> None:
        _train_chunk(n, self.world.arrays, self.robot, self.arrays, self.quantizer.kernel_args())

    def method_summary(self) -> dict[str, Any]:
        """What a method adds to the run's summary in ``run.json`` (nothing here)."""
        return {}

    def method_outputs(self) -> dict[str, tuple[str, dict[str, np.ndarray]]]:
        """Files a method adds to the run folder: ``name -> (kind, arrays)`` of
        ``.npz`` archives (none here)."""
        return {}

    # ------------------------------------------------------------------ results
    @property
    def step(self) -> int:
        """Steps (Q-updates) taken so far."""
        return int(self.counters[CNT_STEP])

    @property
    def state(self) -> int:
        """The current state."""
        return int(self.counters[CNT_STATE])

    @property
    def collisions(self) -> int:
        """Collisions so far."""
        return int(self.counters[CNT_COLLISIONS])

    def centroids(self) -> np.ndarray:
        """Mean IR readings observed in each state, ``(S, n_ir)``; NaN where unvisited."""
        out = np.full(self.ir_sum.shape, np.nan)
        seen = self.visits > 0
        out[seen] = self.ir_sum[seen] / self.visits[seen, None]
        return out

    def collision_positions(self) -> np.ndarray:
        """The latest collisions, oldest first, as ``(n, 3)`` rows ``x_m, y_m, step``."""
        cap = self.col_buf.shape[0]
        total = self.collisions
        if total <= cap or cap == 0:
            return self.col_buf[: min(total, cap)].copy()
        return np.roll(self.col_buf, -(total % cap), axis=0)

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The reservoir sample: IR readings ``(n, n_ir)`` and their states ``(n,)``."""
        n = min(int(self.counters[CNT_SEEN]), self.sample_obs.shape[0])
        return self.sample_obs[:n].copy(), self.sample_state[:n].copy()

    def coverage_extent(self) -> np.ndarray:
        """``xmin, xmax, ymin, ymax`` of the coverage grid in metres (matplotlib order)."""
        x0, y0, cell = self.cov_geom
        ny, nx = self.coverage.shape
        return np.array([x0, x0 + nx * cell, y0, y0 + ny * cell])

    # ------------------------------------------------------------------ state I/O
    def state_arrays(self) -> dict[str, np.ndarray]:
        """Copies of every array of the learner's state, by :attr:`array_names`."""
        return {name: getattr(self, name).copy() for name in self.array_names}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore a state saved by :meth:`state_arrays` (shapes and dtypes must match)."""
        for name in self.array_names:
            mine = getattr(self, name)
            theirs = np.asarray(arrays[name])
            if theirs.shape != mine.shape or theirs.dtype != mine.dtype:
                raise ValueError(
                    f"{name}: expected {mine.dtype}{list(mine.shape)}, got "
                    f"{theirs.dtype}{list(theirs.shape)}"
                )
            mine[...] = theirs
