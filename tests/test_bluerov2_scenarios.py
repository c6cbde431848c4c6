"""The BlueROV2 Heavy scenarios (scenarios/bluerov2/): each runs with T200 thrusters in the loop
and meets its own [expect] limits (measured values in each file and in docs/BLUEROV2.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.simulation.metrics import check_expectations, summarize
from uvdp_mj.simulation.sim import run

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios" / "bluerov2").glob("*.toml"))
MANOEUVRES = ("station_keeping", "heading_turn", "survey", "thruster_failure")


def test_every_manoeuvre_has_pid_and_drfnn_robust():
    names = {p.stem for p in SCENARIOS}
    for m in MANOEUVRES:
        assert f"{m}_pid" in names and f"{m}_drfnn_robust" in names, m
    assert "station_keeping_drfnn_paper" in names


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_bluerov2_scenario_meets_its_expectations(path):
    scn = load_scenario(path)
    assert "bluerov2_heavy.xml" in str(scn.vehicle.model)
    assert scn.sim.timestep <= 0.0005  # models/README.md: the step the BlueROV2 needs
    result = run(scn)
    summary = summarize(result, scn)
    checks = check_expectations(summary, scn.expect)
    assert len(checks) > 1, f"{scn.name}: declares no [expect] limit besides the status"
    failed = [c for c in checks if not c["passed"]]
    assert not failed, f"{scn.name}: {failed}"
    for name, arr in result.arrays().items():
        assert np.all(np.isfinite(arr)), f"{scn.name}: non-finite values in {name}"
    assert np.all(result.thrust <= 51.5 + 1e-9) and np.all(result.thrust >= -40.2 - 1e-9)
