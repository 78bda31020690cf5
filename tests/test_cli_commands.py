"""The subcommands no other test runs, through the real entry point."""

from __future__ import annotations

import json

import numpy as np

from qlwr.cli import COMMANDS, build_parser, main


def test_every_command_is_registered():
    names = set(build_parser()._subparsers._group_actions[0].choices)
    assert set(COMMANDS) <= names


def test_arenas_lists_describes_and_draws(tmp_path, capsys):
    assert main(["arenas"]) == 0
    listing = capsys.readouterr().out
    assert all(a in listing for a in ("arena1", "arena2", "arena3"))
    png = tmp_path / "a.png"
    assert main(["arenas", "arena2", "--png", str(png), "--rays"]) == 0
    assert "arena2" in capsys.readouterr().out
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    assert img.shape[0] > 100 and np.ptp(img[..., :3]) > 0.5  # a drawing, not a blank


def test_demo_runs_and_times_the_simulator(tmp_path, capsys):
    assert main(["demo", "--steps", "20000", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "20,000 random steps" in out and "steps/s" in out
    assert (tmp_path / "arena1.png").stat().st_size > 5000


def test_bench_json(capsys):
    argv = ["bench", "--only", "kernel_steps_per_s", "--scale", "0.02", "--json"]
    assert main([*argv, "--preset", "thesis-literal"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["kernel_steps_per_s"] > 0 and result["rays_per_step"] == 24
    assert result["kernel_steps_per_s_reference"] > 0
    assert main(["bench", "--only", "nope"]) == 2


def test_bench_prints_each_reference_below_its_rate(capsys):
    argv = ["bench", "--only", "kernel_steps_per_s", "env_steps_per_s", "--scale", "0.02"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    at = next(i for i, line in enumerate(lines) if "kernel_steps_per_s" in line)
    assert "without the scan cache" in lines[at + 1] and "(cached: " in lines[at + 1]
    assert sum("without the scan cache" in line for line in lines) == 1  # env: none


def test_bench_thorough_goes_with_hashes(capsys):
    assert main(["bench", "--thorough"]) == 2
    assert "--thorough goes with --hashes" in capsys.readouterr().err


def test_warmup_compiles(capsys):
    assert main(["warmup"]) == 0
    assert capsys.readouterr().out.strip()
