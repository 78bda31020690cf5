"""The fused Q-learning kernel against a plain Python loop, and its bookkeeping."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import qlwr  # noqa: F401  (registers qlwr/TJPro-v0)
from qlwr.learn import convergence as C
from qlwr.learn.lloyd import lloyd_iterations
from qlwr.learn.qlearning import (
    RNG_AGENT,
    RNG_SAMPLE,
    QLearner,
    QLearningConfig,
    _greedy,
    _reservoir_offer,
)
from qlwr.learn.quantize import Quantizer
from qlwr.learn.wrappers import DiscreteStateWrapper
from qlwr.sim.rng import make_state, rand_int, rand_uniform
from qlwr.sim.robot import RobotConfig
from qlwr.sim.sensors import SensorConfig
from qlwr.sim.world import World

from reference import learn as ref

ARENA1 = World("arena1")


def learner(world=ARENA1, seed=0, config=None, **kw) -> QLearner:
    return QLearner(world, Quantizer(), config or QLearningConfig(), seed, **kw)


def assert_same_as_reference(lrn: QLearner, want: dict) -> None:
    np.testing.assert_array_equal(lrn.q, want["q"])
    np.testing.assert_array_equal(lrn.ir_sum, want["ir_sum"])
    np.testing.assert_array_equal(lrn.visits, want["visits"])
    np.testing.assert_array_equal(lrn.coverage, want["coverage"])
    np.testing.assert_array_equal(lrn.collision_positions(), want["collisions"])
    np.testing.assert_array_equal(lrn.pose, want["pose"])
    np.testing.assert_array_equal(lrn.rng, want["rng"])
    assert lrn.state == want["state"]
    assert lrn.step == want["step"]
    assert lrn.collisions == want["n_collisions"]
    obs, states = lrn.samples()
    np.testing.assert_array_equal(obs, want["samples_obs"])
    np.testing.assert_array_equal(states, want["samples_state"])


def test_config_defaults_are_the_thesis():
    c = QLearningConfig()
    assert (c.alpha, c.gamma, c.epsilon, c.q_init) == (0.4, 0.7, 0.1, 0.0)
    np.testing.assert_array_equal(c.reward_vector(), [5, 2, 2, 1, -20])
    c2 = QLearningConfig(rewards={"backup": -1})
    assert c2.rewards == {"collision": -20.0, "forward": 5.0, "turn": 2.0, "backup": -1.0}
    assert QLearningConfig.from_dict(c2.to_dict()) == c2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha": 1.5}, "alpha"),
        ({"gamma": -0.1}, "gamma"),
        ({"epsilon": float("nan")}, "epsilon"),
        ({"q_init": float("inf")}, "q_init"),
        ({"rewards": {"bonus": 1.0}}, "unknown keys"),
    ],
)
def test_config_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QLearningConfig(**kwargs)


def test_greedy_breaks_ties_towards_the_lowest_action():
    q = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 3.0, 3.0, 2.0], [-1.0, -1.0, -2.0, -0.5]])
    assert [_greedy(q, s) for s in range(3)] == [0, 1, 3]
    for s in range(3):
        assert _greedy(q, s) == ref.greedy(q[s])


def test_first_update_is_alpha_times_reward():
    lrn = learner(config=QLearningConfig(epsilon=0.0))
    s0 = lrn.state
    lrn.run(1)
    # all-zero table: greedy picks forward; max Q(s') is 0
    expected = 0.4 * (-20.0 if lrn.collisions else 5.0)
    assert lrn.q[s0, 0] == expected
    assert np.count_nonzero(lrn.q) == 1


@pytest.mark.parametrize("seed", [0, 7])
def test_kernel_matches_python_loop(seed):
    n = 4000
    lrn = learner(seed=seed, collision_cap=20, sample_cap=50)
    lrn.run(n)
    want = ref.train(
        ARENA1, Quantizer(), QLearningConfig(), seed, n, collision_cap=20, sample_cap=50
    )
    assert want["n_collisions"] > 20  # the ring wrapped
    assert_same_as_reference(lrn, want)


def test_kernel_matches_python_loop_with_noise_and_other_parameters():
    world = World(
        "arena2",
        RobotConfig(motion_noise=0.05, turn_noise_rad=0.02),
        SensorConfig(ir_noise=2.0, ir_integer=False),
    )
    cfg = QLearningConfig(alpha=0.2, gamma=0.9, epsilon=0.3, q_init=1.5, rewards={"backup": -1.0})
    lrn = QLearner(world, Quantizer(), cfg, 3, coverage_cell_m=0.2, collision_cap=5)
    lrn.run(3000)
    want = ref.train(world, Quantizer(), cfg, 3, 3000, coverage_cell_m=0.2, collision_cap=5)
    assert_same_as_reference(lrn, want)


def test_chunking_does_not_change_anything():
    a = learner(seed=4, sample_cap=30)
    a.run(5000)
    b = learner(seed=4, sample_cap=30)
    for n in (1, 999, 0, 2000, 1, 1999):
        b.run(n)
    for name, arr in a.state_arrays().items():
        np.testing.assert_array_equal(arr, getattr(b, name), err_msg=name)


def test_fused_kernel_agrees_with_python_q_learning_over_the_wrapped_env():
    """A plain tabular agent over DiscreteStateWrapper(gym.make(...)) learns exactly the
    kernel's table, step for step, when it draws from the same exploration stream."""
    seed = 11
    lrn = learner(seed=seed)
    start = lrn.pose.copy()
    env = DiscreteStateWrapper(gym.make("qlwr/TJPro-v0", arena="arena1", preset="thesis-literal"))
    s, _ = env.reset(seed=0, options={"pose": tuple(start)})
    assert s == lrn.state
    agent_rng = lrn.rng[RNG_AGENT].copy()
    alpha, gamma, eps = 0.4, 0.7, 0.1
    q = np.zeros((env.observation_space.n, env.action_space.n))
    rewards = []
    for _ in range(1500):
        a = rand_int(agent_rng, 4) if rand_uniform(agent_rng) < eps else int(np.argmax(q[s]))
        s2, r, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated)
        q[s, a] += alpha * (r + gamma * q[s2].max() - q[s, a])
        s = s2
        rewards.append(r)
        lrn.run(1)
        assert lrn.state == s
        np.testing.assert_array_equal(lrn.pose, np.array(info["pose"]))
        np.testing.assert_array_equal(lrn.q, q)
    np.testing.assert_array_equal(lrn.rng[RNG_AGENT], agent_rng)
    assert lrn.collisions == rewards.count(-20.0)


