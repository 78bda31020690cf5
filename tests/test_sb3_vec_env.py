"""Stable-Baselines3 on the native vector env (needs the extra qlwr[deep])."""

from __future__ import annotations

import numpy as np
import pytest

DEEP_REASON = "needs the optional extra qlwr[deep] (pip install qlwr[deep], or make test-deep)"
pytestmark = pytest.mark.deep


@pytest.fixture(scope="module")
def sb3():
    return pytest.importorskip("stable_baselines3", reason=DEEP_REASON)


def test_same_as_dummy_vec_env_of_single_envs(sb3):
    # The adapter resets in the step that ends an episode, as SB3's own DummyVecEnv of
    # TimeLimit-wrapped single envs does: the same observations, rewards, dones and
    # terminal observations under the same seeds.
    from gymnasium.wrappers import TimeLimit
    from stable_baselines3.common.vec_env import DummyVecEnv

    from qlwr.baselines.sb3_vec_env import TJProSB3VecEnv
    from qlwr.env import TJProEnv

    n, horizon = 4, 60
    native = TJProSB3VecEnv(n, max_episode_steps=horizon)
    dummy = DummyVecEnv([lambda: TimeLimit(TJProEnv(), horizon) for _ in range(n)])
    native.seed(3)
    dummy.seed(3)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(2 * horizon + 7):
        a = np.where(rng.random(n) < 0.8, 0, rng.integers(0, 4, n))
        o1, r1, d1, i1 = native.step(a)
        o2, r2, d2, i2 = dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for x, y in zip(i1, i2, strict=True):
            if "terminal_observation" in y:
                ends += 1
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
                assert x["TimeLimit.truncated"] is True
    assert ends == 2 * n


def test_ppo_trains_on_it(sb3, tmp_path):
    from stable_baselines3 import PPO

    from qlwr.baselines.sb3_vec_env import TJProSB3VecEnv

    env = TJProSB3VecEnv(8, max_episode_steps=200)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    assert model.num_timesteps >= 512
    action, _ = model.predict(env.reset(), deterministic=True)
    assert action.shape == (8,) and env.action_space.contains(int(action[0]))


def test_bad_episode_length_is_refused(sb3):
    from qlwr.baselines.sb3_vec_env import TJProSB3VecEnv

    with pytest.raises(ValueError, match="max_episode_steps"):
        TJProSB3VecEnv(2, max_episode_steps=0)
