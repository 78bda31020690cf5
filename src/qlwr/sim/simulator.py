"""Python API over the simulator kernels: one robot, or a batch of robots."""

from __future__ import annotations

import math

import numpy as np

from qlwr.sim import kernels as K
from qlwr.sim.arena import Arena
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
        self._args = self.world.kernel_args()
        self.rng_state = make_state(seed)
        self.pose_array = np.zeros(3)
        self.obs_array = np.zeros(self.world.n_obs)
        self._scan_args = self.world.scan_args()
        self.scratch = self.world.new_scratch()
        self.collided = False
        self.reset()

    @property
    def arena(self) -> Arena:
        """The arena the robot is in."""
        return self.world.arena

    @property
    def pose(self) -> tuple[float, float, float]:
        """The robot's pose ``(x_m, y_m, theta_rad)``."""
        return float(self.pose_array[0]), float(self.pose_array[1]), float(self.pose_array[2])

    @property
    def observation(self) -> np.ndarray:
        """A copy of the latest observation: IR readings then bump switches."""
        return self.obs_array.copy()

    def reset(self, pose: tuple[float, float, float] | None = None) -> np.ndarray:
        """Place the robot at ``pose``, or at a random free pose; return the observation."""
        if pose is None:
            ok = K._sample_free_pose(
                self.rng_state,
                self.world.bounds_array,
                self.world.robot.radius_m,
                self.arena.segments,
                self.pose_array,
            )
            if not ok:
                raise RuntimeError(f"arena {self.arena.name}: found no free pose to start from")
        else:
            self.place(*pose)
        self.obs_array[:] = 0.0
        self.collided = False
        self.sense()
        return self.observation

    def place(self, x: float, y: float, theta: float) -> None:
        """Put the robot at ``(x, y)`` heading ``theta``.

        Raises
        ------
        ValueError
            If the body would overlap a wall or obstacle or lie outside the arena.
        """
        values = (float(x), float(y), float(theta))
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"pose: expected finite x, y, theta, got {values}")
        if not K._is_free(values[0], values[1], self.world.robot.radius_m, self.arena.segments):
            raise ValueError(
                f"pose: ({values[0]:.3f}, {values[1]:.3f}) is not free in arena "
                f"{self.arena.name}: the body (radius {self.world.robot.radius_m} m) must lie "
                "inside the wall and clear of every obstacle"
            )
        self.pose_array[:] = values[0], values[1], K._wrap_angle(values[2])
        self.sense()

    def sense(self) -> np.ndarray:
        """Read the IR sensors at the current pose without moving."""
        K._ir_scan(
            self.pose_array[0],
            self.pose_array[1],
            self.pose_array[2],
            *self._scan_args,
            self.rng_state,
            self.obs_array,
            self.scratch,
        )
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
        c = K._step(
            self.pose_array,
            a,
            *self._args,
            self.rng_state,
            self.obs_array,
            self.scratch,
        )
        self.collided = bool(c)
        return self.observation, self.collided

    @property
    def ray_t(self) -> np.ndarray:
        """Each ray's hit distance in the latest scan (``inf``: nothing in range)."""
        return self.scratch[: self.world.sensors.n_rays]

    def rays(self) -> np.ndarray:
        """The IR rays of the latest scan as ``(R, 4)`` segments ``x1, y1, x2, y2``.

        Each ray runs from its sensor to its hit point, or to its full length when it
        hits nothing.
        """
        from qlwr.sim.draw import ray_segments

        return ray_segments(self.world, self.pose_array, self.ray_t)

    def run_random(self, n_steps: int) -> int:
        """Drive with uniformly random actions for ``n_steps``; return the collisions."""
        n = int(n_steps)
        return int(
            K._run_random(
                self.pose_array, n, *self._args, self.rng_state, self.obs_array, self.scratch
            )
        )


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
        self._args = self.world.kernel_args()
        self.n_robots = int(n_robots)
        self.rng_states = make_states(seed, self.n_robots)
        self.poses = np.zeros((self.n_robots, 3))
        self.obs = np.zeros((self.n_robots, self.world.n_obs))
        self.collided = np.zeros(self.n_robots, dtype=np.int64)
        self.scratch = self.world.new_scratch(self.n_robots)
        self.reset()

    def reset(self, poses: np.ndarray | None = None) -> np.ndarray:
        """Place every robot at a random free pose (or at ``poses``, shape (n, 3))."""
        r = self.world.robot.radius_m
        seg = self.world.arena.segments
        if poses is None:
            for m in range(self.n_robots):
                if not K._sample_free_pose(
                    self.rng_states[m], self.world.bounds_array, r, seg, self.poses[m]
                ):
                    raise RuntimeError("found no free pose to start from")
        else:
            poses = np.asarray(poses, dtype=np.float64)
            if poses.shape != (self.n_robots, 3):
                raise ValueError(f"poses: expected shape ({self.n_robots}, 3), got {poses.shape}")
            for m, (x, y, _) in enumerate(poses):
                if not K._is_free(x, y, r, seg):
                    raise ValueError(f"poses[{m}]: ({x:.3f}, {y:.3f}) is not free")
            self.poses[:] = poses
        K._sense_batch(self.poses, *self.world.scan_args(), self.rng_states, self.obs, self.scratch)
        self.collided[:] = 0
        return self.obs.copy()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step robot ``m`` by ``actions[m]``; returns ``(obs, collided)`` views."""
        actions = np.ascontiguousarray(actions, dtype=np.int64)
        if actions.shape != (self.n_robots,):
            raise ValueError(f"actions: expected shape ({self.n_robots},), got {actions.shape}")
        if actions.size and (actions.min() < 0 or actions.max() >= N_ACTIONS):
            raise ValueError(f"actions: expected integers in 0..{N_ACTIONS - 1}")
        K._step_batch(
            self.poses, actions, *self._args, self.rng_states, self.obs, self.scratch,
            self.collided,
        )  # fmt: skip
        return self.obs, self.collided

    def run_random(self, n_steps: int) -> np.ndarray:
        """Drive every robot with random actions for ``n_steps``; collisions per robot."""
        out = np.zeros(self.n_robots, dtype=np.int64)
        K._run_random_batch(
            self.poses, int(n_steps), *self._args, self.rng_states, self.obs, self.scratch, out
        )
        return out
