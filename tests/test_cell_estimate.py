"""The thesis-scale cell estimate adds up the protocol's planned work at measured rates."""

from __future__ import annotations

import pytest

from qlwr.experiments.cell_estimate import RATE_KEYS, cell_seconds, cell_work
from qlwr.experiments.protocol import ProtocolConfig, build_conditions

RATES = {k: 1e5 for k in set(RATE_KEYS.values())}


def test_cell_work_is_the_protocols_plan():
    cfg = ProtocolConfig()
    work = cell_work()
    assert work["train"] == 5 * 3 * 650_000_000  # 5 seeds x 3 arenas, the thesis' budget
    tables = {(a, s): "" for a in cfg.arenas for s in cfg.seeds}
    planned = build_conditions(cfg, tables)
    n_fc = sum(1 for p in planned if p.kind == "first_collision")
    n_rec = sum(1 for p in planned if p.kind == "recovery")
    evaluation = sum(v for k, v in work.items() if k != "train")
    assert evaluation == n_fc * 300 * 100_000 + n_rec * cfg.recovery_steps * cfg.recovery_runs
    assert work["lwr"] > work["table"] > work["random"] > 0


def test_cell_seconds_scale_with_rates_and_cores():
    one = cell_seconds(RATES, cores=1)
    two = cell_seconds(RATES, cores=2)
    fast = cell_seconds({k: 2 * v for k, v in RATES.items()}, cores=1)
    assert two["total_s"] == pytest.approx(one["total_s"] / 2)
    assert fast["total_s"] == pytest.approx(one["total_s"] / 2)
    assert one["total_s"] == pytest.approx(one["train_s"] + one["evaluate_s"])
    assert one["train_s"] == pytest.approx(9.75e9 / 1e5)
    # a faster LWR controller shortens only the evaluation
    lwr = cell_seconds({**RATES, "lwr_controller_steps_per_s": 1e6}, cores=1)
    assert lwr["train_s"] == one["train_s"] and lwr["evaluate_s"] < one["evaluate_s"]


def test_missing_rates_and_bad_cores_are_refused():
    with pytest.raises(ValueError, match="table_controller_steps_per_s"):
        cell_seconds({k: v for k, v in RATES.items() if k != "table_controller_steps_per_s"})
    with pytest.raises(ValueError, match="cores"):
        cell_seconds(RATES, cores=0)
