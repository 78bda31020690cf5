"""The TJ Pro simulator: arenas, robot, sensors, kernels and their Python API."""

from qlwr.sim.arena import Arena, ArenaError, list_arenas, load_arena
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
    "SensorConfig",
    "Simulator",
    "World",
    "list_arenas",
    "load_arena",
]
