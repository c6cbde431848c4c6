"""The estimate's health in every run's summary (``health.estimate``), at full rate.

The loop accumulates Σ(η̂ − η)² and the EKF's NEES on every control step of the run
(``loop.estimate_accumulate``). Checked here against an independent computation from a run
recorded at every physics step (``output.decimation = 1``): the RMS of the recorded η̂ − η and
the mean of the recorded NEES on the same steps. A run must not say its estimate is
fine when the filter is overconfident: the verdict, the warning line and the terminal line.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import uvdp_mj
from uvdp_mj.simulation import metrics
from uvdp_mj.simulation.sim import run

TANK = "scenarios/navigation/bluerov2_tank_ekf.toml"


@pytest.fixture(scope="module")
def tank():
    scn = uvdp_mj.load_scenario(TANK, ["scenario.duration=25", "output.decimation=1", "expect={}"])
    return scn, run(scn)


def test_full_rate_estimate_health_equals_the_recorded_steps(tank):
    scn, res = tank
    h = scn.sim.timestep
    ce = round(scn.sim.control_period / h)
    k = np.rint(np.asarray(res.t) / h).astype(int)
    keep = (k < res.n_steps) & (k % ce == 0)  # the control steps (the final state is not applied)
    assert keep.sum() > 1000
    e = np.asarray(res.eta_hat)[keep] - np.asarray(res.eta)[keep]
    e[:, 3:] = (e[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    rms = np.sqrt(np.mean(e**2, axis=0))
    nees = np.asarray(res.nees)[keep]
    est = metrics.estimate_health(res.accum)
    assert est["steps"] == int(keep.sum())
    np.testing.assert_allclose(est["position_rms"], rms[:3], rtol=1e-9)
    np.testing.assert_allclose(est["attitude_rms"], np.degrees(rms[3:]), rtol=1e-9)
    assert est["nees_mean"] == pytest.approx(float(np.mean(nees)), rel=1e-9)
    # the tank's EKF is consistent here: ≈ 9, well below the χ²(9) 99.9 % limit
    assert 2.0 < est["nees_mean"] < metrics.NEES_LIMIT and not est["unhealthy"]


def test_recorded_nees_equals_an_offline_replay_of_the_run(tank):
    """The NEES the loop records (and accumulates) at a control step is δxᵀ P₉⁻¹ δx of the truth
    against the filter: recomputed here from the run's own measurement tables replayed through the
    NumPy EKF (reference.EKFReference: rotation matrices, dense F P Fᵀ) in the loop's order, with
    δx and P₉ from its ``error_state`` at the recorded η, ν and a dense solve — not from the
    loop's cached value. First 10 s (1000 control steps)."""
    from uvdp_mj.config.scenario import navigation_specs
    from uvdp_mj.navigation.observers import run_observer

    scn, res = tank
    h = scn.sim.timestep
    ce = round(scn.sim.control_period / h)
    n = 10 * round(1.0 / h) + 1
    meas = []
    for m in res.measurements:
        keep = m.t_valid < (n - 1) * h - 1e-9
        mm = copy.copy(m)
        mm.t_valid, mm.t_avail = m.t_valid[keep], m.t_avail[keep]
        mm.value, mm.valid = m.value[keep], m.valid[keep]
        mm.extra = {"truth_index": np.rint(m.t_valid[keep] / h).astype(int)}
        meas.append(mm)
    t, eta, nu = (np.asarray(a)[:n] for a in (res.t, res.eta, res.nu))
    params = scn.navigation.params_si()  # as the loop reads them (attitude σ in rad)
    ref = run_observer(t, eta, nu, np.zeros_like(nu), navigation_specs(scn), "ekf",
                       params=params, measurements=meas, record_every=ce, causal=True,
                       engine="python", nees=True)  # fmt: skip
    rec = np.asarray(res.nees)[:n:ce]
    assert np.isfinite(rec[1:]).all() and len(rec) == 1001
    np.testing.assert_allclose(rec[1:], ref["nees"][1:], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.asarray(res.eta_hat)[:n:ce][1:], ref["eta_hat"][1:], atol=1e-9)


def test_summary_and_terminal_line_carry_the_estimate(tank):
    scn, res = tank
    hl = metrics.health(res, [0.0] * 6, np.zeros(6))
    assert hl["estimate"] == metrics.estimate_health(res.accum, hl["estimate"]["sensors"], "ekf")
    line = metrics.format_health(hl)
    assert "ekf estimate ok (position error RMS ≤ " in line and "NEES mean" in line


def test_an_overconfident_filter_is_called_unhealthy():
    acc = {"estimate_steps": 100, "estimate_sse": [0.04] * 3 + [1e-6] * 3,
           "nees_sum": 100 * 40.0, "nees_steps": 100, "nees_not_finite": 0}  # fmt: skip
    est = metrics.estimate_health(acc)
    assert est["unhealthy"] and "NEES mean 40 ≫ 27.877" in est["reason"]
    np.testing.assert_allclose(est["position_rms"], [0.02] * 3)
    h = {"estimate": est}
    (w,) = metrics.health_warnings(h)
    assert (
        w.startswith(
            "the observer's estimate is unhealthy (the navigation's, not the controller's)"
            ": NEES mean 40"
        )
        and "0.02 / 0.02 / 0.02 m (x / y / z) over the run" in w
    )
    ok = metrics.estimate_health({**acc, "nees_sum": 100 * 9.0})
    assert not ok["unhealthy"] and metrics.health_warnings({"estimate": ok}) == []
    bad = metrics.estimate_health({**acc, "nees_not_finite": 3})
    assert bad["unhealthy"] and "not positive definite at 3" in bad["reason"]
    # without [navigation] there is no estimate to judge
    assert metrics.estimate_health({"thrust_tv": 1.0}) is None
