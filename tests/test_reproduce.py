"""The reproduction pipeline end to end on tiny budgets: evaluate, resume, report."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from qlwr.analysis.verdicts import VERDICTS
from qlwr.cli import main
from qlwr.experiments.protocol import ProtocolConfig, build_conditions
from qlwr.experiments.results import load_groups
from qlwr.sweeps.store import ResultsStore

TINY = """
[protocol]
arenas = ["arena1", "arena3"]
seeds = [0, 1]
train_steps = 1000000
runs = 12
max_steps = 3000
chunk_size = 6
powers = [1.0, 2.0]
degrees = [0]
gaussian_bandwidths = []
nn_sizes = ["rule_of_thumb"]
recovery_steps = 4000
"""


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiny")
    (d / "exp.toml").write_text(TINY)
    rc = main(["evaluate", str(d / "exp.toml"), "--out", str(d / "out")])
    assert rc == 0
    # The record of this first invocation; a later --resume rewrites run.json.
    shutil.copy(d / "out" / "run.json", d / "first-run.json")
    return d


def test_store_holds_every_run_with_a_consistent_outcome(tiny_run):
    with ResultsStore(tiny_run / "out" / "results.sqlite") as store:
        conds = store.conditions("reproduce")
        runs = store.runs("reproduce")
        metrics = store.metrics("reproduce")
    first = [c for c in conds if c["params"].get("experiment") != "recovery"]
    assert len(runs) == 12 * len(first)
    cens = runs["censored"]
    assert np.all(runs["steps"][cens] == 3000)
    assert np.all((runs["steps"][~cens] >= 1) & (runs["steps"][~cens] <= 3000))
    assert np.isfinite(runs["collision_x"][~cens]).all()
    assert np.isnan(runs["collision_x"][cens]).all()
    # Paired design: run i starts from the same pose under every condition of an arena.
    arena_of = {c["condition_id"]: c["arena"] for c in conds}
    for arena in ("arena1", "arena3"):
        sel = np.array([arena_of[c] == arena for c in runs["condition_id"]])
        for i in range(12):
            x0 = runs["x0"][sel & (runs["run_index"] == i)]
            assert np.all(x0 == x0[0])
    # Recovery runs stored their metrics.
    rec = [c for c in conds if c["params"].get("experiment") == "recovery"]
    assert rec and all("coverage_fraction" in metrics[c["condition_id"]] for c in rec)


def test_forward_hits_walls_fast_and_random_lasts_longer(tiny_run):
    with ResultsStore(tiny_run / "out" / "results.sqlite") as store:
        groups = load_groups(store, "reproduce")
    groups = [g for g in groups if g.experiment == "first_collision" and g.arena == "arena1"]
    fwd = next(g for g in groups if g.controller == "forward")
    rnd = next(g for g in groups if g.controller == "random")
    f_steps, f_cens = fwd.all_steps()
    r_steps, _ = rnd.all_steps()
    assert not f_cens.any()  # driving straight always ends at a wall
    assert np.median(f_steps) < 1000
    assert r_steps.mean() > 3 * f_steps.mean()


def test_report_lists_claims_tables_and_figures(tiny_run):
    report = (tiny_run / "out" / "report.md").read_text()
    assert "## The thesis' claims" in report
    claims = report.split("## The thesis' claims")[1].split("\n## ")[0]
    verdicts = [line for line in claims.splitlines() if line.startswith("| ") and "**" in line]
    assert len(verdicts) >= 6  # LWR vs table in steps and in metres among them
    assert any("in metres travelled" in line for line in verdicts)
    assert "## Does the learned behaviour do the task? (4.1)" in report
    assert "| stalled | mean metres |" in report
    assert "stalled runs scored as failures" in claims
    assert all(any(f"**{v}**" in line for v in VERDICTS) for line in verdicts)
    assert "## arena3, Q-tables learned in arena1" in report
    assert "## arena3, Q-tables learned in arena3" in report
    figs = tiny_run / "out" / "figures"
    for name in (
        "arenas",
        "power_curve",
        "survival",
        "survival_metres",
        "collisions_arena1",
        "convergence",
        "coverage_lwr",
        "boundary_smoothing",
        "ir_rays",
        "arena_comparison",
    ):
        data = (figs / f"{name}.png").read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name


STAGES = ["train_arena1", "train_arena3", "first_collision", "recovery", "mechanism", "report"]


def test_run_json_records_command_protocol_stages_and_machine(tiny_run):
    record = json.loads((tiny_run / "first-run.json").read_text())
    exp = str(tiny_run / "exp.toml")
    assert record["command"] == ["qlwr", "evaluate", exp, "--out", str(tiny_run / "out")]
    assert record["code_version"].startswith("0.")
    assert (record["preset"], record["train_steps"], record["seeds"]) == ("default", 10**6, [0, 1])
    assert (record["runs"], record["max_steps"]) == (12, 3000)
    assert record["protocol"]["arenas"] == ["arena1", "arena3"]
    assert list(record["stages"]) == STAGES
    assert set(record["stage_status"].values()) == {"ran"}
    assert all(s > 0 for s in record["stages"].values())
    assert sum(record["stages"].values()) <= record["wall_s"]
    assert record["complete"] is True and record["resumed"] is False
    assert record["earlier_runs"] == []
    machine = record["machine"]
    assert set(machine) >= {"platform", "cpu", "cores", "python", "numpy", "numba"}
    assert machine["cores"] >= 1 and machine["numpy"] == np.__version__
    # What the report was given besides the store, for `qlwr report` and the export.
    assert record["report"]["notes"][0].startswith("This run took")
    assert "convergence.png" in record["report"]["figures"].values()


def test_rerun_needs_resume_and_resume_adds_nothing(tiny_run, capsys):
    out = tiny_run / "out"
    with ResultsStore(out / "results.sqlite") as store:
        before = len(store.runs("reproduce"))
    assert main(["evaluate", str(tiny_run / "exp.toml"), "--out", str(out)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["evaluate", str(tiny_run / "exp.toml"), "--out", str(out), "--resume"]) == 0
    with ResultsStore(out / "results.sqlite") as store:
        assert len(store.runs("reproduce")) == before
    # Finished stages count as resumed and 0 s, not as the time they took before.
    record = json.loads((out / "run.json").read_text())
    assert record["resumed"] is True and record["complete"] is True
    assert {k: v for k, v in record["stage_status"].items() if k != "report"} == {
        k: "already done" for k in STAGES[:-1]
    }
    assert all(record["stages"][k] == 0 for k in STAGES[:-1]) and record["stages"]["report"] > 0
    assert record["earlier_runs"][-1]["complete"] is True
    assert "done by an earlier, interrupted one" in (out / "report.md").read_text()


def test_report_rendered_from_the_export_is_the_report(tiny_run, tmp_path):
    """The committed numbers cannot drift from the committed data: the report that
    `qlwr report` renders from the export alone is the reproduction's report."""
    out = tiny_run / "out"
    export = tmp_path / "runs.parquet"
    store_argv = ["report", str(out / "results.sqlite"), "--out", str(tmp_path / "from-store")]
    assert main([*store_argv, "--parquet", str(export)]) == 0
    assert main(["report", str(export), "--out", str(tmp_path / "from-export")]) == 0
    original = (out / "report.md").read_text()
    assert (tmp_path / "from-store" / "report.md").read_text() == original
    assert (tmp_path / "from-export" / "report.md").read_text() == original
    # A folder holding only the export renders it too, and every listed figure is there.
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(export, alone / "runs.parquet")
    assert main(["report", str(alone)]) == 0
    assert (alone / "report.md").read_text() == original
    # The figures drawn from the data are drawn again; those of the trained tables are
    # images the export does not carry (they are copied when found beside it).
    listed = {
        line.split("`figures/")[1].rstrip("`")
        for line in original.splitlines()
        if "`figures/" in line
    }
    of_tables = set(json.loads((out / "run.json").read_text())["report"]["figures"].values())
    drawn = tmp_path / "from-export" / "figures"
    assert listed > of_tables and all((drawn / name).exists() for name in listed - of_tables)
    assert all((tmp_path / "from-store" / "figures" / name).exists() for name in listed)
    with ResultsStore(out / "results.sqlite") as store:
        n_runs = len(store.runs("reproduce"))
    assert export.stat().st_size < 60 * n_runs + 200_000  # runs plus arenas and results


