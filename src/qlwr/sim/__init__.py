"""The TJ Pro simulator: arenas, robot, sensors, kernels and their Python API.

Code outside this package uses only the names exported here: :class:`World` and its
packed :class:`WorldArrays`, :class:`RobotState`, the placement functions
(:func:`check_pose`, :func:`place`, :func:`random_pose`, :func:`sense`) and, inside
other numba kernels, :func:`step_robot`, :func:`sense_robot` and :func:`robot_at`.
"""

from qlwr.sim.arena import Arena, ArenaError, list_arenas, load_arena
from qlwr.sim.kernels import sense_robot, step_robot
from qlwr.sim.packed import RobotState, WorldArrays, robot_at
from qlwr.sim.placement import (
    check_pose,
    check_poses,
    place,
    random_pose,
    sense,
    sense_all,
    step_all,
    stepper,
)
from qlwr.sim.robot import ACTION_NAMES, N_ACTIONS, Action, RobotConfig
from qlwr.sim.sensors import IRSensor, SensorConfig
from qlwr.sim.simulator import BatchSimulator, Simulator
from qlwr.sim.world import World

__all__ = [
    "ACTION_NAMES",
    "N_ACTIONS",
    "Action",
    "Arena",
    "ArenaError",
    "BatchSimulator",
    "IRSensor",
    "RobotConfig",
    "RobotState",
    "SensorConfig",
    "Simulator",
    "World",
    "WorldArrays",
    "check_pose",
    "check_poses",
    "list_arenas",
    "load_arena",
    "place",
    "random_pose",
    "robot_at",
    "sense",
    "sense_all",
    "sense_robot",
    "step_all",
    "step_robot",
    "stepper",
]
