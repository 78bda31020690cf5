"""A report says, per network and table, whether the network's fit converged, and marks
the rows of a network that did not (thesis 4.3, 5.4)."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.experiments.claims import claim_nn_hundreds
from qlwr.experiments.protocol import ProtocolConfig, table_payload, work_first_collision
from qlwr.experiments.report import write_report
from qlwr.experiments.reproduce import STORE_FILE, SWEEP_ID
from qlwr.experiments.results import FIT_CONVERGED, FIT_ITERATIONS, ConditionGroup, SeedRuns
from qlwr.sweeps.chunks import Chunk, ChunkResult
from qlwr.sweeps.store import Condition, ResultsStore

CFG = ProtocolConfig(arenas=("arena1",), seeds=(0, 1), runs=4, max_steps=300, chunk_size=2)
NOT_CONVERGED = "NOT CONVERGED"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A 100k-update table: its rule-of-thumb network converges within the default
    1,000 iterations (in 259) and not within 2."""
    d = tmp_path_factory.mktemp("fits") / "run"
    assert main(["train", "--steps", "100k", "--quiet", "--out", str(d)]) == 0
    return d


def _payload(run_dir, controller: str = "nn", max_iter: int | None = None) -> dict:
    params = {"size": "rule_of_thumb"} if controller == "nn" else {}
    if max_iter is not None:
        params["max_iter"] = max_iter
    return table_payload(CFG, "arena1", controller, str(run_dir), params)


@pytest.mark.parametrize(("max_iter", "converged"), [(None, 1.0), (2, 0.0)])
def test_the_first_chunk_of_a_network_records_its_fit(run_dir, max_iter, converged):
    payload = _payload(run_dir, max_iter=max_iter)
    first = work_first_collision(Chunk("c/0-1", "c", 0, 2, payload))
    assert isinstance(first, ChunkResult) and len(first.runs) == 2
    assert first.metrics[FIT_CONVERGED] == converged
    assert first.metrics[FIT_ITERATIONS] == (2 if max_iter == 2 else 259)
    later = work_first_collision(Chunk("c/2-3", "c", 2, 2, payload))
    assert isinstance(later, list) and len(later) == 2  # the fit is recorded once
    table = work_first_collision(Chunk("t/0-1", "t", 0, 2, _payload(run_dir, "table")))
    assert isinstance(table, list)  # a table fits nothing


def _store(folder, run_dir, max_iters: dict[int, int | None]):
    """A one-arena store: the table and a rule-of-thumb network per seed, each seed's
    network with its own iteration limit."""
    folder.mkdir()
    path = folder / STORE_FILE
    with ResultsStore(path) as store:
        store.create_sweep(SWEEP_ID, CFG.to_dict(), "0.1.0")
        for seed, max_iter in max_iters.items():
            for controller, payload in (
                ("table", _payload(run_dir, "table")),
                ("nn", _payload(run_dir, max_iter=max_iter)),
            ):
                params = {"size": "rule_of_thumb"} if controller == "nn" else {}
                cond = Condition(controller, "arena1", "arena1", seed, params=params)
                cid = store.add_condition(SWEEP_ID, cond)
                for first in range(0, CFG.runs, CFG.chunk_size):
                    chunk = Chunk(f"{cid}/{first}", cid, first, CFG.chunk_size, payload)
                    out = work_first_collision(chunk)
                    rows, metrics = (
                        (out.runs, out.metrics) if isinstance(out, ChunkResult) else (out, {})
                    )
                    store.write_chunk(
                        SWEEP_ID,
                        chunk.chunk_id,
                        rows,
                        condition_id=cid,
                        first_run=first,
                        n_runs=CFG.chunk_size,
                        metrics=metrics,
                    )
    return path


def _fits_section(report: str) -> list[str]:
    lines = report.split("## The networks' fits", 1)[1].split("\n## ", 1)[0].splitlines()
    return [line for line in lines if line.startswith("| NN")]