def test_report_command_renders_and_exports(tiny_run, tmp_path):
    csv = tmp_path / "runs.csv"
    rc = main(
        [
            "report",
            str(tiny_run / "out" / "results.sqlite"),
            "--out",
            str(tmp_path),
            "--csv",
            str(csv),
        ]
    )
    assert rc == 0
    assert (tmp_path / "report.md").exists()
    lines = csv.read_text().splitlines()
    with ResultsStore(tiny_run / "out" / "results.sqlite") as store:
        assert len(lines) == 1 + len(store.runs("reproduce"))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[protocol]\nrunz = 3\n", "protocol.runz: unknown key"),
        ("[protocol]\nruns = 'many'\n", "protocol.runs: expected int"),
        ("[protocol]\nseeds = 3\n", "protocol.seeds: expected a list"),
        ("[other]\n", "unknown tables"),
        ("[protocol\n", "TOML syntax"),
    ],
)
def test_bad_experiment_files_name_file_and_field(tmp_path, capsys, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["evaluate", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and match in err
    assert not (tmp_path / "out" / "results.sqlite").exists()


def test_conditions_cover_the_thesis_protocol():
    cfg = ProtocolConfig()
    run_dirs = {(a, s): f"runs/{a}/{s}" for a in cfg.arenas for s in cfg.seeds}
    planned = build_conditions(cfg, run_dirs)
    main_lwr = [
        p
        for p in planned
        if p.condition.controller == "lwr"
        and p.kind != "recovery"
        and p.condition.arena == "arena1"
        and p.condition.train_arena == "arena1"
    ]
    powers = {
        (p.condition.power, p.condition.degree)
        for p in main_lwr
        if p.condition.kernel == "inverse_distance"
    }
    expected = {
        (n, d)
        for n in (0.5, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0, 4.0, 6.0)
        for d in (0, 1)
    }
    assert powers == expected
    assert cfg.runs >= 300 and len(cfg.seeds) >= 5 and cfg.max_steps == 100_000
    kinds = {p.condition.controller for p in planned}
    assert kinds == {"random", "forward", "table", "lwr", "knn", "kernel", "nn"}
    # every arena is evaluated with tables learned in arena1 and in itself
    pairs = {
        (p.condition.arena, p.condition.train_arena)
        for p in planned
        if p.condition.controller == "table"
    }
    assert pairs >= {
        ("arena1", "arena1"),
        ("arena2", "arena1"),
        ("arena2", "arena2"),
        ("arena3", "arena1"),
        ("arena3", "arena3"),
    }


DASK_TINY = """
[protocol]
arenas = ["arena2"]
seeds = [0]
train_steps = 500000
train_in_each_arena = false
runs = 6
max_steps = 2000
chunk_size = 3
powers = [2.0]
degrees = [0]
gaussian_bandwidths = []
nn_sizes = []
recovery_steps = 2000
"""


def test_dask_cluster_on_loopback_gives_the_same_rows(tmp_path):
    pytest.importorskip("distributed")
    (tmp_path / "exp.toml").write_text(DASK_TINY)
    assert main(["evaluate", str(tmp_path / "exp.toml"), "--out", str(tmp_path / "a")]) == 0
    assert (
        main(
            [
                "evaluate",
                str(tmp_path / "exp.toml"),
                "--out",
                str(tmp_path / "b"),
                "--cluster",
                "local",
            ]
        )
        == 0
    )
    rows = []
    for name in ("a", "b"):
        with ResultsStore(tmp_path / name / "results.sqlite") as store:
            r = store.runs("reproduce")
        rows.append(r[["condition_id", "run_index", "steps", "censored", "x0"]])
    assert len(rows[0]) > 0
    np.testing.assert_array_equal(rows[0], rows[1])


# --------------------------------------------------------------------------- coverage figure
def _coloured_share(png) -> float:
    """Share of the image's pixels that are strongly coloured (the viridis heat map)."""
    import matplotlib.image as mpimg

    rgb = mpimg.imread(png)[..., :3]
    return float(((rgb.max(axis=2) - rgb.min(axis=2)) > 0.25).mean())


def test_coverage_figure_shows_the_heat_map(tmp_path):
    from qlwr.experiments.figures import fig_coverage
    from qlwr.sim.arena import load_arena

    arena = load_arena("arena1")
    _, _, free = arena.free_grid(0.085, 0.05)
    xmin, ymin, _, _ = arena.bounds
    extent = [xmin, xmin + free.shape[1] * 0.05, ymin, ymin + free.shape[0] * 0.05]
    full = fig_coverage(arena, free.astype(np.int64) * 50, extent, tmp_path / "full.png", "t")
    none = fig_coverage(arena, np.zeros_like(free, dtype=np.int64), extent, tmp_path / "0.png", "t")
    # Visits everywhere colour most of the floor; no visits leave only the colour bar.
    assert _coloured_share(full) > 0.3
    assert _coloured_share(none) < 0.1


# --------------------------------------------------------------------------- another protocol
def test_a_store_of_another_protocol_is_refused_naming_each_field(tmp_path, capsys):
    from qlwr._json import config_differences
    from qlwr.experiments.reproduce import STORE_FILE, SWEEP_ID
    from qlwr.sweeps.store_schema import StoreError

    stored = ProtocolConfig.quick().to_dict()
    with ResultsStore(tmp_path / STORE_FILE) as store:
        store.create_sweep(SWEEP_ID, stored, "0.1.0")
        given = {**stored, "runs": 61, "powers": (2.0,), "preset": "thesis-literal"}
        with pytest.raises(StoreError, match="different configuration") as err:
            store.create_sweep(SWEEP_ID, given, "0.1.0", resume=True)
    message = str(err.value)
    assert "runs: stored 60, given 61" in message
    assert "powers: stored [0.5,1.0,1.5,2.0,2.5,3.0,6.0], given [2.0]" in message
    assert 'preset: stored "default", given "thesis-literal"' in message
    assert config_differences({"a": {"b": 1}}, {"a": {"b": 2}, "c": 3}) == [
        "a.b: stored 1, given 2",
        "c: stored missing, given 3",
    ]
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = ["reproduce", "--quick", "--preset", "thesis-literal", "--out", str(tmp_path)]
    assert main([*argv, "--resume"]) == 2
    err_text = capsys.readouterr().err
    assert 'preset: stored "default", given "thesis-literal"' in err_text
    assert str(tmp_path / STORE_FILE) in err_text
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # refused before any work


def test_a_figure_without_labelled_curves_draws_no_legend_and_no_warning(tmp_path):
    import warnings

    from qlwr.experiments.figures import fig_power

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = fig_power([], "arena1", "arena1", tmp_path / "power.png")
    assert path.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"arenas": ("arena1", "arena1")}, "protocol.arenas: expected distinct values"),
        ({"degrees": (0, 0)}, "protocol.degrees: expected distinct values"),
        ({"nn_sizes": ("oversized", "oversized")}, "protocol.nn_sizes: expected distinct"),
        ({"seeds": (2**63,)}, r"protocol.seeds: expected seeds < 2\*\*63"),
        ({"base_seed": 2**64}, r"protocol.base_seed: expected seeds < 2\*\*63"),
    ],
)
def test_a_protocol_with_duplicates_or_huge_seeds_is_refused(changes, match):
    with pytest.raises(ValueError, match=match):
        ProtocolConfig(**changes)
