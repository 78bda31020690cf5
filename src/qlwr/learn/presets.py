"""Named configurations of the robot, its sensors, the learner and the quantiser.

A preset is a TOML file with up to four tables, each naming fields of one
dataclass; a field a preset leaves out keeps the dataclass default (the thesis'
literal value)::

    description = "..."
    [robot]              # qlwr.sim.robot.RobotConfig
    [sensors]            # qlwr.sim.sensors.SensorConfig (and [[sensors.ir]] fans)
    [qlearning]          # qlwr.learn.qlearning.QLearningConfig
    [qlearning.rewards]  # forward, turn, backup, collision
    [quantizer]          # qlwr.learn.quantize.Quantizer (thresholds, bump)

Two presets ship: ``default``, the configuration the study in
``docs/configuration.md`` settled on and the default of every entry point (the
``qlwr`` commands, the Gymnasium env, the viewer), and ``thesis-literal``, the
thesis' numbers as written. The dataclasses' own defaults are the thesis-literal
values, so Python code that builds a ``RobotConfig()`` gets the thesis' robot.

Besides the dataclasses' own checks, a preset must describe a robot that could
exist: a step no longer than the top speed allows in one control period (and never
longer than the body's radius), a turn in place of at most 90 degrees per action
(a turn primitive lasts ``turn_rad * axle_m / (2 top_speed_mps)`` seconds), every IR
fan narrower than 180 degrees.

The shipped files are the package data of :mod:`qlwr.presets`, which re-exports this
module's API.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from qlwr.learn.qlearning import QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import IRSensor, SensorConfig
from qlwr.sim.world import World

PRESETS_PACKAGE = "qlwr.presets"
"""The package whose data files are the shipped presets (``NAME.toml``)."""

DEFAULT_PRESET = "default"
"""The preset every entry point uses unless told otherwise."""

_SECTIONS = ("description", "robot", "sensors", "qlearning", "quantizer")
_REWARD_KEYS = ("forward", "turn", "backup", "collision")
_QUANTIZER_KEYS = ("thresholds", "bump")
_SENSOR_KEYS = (
    "ir",
    "ray_length_m",
    "ir_gain",
    "ir_max",
    "ir_integer",
    "ir_noise",
    "bump_angles_deg",
)
_TOLERANCE = 1e-9


class PresetError(ValueError):
    """A preset name, file or table is invalid; the message names the file and field."""

    def __init__(self, where: str, field: str, problem: str) -> None:
        self.where = where
        self.field = field
        self.problem = problem
        super().__init__(f"{where}: {field}: {problem}")

    def __reduce__(self):
        return (type(self), (self.where, self.field, self.problem))


@dataclass(frozen=True)
class Preset:
    """A complete configuration of robot, sensors, learner and quantiser.

    Parameters
    ----------
    name
        The shipped name, or the file's stem.
    description
        One paragraph saying what the preset is for.
    robot, sensors, qlearning, quantizer
        The configuration objects.
    source
        Where it was loaded from (``preset default (shipped)`` or a path).
    """

    name: str
    description: str = ""
    robot: RobotConfig = field(default_factory=RobotConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    qlearning: QLearningConfig = field(default_factory=QLearningConfig)
    quantizer: Quantizer = field(default_factory=Quantizer)
    source: str = ""

    def world(self, arena: Any) -> World:
        """The world of this preset's robot and sensors in ``arena``."""
        return World(arena, self.robot, self.sensors)

    def to_dict(self) -> dict[str, Any]:
        """Plain data: ``name`` and every table, as written into ``run.json``."""
        return {
            "name": self.name,
            "description": self.description,
            "robot": self.robot.to_dict(),
            "sensors": self.sensors.to_dict(),
            "qlearning": self.qlearning.to_dict(),
            "quantizer": self.quantizer.to_dict(),
        }

    def to_toml(self) -> str:
        """This preset as a TOML document that :func:`load_preset` reads back."""
        d = self.to_dict()
        lines = [f"description = {_toml_value(self.description)}", "", "[robot]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["robot"].items() if v is not None]
        lines += ["", "[sensors]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in d["sensors"].items() if k != "ir"]
        for s in d["sensors"]["ir"]:
            lines += ["", "[[sensors.ir]]"] + [f"{k} = {_toml_value(v)}" for k, v in s.items()]
        q = d["qlearning"]
        lines += ["", "[qlearning]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in q.items() if k != "rewards"]
        lines += ["", "[qlearning.rewards]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in q["rewards"].items()]
        qz = d["quantizer"]
        lines += ["", "[quantizer]"]
        lines += [f"{k} = {_toml_value(qz[k])}" for k in _QUANTIZER_KEYS]
        return "\n".join(lines) + "\n"


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def list_presets() -> list[str]:
    """Names of the shipped presets, sorted."""
    root = resources.files(PRESETS_PACKAGE)
    return sorted(p.name[: -len(".toml")] for p in root.iterdir() if p.name.endswith(".toml"))


# ------------------------------------------------------------------------ validation
def _check_keys(where: str, section: str, data: Any, allowed: tuple[str, ...]) -> dict:
    if not isinstance(data, dict):
        raise PresetError(where, f"[{section}]", f"expected a table, got {type(data).__name__}")
    unknown = sorted(set(data) - set(allowed))
    if unknown:
        raise PresetError(
            where, f"[{section}] {unknown[0]}", f"unknown key; expected one of {list(allowed)}"
        )
    return data


def _expected_type(tp: Any) -> tuple[type, ...]:
    text = str(tp)
    if text.startswith(("tuple", "Sequence", "list")):
        return (list, tuple)
    if "bool" in text:
        return (bool,)
    if "float" in text:
        return (int, float)
    if "int" in text:
        return (int,)
    if "str" in text:
        return (str,)
    return (list, tuple)


def _typed(where: str, section: str, cls: type, data: dict) -> dict:
    """Check each value's type against the dataclass field it sets."""
    hints = {f.name: f.type for f in dataclasses.fields(cls)}
    out = {}
    for key, value in data.items():
        types = _expected_type(hints[key])
        optional = "None" in str(hints[key])
        ok = isinstance(value, types) and (bool in types or not isinstance(value, bool))
        if not ok:
            names = " or ".join(t.__name__ for t in types) + (" (or omitted)" if optional else "")
            raise PresetError(
                where, f"[{section}] {key}", f"expected {names}, got {type(value).__name__}"
            )
        if isinstance(value, float) and not math.isfinite(value):
            raise PresetError(where, f"[{section}] {key}", f"expected a finite number, got {value}")
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def _build(where: str, section: str, make, *args, **kwargs):
    try:
        return make(*args, **kwargs)
    except (ValueError, TypeError) as exc:
        raise PresetError(where, f"[{section}]", str(exc)) from None


def _plausible(where: str, robot: RobotConfig) -> None:
    """A TJ Pro cannot move further in one control period than its top speed allows."""
    reach = robot.top_speed_mps * robot.control_period_s
    for name, step in (("forward_m", robot.forward_step_m), ("backup_m", robot.backup_step_m)):
        if step > reach * (1 + _TOLERANCE):
            raise PresetError(
                where,
                f"[robot] {name}",
                f"{step:g} m per control period is faster than top_speed_mps x control_period_s "
                f"= {reach:g} m; expected at most that",
            )
    if robot.turn_step_rad > math.pi / 2 * (1 + _TOLERANCE):
        raise PresetError(
            where,
            "[robot] turn_rad",
            f"{robot.turn_step_rad:g} rad per turn action; expected at most pi/2 (90 degrees)",
        )


def preset_from_dict(data: dict[str, Any], name: str, where: str) -> Preset:
    """Validate a parsed preset table and build the :class:`Preset`.

    Raises
    ------
    PresetError
        Naming ``where`` (the file) and the field, on an unknown key, a wrong type or
        an implausible value.
    """
    _check_keys(where, "top level", data, _SECTIONS)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise PresetError(where, "description", "expected a string")
    robot_kw = _typed(
        where,
        "robot",
        RobotConfig,
        _check_keys(
            where,
            "robot",
            data.get("robot", {}),
            tuple(f.name for f in dataclasses.fields(RobotConfig)),
        ),
    )
    robot = _build(where, "robot", RobotConfig, **robot_kw)
    _plausible(where, robot)

    sensors_raw = dict(_check_keys(where, "sensors", data.get("sensors", {}), _SENSOR_KEYS))
    fans = sensors_raw.pop("ir", None)
    sensor_kw = _typed(where, "sensors", SensorConfig, sensors_raw)
    if fans is not None:
        if not isinstance(fans, list) or not fans:
            raise PresetError(where, "[[sensors.ir]]", "expected one or more IR fan tables")
        ir = []
        for i, fan in enumerate(fans):
            sec = f"sensors.ir[{i}]"
            keys = tuple(f.name for f in dataclasses.fields(IRSensor))
            fan_kw = _typed(where, sec, IRSensor, _check_keys(where, sec, fan, keys))
            missing = sorted(set(keys) - set(fan_kw))
            if missing:
                raise PresetError(where, f"[{sec}] {missing[0]}", "missing; every fan needs it")
            ir.append(_build(where, sec, IRSensor, **fan_kw))
        sensor_kw["ir"] = tuple(ir)
    sensors = _build(where, "sensors", SensorConfig, **sensor_kw)

    ql_raw = dict(
        _check_keys(
            where,
            "qlearning",
            data.get("qlearning", {}),
            ("alpha", "gamma", "epsilon", "q_init", "rewards"),
        )
    )
    rewards = _check_keys(where, "qlearning.rewards", ql_raw.pop("rewards", {}), _REWARD_KEYS)
    for key, value in rewards.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise PresetError(where, f"[qlearning.rewards] {key}", "expected a number")
    ql_kw = _typed(where, "qlearning", QLearningConfig, ql_raw)
    qlearning = _build(where, "qlearning", QLearningConfig, rewards=dict(rewards), **ql_kw)

    qz_raw = _check_keys(where, "quantizer", data.get("quantizer", {}), _QUANTIZER_KEYS)
    if "bump" in qz_raw and not isinstance(qz_raw["bump"], str):
        raise PresetError(where, "[quantizer] bump", "expected a string")
    if "thresholds" in qz_raw and not isinstance(qz_raw["thresholds"], list):
        raise PresetError(where, "[quantizer] thresholds", "expected a list of numbers")
    quantizer = _build(
        where,
        "quantizer",
        Quantizer,
        n_ir=sensors.n_ir,
        n_bump=sensors.n_bump,
        ir_max=sensors.ir_max,
        **qz_raw,
    )
    return Preset(name, description, robot, sensors, qlearning, quantizer, where)


def load_preset(name_or_path: str | os.PathLike[str] | Preset | None = None) -> Preset:
    """Load a shipped preset by name, or any preset TOML file by path.

    Parameters
    ----------
    name_or_path
        A shipped name (see :func:`list_presets`), the path of a ``.toml`` file, a
        :class:`Preset` (returned as it is) or ``None`` for :data:`DEFAULT_PRESET`.

    Returns
    -------
    Preset

    Raises
    ------
    PresetError
        An unknown name (the message lists the shipped ones), an unreadable file or
        an invalid table (the message names the file and the field).

    Examples
    --------
    >>> load_preset("thesis-literal").robot.forward_step_m
    0.005
    """
    if isinstance(name_or_path, Preset):
        return name_or_path
    if name_or_path is None:
        name_or_path = DEFAULT_PRESET
    text_name = os.fspath(name_or_path)
    if isinstance(name_or_path, str) and name_or_path in list_presets():
        where = f"preset {name_or_path} (shipped)"
        text = (resources.files(PRESETS_PACKAGE) / f"{name_or_path}.toml").read_text(
            encoding="utf-8"
        )
        name = name_or_path
    else:
        path = Path(text_name)
        if not path.is_file():
            raise PresetError(
                f"preset {text_name!r}",
                "name_or_path",
                "not a shipped preset and no such file; expected one of "
                f"{', '.join(list_presets())} or the path of a .toml preset file",
            )
        where = f"preset file {path}"
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise PresetError(where, "(file)", f"cannot read: {exc}") from None
        name = path.stem
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(where, "TOML syntax", str(exc)) from None
    return preset_from_dict(data, name, where)


def sensors_from_dict(data: dict[str, Any]) -> SensorConfig:
    """Rebuild a :class:`SensorConfig` from its ``to_dict`` output."""
    d = dict(data)
    d["ir"] = tuple(IRSensor(**s) for s in d["ir"])
    d["bump_angles_deg"] = tuple(d["bump_angles_deg"])
    return SensorConfig(**d)


def parts_from_dict(data: dict[str, Any]) -> dict[str, Any]:
    """``robot``, ``sensors``, ``qlearning`` and ``quantizer`` rebuilt from the plain data
    of a ``TrainConfig`` or a :class:`~qlwr.presets.Preset` (``to_dict``)."""
    return {
        "robot": RobotConfig(**data["robot"]),
        "sensors": sensors_from_dict(data["sensors"]),
        "qlearning": QLearningConfig.from_dict(data["qlearning"]),
        "quantizer": Quantizer.from_dict(data["quantizer"]),
    }


def preset_from_record(data: dict[str, Any]) -> Preset:
    """Rebuild a :class:`Preset` from its :meth:`Preset.to_dict` (as in ``run.json``)."""
    return Preset(
        name=data["name"],
        description=data.get("description", ""),
        source="run.json",
        **parts_from_dict(data),
    )


__all__ = [
    "DEFAULT_PRESET",
    "PRESETS_PACKAGE",
    "Preset",
    "PresetError",
    "list_presets",
    "load_preset",
    "parts_from_dict",
    "preset_from_dict",
    "preset_from_record",
    "sensors_from_dict",
]
