"""The controller registry: a spec string and a payload dict build the same controller,
for the built-in kinds and for a kind registered from outside the package."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.control import (
    Controller,
    ControllerKind,
    build_controller,
    first_collision_runs,
    get_controller_kind,
    load_controller,
    register_controller_kind,
    start_poses,
)
from qlwr.control.registry import kind_names, unregister_controller_kind
from qlwr.experiments.factory import controller_from_payload


class Spin(Controller):
    """Turns in place, left or right: it never collides."""

    name = "spin"

    def __init__(self, right: bool = False) -> None:
        self.action = 2 if right else 1

    def __call__(self, obs: np.ndarray) -> int:
        return self.action


SPIN = ControllerKind(
    name="spin",
    summary="turning in place",
    build=Spin,
    options=lambda: frozenset({"right"}),
    needs_run=False,
    from_payload=lambda p: {"right": bool(p.get("right", False))},
)


@pytest.fixture
def spin():
    register_controller_kind(SPIN)
    yield SPIN
    unregister_controller_kind("spin")


def test_builtin_kinds_in_order():
    assert kind_names() == (
        "random",
        "forward",
        "table",
        "lwr",
        "kernel",
        "knn",
        "nn",
        "dqn",
        "ppo",
    )
    assert get_controller_kind("dqn").own_runs == "model.zip"


def test_spec_and_payload_build_the_same(spin):
    by_spec = load_controller("spin?right=true")
    by_payload = controller_from_payload({"controller": "spin", "right": True})
    direct = build_controller("spin", right=True)
    assert by_spec.action == by_payload.action == direct.action == 2
    res = first_collision_runs("arena1", by_spec, start_poses("arena1", 2, seed=0), max_steps=50)
    assert res.censored.all()
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['left'\]; accepted: right"):
        load_controller("spin?left=1")
    with pytest.raises(ValueError, match="spin takes no run"):
        load_controller("spin:somewhere")
    with pytest.raises(ValueError, match="already registered"):
        register_controller_kind(SPIN)


def test_payload_and_spec_of_builtin_kinds_agree():
    a = controller_from_payload({"controller": "random", "base_seed": 3})
    b = load_controller("random?seed=3")
    assert a.seed == b.seed == 3
    with pytest.raises(ValueError, match="payload: unknown controller 'telepathy'"):
        controller_from_payload({"controller": "telepathy"})
    with pytest.raises(ValueError, match="needs run_dir"):
        controller_from_payload({"controller": "lwr"})
