"""Navigation observers: kernel = reference, EKF consistency (NEES), passive decay rate, delay
handling, the χ² gate, and the RexROV-at-100-m accuracy (uvdp_mj.navigation.observers)."""

import math

import numpy as np
import pytest
from scipy import stats

from uvdp_mj.navigation.observers import (
    make_observer,
    passive_gains,
    restoring,
    run_observer,
)
from uvdp_mj.navigation.sensors import Seabed, generate, parse_sensors, rot_zyx
from uvdp_mj.navigation.truth import sinusoidal_trajectory
from uvdp_mj.physics.vehicle import describe, load_model

SEABED = Seabed(depth=130.0)


@pytest.fixture(scope="module")
def rexrov():
    from uvdp_mj.core.data import models_dir

    return describe(load_model(models_dir() / "rov6dof.xml"))


def suite(usbl_latency=0.0, usbl_outliers=None, dvl_dropout=None, ahrs_bias=None, imu_bias=True):
    usbl = {
        "kind": "usbl",
        "rate": 1.0,
        "noise": 0.005,
        # off the origin (a ship 29 m from the vehicle's mean horizontal position, at the
        # surface): the slant range is not |p|
        "transceiver": [15.0, -25.0, 0.0],
        "latency": usbl_latency,
    }
    if usbl_outliers:
        usbl["outliers"] = usbl_outliers
    dvl = {
        "kind": "dvl",
        "rate": 5.0,
        "noise": [0.002, 0.003],
        "max_range": 100.0,
        "position": [0.5, 0.0, 0.6],
    }
    if dvl_dropout:
        dvl["dropout"] = dvl_dropout
    imu = {"kind": "imu", "rate": 100.0, "noise": [0.01, 0.02]}
    if imu_bias:
        imu["bias"] = {"model": "random_walk", "sigma": [3e-4] * 3 + [2e-3] * 3}
    ahrs = {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.1, 0.5]}
    if ahrs_bias:
        ahrs["bias"] = ahrs_bias
    depth = {"kind": "depth", "rate": 10.0, "noise": 0.02, "position": [-0.5, 0.0, -0.3]}
    return parse_sensors([usbl, dvl, imu, depth, ahrs], seabed=SEABED)


def trajectory(duration, dt=0.01, amp=(1.0, 1.0, 0.3, 0.03, 0.03, 0.2)):
    return sinusoidal_trajectory(
        duration, dt, [20.0, -10.0, 100.0, 0.0, 0.0, 0.4], amp, [40.0, 55.0, 30.0, 20.0, 25.0, 60.0],
        [0.0, 1.0, 2.0, 0.5, 1.5, 0.3],
    )  # fmt: skip


def position_rms(res, skip_s=10.0):
    k = res["t"] >= skip_s
    e = res["error_eta"][k, :3]  # 3-D position error
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


# ------------------------------------------------------------------------------------------------
# kernels equal their NumPy references
# ------------------------------------------------------------------------------------------------
def test_ekf_kernel_equals_reference():
    specs = suite(
        usbl_latency=0.3,
        usbl_outliers={"probability": 0.15, "magnitude": 30.0},
        dvl_dropout={"probability": 0.2, "burst": 3},
        ahrs_bias={"model": "gauss_markov", "sigma": [0, 0, 1.0], "tau": 100.0},
    )
    t, eta, nu, nud = trajectory(12.0)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(11), SEABED)
    kw = dict(seabed=SEABED, measurements=meas, params={"perturb_initial": True})
    a = run_observer(t, eta, nu, nud, specs, "ekf", seed=3, engine="numba", **kw)
    b = run_observer(t, eta, nu, nud, specs, "ekf", seed=3, engine="python", **kw)
    for key in ("eta_hat", "nu_hat", "estimate_std"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-12, err_msg=key)
    np.testing.assert_array_equal(a["observer"].diag[:, 3], b["observer"].diag[:, 3])
    assert a["observer"].ist[5] == b["observer"].n_replays > 0  # delayed USBL fixes replayed
    assert a["observer"].diag[0, 3] > 0  # some outliers gated


