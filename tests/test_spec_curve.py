"""The specification curve: each specification's verdict both ways, the choices that
decide the sign, the hypotheses, the files written and the plot's pixels."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.experiments.spec_curve import CurveError, load_curve, measure_curve, summary
from qlwr.sweeps.store import ResultsStore
from qlwr.sweeps.store_schema import Condition

CAP = 20_000
RUNS = 40
SEEDS = 5


def _rows(rng, steps, stalled, onset):
    """Runs of about ``steps`` steps; the first ``stalled`` share reach the cap stalled
    from step ``onset``."""
    rows = []
    k = int(stalled * RUNS)
    for i in range(RUNS):
        cens = i < k
        n = CAP if cens else int(min(CAP - 1, max(1, steps + rng.integers(-300, 300))))
        rows.append(
            {
                "run_index": i,
                "start_seed": i,
                "x0": 1.0,
                "y0": 1.0,
                "theta0": 0.0,
                "steps": n,
                "censored": int(cens),
                "collision_x": None if cens else 2.0,
                "collision_y": None if cens else 2.0,
                "metres": n * 0.01,
                "tail_extent_m": 0.0 if cens else None,
                "stall_onset": onset if cens else 0,
            }
        )
    return rows


def _store(path: Path, cells: dict[str, dict], skip_seed: str | None = None) -> Path:
    """A store of design cells: per cell, the table's and LWR's steps, stall share and
    onset (and optionally an LWR on another scale); with ``skip_seed``, that cell's last
    seed of LWR is left out (an evaluation part way)."""
    rng = np.random.default_rng(0)
    design = {
        "shared": {"runs": RUNS},
        "cells": {c: {"seeds": list(range(SEEDS))} for c in cells},
    }
    with ResultsStore(path) as store:
        store.create_sweep("reproduce", {"design": design}, "0.1.0+gtest")
        for cell, spec in cells.items():
            arenas = spec.get("arenas", ["arena1", "arena2"])
            for arena in arenas:
                for seed in range(SEEDS):
                    jitter = 1.0 + 0.02 * (seed - 2)
                    kinds = [("table", None, spec["table"]), ("lwr", None, spec["lwr"])]
                    kinds += [("lwr", m, v) for m, v in spec.get("maps", {}).items()]
                    for controller, imap, (steps, stalled, onset) in kinds:
                        params = {"cell": cell, **({"input_map": imap} if imap else {})}
                        lwr = controller == "lwr"
                        cond = Condition(
                            controller,
                            arena,
                            arenas[0],
                            seed,
                            power=2.0 if lwr else None,
                            degree=0 if lwr else None,
                            kernel="inverse_distance" if lwr else None,
                            params=params,
                        )
                        if cell == skip_seed and lwr and seed == SEEDS - 1:
                            continue
                        cid = store.add_condition("reproduce", cond)
                        rows = _rows(rng, steps * jitter, stalled, onset)
                        store.write_chunk("reproduce", f"{cid}/0", rows, condition_id=cid)
    return path


CURVE = """
name = "test"
cap = 20_000
reference = "ref"
arenas = ["arena1", "arena2"]

[[specs]]
name = "ref"
choice = "reference"
value = "as is"
store = "a.sqlite"
cell = "ref"

[[specs]]
name = "stalls"
choice = "noise"
value = "early stalls"
store = "a.sqlite"
cell = "stalls"

[[specs]]
name = "mapped"
choice = "metric"
value = "log"
store = "a.sqlite"
cell = "ref"
input_map = "log"
hypothesis = "R2"

