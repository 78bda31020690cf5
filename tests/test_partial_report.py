"""A report renders from a store that an evaluation killed part-way left behind:
conditions without runs, runs that are all censored or collide at once. Every figure
is drawn, names in itself the series it leaves out, and no log axis fails."""

from __future__ import annotations

import re

import pytest

from qlwr.cli import main
from qlwr.experiments import figures
from qlwr.experiments.protocol import ProtocolConfig, build_conditions, plan_chunks
from qlwr.experiments.reproduce import STORE_FILE, SWEEP_ID
from qlwr.experiments.results import ConditionGroup, load_groups
from qlwr.sweeps.store import ResultsStore

CFG = ProtocolConfig.quick()


def _rows(chunk, steps: int, censored: bool) -> list[dict]:
    return [
        {
            "run_index": i,
            "start_seed": i,
            "x0": 1.0,
            "y0": 1.0,
            "theta0": 0.0,
            "steps": steps,
            "censored": int(censored),
            "collision_x": None if censored else 1.0,
            "collision_y": None if censored else 1.0,
            "metres": 0.0 if steps == 0 else 1.0,
            "tail_extent_m": 0.0 if censored else None,
        }
        for i in chunk.run_indices
    ]


def partial_store(folder, n_chunks: int, steps: int, censored: bool):
    """The quick protocol's store with its first ``n_chunks`` chunks written, as a
    sweep killed after them leaves it (the trained tables are not needed)."""
    seeds = {*CFG.seeds, *(CFG.control_seeds or ())}
    run_dirs = {(a, s): str(folder / "runs" / a / str(s)) for a in CFG.arenas for s in seeds}
    folder.mkdir()
    with ResultsStore(folder / STORE_FILE) as store:
        store.create_sweep(SWEEP_ID, CFG.to_dict(), "0.1.0")
        ids = [
            (store.add_condition(SWEEP_ID, pc.condition), pc)
            for pc in build_conditions(CFG, run_dirs)
        ]
        for chunk in plan_chunks(ids, CFG)["first_collision"][:n_chunks]:
            store.write_chunk(
                SWEEP_ID,
                chunk.chunk_id,
                _rows(chunk, steps, censored),
                condition_id=chunk.condition_id,
                first_run=chunk.first_run,
                n_runs=chunk.n_runs,
            )
    return folder / STORE_FILE


@pytest.fixture
def left_out(monkeypatch):
    """What each figure said it left out, by figure file name."""
    said: list[list[str]] = []
    original = figures._say_left_out

    def spy(ax, names):
        said.append(list(names))
        original(ax, names)

    monkeypatch.setattr(figures, "_say_left_out", spy)
    return said


@pytest.mark.filterwarnings("error")  # no "cannot be log-scaled", no empty legend
@pytest.mark.parametrize(
    ("n_chunks", "steps", "censored"),
    [(1, 120, False), (6, CFG.max_steps, True), (6, 0, False)],
    ids=["one chunk", "all censored", "collide at once"],
)
def test_a_partial_store_renders_every_figure(tmp_path, left_out, n_chunks, steps, censored):
    store = partial_store(tmp_path / "X", n_chunks, steps, censored)
    assert main(["report", str(store), "--out", str(tmp_path / "out")]) == 0
    report = (tmp_path / "out" / "report.md").read_text()
    listed = re.findall(r"`figures/([^`]+\.png)`", report)
    assert "survival.png" in listed and "power_curve.png" in listed
    for name in listed:
        data = (tmp_path / "out" / "figures" / name).read_bytes()
        assert data.startswith(b"\x89PNG"), name
    # Every series without runs is named: here the network, k-NN, kernel regression...
    flat = [name for names in left_out for name in names]
    assert any(n.startswith("NN (rule_of_thumb) (no runs)") for n in flat)
    assert any("k-NN" in n for n in flat)
    # ...and no series that has runs (in the main arena's survival and power figures).
    with ResultsStore(store, readonly=True) as s:
        have = {g.label for g in load_groups(s, SWEEP_ID) if g.seeds and g.arena == "arena1"}
    assert have and not have & {n.removesuffix(" (no runs)") for n in flat if " in arena" not in n}


def test_a_survival_figure_without_runs_says_so_and_one_with_runs_leaves_nothing_out(
    tmp_path, left_out
):
    store = partial_store(tmp_path / "X", 2, 120, False)  # random's two chunks
    with ResultsStore(store, readonly=True) as s:
        groups = load_groups(s, SWEEP_ID)
    rnd = next(g for g in groups if g.controller == "random" and g.seeds)
    empty = ConditionGroup("table", "arena1", "arena1", None, None, None, {})
    figures.fig_survival([rnd], tmp_path / "a.png", "runs")
    figures.fig_survival([empty], tmp_path / "b.png", "no runs")
    assert left_out == [[], ["Q-table (no runs)"]]


def test_an_arena_without_its_own_tables_gets_no_section_of_baselines_alone(tmp_path):
    # The quick protocol learns its tables in arena1 only; arena2's own-table section
    # would hold nothing but the random and always-forward rows already shown above it.
    # (tests/test_reproduce.py checks that a protocol with such tables has the section.)
    store = partial_store(tmp_path / "X", 10_000, 120, False)
    assert main(["report", str(store), "--out", str(tmp_path / "out")]) == 0
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## arena2, Q-tables learned in arena1" in report
    assert "## arena3, Q-tables learned in arena1" in report
    assert "## arena2, Q-tables learned in arena2" not in report
    assert "## arena3, Q-tables learned in arena3" not in report


def test_the_acceptance_section_says_why_it_is_empty_only_without_recovery_runs():
    from qlwr.experiments.report import _no_recovery_note

    nan = float("nan")

    def row(coverage: float) -> dict:
        m = {"coverage": coverage, "stuck_fraction": 0.0, "stalled_fraction": 0.01}
        return {"arena": "arena1", "table": dict(m), "lwr": dict(m)}

    note = _no_recovery_note([row(nan), row(nan)])
    assert any("No recovery runs" in line for line in note)
    assert _no_recovery_note([row(nan), row(0.91)]) == []