def test_passive_kernel_equals_reference(rexrov):
    # DVL bottom-lock losses: the held velocity is dropped on a lost sample (a branch of its own)
    specs = suite(dvl_dropout={"probability": 0.2, "burst": 3})
    t, eta, nu, nud = trajectory(12.0)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(12), SEABED)
    kw = dict(
        seabed=SEABED, measurements=meas, vehicle=rexrov, params={"initial_eta": eta[0] + 0.3}
    )
    a = run_observer(t, eta, nu, nud, specs, "passive", engine="numba", **kw)
    b = run_observer(t, eta, nu, nud, specs, "passive", engine="python", **kw)
    for key in ("eta_hat", "nu_hat"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-12, err_msg=key)


# ------------------------------------------------------------------------------------------------
# EKF consistency: NEES over 50 seeded runs in the 95 % χ² interval
# ------------------------------------------------------------------------------------------------
def test_ekf_nees_is_consistent():
    """A smooth kinematic motion (linear-ish), every sensor as the filter models it (no outliers,
    no gate): N·NEES̄ at a time ~ χ²(9N) over N = 50 runs with independent noise and initial
    errors drawn from P₀. Checked at t = 5, 10, 20 s (each its own 95 % interval)."""
    specs = suite()
    t, eta, nu, nud = trajectory(20.0)
    N = 50
    checks = [500, 1000, 2000]  # record rows (10 ms)
    nees = np.zeros((N, len(checks)))
    for s in range(N):
        r = run_observer(
            t, eta, nu, nud, specs, "ekf", seed=1000 + s, seabed=SEABED, nees=True,
            params={"perturb_initial": True, "gate_probability": 1.0},
        )  # fmt: skip
        nees[s] = r["nees"][checks]
    lo, hi = stats.chi2.ppf(0.025, 9 * N) / N, stats.chi2.ppf(0.975, 9 * N) / N
    mean = nees.mean(axis=0)
    print(f"NEES mean over {N} runs at t = 5/10/20 s: {mean} (95 % interval [{lo:.3f}, {hi:.3f}])")
    assert np.all((lo <= mean) & (mean <= hi)), (mean, lo, hi)


# ------------------------------------------------------------------------------------------------
# passive observer: the error decays at the documented rate on the nominal plant
# ------------------------------------------------------------------------------------------------
def _plant_rhs(x, tau, b, veh, M_inv):
    eta, nu = x[:6], x[6:]
    J = np.zeros((6, 6))
    J[:3, :3] = rot_zyx(*eta[3:6])
    f, th = eta[3], eta[4]
    J[3:, 3:] = [
        [1, math.sin(f) * math.tan(th), math.cos(f) * math.tan(th)],
        [0, math.cos(f), -math.sin(f)],
        [0, math.sin(f) / math.cos(th), math.cos(f) / math.cos(th)],
    ]
    g = np.empty(6)
    restoring(eta, veh.weight, veh.buoyancy, veh.r_g, veh.r_b, g)
    return np.concatenate([J @ nu, M_inv @ (tau - veh.D_l * nu - g + J.T @ b)]), J


