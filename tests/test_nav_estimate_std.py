"""The EKF's covariance propagation and ``estimate_std`` against a hand propagation.

A stationary vehicle at a tilted attitude (φ, θ, ψ) = (11°, −6°, 46°), an IMU alone (no aiding:
P only grows) with random-walk biases on the accelerometer and the gyro. The error-state F and Q
are written here from the module docstring of ``uvdp_mj.navigation.observers`` as dense
matrices (F_pv = I dt, F_pθ = −½R[f]×dt², F_pa = −½R dt², F_vθ = −R[f]×dt, F_va = −R dt,
F_θθ = I (ω = 0), F_θg = −I dt, F_bb = I; Q_pp = ¼dt⁴σ_f², Q_pv = ½dt³σ_f², Q_vv = dt²σ_f²,
Q_θθ = dt²σ_g², Q_bb = σ_b² dt) and P is propagated by hand; the 1σ of (η, ν) is the diagonal of
G P Gᵀ (rows δp; T(φ, θ) δθ; Rᵀδv + S(v_b)δθ; −δb_g) plus the gyro's white noise σ_g² on the
rates. The rates' 1σ also has the closed form √(P₀,bg + σ_bg² t + σ_g²).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvdp_mj.navigation.observers import ekf_initial_cov, make_observer
from uvdp_mj.navigation.sensors import parse_sensors, rot_zyx

G0 = 9.81
ATT = (math.radians(11.0), math.radians(-6.0), math.radians(46.0))
SF, SG = 0.02, math.radians(0.05)  # white noise: m/s², rad/s
SBA = [3e-3, 2e-3, 1e-3]  # accelerometer bias random walk, m/s²/√s
SBG_DEG = [0.02, 0.01, 0.03]  # gyro bias random walk, deg/s/√s


def _S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _T(phi, theta):
    return np.array([
        [1.0, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
        [0.0, math.cos(phi), -math.sin(phi)],
        [0.0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)],
    ])  # fmt: skip


def _hand(P0, n_steps, dt, sbg):
    R = rot_zyx(*ATT)
    f = -R.T @ np.array([0.0, 0.0, G0])  # specific force at rest
    I3 = np.eye(3)
    F = np.eye(16)
    F[0:3, 3:6] = I3 * dt
    F[0:3, 6:9] = -0.5 * R @ _S(f) * dt**2
    F[0:3, 9:12] = -0.5 * R * dt**2
    F[3:6, 6:9] = -R @ _S(f) * dt
    F[3:6, 9:12] = -R * dt
    F[6:9, 12:15] = -I3 * dt
    Q = np.zeros((16, 16))
    Q[0:3, 0:3] = 0.25 * dt**4 * SF**2 * I3
    Q[0:3, 3:6] = Q[3:6, 0:3] = 0.5 * dt**3 * SF**2 * I3
    Q[3:6, 3:6] = dt**2 * SF**2 * I3
    Q[6:9, 6:9] = dt**2 * SG**2 * I3
    Q[9:12, 9:12] = np.diag(np.square(SBA)) * dt
    Q[12:15, 12:15] = np.diag(np.square(sbg)) * dt
    P = P0.copy()
    for _ in range(n_steps):
        P = F @ P @ F.T + Q
    Gm = np.zeros((12, 16))
    Gm[0:3, 0:3] = I3
    Gm[3:6, 6:9] = _T(ATT[0], ATT[1])
    Gm[6:9, 3:6] = R.T  # v_b = 0: no S(v_b) δθ term
    Gm[9:12, 12:15] = -I3
    var = np.diag(Gm @ P @ Gm.T).copy()
    var[9:] += SG**2
    return P, np.sqrt(var), f


@pytest.mark.parametrize("engine", ["numba", "python"])
def test_estimate_std_is_the_hand_propagated_covariance(engine):
    specs = parse_sensors([{
        "kind": "imu", "rate": 100.0, "noise": [SF, math.degrees(SG)],
        "bias": {"model": "random_walk", "sigma": SBA + SBG_DEG},
    }])  # fmt: skip
    sbg = np.radians(SBG_DEG)
    dt, n = 0.01, 1500  # 15 s
    params = {"initial_eta": [5.0, -3.0, 40.0, *ATT]}
    obs = make_observer("ekf", engine)
    obs.reset(None, specs, params, np.random.default_rng(0))
    P_hand, std_hand, f = _hand(ekf_initial_cov(specs, params), n, dt, sbg)
    u = np.concatenate([f, np.zeros(3)])
    for k in range(n + 1):
        assert obs.update(0, (k * dt, u, np.ones(6, bool))) == 1
    _, _, std = obs.estimate()
    P = obs.P
    np.testing.assert_allclose(P, P_hand, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(std, std_hand, rtol=1e-9, atol=0)
    # the rates: P_bg grows as σ_bg² t (random walk), plus the gyro's white noise
    P0_bg = np.square(sbg) * 1.0  # ekf_initial_cov: a random walk's σ² · 1 s
    closed = np.sqrt(P0_bg + np.square(sbg) * n * dt + SG**2)
    np.testing.assert_allclose(std[9:], closed, rtol=1e-12)
    # the gyro bias's process noise is a visible part of the rates' 1σ (×1.26–2.2 at 15 s)
    _, std_nobias, _ = _hand(ekf_initial_cov(specs, params), n, dt, np.zeros(3))
    assert np.all(std[9:] > 1.2 * std_nobias[9:])


def test_one_step_adds_the_position_process_noise_quarter_dt4():
    """One propagation adds Q_pp = ¼dt⁴σ_f² to the position block (≈ 1e-12 m² at 100 Hz: within
    the rtol of the 15 s comparison above, so checked here on the one step's increment, to 20 %
    of Q_pp — ½dt⁴σ_f² is 100 % off)."""
    specs = parse_sensors([{"kind": "imu", "rate": 100.0, "noise": [SF, math.degrees(SG)]}])
    dt = 0.01
    params = {"initial_eta": [5.0, -3.0, 40.0, *ATT]}
    obs = make_observer("ekf", "numba")
    obs.reset(None, specs, params, np.random.default_rng(0))
    P0 = ekf_initial_cov(specs, params)
    P_hand, _, f = _hand(P0, 1, dt, np.zeros(3))
    u = np.concatenate([f, np.zeros(3)])
    for k in range(2):
        assert obs.update(0, (k * dt, u, np.ones(6, bool))) == 1
    q_pp = 0.25 * dt**4 * SF**2
    np.testing.assert_allclose(np.asarray(obs.P)[0:3, 0:3], P_hand[0:3, 0:3], rtol=0,
                               atol=0.2 * q_pp)  # fmt: skip
