"""uvdp_mj.physics.plant kernels against Fossen's equations written out here in matrix form (issue 15).

The kernels are loops over indices; the references below are the textbook matrix expressions
(Fossen 2021: S(·) of eq. 2.10, C_A(ν) of eq. 6.43, J(η) of eq. 2.40, the current model of
eq. 10.4) evaluated with numpy and scipy's rotations. Inertias are full symmetric matrices and the
state vectors have distinct entries, so a kernel that reads the wrong element fails.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uvdp_mj.physics.plant import (
    FAULT_EFFICIENCY,
    FAULT_OFF,
    FAULT_STUCK,
    body_state,
    cross,
    deadzone,
    hydro_qfrc,
    hydro_qfrc_fluid,
    kirchhoff_coriolis,
    thruster_update,
    wrench_of,
)

RNG = np.random.default_rng(2024)


def S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def spd(n=6, scale=100.0, seed=0):
    r = np.random.default_rng(seed)
    A = r.normal(size=(n, n))
    return scale * (A @ A.T + n * np.eye(n))


def C_of(M, nu):
    """Fossen eq. 6.43: C(ν) = [[0, −S(M₁₁ν₁+M₁₂ν₂)], [−S(M₁₁ν₁+M₁₂ν₂), −S(M₂₁ν₁+M₂₂ν₂)]]."""
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -S(a)
    C[3:, :3] = -S(a)
    C[3:, 3:] = -S(b)
    return C


def R_of(phi, theta, psi):
    return Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()


def test_cross_is_the_vector_product():
    for _ in range(20):
        a, b = RNG.normal(size=3), RNG.normal(size=3)
        out = np.empty(3)
        cross(a, b, out)
        np.testing.assert_allclose(out, np.cross(a, b), rtol=1e-13, atol=1e-15)


def test_kirchhoff_coriolis_is_fossen_643_and_does_no_work():
    M = spd(seed=1)
    for _ in range(10):
        nu = RNG.normal(size=6)
        out = np.empty(6)
        kirchhoff_coriolis(M, nu, out)
        np.testing.assert_allclose(out, C_of(M, nu) @ nu, rtol=1e-11, atol=1e-9)
        assert abs(nu @ out) < 1e-9 * np.abs(out).max() * np.abs(nu).max()  # νᵀC(ν)ν = 0


def T_of(phi, theta):
    return np.array(
        [
            [1.0, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
            [0.0, math.cos(phi), -math.sin(phi)],
            [0.0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)],
        ]
    )


@pytest.mark.parametrize(
    ("euler", "psi_prev", "psi_expected"),
    [
        ((0.3, -0.4, 2.5), 0.0, 2.5),
        ((-0.2, 0.5, -3.0), 2.0 * math.pi + 3.0, 4.0 * math.pi - 3.0),  # unwrapped near ψ_prev
        ((0.1, 0.2, 3.1), -3.1, 3.1 - 2.0 * math.pi),
    ],
)
def test_body_state_reads_the_free_joint(euler, psi_prev, psi_expected):
    phi, theta, psi = euler
    R = R_of(phi, theta, psi)
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    qpos_adr, qvel_adr = 3, 2  # the free joint is not the first joint
    qpos = np.full(12, np.nan)
    qpos[qpos_adr : qpos_adr + 7] = [1.5, -2.0, 7.0, w, x, y, z]
    v_world, omega_b = np.array([0.4, -0.3, 0.2]), np.array([0.05, -0.1, 0.2])
    qvel = np.full(10, np.nan)
    qvel[qvel_adr : qvel_adr + 6] = np.r_[v_world, omega_b]
    Rout, eta, nu, eta_dot = np.empty((3, 3)), np.empty(6), np.empty(6), np.empty(6)
    body_state(qpos, qvel, qpos_adr, qvel_adr, psi_prev, Rout, eta, nu, eta_dot)
    np.testing.assert_allclose(Rout, R, atol=1e-12)
    np.testing.assert_allclose(eta, [1.5, -2.0, 7.0, phi, theta, psi_expected], atol=1e-12)
    np.testing.assert_allclose(nu, np.r_[R.T @ v_world, omega_b], atol=1e-12)
    np.testing.assert_allclose(eta_dot, np.r_[v_world, T_of(phi, theta) @ omega_b], atol=1e-12)


def _fossen(R, nu, bias_body, tau_thr, tau_dist, M_RB, M_A, D_l, D_q, r_b, B, v_c):
    """ν̇ and the body-frame hydrodynamic force from eq. 10.4 with ν_r = ν − ν_c."""
    vc = R.T @ v_c
    nu_c = np.r_[vc, 0, 0, 0]
    nuc_dot = np.r_[-np.cross(nu[3:], vc), 0, 0, 0]  # d/dt (Rᵀ v_c) = −ω × Rᵀ v_c
    nu_r = nu - nu_c
    fB = R.T @ np.array([0.0, 0.0, -B])  # buoyancy acts upwards (−z in NED)
    g = np.r_[fB, np.cross(r_b, fB)]
    D = np.diag(D_l) + np.diag(D_q * np.abs(nu_r))
    tau_h = tau_dist - C_of(M_A, nu_r) @ nu_r - D @ nu_r + g
    nu_dot = np.linalg.solve(M_RB + M_A, tau_thr + tau_h - bias_body + M_A @ nuc_dot)
    return nu_dot, tau_h - M_A @ (nu_dot - nuc_dot)


@pytest.mark.parametrize("current", [(0.0, 0.0, 0.0), (0.5, -0.3, 0.1)])
def test_hydro_qfrc_is_fossen_with_current(current):
    R = R_of(0.2, -0.3, 1.1)
    M_RB = spd(seed=3, scale=50.0)
    M_A = spd(seed=4, scale=20.0)
    nu = np.array([0.6, -0.2, 0.3, 0.1, -0.15, 0.25])
    qvel_adr = 1
    qfrc_bias = np.full(8, np.nan)
    qfrc_bias[qvel_adr : qvel_adr + 6] = [30.0, -20.0, 400.0, 5.0, -7.0, 3.0]
    # the body-frame rigid-body bias b = Pᵀ qfrc_bias + M_RB [ω × ν₁; 0]
    bias_body = np.r_[R.T @ qfrc_bias[qvel_adr : qvel_adr + 3], qfrc_bias[qvel_adr + 3 :][:3]]
    bias_body = bias_body + M_RB[:, :3] @ np.cross(nu[3:], nu[:3])
    tau_thr = np.array([100.0, -50.0, 20.0, 10.0, -5.0, 8.0])
    tau_dist = np.array([3.0, 4.0, -5.0, 0.5, 0.25, -1.0])
    D_l = np.array([70.0, 100.0, 200.0, 30.0, 40.0, 50.0])
    D_q = np.array([700.0, 800.0, 900.0, 300.0, 400.0, 500.0])
    r_b = np.array([0.01, -0.02, -0.3])
    B, v_c = 1500.0, np.array(current)
    qfrc = np.full(8, np.nan)
    nu_dot = np.empty(6)
    hydro_qfrc(R, nu, qfrc_bias, qvel_adr, tau_thr, tau_dist, M_RB, M_A,
               np.linalg.inv(M_RB + M_A), D_l, D_q, r_b, B, v_c, qfrc, nu_dot)  # fmt: skip
    want_dot, tau_h = _fossen(R, nu, bias_body, tau_thr, tau_dist, M_RB, M_A, D_l, D_q, r_b, B, v_c)
    np.testing.assert_allclose(nu_dot, want_dot, rtol=1e-10, atol=1e-12)
    # Q = P τ_h, P = diag(R, I)
    np.testing.assert_allclose(qfrc[qvel_adr : qvel_adr + 6], np.r_[R @ tau_h[:3], tau_h[3:]],
                               rtol=1e-10, atol=1e-9)  # fmt: skip
    assert np.isnan(qfrc[0]) and np.isnan(qfrc[7])  # other joints untouched
    # what MuJoCo then integrates: M_RB ν̇ = τ_thr + Pᵀ Q − b  (so ν̇ is Fossen's)
    np.testing.assert_allclose(M_RB @ nu_dot, tau_thr + tau_h - bias_body, rtol=1e-9, atol=1e-9)


def test_deadzone_limits_are_both_used():
    for lo, hi in [(-300.0, 400.0), (-5.0, 1.0), (2.0, 3.0)]:
        for x in np.linspace(-1000, 1000, 41):
            want = x - lo if x < lo else (x - hi if x > hi else 0.0)
            assert deadzone(float(x), lo, hi) == pytest.approx(want, abs=1e-12)


def test_thruster_update_per_thruster_limits_lag_and_faults():
    cmd = np.array([500.0, -500.0, 90.0, -90.0, 300.0, 300.0, 300.0, 300.0])
    n = cmd.size
    dz_lo = np.array([-10.0, -20.0, -30.0, -40.0, 0.0, 0.0, 0.0, 0.0])
    dz_hi = np.array([15.0, 25.0, 35.0, 45.0, 0.0, 0.0, 0.0, 0.0])
    u_min = np.array([-400.0, -450.0, -50.0, -30.0, -1e4, -1e4, -1e4, -1e4])
    u_max = np.array([410.0, 420.0, 40.0, 30.0, 1e4, 1e4, 1e4, 1e4])
    alpha = np.array([1.0, 1.0, 0.5, 0.25, 0.1, 1.0, 1.0, 1.0])
    kind = np.array([-1, -1, -1, -1, -1, FAULT_OFF, FAULT_STUCK, FAULT_EFFICIENCY], dtype=float)
    val = np.array([0, 0, 0, 0, 0, 0, -77.0, 0.25])
    motor, out = np.full(n, 10.0), np.zeros(n)
    thruster_update(cmd, dz_lo, dz_hi, u_min, u_max, alpha, kind, val, motor, out)
    v = [
        min(max(deadzone(c, a, b), lo), hi)
        for c, a, b, lo, hi in zip(cmd, dz_lo, dz_hi, u_min, u_max, strict=True)
    ]
    lagged = [10.0 + a * (x - 10.0) for a, x in zip(alpha, v, strict=True)]
    np.testing.assert_allclose(out[:5], lagged[:5], rtol=1e-14)
    np.testing.assert_allclose(motor[:5], lagged[:5], rtol=1e-14)
    assert (out[5], motor[5]) == (0.0, 0.0)  # off: no force, motor state reset
    assert (out[6], motor[6]) == (-77.0, -77.0)  # stuck
    assert out[7] == pytest.approx(0.25 * 300.0) and motor[7] == pytest.approx(300.0)


def test_wrench_of_is_the_matrix_product():
    tam = RNG.normal(size=(6, 8))
    u = RNG.normal(size=8) * 100
    out = np.empty(6)
    wrench_of(tam, u, out)
    np.testing.assert_allclose(out, tam @ u, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize(("kind", "value"), [("efficiency", 0.5), ("stuck", 120.0), ("off", None)])
def test_each_fault_kind_of_a_scenario_reaches_the_thruster(tmp_path, kind, value):
    """A fault written in a scenario acts in the loop as its kind says (the scenario's kind code
    and the thruster stage's must agree): 20 steps, the open-loop wrench well inside the limits."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation import sim as simmod

    model = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"
    val = "" if value is None else f"value = {value}\n"
    p = tmp_path / "f.toml"
    p.write_text(
        f'[scenario]\nname = "f"\nduration = 0.02\n[vehicle]\nmodel = "{model}"\n'
        f'[[plant.faults]]\nthruster = 0\nat = 0.0\nkind = "{kind}"\n{val}'
        '[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n[controller]\nname = "open_loop"\n'
        "[controller.params]\nwrench = [[0, 100, -50, 80, 10, 5, 20]]\n[output]\ndecimation = 1\n"
    )
    res = simmod.run(load_scenario(p))
    got, cmd = res.thrust[1:, 0], res.thrust_cmd[1:, 0]
    if kind == "efficiency":
        assert np.abs(cmd).min() > 1.0
        np.testing.assert_allclose(got, value * cmd, rtol=1e-12)
    elif kind == "stuck":
        np.testing.assert_allclose(got, value)
    else:
        np.testing.assert_array_equal(got, 0.0)
    # the wrench delivered is the commanded one: the allocation knew about the fault
    np.testing.assert_allclose(res.tau_applied[1:], res.tau_cmd[1:], atol=1e-6)


def _fossen_fluid(
    R, nu, bias_body, tau_thr, tau_dist, M_RB, M_A, D_l, D_q, r_b, B, v_f, a_f, rho_V
):
    """Fossen 2021 §10.1 (eq. 10.4) in a fluid moving with v_f and accelerating with a_f (NED):
    ν_c = [Rᵀv_f; 0], ν̇_c = d/dt(Rᵀv_f) = Rᵀa_f − ω × Rᵀv_f (Ṙᵀ = −S(ω)Rᵀ), plus the
    Froude–Krylov force of the accelerating flow on the displaced mass ρ∇ (Faltinsen 1990 §3.3:
    the undisturbed pressure gradient ρ a_f over the volume, acting at the centre of buoyancy)."""
    vc = R.T @ v_f
    ac = R.T @ a_f
    nuc_dot = np.r_[ac - np.cross(nu[3:], vc), 0, 0, 0]
    nu_r = nu - np.r_[vc, 0, 0, 0]
    fB = R.T @ np.array([0.0, 0.0, -B])
    f_fk = rho_V * ac
    g = np.r_[fB + f_fk, np.cross(r_b, fB) + np.cross(r_b, f_fk)]
    D = np.diag(D_l) + np.diag(D_q * np.abs(nu_r))
    tau_h = tau_dist - C_of(M_A, nu_r) @ nu_r - D @ nu_r + g
    nu_dot = np.linalg.solve(M_RB + M_A, tau_thr + tau_h - bias_body + M_A @ nuc_dot)
    return nu_dot, tau_h - M_A @ (nu_dot - nuc_dot)


@pytest.mark.parametrize(
    ("v_f", "a_f", "rho_V"),
    [
        ((0.5, -0.3, 0.1), (0.0, 0.0, 0.0), 0.0),
        ((0.5, -0.3, 0.1), (0.2, -0.7, 0.4), 0.0),  # fluid acceleration, Froude–Krylov off
        ((-0.2, 0.6, -0.4), (0.3, 0.5, -0.8), 153.0),  # ρ∇ = B/g for B = 1500 N
        ((0.0, 0.0, 0.0), (-0.6, 0.1, 0.9), 153.0),
    ],
)
def test_hydro_qfrc_fluid_is_fossen_relative_velocity_and_froude_krylov(v_f, a_f, rho_V):
    R = R_of(-0.25, 0.35, -2.0)
    M_RB = spd(seed=5, scale=50.0)
    M_A = spd(seed=6, scale=20.0)
    nu = np.array([0.4, 0.3, -0.2, -0.12, 0.2, 0.15])
    qvel_adr = 2
    qfrc_bias = np.full(9, np.nan)
    qfrc_bias[qvel_adr : qvel_adr + 6] = [-25.0, 35.0, 380.0, -4.0, 6.0, -2.0]
    bias_body = np.r_[R.T @ qfrc_bias[qvel_adr : qvel_adr + 3], qfrc_bias[qvel_adr + 3 :][:3]]
    bias_body = bias_body + M_RB[:, :3] @ np.cross(nu[3:], nu[:3])
    tau_thr = np.array([-80.0, 60.0, 25.0, -12.0, 7.0, 9.0])
    tau_dist = np.array([2.0, -3.0, 6.0, -0.4, 0.3, 1.2])
    D_l = np.array([75.0, 105.0, 210.0, 35.0, 45.0, 55.0])
    D_q = np.array([710.0, 820.0, 930.0, 310.0, 420.0, 530.0])
    r_b = np.array([0.03, -0.05, -0.25])  # three distinct components: r_b × f fully exercised
    B = 1500.0
    v_f, a_f = np.array(v_f), np.array(a_f)
    qfrc, nu_dot = np.full(9, np.nan), np.empty(6)
    hydro_qfrc_fluid(R, nu, qfrc_bias, qvel_adr, tau_thr, tau_dist, M_RB, M_A,
                     np.linalg.inv(M_RB + M_A), D_l, D_q, r_b, B, v_f, a_f, rho_V, qfrc,
                     nu_dot)  # fmt: skip
    want_dot, tau_h = _fossen_fluid(R, nu, bias_body, tau_thr, tau_dist, M_RB, M_A, D_l, D_q,
                                    r_b, B, v_f, a_f, rho_V)  # fmt: skip
    np.testing.assert_allclose(nu_dot, want_dot, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(qfrc[qvel_adr : qvel_adr + 6], np.r_[R @ tau_h[:3], tau_h[3:]],
                               rtol=1e-10, atol=1e-9)  # fmt: skip
    assert np.isnan(qfrc[:qvel_adr]).all() and np.isnan(qfrc[qvel_adr + 6 :]).all()
    np.testing.assert_allclose(M_RB @ nu_dot, tau_thr + tau_h - bias_body, rtol=1e-9, atol=1e-9)
    if not a_f.any():  # no fluid acceleration: the constant-current kernel, bit for bit
        q0, n0 = np.full(9, np.nan), np.empty(6)
        hydro_qfrc(R, nu, qfrc_bias, qvel_adr, tau_thr, tau_dist, M_RB, M_A,
                   np.linalg.inv(M_RB + M_A), D_l, D_q, r_b, B, v_f, q0, n0)  # fmt: skip
        np.testing.assert_array_equal(n0, nu_dot)
        np.testing.assert_array_equal(q0[qvel_adr : qvel_adr + 6], qfrc[qvel_adr : qvel_adr + 6])


def test_a_neutral_body_in_an_accelerating_fluid_moves_with_it():
    """Module docstring: r_b = r_g, m = ρ∇, W = B, no thrust, moving with the fluid (ν_r = 0):
    (M_RB + M_A)(ν̇ − ν̇_c) = 0, i.e. the body accelerates as the fluid does (ν̇ = ν̇_c). The
    rigid-body bias of such a body at rest relative to the fluid is the weight alone."""
    R = R_of(0.1, -0.2, 0.7)
    m, rg = 153.0, np.array([0.0, 0.0, 0.1])
    M_RB = np.zeros((6, 6))
    M_RB[:3, :3] = m * np.eye(3)
    M_RB[:3, 3:] = -m * S(rg)
    M_RB[3:, :3] = m * S(rg)
    M_RB[3:, 3:] = np.diag([20.0, 25.0, 30.0]) - m * S(rg) @ S(rg)
    M_A = spd(seed=7, scale=10.0)
    W = m * 9.81
    v_f, a_f = np.array([0.3, -0.2, 0.1]), np.array([0.5, 0.4, -0.3])
    nu = np.r_[R.T @ v_f, 0.0, 0.0, 0.0]  # moving with the fluid, not rotating
    # MuJoCo's qfrc_bias at ω = 0: the weight only, +W along NED z on the world force rows
    # (qfrc_bias is what the applied forces must cancel), the moment r_g × f_W in the body frame
    fW_b = R.T @ np.array([0.0, 0.0, W])
    qfrc_bias = np.r_[-R @ fW_b, -np.cross(rg, fW_b)]
    qfrc, nu_dot = np.empty(6), np.empty(6)
    hydro_qfrc_fluid(R, nu, qfrc_bias, 0, np.zeros(6), np.zeros(6), M_RB, M_A,
                     np.linalg.inv(M_RB + M_A), np.full(6, 50.0), np.full(6, 300.0), rg, W,
                     v_f, a_f, m, qfrc, nu_dot)  # fmt: skip
    np.testing.assert_allclose(nu_dot, np.r_[R.T @ a_f, 0.0, 0.0, 0.0], rtol=1e-9, atol=1e-12)