@pytest.mark.parametrize("with_velocity", [False, True])
def test_passive_error_decays_at_the_documented_rate(rexrov, with_velocity):
    """Nominal plant M ν̇ = −D_l ν − g(η) + τ + Jᵀb (b constant, NED), exact pose (and velocity)
    measurements every 10 ms; gain rule with Ω = 0.4 rad/s: poles −Ω, −2Ω, −3Ω per DOF, so the
    error [J⁻¹η̃, ν̃, Jᵀb̃] decays as e^{−0.4 t} (least-squares slope of log‖e‖ over 12–25 s; the held measurements leave a floor ∝ the plant's speed × the 10 ms period, so the wobble of τ is kept small)."""
    tabs = [
        {"kind": "usbl", "rate": 100.0, "noise": 0.0},
        {"kind": "depth", "rate": 100.0, "noise": 0.0},
        {"kind": "ahrs", "rate": 100.0, "noise": [0, 0, 0]},
    ]
    if with_velocity:
        tabs += [{"kind": "dvl", "rate": 100.0, "noise": [0, 0]}, {"kind": "imu", "rate": 100.0}]
    specs = parse_sensors(tabs, seabed=SEABED)
    omega = 0.4
    obs = make_observer("passive")
    obs.reset(rexrov, specs, {"omega": omega, "omega_velocity": 1.0, "bias_time_constant": 1e12})
    M = rexrov.M_RB + rexrov.M_A
    M_inv = np.linalg.inv(M)
    b_true = np.array([80.0, -50.0, 120.0, 10.0, -20.0, 30.0])
    x = np.concatenate([[0.0, 0.0, 100.0, 0.0, 0.0, 0.3], np.zeros(6)])
    obs.z[:6] = x[:6] + [0.5, -0.4, 0.3, 0.02, -0.02, 0.05]
    obs.z[6:12] = [0.05, 0.0, -0.03, 0.0, 0.01, 0.0]
    h, n_sub = 0.01, 5
    ts, errs = [], []
    g = np.empty(6)
    obs.predict(0.0)
    for k in range(2501):
        t = k * h
        _, J = _plant_rhs(x, np.zeros(6), b_true, rexrov, M_inv)
        obs.update(0, (t, x[:3], np.ones(3, bool)))
        obs.update(1, (t, x[2:3], np.ones(1, bool)))
        obs.update(2, (t, x[3:6], np.ones(3, bool)))
        if with_velocity:
            val = np.zeros(8)
            val[:3] = x[6:9]
            obs.update(3, (t, val, np.ones(8, bool)))
            obs.update(4, (t, np.concatenate([[0, 0, -9.81], x[9:12]]), np.ones(6, bool)))
        zh = obs.z
        e_eta = x[:6] - zh[:6]
        errs.append(
            np.concatenate(
                [np.linalg.solve(J, e_eta), x[6:] - zh[6:12], J.T @ (b_true - zh[12:18])]
            )
        )
        ts.append(t)
        # τ held over [t, t + h] for both: the restoring force and the bias nearly cancelled (the
        # vehicle stays near its pose, so J and g stay near their linearisation) plus a small wobble
        restoring(x[:6], rexrov.weight, rexrov.buoyancy, rexrov.r_g, rexrov.r_b, g)
        tau = g - J.T @ b_true + 0.01 * np.sin(0.2 * t + np.arange(6))
        for _ in range(n_sub):  # plant: RK4 at 2 ms
            dt = h / n_sub
            k1, _ = _plant_rhs(x, tau, b_true, rexrov, M_inv)
            k2, _ = _plant_rhs(x + 0.5 * dt * k1, tau, b_true, rexrov, M_inv)
            k3, _ = _plant_rhs(x + 0.5 * dt * k2, tau, b_true, rexrov, M_inv)
            k4, _ = _plant_rhs(x + dt * k3, tau, b_true, rexrov, M_inv)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        obs.predict(t + h, tau)
    ts = np.array(ts)
    en = np.linalg.norm(np.array(errs), axis=1)
    w = (ts >= 12) & (ts <= 25)
    slope = np.polyfit(ts[w], np.log(en[w]), 1)[0]
    print(f"passive decay rate (velocity={with_velocity}): {-slope:.4f} 1/s (documented {omega})")
    assert abs(-slope - omega) < 0.05 * omega, slope
    K2, K4, K3, Kv, om = passive_gains(rexrov, specs, {"omega": omega, "omega_velocity": 1.0})
    np.testing.assert_allclose(om, omega)


