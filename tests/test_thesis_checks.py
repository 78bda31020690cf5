"""The thesis checks (qlwr study): each study end to end on a tiny budget, and every
verdict rule both ways on synthetic seed-clustered data."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from qlwr.analysis.samples import Sample
from qlwr.analysis.verdicts import CONTRADICTED, NOT_JUDGED, NOT_SHOWN, REPRODUCED, VERDICTS
from qlwr.sim import load_arena
from qlwr.study import thesis_checks as tc
from qlwr.study.thesis_checks import backup, corner_angles, other_arenas, oversized_nn, side_ir
from qlwr.study.thesis_checks._budget import TINY, CheckBudget
from qlwr.study.thesis_checks._tables import chatter, condition_preset

MICRO = dataclasses.replace(
    TINY, seeds=2, n_poses=3, cap=300, recovery_steps=2_000, agreement_steps=200, nn_max_iter=30
)
CAP = 10_000.0


def sample(label, means, n=40, cap=CAP, seed=0, spread=None):
    """Per-seed runs with the given means, censored at ``cap``: exponential, or normal
    with a standard deviation of ``spread`` times the mean."""
    rng = np.random.default_rng(seed)
    seeds = {}
    for s, m in enumerate(means):
        x = rng.exponential(m, n) if spread is None else m * (1 + spread * rng.normal(size=n))
        x = np.minimum(np.maximum(x, 1.0), cap)
        seeds[s] = (np.arange(n), x, x < cap)
    cens = np.concatenate([~v[2] for v in seeds.values()])
    return Sample(label, seeds, float(cens.mean()))


# --------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    out = tmp_path_factory.mktemp("checks")
    logs: list[str] = []
    results = tc.run_studies(out, budget=MICRO, log=logs.append)
    return out, results, logs


def test_every_study_runs_end_to_end_and_says_why_it_cannot_judge(studied):
    out, results, _ = studied
    assert list(results) == list(tc.STUDIES)
    for name, r in results.items():
        saved = json.loads((out / f"{name}.json").read_text())
        assert saved["verdict"] == r["verdict"] == NOT_JUDGED, name
        # Two seeds: the rule says so, in the reason and on each member.
        assert "2 training seeds" in r["reason"], (name, r["reason"])
        assert r["hypothesis"] and r["statement"] and r["members"]
        assert all(m["reason"] for m in r["members"])
    lines = tc.summary_lines(results)
    assert len(lines) == 2 + len(results)
    assert all("not judged" in line for line in lines[2:])


def test_the_studies_measure_what_they_claim_to(studied):
    out, results, _ = studied
    chat = results["side-ir"]["measured"]["per_seed"]
    assert all(s["chatter"] > 0 and s["snapshots"] == 3 for c in chat.values() for s in c)
    assert results["side-ir"]["measured"]["states"] == {"default": 512, "no-side-ir": 32}
    curve = results["backup"]["measured"]["curve"]
    assert [p["updates"] for p in curve] == [50_000, 200_000]
    for p in curve:
        for k in ("default", "negative"):
            assert 0 < p[k]["rmst"] <= MICRO.cap
            assert 0 <= p[k]["stalled"] <= 1
    assert results["backup"]["measured"]["stalls_as_failures"]["verdict"] in VERDICTS
    assert set(results["side-ir"]["measured"]["stalled"]) == {"default", "no-side-ir"}
    kinds = results["corner-angles"]["measured"]["tau_by_kind"]
    assert set(kinds) == {"convex corners", "concave corners"}
    for row in results["oversized-nn"]["measured"]["per_seed"]:
        big, small = row["oversized"], row["rule_of_thumb"]
        assert big["weights"] > big["sample_points"]
        assert small["weights"] < big["weights"]
        assert 0 <= big["agreement_samples"] <= 1 and 0 <= big["agreement_visited"] <= 1
        assert row["observations"] == 2 * MICRO.agreement_steps
    rmst = results["other-arenas"]["measured"]["rmst"]
    assert set(rmst) == {
        "arena1 table in arena1",
        "arena1 table in arena2",
        "arena1 table in arena3",
        "arena2 table in arena2",
        "arena3 table in arena3",
    }
    corners = json.loads(next((out / "evals").glob("corners__*seed0.json")).read_text())
    for a in corner_angles.ARENAS:
        r = corners["arenas"][a]
        assert sum(r["collisions"]) <= r["collisions_total"]
        assert r["steps"] == MICRO.recovery_steps
    assert (out / "figures" / "backup.png").stat().st_size > 0
    assert (out / "figures" / "corner_angles.png").stat().st_size > 0


def test_a_measured_study_is_reused(studied):
    out, results, _ = studied
    logs: list[str] = []
    again = tc.run_studies(out, ["side-ir", "backup"], MICRO, log=logs.append)
    assert logs == [
        "thesis checks: side-ir: already measured",
        "thesis checks: backup: already measured",
    ]
    assert again["backup"] == results["backup"]


def test_the_cli_writes_the_summary(studied, capsys):
    from qlwr.cli import main

    out, _, _ = studied
    flags = ["--seeds", "2", "--steps", "200000", "--milestones", "50000", "--window", "100000"]
    code = main(["study", "side-ir", "--out", str(out), *flags, "--poses", "3", "--cap", "300"])
    assert code == 0
    text = (out / tc.SUMMARY_FILE).read_text()
    assert "| side-ir | 3.2 | not judged |" in text
    assert "# The thesis checks" in capsys.readouterr().out


def test_the_cli_names_an_unknown_study(tmp_path, capsys):
    from qlwr.cli import main

    assert main(["study", "nonsense", "--out", str(tmp_path)]) == 2
    assert "unknown ['nonsense']" in capsys.readouterr().err


# --------------------------------------------------------------------- conditions
def test_the_conditions_change_one_thing_each():
    d = condition_preset("default")
    neg = condition_preset("negative-backup")
    side = condition_preset("no-side-ir")
    assert neg.qlearning.rewards["backup"] < 0 < d.qlearning.rewards["backup"]
    assert {k: v for k, v in neg.qlearning.rewards.items() if k != "backup"} == {
        k: v for k, v in d.qlearning.rewards.items() if k != "backup"
    }
    assert [s.name for s in side.sensors.ir] == ["front_left", "front_right"]
    assert side.quantizer.n_states == 32 and d.quantizer.n_states == 512
    with pytest.raises(ValueError, match="unknown 'x'"):
        condition_preset("x")


def test_the_budget_refuses_a_window_or_milestone_that_does_not_fit():
    with pytest.raises(ValueError, match="chatter_window"):
        CheckBudget(steps=1_000_000, chatter_window=300_000)
    with pytest.raises(ValueError, match="milestones"):
        CheckBudget(steps=1_000_000, chatter_window=500_000, milestones=(600_000,))
    with pytest.raises(ValueError, match="seeds"):
        CheckBudget(seeds=0)


def test_chatter_weights_states_by_their_visits():
    q = np.zeros((3, 2, 2))
    q[1, 0, :] = 1.0  # state 0 jumps up and back: |dQ| 1 per step
    q[:, 1, :] = np.array([0.0, 4.0, 8.0])[:, None]  # state 1 drifts by 4 per step
    assert chatter(q, np.array([1, 0]))["chatter"] == pytest.approx(1.0)
    assert chatter(q, np.array([1, 1]))["chatter"] == pytest.approx(2.5)
    assert math.isnan(chatter(q, np.zeros(2))["chatter"])
    with pytest.raises(ValueError, match="snapshots"):
        chatter(q[:1], np.ones(2))


# --------------------------------------------------------------------- verdicts, both ways
def test_backup_verdict_both_ways():
    fast, slow = [3000] * 5, [1000] * 5
    good, bad = [4000] * 5, [2000] * 5

    def verdict(early_neg, early_def, late_neg, late_def, **kw):
        return backup.judge_curve(
            (sample("neg", early_neg, **kw), sample("def", early_def, seed=1, **kw)),
            (sample("neg", late_neg, seed=2, **kw), sample("def", late_def, seed=3, **kw)),
            CAP,
        )

    assert verdict(fast, slow, bad, good)["verdict"] == REPRODUCED
    got = verdict(slow, fast, bad, good)
    assert got["verdict"] == CONTRADICTED and "the other way" in got["reason"]
    assert verdict(fast, fast, good, good)["verdict"] == NOT_SHOWN
    capped = verdict(fast, slow, [1e6] * 5, [1e6] * 5)
    assert capped["verdict"] == NOT_JUDGED and "ceiling at the cap" in capped["reason"]
    few = verdict(fast[:2], slow[:2], bad[:2], good[:2])
    assert few["verdict"] == NOT_JUDGED and "2 training seeds" in few["reason"]


def test_side_ir_verdict_both_ways():
    more, less = [2.0, 2.1, 1.9, 2.2, 2.05], [1.0, 1.1, 0.9, 1.0, 1.05]
    assert side_ir.judge_chatter(more, less)["verdict"] == REPRODUCED
    assert side_ir.judge_chatter(less, more)["verdict"] == CONTRADICTED
    mixed = side_ir.judge_chatter([1.0, 2.0, 1.5], [1.4, 1.6, 1.5])
    assert mixed["verdict"] == NOT_SHOWN and "includes no effect" in mixed["reason"]
    assert side_ir.judge_chatter(more[:2], less[:2])["verdict"] == NOT_JUDGED
    lost = side_ir.judge_chatter([2.0, math.nan, 2.0], less[:3])
    assert lost["verdict"] == NOT_JUDGED and "no value" in lost["reason"]
    m = side_ir.judge_chatter(more, less)["members"][0]
    assert m["low"] > 0 and m["estimate"] == pytest.approx(np.mean(more) - np.mean(less))


def test_oversized_network_verdict_both_ways():
    table = sample("table", [3000] * 5)
    weak = sample("network", [300] * 5, seed=1)
    fits = [0.99, 0.98, 1.0, 0.99, 0.985]
    assert oversized_nn.judge_network(fits, weak, table, CAP)["verdict"] == REPRODUCED
    poor = oversized_nn.judge_network([0.6, 0.65, 0.7, 0.62, 0.66], weak, table, CAP)
    assert poor["verdict"] == CONTRADICTED and "agreement" in poor["reason"]
    strong = sample("network", [6000] * 5, seed=1)
    assert oversized_nn.judge_network(fits, strong, table, CAP)["verdict"] == CONTRADICTED
    edge = oversized_nn.judge_network([0.9, 1.0, 0.95], weak, sample("t", [3000] * 3), CAP)
    assert edge["verdict"] == NOT_SHOWN


def test_other_arenas_verdict_both_ways():
    native = sample("native", [3000] * 5, spread=0.1)
    same = sample("arena1", [3000] * 5, seed=1, spread=0.1)
    worse = sample("arena1", [1000] * 5, seed=1, spread=0.1)
    pairs = lambda moved: {"arena2": (moved, native), "arena3": (moved, native)}  # noqa: E731
    assert other_arenas.judge_transfer(pairs(same), CAP)["verdict"] == REPRODUCED
    got = other_arenas.judge_transfer(pairs(worse), CAP)
    assert got["verdict"] == CONTRADICTED
    # Worse by less than the margin is not a contradiction: not shown.
    slightly = sample("arena1", [2850] * 5, n=40, seed=1)
    assert other_arenas.judge_transfer({"arena2": (slightly, native)}, CAP)["verdict"] in (
        NOT_SHOWN,
        REPRODUCED,
    )


def test_corner_verdict_both_ways():
    assert corner_angles.judge_taus([-0.3, -0.25, -0.35, -0.2, -0.3])["verdict"] == REPRODUCED
    assert corner_angles.judge_taus([0.3, 0.25, 0.35])["verdict"] == CONTRADICTED
    assert corner_angles.judge_taus([-0.1, 0.1, 0.0])["verdict"] == NOT_SHOWN
    assert corner_angles.judge_taus([-0.3, math.nan, -0.2])["verdict"] == NOT_JUDGED


# --------------------------------------------------------------------- corner geometry
def test_corner_angles_are_the_angle_between_the_walls():
    arena = load_arena("arena1")
    corners = corner_angles.corner_table(arena)
    angles = np.sort(corners[:, 2])
    assert angles[0] < 10  # a thin fin's tip
    assert np.any(np.abs(angles - 22) < 1) and np.any(np.abs(angles - 90) < 1)
    assert np.all(angles <= 180 - corner_angles.STRAIGHT_DEG)
    octagon = corner_angles.corner_table(load_arena("arena3"))
    assert np.sum(np.abs(octagon[:, 2] - 135) < 1) == 8 and octagon[:8, 3].sum() == 0


def test_collisions_go_to_the_corner_next_to_their_contact():
    arena = load_arena("arena3")
    corners = corner_angles.corner_table(arena)
    x, y = corners[0, :2]
    centre = np.array(arena.wall.mean(axis=0))
    inward = (centre - [x, y]) / np.linalg.norm(centre - [x, y])
    near = np.array([x, y]) + 0.09 * inward  # the robot's centre 9 cm in from the corner
    far = np.array(arena.wall[0] + arena.wall[1]) / 2 + 0.09 * inward  # mid-wall
    counts, total = corner_angles.corner_counts(arena, corners, np.array([near, far]))
    assert total == 2 and counts.sum() == 1 and counts[0] == 1


def test_kendall_is_undefined_for_constant_counts():
    assert math.isnan(corner_angles.kendall(np.array([10.0, 90.0]), np.zeros(2)))
    assert corner_angles.kendall(np.array([10.0, 50.0, 90.0]), np.array([5.0, 3.0, 1.0])) == -1.0


def test_the_report_shows_the_studies_found_beside_its_store(tmp_path):
    from qlwr.experiments.report import _thesis_checks_lines

    assert _thesis_checks_lines(tmp_path) == []
    folder = tmp_path / "thesis-checks"
    folder.mkdir()
    member = {
        "claim": "chattering rises",
        "a": "no side IR",
        "b": "default",
        "estimate": 0.5,
        "low": 0.1,
        "high": 0.9,
        "level": 0.95,
        "seeds": 5,
        "reason": None,
    }
    record = {"section": "3.2", "verdict": "reproduced", "reason": "why", "members": [member]}
    (folder / "side-ir.json").write_text(json.dumps(record))
    lines = _thesis_checks_lines(tmp_path)
    assert any(line.startswith("| side-ir | 3.2 | reproduced | why |") for line in lines)
    assert "+0.5 (95% CI +0.1 to +0.9, 5 seeds)" in lines[-1]


def test_a_table_of_another_budget_is_not_taken_as_finished(tmp_path):
    import json

    from qlwr.study.thesis_checks._tables import CHATTER_FILE, _complete

    (tmp_path / CHATTER_FILE).write_text("{}")
    (tmp_path / "run.json").write_text(
        json.dumps({"status": "complete", "config": {"steps": 200_000}})
    )
    assert _complete(tmp_path, 200_000)
    assert not _complete(tmp_path, 300_000)
