"""The method registry: a method declared outside the package trains, resumes, loads and
evaluates like the built-in ones, through the trainer and through ``qlwr train``."""

from __future__ import annotations

import json
from dataclasses import dataclass, replace

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.control import first_collision_runs, load_controller, start_poses
from qlwr.learn import QLearner, TrainConfig, Trainer, load_run
from qlwr.learn.methods import (
    CliOption,
    Method,
    get_method,
    method_names,
    methods,
    register_method,
    unregister_method,
)

STEPS = 100_000


@dataclass(frozen=True)
class ToyConfig:
    """Its own exploration rate."""

    epsilon: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon: expected a number in [0, 1], got {self.epsilon!r}")


def toy_learner(config: TrainConfig, world) -> QLearner:
    learning = replace(config.qlearning, epsilon=config.method_config.epsilon)
    return QLearner(world, config.quantizer, learning, config.seed, **config.learner_options())


TOY = Method(
    name="toy-explorer",
    summary="Q-learning at an exploration rate of its own",
    learner=toy_learner,
    config_type=ToyConfig,
    options=(CliOption("--toy-epsilon", "epsilon", float, "its exploration rate"),),
)


@pytest.fixture
def toy():
    register_method(TOY)
    yield TOY
    unregister_method(TOY.name)


def _config(**changes) -> TrainConfig:
    base = {"steps": STEPS, "history_every": 50_000, "checkpoint_every": 50_000}
    return TrainConfig(method="toy-explorer", **{**base, **changes})


def test_builtin_methods_in_order():
    assert method_names() == (
        "qlearning",
        "sarsa-lambda",
        "online-lwr",
        "iterated-vq",
        "dqn",
        "ppo",
    )
    assert method_names(tabular=True) == method_names()[:4]
    assert [m.name for m in methods(tabular=False)] == ["dqn", "ppo"]
    assert get_method("sarsa-lambda").key == "sarsa"


def test_toy_method_trains_resumes_loads_and_evaluates(toy, tmp_path):
    cfg = _config(method_config=ToyConfig(0.3))
    whole = Trainer(cfg, tmp_path / "whole").run()
    Trainer(cfg, tmp_path / "cut").run(until=50_000)
    resumed = Trainer.from_checkpoint(tmp_path / "cut").run()
    np.testing.assert_array_equal(resumed.q, whole.q)
    info = json.loads((tmp_path / "cut" / "run.json").read_text())
    assert info["name"] == "arena1__toy-explorer__seed0"
    assert info["config"]["toy-explorer"] == {"epsilon": 0.3}
    run = load_run(tmp_path / "cut")
    assert run.config == cfg and run.config.method_config == ToyConfig(0.3)
    # It explores at its own rate, not Q-learning's 0.1.
    plain = Trainer(replace(cfg, method="qlearning", method_config=None)).run()
    assert not np.array_equal(plain.q, whole.q)
    world = run.config.world()
    poses = start_poses(world.arena, 4, seed=0)
    for spec in (f"table:{tmp_path / 'cut'}", f"lwr:{tmp_path / 'cut'}?power=2"):
        res = first_collision_runs(world, load_controller(spec), poses, max_steps=2_000)
        assert (res.steps > 0).all()


def test_toy_method_through_the_command_line(toy, tmp_path, capsys):
    out = tmp_path / "cli"
    args = ["train", "--out", str(out), "--steps", "100k", "--history-every", "50k"]
    args += ["--checkpoint-every", "50k", "--quiet", "--method", "toy-explorer"]
    assert main([*args, "--toy-epsilon", "0.3"]) == 0
    cli = load_run(out)
    assert cli.config.method_config == ToyConfig(0.3)
    base = {"steps": STEPS, "history_every": 50_000, "checkpoint_every": 50_000}
    same = TrainConfig.from_preset(
        "default", method="toy-explorer", method_config=ToyConfig(0.3), **base
    )
    assert cli.config == same
    np.testing.assert_array_equal(cli.q, Trainer(same).run().q)
    assert main([*args, "--toy-epsilon", "2", "--out", str(tmp_path / "bad")]) == 2
    assert "--toy-epsilon: expected a number in [0, 1], got 2.0" in capsys.readouterr().err
    assert main(["train", "--out", str(tmp_path / "x"), "--toy-epsilon", "0.3"]) == 2
    assert "--toy-epsilon: only applies with --method toy-explorer" in capsys.readouterr().err


def test_registry_refuses_clashes(toy):
    with pytest.raises(ValueError, match="already registered"):
        register_method(TOY)
    clash = replace(TOY, name="toy-two")
    with pytest.raises(ValueError, match=r"\['--toy-epsilon'\] already belong"):
        register_method(clash)
    with pytest.raises(ValueError, match="unknown method 'nope'; expected one of qlearning"):
        get_method("nope")
    with pytest.raises(ValueError, match="takes no parameters"):
        TrainConfig(method="qlearning", method_config=ToyConfig())
    with pytest.raises(ValueError, match="expected a ToyConfig for method 'toy-explorer'"):
        TrainConfig(method="toy-explorer", method_config=object())
