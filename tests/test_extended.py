"""``qlwr reproduce --extended`` on a tiny budget: methods trained, evaluated, reported."""

from __future__ import annotations

import json

import pytest

from qlwr.experiments.extended import EXTENDED_FILE, SWEEP_ID, extended_lines, extra_methods
from qlwr.experiments.protocol import ProtocolConfig
from qlwr.experiments.reproduce import reproduce
from qlwr.sweeps.store import ResultsStore

TINY = ProtocolConfig(
    arenas=("arena1",),
    seeds=(0,),
    train_steps=150_000,
    runs=4,
    max_steps=2000,
    chunk_size=4,
    powers=(2.0,),
    degrees=(0,),
    gaussian_bandwidths=(),
    nn_sizes=(),
    recovery_steps=1000,
    train_in_each_arena=False,
)


@pytest.fixture(scope="module")
def extended_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ext") / "out"
    report = reproduce(out, TINY, extended=True, log=lambda _: None, command=["test"], dqn_steps=0)
    return out, report


def test_every_method_is_trained_evaluated_and_reported(extended_run):
    out, report = extended_run
    runs = sorted(p.name for p in (out / "runs").iterdir())
    for name in ("sarsa-lambda", "online-lwr", "online-lwr-target", "iterated-vq", "qlearning"):
        assert [r for r in runs if f"__{name}__" in r] == [f"arena1__{name}__seed0"]
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        ext = store.runs(SWEEP_ID)
        main_runs = store.runs("reproduce")
    # 4 methods x 1 seed x (table, LWR) x 4 runs to the first collision, and iterated
    # VQ's table after each of its 4 episodes x 4 runs
    assert len(ext) == 4 * 1 * 2 * 4 + 4 * 4
    assert len(main_runs) > 0
    result = json.loads((out / EXTENDED_FILE).read_text())
    methods = [r["method"] for r in result["rows"]]
    assert methods.count("Q-learning (thesis)") == 2
    for _, label, _ in extra_methods():
        assert methods.count(label) == 2
    assert all(r["seeds"] == 1 and r["n"] == 4 for r in result["rows"])
    episodes = result["episodes"]
    assert [r["episode"] for r in episodes] == [0, 1, 2, 3]
    assert all(r["n"] == 4 and r["states_observed"] > 0 for r in episodes)
    assert episodes[0]["movement"] is None and all(r["movement"] > 0 for r in episodes[1:])
    vq = next(v for k, v in result["training"].items() if k.startswith("iterated VQ"))
    assert vq["episode_ends"] == [37_500, 75_000, 112_500, 150_000]
    assert all(0.0 <= r["coverage"] <= 1.0 for r in result["rows"])
    online = {k: v for k, v in result["training"].items() if "refits" in v}
    assert len(online) == 2 and all(v["refits"] == 1 for v in online.values())
    text = report.read_text()
    assert "## Beyond the thesis: other learning methods on the same protocol" in text
    assert "| SARSA(lambda=0.9) | LWR n=2 | 1 |" in text
    assert "refits: 1, taking" in text
    assert "Iterated vector quantisation, episode by episode" in text
    assert "| iterated VQ (4 episodes) | 3 | 1 |" in text
    assert result["dqn_note"] == "not run (--dqn-steps 0)"
    assert "DQN baseline: not run (--dqn-steps 0)." in text
    info = json.loads((out / "run.json").read_text())
    assert "extended" in info["stages"]


def test_the_section_flags_divergence_both_ways():
    row = {
        "method": "m",
        "controller": "Q-table",
        "seeds": 1,
        "mean": 10.0,
        "lo": 9.0,
        "hi": 11.0,
        "median": 10.0,
        "censored": 0.0,
        "metres": 1.0,
        "stalled": 0.0,
        "coverage": 0.5,
        "stuck": 0.0,
        "collisions_per_10k": 3.0,
    }
    summary = {"refits": 3, "refit_seconds": 0.1, "max_abs_q": 10.0, "q_bound": 66.7}
    ok = extended_lines({"rows": [row], "training": {"x|0": {**summary, "diverged": False}}})
    bad = extended_lines(
        {"rows": [row], "training": {"x|0": {**summary, "max_abs_q": 1e9, "diverged": True}}}
    )
    assert any("bounded" in line for line in ok) and not any("diverged" in line for line in ok)
    assert any("**diverged**" in line for line in bad)


