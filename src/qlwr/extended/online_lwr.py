"""Online LWR: Q-learning that acts on the LWR estimate while it learns (thesis 6.2).

The thesis fitted LWR once, after learning, and wondered (6.2) whether using the
approximator for control during learning would help. Here the table is learned as
in :mod:`qlwr.learn.qlearning` (Eq. 2-22 on the quantised states), but a greedy step
takes the action of the LWR controller over the current table: sample points are
the visited states' centroids and bump codes with their Q-rows, refitted every
``refit_every`` steps (exactly :class:`~qlwr.control.LWRController` with its thesis
defaults: 10 neighbours, weights ``1/d^2``, bumped and free states apart). Until the
first refit the greedy action is the table's.

Two modes:

* ``"control"``: the greedy action comes from LWR; the bootstrap target stays the
  table's ``max_a Q(s', a)``;
* ``"target"``: the bootstrap target is also LWR's, ``max_a Q_lwr(x', a)`` at the new
  observation ``x'``. This is the fitted value iteration Gordon (1995) warned can
  diverge with averagers that extrapolate; the learner records ``max |Q|`` against
  the bound ``max |r| / (1 - gamma)`` that tabular Q-learning cannot exceed, and
  :attr:`OnlineLWRLearner.diverged` says when it did.

Refits run in Python between kernel calls (a few milliseconds for 500 sample
points); the steps between them run inside one numba kernel. A run's result depends
on ``refit_every`` but not on how the caller chunks it: the learner always stops at
refit boundaries.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from qlwr._numba import jit, jit_step
from qlwr.approx import LWRRegressor
from qlwr.control.controllers import LWRController
from qlwr.control.policy import C_IWORK, C_WORK, ControllerSpec, _policy_action
from qlwr.extended.online_lwr_method import MODES, OnlineLWRConfig
from qlwr.learn.qlearning import (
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
    _row_max,
)
from qlwr.learn.quantize import Quantizer, _state_of
from qlwr.learn.rewards import R_COLLISION
from qlwr.sim import World, step_robot
from qlwr.sim.rng import rand_int, rand_uniform

# Kernel modes.
_TABLE = 0  # before the first refit: the plain Q-learning kernel's choices
_CONTROL = 1
_TARGET = 2


@jit
def _online_chunk(n_steps, world, robot, lrn, quant, spec, mode):
    """``n_steps`` of Q-learning whose greedy action (and, in ``_TARGET`` mode, whose
    bootstrap target) comes from the controller ``spec``; otherwise exactly
    :func:`qlwr.learn.qlearning._train_chunk`. The steps run in :func:`_online_steps`,
    without reference counting, on the controller's work arrays allocated here."""
    work = np.zeros(int(spec.cparams[C_WORK]))
    iwork = np.zeros(int(spec.cparams[C_IWORK]), dtype=np.int64)
    _online_steps(n_steps, world, robot, lrn, quant, spec, mode, work, iwork)


@jit_step
def _online_steps(n_steps, world, robot, lrn, quant, spec, mode, work, iwork):
    """The steps of :func:`_online_chunk`."""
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
    cached = -1  # LWR's action at the current observation, when already computed
    for _ in range(n_steps):
        if rand_uniform(r_agent) < epsilon:
            a = rand_int(r_agent, n_actions)
        elif mode == _TABLE:
            a = _greedy(q, s)
        elif cached >= 0:
            a = cached
        else:
            # A regression controller never draws from its generator.
            a = _policy_action(obs, r_agent, spec, work, iwork)
        collided = step_robot(world, robot, a)
        step += 1
        r = r_collision if collided else rewards[a]
        s2 = _state_of(obs, quant)
        cached = -1
        if mode == _TARGET:
            cached = _policy_action(obs, r_agent, spec, work, iwork)
            target = work[cached]
        else:
            target = _row_max(q, s2)
        q[s, a] = q[s, a] + alpha * (r + gamma * target - q[s, a])
        n_collisions = _record(lrn, obs, pose, s2, collided, step, n_collisions, n_ir)
        s = s2
    counters[CNT_STATE] = s
    counters[CNT_STEP] = step
    counters[CNT_COLLISIONS] = n_collisions


