"""The AHRS heading bias b_ψ of the EKF (uvdp_mj.navigation.observers / kernels.ekf_model).

The AHRS measures Θ(R R_m) + [0, 0, b_ψ] (the module docstring): the innovation of a heading
measurement z is wrap(z − ψ̂ − b̂_ψ), checked against hand values for both engines (the kernel
and the NumPy reference), and on a moving trajectory where USBL fixes and DVL velocities make the
heading observable, a constant +4° AHRS heading bias is recovered with its sign.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.test_nav_observers import SEABED, trajectory
from uvdp_mj.navigation.observers import make_observer, run_observer
from uvdp_mj.navigation.sensors import parse_sensors, rot_zyx
from uvdp_mj.physics.kinematics import quat_from_euler


def _wrap(a):
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


def _imu_ahrs():
    return parse_sensors([
        {"kind": "imu", "rate": 100.0, "noise": [0.01, 0.02]},
        {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.1, 0.5],
         "bias": {"model": "gauss_markov", "sigma": [0, 0, 2.0], "tau": 300.0}},
    ])  # fmt: skip


@pytest.mark.parametrize("engine", ["numba", "python"])
@pytest.mark.parametrize(
    "att, b, z",
    [
        ((0.1, -0.05, 0.7), 0.05, (0.12, -0.04, 0.8)),  # y = (0.02, 0.01, 0.05)
        ((0.0, 0.0, 3.1), 0.05, (0.0, 0.0, -3.1)),  # across ±π: y_ψ = 2π − 6.25
        ((0.0, 0.0, -0.4), -0.1, (0.0, 0.0, -0.45)),  # a negative bias: y_ψ = +0.05
    ],
)
def test_ahrs_innovation_is_z_minus_heading_minus_bias(engine, att, b, z):
    specs = _imu_ahrs()
    obs = make_observer("ekf", engine)
    obs.reset(None, specs, {"initial_eta": [0, 0, 10.0, *att]}, np.random.default_rng(0))
    if engine == "numba":
        obs.x[6:10] = quat_from_euler(*att)
        obs.x[16] = b
    else:
        obs.R = rot_zyx(*att)
        obs.bpsi = b
    code = obs.update(1, (0.0, np.array(z), np.ones(3, bool)))
    assert code == 1
    _, y, _, _ = obs.innovation(1)
    want = [_wrap(z[0] - att[0]), _wrap(z[1] - att[1]), _wrap(z[2] - att[2] - b)]
    np.testing.assert_allclose(y, want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("engine", ["numba", "python"])
def test_a_constant_heading_bias_is_recovered_with_its_sign(engine):
    """A sinusoidal motion at 100 m (±10 m in x and y, heading 23° ± 11°), USBL + DVL + depth + IMU + an AHRS whose
    heading reads 4° high (a constant bias: the filter's prior 1σ on b_ψ is that constant): after
    60 s the EKF's b̂_ψ is +4° within 3σ of its own covariance (measured 3.87°), and its heading
    error is small; with the sign of b_ψ in h(x) flipped, b̂_ψ goes to −4°."""
    specs = parse_sensors([
        {"kind": "usbl", "rate": 1.0, "noise": 0.002, "transceiver": [-30.0, 40.0, 5.0]},
        {"kind": "dvl", "rate": 5.0, "noise": [0.002, 0.003], "max_range": 100.0},
        {"kind": "imu", "rate": 100.0, "noise": [0.01, 0.02]},
        {"kind": "depth", "rate": 10.0, "noise": 0.02},
        {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.1, 0.5],
         "bias": {"constant": [0.0, 0.0, 4.0]}},
    ], seabed=SEABED)  # fmt: skip
    t, eta, nu, nud = trajectory(60.0, amp=(10.0, 10.0, 0.3, 0.03, 0.03, 0.2))
    r = run_observer(t, eta, nu, nud, specs, "ekf", seed=8, seabed=SEABED, engine=engine)
    obs = r["observer"]
    b_hat = math.degrees(obs.x[16] if engine == "numba" else obs.bpsi)
    sd = math.degrees(math.sqrt(obs.P[15, 15]))
    print(f"b_psi estimate {b_hat:.3f} deg (1 sigma {sd:.3f} deg), truth 4 deg")
    assert abs(b_hat - 4.0) < max(3.0 * sd, 0.05) and abs(b_hat - 4.0) < 1.0, (b_hat, sd)
    # the bias was observed: its 1σ fell from the prior 4° to 0.18° (measured; bound 2×)
    assert sd < 0.36, sd
    heading_err = np.degrees(np.abs(r["error_eta"][-100:, 5])).max()
    assert heading_err < 1.0, heading_err
