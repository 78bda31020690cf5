"""TJ Pro robot geometry, action set and kinematics.

The defaults follow the thesis (3.2): a circular body roughly 17 cm across and a top
speed of about 10 cm/s. One control period of 50 ms at top speed gives the 5 mm
forward step; turning in place with both wheels at top speed in opposite directions
on a 15 cm axle gives an angular speed of ``2 v / axle`` = 1.33 rad/s, i.e. 0.0667 rad
(3.8 degrees) per control period. Backing up runs at the same speed as forward. With
these numbers a robot driving straight reaches the nearest wall in a few hundred
steps, as the thesis' neural-network controller did (4.4).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from enum import IntEnum

import numpy as np

# Indices into the float64 parameter vector that the kernels read.
P_RADIUS = 0
P_FORWARD = 1
P_BACKUP = 2
P_TURN = 3
P_ARC_CURVATURE = 4
P_MOTION_NOISE = 5
P_TURN_NOISE = 6
P_IR_NOISE = 7
P_IR_GAIN = 8
P_IR_MAX = 9
P_IR_INTEGER = 10
P_RAY_LENGTH = 11
P_CONTACT_TOL = 12
P_SCAN_CACHE_M = 13
P_SCAN_CACHE_RAD = 14
N_PARAMS = 15

SPEED_PARAMS = (P_SCAN_CACHE_M, P_SCAN_CACHE_RAD)
"""Entries that set only how fast the kernels run (the IR scan cache's margins): every
reading and result is the same for any value of them."""


def model_params(params: np.ndarray) -> np.ndarray:
    """``params`` without the :data:`SPEED_PARAMS`: the entries results depend on.

    A checkpoint resumes only in a world whose model parameters equal its own; a
    change of the scan cache's margins does not stop it.
    """
    return np.delete(np.asarray(params), SPEED_PARAMS)


class Action(IntEnum):
    """The four discrete actions of the TJ Pro controller (thesis 4.1)."""

    FORWARD = 0
    LEFT = 1
    RIGHT = 2
    BACKUP = 3


N_ACTIONS = len(Action)
ACTION_NAMES: tuple[str, ...] = tuple(a.name.lower() for a in Action)


@dataclass(frozen=True)
class RobotConfig:
    """Physical parameters of the simulated TJ Pro.

    Parameters
    ----------
    radius_m
        Radius of the circular body in metres (thesis: roughly 17 cm diameter).
    top_speed_mps
        Top wheel speed in metres per second (thesis: about 10 cm/s).
    control_period_s
        Seconds between two control decisions; one action lasts one period.
    axle_m
        Distance between the two wheels in metres; sets the turn rate in place.
    forward_m, backup_m, turn_rad
        Step lengths and turn angle per action. ``None`` derives them from the
        speed, period and axle (5 mm, 5 mm and 0.0667 rad with the defaults).
    arc_curvature_per_m
        Wheel bias: forward and backward motion follows an arc of this curvature
        (1/m, positive curves left). 0 is the thesis' straight-line motion.
    motion_noise
        Standard deviation of multiplicative noise on each translation (fraction).
    turn_noise_rad
        Standard deviation of additive noise on each turn and each translation's
        heading, in radians.
    """

    radius_m: float = 0.085
    top_speed_mps: float = 0.10
    control_period_s: float = 0.05
    axle_m: float = 0.15
    forward_m: float | None = None
    backup_m: float | None = None
    turn_rad: float | None = None
    arc_curvature_per_m: float = 0.0
    motion_noise: float = 0.0
    turn_noise_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("radius_m", "top_speed_mps", "control_period_s", "axle_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"RobotConfig.{name}: expected a finite number > 0, got {value!r}")
        for name in ("forward_m", "backup_m", "turn_rad"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise ValueError(
                    f"RobotConfig.{name}: expected a finite number >= 0, got {value!r}"
                )
        for name in ("motion_noise", "turn_noise_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(
                    f"RobotConfig.{name}: expected a finite number >= 0, got {value!r}"
                )
        if not math.isfinite(self.arc_curvature_per_m):
            raise ValueError("RobotConfig.arc_curvature_per_m: expected a finite number")
        if self.forward_step_m > self.radius_m or self.backup_step_m > self.radius_m:
            raise ValueError(
                "RobotConfig: forward_m and backup_m must not exceed radius_m "
                f"({self.radius_m} m); a step longer than the body is no longer one control period"
            )

    @property
    def forward_step_m(self) -> float:
        """Distance moved by one forward action, in metres."""
        if self.forward_m is not None:
            return float(self.forward_m)
        return self.top_speed_mps * self.control_period_s

    @property
    def backup_step_m(self) -> float:
        """Distance moved by one back-up action, in metres."""
        if self.backup_m is not None:
            return float(self.backup_m)
        return self.top_speed_mps * self.control_period_s

    @property
    def turn_step_rad(self) -> float:
        """Rotation of one turn action, in radians."""
        if self.turn_rad is not None:
            return float(self.turn_rad)
        return 2.0 * self.top_speed_mps * self.control_period_s / self.axle_m

    def to_dict(self) -> dict[str, float | None]:
        """Return the parameters as a plain dictionary (for run metadata)."""
        return asdict(self)


def pack_params(robot: RobotConfig, sensors, scan_cache: bool = True) -> np.ndarray:
    """Pack robot and sensor scalars into the float64 vector the kernels read.

    With ``scan_cache=False`` every sensor's candidate list holds every segment and is
    never rebuilt: each step tests every segment against every sensor, the reference
    the scan cache is measured against (the readings are the same).
    """
    p = np.zeros(N_PARAMS, dtype=np.float64)
    p[P_RADIUS] = robot.radius_m
    p[P_FORWARD] = robot.forward_step_m
    p[P_BACKUP] = robot.backup_step_m
    p[P_TURN] = robot.turn_step_rad
    p[P_ARC_CURVATURE] = robot.arc_curvature_per_m
    p[P_MOTION_NOISE] = robot.motion_noise
    p[P_TURN_NOISE] = robot.turn_noise_rad
    p[P_IR_NOISE] = sensors.ir_noise
    p[P_IR_GAIN] = sensors.ir_gain
    p[P_IR_MAX] = sensors.ir_max
    p[P_IR_INTEGER] = 1.0 if sensors.ir_integer else 0.0
    p[P_RAY_LENGTH] = sensors.ray_length_m
    p[P_CONTACT_TOL] = 1e-9
    # The IR scan keeps per-sensor candidate segment lists valid while the sensor moves
    # less than 8 cm and turns less than 16 degrees (see kernels._scan_candidates). The
    # readings do not depend on these margins, only the time does: wider lists cost
    # every step, a rebuild costs the step that needs it. With the default robot's
    # 1 cm steps and their heading noise, 2 cm and 8 degrees rebuilt every other step;
    # 8 cm and 16 degrees train 10% faster and keep the literal robot's rate
    # (BENCHMARKS.md, "Scan-cache margins").
    p[P_SCAN_CACHE_M] = 0.08
    p[P_SCAN_CACHE_RAD] = math.radians(16.0)
    if not scan_cache:
        # No bounding circle is out of reach, and no move or turn (at most pi once
        # wrapped) leaves the lists' validity.
        p[P_SCAN_CACHE_M] = math.inf
        p[P_SCAN_CACHE_RAD] = 4.0
    return p
