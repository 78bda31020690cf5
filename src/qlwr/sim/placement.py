"""The one way to check a pose, put a robot there and read its sensors.

The simulator, the batched simulator, the Gymnasium env, the trainer and the
evaluation all place robots through these functions, so a pose is refused for the
same reasons and with the same message everywhere, and its angle is wrapped the same
way.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from qlwr.sim import kernels as _k
from qlwr.sim.packed import RobotState
from qlwr.sim.world import World


def check_pose(world: World, pose: Any, name: str = "pose") -> np.ndarray:
    """A valid pose as a new ``(3,)`` array, its heading wrapped to ``[-pi, pi)``.

    Parameters
    ----------
    world
        The arena and robot the pose must fit.
    pose
        ``(x_m, y_m, theta_rad)``.
    name
        What the error message calls the pose (``"start_pose"``, ``"poses[3]"``, ...).

    Raises
    ------
    ValueError
        If ``pose`` is not three finite numbers, or the body would overlap a wall or an
        obstacle or lie outside the arena.
    """
    try:
        x, y, theta = (float(v) for v in pose)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}: expected three numbers (x_m, y_m, theta_rad), got {pose!r}"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
        raise ValueError(f"{name}: expected finite x_m, y_m, theta_rad, got ({x}, {y}, {theta})")
    r = world.robot.radius_m
    if not _k._is_free(x, y, r, world.arena.segments):
        raise ValueError(
            f"{name}: ({x:.3f}, {y:.3f}) is not free in arena {world.arena.name}: the body "
            f"(radius {r} m) must lie inside the wall and clear of every obstacle"
        )
    return np.array([x, y, _k._wrap_angle(theta)])


def check_poses(world: World, poses: Any, name: str = "poses") -> np.ndarray:
    """:func:`check_pose` for every row of ``poses`` (one pose is taken as one row).

    Returns
    -------
    ndarray of shape (n, 3)
        A new C-contiguous array of the checked, wrapped poses.
    """
    p = np.asarray(poses, dtype=np.float64)
    if p.shape == (3,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (n, 3), rows x_m, y_m, theta_rad; got {p.shape}")
    out = np.empty_like(p, order="C")
    for m in range(p.shape[0]):
        out[m] = check_pose(world, p[m], f"{name}[{m}]")
    return out


def random_pose(world: World, rng: np.ndarray) -> np.ndarray:
    """A uniformly random free pose drawn from the xoshiro state ``rng``; its heading
    is uniform on ``[-pi, pi)``.

    Raises
    ------
    RuntimeError
        If 100,000 draws found no free position (an arena with no room for the robot).
    """
    pose = np.zeros(3)
    r = world.robot.radius_m
    if not _k._sample_free_pose(rng, world.bounds_array, r, world.arena.segments, pose):
        raise RuntimeError(
            f"arena {world.arena.name}: found no free pose for a robot of radius {r} m"
        )
    return pose


def place(
    world: World,
    robot: RobotState,
    pose: Any = None,
    rng: np.ndarray | None = None,
    name: str = "pose",
) -> None:
    """Put ``robot`` at ``pose``, release its switches and read its IR sensors there.

    Parameters
    ----------
    world
        Arena, robot and sensors.
    robot
        The robot to move (its arrays are written in place).
    pose
        ``(x_m, y_m, theta_rad)``, checked by :func:`check_pose`; ``None`` draws a
        :func:`random_pose` from ``rng``.
    rng
        The xoshiro state a random pose is drawn from (default: ``robot.rng``).
    name
        What an error message calls the pose.

    Notes
    -----
    Sensing draws the IR noise from ``robot.rng``.
    """
    if pose is None:
        robot.pose[:] = random_pose(world, robot.rng if rng is None else rng)
    else:
        robot.pose[:] = check_pose(world, pose, name)
    sense(world, robot)


def sense(world: World, robot: RobotState) -> None:
    """Release the robot's switches and read its IR sensors where it stands."""
    _k.sense_robot(world.arrays, robot)


class Stepper:
    """``action -> collided`` for one robot from Python, fast; see :func:`stepper`.

    Pickles as its world and robot (a compiled entry point does not pickle) and binds
    the entry point again when unpickled, so an env holding one can be copied to a
    worker or saved with a model.
    """

    def __init__(self, world: World, robot: RobotState) -> None:
        self.world = world
        self.robot = robot
        self._bind()

    def _bind(self) -> None:
        self._arrays = self.world.arrays
        sig = (numba.typeof(self._arrays), numba.typeof(self.robot), numba.int64)
        _k.step_robot.compile(sig)
        self._entry = _k.step_robot.overloads[sig].entry_point

    def __call__(self, action: int) -> int:
        return self._entry(self._arrays, self.robot, action)

    def __getstate__(self) -> dict[str, Any]:
        return {"world": self.world, "robot": self.robot}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.world = state["world"]
        self.robot = state["robot"]
        self._bind()


def stepper(world: World, robot: RobotState) -> Stepper:
    """``action -> collided`` for one robot from Python, fast.

    It calls the compiled :func:`~qlwr.sim.kernels.step_robot` for these argument types
    directly: numba's per-call dispatch has to type every array of the two packed
    arguments, which halves the rate of single steps from Python (the env's, the
    viewer's). The result is that of ``step_robot(world.arrays, robot, action)``.
    """
    return Stepper(world, robot)


def sense_all(world: World, robots: RobotState) -> None:
    """:func:`sense` for every robot of a batch, in parallel."""
    _k._sense_batch(world.arrays, robots)


__all__ = ["check_pose", "check_poses", "place", "random_pose", "sense", "sense_all", "stepper"]


def step_all(world: World, robots: RobotState, actions: np.ndarray, collided: np.ndarray) -> None:
    """Step robot ``m`` of a batch by ``actions[m]`` (int64, checked by the caller), in
    parallel; ``collided[m]`` (int64) becomes 1 where it collided, else 0."""
    _k._step_batch(world.arrays, robots, actions, collided)
