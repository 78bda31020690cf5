"""Tests of qlwr.study: acceptance measures and verdict, loop diagnosis, the search."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.control import Controller
from qlwr.learn import TrainConfig, Trainer
from qlwr.presets import load_preset
from qlwr.sim.robot import Action
from qlwr.study.acceptance import AcceptanceBudget, accepted, measure, score
from qlwr.study.diagnose import canonical_cycle, diagnose, find_period
from qlwr.study.sensitivity import lwr_wins, run_sensitivity, sensitivity_lines, variants
from qlwr.study.tune import StudyFileError, check_study_file, open_study, suggest_preset, tune

GOOD = {"coverage": 0.9, "stuck_fraction": 0.0, "stalled_fraction": 0.0, "collisions_per_10k": 10}
SMALL = AcceptanceBudget(
    recovery_runs=2, recovery_steps=4_000, first_collision_runs=6, max_steps=3_000
)


@pytest.fixture(scope="module")
def run():
    cfg = TrainConfig.from_preset("default", steps=200_000, checkpoint_every=50_000)
    return Trainer(cfg).run()


class Spinner(Controller):
    name = "spinner"

    def __call__(self, obs):
        return int(Action.LEFT)


class Bouncer(Controller):
    """Forward until an obstacle is near, then turn: it roams, it is never trapped."""

    name = "bouncer"

    def __call__(self, obs):
        return int(Action.LEFT if obs[4:].any() or max(obs[:2]) > 60 else Action.FORWARD)


@pytest.mark.parametrize(
    ("change", "ok"),
    [
        ({}, True),
        ({"coverage": 0.79}, False),
        ({"stuck_fraction": 0.06}, False),
        ({"stalled_fraction": 0.06}, False),
        ({"coverage": 0.80, "stuck_fraction": 0.05, "stalled_fraction": 0.05}, True),
    ],
)
def test_acceptance_bar_on_lwr(change, ok):
    assert accepted(GOOD, {**GOOD, **change}) is ok


def test_acceptance_bar_on_the_tables_stalls():
    assert not accepted({**GOOD, "stalled_fraction": 0.2}, GOOD)
    # the table's coverage is reported, not part of the bar
    assert accepted({**GOOD, "coverage": 0.1}, GOOD)


def test_score_orders_behaviour():
    best = score(GOOD, GOOD)
    assert best == pytest.approx(1.5 * 0.9 - 0.1 * math.log10(11))
    stalled = {**GOOD, "coverage": 0.05, "stuck_fraction": 0.99, "stalled_fraction": 0.8}
    assert score(GOOD, stalled) < score(stalled, GOOD) < best
    assert score(GOOD, {**GOOD, "collisions_per_10k": 1000}) < best


def test_measure_a_trained_run(run):
    acc = measure(run, run.config.world(), SMALL)
    for m in (acc.table, acc.lwr):
        assert 0.0 < m["coverage"] <= 1.0 and 0.0 <= m["stalled_fraction"] <= 1.0
        assert 0 < m["first_collision_steps"] <= SMALL.max_steps
        assert m["first_collision_metres"] >= 0 and m["coverage_min"] <= m["coverage"]
    assert acc.to_dict()["accepted"] == acc.accepted
    with pytest.raises(ValueError, match="recovery_steps"):
        AcceptanceBudget(recovery_steps=10)


def test_find_period():
    seq = np.tile([3, 1, 4], 50)
    assert find_period(seq, 10) == 3
    assert find_period(np.full(40, 7), 10) == 1
    rng = np.random.default_rng(0)
    assert find_period(rng.integers(0, 100, 300), 20) == 0
    noisy = seq.copy()
    noisy[::40] = 99  # a few broken positions still count as the loop
    assert find_period(noisy, 10) == 3


def test_canonical_cycle_names_a_loop_once():
    pairs = [(5, 1), (2, 0), (9, 3)]
    rotations = {canonical_cycle(pairs[i:] + pairs[:i]) for i in range(3)}
    assert rotations == {((2, 0), (9, 3), (5, 1))}


def test_diagnose_finds_spinning_and_not_a_random_walk(run):
    spin = diagnose(run, Spinner(), n_runs=4, n_steps=2_500, tail_steps=500)
    assert spin.trapped_runs == 4
    assert all(a == int(Action.LEFT) for lp in spin.loops for _, a in lp.cycle)
    assert sum(lp.runs for lp in spin.loops) == 4
    roam = diagnose(run, Bouncer(), n_runs=3, n_steps=2_500, tail_steps=500)
    assert roam.trapped_runs == 0 and roam.loops == []


def test_diagnose_names_an_exact_loop_without_noise():
    literal = Trainer(
        TrainConfig.from_preset("thesis-literal", steps=50_000, checkpoint_every=50_000)
    ).run()
    spin = diagnose(literal, Spinner(), n_runs=2, n_steps=2_500, tail_steps=500)
    # 3.8-degree turns without noise: the pose repeats, so the pairs do too
    assert spin.trapped_runs == spin.periodic_runs == 2
    assert all(lp.periodic and lp.length <= 200 for lp in spin.loops)


def test_diagnose_command(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--steps", "100k", "--out", str(out), "--quiet"]) == 0
    assert main(["diagnose", str(out), "--runs", "3", "--steps", "2000"]) == 0
    text = capsys.readouterr().out
    assert "table: 3 runs of 2,000 steps" in text and "lwr: 3 runs" in text
    data = json.loads((out / "diagnose" / "diagnose-table.json").read_text())
    assert data["n_runs"] == 3 and isinstance(data["loops"], list)
    assert (out / "diagnose" / "diagnose-lwr.png").stat().st_size > 0
    assert main(["diagnose", str(out), "--steps", "10"]) == 2


def test_suggested_presets_are_plausible():
    import optuna

    base = load_preset("thesis-literal")
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(30):
        p = suggest_preset(study.ask(), base)
        r = p.robot
        assert r.forward_step_m <= r.top_speed_mps * r.control_period_s + 1e-12
        for fan in p.sensors.ir[:2]:
            assert abs(fan.direction_deg) <= fan.fov_deg / 2  # sees straight ahead
        rewards = p.qlearning.rewards
        assert rewards["collision"] < 0 <= min(rewards["turn"], rewards["backup"])


def test_damaged_study_file_is_refused_and_kept(tmp_path):
    bad = tmp_path / "study.sqlite"
    bad.write_bytes(b"not a database at all, just text" * 10)
    before = bad.read_bytes()
    with pytest.raises(StudyFileError, match="not an SQLite database"):
        open_study(bad)
    assert bad.read_bytes() == before
    assert main(["tune", "--study", str(bad), "--trials", "1"]) == 2
    assert bad.read_bytes() == before
    with pytest.raises(StudyFileError, match="folder"):
        check_study_file(tmp_path)


def test_tune_runs_trials_and_resumes(tmp_path):
    path = tmp_path / "study.sqlite"
    study = tune(path, 1, train_steps=100_000, workers=1, progress=None, budget=SMALL)
    assert len(study.trials) == 1 and study.trials[0].value is not None
    attrs = study.trials[0].user_attrs
    assert {"lwr_coverage", "table_stalled_fraction", "train_s"} <= set(attrs)
    again = tune(path, 1, train_steps=100_000, workers=1, progress=None, budget=SMALL)
    assert len(again.trials) == 2  # the second call added to the same study


def _result(diff, low, high, p, seeds=5, reason=None):
    pair = {
        "lwr_mean": 900.0,
        "table_mean": 900.0 - diff,
        "difference": diff,
        "low": low,
        "high": high,
        "p_value": p,
        "seeds": seeds,
        "reason": reason,
    }
    return {
        "seeds": seeds,
        "accepted": True,
        "table": {"coverage": 0.9, "stuck_fraction": 0.0, "stalled_fraction": 0.0},
        "lwr": {"coverage": 0.9, "stuck_fraction": 0.0, "stalled_fraction": 0.0},
        "lwr_vs_table_steps": pair,
        "lwr_vs_table_metres": pair,
    }


def test_lwr_wins_verdicts():
    assert lwr_wins(_result(300, 100, 500, 0.001), "steps") == "yes"
    assert lwr_wins(_result(-300, -500, -100, 0.001), "steps") == "no (table better)"
    assert lwr_wins(_result(5, -50, 60, 0.4), "metres") == "not shown"
    # Holm across the variants can take a nominal win back
    assert lwr_wins(_result(300, 100, 500, 0.02), "steps", p_adjusted=0.08) == "not shown"
    ceiling = _result(300, 100, 500, 0.001, reason="ceiling at the cap: 60% ...")
    assert lwr_wins(ceiling, "steps") == "not judged (ceiling at the cap: 60% ...)"
    # results recorded before the seed-level rules: judged by their seed count only
    old = {"seeds": 2, "lwr_vs_table_steps": {"lwr_mean": 1.0, "p_value": 0.001}}
    assert lwr_wins(old, "steps") == "not judged (2 seeds; at least 3 needed)"


def test_sensitivity_lines_correct_across_variants():
    res = {f"v{i}": _result(300, 10, 600, p) for i, p in enumerate((0.01, 0.03, 0.04))}
    lines = sensitivity_lines(res)
    # Holm: 0.01 x 3 = 0.03 holds, 0.03 x 2 = 0.06 does not
    assert lines[2].endswith("| yes | yes |")
    assert lines[3].endswith("| not shown | not shown |")
    assert "+300.0, 95% CI +10.0 to +600.0, 5 seeds" in lines[2]


def test_sensitivity_variants_and_a_small_run(tmp_path):
    v = variants()
    assert next(iter(v)) == "default" and "thesis-literal" in v
    d, lit = v["default"], v["thesis-literal"]
    assert v["5 mm steps"].robot.forward_step_m == pytest.approx(0.005)
    assert v["3.8-degree turns"].robot.turn_step_rad == lit.robot.turn_step_rad
    assert v["no noise"].sensors.ir_noise == 0 and v["no noise"].robot.motion_noise == 0
    assert v["thesis rewards"].qlearning.rewards == lit.qlearning.rewards
    assert v["thesis front fans"].sensors.ir[:2] == lit.sensors.ir[:2]
    # each variant changes only its own group
    assert v["thesis rewards"].robot == d.robot and v["no noise"].quantizer == d.quantizer
    with pytest.raises(ValueError, match="unknown"):
        run_sensitivity(tmp_path, 100_000, names=["nope"], log=lambda m: None)
    res = run_sensitivity(
        tmp_path,
        100_000,
        (0,),
        workers=1,
        budget=SMALL,
        names=["default", "no noise"],
        log=lambda m: None,
    )
    assert set(res) == {"default", "no noise"}
    assert json.loads((tmp_path / "sensitivity.json").read_text()).keys() == res.keys()
    lines = sensitivity_lines(res)
    assert len(lines) == 4 and lines[2].startswith("| default |")
    messages: list[str] = []
    run_sensitivity(
        tmp_path, 100_000, (0,), workers=1, budget=SMALL, names=["default"], log=messages.append
    )
    assert messages == ["sensitivity: default: already measured"]


def test_tune_opens_only_studies_or_new_files(tmp_path, capsys):
    import sqlite3

    from qlwr.sweeps.store import ResultsStore

    store = tmp_path / "results.sqlite"
    with ResultsStore(store) as s:
        s.create_sweep("demo", {"runs": 1}, "0.1.0")
    before = store.read_bytes()
    assert main(["tune", "--study", str(store), "--trials", "1"]) == 2
    err = capsys.readouterr().err
    assert f"study file {store}: an SQLite database of other tables" in err, err
    assert len(err.strip().splitlines()) == 1
    assert store.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.sqlite"]  # no side files
    with sqlite3.connect(store) as conn:
        assert "trials" not in {r[0] for r in conn.execute("SELECT name FROM sqlite_master")}
    # A new file, an empty file and an empty database are accepted; so is a study.
    empty = tmp_path / "empty.sqlite"
    empty.touch()
    sqlite3.connect(tmp_path / "blank.sqlite").close()
    for name in ("new.sqlite", "empty.sqlite", "blank.sqlite"):
        assert check_study_file(tmp_path / name) == tmp_path / name
    open_study(tmp_path / "study.sqlite")
    assert check_study_file(tmp_path / "study.sqlite") == tmp_path / "study.sqlite"


def test_a_base_preset_some_trials_would_fail_on_is_refused_first(tmp_path, capsys):
    from importlib import resources

    text = (resources.files("qlwr.presets") / "thesis-literal.toml").read_text()
    base = tmp_path / "low-max.toml"
    base.write_text(text.replace("ir_max = 255.0", "ir_max = 150.0"))
    study = tmp_path / "study.sqlite"
    assert main(["tune", "--study", str(study), "--trials", "1", "--base", str(base)]) == 2
    err = capsys.readouterr().err
    assert "--base low-max: the trials with the highest searched values would fail" in err
    assert "Quantizer.ir_max" in err and len(err.strip().splitlines()) == 1, err
    assert not study.exists()


def test_a_study_that_another_process_is_creating_opens_on_a_retry(tmp_path, monkeypatch):
    import optuna

    from qlwr.study import tune as tune_module

    real = optuna.create_study
    calls = []

    def racing(*args, **kwargs):
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError(
                "(sqlite3.OperationalError) table studies already exists\n[SQL: ...]"
            )
        return real(*args, **kwargs)

    monkeypatch.setattr(optuna, "create_study", racing)
    monkeypatch.setattr(tune_module.time, "sleep", lambda s: None)
    assert open_study(tmp_path / "study.sqlite") is not None and len(calls) == 2

    def always(*args, **kwargs):
        raise RuntimeError("(sqlite3.OperationalError) disk I/O error\n[SQL: ...]\n(Background)")

    monkeypatch.setattr(optuna, "create_study", always)
    with pytest.raises(StudyFileError) as info:
        open_study(tmp_path / "other.sqlite")
    assert "disk I/O error" in str(info.value) and "\n" not in str(info.value)
