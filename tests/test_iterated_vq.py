"""Iterated vector quantisation (thesis 6.2): the nearest-centroid kernel and the
episodes against their Python twins, chunking, resume, run folders and controllers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from qlwr.learn.iterated_vq import (
    IteratedVQConfig,
    IteratedVQLearner,
    episode_result,
    load_episodes,
)
from qlwr.learn.qlearning import QLearner, QLearningConfig
from qlwr.learn.quantize import Quantizer
from qlwr.sim import World

from reference import learn as ref

ARENA1 = World("arena1")
CFG = QLearningConfig()


def ivq(seed=0, steps=3000, episodes=3) -> IteratedVQLearner:
    return IteratedVQLearner(
        ARENA1, Quantizer(), CFG, seed, steps=steps, vq=IteratedVQConfig(episodes)
    )


def test_fused_kernel_in_nearest_mode_matches_python_loop():
    grid = QLearner(ARENA1, Quantizer(), CFG, 0)
    grid.run(5000)
    voronoi = Quantizer().with_points(grid.centroids())
    lrn = QLearner(ARENA1, voronoi, CFG, 3)
    lrn.run(3000)
    want = ref.train(ARENA1, voronoi, CFG, 3, 3000)
    np.testing.assert_array_equal(lrn.q, want["q"])
    np.testing.assert_array_equal(lrn.visits, want["visits"])
    np.testing.assert_array_equal(lrn.ir_sum, want["ir_sum"])
    np.testing.assert_array_equal(lrn.pose, want["pose"])
    # The partition matters: the same seed on the grid learns another table.
    plain = QLearner(ARENA1, Quantizer(), CFG, 3)
    plain.run(3000)
    assert not np.array_equal(plain.visits, lrn.visits)


@pytest.mark.parametrize(("seed", "steps", "episodes"), [(2, 3000, 3), (5, 2501, 2)])
def test_episodes_match_python_loop(seed, steps, episodes):
    lrn = ivq(seed, steps, episodes)
    lrn.run(steps)
    want = ref.train_iterated_vq(ARENA1, Quantizer(), CFG, seed, steps, episodes)
    np.testing.assert_array_equal(lrn.q, want["q"])
    np.testing.assert_array_equal(lrn.visits, want["visits"])
    np.testing.assert_array_equal(lrn.ir_sum, want["ir_sum"])
    np.testing.assert_array_equal(lrn.quantizer.points, want["points"])
    np.testing.assert_array_equal(lrn.episodes().q, want["episode_q"])
    np.testing.assert_array_equal(lrn.pose, want["pose"])
    np.testing.assert_array_equal(lrn.rng, want["rng"])


def test_one_episode_is_the_thesis_q_learning():
    a, b = ivq(4, 2000, 1), QLearner(ARENA1, Quantizer(), CFG, 4)
    a.run(2000)
    b.run(2000)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.centroids(), b.centroids())
    assert not a.quantizer.nearest and a.episodes_done == 1


def test_an_episode_end_shows_the_episode_then_redraws_the_states_and_keeps_the_table():
    lrn = ivq(1, 3000, 3)
    lrn.run(1000)  # exactly the end of episode 0: the run still shows episode 0
    assert len(lrn.episodes()) == 0 and lrn.quantizer.points is None
    q0, visits0, centroids0 = lrn.q.copy(), lrn.visits.copy(), lrn.centroids()
    assert visits0.sum() == 1000  # what a snapshot at this step holds
    lrn.run(1)  # the next episode starts: the states are redrawn before its first step
    ep = lrn.episodes()
    assert len(ep) == 1 and ep.ends.tolist() == [1000]
    np.testing.assert_array_equal(ep.visits[0], visits0)
    np.testing.assert_array_equal(ep.centroids[0], centroids0)
    np.testing.assert_array_equal(ep.q[0], q0)
    seen = visits0 > 0
    np.testing.assert_array_equal(lrn.quantizer.points[seen], centroids0[seen])
    assert np.isnan(lrn.quantizer.points[~seen]).all()
    assert lrn.visits.sum() == 1  # the sums restarted: only the new episode's step
    lrn.run(1999)
    moved = lrn.method_summary()["movement"]
    assert [m["episode"] for m in moved] == [1, 2]
    assert all(m["states"] > 0 and m["max"] >= m["mean"] > 0 for m in moved)
    with pytest.raises(ValueError, match="ends at step 3000"):
        lrn.run(1)


def test_chunking_and_resume_change_nothing():
    whole = ivq(3, 4000, 4)
    whole.run(4000)
    parts = ivq(3, 4000, 4)
    for n in (1, 998, 2, 1700, 1299):
        parts.run(n)
    for stop in (1000, 1600):  # at an episode end, and inside an episode
        first = ivq(3, 4000, 4)
        first.run(stop)
        resumed = ivq(77, 4000, 4)
        resumed.load_state_arrays(first.state_arrays())
        resumed.run(4000 - stop)
        for other in (parts, resumed):
            np.testing.assert_array_equal(whole.q, other.q)
            np.testing.assert_array_equal(whole.rng, other.rng)
            np.testing.assert_array_equal(whole.quantizer.points, other.quantizer.points)
            np.testing.assert_array_equal(whole.vq_episode_centroids, other.vq_episode_centroids)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"vq": IteratedVQConfig(4), "steps": 3}, r"steps: expected an integer >= episodes \(4\)"),
        ({"quantizer": Quantizer().with_points(np.zeros((512, 4)))}, "grid of levels"),
    ],
)
def test_bad_learners_are_refused(kwargs, match):
    args = {"quantizer": Quantizer(), "steps": 100, "vq": IteratedVQConfig(2), **kwargs}
    with pytest.raises(ValueError, match=match):
        IteratedVQLearner(ARENA1, args["quantizer"], CFG, 0, args["steps"], args["vq"])


@pytest.mark.parametrize("episodes", [0, -1, 2.5, True])
def test_bad_episode_counts_are_refused(episodes):
    with pytest.raises(ValueError, match="episodes: expected an integer >= 1"):
        IteratedVQConfig(episodes)


def test_train_command_writes_the_episodes_and_the_partition(tmp_path):
    from qlwr.cli import main
    from qlwr.control import LWRController, TableController
    from qlwr.control.io import load_controller
    from qlwr.experiments.factory import controller_from_payload
    from qlwr.learn.trainer import load_run

    out = tmp_path / "run"
    args = ["train", "--out", str(out), "--steps", "300k", "--quiet"]
    assert main([*args, "--method", "iterated-vq", "--episodes", "3"]) == 0
    info = json.loads((out / "run.json").read_text())
    assert info["method"] == "iterated-vq" and info["config"]["vq"] == {"episodes": 3}
    summary = info["summary"]
    assert summary["episode_ends"] == [100_000, 200_000, 300_000]
    assert len(summary["states_observed"]) == 3 and len(summary["movement"]) == 2
    run = load_run(out)
    ep = load_episodes(out)
    assert run.quantizer.nearest and len(ep) == 3
    np.testing.assert_array_equal(run.points, ep.points[2])
    np.testing.assert_array_equal(run.centroids, ep.centroids[2], strict=True)
    # table:DIR quantises on the run's Voronoi cells, not on the grid.
    table = load_controller(f"table:{out}")
    rng = np.random.default_rng(0)
    obs = np.column_stack([rng.uniform(0, 255, (200, 4)), np.zeros((200, 4))])
    states = [ref.state_of(o, run.quantizer) for o in obs]
    assert [table(o) for o in obs] == [ref.greedy(run.q[s]) for s in states]
    assert states != [ref.state_of(o, Quantizer()) for o in obs]
    assert load_controller(f"lwr:{out}")(np.zeros(8)) in range(4)
    # Each episode's table is a controller of its own (the extended stage's payload).
    first = controller_from_payload({"controller": "table", "run_dir": str(out), "episode": 0})
    assert isinstance(first, TableController) and not first.quantizer.nearest
    np.testing.assert_array_equal(first.q, ep.q[0])
    lwr1 = LWRController.from_run(episode_result(run, ep, 1))
    assert lwr1(np.zeros(8)) in range(4)
    with pytest.raises(ValueError, match=r"episode: expected 0..2"):
        episode_result(run, ep, 3)
    # A finished run cannot be extended: its episodes are fractions of its steps.
    assert main([*args[:3], "--steps", "400k", "--quiet", "--resume"]) == 2
    assert main([*args[:3], "--steps", "300k", "--quiet", "--episodes", "2"]) == 2


def test_train_command_refuses_episodes_without_the_method(tmp_path, capsys):
    from qlwr.cli import main

    out = tmp_path / "run"
    assert main(["train", "--out", str(out), "--steps", "10k", "--episodes", "2"]) == 2
    assert "--episodes: only applies with --method iterated-vq" in capsys.readouterr().err
    assert not out.exists()


def test_a_snapshot_at_an_episode_end_is_that_episode(tmp_path):
    """The learning curves' snapshot at an episode end is the episode as it ended (its
    table, visits and centroids, on the partition it was learned on), not the next
    episode's redrawn states with no visits yet."""
    from qlwr.learn.iterated_vq import load_episodes
    from qlwr.learn.run_folder import load_run
    from qlwr.learn.snapshots import train_with_snapshots
    from qlwr.learn.train_config import TrainConfig

    cfg = TrainConfig.from_preset("default", steps=8_000, method="iterated-vq", seed=2)
    snaps = train_with_snapshots(cfg, tmp_path / "run", (2_000, 3_000, 8_000))
    episodes = load_episodes(tmp_path / "run")
    assert episodes.ends.tolist() == [2_000, 4_000, 6_000, 8_000]
    at_end = load_run(snaps[2_000])
    np.testing.assert_array_equal(at_end.visits, episodes.visits[0])
    np.testing.assert_array_equal(at_end.q, episodes.q[0])
    assert at_end.points is None  # still the grid of episode 0
    inside = load_run(snaps[3_000])  # inside episode 1: its own partition, fresh visits
    assert inside.points is not None and inside.visits.sum() == 1_000
