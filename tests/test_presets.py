"""Tests of qlwr.presets: the shipped presets, the file format and its errors."""

from __future__ import annotations

import pickle
from pathlib import Path

import gymnasium as gym
import pytest

import qlwr  # noqa: F401 - registers the env
from qlwr.cli import main
from qlwr.learn.qlearning import QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.learn.trainer import TrainConfig
from qlwr.presets import DEFAULT_PRESET, PresetError, list_presets, load_preset
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import SensorConfig

LITERAL = load_preset("thesis-literal")


def write(tmp_path: Path, text: str, name: str = "p.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_shipped_presets():
    assert {"default", "thesis-literal"} <= set(list_presets())
    assert load_preset().name == DEFAULT_PRESET == "default"
    # The dataclasses' own defaults are the thesis' numbers, and so is the literal preset.
    assert LITERAL.robot == RobotConfig() and LITERAL.sensors == SensorConfig()
    assert LITERAL.qlearning == QLearningConfig() and LITERAL.quantizer == Quantizer()
    assert LITERAL.robot.forward_step_m == pytest.approx(0.005)
    default = load_preset("default")
    assert default.to_dict() != LITERAL.to_dict()
    assert default.description and LITERAL.description


@pytest.mark.parametrize("name", ["default", "thesis-literal"])
def test_front_fans_of_the_default_see_straight_ahead(name):
    fans = [s for s in load_preset(name).sensors.ir if s.name.startswith("front")]
    blind = [abs(s.direction_deg) - s.fov_deg / 2 > 0 for s in fans]
    # The literal fans (at +-20 degrees, 30 wide) leave a 10-degree cone unseen.
    assert all(blind) if name == "thesis-literal" else not any(blind)


@pytest.mark.parametrize("name", ["default", "thesis-literal"])
def test_toml_round_trip(tmp_path, name):
    p = load_preset(name)
    again = load_preset(write(tmp_path, p.to_toml()))
    assert again.to_dict() == {**p.to_dict(), "name": "p"}


def test_train_config_and_env_take_the_preset():
    cfg = TrainConfig.from_preset("thesis-literal", steps=100_000)
    assert cfg.robot == LITERAL.robot and cfg.to_dict()["preset"] == "thesis-literal"
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    default = load_preset()
    env = gym.make("qlwr/TJPro-v0")
    assert env.unwrapped.world.robot == default.robot
    lit = gym.make("qlwr/TJPro-v0", preset="thesis-literal").unwrapped
    assert lit.world.robot == LITERAL.robot and lit.world.sensors == LITERAL.sensors
    assert lit._rewards.tolist() == [5.0, 2.0, 2.0, 1.0, -20.0]


BAD = [
    ("[robot]\nradius = 0.1\n", r"\[robot\] radius: unknown key"),
    ("[robt]\n", r"top level\] robt: unknown key"),
    ('[robot]\nradius_m = "big"\n', r"\[robot\] radius_m: expected int or float, got str"),
    ("[robot]\nmotion_noise = true\n", r"\[robot\] motion_noise: expected int or float"),
    ("[robot]\nforward_m = 0.02\n", r"\[robot\] forward_m: 0.02 m per control period is faster"),
    ("[robot]\nturn_rad = 2.0\n", r"\[robot\] turn_rad: .*at most pi/2"),
    ("[robot]\nradius_m = -1.0\n", r"\[robot\]: RobotConfig.radius_m: expected a finite number"),
    (
        '[[sensors.ir]]\nname = "a"\nmount_deg = 0.0\ndirection_deg = 0.0\nfov_deg = 190.0\n'
        "n_rays = 3\n",
        r"\[sensors.ir\[0\]\]: IRSensor 'a': fov_deg must be in \[0, 180\)",
    ),
    ('[[sensors.ir]]\nname = "a"\n', r"\[sensors.ir\[0\]\] direction_deg: missing"),
    ("[qlearning]\ngamma = 1.5\n", r"\[qlearning\]: QLearningConfig.gamma: expected a number"),
    ("[qlearning.rewards]\nspin = 1.0\n", r"\[qlearning.rewards\] spin: unknown key"),
    ('[quantizer]\nbump = "some"\n', r"\[quantizer\]: Quantizer.bump"),
    ("[quantizer]\nthresholds = 8\n", r"\[quantizer\] thresholds: expected a list"),
    ("description = 3\n", r"description: expected a string"),
    ("[robot\n", r"TOML syntax"),
]


@pytest.mark.parametrize(("text", "match"), BAD)
def test_bad_preset_files_name_the_file_and_field(tmp_path, text, match):
    path = write(tmp_path, text)
    with pytest.raises(PresetError, match=match) as info:
        load_preset(path)
    assert str(path) in str(info.value)


def test_unknown_name_lists_the_shipped_presets():
    with pytest.raises(PresetError, match="thesis-literal") as info:
        load_preset("thesis-literall")
    assert "default" in str(info.value) and "thesis-literall" in str(info.value)


def test_preset_error_survives_pickling():
    err = PresetError("preset file x.toml", "[robot] radius", "unknown key")
    again = pickle.loads(pickle.dumps(err))
    assert type(again) is PresetError and str(again) == str(err) and again.field == err.field


def test_cli_refuses_a_bad_preset_before_any_work(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--preset", "nope", "--steps", "100k", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "thesis-literal" in err
    assert not out.exists()
    assert main(["reproduce", "--quick", "--preset", "nope", "--out", str(out)]) == 2
    assert not out.exists()


def test_evaluate_refuses_a_bad_preset_before_any_work(tmp_path, capsys):
    exp = tmp_path / "exp.toml"
    exp.write_text('[protocol]\npreset = "nope"\ntrain_steps = 100000\n')
    out = tmp_path / "out"
    assert main(["evaluate", str(exp), "--out", str(out)]) == 2
    assert "thesis-literal" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: Quantizer(thresholds=tuple(range(1, 200)), ir_max=255.0), "make 3,200,000,000"),
        (lambda: Quantizer(n_bump=12, bump="each", thresholds=(8, 30, 100, 200)), "4096 bump"),
        (lambda: QLearningConfig(rewards={"forward": 1e308}), "max |r| / (1 - gamma) = inf"),
        (lambda: QLearningConfig(gamma=0.9, rewards={"collision": -2e14}), "= 2e+15"),
        (lambda: QLearningConfig(gamma=1.0, rewards={"forward": 5e3}), "with gamma = 1"),
        (lambda: QLearningConfig(q_init=1e308), "q_init: expected a number in [-1e+15, 1e+15]"),
        (lambda: TrainConfig(coverage_cell_m=1e-6), "coverage_cell_m: expected 0 (off) or"),
        (lambda: TrainConfig(collision_cap=10**12), "collision_cap: expected an integer in [0,"),
        (lambda: TrainConfig(sample_cap=10**12), "sample_cap: expected an integer in [0, 5,0"),
    ],
)
def test_values_that_size_memory_are_bounded(build, message):
    with pytest.raises(ValueError) as info:
        build()
    assert message in str(info.value), str(info.value)


def test_sensor_and_episode_counts_are_bounded():
    from qlwr.learn.iterated_vq import IteratedVQConfig
    from qlwr.sim.sensors import IRSensor, SensorConfig

    with pytest.raises(ValueError, match=r"n_rays must be an integer in \[1, 1,000\]"):
        IRSensor("front", 0.0, 0.0, 30.0, 100_000_000)
    with pytest.raises(ValueError, match="expected 1 to 16 switches, got 40"):
        SensorConfig(bump_angles_deg=tuple(float(a) for a in range(40)))
    with pytest.raises(ValueError, match="episodes: expected an integer <= 1,000"):
        IteratedVQConfig(episodes=100_000)
    # The shipped presets and the defaults stay well inside every bound.
    for name in ("default", "thesis-literal"):
        TrainConfig.from_preset(name, coverage_cell_m=0.01, collision_cap=5_000_000)
