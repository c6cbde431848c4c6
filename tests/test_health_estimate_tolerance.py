"""``metrics.health`` on a [navigation] run and with passive DOFs, by hand (round 4b mutants).

- the final-error tolerance widens by 3σ of the estimate, σ the larger (per DOF) of the run's
  η̂ − η RMS and the observer's own final 1σ (``estimate_std``'s last row, rad → deg);
- a DOF the thrusters do not act on (``health_inputs.passive_dofs``) is not judged, whatever its
  final error; the others still are;
- the NEES limit is χ²₉(0.999) (scipy), a mean 0.1 % below it healthy, 0.1 % above it not;
- a sensor is named in an unhealthy estimate's reason when more than 10 % of its fixes were refused
  by the gate (``REJECTED_WARN_SHARE``): at 11 % it is, at 10 % it is not.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from uvdp_mj.simulation import metrics

STEP = np.array([5.0, 0.0, 0.0, 0.0, 0.0, 90.0])  # base tolerance [0.1, 0.01, 0.01, 0.5, 0.5, 1.8]
BASE = np.array([0.1, 0.01, 0.01, 0.5, 0.5, 1.8])


def _nav_result(rms, std_last, passive=()):
    n = 100
    acc = {"estimate_steps": n, "estimate_sse": list(n * np.asarray(rms, float) ** 2),
           "nees_sum": 9.0 * n, "nees_steps": n, "nees_not_finite": 0}  # fmt: skip
    std = np.zeros((3, 12))
    std[-1, :6] = std_last
    return SimpleNamespace(
        accum=acc, n_steps=1000, timestep=0.001, status="ok", measurements=[],
        health_inputs={"vehicle_length": 1.0, "observer": "ekf", "passive_dofs": list(passive)},
        estimate_std=std,
    )  # fmt: skip


def test_tolerance_widens_by_three_sigma_of_the_estimate():
    rms = [0.02, 0.001, 0.003, math.radians(0.1), math.radians(0.02), math.radians(0.3)]  # m, rad
    own = [0.01, 0.004, 0.001, math.radians(0.05), math.radians(0.2), math.radians(0.1)]
    h = metrics.health(_nav_result(rms, own), np.zeros(6), STEP)
    sigma = np.maximum(np.r_[rms[:3], np.degrees(rms[3:])], np.r_[own[:3], np.degrees(own[3:])])
    np.testing.assert_allclose(h["tolerance_estimate_3sigma"], 3.0 * sigma, rtol=1e-12)
    np.testing.assert_allclose(h["tolerance"], BASE + 3.0 * sigma, rtol=1e-12)
    # just inside and just outside x's widened tolerance 0.1 + 3·0.02 = 0.16 m
    fe = np.zeros(6)
    fe[0] = 0.159
    assert metrics.health(_nav_result(rms, own), fe, STEP)["within_tolerance"] is True
    fe[0] = 0.161
    assert metrics.health(_nav_result(rms, own), fe, STEP)["within_tolerance"] is False


def test_a_passive_dof_is_not_judged():
    fe = np.array([0.0, 0.0, 0.0, 0.0, 7.0, 0.0])  # pitch 7° off: far outside 0.5°
    zero = np.zeros(6)
    assert metrics.health(_nav_result(zero, zero), fe, STEP)["within_tolerance"] is False
    h = metrics.health(_nav_result(zero, zero, passive=["pitch"]), fe, STEP)
    assert h["within_tolerance"] is True and h["outside_tolerance"] == []
    fe[5] = 2.0  # yaw still judged
    h = metrics.health(_nav_result(zero, zero, passive=["pitch"]), fe, STEP)
    assert h["within_tolerance"] is False and h["outside_tolerance"] == ["yaw 2 > 1.8 deg"]


@pytest.mark.parametrize(("share", "named"), [(0.11, True), (0.10, False)])
def test_a_sensor_is_named_above_ten_percent_rejected(share, named):
    acc = {"estimate_steps": 100, "estimate_sse": [0.01] * 6,
           "nees_sum": 100 * 40.0, "nees_steps": 100, "nees_not_finite": 0}  # fmt: skip
    sensors = {"usbl": {"rejected_share": share}, "dvl": {"rejected_share": 0.0}}
    est = metrics.estimate_health(acc, sensors, "ekf")
    assert est["unhealthy"]
    assert ("usbl: 11 % rejected; NEES mean 40" in est["reason"]) is named, est["reason"]
    assert "dvl" not in est["reason"]


def test_the_nees_limit_is_the_chi2_9_quantile_at_999_per_mille():
    """A mean 9-state NEES above χ²₉(0.999) = 27.877 (scipy) is overconfident, just below it not."""
    from scipy.stats import chi2

    limit = chi2.ppf(0.999, 9)
    assert metrics.NEES_LIMIT == pytest.approx(limit, abs=5e-4)

    def est(mean):
        acc = {"estimate_steps": 100, "estimate_sse": [0.01] * 6,
               "nees_sum": 100 * mean, "nees_steps": 100, "nees_not_finite": 0}  # fmt: skip
        return metrics.estimate_health(acc, {}, "ekf")

    assert not est(0.999 * limit)["unhealthy"]
    assert est(1.001 * limit)["unhealthy"]
