"""tools/network_contribution.py (issue 29 item 7): the cells it picks from the grid and the ratio it
reports, against hand-built rows; the no-network switch really removes û_r (a short run)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("netc", ROOT / "tools" / "network_contribution.py")
netc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(netc)


def test_hardest_cells_by_iae_ratio_then_rms(tmp_path):
    base = dict(vehicle="bluerov2", disturbance="waves", period=0.01, observer="truth", seed=0,
                duration=120.0)  # fmt: skip
    rows = [
        {**base, "preset": "drfnn:robust", "hrms": 0.5, "iae_ratio": 1.2, "seed": 0},
        {**base, "preset": "drfnn:robust", "hrms": 0.1, "iae_ratio": 3.0, "seed": 1},
        {**base, "preset": "pid:default", "hrms": 9.0, "seed": 2},  # not drfnn: never picked
        {
            **base,
            "preset": "drfnn:robust",
            "hrms": 0.9,
            "seed": 3,
        },  # no ratio: after those with one
    ]
    p = tmp_path / "grid.json"
    p.write_text(json.dumps(rows))
    got = netc.hardest(p, 3)
    assert [c[5] for c in got] == [1, 0, 3]
    assert got[0] == ("bluerov2", "waves", 0.01, "truth", "drfnn:robust", 1, 120.0)
    assert netc.hardest(tmp_path / "missing.json", 3) == []


def test_ratio_is_without_over_with():
    r = netc.ratio([2.0, 1.0, 3.0], [1.0, 1.0, 0.0])
    assert r[:2] == [2.0, 1.0] and math.isnan(r[2])


def test_the_switch_removes_the_network():
    """use_nn = false: the network's output û_r (internal "u_r") is 0 at every step, and not
    without the switch (a 3 s run)."""
    import uvdp_mj

    over = ["scenario.duration=3.0", "output.compare={}", netc.NO_NN]
    f = ROOT / "scenarios" / "robustness" / "unmodelled_damping.toml"
    with_nn = uvdp_mj.run(uvdp_mj.load_scenario(f, over[:2]))
    without = uvdp_mj.run(uvdp_mj.load_scenario(f, over))
    assert with_nn.controller_params["use_nn"] is True
    assert without.controller_params["use_nn"] is False
    assert np.all(without.internals["u_r"][1:] == 0.0)
    assert np.max(np.abs(with_nn.internals["u_r"][1:])) > 0.0
