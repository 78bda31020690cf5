"""The Gymnasium environment ``qlwr/TJPro-v0``.

One TJ Pro robot in an arena. The observation is the four IR readings (0..255
ADC counts) followed by the four bump microswitches (0 or 1), as float32. The
actions are forward, turn left, turn right and back up. The robot, its sensors and
the rewards come from a preset (:mod:`qlwr.presets`), ``default`` unless told;
``preset="thesis-literal"`` gives the thesis' numbers (4.1): -20 for a collision,
otherwise +5 forward, +2 for a turn, +1 backing up.

As in the thesis the robot lives one long life: a collision is not terminal. Wrap
the env in ``gymnasium.wrappers.TimeLimit`` (or pass ``max_episode_steps`` to
``gymnasium.make``) for episodes of fixed length.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from qlwr.env_setup import check_render_mode, env_parts
from qlwr.learn.rewards import R_COLLISION
from qlwr.sim import place, stepper
from qlwr.sim.arena import Arena
from qlwr.sim.rng import make_state
from qlwr.sim.robot import N_ACTIONS, RobotConfig
from qlwr.sim.sensors import SensorConfig

RESET_OPTIONS = frozenset({"pose"})
"""The keys ``reset(options=...)`` understands."""


class TJProEnv(gym.Env):
    """A TJ Pro robot avoiding collisions in an arena of line-segment walls.

    Parameters
    ----------
    arena
        Shipped arena name, path to an arena TOML file, or an Arena.
    robot, sensors
        Robot and sensor configuration; defaults model the thesis' robot.
    rewards
        Overrides of the preset's rewards by key.
    render_mode
        ``"rgb_array"`` (no display needed) or ``"human"`` (a pygame window).
    preset
        Where ``robot``, ``sensors`` and ``rewards`` default from: a shipped preset
        name, a preset file or a :class:`~qlwr.presets.Preset`; ``None`` is the
        ``default`` preset (``"thesis-literal"`` gives the thesis' numbers).

    Examples
    --------
    >>> import gymnasium as gym, qlwr
    >>> env = gym.make("qlwr/TJPro-v0", arena="arena2")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (8,)
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(
        self,
        arena: str | Arena = "arena1",
        robot: RobotConfig | None = None,
        sensors: SensorConfig | None = None,
        rewards: dict[str, float] | None = None,
        render_mode: str | None = None,
        preset: Any = None,
    ) -> None:
        check_render_mode(render_mode, self.metadata["render_modes"])
        self.preset, self.world, self._rewards, self.observation_space = env_parts(
            arena, robot, sensors, rewards, preset
        )
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.render_mode = render_mode
        # Noise inside the kernels comes from a stream reseeded from np_random on reset.
        self._robot = self.world.new_robot(make_state(0))
        self._step = stepper(self.world, self._robot)
        self._renderer = None
        self._trail: list[tuple[float, float]] = []
        self.collided = False

    @property
    def arena(self) -> Arena:
        """The arena."""
        return self.world.arena

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's pose ``(x_m, y_m, theta_rad)``."""
        return float(self._robot.pose[0]), float(self._robot.pose[1]), float(self._robot.pose[2])

    def _info(self) -> dict[str, Any]:
        return {"pose": self.pose, "collided": self.collided}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start at a random free pose, or at ``options["pose"] = (x, y, theta)``."""
        super().reset(seed=seed)
        self._robot.rng[:] = make_state(int(self.np_random.integers(2**63)))
        unknown = sorted(set(options or {}) - RESET_OPTIONS)
        if unknown:
            raise ValueError(
                f"options: unknown key(s) {unknown}; expected some of {sorted(RESET_OPTIONS)}"
            )
        pose = (options or {}).get("pose")
        if pose is None:
            pose = self.arena.sample_free_poses(self.np_random, 1, self.world.robot.radius_m)[0]
        place(self.world, self._robot, pose, name="options['pose']")
        self.collided = False
        self._trail = [(self._robot.pose[0], self._robot.pose[1])]
        if self.render_mode == "human":
            self.render()
        return self._robot.obs.astype(np.float32), self._info()

    def step(self, action) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply one action; the episode never terminates by itself."""
        # Exactly what Discrete(4).contains accepts (tested against it): Python and
        # NumPy integers and 0-d integer arrays (a bool is a Python int); never a float,
        # which int() would silently truncate.
        integral = isinstance(action, (int, np.integer)) or (
            isinstance(action, np.ndarray)
            and action.shape == ()
            and np.issubdtype(action.dtype, np.integer)
        )
        a = int(action) if integral else -1
        if not 0 <= a < N_ACTIONS:
            raise ValueError(f"action: expected an integer in 0..{N_ACTIONS - 1}, got {action!r}")
        c = self._step(a)
        self.collided = c == 1
        reward = float(self._rewards[R_COLLISION] if c else self._rewards[a])
        if self.render_mode is not None:
            self._trail.append((self._robot.pose[0], self._robot.pose[1]))
            if self.render_mode == "human":
                self.render()
        return self._robot.obs.astype(np.float32), reward, False, False, self._info()

    def ray_segments(self) -> np.ndarray:
        """The latest scan's IR rays as ``(R, 4)`` segments, for drawing."""
        from qlwr.sim.draw import ray_segments

        return ray_segments(
            self.world, self._robot.pose, self._robot.scratch[: self.world.sensors.n_rays]
        )

    def render(self):
        """Draw the arena, robot, rays and trail (see :mod:`qlwr.sim.draw`)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        from qlwr.sim.draw import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.world, window=self.render_mode == "human")
        frame = self._renderer.draw(
            self._robot.pose, self.ray_segments(), self._robot.obs, trail=self._trail[-2000:]
        )
        if self.render_mode == "human":
            self._renderer.present(self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        """Close the window, if any."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def register() -> None:
    """Register ``qlwr/TJPro-v0`` with Gymnasium (idempotent); ``gymnasium.make_vec``
    builds the native :class:`~qlwr.vector_env.TJProVectorEnv` for it."""
    if "qlwr/TJPro-v0" not in gym.registry:
        gym.register(
            id="qlwr/TJPro-v0",
            entry_point="qlwr.env:TJProEnv",
            vector_entry_point="qlwr.vector_env:TJProVectorEnv",
        )
