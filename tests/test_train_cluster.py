"""Training seeds through Dask: the same run folders as on local processes."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from qlwr.cli import main
from qlwr.learn.parallel import _checkpoint_progress, run_dir_for, train_many
from qlwr.learn.run_folder import load_run
from qlwr.learn.trainer import TrainConfig, open_run

CFG = TrainConfig(steps=60_000, history_every=10_000, checkpoint_every=20_000)


def _configs() -> list[TrainConfig]:
    return [dataclasses.replace(CFG, seed=s) for s in (0, 1)]


def test_a_local_dask_cluster_trains_the_same_runs(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    configs = _configs()
    seen = []
    rows = train_many(
        configs, tmp_path / "dask", workers=2, progress=seen.append, cluster="local-cluster"
    )
    train_many(configs, tmp_path / "local", workers=2)
    assert [r["seed"] for r in rows] == [0, 1] and all(r["steps"] == 60_000 for r in rows)
    for c in configs:
        a = load_run(run_dir_for(c, tmp_path / "dask"))
        b = load_run(run_dir_for(c, tmp_path / "local"))
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.visits, b.visits)
    q0 = load_run(run_dir_for(configs[0], tmp_path / "dask")).q
    assert not np.array_equal(q0, load_run(run_dir_for(configs[1], tmp_path / "dask")).q)
    for latest in seen:  # whatever the driver saw on its way, from the checkpoints
        assert all(0 < p.step <= p.target == 60_000 for p in latest.values())


def test_a_held_folder_is_refused_on_the_cluster_too(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    configs = _configs()[:1]
    train_many(configs, tmp_path, workers=1)
    with pytest.raises(RuntimeError, match="already holds a run"):
        train_many(configs, tmp_path, workers=1, cluster="local-cluster")


def test_progress_from_a_checkpoint(tmp_path: Path) -> None:
    cfg = TrainConfig(steps=40_000, history_every=10_000, checkpoint_every=20_000)
    d = str(run_dir_for(cfg, tmp_path))
    p, seen = _checkpoint_progress(cfg, d, (0, 0.0), (0, 0.0), 1.0)
    assert p is None and seen == (0, 0.0)  # nothing yet
    open_run(cfg, d, False).run(until=20_000)  # checkpointed half-way, as on a worker
    p, seen = _checkpoint_progress(cfg, d, (0, 0.0), seen, 2.0)
    assert seen == (20_000, 2.0)
    assert p.step == 20_000 and p.target == 40_000
    assert p.steps_per_s == pytest.approx(10_000.0) and p.eta_s == pytest.approx(2.0)
    # A second later, no new checkpoint: the same rate, one second less to go.
    p, seen = _checkpoint_progress(cfg, d, (0, 0.0), seen, 3.0)
    assert seen == (20_000, 2.0) and p.steps_per_s == pytest.approx(10_000.0)
    assert p.eta_s == pytest.approx(1.0) and math.isnan(p.abs_q_sum)


def test_cluster_needs_seeds_and_a_valid_spec(capsys, tmp_path: Path) -> None:
    assert (
        main(["train", "--steps", "1000", "--cluster", "local-cluster", "--out", str(tmp_path)])
        == 2
    )
    assert "--cluster: only applies with --seeds" in capsys.readouterr().err
    argv = [
        "train",
        "--steps",
        "1000",
        "--seeds",
        "2",
        "--cluster",
        "dask://x",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 2
    assert "expected 'local', 'local-cluster' or a scheduler address" in capsys.readouterr().err
