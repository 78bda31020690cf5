"""Multi-cell designs (qlwr reproduce --design) on tiny budgets: the file's checks, the
adoption of tables trained by qlwr train, extended runs, one store, the report and
run.json, the refusal of another design on resume, and the Dask path."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.experiments.design import DesignError, load_design
from qlwr.experiments.protocol import ProtocolConfig
from qlwr.experiments.results import load_groups
from qlwr.sweeps.store import ResultsStore

REPO = Path(__file__).resolve().parents[1]
CELL_PRESET = REPO / "docs/results/thesis-scale/design/cells/thesis-fans-thesis-rewards.toml"
LOOPBACK = "127.0.0.1"

TINY = """
name = "tiny"
arenas = ["arena1"]
runs = 3
max_steps = 300
base_seed = 11
recovery_steps = 500
recovery_runs = 2
chunk_size = 3

[[cells]]
name = "small"
preset = "cells/tt.toml"
train_steps = 50_000
seeds = [0, 1]
recovery = true

[[cells]]
name = "big"
preset = "cells/tt.toml"
train_steps = 100_000
seeds = [0, 2]
extends = "small"
powers = [2.0, 3.0]

[[cells]]
name = "lit"
preset = "thesis-literal"
train_steps = 20_000
seeds = [0]

[contrasts]
small-big = { small = 1.0, big = -1.0 }
"""


def _write_design(folder: Path, text: str = TINY) -> Path:
    (folder / "cells").mkdir(parents=True, exist_ok=True)
    shutil.copy(CELL_PRESET, folder / "cells" / "tt.toml")
    (folder / "design.toml").write_text(text)
    return folder / "design.toml"


def _digest(folder: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file() and p.name != ".qlwr.lock"
    }


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A design reproduced after its first cell was trained by `qlwr train`."""
    d = tmp_path_factory.mktemp("design")
    design = _write_design(d)
    out = d / "out"
    # Cell "small" trained the way the thesis-scale cells are: qlwr train --seeds.
    rc = main(
        [
            "train",
            "--arena",
            "arena1",
            "--steps",
            "50_000",
            "--seeds",
            "2",
            "--seed",
            "0",
            "--preset",
            str(d / "cells" / "tt.toml"),
            "--out",
            str(out / "runs" / "small"),
            "--workers",
            "2",
            "--quiet",
        ]
    )
    assert rc == 0
    small = out / "runs" / "small" / "arena1__qlearning__seed0"
    before = _digest(small)
    # Two cells first, then the whole design: a resumed store gains the other cells.
    argv = ["reproduce", "--design", str(design), "--out", str(out)]
    assert main([*argv, "--cells", "small,lit"]) == 0
    shutil.copy(out / "report.md", d / "first-report.md")
    assert main([*argv, "--resume"]) == 0
    return {"dir": d, "design": design, "out": out, "small_before": before}


# --------------------------------------------------------------------------- the file
def _refused(tmp_path: Path, text: str) -> str:
    path = _write_design(tmp_path, text)
    with pytest.raises(DesignError) as exc:
        load_design(path)
    message = str(exc.value)
    assert "\n" not in message and message.startswith(f"{path}: ")
    return message


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (("runs = 3", "runs = 3\nrun = 4"), "run: unknown key"),
        (('name = "small"', 'name = "small"\ncolour = "red"'), "cells[0].colour: unknown key"),
        (("max_steps = 300\n", ""), "max_steps: missing"),
        (("train_steps = 20_000\n", ""), "cells[2].train_steps: missing"),
        (('preset = "thesis-literal"', 'preset = "no-such"'), "cells[2].preset: "),
        (('name = "lit"', 'name = "big"'), "cells[2].name: duplicate cell name 'big'"),
        (('extends = "small"', 'extends = "lit"'), "cells[1].extends: expected the name of"),
        (("seeds = [0, 2]", "seeds = [0, 0]"), "cells[1].seeds: expected distinct seeds"),
        (("train_steps = 100_000", "train_steps = 10_000"), "cells[1].extends: cell 'small'"),
        (("powers = [2.0, 3.0]", "powers = [2.0, 3.0]\ntrain_in = { arena2 = [0] }"), "train_in"),
    ],
)
def test_a_bad_design_is_refused_naming_the_file_and_the_field(tmp_path, change, field):
    old, new = change
    assert old in TINY
    assert field in _refused(tmp_path, TINY.replace(old, new, 1))


