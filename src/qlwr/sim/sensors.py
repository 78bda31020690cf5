"""Infrared and bump sensor configuration, and the IR calibration.

IR model (thesis 3.4.2-3.4.3): each sensor is a fan of rays, each ``ray_length_m``
long (2 m, "better too long than too short"). Along every ray the closest hit is
found; its diffuse return is ``reflectivity / d**2`` (inverse square, no specular
term). The sensor reading is ``ir_gain`` times the mean return over the fan's rays
(a ray that hits nothing returns 0), plus optional Gaussian noise, saturated to
``0 .. ir_max`` (an 8-bit ADC) and rounded to an integer count.

Calibration: with ``ir_gain = 2.0`` m^2 a white (reflectivity 1) wall straight in
front of a front sensor reads about 195 at 10 cm, 49 at 20 cm, 12 at 40 cm and 2 at
1 m; the reading saturates at 255 closer than 8.8 cm. Open space reads 0. The
lowest quantisation level of the thesis (0 to 8) therefore means "nothing within
about half a metre". :func:`calibration_table` computes these values from the
geometry, and the tests check them.

The front sensors have 9 rays over a 30 degree fan; the side-looking sensors, the
simulated TJ Pro's addition (thesis 3.2), have a lower angular resolution: 3 rays
over the same fan (thesis Fig. 3-2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

MAX_RAYS = 1_000
"""The most rays of one IR fan (each is cast on every step)."""

LANES = 4
"""The scan tests a segment against the rays of a fan this many at a time (one AVX2
vector of doubles): each fan's rays are padded to a multiple of it with rays of
direction (0, 0), which never hit (see ``qlwr.sim.kernels._fan_scan``)."""

MAX_BUMP_SWITCHES = 16
"""The most bump switches (with ``bump = "each"`` every one doubles the states)."""


@dataclass(frozen=True)
class IRSensor:
    """One infrared emitter/detector pair, modelled as a fan of rays.

    Parameters
    ----------
    name
        Short label, used in observations and plots.
    mount_deg
        Where the sensor sits on the body's rim, as an angle from the heading
        (degrees, counter-clockwise positive).
    direction_deg
        Where the fan points, as an angle from the heading (degrees).
    fov_deg
        Full angular width of the fan (degrees).
    n_rays
        Number of rays in the fan, evenly spread over ``fov_deg``.
    """

    name: str
    mount_deg: float
    direction_deg: float
    fov_deg: float
    n_rays: int

    def __post_init__(self) -> None:
        if isinstance(self.n_rays, bool) or not 1 <= self.n_rays <= MAX_RAYS:
            raise ValueError(
                f"IRSensor {self.name!r}: n_rays must be an integer in [1, {MAX_RAYS:,}], "
                f"got {self.n_rays}"
            )
        if not (0.0 <= self.fov_deg < 180.0):
            raise ValueError(
                f"IRSensor {self.name!r}: fov_deg must be in [0, 180), got {self.fov_deg}"
            )

    def ray_offsets_rad(self) -> np.ndarray:
        """Angles of the rays relative to the sensor direction, in radians."""
        if self.n_rays == 1:
            return np.zeros(1)
        half = math.radians(self.fov_deg) / 2.0
        return np.linspace(-half, half, self.n_rays)


DEFAULT_IR: tuple[IRSensor, ...] = (
    IRSensor("front_left", mount_deg=30.0, direction_deg=20.0, fov_deg=30.0, n_rays=9),
    IRSensor("front_right", mount_deg=-30.0, direction_deg=-20.0, fov_deg=30.0, n_rays=9),
    IRSensor("side_left", mount_deg=90.0, direction_deg=90.0, fov_deg=30.0, n_rays=3),
    IRSensor("side_right", mount_deg=-90.0, direction_deg=-90.0, fov_deg=30.0, n_rays=3),
)

BUMP_NAMES: tuple[str, ...] = ("bump_front_left", "bump_front", "bump_front_right", "bump_back")
BUMP_ANGLES_DEG: tuple[float, ...] = (45.0, 0.0, -45.0, 180.0)
"""Centre angle of each microswitch (3 in front, 1 in back, thesis 3.2). A contact
presses the switch whose centre angle is nearest the direction of the contact."""


@dataclass(frozen=True)
class SensorConfig:
    """The robot's sensor suite.

    Parameters
    ----------
    ir
        The IR sensors, in observation order.
    ray_length_m
        Length of every IR ray, in metres (thesis: 2 m).
    ir_gain
        Calibration constant of the inverse-square return, in m^2 (see module doc).
    ir_max
        Saturation value of the ADC (255 for 8 bits).
    ir_integer
        Round readings to integer ADC counts, as the robot's 8-bit converter does.
    ir_noise
        Standard deviation of additive Gaussian noise on each reading, in counts.
    bump_angles_deg
        Centre angles of the bump microswitches relative to the heading.
    """

    ir: tuple[IRSensor, ...] = DEFAULT_IR
    ray_length_m: float = 2.0
    ir_gain: float = 2.0
    ir_max: float = 255.0
    ir_integer: bool = True
    ir_noise: float = 0.0
    bump_angles_deg: tuple[float, ...] = field(default=BUMP_ANGLES_DEG)

    def __post_init__(self) -> None:
        if not self.ir:
            raise ValueError("SensorConfig.ir: expected at least one IR sensor")
        for name in ("ray_length_m", "ir_gain", "ir_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(
                    f"SensorConfig.{name}: expected a finite number > 0, got {value!r}"
                )
        if not (math.isfinite(self.ir_noise) and self.ir_noise >= 0):
            raise ValueError(f"SensorConfig.ir_noise: expected >= 0, got {self.ir_noise!r}")
        if not 1 <= len(self.bump_angles_deg) <= MAX_BUMP_SWITCHES:
            raise ValueError(
                f"SensorConfig.bump_angles_deg: expected 1 to {MAX_BUMP_SWITCHES} switches, got "
                f"{len(self.bump_angles_deg)}"
            )

    @property
    def n_ir(self) -> int:
        """Number of IR sensors."""
        return len(self.ir)

    @property
    def n_bump(self) -> int:
        """Number of bump microswitches."""
        return len(self.bump_angles_deg)

    @property
    def n_rays(self) -> int:
        """Total number of IR rays cast per step."""
        return sum(s.n_rays for s in self.ir)

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Names of the observation vector's entries: IR readings, then switches."""
        if len(self.bump_angles_deg) == len(BUMP_NAMES):
            bumps = BUMP_NAMES
        else:
            bumps = tuple(f"bump_{i}" for i in range(self.n_bump))
        return tuple(s.name for s in self.ir) + bumps

    def to_dict(self) -> dict:
        """Return the configuration as plain data (for run metadata)."""
        return {
            "ir": [vars(s).copy() for s in self.ir],
            "ray_length_m": self.ray_length_m,
            "ir_gain": self.ir_gain,
            "ir_max": self.ir_max,
            "ir_integer": self.ir_integer,
            "ir_noise": self.ir_noise,
            "bump_angles_deg": list(self.bump_angles_deg),
        }


