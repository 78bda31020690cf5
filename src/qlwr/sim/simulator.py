"""Python API over the simulator kernels: one robot, or a batch of robots."""

from __future__ import annotations

import numpy as np

from qlwr.sim import kernels
from qlwr.sim.arena import Arena
from qlwr.sim.placement import check_poses, place, random_pose, sense, sense_all, stepper
from qlwr.sim.rng import make_state, make_states
from qlwr.sim.robot import N_ACTIONS, RobotConfig
from qlwr.sim.sensors import SensorConfig
from qlwr.sim.world import World


def _as_world(arena: Arena | str | World, robot, sensors) -> World:
    if isinstance(arena, World):
        return arena
    return World(arena, robot or RobotConfig(), sensors or SensorConfig())


class Simulator:
    """One TJ Pro robot in an arena.

    Parameters
    ----------
    arena
        An :class:`~qlwr.sim.arena.Arena`, a shipped arena name, a path to an arena
        file, or a prepared :class:`~qlwr.sim.world.World`.
    robot, sensors
        Robot and sensor configuration (defaults: the thesis' TJ Pro).
    seed
        Seed of the generator used for noise and random placement.

    Examples
    --------
    >>> sim = Simulator("arena1", seed=0)
    >>> obs = sim.reset()
    >>> obs, collided = sim.step(0)
    >>> obs.shape
    (8,)
    """

    def __init__(
        self,
        arena: Arena | str | World = "arena1",
        robot: RobotConfig | None = None,
        sensors: SensorConfig | None = None,
        seed: int | None = None,
    ) -> None:
        self.world = _as_world(arena, robot, sensors)
        self.rng_state = make_state(seed)
        self.robot = self.world.new_robot(self.rng_state)
        self._step = stepper(self.world, self.robot)
        self.collided = False
        self.reset()

    @property
    def arena(self) -> Arena:
        """The arena the robot is in."""
        return self.world.arena

    @property
    def scratch(self) -> np.ndarray:
        """The robot's scratch array (layout in :mod:`qlwr.sim.packed`)."""
        return self.robot.scratch

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's pose ``(x_m, y_m, theta_rad)``."""
        p = self.robot.pose
        return float(p[0]), float(p[1]), float(p[2])

    @property
    def observation(self) -> np.ndarray:
        """A copy of the latest observation: IR readings then bump switches."""
        return self.robot.obs.copy()

    def reset(self, pose: tuple[float, float, float] | None = None) -> np.ndarray:
        """Place the robot at ``pose``, or at a random free pose; return the observation."""
        place(self.world, self.robot, pose)
        self.collided = False
        return self.observation

    def place(self, x: float, y: float, theta: float) -> None:
        """Put the robot at ``(x, y)`` heading ``theta``, switches released.

        Raises
        ------
        ValueError
            If the body would overlap a wall or obstacle or lie outside the arena.
        """
        place(self.world, self.robot, (x, y, theta))
        self.collided = False

    def sense(self) -> np.ndarray:
        """Read the IR sensors at the current pose without moving (switches released)."""
        sense(self.world, self.robot)
        return self.observation

    def step(self, action: int) -> tuple[np.ndarray, bool]:
        """Apply ``action`` (see :class:`~qlwr.sim.robot.Action`).

        Returns
        -------
        observation : ndarray
            IR readings then bump switches after the step.
        collided : bool
            Whether the robot hit a wall or obstacle during the step.
        """
        a = int(action)
        if not 0 <= a < N_ACTIONS:
            raise ValueError(f"action: expected an integer in 0..{N_ACTIONS - 1}, got {action!r}")
        self.collided = bool(self._step(a))
        return self.observation, self.collided

    @property
    def ray_t(self) -> np.ndarray:
        """Each ray's hit distance in the latest scan (``inf``: nothing in range)."""
        return self.robot.scratch[: self.world.sensors.n_rays]

    def rays(self) -> np.ndarray:
        """The IR rays of the latest scan as ``(R, 4)`` segments ``x1, y1, x2, y2``.

        Each ray runs from its sensor to its hit point, or to its full length when it
        hits nothing.
        """
        from qlwr.sim.draw import ray_segments

        return ray_segments(self.world, self.robot.pose, self.ray_t)

    def run_random(self, n_steps: int) -> int:
        """Drive with uniformly random actions for ``n_steps``; return the collisions."""
        n = int(n_steps)
        return int(kernels._run_random(self.world.arrays, self.robot, n))


class BatchSimulator:
    """Many independent robots in one arena, stepped by one parallel kernel call.

    Parameters
    ----------
    arena
        Arena, name, path or :class:`~qlwr.sim.world.World`.
    n_robots
        Number of robots.
    robot, sensors
        Robot and sensor configuration.
    seed
        Seed; every robot gets an independent generator spawned from it.
    """

    def __init__(
        self,
        arena: Arena | str | World = "arena1",
        n_robots: int = 64,
        robot: RobotConfig | None = None,
        sensors: SensorConfig | None = None,
        seed: int | None = None,
    ) -> None:
        if n_robots < 1:
            raise ValueError(f"n_robots: expected >= 1, got {n_robots}")
        self.world = _as_world(arena, robot, sensors)
        self.n_robots = int(n_robots)
        self.rng_states = make_states(seed, self.n_robots)
        self.robots = self.world.new_robot(self.rng_states)
        self.collided = np.zeros(self.n_robots, dtype=np.int64)
        self.reset()

    @property
    def poses(self) -> np.ndarray:
        """``(n, 3)`` poses, the kernels' own array."""
        return self.robots.pose

    @property
    def obs(self) -> np.ndarray:
        """``(n, n_obs)`` latest observations, the kernels' own array."""
        return self.robots.obs

    @property
    def scratch(self) -> np.ndarray:
        """``(n, size)`` scratch arrays (layout in :mod:`qlwr.sim.packed`)."""
        return self.robots.scratch

    def reset(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Place every robot at a random free pose (or at ``poses``, shape (n, 3))."""
        if poses is None:
            for m in range(self.n_robots):
                self.robots.pose[m] = random_pose(self.world, self.rng_states[m])
        else:
            checked = check_poses(self.world, poses)
            if checked.shape != (self.n_robots, 3):
                raise ValueError(f"poses: expected shape ({self.n_robots}, 3), got {checked.shape}")
            self.robots.pose[:] = checked
        sense_all(self.world, self.robots)
        self.collided[:] = 0
        return self.obs.copy()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step robot ``m`` by ``actions[m]``; returns ``(obs, collided)`` views."""
        actions = np.ascontiguousarray(actions, dtype=np.int64)
        if actions.shape != (self.n_robots,):
            raise ValueError(f"actions: expected shape ({self.n_robots},), got {actions.shape}")
        if actions.size and (actions.min() < 0 or actions.max() >= N_ACTIONS):
            raise ValueError(f"actions: expected integers in 0..{N_ACTIONS - 1}")
        kernels._step_batch(self.world.arrays, self.robots, actions, self.collided)
        return self.obs, self.collided

    def run_random(self, n_steps: int) -> np.ndarray:
        """Drive every robot with random actions for ``n_steps``; collisions per robot."""
        out = np.zeros(self.n_robots, dtype=np.int64)
        kernels._run_random_batch(self.world.arrays, self.robots, int(n_steps), out)
        return out
