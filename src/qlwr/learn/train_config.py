"""The parameters of a training run (``TrainConfig``), saved in ``run.json`` and checkpoints.

The learning method is a name in the method registry (:mod:`qlwr.learn.methods`)
and one typed configuration of that method; ``to_dict`` keeps the method's
parameters under its key (``"sarsa"``, ``"online"``, ``"vq"``), so run folders of
every method read back as they were written.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qlwr.learn.methods.registry import Method, get_method, method_names
from qlwr.learn.presets import load_preset, parts_from_dict, sensors_from_dict
from qlwr.learn.qlearning import QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import SensorConfig
from qlwr.sim.world import World

MIN_COVERAGE_CELL_M = 0.01
"""The smallest coverage cell: a 20 m arena (the largest) then has 4 M cells."""

MAX_CAP = 5_000_000
"""The most collisions or sampled observations a run keeps (some 100-200 MB)."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run (saved in ``run.json``)."""

    arena: str = "arena1"
    """Shipped arena name or path to an arena file."""
    steps: int = 650_000_000
    """Total steps (= Q-updates) of the run; the thesis did 650 million."""
    seed: int = 0
    """Seed of all random streams (exploration, noise, start pose, samples)."""
    qlearning: QLearningConfig = field(default_factory=QLearningConfig)
    """Learning rate, discount, exploration, rewards, initial Q."""
    quantizer: Quantizer = field(default_factory=Quantizer)
    """Maps observations to Q-table states."""
    robot: RobotConfig = field(default_factory=RobotConfig)
    """Robot body and kinematics."""
    sensors: SensorConfig = field(default_factory=SensorConfig)
    """IR and bump sensors."""
    history_every: int = 50_000
    """Steps between history rows and Q-table saves (the thesis: 50,000)."""
    n_average: int = 10
    """Number of last saved Q-tables averaged into the representative table."""
    checkpoint_every: int = 10_000_000
    """Steps between checkpoints; a multiple of ``history_every``."""
    coverage_cell_m: float = 0.05
    """Cell size of the coverage grid in metres; 0 turns it off."""
    collision_cap: int = 100_000
    """How many of the latest collision positions to keep; 0 keeps none."""
    sample_cap: int = 0
    """Size of the reservoir sample of observations for Lloyd iterations; 0: none."""
    start_pose: tuple[float, float, float] | None = None
    """Start pose ``(x_m, y_m, theta_rad)``; ``None`` draws a random free pose."""
    preset: str = ""
    """Name of the preset the robot, sensors, learner and quantiser came from (a
    label in ``run.json``; the configuration itself is in the other fields)."""
    method: str = "qlearning"
    """How the table is learned: a tabular method of the registry
    (:func:`qlwr.learn.methods.method_names`)."""
    method_config: Any = None
    """The method's parameters, an instance of its ``config_type`` (for
    ``sarsa-lambda`` a :class:`~qlwr.learn.sarsa.SarsaConfig`); ``None`` gives its
    defaults, and stays ``None`` for a method without parameters."""

    @classmethod
    def from_preset(cls, preset: Any = None, **changes: Any) -> TrainConfig:
        """A configuration with ``preset``'s robot, sensors, learner and quantiser.

        Parameters
        ----------
        preset
            A :class:`~qlwr.presets.Preset`, a shipped name or a path; ``None`` is
            the default preset.
        **changes
            Any other field (``arena``, ``steps``, ``seed``, ...).
        """
        p = load_preset(preset)
        parts = {"robot": p.robot, "sensors": p.sensors, "qlearning": p.qlearning}
        return cls(quantizer=p.quantizer, preset=p.name, **parts, **changes)

    def __post_init__(self) -> None:
        spec = self.method_spec
        for name in ("steps", "history_every", "n_average", "checkpoint_every"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < (0 if name == "steps" else 1):
                raise ValueError(f"TrainConfig.{name}: expected a positive integer, got {v!r}")
        if self.checkpoint_every % self.history_every:
            raise ValueError(
                f"TrainConfig.checkpoint_every: expected a multiple of history_every "
                f"({self.history_every}), got {self.checkpoint_every}"
            )
        cell = self.coverage_cell_m
        if not (math.isfinite(cell) and (cell == 0 or MIN_COVERAGE_CELL_M <= cell)):
            raise ValueError(
                f"TrainConfig.coverage_cell_m: expected 0 (off) or a number >= "
                f"{MIN_COVERAGE_CELL_M} m, got {cell!r}"
            )
        for name in ("collision_cap", "sample_cap"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= MAX_CAP:
                raise ValueError(
                    f"TrainConfig.{name}: expected an integer in [0, {MAX_CAP:,}], got {v!r}"
                )
        if self.start_pose is not None:
            object.__setattr__(self, "start_pose", tuple(float(v) for v in self.start_pose))
        object.__setattr__(self, "method_config", _method_config(spec, self.method_config))
        spec.check(self)

    @property
    def method_spec(self) -> Method:
        """The registry's record of :attr:`method`.

        Raises
        ------
        ValueError
            If no tabular method of that name is registered.
        """
        try:
            spec = get_method(self.method)
        except ValueError:
            spec = None
        if spec is None or not spec.tabular:
            raise ValueError(
                f"TrainConfig.method: unknown method {self.method!r}; expected one of "
                f"{', '.join(method_names(tabular=True))}"
            )
        return spec

    @property
    def run_name(self) -> str:
        """Folder name of the run, ``<arena>__<method>__seed<seed>`` (the method part as
        the method labels it: online LWR in its target mode is ``online-lwr-target``)."""
        return f"{Path(self.arena).stem}__{self.method_spec.label(self)}__seed{self.seed}"

    def world(self) -> World:
        """The world the run trains in."""
        return World(self.arena, self.robot, self.sensors)

    def learner_options(self) -> dict[str, Any]:
        """The keyword arguments every learner takes from the run: ``start_pose``,
        ``coverage_cell_m``, ``collision_cap`` and ``sample_cap``."""
        return {
            "start_pose": self.start_pose,
            "coverage_cell_m": self.coverage_cell_m,
            "collision_cap": self.collision_cap,
            "sample_cap": self.sample_cap,
        }

    def new_learner(self, world: World) -> Any:
        """The learner of :attr:`method` for this run, placed at its start pose."""
        return self.method_spec.learner(self, world)  # type: ignore[misc]

    def to_dict(self) -> dict[str, Any]:
        """Every parameter as plain JSON-ready data (the method's parameters under its
        key, and only for a method that has them)."""
        spec = self.method_spec
        mine = {} if self.method_config is None else {spec.key: asdict(self.method_config)}
        return {
            "arena": self.arena,
            "steps": int(self.steps),
            "seed": int(self.seed),
            "qlearning": self.qlearning.to_dict(),
            "quantizer": self.quantizer.to_dict(),
            "robot": self.robot.to_dict(),
            "sensors": self.sensors.to_dict(),
            "history_every": int(self.history_every),
            "n_average": int(self.n_average),
            "checkpoint_every": int(self.checkpoint_every),
            "coverage_cell_m": float(self.coverage_cell_m),
            "collision_cap": int(self.collision_cap),
            "sample_cap": int(self.sample_cap),
            "start_pose": None if self.start_pose is None else list(self.start_pose),
            "preset": self.preset,
            "method": self.method,
            **mine,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Rebuild from :meth:`to_dict` output (a run without ``method`` is Q-learning)."""
        d = dict(data)
        method = d.get("method", "qlearning")
        key = get_method(method).key
        own = d.pop(key, None) if key not in _FIELDS else None
        d["method_config"] = own
        return cls(**{**d, **parts_from_dict(d)})


_FIELDS = frozenset(f.name for f in fields(TrainConfig))


def _method_config(spec: Method, given: Any) -> Any:
    """``given`` checked to be the method's configuration; its defaults for ``None``, and
    a mapping of its fields built into one."""
    kind = spec.config_type
    if kind is None:
        if given is not None:
            raise ValueError(
                f"TrainConfig.method_config: method {spec.name!r} takes no parameters, "
                f"got {given!r}"
            )
        return None
    if given is None:
        return kind()
    if isinstance(given, dict):
        try:
            return kind(**given)
        except TypeError as exc:
            raise ValueError(f"TrainConfig.method_config: {exc}") from None
    if not (is_dataclass(given) and isinstance(given, kind)):
        raise ValueError(
            f"TrainConfig.method_config: expected a {kind.__name__} for method "
            f"{spec.name!r}, got {type(given).__name__}"
        )
    return given


__all__ = ["MAX_CAP", "MIN_COVERAGE_CELL_M", "TrainConfig", "parts_from_dict", "sensors_from_dict"]
