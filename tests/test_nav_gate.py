"""The EKF's χ² innovation gate (uvdp_mj.navigation.observers.sensor_table, kernels.ekf_fuse).

The threshold of a sensor is the χ²_m quantile at ``gate_probability`` with m the dimension of
its measurement (the module docstring; Bar-Shalom, Li & Kirubarajan 2001 §5.4): checked against
``scipy.stats.chi2.ppf`` for every kind, and in the filter: a USBL fix with NIS = 13 — above
χ²₁(0.999) = 10.83, below χ²₃(0.999) = 16.27 — is fused, one with NIS = 17 is rejected.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from tests.test_nav_observers import SEABED
from uvdp_mj.navigation.observers import S_GATE, make_observer, sensor_table
from uvdp_mj.navigation.sensors import parse_sensors

#: the measurement dimension of each kind, by hand (position 3, velocity 3, depth 1, attitude 3,
#: specific force + rate 6, horizontal position 2)
DIM = {"usbl": 3, "dvl": 3, "depth": 1, "ahrs": 3, "imu": 6, "gps": 2}


def _every_kind():
    return parse_sensors([{"kind": k, "rate": 1.0} for k in DIM], seabed=SEABED)


@pytest.mark.parametrize("p", [0.999, 0.99, 0.9])
def test_gate_threshold_is_the_chi2_quantile_of_each_kinds_dimension(p):
    specs = _every_kind()
    T = sensor_table(specs, p)
    for s, row in zip(specs, T, strict=True):
        want = stats.chi2.ppf(p, DIM[s.kind])
        assert row[S_GATE] == pytest.approx(want, rel=1e-9), (s.kind, row[S_GATE], want)


def test_gate_probability_one_disables_the_gate():
    assert np.all(np.isinf(sensor_table(_every_kind(), 1.0)[:, S_GATE]))


@pytest.mark.parametrize("engine", ["numba", "python"])
@pytest.mark.parametrize("nis, fused", [(13.0, True), (17.0, False)])
def test_a_usbl_fix_between_the_1_and_3_dof_thresholds_is_fused(engine, nis, fused):
    """P₀ = I on the position (initial_std 1 m), the USBL off the origin at a slant range of
    100 m with 1 % noise (σ = 1 m): S = 2 I, so an innovation of √(2·NIS) along x has that NIS."""
    specs = parse_sensors([
        {"kind": "imu", "rate": 100.0},
        {"kind": "usbl", "rate": 1.0, "noise": 0.01, "transceiver": [60.0, -80.0, 0.0]},
    ])  # fmt: skip
    obs = make_observer("ekf", engine)
    eta0 = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])  # 100 m from the transceiver
    obs.reset(None, specs, {"initial_eta": eta0}, np.random.default_rng(0))
    z = eta0[:3] + [np.sqrt(2.0 * nis), 0.0, 0.0]
    code = obs.update(1, (0.0, z, np.ones(3, bool)))
    got_code, y, sy, got_nis = obs.innovation(1)
    assert got_nis == pytest.approx(nis, rel=1e-9)
    np.testing.assert_allclose(sy, np.sqrt(2.0), rtol=1e-12)
    assert (code, got_code) == ((1, 1) if fused else (0, 0)), (nis, code)
    moved = obs.estimate()[0][0] if engine == "numba" else obs.p[0]
    assert (abs(moved) > 1.0) == fused  # a fused fix pulls x halfway (K = ½ I), a rejected none
