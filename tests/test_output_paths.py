"""An output named with ``..`` lands where the system reads it and creates no other
folder: ``--out a/../b`` writes ``b`` and leaves no ``a``."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from qlwr._files import check_output, output_path
from qlwr.cli import build_parser, main, output_arg

OUTPUT_OPTIONS = {"--out", "--csv", "--parquet", "--json", "--best", "--study", "--png"}
OUTPUT_OPTIONS |= {"--record", "--screenshot"}
"""The options that name a file or folder a command writes."""


def test_dotdot_after_a_missing_folder_cancels_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert output_path("a/../b") == Path("b")
    assert output_path(tmp_path / "a" / ".." / "b" / "c.csv") == tmp_path.resolve() / "b" / "c.csv"
    assert not (tmp_path / "a").exists()


def test_dotdot_after_a_symlink_is_the_parent_of_its_target(tmp_path, monkeypatch):
    """Where the folder exists, ``..`` means what the system makes of it, not the text."""
    (tmp_path / "x" / "y").mkdir(parents=True)
    (tmp_path / "link").symlink_to(tmp_path / "x" / "y")
    monkeypatch.chdir(tmp_path)
    assert output_path("link/../b") == output_path("x/b")
    assert output_path("link/../b") != output_path("b")  # the other way: not lexical


def test_check_output_gives_the_path_to_write(tmp_path):
    target = check_output(tmp_path / "a" / ".." / "x.csv", option="--csv", kind="a CSV")
    assert target == tmp_path.resolve() / "x.csv" and not (tmp_path / "a").exists()


def _output_actions() -> list[tuple[str, argparse.Action]]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    found = []
    for name, p in sub.choices.items():
        for action in p._actions:
            if set(action.option_strings) & OUTPUT_OPTIONS and action.type is not None:
                found.append((name, action))
    return found


def test_every_output_option_goes_through_output_arg():
    found = _output_actions()
    assert len(found) >= 15
    wrong = [f"{n} {a.option_strings[0]}" for n, a in found if a.type is not output_arg]
    assert not wrong


@pytest.mark.parametrize(
    "argv",
    [
        "arenas arena1 --png a/../b/arena.png".split(),
        "view --headless --steps 5 --controller forward --screenshot a/../b/shot.png".split(),
        "train --steps 20k --history-every 10k --quiet --out a/../b".split(),
    ],
    ids=["arenas --png", "view --screenshot", "train --out"],
)
def test_commands_write_into_b_and_create_no_a(argv, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 0
    assert not (tmp_path / "a").exists()
    assert (tmp_path / "b").is_dir() and os.listdir(tmp_path / "b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


def test_an_empty_output_name_is_refused_not_read_as_the_current_folder(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["train", "--steps", "10k", "--out", ""])
    assert exc.value.code == 2
    assert "argument --out: expected a file or folder name, got an empty string" in (
        capsys.readouterr().err
    )
    assert list(tmp_path.iterdir()) == []