@dataclass(frozen=True)
class SensorArrays:
    """The sensor geometry as contiguous arrays, in the robot's frame."""

    origin: np.ndarray  # (S, 2) sensor positions on the rim, metres
    direction: np.ndarray  # (S, 2) cos, sin of each sensor's direction
    cone: np.ndarray  # (S, 2) cos, sin of each fan's half-angle (slightly widened)
    ray_start: np.ndarray  # (S + 1,) int64 offsets of each sensor's rays
    ray_dir: np.ndarray  # (R, 2) cos, sin of each ray relative to its sensor direction
    bump_dir: np.ndarray  # (B, 2) cos, sin of each switch's centre angle
    lane_start: np.ndarray  # (S + 1,) int64 offsets of each sensor's lanes (multiples of 4)
    lane_dx: np.ndarray  # (L,) each lane's ray direction, x; padding lanes (0, 0)
    lane_dy: np.ndarray  # (L,) the same, y


def sensor_arrays(sensors: SensorConfig, radius_m: float) -> SensorArrays:
    """Lay out ``sensors`` for a body of ``radius_m`` as kernel arrays."""
    n = sensors.n_ir
    origin = np.empty((n, 2))
    direction = np.empty((n, 2))
    cone = np.empty((n, 2))
    ray_start = np.zeros(n + 1, dtype=np.int64)
    rays = []
    for i, s in enumerate(sensors.ir):
        mount = math.radians(s.mount_deg)
        origin[i] = radius_m * math.cos(mount), radius_m * math.sin(mount)
        d = math.radians(s.direction_deg)
        direction[i] = math.cos(d), math.sin(d)
        # A hair wider than the fan so that rays on its edge are never culled.
        half = math.radians(s.fov_deg) / 2.0 + 1e-6
        cone[i] = math.cos(half), math.sin(half)
        offsets = s.ray_offsets_rad()
        rays.append(np.column_stack([np.cos(offsets), np.sin(offsets)]))
        ray_start[i + 1] = ray_start[i] + s.n_rays
    b = np.radians(np.asarray(sensors.bump_angles_deg, dtype=np.float64))
    lanes = [LANES * -(-s.n_rays // LANES) for s in sensors.ir]
    lane_start = np.concatenate([[0], np.cumsum(lanes)]).astype(np.int64)
    lane_dx = np.zeros(int(lane_start[-1]))
    lane_dy = np.zeros(int(lane_start[-1]))
    for i, r in enumerate(rays):
        lane_dx[lane_start[i] : lane_start[i] + r.shape[0]] = r[:, 0]
        lane_dy[lane_start[i] : lane_start[i] + r.shape[0]] = r[:, 1]
    return SensorArrays(
        origin=np.ascontiguousarray(origin),
        direction=np.ascontiguousarray(direction),
        cone=np.ascontiguousarray(cone),
        ray_start=ray_start,
        ray_dir=np.ascontiguousarray(np.vstack(rays)),
        bump_dir=np.ascontiguousarray(np.column_stack([np.cos(b), np.sin(b)])),
        lane_start=lane_start,
        lane_dx=lane_dx,
        lane_dy=lane_dy,
    )


def wall_reading(sensors: SensorConfig, sensor: IRSensor, distance_m: float) -> float:
    """Reading of ``sensor`` facing a white infinite wall at ``distance_m``, unrounded.

    The wall is perpendicular to the sensor direction; ray ``j`` at offset ``phi_j``
    meets it at ``distance_m / cos(phi_j)``.
    """
    offsets = sensor.ray_offsets_rad()
    d = distance_m / np.cos(offsets)
    ret = np.where(d <= sensors.ray_length_m, 1.0 / d**2, 0.0)
    return float(min(sensors.ir_max, sensors.ir_gain * ret.mean()))


def calibration_table(
    sensors: SensorConfig | None = None, distances_m=(0.05, 0.10, 0.20, 0.40, 1.0, 2.5)
) -> list[tuple[float, float, float]]:
    """Readings of the first (front) and last (side) sensor facing a wall.

    Returns a list of ``(distance_m, front_reading, side_reading)``.
    """
    sensors = sensors or SensorConfig()
    front, side = sensors.ir[0], sensors.ir[-1]
    return [
        (d, wall_reading(sensors, front, d), wall_reading(sensors, side, d)) for d in distances_m
    ]