def test_qlwr_report_picks_the_reproduction_not_its_extended_sweep():
    from qlwr.cli.report_cmd import _default_sweep

    assert _default_sweep(["reproduce", "extended"]) == "reproduce"
    assert _default_sweep(["mine", "extended"]) == "mine"
    assert _default_sweep(["a", "b"]) == "b"
    assert _default_sweep(["extended"]) == "extended"


def _coloured_share(png) -> float:
    import matplotlib.image as mpimg

    rgb = mpimg.imread(png)[..., :3]
    return float(((rgb.max(axis=2) - rgb.min(axis=2)) > 0.25).mean())


def test_the_methods_figure_draws_bars_and_the_episode_curve(tmp_path):
    import math

    from qlwr.experiments.figures import fig_methods

    def row(method, ctrl, mean):
        return {
            "method": method,
            "controller": ctrl,
            "mean": mean,
            "lo": mean * 0.8,
            "hi": mean * 1.2,
        }

    rows = [row(m, c, 9000.0) for m in ("Q-learning (thesis)", "SARSA") for c in ("Q-table", "LWR")]
    episodes = [
        {
            "method": "iterated VQ",
            "episode": e,
            "mean": 4000.0 + 1000 * e,
            "lo": 3000.0 + e,
            "hi": 6000.0 + 1000 * e,
        }
        for e in range(4)
    ]
    full = fig_methods({"rows": rows, "episodes": episodes}, tmp_path / "full.png")
    bars = fig_methods({"rows": rows}, tmp_path / "bars.png")
    empty = [{**r, "mean": math.nan} for r in rows]
    blank = fig_methods({"rows": empty}, tmp_path / "blank.png")
    assert _coloured_share(bars) > 0.05  # the bars are drawn ...
    assert _coloured_share(blank) < 0.01  # ... and nothing is when no mean is known
    import matplotlib.image as mpimg

    right = mpimg.imread(full)[:, mpimg.imread(full).shape[1] // 2 :, :3]
    assert ((right.max(axis=2) - right.min(axis=2)) > 0.25).mean() > 0.002  # the curve


@pytest.mark.deep
def test_dqn_joins_the_comparison_when_the_extra_is_installed(extended_run):
    pytest.importorskip("stable_baselines3", reason="needs the optional extra qlwr[deep]")
    from qlwr.baselines.dqn import DEFAULT_STEPS
    from qlwr.experiments.extended import DQN_STEPS, DQN_SWEEP_ID, dqn_label

    assert DQN_STEPS == DEFAULT_STEPS  # the stage's budget is the baseline's documented one
    out, _ = extended_run
    log = []
    report = reproduce(
        out, TINY, resume=True, extended=True, log=log.append, command=["t"], dqn_steps=600
    )
    assert any("training DQN (600 env steps), seeds [0]" in line for line in log)
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        assert len(store.runs(DQN_SWEEP_ID)) == 4  # 1 seed x 4 runs to the first collision
    result = json.loads((out / EXTENDED_FILE).read_text())
    dqn = [r for r in result["rows"] if r["method"] == dqn_label(600)]
    assert [r["controller"] for r in dqn] == ["Q-network"] and dqn[0]["n"] == 4
    assert 0.0 <= dqn[0]["coverage"] <= 1.0
    text = report.read_text()
    assert "| DQN (600 env steps) | Q-network | 1 |" in text
    assert "DQN (600 env steps), seed 0: 600 env steps in" in text
