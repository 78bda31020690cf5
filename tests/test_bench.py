"""``qlwr bench``: interleaved repeats, each key the best of its runs."""

from __future__ import annotations

import time

import pytest

from qlwr import bench
from qlwr._benchmarks import cpu_seconds, wall_seconds


def test_repeats_interleave_and_each_key_is_the_best(monkeypatch):
    calls = []
    rates = {"fake_a": iter([10.0, 30.0, 20.0]), "fake_b": iter([5.0, 5.0, 4.0])}

    def make(name):
        def run(world, scale):
            calls.append(name)
            return next(rates[name])

        return run

    monkeypatch.setitem(bench.BENCHMARKS, "fake_a", make("fake_a"))
    monkeypatch.setitem(bench.BENCHMARKS, "fake_b", make("fake_b"))
    out = bench.run_benchmarks(names=["fake_a", "fake_b"], repeats=3)
    assert calls == ["fake_a", "fake_b"] * 3
    assert out["fake_a"] == 30.0 and out["fake_b"] == 5.0
    assert out["fake_a_spread"] == pytest.approx((30 - 10) / 30)
    assert out["fake_b_spread"] == pytest.approx((5 - 4) / 5)


def test_one_repeat_has_no_spread(monkeypatch):
    monkeypatch.setitem(bench.BENCHMARKS, "fake_a", lambda world, scale: 7.0)
    out = bench.run_benchmarks(names=["fake_a"], repeats=1)
    assert out["fake_a"] == 7.0 and "fake_a_spread" not in out


@pytest.mark.parametrize("repeats", [0, -1, 1.5, True])
def test_bad_repeats_are_refused(repeats):
    with pytest.raises(ValueError, match="repeats: expected an integer >= 1"):
        bench.run_benchmarks(names=["kernel_steps_per_s"], repeats=repeats)


def test_cpu_time_does_not_count_waiting():
    # A sleeping thread uses no CPU: wall time sees the sleep, the thread's CPU time not.
    assert cpu_seconds(lambda: time.sleep(0.2)) < 0.05
    assert wall_seconds(lambda: time.sleep(0.2)) >= 0.2