class OnlineLWRLearner(QLearner):
    """Q-learning that acts on LWR over its own table while learning.

    Parameters
    ----------
    world, quantizer, config, seed
        As for :class:`~qlwr.learn.qlearning.QLearner`.
    online
        Refit interval and mode.
    **options
        ``start_pose``, ``coverage_cell_m``, ``collision_cap``, ``sample_cap``: as for
        :class:`~qlwr.learn.qlearning.QLearner`.

    Examples
    --------
    >>> learner = OnlineLWRLearner(
    ...     World("arena1"), Quantizer(), QLearningConfig(), seed=0,
    ...     online=OnlineLWRConfig(refit_every=500),
    ... )
    >>> learner.run(2000)
    >>> learner.step, learner.n_refits
    (2000, 3)
    """

    def __init__(
        self,
        world: World,
        quantizer: Quantizer,
        config: QLearningConfig,
        seed: int,
        online: OnlineLWRConfig | None = None,
        **options: Any,
    ) -> None:
        super().__init__(world, quantizer, config, seed, **options)
        self.online = online or OnlineLWRConfig()
        self.n_refits = 0
        """Refits so far in this process (a resumed run counts from its checkpoint)."""
        self.refit_seconds = 0.0
        """Wall time spent refitting, in this process."""
        rewards = np.abs(config.reward_vector())
        self.q_bound = float(rewards.max() / (1.0 - config.gamma)) if config.gamma < 1 else math.inf
        """``max |r| / (1 - gamma)``: no tabular Q-value can exceed it in magnitude."""
        self.max_abs_q = 0.0
        """Largest ``|Q|`` seen at a refit or at the end of a call."""
        self._spec: ControllerSpec | None = None
        self._fitted_at = 0
        self._placeholder = self._fit(np.zeros(0, dtype=np.int64))

    @property
    def diverged(self) -> bool:
        """True once a Q-value left the tabular bound or became non-finite."""
        return not (self.max_abs_q <= self.q_bound * (1.0 + 1e-9))

    def _fit(self, states: np.ndarray) -> ControllerSpec:
        qz = self.quantizer
        if states.size:
            x = np.column_stack([self.centroids()[states], qz.bump_codes()[states]])
            y = self.q[states]
        else:  # a type-compatible placeholder, used before the first refit
            x, y = np.zeros((1, qz.n_ir + 1)), np.zeros((1, self.q.shape[1]))
        # The thesis' 10 neighbours, or all points while fewer states have been visited.
        k = min(10, x.shape[0])
        est = LWRRegressor(n_neighbors=k, power=2.0, group_column=qz.n_ir, group_scale=np.inf)
        return LWRController(est.fit(x, y), qz).kernel_spec()

    def refit(self) -> None:
        """Fit LWR to the current table: the visited states' centroids and Q-rows."""
        start = time.perf_counter()
        self._spec = self._fit(np.flatnonzero(self.visits > 0))
        self._fitted_at = self.step
        self.n_refits += 1
        self.refit_seconds += time.perf_counter() - start
        self._note_q()

    def method_summary(self) -> dict[str, Any]:
        """Refits, their cost, the largest ``|Q|`` against its bound, and divergence."""
        return {
            "refits": self.n_refits,
            "refit_seconds": round(self.refit_seconds, 3),
            "max_abs_q": self.max_abs_q,
            "q_bound": self.q_bound,
            "diverged": self.diverged,
        }

    def _note_q(self) -> None:
        m = float(np.abs(self.q).max()) if np.isfinite(self.q).all() else math.inf
        self.max_abs_q = max(self.max_abs_q, m)

    def _chunk(self, n: int) -> None:
        lwr = self._spec is not None
        mode = _TARGET if self.online.mode == "target" else _CONTROL
        _online_chunk(
            n,
            self.world.arrays,
            self.robot,
            self.arrays,
            self.quantizer.kernel_args(),
            self._spec if lwr else self._placeholder,
            mode if lwr else _TABLE,
        )

    def _call(self, n: int) -> None:
        if n == 0:  # warmup: compile without a step
            self._chunk(0)
            return
        k = self.online.refit_every
        while n > 0:
            due = self.step // k * k
            if due and self._fitted_at != due:
                self.refit()
            todo = min(n, k - self.step % k)
            self._chunk(todo)
            n -= todo
        self._note_q()

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore a saved state. LWR is refitted to the restored table at once; this
        is the fit an uninterrupted run made when the state was saved at a multiple of
        ``refit_every`` (the trainer's checkpoints are: see ``TrainConfig``)."""
        super().load_state_arrays(arrays)
        self._spec = None
        self._fitted_at = 0
        if self.step >= self.online.refit_every:
            self.refit()


__all__ = ["MODES", "OnlineLWRConfig", "OnlineLWRLearner"]
