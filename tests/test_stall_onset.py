"""The stall onset of a first-collision run: the kernels' running window against its
NumPy twin, and what runs of robots that stall, escape or never stall record."""

from __future__ import annotations

import numpy as np
import pytest

from qlwr.control import ForwardController, TableController
from qlwr.control.evaluate import (
    STALL_EXTENT_M,
    _onset_push,
    first_collision_runs,
    stall_onset,
    start_poses,
)


def _running(xy: np.ndarray, window: int, extent: float) -> int:
    """The onset the kernels find, step by step (the first non-zero answer)."""
    xs, ys = np.zeros(window), np.zeros(window)
    dq, ends = np.zeros((4, window), dtype=np.int64), np.zeros(8, dtype=np.int64)
    for t, (x, y) in enumerate(xy):
        onset = _onset_push(t, x, y, extent, xs, ys, dq, ends)
        if onset:
            return onset
    return 0


def _trail(rng: np.random.Generator, n: int, still: list[tuple[int, int]]) -> np.ndarray:
    """A random walk of ``n`` positions, which jitters in place over each ``(a, b)``."""
    steps = rng.normal(0.0, 0.01, (n, 2))
    for a, b in still:
        steps[a:b] = rng.normal(0.0, 0.0005, (b - a, 2))
    return np.cumsum(steps, axis=0)


@pytest.mark.parametrize("seed", range(12))
def test_the_running_window_finds_the_onset_its_numpy_twin_finds(seed):
    rng = np.random.default_rng(seed)
    window = int(rng.integers(5, 200))
    n = int(rng.integers(window // 2, 4 * window))
    a = int(rng.integers(0, n))
    b = int(min(n, a + rng.integers(window // 2, 2 * window)))
    xy = _trail(rng, n, [(a, b)])
    for extent in (0.005, 0.02, 0.05, 0.2, 1.0):
        assert _running(xy, window, extent) == stall_onset(xy, window, extent)


def test_the_twin_on_trails_whose_answer_is_known():
    xy = np.zeros((10, 2))
    assert stall_onset(xy, 4, 0.1) == 1  # still from the first position on
    assert stall_onset(xy[:3], 4, 0.1) == 0  # shorter than one window
    moving = np.column_stack([np.arange(10.0), np.zeros(10)])
    assert stall_onset(moving, 4, 0.1) == 0
    moving[6:] = moving[6]  # still after the 7th position: steps 7-10 are one window
    assert stall_onset(moving, 4, 0.1) == 7 == _running(moving, 4, 0.1)
    # The box is measured per axis: a diagonal drift within 0.1 on each side is a stall.
    diag = np.column_stack([np.linspace(0, 0.09, 10), np.linspace(0, 0.09, 10)])
    assert stall_onset(diag, 10, 0.1) == 1 == _running(diag, 10, 0.1)


def _spinner() -> TableController:
    q = np.zeros((512, 4))
    q[:, 1] = 1.0  # turn left in every state
    return TableController(q)


def test_a_robot_turning_in_place_stalls_from_its_first_step():
    poses = start_poses("arena1", 3, seed=4)
    res = first_collision_runs("arena1", _spinner(), poses, max_steps=5_000, seed=1)
    assert res.censored.all() and (res.stall_onset == 1).all()
    # The Python loop of any callable records the same.
    spin = _spinner()
    py = first_collision_runs("arena1", lambda obs: spin(obs), poses, max_steps=5_000, seed=1)
    np.testing.assert_array_equal(py.stall_onset, res.stall_onset)
    # A window longer than the run: no onset.
    short = first_collision_runs("arena1", _spinner(), poses, max_steps=1_000, seed=1)
    assert (short.stall_onset == 0).all() and short.stalled(STALL_EXTENT_M).all()


def test_a_robot_driving_into_a_wall_never_stalls():
    poses = start_poses("arena1", 8, seed=2)
    res = first_collision_runs("arena1", ForwardController(), poses, max_steps=5_000)
    assert not res.censored.any() and (res.stall_onset == 0).all()
