"""A native vector environment: ``gymnasium.make_vec("qlwr/TJPro-v0", num_envs=N)``.

:class:`TJProVectorEnv` steps ``N`` TJ Pro robots in one arena with one call of the
simulator's parallel batch kernel, instead of ``N`` Python calls. It is what
``gymnasium.make_vec`` returns for ``qlwr/TJPro-v0`` (the id's ``vector_entry_point``);
``vectorization_mode="sync"`` still gives Gymnasium's ``SyncVectorEnv`` of single
envs, and the two produce the same observations, rewards and episode ends under the
same seeds (tested step by step).

Semantics, as Gymnasium 1.x specifies them for a vector env:

* ``reset(seed=s)`` seeds sub-env ``i`` with ``s + i``, exactly as ``SyncVectorEnv``
  seeds its sub-envs, and each draws its start pose and noise stream the way
  :meth:`qlwr.env.TJProEnv.reset` does.
* The robot lives one long life (a collision is not terminal). With
  ``max_episode_steps`` an episode is truncated after that many steps; the
  sub-env is reset on its next ``step`` call (``AutoresetMode.NEXT_STEP``), which
  returns its first observation with reward 0 and neither flag set.
* ``info["collided"]`` is a boolean array: which robots collided in this step.
* ``render_mode="rgb_array"`` draws sub-env 0.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from qlwr.env_setup import check_render_mode, env_parts
from qlwr.learn.rewards import R_COLLISION
from qlwr.sim import robot_at
from qlwr.sim.arena import Arena
from qlwr.sim.placement import place, step_all
from qlwr.sim.rng import make_state
from qlwr.sim.robot import N_ACTIONS, RobotConfig
from qlwr.sim.sensors import SensorConfig

MAX_ENVS = 1_000_000
"""The most robots one vector env holds (each keeps a scratch array of a few kB)."""


class TJProVectorEnv(VectorEnv):
    """``num_envs`` TJ Pro robots in one arena, stepped together by the batch kernel.

    Parameters
    ----------
    num_envs
        Number of robots (sub-envs), 1 to :data:`MAX_ENVS`.
    arena, robot, sensors, rewards, preset
        As for :class:`qlwr.env.TJProEnv`.
    max_episode_steps
        Truncate each episode after this many steps (``None``: never).
    render_mode
        ``"rgb_array"`` to draw sub-env 0, or ``None``.

    Examples
    --------
    >>> import gymnasium as gym, qlwr
    >>> envs = gym.make_vec("qlwr/TJPro-v0", num_envs=4)
    >>> obs, info = envs.reset(seed=0)
    >>> obs.shape
    (4, 8)
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        arena: str | Arena = "arena1",
        robot: RobotConfig | None = None,
        sensors: SensorConfig | None = None,
        rewards: dict[str, float] | None = None,
        preset: Any = None,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise ValueError(f"num_envs: expected an integer, got {num_envs!r}")
        if not 1 <= num_envs <= MAX_ENVS:
            raise ValueError(f"num_envs: expected 1 to {MAX_ENVS:,}, got {num_envs}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps: expected a positive integer or None, got {max_episode_steps!r}"
            )
        check_render_mode(render_mode, self.metadata["render_modes"])
        parts = env_parts(arena, robot, sensors, rewards, preset)
        self.preset, self.world, self._rewards = parts.preset, parts.world, parts.rewards
        self.num_envs = int(num_envs)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.render_mode = render_mode
        self.single_observation_space = parts.observation_space
        self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.robots = self.world.new_robot(np.stack([make_state(0)] * self.num_envs))
        self._env_rngs: list[np.random.Generator] = []
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._prev_done = np.zeros(self.num_envs, dtype=np.bool_)
        self._collided = np.zeros(self.num_envs, dtype=np.int64)
        self._renderer = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-env; ``seed`` seeds sub-env ``i`` with ``seed + i``.

        ``options`` may hold ``"pose"``: an ``(num_envs, 3)`` array of start poses.
        """
        super().reset(seed=seed)
        unknown = sorted(set(options or {}) - {"pose"})
        if unknown:
            raise ValueError(f"options: unknown key(s) {unknown}; expected some of ['pose']")
        if seed is not None or not self._env_rngs:
            base = None if seed is None else int(seed)
            self._env_rngs = [
                seeding.np_random(None if base is None else base + i)[0]
                for i in range(self.num_envs)
            ]
        poses = (options or {}).get("pose")
        if poses is not None:
            poses = np.asarray(poses, dtype=np.float64)
            if poses.shape != (self.num_envs, 3):
                raise ValueError(
                    f"options['pose']: expected shape ({self.num_envs}, 3), got {poses.shape}"
                )
        for i in range(self.num_envs):
            self.reset_one(i, None if poses is None else poses[i])
        self._steps[:] = 0
        self._prev_done[:] = False
        return self.robots.obs.astype(np.float32), {}

    def reset_one(self, i: int, pose: np.ndarray | None = None) -> None:
        """Start sub-env ``i`` over (at ``pose``, or a random free pose), drawing from its
        own generator as :meth:`qlwr.env.TJProEnv.reset` does; the autoreset and the
        Stable-Baselines3 adapter's same-step reset use it."""
        rng = self._env_rngs[i]
        self.robots.rng[i] = make_state(int(rng.integers(2**63)))
        if pose is None:
            pose = self.arena.sample_free_poses(rng, 1, self.world.robot.radius_m)[0]
        place(self.world, robot_at(self.robots, i), pose, name="options['pose']")

    @property
    def arena(self) -> Arena:
        """The arena every robot is in."""
        return self.world.arena

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every robot by its action (an integer array of shape ``(num_envs,)``)."""
        if not self._env_rngs:
            raise RuntimeError("step() called before reset()")
        a = np.asarray(actions)
        if a.shape != (self.num_envs,) or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(
                f"actions: expected integers of shape ({self.num_envs},), got "
                f"{a.dtype} of shape {a.shape}"
            )
        if a.size and (a.min() < 0 or a.max() >= N_ACTIONS):
            raise ValueError(f"actions: expected integers in 0..{N_ACTIONS - 1}")
        a = np.ascontiguousarray(a, dtype=np.int64)
        step_all(self.world, self.robots, a, self._collided)
        collided = self._collided == 1
        rewards = np.where(collided, self._rewards[R_COLLISION], self._rewards[a])
        self._steps += 1
        terminated = np.zeros(self.num_envs, dtype=np.bool_)
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, dtype=np.bool_)
        else:
            truncated = self._steps >= self.max_episode_steps
        # NEXT_STEP autoreset: the sub-envs that ended in the previous step start over
        # now (what they did in this step is replaced by the reset).
        for i in np.flatnonzero(self._prev_done):
            self.reset_one(int(i))
        rewards[self._prev_done] = 0.0
        collided[self._prev_done] = False
        truncated[self._prev_done] = False
        self._steps[self._prev_done] = 0
        self._prev_done = terminated | truncated
        obs = self.robots.obs.astype(np.float32)
        return obs, rewards, terminated, truncated, {"collided": collided}

    def render(self) -> np.ndarray | None:
        """Sub-env 0's arena, robot and rays as an RGB array."""
        if self.render_mode is None:
            return None
        from qlwr.sim.draw import Renderer, ray_segments

        if self._renderer is None:
            self._renderer = Renderer(self.world, window=False)
        rays = ray_segments(
            self.world, self.robots.pose[0], self.robots.scratch[0, : self.world.sensors.n_rays]
        )
        return self._renderer.draw(self.robots.pose[0], rays, self.robots.obs[0])

    def close_extras(self, **kwargs: Any) -> None:
        """Release the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
