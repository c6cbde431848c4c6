"""The golden comparison of tests/test_scenarios.py reports every drifted value, not the first."""

from __future__ import annotations

import copy

from test_scenarios import TOLERANCE, golden_differences

GOLDEN = {
    key: (2000 if key == "n_steps" else 30.0 if key == "max_abs_thrust" else [1.0] * 6)
    for key in TOLERANCE
}
GOLDEN["thrust_energy"] = 1.0e5
GOLDEN["thrust_tv"] = 50.0
GOLDEN["z_settle_time"] = [10.0, None, 10.0, 10.0, 10.0, 10.0]


def test_within_tolerance_and_none_kept_is_no_difference():
    view = copy.deepcopy(GOLDEN)
    view["iae"] = [1.0 + 0.0109] + [1.0] * 5  # within atol + rtol·|golden| = 0.011
    assert golden_differences(view, GOLDEN) == []


def test_every_difference_is_listed_with_value_golden_and_tolerance():
    view = copy.deepcopy(GOLDEN)
    view["final_pose_error"] = [1.0, 1.2, 1.0, 1.0, 1.0, 0.5]  # two DOFs of one key
    view["n_steps"] = 2001
    view["z_settle_time"] = [10.0, 12.0, 10.0, 10.0, 10.0, None]  # None ↔ a number, both ways
    view["thrust_energy"] = 1.1e5
    diffs = golden_differences(view, GOLDEN)
    names = [d.split(":")[0] for d in diffs]
    assert names == [
        "final_pose_error[1]", "final_pose_error[5]", "z_settle_time[1]", "z_settle_time[5]",
        "thrust_energy", "n_steps",
    ]  # fmt: skip
    first = diffs[0]
    assert "value 1.2" in first and "golden 1" in first and "tolerance ±0.050002" in first
    assert "value 12" in diffs[2] and "golden None" in diffs[2]
    assert "value None" in diffs[3] and "golden 10" in diffs[3]
    assert "tolerance ±0 " in diffs[5]


def test_shape_change_and_missing_key_are_differences():
    view = copy.deepcopy(GOLDEN)
    view["iae"] = [1.0] * 5
    golden = {k: v for k, v in GOLDEN.items() if k != "thrust_tv"}
    diffs = golden_differences(view, golden)
    assert diffs == [
        "iae: shape (5,), golden (6,)",
        "thrust_tv: missing from the golden summary",
    ]
