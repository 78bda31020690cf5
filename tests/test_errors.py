"""Every error type of the package crosses a process boundary as itself (issue: a
worker's ArenaError used to arrive as BrokenProcessPool)."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest

from qlwr.control.io import ControllerFileError
from qlwr.learn.checkpoint import CheckpointError
from qlwr.presets import PresetError
from qlwr.sim.arena import ArenaError, load_arena
from qlwr.study.tune import StudyFileError
from qlwr.sweeps.runner import ChunkError, SweepAborted
from qlwr.sweeps.store_schema import StoreError

ERRORS = [
    ArenaError("arena file x.toml", "wall.vertices", "too few", "at least 3 vertices"),
    CheckpointError("/tmp/run/checkpoint.npz", "checksum mismatch"),
    ControllerFileError("/tmp/c.npz", "unknown kind"),
    PresetError("preset file p.toml", "[robot] radius", "unknown key"),
    StoreError("runs: bad row"),
    StudyFileError("study file s.sqlite: damaged"),
    SweepAborted("worker died"),
    ChunkError("c1", "ValueError: x", "Traceback ..."),
]


@pytest.mark.parametrize("err", ERRORS, ids=lambda e: type(e).__name__)
def test_round_trip(err):
    again = pickle.loads(pickle.dumps(err))
    assert type(again) is type(err) and str(again) == str(err)
    assert vars(again) == vars(err)


def test_a_workers_arena_error_reaches_the_parent(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[wall]\nvertices = [[0, 0], [1, 0]]\n")
    with ProcessPoolExecutor(1) as pool, pytest.raises(ArenaError, match=r"bad\.toml") as info:
        pool.submit(load_arena, str(bad)).result()
    assert info.value.field.startswith("wall")