def test_bookkeeping_invariants():
    lrn = learner(seed=2)
    lrn.run(20_000)
    assert lrn.visits.sum() == 20_000
    assert lrn.coverage.sum() == 20_000
    c = lrn.centroids()
    seen = lrn.visits > 0
    assert np.isnan(c[~seen]).all() and np.isfinite(c[seen]).all()
    # every observation of a state lies in its cell, hence so does the mean
    edges = lrn.quantizer.level_edges()
    levels = lrn.quantizer.levels()
    for s in np.flatnonzero(seen):
        for i in range(4):
            lo, hi = edges[i, levels[s, i]], edges[i, levels[s, i] + 1]
            assert lo <= c[s, i] <= hi
    # coverage only where the robot can be
    ext = lrn.coverage_extent()
    assert ext[0] <= ext[1] and ext[2] <= ext[3]
    pos = lrn.collision_positions()
    assert pos.shape == (lrn.collisions, 3)
    assert (np.diff(pos[:, 2]) > 0).all()


def test_recording_can_be_turned_off():
    lrn = learner(seed=2, coverage_cell_m=0.0, collision_cap=0)
    lrn.run(2000)
    assert lrn.coverage.size == 0 and lrn.collision_positions().shape == (0, 3)
    ref_lrn = learner(seed=2)
    ref_lrn.run(2000)
    np.testing.assert_array_equal(lrn.q, ref_lrn.q)


def test_start_pose_is_validated():
    with pytest.raises(ValueError, match="start_pose"):
        learner(start_pose=(-5.0, 0.0, 0.0))
    lrn = learner(start_pose=(2.5, 1.0, 0.3))
    np.testing.assert_allclose(lrn.pose, [2.5, 1.0, 0.3], rtol=0, atol=1e-15)