@pytest.mark.parametrize(
    ("contrast", "field"),
    [
        ("x = { nope = 1.0 }", "contrasts.x.nope: no such cell"),
        ('x = { small = "a" }', "contrasts.x.small: expected a finite number"),
        ("x = 3", "contrasts.x: expected a table of cell = weight"),
    ],
)
def test_a_bad_contrast_is_refused(tmp_path, contrast, field):
    text = TINY.replace("small-big = { small = 1.0, big = -1.0 }", contrast)
    assert field in _refused(tmp_path, text)


def test_the_report_judges_the_contrasts(tiny):
    report = (tiny["out"] / "report.md").read_text()
    section = report.split("## Across cells: contrasts of the LWR gain")[1].split("\n## ")[0]
    row = next(line for line in section.splitlines() if line.startswith("| small-big |"))
    # one seed in common at most per cell: the contrast cannot be judged
    assert "+1 x small" in row and "-1 x big" in row and "not judged" in row


def test_a_bad_preset_file_is_refused_before_any_work(tmp_path, capsys):
    path = _write_design(tmp_path)
    (tmp_path / "cells" / "tt.toml").write_text("[robot]\nturn_rad = 3.0\n")
    out = tmp_path / "out"
    assert main(["reproduce", "--design", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"{path}: cells[0].preset: " in err and "turn_rad" in err
    assert not out.exists()


def test_extends_needs_the_same_preset(tmp_path):
    text = TINY.replace(
        'preset = "cells/tt.toml"\ntrain_steps = 100_000',
        'preset = "default"\ntrain_steps = 100_000',
    )
    assert "cells[1].extends: cell 'small' learns with another configuration" in _refused(
        tmp_path, text
    )


def test_a_cell_maps_to_a_protocol_and_single_protocols_are_unchanged():
    # the fields added for designs leave a single protocol's record as it was
    assert set(ProtocolConfig().to_dict()) == set(ProtocolConfig.__dataclass_fields__) - {
        "approximators",
        "linear_powers",
        "control_seeds",
        "recovery_arenas",
        "full_arenas",
        "recovery_runs",
        "agreement_powers",
        "cell",
        "input_maps",
        "eval_preset",
    }
    design = load_design(REPO / "docs/results/thesis-scale/design/design.toml")
    primary = design.cell("primary").protocol
    assert primary.cell == "primary" and primary.train_steps == 650_000_000
    assert primary.control_seeds == (0, 1, 2, 3, 4) and primary.train_in_each_arena
    assert primary.linear_powers == (2.0,) and primary.recovery_arenas == ("arena1",)
    assert (primary.recovery_runs, primary.runs, primary.max_steps) == (4, 300, 100_000)
    fans = design.cell("fans-200M").protocol
    assert (fans.powers, fans.degrees, fans.recovery_arenas, fans.nn_sizes) == (
        (2.0,),
        (0,),
        (),
        (),
    )
    assert design.cell("literal-200M").protocol.preset == "thesis-literal"
    # the n-curve, degree 1 and the networks in arena1; table and LWR n = 2 everywhere
    from qlwr.experiments.protocol import build_conditions

    dirs = {(a, s): "unused" for a in ("arena1", "arena2", "arena3") for s in range(20)}
    by_arena: dict[tuple[str, str], set] = {}
    for pc in build_conditions(primary, dirs):
        c = pc.condition
        if c.train_seed is not None and c.params.get("experiment") != "recovery":
            key = (c.arena, c.train_arena)
            by_arena.setdefault(key, set()).add(
                (c.controller, c.power, c.degree, c.params.get("size"))
            )
    assert len(by_arena[("arena1", "arena1")]) == 1 + 10 + 1 + 2  # table, n, degree 1, nets
    for key in (("arena2", "arena1"), ("arena3", "arena1"), ("arena2", "arena2")):
        assert by_arena[key] == {("table", None, None, None), ("lwr", 2.0, 0, None)}, key


def test_recovery_runs_are_averaged_over_start_poses():
    from qlwr.control.evaluate import recovery_run
    from qlwr.experiments.protocol import _world, start_poses, work_recovery
    from qlwr.sweeps.runner import Chunk, start_seed

    payload = {
        "arena": "arena1",
        "controller": "random",
        "n_neighbors": 10,
        "recovery_steps": 3000,
        "base_seed": 5,
        "preset": "default",
        "seed": 3,
    }
    one = work_recovery(Chunk("c/recovery", "c", 0, 0, payload)).metrics
    two = work_recovery(Chunk("c/recovery", "c", 0, 0, {**payload, "recovery_runs": 2})).metrics
    from qlwr.experiments.factory import controller_from_payload

    world = _world("arena1", "default")
    pose = start_poses("arena1", 5, range(2), world.robot.radius_m, "default")[1]
    second = recovery_run(
        world, controller_from_payload(payload), tuple(pose), 3000, seed=start_seed(3, 1)
    )
    assert two["collisions"] == pytest.approx((one["collisions"] + second.collisions) / 2)
    assert two["coverage_fraction"] == pytest.approx(
        (one["coverage_fraction"] + second.coverage_fraction) / 2
    )


# --------------------------------------------------------------------------- the run
def test_tables_trained_by_qlwr_train_are_adopted(tiny):
    record = json.loads((tiny["out"] / "run.json").read_text())
    assert record["stage_status"]["small/train_arena1"] == "already done"
    assert record["stages"]["small/train_arena1"] == 0.0
    small = tiny["out"] / "runs" / "small" / "arena1__qlearning__seed0"
    assert _digest(small) == tiny["small_before"]  # neither retrained nor touched


def test_an_extended_cell_continues_the_runs_it_extends(tiny):
    from qlwr.learn.trainer import TrainConfig, Trainer, load_run

    runs = tiny["out"] / "runs"
    big = load_run(runs / "big" / "arena1__qlearning__seed0")
    assert big.config.steps == 100_000 and big.info["status"] == "complete"
    # the same table as a run trained straight through to 100,000 updates
    preset = tiny["dir"] / "cells" / "tt.toml"
    straight = Trainer(TrainConfig.from_preset(preset, arena="arena1", steps=100_000)).run()
    np.testing.assert_array_equal(big.q, straight.q)
    np.testing.assert_array_equal(big.q_last, straight.q_last)
    np.testing.assert_array_equal(big.visits, straight.visits)
    assert big.collisions_total == straight.collisions_total
    # its first half is the extended cell's run; seed 2 is not shared and trained afresh
    assert [s["to_step"] for s in big.info["timings"]["segments"]][:1] == [50_000]
    seed2 = load_run(runs / "big" / "arena1__qlearning__seed2")
    assert seed2.info["timings"]["segments"][0]["from_step"] == 0
    record = json.loads((tiny["out"] / "run.json").read_text())
    assert record["stage_status"]["big/train_arena1"] == "ran"


def test_one_store_keeps_the_cells_apart_and_shares_the_baselines(tiny):
    with ResultsStore(tiny["out"] / "results.sqlite", readonly=True) as store:
        conds = store.conditions("reproduce")
        groups = load_groups(store, "reproduce")
        metrics = store.metrics("reproduce")
    cell_seeds = {"small": {0, 1}, "big": {0, 2}, "lit": {0}}
    for c in conds:
        if c["train_seed"] is None:  # random and forward: no table
            assert c["controller"] in ("random", "forward")
        else:
            assert c["train_seed"] in cell_seeds[c["params"]["cell"]]
    baselines = {
        (c["controller"], c["params"].get("cell")) for c in conds if c["train_seed"] is None
    }
    # one pair for the cells with the first cell's robot, one for the literal robot
    assert baselines == {("random", None), ("forward", None), ("random", "lit"), ("forward", "lit")}
    tables = [g for g in groups if g.controller == "table" and g.experiment != "recovery"]
    assert sorted((g.params["cell"], sorted(g.seeds)) for g in tables) == [
        ("big", [0, 2]),
        ("lit", [0]),
        ("small", [0, 1]),
    ]
    lwr_powers = {(g.params["cell"], g.power, g.degree) for g in groups if g.controller == "lwr"}
    assert lwr_powers == {("small", 2.0, 0), ("big", 2.0, 0), ("big", 3.0, 0), ("lit", 2.0, 0)}
    recovery = {c["params"]["cell"] for c in conds if c["params"].get("experiment") == "recovery"}
    assert recovery == {"small"}
    rec = [c for c in conds if c["params"].get("experiment") == "recovery"]
    assert all("collisions_per_10k" in metrics[c["condition_id"]] for c in rec)


def test_the_report_has_a_section_per_cell_and_renders_again(tiny, capsys):
    out = tiny["out"]
    report = (out / "report.md").read_text()
    sections = report.split("\n## Cell ")
    assert [s.split("`")[1] for s in sections[1:]] == ["small", "big", "lit"]
    big = sections[2]
    across = sections[0].split("## Across cells: LWR n = 2 against the table")[1]
    assert [
        line.split(" | ")[1] for line in across.splitlines() if line.startswith("| arena1")
    ] == [
        "small",
        "big",
        "lit",
    ]
    assert "LWR n=3" in big and "LWR n=3" not in sections[1]
    assert "### The thesis' claims" in big
    for cell in ("small", "big", "lit"):
        assert (out / "cells" / cell / "report.md").exists()
        assert (out / "cells" / cell / "figures" / "convergence.png").exists()
    assert "`cells/big/figures/convergence.png`" in big
    assert (out / "cells" / "big" / "mechanism.json").exists()  # the cell with powers
    assert main(["report", str(out), "--out", str(out / "again")]) == 0
    assert (out / "again" / "report.md").read_text() == report
    assert "## Deviations from the preregistration\n\nNone recorded" in report


def test_the_report_lists_the_recorded_deviations(tiny, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(tiny["out"], out)
    (out / "deviations.md").write_text("- Cell `big` was cut to 1 seed.\n", encoding="utf-8")
    assert main(["report", str(out), "--out", str(tmp_path / "again")]) == 0
    report = (tmp_path / "again" / "report.md").read_text()
    section = report.split("## Deviations from the preregistration\n\n")[1]
    assert section.startswith("- Cell `big` was cut to 1 seed.\n")
    assert "None recorded" not in report


def test_a_cell_still_being_evaluated_is_left_out_of_the_report(tiny, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(tiny["out"], out, ignore=shutil.ignore_patterns("*.lock"))
    with contextlib.closing(sqlite3.connect(out / "results.sqlite")) as conn, conn:
        (cid,) = conn.execute(
            "SELECT condition_id FROM conditions WHERE controller = 'lwr' "
            "AND json_extract(params_json, '$.cell') = 'big' LIMIT 1"
        ).fetchone()
        conn.execute("DELETE FROM runs WHERE condition_id = ? AND run_index >= 2", (cid,))
    assert main(["report", str(out), "--out", str(tmp_path / "again")]) == 0
    report = (tmp_path / "again" / "report.md").read_text()
    sections = report.split("\n## Cell ")
    assert [s.split("`")[1] for s in sections[1:]] == ["small", "lit"]
    assert "Evaluation in progress" in sections[0] and "`big` (" in sections[0]
    across = sections[0].split("## Across cells: LWR n = 2 against the table")[1]
    assert "| big |" not in across and "| small |" in across


def test_an_interval_across_cells_does_not_depend_on_the_other_cells(tiny):
    # Each interval draws from its own bootstrap stream: computed after the other
    # cells' (the order reversed) or without them, a cell's row is the same.
    from qlwr.experiments.design_report import across_cells_lines
    from qlwr.experiments.reproduce_design import SWEEP_ID
    from qlwr.experiments.results import build_groups
    from qlwr.sweeps.store import ResultsStore

    with ResultsStore(tiny["out"] / "results.sqlite", readonly=True) as store:
        design = store.sweep(SWEEP_ID)["config"]["design"]
        groups = build_groups(
            store.conditions(SWEEP_ID), store.runs(SWEEP_ID), store.metrics(SWEEP_ID)
        )

    def row(order):
        lines = across_cells_lines(groups, {**design, "order": order})
        (found,) = [line for line in lines if "| small |" in line]
        return found

    first = row(design["order"])
    pairs = re.findall(r"\(([-\d,]+) to ([-\d,]+)\)", first)
    assert any(lo != hi for lo, hi in pairs), first  # an interval drawn, not a point
    assert row(design["order"][::-1]) == first == row(["small"])


def test_run_json_records_the_cells(tiny):
    record = json.loads((tiny["out"] / "run.json").read_text())
    assert record["command"][:3] == ["qlwr", "reproduce", "--design"]
    assert record["code_version"].startswith("0.")
    assert [c["name"] for c in record["cells"]] == ["small", "big", "lit"]
    small = record["cells"][0]
    assert (small["train_steps"], small["seeds"]) == (50_000, [0, 1])
    assert small["preset_values"]["qlearning"]["rewards"]["collision"] == -20.0
    assert (record["runs"], record["max_steps"]) == (3, 300)
    assert record["wall_s"] > 0 and record["complete"]
    assert {"small/train_arena1", "big/train_arena1", "first_collision", "report"} <= set(
        record["stages"]
    )


def test_resuming_with_another_design_is_refused_naming_each_field(tiny, tmp_path, capsys):
    out = tiny["out"]
    d = tmp_path / "other"
    design = _write_design(d, TINY.replace("train_steps = 50_000", "train_steps = 60_000"))
    text = (d / "cells" / "tt.toml").read_text().replace("collision = -20.0", "collision = -30.0")
    (d / "cells" / "tt.toml").write_text(text)
    design.write_text(design.read_text().replace("runs = 3", "runs = 4"))
    store = out / "results.sqlite"
    before = (store.stat().st_mtime_ns, sorted(p.name for p in (out / "runs").iterdir()))
    rc = main(["reproduce", "--design", str(design), "--out", str(out), "--resume"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "another design" in err
    assert "design.cells.small.train_steps: stored 50000, given 60000" in err
    assert "design.cells.small.preset_values.qlearning.rewards.collision: stored -20.0" in err
    assert "design.shared.runs: stored 3, given 4" in err
    assert before == (store.stat().st_mtime_ns, sorted(p.name for p in (out / "runs").iterdir()))


# --------------------------------------------------------------------------- Dask
ONE_CELL = """
name = "dask"
arenas = ["arena2"]
runs = 4
max_steps = 300
base_seed = 3
chunk_size = 2

[[cells]]
name = "one"
preset = "default"
train_steps = 20_000
seeds = [0]
"""


def _stop(proc: subprocess.Popen[Any]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def test_a_design_runs_through_a_dask_scheduler_and_worker(tmp_path):
    pytest.importorskip("distributed")
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.exists():
        pytest.skip("the dask command line is not installed next to this python")
    design = tmp_path / "design.toml"
    design.write_text(ONE_CELL)
    assert main(["reproduce", "--design", str(design), "--out", str(tmp_path / "a")]) == 0
    shutil.copytree(tmp_path / "a" / "runs", tmp_path / "b" / "runs")  # adopted, not retrained
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    scheduler_file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[Any]] = []
    with (tmp_path / "logs.txt").open("w") as log:
        try:
            # as docs/cluster.md starts them: everything on 127.0.0.1
            procs.append(
                subprocess.Popen(
                    [
                        str(dask_cli),
                        "scheduler",
                        "--host",
                        LOOPBACK,
                        "--port",
                        "0",
                        "--dashboard-address",
                        f"{LOOPBACK}:0",
                        "--scheduler-file",
                        str(scheduler_file),
                    ],
                    env=env,
                    stdout=log,
                    stderr=log,
                )
            )
            address, deadline = None, time.monotonic() + 60
            while address is None and time.monotonic() < deadline:
                with contextlib.suppress(FileNotFoundError, json.JSONDecodeError):
                    address = json.loads(scheduler_file.read_text())["address"]
                time.sleep(0.1)
            assert address and address.startswith(f"tcp://{LOOPBACK}:")
            procs.append(
                subprocess.Popen(
                    [
                        str(dask_cli),
                        "worker",
                        address,
                        "--no-nanny",
                        "--nthreads",
                        "1",
                        "--host",
                        LOOPBACK,
                        "--dashboard-address",
                        f"{LOOPBACK}:0",
                    ],
                    env=env,
                    stdout=log,
                    stderr=log,
                )
            )
            out_b = str(tmp_path / "b")
            argv = ["reproduce", "--design", str(design), "--out", out_b, "--cluster", address]
            assert main(argv) == 0
        finally:
            for proc in reversed(procs):
                _stop(proc)
    rows = []
    for name in ("a", "b"):
        with ResultsStore(tmp_path / name / "results.sqlite", readonly=True) as store:
            rows.append(store.runs("reproduce", as_dicts=True))
    keep = ("condition_id", "run_index", "steps", "censored", "x0")
    assert rows[0] and [{k: r[k] for k in keep} for r in rows[0]] == [
        {k: r[k] for k in keep} for r in rows[1]
    ]
    assert {r["worker"].rsplit(":", 1)[1] for r in rows[1]} == {str(procs[1].pid)}
    record = json.loads((tmp_path / "b" / "run.json").read_text())
    assert (
        record["cluster"] == address
        and record["stage_status"]["one/train_arena2"] == "already done"
    )


def test_an_experiment_file_sets_the_fields_added_for_cells(tmp_path):
    from qlwr.cli.evaluate_cmd import load_experiment

    path = tmp_path / "exp.toml"
    path.write_text(
        '[protocol]\narenas = ["arena1", "arena2"]\nseeds = [0, 1]\ncontrol_seeds = [1]\n'
        'recovery_arenas = ["arena1"]\nlinear_powers = [2.0]\nrecovery_runs = 3\n'
    )
    cfg = ProtocolConfig.from_dict(load_experiment(path))
    assert (cfg.control_seeds, cfg.recovery_arenas, cfg.linear_powers) == (
        (1,),
        ("arena1",),
        (2.0,),
    )
    assert cfg.to_dict()["recovery_runs"] == 3
    path.write_text("[protocol]\nseeds = [0]\ncontrol_seeds = [4]\n")
    with pytest.raises(ValueError, match=r"protocol\.control_seeds: expected"):
        ProtocolConfig.from_dict(load_experiment(path))


def test_a_run_folder_still_being_trained_is_refused_before_any_work(tiny, capsys):
    from qlwr._workers import FolderLock

    out = tiny["out"]
    store = out / "results.sqlite"
    before = store.stat().st_mtime_ns
    design = str(tiny["design"])
    with FolderLock(out / "runs" / "big" / "arena1__qlearning__seed2", "qlwr train"):
        assert main(["reproduce", "--design", design, "--out", str(out), "--resume"]) == 1
    err = capsys.readouterr().err
    assert "arena1__qlearning__seed2: in use by another qlwr process" in err
    assert f"PID {os.getpid()}, qlwr train" in err
    assert store.stat().st_mtime_ns == before


def test_a_subset_of_cells_reports_the_rest_as_not_evaluated(tiny):
    first = (tiny["dir"] / "first-report.md").read_text()
    assert "Not evaluated yet: `big`." in first
    assert [s.split("`")[1] for s in first.split("\n## Cell ")[1:]] == ["small", "lit"]
    record = json.loads((tiny["out"] / "run.json").read_text())
    assert record["cells_run"] == ["small", "big", "lit"]
    assert record["stage_status"]["first_collision"] == "continued"


def test_cells_are_named_and_an_unfinished_extended_cell_is_refused(tmp_path, capsys):
    design = _write_design(tmp_path)
    out = tmp_path / "out"
    argv = ["reproduce", "--design", str(design), "--out", str(out)]
    assert main([*argv, "--cells", "small,nope"]) == 2
    assert "--cells: 'nope' is no cell of" in capsys.readouterr().err
    assert main([*argv, "--cells", "big"]) == 2
    err = capsys.readouterr().err
    assert "--cells: cell 'big' extends 'small', whose run" in err and "add small" in err
    assert main(["reproduce", "--out", str(out), "--cells", "big"]) == 2
    assert "--cells: only applies with --design" in capsys.readouterr().err
    assert not out.exists()


def test_train_only_trains_the_tables_and_a_resume_evaluates_them(tmp_path, capsys):
    design = _write_design(tmp_path, TINY.split('[[cells]]\nname = "big"')[0])
    out = tmp_path / "out"
    argv = ["reproduce", "--design", str(design), "--out", str(out)]
    assert main([*argv, "--train-only"]) == 0
    assert capsys.readouterr().out.strip() == str(out / "run.json")
    trained = sorted(p.name for p in (out / "runs" / "small").iterdir())
    assert trained == ["arena1__qlearning__seed0", "arena1__qlearning__seed1"]
    assert not (out / "results.sqlite").exists() and not (out / "report.md").exists()
    record = json.loads((out / "run.json").read_text())
    assert not record["complete"] and "first_collision" not in record["stages"]
    before = _digest(out / "runs" / "small" / "arena1__qlearning__seed0")
    assert main([*argv, "--resume"]) == 0
    assert (out / "report.md").exists()
    record = json.loads((out / "run.json").read_text())
    assert record["complete"] and record["stage_status"]["small/train_arena1"] == "already done"
    assert _digest(out / "runs" / "small" / "arena1__qlearning__seed0") == before
    assert main(["reproduce", "--out", str(tmp_path / "other"), "--train-only"]) == 2
    assert "--train-only: only applies with --design" in capsys.readouterr().err


REUSE = """
name = "reuse"
arenas = ["arena1"]
runs = 3
max_steps = 300
base_seed = 11
chunk_size = 3

[[cells]]
name = "again"
preset = "cells/tt.toml"
train_steps = 50_000
seeds = [0, 1]
tables_from = "{tables}"
input_maps = ["log", "levels"]

[[cells]]
name = "quiet"
preset = "cells/tt.toml"
train_steps = 50_000
seeds = [0, 1]
tables_from = "{tables}"
eval_preset = "cells/quiet.toml"
"""


def test_a_cell_evaluates_tables_it_did_not_train_with_maps_and_another_robot(tiny, tmp_path):
    tables = tiny["out"] / "runs" / "small"
    before = {p.name: _digest(p) for p in tables.iterdir()}
    design = _write_design(tmp_path, REUSE.format(tables=tables))
    quiet = (tmp_path / "cells" / "tt.toml").read_text()
    for key in ("motion_noise = 0.03", "ir_noise = 4.0"):
        quiet = quiet.replace(key, key.split(" = ")[0] + " = 0.0")
    (tmp_path / "cells" / "quiet.toml").write_text(quiet)
    out = tmp_path / "out"
    assert main(["reproduce", "--design", str(design), "--out", str(out)]) == 0
    assert not (out / "runs").exists()  # nothing trained
    assert {p.name: _digest(p) for p in tables.iterdir()} == before  # the tables only read
    with ResultsStore(out / "results.sqlite", readonly=True) as store:
        groups = load_groups(store, "reproduce")
    with ResultsStore(tiny["out"] / "results.sqlite", readonly=True) as store:
        earlier = load_groups(store, "reproduce")

    def steps(gs, cell, controller, measure="steps", **match):
        (g,) = [
            g
            for g in gs
            if g.params.get("cell") == cell
            and g.controller == controller
            and g.experiment != "recovery"
            and all(g.params.get(k) == v for k, v in match.items())
            and (controller != "lwr" or g.power == 2.0)
        ]
        return {s: getattr(r, measure).tolist() for s, r in g.seeds.items()}

    # The same tables, poses and protocol: the same runs as where they were trained.
    assert steps(groups, "again", "table") == steps(earlier, "small", "table")
    assert steps(groups, "again", "table", "metres") == steps(earlier, "small", "table", "metres")
    assert steps(groups, "again", "lwr", input_map=None) == steps(earlier, "small", "lwr")
    maps = {g.params.get("input_map") for g in groups if g.controller == "lwr"}
    assert maps == {None, "log", "levels"}
    assert {g.label for g in groups if g.params.get("input_map") == "log"} == {
        "LWR n=2 deg 0 (log)"
    }
    # Without noise the robot does otherwise, from the same poses.
    quiet_m = steps(groups, "quiet", "table", "metres")
    assert quiet_m != steps(groups, "again", "table", "metres")
    # A budget the tables were not trained to is refused before any work.
    wrong = _write_design(
        tmp_path / "wrong", REUSE.format(tables=tables).replace("50_000", "60_000")
    )
    (tmp_path / "wrong" / "cells" / "quiet.toml").write_text(quiet)
    assert main(["reproduce", "--design", str(wrong), "--out", str(tmp_path / "o2")]) == 2
    assert not (tmp_path / "o2").exists()


def test_a_dangling_deviations_link_is_refused_in_one_line(tiny, tmp_path, capsys):
    out = tmp_path / "copy"
    shutil.copytree(tiny["out"], out, ignore=shutil.ignore_patterns("*.lock"))
    (out / "deviations.md").symlink_to(tmp_path / "gone.md")
    assert main(["report", str(out), "--out", str(tmp_path / "again")]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "deviations.md: a link to" in err and "which does not exist" in err


def test_empty_cells_and_repeated_agreement_powers_are_refused(tmp_path, capsys):
    design = _write_design(tmp_path)
    argv = ["reproduce", "--design", str(design), "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit):
        main([*argv, "--cells", " , "])
    assert "expected one or more cell names" in capsys.readouterr().err
    message = _refused(
        tmp_path,
        TINY.replace("powers = [2.0, 3.0]", "powers = [2.0, 3.0]\nagreement_powers = [2.0, 2.0]"),
    )
    assert "agreement_powers" in message and "distinct" in message
    assert not (tmp_path / "o").exists()


def test_each_cell_names_the_code_versions_that_evaluated_it(tiny):
    from qlwr.experiments.design_report import evaluating_versions

    record = json.loads((tiny["out"] / "run.json").read_text())
    versions = evaluating_versions(tiny["out"])
    assert set(versions) == {"small", "big", "lit"}
    assert versions["small"][-1] == record["code_version"]
    small = (tiny["out"] / "cells" / "small" / "report.md").read_text()
    assert f"Evaluated by the invocations on code version `{record['code_version']}`" in small
