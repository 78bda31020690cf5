"""The one evaluation sequence of the stages (qlwr.experiments.evaluation): the
conditions registered, the chunks of plan_chunks, the first-collision sweep then the
recovery sweep, the sweep marked done."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from qlwr.experiments.evaluation import EVALUATIONS, evaluate_planned
from qlwr.experiments.protocol import (
    PlannedCondition,
    ProtocolConfig,
    baseline_conditions,
    plan_chunks,
    recovery_payload,
)
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import Condition

CFG = ProtocolConfig(
    arenas=("arena1",), seeds=(0,), runs=3, max_steps=200, chunk_size=2, recovery_steps=500
)
SWEEP = "demo"


def _planned() -> list[PlannedCondition]:
    recovery = PlannedCondition(
        Condition("random", "arena1", params={"experiment": "recovery"}),
        recovery_payload(CFG, "arena1", "random", "", 0, {}),
        kind="recovery",
    )
    return [*baseline_conditions(CFG, "arena1"), recovery]


def test_evaluate_planned_runs_both_sweeps_in_order_and_marks_the_sweep_done(tmp_path):
    lines: list[str] = []
    kinds: list[str] = []
    asked: list[str] = []

    def stage(kind, sweep):
        kinds.append(kind)
        return sweep()

    def progress(what):
        asked.append(what)

    planned = _planned()
    with ResultsStore(tmp_path / "store.sqlite") as store, ThreadPoolExecutor(1) as ex:
        store.create_sweep(SWEEP, CFG.to_dict(), "0")
        summaries = evaluate_planned(
            store, SWEEP, planned, CFG, ex, progress, lines.append, stage=stage
        )
        ids = [(pc.condition.condition_id(SWEEP), pc) for pc in planned]
        expected = {c.chunk_id for chunks in plan_chunks(ids, CFG).values() for c in chunks}
        assert {c["condition_id"] for c in store.conditions(SWEEP)} == {i for i, _ in ids}
        assert store.done_chunks(SWEEP) == expected
        assert len(store.runs(SWEEP)) == 2 * CFG.runs
        assert store.sweep(SWEEP)["status"] == "done"
        assert "coverage_fraction" in store.metrics(SWEEP)[ids[-1][0]]
    assert kinds == ["first_collision", "recovery"]
    assert asked == [what for _, what, _ in EVALUATIONS]
    assert lines == ["demo: 3 conditions, 6 runs in 4 chunks, 1 recovery chunk"]
    assert (summaries["first_collision"].written, summaries["recovery"].written) == (4, 1)