# ------------------------------------------------------------------------------------------------
# delay handling and the gate
# ------------------------------------------------------------------------------------------------
def test_delay_replay_beats_ignoring_a_1s_usbl_delay():
    specs = suite(usbl_latency=1.0)
    t, eta, nu, nud = trajectory(120.0, amp=(4.0, 3.0, 0.5, 0.03, 0.03, 0.3))
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(21), SEABED)
    rms = {}
    for mode in ("replay", "ignore"):
        r = run_observer(
            t, eta, nu, nud, specs, "ekf", seabed=SEABED, measurements=meas, params={"delay": mode}
        )
        rms[mode] = position_rms(r)
    print(
        f"1 s USBL delay: position RMS replay {rms['replay']:.3f} m, ignore {rms['ignore']:.3f} m"
    )
    assert rms["replay"] < 0.8 * rms["ignore"], rms


def test_gate_rejects_usbl_outliers():
    specs = suite(usbl_outliers={"probability": 0.1, "magnitude": 20.0})
    t, eta, nu, nud = trajectory(200.0)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(22), SEABED)
    kw = dict(seabed=SEABED, measurements=meas)
    gated = run_observer(t, eta, nu, nud, specs, "ekf", **kw)
    open_ = run_observer(t, eta, nu, nud, specs, "ekf", params={"gate_probability": 1.0}, **kw)
    n_out = int(meas[0].extra["outlier"].sum())
    n_rej = int(gated["observer"].diag[0, 3])
    print(f"USBL outliers {n_out}, rejected {n_rej}; RMS gated {position_rms(gated):.3f} m, "
          f"ungated {position_rms(open_):.3f} m")  # fmt: skip
    assert n_out >= 10 and abs(n_rej - n_out) <= max(2, 0.1 * n_out)
    # measured (seed 22): 22 outliers, 22 rejected; RMS gated 0.123 m, ungated 0.797 m (ratio
    # 0.154); bounds 2×
    assert position_rms(gated) < 0.25
    assert position_rms(gated) < 0.3 * position_rms(open_)


def test_rexrov_100m_ekf_rms_below_half_the_usbl_noise():
    """RexROV-like station keeping at 100 m under a transceiver at the surface, USBL 0.5 % of the
    slant range at 1 Hz + DVL 5 Hz + IMU 100 Hz + depth + AHRS: the EKF's 3-D position error RMS
    ≤ half the raw USBL fixes' 3-D error RMS."""
    specs = suite()
    t, eta, nu, nud = trajectory(300.0, amp=(0.3, 0.3, 0.1, 0.01, 0.01, 0.03))
    r = run_observer(t, eta, nu, nud, specs, "ekf", seed=5, seabed=SEABED)
    m = r["measurements"][0]
    raw = m.value - (eta[m.extra["truth_index"], :3])
    raw_rms = float(np.sqrt(np.mean(np.sum(raw**2, axis=1))))
    ekf_rms = position_rms(r, skip_s=30.0)
    print(f"RexROV at 100 m: EKF position RMS {ekf_rms:.3f} m vs raw USBL {raw_rms:.3f} m")
    assert ekf_rms <= 0.5 * raw_rms
    assert ekf_rms <= 0.088  # measured (seed 5) 0.044 m against raw 0.874 m: bound 2×


# ------------------------------------------------------------------------------------------------
# interface errors
# ------------------------------------------------------------------------------------------------
def test_observer_errors_name_the_key(rexrov):
    with pytest.raises(ValueError, match="navigation.observer: unknown observer 'kalman'"):
        make_observer("kalman")
    no_imu = parse_sensors([{"kind": "usbl", "rate": 1.0}])
    with pytest.raises(ValueError, match="navigation.observer: the ekf needs an imu"):
        make_observer("ekf").reset(rexrov, no_imu, {})
    with pytest.raises(ValueError, match="navigation.observer: passive needs a pose measurement"):
        make_observer("passive").reset(rexrov, no_imu, {})


def test_truth_observer_replays_the_truth():
    specs = suite()
    t, eta, nu, nud = trajectory(3.0)
    r = run_observer(t, eta, nu, nud, specs, "truth", seabed=SEABED)
    np.testing.assert_allclose(r["error_eta"], 0.0, atol=1e-12)
    np.testing.assert_allclose(r["error_nu"], 0.0, atol=1e-12)
