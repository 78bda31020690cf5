"""The Gymnasium environment qlwr/TJPro-v0."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import qlwr  # noqa: F401  (registers the env)
from qlwr.env import TJProEnv
from qlwr.learn.rewards import DEFAULT_REWARDS
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import SensorConfig


def test_registered_and_makes_every_arena():
    for name in ("arena1", "arena2", "arena3"):
        env = gym.make("qlwr/TJPro-v0", arena=name)
        assert env.unwrapped.arena.name == name
        obs, info = env.reset(seed=0)
        assert obs.shape == (8,) and obs.dtype == np.float32
        assert env.observation_space.contains(obs)
        assert set(info) >= {"pose", "collided"}


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes(render_mode):
    check_env(TJProEnv("arena1", render_mode=render_mode), skip_render_check=render_mode is None)


def _rollout(seed: int, n: int = 400):
    env = gym.make(
        "qlwr/TJPro-v0",
        arena="arena1",
        robot=RobotConfig(motion_noise=0.05),
        sensors=SensorConfig(ir_noise=2.0),
    )
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs]
    poses = [info["pose"]]
    for a in rng.integers(0, 4, n):
        obs, _, term, trunc, info = env.step(int(a))
        out.append(obs)
        poses.append(info["pose"])
        assert not term and not trunc
    return np.array(out), np.array(poses)


def test_same_seed_same_rollout_with_noise():
    a_obs, a_pose = _rollout(7)
    b_obs, b_pose = _rollout(7)
    np.testing.assert_array_equal(a_obs, b_obs)
    np.testing.assert_array_equal(a_pose, b_pose)
    c_obs, _ = _rollout(8)
    assert not np.array_equal(a_obs, c_obs)


def test_a_pickled_env_continues_the_same_rollout():
    """Stable-Baselines3 pickles the env into its checkpoints; the copy must step on
    its own robot and reproduce the original."""
    import pickle

    env = TJProEnv("arena2", robot=RobotConfig(motion_noise=0.05))
    env.reset(seed=3)
    for a in (0, 0, 1, 0):
        env.step(a)
    copy = pickle.loads(pickle.dumps(env))
    for a in (0, 2, 0, 0, 3, 0):
        want = env.step(a)
        got = copy.step(a)
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1:4] == want[1:4]
    np.testing.assert_array_equal(copy._robot.pose, env._robot.pose)
    assert copy._robot.pose is not env._robot.pose


def test_reset_with_pose_places_robot_and_rejects_bad_pose():
    env = gym.make("qlwr/TJPro-v0")
    arena = env.unwrapped.arena
    free = arena.sample_free_poses(np.random.default_rng(0), 1, 0.085)[0]
    _, info = env.reset(seed=0, options={"pose": tuple(free)})
    np.testing.assert_allclose(info["pose"][:2], free[:2])
    with pytest.raises(ValueError, match="not free in arena"):
        env.reset(options={"pose": (-10.0, -10.0, 0.0)})


@pytest.mark.parametrize(
    ("preset", "turn", "collision"), [("thesis-literal", 2.0, -20.0), ("default", 1.0, -75.0)]
)
def test_rewards_follow_the_presets_schedule(preset, turn, collision):
    env = TJProEnv("arena1", preset=preset)
    arena = env.arena
    free = arena.sample_free_poses(np.random.default_rng(1), 50, 0.085)
    clear = arena.clearance(free[:, :2])
    x, y, _ = free[np.argmax(clear)]
    env.reset(seed=0, options={"pose": (x, y, 0.0)})
    rewards = [env.step(a)[1] for a in (0, 1, 2, 3)]
    assert rewards == [DEFAULT_REWARDS["forward"], turn, turn, 1.0]
    # Drive into a wall: the collision step earns the penalty and reports it.
    collided = False
    for _ in range(5000):
        _, r, _, _, info = env.step(0)
        if info["collided"]:
            collided = True
            assert r == collision
            break
    assert collided


def test_custom_rewards_and_bad_keys():
    env = TJProEnv("arena1", rewards={"forward": 1.0})
    env.reset(seed=0)
    assert env._rewards[0] == 1.0
    with pytest.raises(ValueError, match="unknown keys"):
        TJProEnv("arena1", rewards={"fwd": 1.0})
    for bad in (float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"rewards\.forward: expected a finite number"):
            TJProEnv("arena1", rewards={"forward": bad})
    with pytest.raises(ValueError, match=r"rewards\.turn: expected a number"):
        TJProEnv("arena1", rewards={"turn": "high"})
    with pytest.raises(ValueError, match=r"rewards\.forward: expected a finite number"):
        gym.make_vec("qlwr/TJPro-v0", num_envs=2, rewards={"forward": float("nan")})


def test_rgb_array_render_shows_robot_and_rays():
    env = TJProEnv("arena2", render_mode="rgb_array")
    env.reset(seed=3)
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    from qlwr.sim.draw import RAY, ROBOT

    assert np.all(frame == ROBOT, axis=-1).sum() > 50
    assert np.all(frame == RAY, axis=-1).sum() > 20


def test_bad_action_and_render_mode():
    env = TJProEnv("arena1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(7)
    with pytest.raises(ValueError, match="render_mode"):
        TJProEnv("arena1", render_mode="video")


@pytest.mark.parametrize("action", [1.5, -0.5, 4, -1, "1", [1], np.float64(2.0), np.bool_(1)])
def test_step_refuses_what_the_action_space_refuses(action):
    env = TJProEnv("arena1")
    env.reset(seed=0)
    assert not env.action_space.contains(action)
    with pytest.raises(ValueError, match=r"action: expected an integer in 0\.\.3"):
        env.step(action)


@pytest.mark.parametrize("action", [1, np.int64(2), np.int8(0), np.array(3)])
def test_step_takes_python_and_numpy_integers(action):
    env = TJProEnv("arena1")
    env.reset(seed=0)
    assert env.action_space.contains(action)
    env.step(action)


def test_reset_refuses_unknown_options_and_malformed_poses():
    env = TJProEnv("arena1")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['poze'\]"):
        env.reset(seed=0, options={"poze": (1.0, 1.0, 0.0)})
    with pytest.raises(ValueError, match=r"expected three numbers \(x_m, y_m, theta_rad\)"):
        env.reset(seed=0, options={"pose": (1.0, 1.0)})
