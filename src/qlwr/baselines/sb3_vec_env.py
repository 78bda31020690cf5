"""Stable-Baselines3 on the native vector env: :class:`TJProSB3VecEnv`.

SB3 algorithms take a ``stable_baselines3.common.vec_env.VecEnv``; wrapping single envs
in its ``DummyVecEnv`` steps them one by one from Python. :class:`TJProSB3VecEnv`
speaks SB3's VecEnv API over :class:`~qlwr.vector_env.TJProVectorEnv`, so every robot
is stepped by one batch-kernel call. SB3 resets an env in the step that ends its
episode and passes the last observation in ``info["terminal_observation"]``; this
adapter does the same, giving exactly what a ``DummyVecEnv`` of
``TimeLimit(TJProEnv(...), max_episode_steps)`` gives under the same seeds (tested).

Needs the optional extra ``qlwr[deep]`` (Stable-Baselines3).
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvWrapper

from qlwr.vector_env import TJProVectorEnv


class TJProSB3VecEnv(VecEnv):
    """``num_envs`` TJ Pro robots as one Stable-Baselines3 VecEnv.

    Parameters
    ----------
    num_envs
        Number of robots.
    max_episode_steps
        Episode length (the robot's life is otherwise endless): an episode ends
        truncated after this many steps and the env starts a new one at once.
    **kwargs
        Passed to :class:`~qlwr.vector_env.TJProVectorEnv` (``arena``, ``preset``,
        ``robot``, ``sensors``, ``rewards``).
    """

    def __init__(self, num_envs: int, max_episode_steps: int = 10_000, **kwargs: Any) -> None:
        if isinstance(max_episode_steps, bool) or not (
            isinstance(max_episode_steps, (int, np.integer)) and max_episode_steps >= 1
        ):
            raise ValueError(
                f"max_episode_steps: expected a positive integer, got {max_episode_steps!r}"
            )
        self.venv = TJProVectorEnv(num_envs=num_envs, max_episode_steps=None, **kwargs)
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        self.max_episode_steps = int(max_episode_steps)
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next :meth:`reset`: sub-env ``i`` gets ``seed + i``."""
        self._seed = None if seed is None else int(seed)
        return [None if seed is None else int(seed) + i for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        """Start every sub-env over (seeded once by :meth:`seed`)."""
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None
        self._steps[:] = 0
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Keep ``actions`` for :meth:`step_wait`."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every robot; reset those whose episode ended, in this same step."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, _, _, info = self.venv.step(self._actions.reshape(self.num_envs))
        self._actions = None
        self._steps += 1
        dones = self._steps >= self.max_episode_steps
        infos: list[dict[str, Any]] = [{"collided": bool(c)} for c in info["collided"]]
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = True
            self.venv.reset_one(int(i))
            obs[i] = self.venv.robots.obs[i]
            self._steps[i] = 0
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Release the vector env."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """No per-env images (render the vector env itself for sub-env 0)."""
        return [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The vector env's attribute, once per selected sub-env."""
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Not supported: the sub-envs share one vector env."""
        raise AttributeError(f"{attr_name}: the sub-envs of TJProSB3VecEnv cannot be set")

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kwargs: Any):
        """Call the vector env's method once per selected sub-env."""
        method = getattr(self.venv, method_name)
        return [method(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No sub-env is wrapped (the episode limit is the adapter's own)."""
        return [False] * len(self._get_indices(indices))


class _Picklable:
    """A VecEnvWrapper that pickles (checkpoints hold the training env): SB3's wrappers
    keep their class's members, which hold a ``mappingproxy``; they are rebuilt."""

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("class_attributes", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.class_attributes = dict(inspect.getmembers(self.__class__))


class _VecMonitor(_Picklable, VecMonitor):
    """SB3's ``VecMonitor`` (episode returns and lengths), picklable."""


class ScaledVecEnv(_Picklable, VecEnvWrapper):
    """Observations divided by the space's upper bounds (float32), so they lie in [0, 1].

    The terminal observations passed in ``info`` are scaled alike. Unscaled, the IR
    inputs would be up to 255 times the switches', and one learning rate could not
    suit the first layer's weights of both.

    Parameters
    ----------
    venv
        A VecEnv with a ``Box`` observation space of finite, positive upper bounds.
    """

    def __init__(self, venv: VecEnv) -> None:
        space = venv.observation_space
        if not isinstance(space, spaces.Box) or not np.all(
            np.isfinite(space.high) & (space.high > 0)
        ):
            raise ValueError(
                f"observation space: expected a Box with finite positive bounds, got {space}"
            )
        self.high = np.asarray(space.high, dtype=np.float32)
        """The bounds the observations are divided by."""
        scaled = spaces.Box(0.0, 1.0, shape=space.shape, dtype=np.float32)
        super().__init__(venv, observation_space=scaled)

    def _scale(self, obs: Any) -> np.ndarray:
        return np.asarray(obs, dtype=np.float32) / self.high

    def reset(self) -> np.ndarray:
        """Reset the wrapped env; scaled observations."""
        return self._scale(self.venv.reset())

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step the wrapped env; scaled observations (terminal ones too)."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            if "terminal_observation" in info:
                info["terminal_observation"] = self._scale(info["terminal_observation"])
        return self._scale(obs), rewards, dones, infos


def training_env(
    num_envs: int, episode_steps: int, preset: Any = "default", arena: str = "arena1"
) -> VecEnv:
    """The deep baselines' training env: ``num_envs`` robots on the native vector env,
    scaled observations, episodes of ``episode_steps`` steps, SB3's episode statistics.

    Parameters
    ----------
    num_envs
        Robots stepped together (an integer >= 1).
    episode_steps
        Steps per episode (a truncation: each robot restarts from a random free pose).
    preset
        Preset name, file or :class:`~qlwr.presets.Preset`.
    arena
        Shipped arena name or arena file.

    Returns
    -------
    VecEnv
        ``VecMonitor(ScaledVecEnv(TJProSB3VecEnv(...)))``, picklable.
    """
    env = TJProSB3VecEnv(num_envs, max_episode_steps=episode_steps, preset=preset, arena=arena)
    return _VecMonitor(ScaledVecEnv(env))
