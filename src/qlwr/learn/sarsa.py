"""SARSA(lambda) with replacing eligibility traces, fused with the simulator.

The thesis cites SARSA(lambda) as suited to partially observable problems like this
one (2.7, Loch and Singh): the quantised state hides most of the robot's situation,
and traces carry a collision's penalty back along the steps that led to it instead
of one step per visit. The same states, rewards, exploration and bookkeeping as
:mod:`qlwr.learn.qlearning`; per step, with ``a'`` chosen epsilon-greedily in ``s'``
before the update (on-policy),

    delta = r + gamma * Q(s', a') - Q(s, a)
    e(s, b) = 0 for b != a;  e(s, a) = 1                       (replacing traces)
    Q <- Q + alpha * delta * e;  e <- gamma * lambda * e

Traces below ``trace_cutoff`` are dropped, so a step touches only the few pairs
whose trace is alive: with gamma 0.7 and lambda 0.9 a trace falls under 0.01 after
ten steps. The pairs with a live trace are kept in a list, in the order they were
first marked, so the update order (and with it every bit of the result) does not
depend on how the run is cut into chunks.

A learner's complete state is its arrays: those of the Q-learner plus ``trace``
``(S, A)``, ``active`` (flat indices ``s * A + a`` of the live pairs, the first
``scounters[SC_ACTIVE]`` of them) and ``scounters`` (the live count and the action
already chosen for the current state, -1 before the first step).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from qlwr._numba import jit_step
from qlwr.learn.qlearning import (
    ARRAY_NAMES,
    CNT_COLLISIONS,
    CNT_STATE,
    CNT_STEP,
    L_ALPHA,
    L_EPSILON,
    L_GAMMA,
    RNG_AGENT,
    QLearner,
    QLearningConfig,
    _greedy,
    _record,
)
from qlwr.learn.quantize import Quantizer, _state_of
from qlwr.learn.rewards import R_COLLISION
from qlwr.sim import World, step_robot
from qlwr.sim.rng import rand_int, rand_uniform

# Entries of the int64 SARSA counter vector.
SC_ACTIVE = 0  # pairs with a live trace
SC_ACTION = 1  # the action chosen for the current state; -1: none yet
N_SC = 2

# Entries of the float64 SARSA parameter vector.
SP_LAMBDA = 0
SP_CUTOFF = 1
N_SP = 2

SARSA_ARRAY_NAMES: tuple[str, ...] = (*ARRAY_NAMES, "trace", "active", "scounters")
"""The arrays of a SARSA(lambda) learner's complete state (what a checkpoint stores)."""


@dataclass(frozen=True)
class SarsaConfig:
    """Parameters of the eligibility traces.

    Raises
    ------
    ValueError
        If ``lam`` is outside [0, 1] or ``trace_cutoff`` outside (0, 1].
    """

    lam: float = 0.9
    """lambda: the decay of a trace per step, on top of gamma (0 is one-step SARSA)."""
    trace_cutoff: float = 0.01
    """Traces below this are dropped (the pair leaves the live list)."""

    def __post_init__(self) -> None:
        lam, cut = self.lam, self.trace_cutoff
        if isinstance(lam, bool) or not isinstance(lam, (int, float)) or not 0.0 <= lam <= 1.0:
            raise ValueError(f"lambda: expected a number in [0, 1], got {lam!r}")
        if isinstance(cut, bool) or not isinstance(cut, (int, float)) or not 0.0 < cut <= 1.0:
            raise ValueError(f"trace_cutoff: expected a number in (0, 1], got {cut!r}")

    def vector(self) -> np.ndarray:
        """The kernel's parameter vector (``SP_*`` entries)."""
        out = np.zeros(N_SP)
        out[SP_LAMBDA] = self.lam
        out[SP_CUTOFF] = self.trace_cutoff
        return out


class TraceArrays(NamedTuple):
    """The eligibility traces, as the one value :func:`_sarsa_chunk` updates."""

    trace: np.ndarray
    """``(S, A)`` each pair's trace; 0 where not live."""
    active: np.ndarray
    """``(S * A,)`` int64 flat indices of the live pairs, oldest mark first."""
    scounters: np.ndarray
    """int64 ``SC_ACTIVE``, ``SC_ACTION``."""
    sparams: np.ndarray
    """float64 ``SP_LAMBDA``, ``SP_CUTOFF``."""


@jit_step
def _choose(q, s, epsilon, rng, n_actions):
    """Epsilon-greedy: one uniform draw, then a random action or the lowest-index best."""
    if rand_uniform(rng) < epsilon:
        return rand_int(rng, n_actions)
    return _greedy(q, s)


