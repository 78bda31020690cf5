"""What the installed package says of itself: its licence and its type information."""

from __future__ import annotations

from importlib import metadata, resources
from pathlib import Path


def test_the_licence_is_declared_and_shipped():
    meta = metadata.metadata("qlwr")
    assert meta["License-Expression"] == "MIT"
    licence = Path(__file__).resolve().parents[1] / "LICENSE"
    assert licence.read_text().startswith("MIT License")


def test_the_package_is_marked_typed():
    assert resources.files("qlwr").joinpath("py.typed").is_file()
