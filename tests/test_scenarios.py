"""CI regression: every scenario in scenarios/ runs, meets its own [expect] limits, and does not
drift from its golden summary (tests/golden/<name>.json).

Refresh the golden summaries on purpose (after a deliberate change of behaviour) with

    UVDP_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/test_scenarios.py

and commit the diff of tests/golden/ with the reason.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.simulation.metrics import check_expectations, summarize
from uvdp_mj.simulation.sim import run

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
GOLDEN = Path(__file__).resolve().parent / "golden"
UPDATE = os.environ.get("UVDP_UPDATE_GOLDEN") == "1"

# what the golden file holds, and how far each may drift: (absolute, relative) tolerance
TOLERANCE = {
    "final_pose_error": (2e-6, 0.05),  # m / deg: the paper case ends at 3e-5 m
    "iae": (1e-3, 0.01),
    "rms_error": (1e-4, 0.01),
    "settling_time": (0.05, 0.01),  # s
    "z_settle_time": (0.05, 0.01),  # s, per DOF
    "max_abs_thrust": (1.0, 0.01),  # N
    "thrust_energy": (0.0, 0.02),
    "thrust_tv": (1.0, 0.05),  # N: chattering shows here first
    "n_steps": (0, 0.0),
}


def _golden_view(summary: dict) -> dict:
    view = {key: summary[key] for key in TOLERANCE}
    view["z_settle_time"] = summary["z_settle_time"]["per_dof"]
    return view


@pytest.fixture(scope="module", params=SCENARIOS, ids=[p.stem for p in SCENARIOS])
def outcome(request):
    scn = load_scenario(request.param, ["output.rerun=false", "output.plots=false"])
    result = run(scn)
    summary = summarize(result, scn)
    return scn, result, summary


def test_scenario_meets_its_expectations(outcome):
    scn, result, summary = outcome
    checks = check_expectations(summary, scn.expect)
    failed = [c for c in checks if not c["passed"]]
    if scn.expect.status == "ok":
        assert len(checks) > 1, f"{scn.name}: declares no [expect] limit besides the status"
    assert not failed, f"{scn.name}: {failed}"
    for name, arr in result.arrays().items():
        assert np.all(np.isfinite(arr)), f"{scn.name}: non-finite values in {name}"


def test_scenario_matches_golden_summary(outcome):
    scn, _, summary = outcome
    path = GOLDEN / f"{scn.name}.json"
    view = _golden_view(summary)
    if UPDATE:
        GOLDEN.mkdir(exist_ok=True)
        path.write_text(json.dumps(view, indent=2) + "\n")
        pytest.skip(f"golden summary refreshed: {path.name}")
    assert path.exists(), (
        f"no golden summary for {scn.name}: run UVDP_UPDATE_GOLDEN=1 pytest tests/test_scenarios.py"
    )
    differences = golden_differences(view, json.loads(path.read_text()))
    if differences:
        pytest.fail(
            f"{scn.name}: {len(differences)} value(s) drifted from {path.name}:\n  "
            + "\n  ".join(differences),
            pytrace=False,
        )


def golden_differences(view: dict, golden: dict) -> list[str]:
    """Every value of ``view`` outside the tolerance of ``golden`` (TOLERANCE), one line each:
    name, value, golden, tolerance. None (a metric that does not exist, e.g. after a divergence)
    must stay None, and a number must stay a number. Empty when all match."""
    out = []
    for key, (atol, rtol) in TOLERANCE.items():
        if key not in golden:
            out.append(f"{key}: missing from the golden summary")
            continue
        want = np.atleast_1d(np.array(golden[key], dtype=float))
        got = np.atleast_1d(np.array(view[key], dtype=float))
        if got.shape != want.shape:
            out.append(f"{key}: shape {got.shape}, golden {want.shape}")
            continue
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            name = key if want.size == 1 and np.ndim(golden[key]) == 0 else f"{key}[{i}]"
            tol = atol + rtol * abs(w)
            if np.isnan(g) and np.isnan(w):
                continue
            if np.isnan(g) or np.isnan(w) or not abs(g - w) <= tol:
                out.append(
                    f"{name}: value {_fmt(g)}, golden {_fmt(w)}, tolerance ±{tol:.6g} "
                    f"(atol {atol:g} + rtol {rtol:g}·|golden|)"
                )
    return out


def _fmt(x: float) -> str:
    return "None" if np.isnan(x) else f"{x:.10g}"


def test_paper_case_nn_contribution_is_negligible():
    """The measured finding the README states: with σ = 6.2 the DRFNN term û_r stays below 0.1 N
    while τ̄ is 10²–10³ N, and removing it changes the IAE by < 1 % on every DOF. If a change makes
    the network contribute, this fails on purpose: update the README's claim with the new numbers."""
    path = ROOT / "scenarios" / "paper_case.toml"
    base = ["output.rerun=false", "output.plots=false"]
    full = run(load_scenario(path, base))
    no_nn = run(load_scenario(path, [*base, "controller.params.use_nn=false"]))
    u_r = np.abs(full.internals["u_r"])
    assert u_r.max() < 0.1
    assert np.median(np.abs(full.tau_cmd)) > 100.0
    assert np.all(no_nn.internals["u_r"] == 0.0)
    iae = summarize(full, load_scenario(path, base))["iae"]
    iae_no = summarize(no_nn, load_scenario(path, base))["iae"]
    np.testing.assert_allclose(iae_no, iae, rtol=0.01)
