"""The native vector env: the same robots as N single envs, stepped by one kernel."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import qlwr  # noqa: F401  (registers qlwr/TJPro-v0)
from qlwr.vector_env import TJProVectorEnv


def make_pair(n, **kwargs):
    native = gym.make_vec("qlwr/TJPro-v0", num_envs=n, **kwargs)
    sync = gym.make_vec("qlwr/TJPro-v0", num_envs=n, vectorization_mode="sync", **kwargs)
    return native, sync


def test_make_vec_gives_the_native_env():
    envs = gym.make_vec("qlwr/TJPro-v0", num_envs=3)
    assert isinstance(envs.unwrapped, TJProVectorEnv)
    assert envs.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 8) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    envs.close()


@pytest.mark.parametrize("preset", ["default", "thesis-literal"])
def test_same_as_sync_vector_env_of_single_envs(preset):
    # Same seeds, same actions: the same observations, rewards and episode ends, step
    # by step, across several truncations and autoresets.
    n, horizon = 5, 150
    native, sync = make_pair(n, preset=preset, max_episode_steps=horizon)
    o1, _ = native.reset(seed=42)
    o2, _ = sync.reset(seed=42)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    n_truncated = 0
    n_collided = 0
    for _ in range(3 * horizon + 5):
        a = np.where(rng.random(n) < 0.8, 0, rng.integers(0, 4, n))  # mostly forward
        r1 = native.step(a)
        r2 = sync.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(r1[4]["collided"], r2[4]["collided"])
        n_truncated += int(r1[3].sum())
        n_collided += int(r1[4]["collided"].sum())
    assert n_truncated == 3 * n  # every sub-env was truncated and reset three times
    assert n_collided > 0  # the rewards compared include collisions
    native.close()
    sync.close()


def test_seeding_is_per_env_and_deterministic():
    a = TJProVectorEnv(num_envs=4)
    b = TJProVectorEnv(num_envs=4)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(a.robots.pose, b.robots.pose)
    assert len({tuple(p) for p in a.robots.pose}) == 4  # sub-envs differ
    b.reset(seed=8)
    assert not np.array_equal(a.robots.pose, b.robots.pose)


def test_start_poses_from_options_and_rgb_array_of_env_0():
    env = TJProVectorEnv(num_envs=2, render_mode="rgb_array")
    poses = np.array([[3.24, 1.25, 0.0], [4.2, 4.7, 1.0]])
    env.reset(seed=0, options={"pose": poses})
    np.testing.assert_array_equal(env.robots.pose, poses)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0  # something drawn
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs: expected 1 to"),
        ({"num_envs": -3}, "num_envs: expected 1 to"),
        ({"num_envs": 2.0}, "num_envs: expected an integer"),
        ({"num_envs": 2, "preset": "no-such-preset"}, "no-such-preset"),
        ({"num_envs": 2, "arena": "no-such-arena"}, "no-such-arena"),
        ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps"),
        ({"num_envs": 2, "render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_arguments_are_refused_before_any_stepping(kwargs, match):
    with pytest.raises((ValueError, FileNotFoundError, KeyError), match=match):
        TJProVectorEnv(**kwargs)


@pytest.mark.parametrize(
    "actions",
    [np.zeros(3, np.int64), np.zeros((2, 1), np.int64), np.zeros(2), np.array([0, 4]), [0, -1]],
)
def test_bad_actions_are_refused(actions):
    env = TJProVectorEnv(num_envs=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="actions: expected"):
        env.step(actions)


def test_bad_start_poses_are_refused():
    env = TJProVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match=r"options\['pose'\]"):
        env.reset(seed=0, options={"pose": np.zeros((3, 3))})
    with pytest.raises(ValueError, match="options: unknown key"):
        env.reset(seed=0, options={"poses": None})