def test_the_report_marks_a_network_that_did_not_converge(run_dir, tmp_path):
    path = _store(tmp_path / "mixed", run_dir, {0: None, 1: 2})
    report = write_report(path, SWEEP_ID, tmp_path / "mixed").read_text()
    assert _fits_section(report) == [
        "| NN (rule_of_thumb) | arena1 | 0 | yes | 259 |",
        "| NN (rule_of_thumb) | arena1 | 1 | **NO: stopped at its iteration limit** | 2 |",
    ]
    assert "**1 of 2 network fits did not converge**" in report
    row = f"| **NN (rule_of_thumb; {NOT_CONVERGED}, seed 1)** | 8 | 2 |"
    assert row in report
    # The claim about the network names it too.
    claim = next(line for line in report.splitlines() if "hundreds of steps" in line)
    assert f"**{NOT_CONVERGED} on seed 1**: that network's fit stopped at its" in claim


def _network(fits: dict[int, float]) -> ConditionGroup:
    """A rule-of-thumb network in arena1 with ``{seed: FIT_CONVERGED}`` and 4 runs a seed."""
    g = ConditionGroup("nn", "arena1", "arena1", None, None, None, {"size": "rule_of_thumb"})
    for seed, converged in fits.items():
        g.metrics[seed] = {FIT_CONVERGED: converged}
        nan = np.full(4, np.nan)
        g.seeds[seed] = SeedRuns(
            np.arange(4), np.full(4, 300), np.ones(4, bool), np.full((4, 2), np.nan), nan, nan
        )
    return g


@pytest.mark.parametrize(
    ("fits", "seeds", "whose"),
    [
        ({0: 1.0, 1: 0.0}, "seed 1", "that network's fit stopped at its"),
        ({0: 0.0, 1: 1.0, 3: 0.0}, "seeds 0, 3", "those networks' fits stopped at their"),
    ],
)
def test_unconverged_seeds_are_named_in_the_singular_or_the_plural(fits, seeds, whose):
    g = _network(fits)
    assert g.label == f"NN (rule_of_thumb; {NOT_CONVERGED}, {seeds})"
    claim = claim_nn_hundreds([g], ["arena1"], "arena1")
    assert claim is not None
    assert f"**{NOT_CONVERGED} on {seeds}**: {whose} iteration limit" in claim.evidence


def test_a_report_of_converged_networks_marks_nothing(run_dir, tmp_path):
    path = _store(tmp_path / "fine", run_dir, {0: None, 1: None})
    report = write_report(path, SWEEP_ID, tmp_path / "fine").read_text()
    assert [line.split(" | ")[3] for line in _fits_section(report)] == ["yes", "yes"]
    assert NOT_CONVERGED not in report and "did not converge**" not in report
    assert "| NN (rule_of_thumb) | 8 | 2 |" in report


def test_an_export_carries_the_fits_to_its_report(run_dir, tmp_path):
    pytest.importorskip("pyarrow")
    path = _store(tmp_path / "mixed", run_dir, {0: None, 1: 2})
    export = tmp_path / "mixed.parquet"
    assert main(["report", str(path), "--out", str(tmp_path / "a"), "--parquet", str(export)]) == 0
    assert main(["report", str(export), "--out", str(tmp_path / "b")]) == 0
    for folder in ("a", "b"):
        report = (tmp_path / folder / "report.md").read_text()
        assert f"{NOT_CONVERGED}, seed 1)**" in report, folder


def test_a_store_without_the_record_says_not_recorded(run_dir, tmp_path):
    """A store written before fits were recorded (or missing a network's first chunk)."""
    import sqlite3

    path = _store(tmp_path / "old", run_dir, {0: 2, 1: None})
    conn = sqlite3.connect(path)
    conn.execute("DELETE FROM metrics")
    conn.commit()
    conn.close()
    report = write_report(path, SWEEP_ID, tmp_path / "old").read_text()
    assert [line.split(" | ")[3] for line in _fits_section(report)] == ["not recorded"] * 2
    assert NOT_CONVERGED not in report


def test_the_thesis_checks_summary_marks_an_unconverged_network():
    from qlwr.study.thesis_checks import summary_lines

    def result(converged: bool) -> dict:
        per_seed = [
            {"seed": s, "oversized": {"converged": converged}, "rule_of_thumb": {"converged": True}}
            for s in (0, 1)
        ]
        return {
            "section": "5.4",
            "verdict": "contradicted",
            "reason": "r",
            "members": [],
            "measured": {"per_seed": per_seed},
        }

    bad = summary_lines({"oversized-nn": result(False)})[2]
    assert "contradicted (**oversized network: NOT CONVERGED on seeds 0, 1" in bad
    assert "rule-of-thumb" not in bad
    assert NOT_CONVERGED not in summary_lines({"oversized-nn": result(True)})[2]