[[specs]]
name = "later"
choice = "arenas"
value = "not yet"
store = "missing.sqlite"
cell = "x"
"""


@pytest.fixture(scope="module")
def curve(tmp_path_factory):
    d = tmp_path_factory.mktemp("curve")
    _store(
        d / "a.sqlite",
        {
            # LWR ahead of the table, no stalls.
            "ref": {
                "table": (3000, 0.0, 0),
                "lwr": (4000, 0.0, 0),
                "maps": {"log": (5000, 0.0, 0)},
            },
            # LWR "ahead" only while its stalls count as survival: a fifth stall at step 200.
            "stalls": {"table": (3000, 0.0, 0), "lwr": (2500, 0.2, 200)},
        },
    )
    (d / "curve.toml").write_text(CURVE)
    return load_curve(d / "curve.toml")


def test_each_specification_gets_its_verdict_and_the_sign_deciding_choice(curve):
    result = measure_curve(curve)
    assert result.at("ref", 0).verdict == "ahead"
    assert result.at("ref", 0).estimate == pytest.approx(1000, abs=150)
    assert result.at("stalls", 0, "onset").verdict == "behind"
    assert result.at("stalls", 0, "censored").verdict == "ahead"  # stalls as survival
    assert result.at("stalls", 0, "onset").stalled_lwr == pytest.approx(0.2)
    assert result.at("mapped", 1).verdict == "ahead"
    later = result.at("later", 0)
    assert later.verdict == "not evaluated yet" and "missing.sqlite" in later.reason
    s = summary(result, "onset")["positions"][0]
    assert s["counts"]["ahead"] == 2 and s["counts"]["behind"] == 1
    assert s["decides"] == ["noise: early stalls"]
    assert summary(result, "censored")["positions"][0]["decides"] == []
    (r2,) = result.hypotheses
    assert r2["hypothesis"] == "R2" and r2["verdict"] == "reproduced"
    assert r2["estimate"] == pytest.approx(1000, abs=150) and r2["low"] > 0


def test_the_command_writes_the_table_the_json_and_a_plot(curve, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["robustness", str(curve.path), "--out", str(out)]) == 0
    report = (out / "curve.md").read_text()
    assert "Choices that decide the sign: noise: early stalls" in report
    assert "| later | arenas | not yet | arena1 | - | - | not evaluated yet" in report
    data = json.loads((out / "curve.json").read_text())
    assert data["summary"]["onset"]["positions"][0]["decides"] == ["noise: early stalls"]
    from PIL import Image

    img = np.asarray(Image.open(out / "curve.png").convert("RGB")).astype(int)
    assert img.shape[0] > 400 and img.shape[1] > 600
    green = (np.abs(img - [0x2A, 0x7F, 0x3F]).sum(axis=2) < 40).sum()
    red = (np.abs(img - [0xB2, 0x18, 0x2B]).sum(axis=2) < 40).sum()
    assert green > 50 and red > 20  # ahead and behind markers drawn
    # The folder of another command is refused before anything is written.
    other = tmp_path / "other"
    other.mkdir()
    (other / "run.json").write_text("{}")
    assert main(["robustness", str(curve.path), "--out", str(other)]) == 2
    assert "holds run.json, the folder of another command" in capsys.readouterr().err
    assert sorted(p.name for p in other.iterdir()) == ["run.json"]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (("cap = 20_000", "cap = 0"), "cap: expected an integer >= 1"),
        (('reference = "ref"', 'reference = "nope"'), "reference: expected the name"),
        (('input_map = "log"', 'input_map = "sqrt"'), "specs[2].input_map: expected one of"),
        (('cell = "x"', 'cell = "x"\ncolour = 1'), "specs[3].colour: unknown key"),
        (('name = "later"', 'name = "ref"'), "specs[3].name: duplicate specification"),
    ],
)
def test_a_bad_curve_file_is_refused_naming_the_field(tmp_path, change, field):
    path = tmp_path / "curve.toml"
    path.write_text(CURVE.replace(*change))
    with pytest.raises(CurveError) as exc:
        load_curve(path)
    assert str(exc.value).startswith(f"{path}: ") and field in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_cell_part_way_through_its_evaluation_is_not_read(tmp_path):
    _store(tmp_path / "a.sqlite", {"ref": {"table": (3000, 0.0, 0), "lwr": (4000, 0.0, 0)}}, "ref")
    (tmp_path / "curve.toml").write_text(CURVE)
    result = measure_curve(load_curve(tmp_path / "curve.toml"))
    p = result.at("ref", 0)
    assert p.verdict == "not evaluated yet" and math.isnan(p.estimate)
    assert "evaluation of cell 'ref' is not complete (4 of 5 seeds" in p.reason
