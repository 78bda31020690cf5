"""What the single and the vector Gymnasium env build alike from their options.

Both take an arena, optional robot and sensor settings, reward overrides and a preset,
and both refuse an unknown ``render_mode`` before any work; :func:`env_parts` is that
shared part, so the two cannot drift apart.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from gymnasium import spaces

from qlwr.learn.rewards import reward_vector
from qlwr.sim.arena import Arena
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import SensorConfig
from qlwr.sim.world import World


class EnvParts(NamedTuple):
    """An env's preset, world, reward vector and one robot's observation space."""

    preset: Any
    world: World
    rewards: np.ndarray
    observation_space: spaces.Box


def check_render_mode(render_mode: str | None, modes: list[str]) -> None:
    """Refuse a ``render_mode`` that is neither ``None`` nor one of ``modes``."""
    if render_mode is not None and render_mode not in modes:
        raise ValueError(f"render_mode: expected one of {modes}, got {render_mode!r}")


def env_parts(
    arena: str | Arena,
    robot: RobotConfig | None,
    sensors: SensorConfig | None,
    rewards: dict[str, float] | None,
    preset: Any,
) -> EnvParts:
    """Build what an env steps: ``preset``'s robot and sensors unless given, its rewards
    updated by ``rewards``, and the observation space (IR readings up to the sensors'
    saturation, then the bump switches as 0 or 1).

    Raises
    ------
    ValueError
        For an unknown preset or arena, or invalid settings.
    """
    from qlwr.presets import load_preset

    p = load_preset(preset)
    world = World(arena, robot or p.robot, sensors or p.sensors)
    reward = reward_vector({**p.qlearning.rewards, **(rewards or {})})
    s = world.sensors
    high = np.concatenate([np.full(s.n_ir, s.ir_max), np.ones(s.n_bump)]).astype(np.float32)
    return EnvParts(p, world, reward, spaces.Box(0.0, high, dtype=np.float32))