@jit_step
def _sarsa_chunk(n_steps, world, robot, lrn, quant, tr):
    """Run ``n_steps`` of SARSA(lambda) on the simulated robot (see the module docstring).

    ``world``, ``robot``, ``lrn`` and ``quant`` as for
    :func:`qlwr.learn.qlearning._train_chunk`; ``tr`` a :class:`TraceArrays`.
    """
    pose = robot.pose
    obs = robot.obs
    counters = lrn.counters
    q = lrn.q
    rewards = lrn.rewards
    trace = tr.trace
    active = tr.active
    n_ir = world.ir_origin.shape[0]
    n_actions = q.shape[1]
    alpha = lrn.learn[L_ALPHA]
    gamma = lrn.learn[L_GAMMA]
    epsilon = lrn.learn[L_EPSILON]
    decay = gamma * tr.sparams[SP_LAMBDA]
    cutoff = tr.sparams[SP_CUTOFF]
    r_collision = rewards[R_COLLISION]
    r_agent = lrn.rng[RNG_AGENT]
    s = counters[CNT_STATE]
    step = counters[CNT_STEP]
    n_collisions = counters[CNT_COLLISIONS]
    n_active = tr.scounters[SC_ACTIVE]
    a = tr.scounters[SC_ACTION]
    if n_steps > 0 and a < 0:
        a = _choose(q, s, epsilon, r_agent, n_actions)
    for _ in range(n_steps):
        collided = step_robot(world, robot, a)
        step += 1
        r = r_collision if collided else rewards[a]
        s2 = _state_of(obs, quant)
        a2 = _choose(q, s2, epsilon, r_agent, n_actions)
        delta = r + gamma * q[s2, a2] - q[s, a]
        for b in range(n_actions):
            if b != a:
                trace[s, b] = 0.0  # replacing traces clear the state's other actions
        if trace[s, a] == 0.0:
            active[n_active] = s * n_actions + a
            n_active += 1
        trace[s, a] = 1.0
        kept = 0
        for i in range(n_active):
            idx = active[i]
            ss = idx // n_actions
            aa = idx - ss * n_actions
            e = trace[ss, aa]
            if e > 0.0:
                q[ss, aa] += alpha * delta * e
            e *= decay
            if e >= cutoff:
                trace[ss, aa] = e
                active[kept] = idx
                kept += 1
            else:
                trace[ss, aa] = 0.0
        n_active = kept
        n_collisions = _record(lrn, obs, pose, s2, collided, step, n_collisions, n_ir)
        s = s2
        a = a2
    counters[CNT_STATE] = s
    counters[CNT_STEP] = step
    counters[CNT_COLLISIONS] = n_collisions
    tr.scounters[SC_ACTIVE] = n_active
    tr.scounters[SC_ACTION] = a


class SarsaLearner(QLearner):
    """One robot learning a Q-table by SARSA(lambda) in one long life.

    Parameters
    ----------
    world, quantizer, config, seed
        As for :class:`~qlwr.learn.qlearning.QLearner` (the same random streams, the
        same bookkeeping).
    sarsa
        lambda and the trace cutoff.
    **options
        ``start_pose``, ``coverage_cell_m``, ``collision_cap``, ``sample_cap``: as for
        :class:`~qlwr.learn.qlearning.QLearner`.

    Examples
    --------
    >>> learner = SarsaLearner(World("arena1"), Quantizer(), QLearningConfig(), seed=0)
    >>> learner.run(1000)
    >>> learner.step, int(learner.visits.sum()), learner.n_live_traces <= 4 * 512
    (1000, 1000, True)
    """

    array_names = SARSA_ARRAY_NAMES

    def __init__(
        self,
        world: World,
        quantizer: Quantizer,
        config: QLearningConfig,
        seed: int,
        sarsa: SarsaConfig | None = None,
        **options: Any,
    ) -> None:
        super().__init__(world, quantizer, config, seed, **options)
        self.sarsa = sarsa or SarsaConfig()
        self.trace = np.zeros_like(self.q)
        self.active = np.zeros(self.q.size, dtype=np.int64)
        self.scounters = np.zeros(N_SC, dtype=np.int64)
        self.scounters[SC_ACTION] = -1
        self.traces = TraceArrays(self.trace, self.active, self.scounters, self.sarsa.vector())

    @property
    def n_live_traces(self) -> int:
        """Pairs whose trace is above the cutoff."""
        return int(self.scounters[SC_ACTIVE])

    def _call(self, n: int) -> None:
        _sarsa_chunk(
            n, self.world.arrays, self.robot, self.arrays, self.quantizer.kernel_args(), self.traces
        )


__all__ = ["SARSA_ARRAY_NAMES", "SarsaConfig", "SarsaLearner", "TraceArrays"]
