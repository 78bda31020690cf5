"""The state quantiser and the Gymnasium wrapper against their NumPy twin."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

import qlwr  # noqa: F401  (registers qlwr/TJPro-v0)
from qlwr.learn.quantize import Quantizer
from qlwr.learn.wrappers import DiscreteStateWrapper

from reference import learn as ref


def obs_of(ir, bumps=(0, 0, 0, 0)):
    return np.array([*ir, *bumps], dtype=np.float64)


def test_defaults_follow_the_thesis():
    q = Quantizer()
    assert q.n_levels == 4
    assert q.n_states == 512
    assert q.thresholds == (8.0, 30.0, 100.0)
    # the lowest level spans 0 to 8 inclusive (thesis 5.2)
    for v, level in [(0, 0), (8, 0), (8.5, 1), (9, 1), (30, 1), (31, 2), (100, 2), (101, 3)]:
        assert q.decode(q.encode(obs_of([v, 0, 0, 0])))[0][0] == level
    assert q.encode(obs_of([255, 255, 255, 255])) == 255
    assert q.encode(obs_of([0, 0, 0, 0], [0, 1, 0, 0])) == 256
    assert q.encode(obs_of([255] * 4, [1, 1, 1, 1])) == 511


def test_state_index_layout():
    q = Quantizer()
    # sensor 0 is the fastest digit, then sensors 1..3, then the bump bit
    assert q.encode(obs_of([9, 0, 0, 0])) == 1
    assert q.encode(obs_of([0, 9, 0, 0])) == 4
    assert q.encode(obs_of([0, 0, 9, 0])) == 16
    assert q.encode(obs_of([0, 0, 0, 9])) == 64
    assert q.encode(obs_of([0, 9, 31, 200], [0, 0, 0, 1])) == 256 + 4 + 32 + 192


def test_decode_inverts_encode_for_every_state():
    q = Quantizer()
    centres = q.bin_centres()
    levels = q.levels()
    codes = q.bump_codes()
    for s in range(q.n_states):
        lv, code = q.decode(s)
        assert lv == tuple(levels[s])
        assert code == codes[s]
        bumps = [code, 0, 0, 0]
        assert q.encode(obs_of(centres[s], bumps)) == s
    with pytest.raises(ValueError, match="state"):
        q.decode(512)


def test_bin_centres_and_edges():
    q = Quantizer()
    np.testing.assert_array_equal(q.level_edges()[0], [0, 8, 30, 100, 255])
    np.testing.assert_array_equal(q.bin_centres()[0], [4.0, 4.0, 4.0, 4.0])
    np.testing.assert_array_equal(q.bin_centres()[255], [177.5] * 4)
    np.testing.assert_array_equal(q.bin_centres()[1], [19.0, 4.0, 4.0, 4.0])
    np.testing.assert_array_equal(q.bin_centres()[2 * 16], [4.0, 4.0, 65.0, 4.0])


def test_bump_each_and_configurable_levels():
    q = Quantizer(thresholds=(10.0, 50.0), bump="each")
    assert q.n_levels == 3
    assert q.n_states == 3**4 * 16
    s = q.encode(obs_of([60, 0, 0, 0], [1, 0, 1, 0]))
    assert q.decode(s) == ((2, 0, 0, 0), 0b0101)
    q0 = Quantizer(n_bump=0)
    assert q0.n_states == 256
    assert q0.encode(np.array([9.0, 0, 0, 0])) == 1


def test_per_sensor_thresholds():
    q = Quantizer(thresholds=[(8, 30, 100), (8, 30, 100), (4, 15, 50), (4, 15, 50)])
    assert q.encode(obs_of([0, 0, 5, 0])) == 16
    assert q.encode(obs_of([5, 0, 0, 0])) == 0
    again = Quantizer.from_dict(q.to_dict())
    assert again == q
    np.testing.assert_array_equal(again.table, q.table)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"thresholds": (30, 8)}, "ascending"),
        ({"thresholds": ()}, "thresholds"),
        ({"thresholds": [(8, 30), (8, 30)]}, "per IR sensor"),
        ({"bump": "some"}, "bump"),
        ({"ir_max": 50.0}, "ir_max"),
        ({"n_ir": 0}, "n_ir"),
    ],
)
def test_invalid_quantizers_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Quantizer(**kwargs)


def test_encode_checks_the_shape():
    with pytest.raises(ValueError, match="obs"):
        Quantizer().encode(np.zeros(7))


@settings(max_examples=60, deadline=None)
@given(
    ir=st.lists(st.integers(0, 255), min_size=4, max_size=4),
    bumps=st.lists(st.sampled_from([0.0, 1.0]), min_size=4, max_size=4),
    bump=st.sampled_from(["any", "each"]),
    cuts=st.lists(st.integers(1, 254), min_size=1, max_size=5, unique=True),
)
def test_kernel_matches_reference(ir, bumps, bump, cuts):
    q = Quantizer(thresholds=sorted(float(c) for c in cuts), bump=bump)
    obs = obs_of(ir, bumps)
    assert q.encode(obs) == ref.state_of(obs, q)


def test_batch_encode_matches_single():
    rng = np.random.default_rng(0)
    obs = np.column_stack([rng.integers(0, 256, (500, 4)), rng.integers(0, 2, (500, 4))])
    q = Quantizer()
    batch = q.encode(obs.astype(np.float64))
    assert batch.dtype == np.int64
    assert batch.tolist() == [ref.state_of(o, q) for o in obs]


def test_wrapper_maps_env_observations():
    env = DiscreteStateWrapper(gym.make("qlwr/TJPro-v0", arena="arena1"))
    assert env.observation_space == gym.spaces.Discrete(512)
    state, _ = env.reset(seed=3)
    assert env.observation_space.contains(state)
    raw = env.unwrapped
    q = env.quantizer
    for a in [0] * 50 + [1] * 10 + [3] * 5:
        state, _, terminated, truncated, _ = env.step(a)
        assert state == q.encode(raw._robot.obs)
        assert not terminated and not truncated


def test_wrapper_rejects_a_mismatched_quantizer():
    env = gym.make("qlwr/TJPro-v0")
    with pytest.raises(ValueError, match="observation shape"):
        DiscreteStateWrapper(env, Quantizer(n_bump=2))


# --------------------------------------------------------------------------- nearest centroid
def _random_points(rng, q, missing=0.3):
    pts = rng.uniform(0, 255, (q.n_states, q.n_ir))
    pts[rng.random(q.n_states) < missing] = np.nan
    return pts


@pytest.mark.parametrize("bump", ["any", "each"])
def test_nearest_mode_matches_reference(bump):
    rng = np.random.default_rng(1)
    base = Quantizer(bump=bump)
    pts = _random_points(rng, base)
    # One bump code without any point: its observations fall back to the grid state.
    pts[base.bump_codes() == 1] = np.nan
    q = base.with_points(pts)
    obs = np.column_stack([rng.uniform(0, 255, (400, 4)), rng.integers(0, 2, (400, 4))])
    got = q.encode(obs)
    want = [ref.state_of(o, q) for o in obs]
    assert got.tolist() == want
    codes = q.bump_codes()[got]
    grid = base.encode(obs)
    assert (codes == base.bump_codes()[grid]).all()  # the bump code never changes
    assert (got[codes == 1] == grid[codes == 1]).all()
    assert (got != grid)[codes != 1].mean() > 0.5  # random points redraw most cells


def test_nearest_mode_is_the_voronoi_partition_of_its_points():
    q = Quantizer()
    voronoi = q.with_points(q.bin_centres())
    # Level 0 spans 0..8 (centre 4) and level 1 8..30 (centre 19): the Voronoi boundary
    # between the two cells is at 11.5, not at the grid's 8.
    for v, grid_state, cell in [(10.0, 1, 0), (12.0, 1, 1), (7.0, 0, 0)]:
        o = obs_of([v, 0, 0, 0])
        assert q.encode(o) == grid_state
        assert voronoi.encode(o) == cell
    assert voronoi.nearest and not q.nearest and voronoi.with_points(None) == q


def test_nearest_mode_round_trips_through_its_dict():
    rng = np.random.default_rng(2)
    q = Quantizer().with_points(_random_points(rng, Quantizer()))
    back = Quantizer.from_dict(json.loads(json.dumps(q.to_dict())))
    assert_array_equal(back.points, q.points)
    assert "points" not in Quantizer().to_dict()
    obs = np.column_stack([rng.uniform(0, 255, (50, 4)), np.zeros((50, 4))])
    assert_array_equal(back.encode(obs), q.encode(obs))


@pytest.mark.parametrize(
    "points, match",
    [
        (np.zeros((511, 4)), r"shape \(512, 4\)"),
        (np.array([[1.0, np.nan, 2.0, 3.0]] * 512), "all NaN"),
        (np.full((512, 4), np.inf), "finite"),
    ],
)
def test_invalid_points_raise(points, match):
    with pytest.raises(ValueError, match=match):
        Quantizer(points=points)
