"""Online LWR (thesis 6.2): the fused kernel against its Python twin, refits, resume."""

from __future__ import annotations

import json

import numpy as np
import pytest

from qlwr.extended.online_lwr import OnlineLWRConfig, OnlineLWRLearner
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim import World

from reference import learn as ref

ARENA1 = World("arena1")
CFG = QLearningConfig()


def online(seed=0, k=400, mode="control", cfg=CFG) -> OnlineLWRLearner:
    return OnlineLWRLearner(ARENA1, Quantizer(), cfg, seed, OnlineLWRConfig(k, mode))


@pytest.mark.parametrize("mode", ["control", "target"])
def test_kernel_matches_python_loop(mode):
    lrn = online(seed=2, k=400, mode=mode)
    lrn.run(1500)
    want = ref.train_online_lwr(ARENA1, Quantizer(), CFG, 2, 1500, 400, mode)
    assert lrn.n_refits == 3
    np.testing.assert_array_equal(lrn.q, want["q"])
    np.testing.assert_array_equal(lrn.pose, want["pose"])
    np.testing.assert_array_equal(lrn.rng, want["rng"])
    np.testing.assert_array_equal(lrn.visits, want["visits"])


def test_before_the_first_refit_it_is_q_learning_and_after_it_is_not():
    a, b = online(seed=1, k=2000), QLearner(ARENA1, Quantizer(), CFG, 1)
    a.run(2000)
    b.run(2000)
    np.testing.assert_array_equal(a.q, b.q)
    a.run(3000)
    b.run(3000)
    assert a.n_refits == 2 and not np.array_equal(a.q, b.q)  # at steps 2000 and 4000


def test_chunking_and_resume_change_nothing():
    whole = online(seed=3, k=500)
    whole.run(3000)
    parts = online(seed=3, k=500)
    for n in (1, 499, 700, 1800):
        parts.run(n)
    saved_at_boundary = online(seed=3, k=500)
    saved_at_boundary.run(1500)
    resumed = online(seed=42, k=500)
    resumed.load_state_arrays(saved_at_boundary.state_arrays())
    resumed.run(1500)
    for other in (parts, resumed):
        np.testing.assert_array_equal(whole.q, other.q)
        np.testing.assert_array_equal(whole.rng, other.rng)


def test_divergence_is_flagged_only_beyond_the_tabular_bound():
    lrn = online(k=300, mode="target")
    lrn.run(1000)
    assert lrn.q_bound == pytest.approx(20.0 / 0.3)
    assert not lrn.diverged and lrn.max_abs_q <= lrn.q_bound
    lrn.q[5, 2] = 1.5 * lrn.q_bound  # a value no tabular update can produce
    lrn.run(300)
    assert lrn.diverged
    summary = lrn.method_summary()
    assert summary["diverged"] is True and summary["refits"] == 4


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"refit_every": 0}, r"refit_every: expected an integer >= 1, got 0"),
        ({"mode": "both"}, r"mode: expected one of control, target, got 'both'"),
    ],
)
def test_bad_parameters_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        OnlineLWRConfig(**kwargs)


def test_train_command_runs_online_lwr_and_records_its_refits(tmp_path):
    from qlwr.cli import main
    from qlwr.control.io import load_controller

    out = tmp_path / "run"
    args = ["train", "--out", str(out), "--steps", "200k", "--quiet", "--method", "online-lwr"]
    assert main([*args, "--refit-every", "50k", "--checkpoint-every", "100k"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["method"] == "online-lwr"
    assert info["config"]["online"] == {"refit_every": 50_000, "mode": "control"}
    assert info["summary"]["refits"] == 3 and info["summary"]["diverged"] is False
    assert info["summary"]["refit_seconds"] >= 0.0
    assert load_controller(f"lwr:{out}")(np.zeros(8)) in range(4)
    assert main([*args, "--refit-every", "30k"]) == 2  # 10M checkpoints are not multiples