def test_reservoir_is_uniform():
    k, n, trials = 8, 120, 1500
    counts = np.zeros(n)
    rng = make_state(5)
    for _ in range(trials):
        counters = np.zeros(5, dtype=np.int64)
        fstate = np.zeros(1)
        buf = np.zeros((k, 1))
        st = np.zeros(k, dtype=np.int64)
        for i in range(n):
            _reservoir_offer(np.array([float(i)]), i, counters, fstate, rng, buf, st)
        assert len(set(st.tolist())) == k
        counts[st] += 1
    expected = trials * k / n  # 100
    assert (
        abs(counts[: n // 2].mean() - expected) < 6 and abs(counts[n // 2 :].mean() - expected) < 6
    )
    assert counts.min() > expected * 0.6 and counts.max() < expected * 1.4


def test_reservoir_kernel_matches_reference():
    rng_a = make_state(9)
    rng_b = rng_a.copy()
    res = ref.Reservoir(10, 1)
    counters = np.zeros(5, dtype=np.int64)
    fstate = np.zeros(1)
    buf = np.zeros((10, 1))
    st = np.zeros(10, dtype=np.int64)
    for i in range(5000):
        _reservoir_offer(np.array([float(i)]), i, counters, fstate, rng_a, buf, st)
        res.offer(np.array([float(i)]), i, rng_b)
    np.testing.assert_array_equal(st, res.state)
    np.testing.assert_array_equal(rng_a, rng_b)
    assert counters[4] == res.next


def test_sample_stream_does_not_change_learning():
    a = learner(seed=6, sample_cap=0)
    b = learner(seed=6, sample_cap=100)
    a.run(3000)
    b.run(3000)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.rng[RNG_SAMPLE], b.rng[RNG_SAMPLE])


def test_kearns_singh_estimates():
    assert C.kearns_singh_transitions(128, log=np.log10) == pytest.approx(6.166e6, rel=1e-3)
    assert C.kearns_singh_transitions(512, log=np.log10) == pytest.approx(3.082e7, rel=1e-3)
    assert C.kearns_singh_transitions(512) == pytest.approx(1.831e8, rel=1e-3)
    with pytest.raises(ValueError, match="n_states"):
        C.kearns_singh_transitions(1)
    with pytest.raises(ValueError, match="epsilon"):
        C.kearns_singh_transitions(100, epsilon=0.5)


def test_levelling_off_rule_on_a_synthetic_curve(tmp_path):
    step = np.arange(1, 2001) * 50_000
    tau = 10e6
    rng = np.random.default_rng(0)
    y = 1000.0 * (1 - np.exp(-step / tau)) + rng.normal(0, 5, step.size)
    level = C.levelling_off_step(np.column_stack([step, y]))
    # within 5 % of the final level from t = tau * ln(20) ~ 30 M on
    assert 27e6 <= level <= 33e6
    assert C.levelling_off_step(np.column_stack([step[:5], y[:5]])) is None
    fig = C.plot_convergence(
        np.column_stack([step, y, rng.poisson(3, step.size)]), 512, tmp_path / "c.png"
    )
    assert (tmp_path / "c.png").stat().st_size > 1000
    assert len(fig.axes) == 2


def test_lloyd_iterations_reduce_distortion():
    q = Quantizer()
    rng = np.random.default_rng(1)
    lrn = learner(seed=1, sample_cap=5000)
    lrn.run(30_000)
    obs, states = lrn.samples()
    res0 = lloyd_iterations(obs, states, lrn.centroids(), q, n_iter=0)
    np.testing.assert_array_equal(res0.centroids, lrn.centroids())
    res = lloyd_iterations(obs, states, lrn.centroids(), q, n_iter=4)
    assert res.distortion.shape == (5,)
    assert (np.diff(res.distortion) <= 1e-9).all()
    assert res.distortion[0] == res0.distortion[0]
    assert res.counts.sum() == obs.shape[0]
    # samples only go to points of their own bump code
    assert (q.bump_codes()[res.assignment] == q.bump_codes()[states]).all()
    # unvisited states stay without a point
    assert np.isnan(res.centroids[lrn.visits == 0]).all()
    with pytest.raises(ValueError, match="samples"):
        lloyd_iterations(obs[:, :2], states, lrn.centroids(), q)
    del rng


def test_bench_registers_train_updates():
    from qlwr.bench import BENCHMARKS, _load_optional_benchmarks

    _load_optional_benchmarks()
    assert "train_updates_per_s" in BENCHMARKS
    assert BENCHMARKS["train_updates_per_s"](ARENA1, 0.002) > 1000
    assert BENCHMARKS["iterated_vq_updates_per_s"](ARENA1, 0.002) > 1000


@pytest.mark.long
def test_thesis_scale_run_levels_off():
    from qlwr.learn.trainer import TrainConfig, Trainer

    result = Trainer(TrainConfig(steps=150_000_000, seed=1)).run()
    h = result.history
    assert len(h) == 3000
    level = C.levelling_off_step(h)
    assert level is not None and level < 120_000_000
    # After the first 50,000 steps the sum is about a fifth of where it levels off
    # (seed 1: 3,646 then 17,293 at 150 M steps).
    assert h.abs_q_sum[-1] > 3 * h.abs_q_sum[0]
    tail = h.abs_q_sum[-300:]
    assert tail.std() < 0.05 * tail.mean()
