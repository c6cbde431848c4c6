"""tools/preset_grid.py (issue 29 item 4): a tiny subset of the grid runs, and the target checks
against hand-built rows. The whole grid is ``make results`` (tools/preset_grid.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("preset_grid", ROOT / "tools" / "preset_grid.py")
grid = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(grid)


def _row(**kw):
    r = dict(vehicle="bluerov2", disturbance="gauss_markov", period=0.01, observer="truth",
             preset="pid:default", seed=0, status="ok", hrms=0.05, final=[0.0] * 6, final_h=0.0,
             saturation=0.0, chatter=3.0, thrust_tv=100.0, iae=[0.0] * 6, estimate_hrms=None)  # fmt: skip
    r.update(kw)
    return r


def test_targets_by_hand():
    rows = grid.check(
        [
            _row(),
            _row(preset="drfnn:robust", hrms=0.11, chatter=31.0, saturation=0.01),
            _row(preset="smc:default", hrms=0.09),
            _row(disturbance="constant", final=[0.03, 0, 0, 0, 0, 0.4]),
            _row(disturbance="constant", preset="smc:default", final=[0.0, 0, 0, 0, 0, 0.6]),
            _row(observer="ekf", hrms=0.2, estimate_hrms=0.1, thrust_tv=1001.0),
        ]
    )
    m = [r["misses"] for r in rows]
    assert m[0] == [] and m[2] == []  # 0.09 ≤ 2 × 0.05
    assert m[1] == ["chatter 31 > 30", "hrms 0.110 > 2× best 0.050", "saturation 1.0 %"]
    assert len(m[3]) == 1 and m[3][0].startswith("final") and len(m[4]) == 1
    assert m[5] == ["hrms 0.200 > 1.5× estimate 0.100", "thrust TV 10.0× truth's"]


@pytest.mark.parametrize("preset", ["drfnn:robust", "pid:default"])
def test_a_tiny_cell_runs(preset):
    """The harbour-like cell (standard BlueROV2, Gauss–Markov current, 10 ms, truth), 30 s."""
    r = grid.run_cell("bluerov2", "gauss_markov", 0.01, "truth", preset, 0, 30.0)
    assert r["status"] == "finished"  # no [expect] in a grid cell
    assert 0.0 < r["hrms"] < 0.15 and r["saturation"] == 0.0 and r["chatter"] < 30.0
    assert np.isfinite(r["thrust_tv"]) and r["thrust_tv"] > 0
