"""The paper's DRFNN controller (controllers/drfnn.py): layers, gradients, compensator, robust
term, the reference implementation vs the numba kernel, and a closed loop on a simple plant."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from numba import njit
from uvdp_mj.controllers.drfnn import (
    DRFNNController,
    DRFNNParams,
    compensator_rule,
    drfnn_forward,
    drfnn_gradient,
    drfnn_kernel,
    memberships,
    normalise,
    rule_activations,
)

from uvdp_mj.control.controller import Observation
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics.kinematics import jacobian

H = 1e-3
DEG = 180.0 / math.pi

# RexROV TAM (uuv_simulator, FLU) converted to FRD: T·TAM with T = diag(1, −1, −1, 1, −1, −1)
_TAM_FLU = np.array(
    [
        [0.15974, 0.15974, -0.15974, -0.15974, 0.70711, 0.70711, -0.70711, -0.70711],
        [-0.21361, 0.21361, -0.21361, 0.21361, 0.70711, -0.70711, 0.70711, -0.70711],
        [0.96377, 0.96377, 0.96377, 0.96377, 0.0, 0.0, 0.0, 0.0],
        [0.43523, -0.43523, 0.43523, -0.43523, -0.09122, 0.09122, -0.09122, 0.09122],
        [0.94309, 0.94309, -0.94309, -0.94309, 0.09122, 0.09122, -0.09122, -0.09122],
        [0.13689, -0.13689, -0.13689, 0.13689, -0.64880, 0.64880, 0.64880, -0.64880],
    ]
)
TAM = np.diag([1.0, -1, -1, 1, -1, -1]) @ _TAM_FLU


def vehicle(tam=TAM):
    thr = types.SimpleNamespace(min_thrust=-2000.0, max_thrust=2000.0)
    n = tam.shape[1]
    return types.SimpleNamespace(tam=tam, thrusters=(thr,) * n, n_thrusters=n, timestep=H)


def make(**kw) -> DRFNNController:
    c = DRFNNController(**kw)
    c.reset(vehicle(), np.random.default_rng(0), H)
    return c


def observation(eta, eta_dot, y_ref, y_ref_dot, y_ref_ddot=None, t=0.0) -> Observation:
    eta = np.asarray(eta, float)
    J = jacobian(eta)
    eta_dot = np.asarray(eta_dot, float)
    nu = np.linalg.solve(J, eta_dot)
    ddot = np.zeros(6) if y_ref_ddot is None else np.asarray(y_ref_ddot, float)
    return Observation(
        t, eta, eta_dot, nu, np.asarray(y_ref, float), np.asarray(y_ref_dot, float), ddot, J
    )


def random_obs(rng, t=0.0) -> Observation:
    """Moderate random observation: errors of a few cm / deg, any heading, occasional 2π offsets."""
    eta = rng.normal(0.0, [2.0, 2.0, 2.0, 0.2, 0.2, 3.0])
    e = rng.normal(0.0, [0.05, 0.05, 0.05, 0.02, 0.02, 0.02])
    y_ref = eta + e
    y_ref[5] += 2.0 * math.pi * rng.integers(-1, 2)  # ψ is continuous: the error is wrapped
    eta_dot = rng.normal(0.0, 0.05, 6)
    y_ref_dot = eta_dot + rng.normal(0.0, 0.05, 6)
    return observation(eta, eta_dot, y_ref, y_ref_dot, rng.normal(0.0, 0.1, 6), t)


# ------------------------------------------------------------------------------------------------
# layers against a hand computation (2 rules, 2 inputs)
# ------------------------------------------------------------------------------------------------
C2 = np.array([[0.0, 1.0], [2.0, -1.0]])
B2 = np.array([[1.0, 2.0], [0.5, 1.0]])
X2 = np.array([0.3, 0.4])


def test_membership_layer_by_hand():
    rho = memberships(X2, C2, B2)
    r1 = math.exp(-(((0.3 - 0.0) / 1.0) ** 2)) * math.exp(-(((0.4 - 1.0) / 2.0) ** 2))
    r2 = math.exp(-(((0.3 - 2.0) / 0.5) ** 2)) * math.exp(-(((0.4 + 1.0) / 1.0) ** 2))
    np.testing.assert_allclose(rho, [r1, r2], rtol=1e-14)


@pytest.mark.parametrize("recurrence", ["self", "global"])
def test_rule_normalisation_output_layers_by_hand(recurrence):
    mu = 1.7
    WR = np.array([0.4, -0.3])
    a_prev = np.array([0.6, 0.2])
    W = np.array([1.5, -2.0])
    rho = memberships(X2, C2, B2)
    alpha = rule_activations(rho, WR, a_prev, mu, recurrence)
    if recurrence == "self":
        f = [0.4 * 0.6, -0.3 * 0.2]
    else:
        f = [0.4 * 0.6 - 0.3 * 0.2] * 2
    hand = [1.0 / (1.0 + math.exp(-mu * (f[k] + rho[k] - 0.5))) for k in range(2)]
    np.testing.assert_allclose(alpha, hand, rtol=1e-14)
    bar = normalise(alpha)
    np.testing.assert_allclose(bar, [hand[0] / sum(hand), hand[1] / sum(hand)], rtol=1e-14)
    y, alpha2, bar2, rho2 = drfnn_forward(X2, W, WR, a_prev, C2, B2, mu, recurrence)
    np.testing.assert_allclose(y, 1.5 * bar[0] - 2.0 * bar[1], rtol=1e-14)
    np.testing.assert_allclose(alpha2, alpha, rtol=1e-15)


def test_default_rule_grid():
    c, b = DRFNNParams().rule_grid()
    assert c.shape == b.shape == (10, 2)
    np.testing.assert_allclose(c[:, 0], np.linspace(-10, 10, 10))
    np.testing.assert_allclose(c[:, 0], c[:, 1])
    np.testing.assert_allclose(b, 20.0 / 9.0)


# ------------------------------------------------------------------------------------------------
# ∂y/∂E against central finite differences of the one-step map (α(k−1) fixed)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("recurrence", ["self", "global"])
@pytest.mark.parametrize("m", [2, 10])
def test_gradient_matches_finite_differences(recurrence, m):
    rng = np.random.default_rng(42 + m)
    centres = rng.uniform(-2, 2, (m, 2))
    widths = rng.uniform(0.5, 2.0, (m, 2))
    mu = 2.3
    x = rng.uniform(-1.5, 1.5, (6, 2))
    W = rng.normal(0, 1, (6, m))
    WR = rng.normal(0, 1, (6, m))
    a_prev = rng.uniform(0.05, 0.95, (6, m))
    _, alpha, _, _ = drfnn_forward(x, W, WR, a_prev, centres, widths, mu, recurrence)
    dW, dWR = drfnn_gradient(W, a_prev, alpha, mu, recurrence)

    def y_of(W_, WR_):
        return drfnn_forward(x, W_, WR_, a_prev, centres, widths, mu, recurrence)[0]

    eps = 1e-6
    fdW = np.zeros_like(W)
    fdWR = np.zeros_like(WR)
    for i in range(6):
        for l in range(m):
            d = np.zeros_like(W)
            d[i, l] = eps
            fdW[i, l] = (y_of(W + d, WR)[i] - y_of(W - d, WR)[i]) / (2 * eps)
            fdWR[i, l] = (y_of(W, WR + d)[i] - y_of(W, WR - d)[i]) / (2 * eps)
    for analytic, fd in ((dW, fdW), (dWR, fdWR)):
        rel = np.max(np.abs(analytic - fd)) / np.max(np.abs(analytic))
        assert rel < 1e-6, rel
    # the other DOFs do not depend on this DOF's weights (one network per DOF)
    d = np.zeros_like(W)
    d[0, 0] = 1e-3
    np.testing.assert_array_equal(y_of(W + d, WR)[1:], y_of(W, WR)[1:])


# ------------------------------------------------------------------------------------------------
# dead-zone compensator
# ------------------------------------------------------------------------------------------------
def test_compensator_rule_table():
    tau = np.array([-5.0, -1e-12, 0.0, 1e-12, 7.0])
    tau_F, Xp, Xm = compensator_rule(tau, np.full(5, 400.0), np.full(5, -300.0))
    np.testing.assert_array_equal(Xp, [0, 0, 1, 1, 1])  # eq. 28: τ = 0 belongs to X₊
    np.testing.assert_array_equal(Xm, 1 - Xp)
    np.testing.assert_array_equal(tau_F, [-300, -300, 400, 400, 400])


def _comp_only(**kw):
    return make(use_nn=False, use_robust=False, **kw)


def test_compensator_adaptation_signs():
    zero = np.zeros(6)
    # y_ref ahead of y in every DOF: e > 0, z > 0, τ = λKe > 0 → d̂₊ grows, d̂₋ untouched
    c = _comp_only()
    obs = observation(zero, zero, [0.1, 0.1, 0.1, 0.01, 0.01, 0.01], zero)
    tau0 = c.step(obs)
    np.testing.assert_array_equal(c.internals()["tau_F"], 0.0)  # d̂(0) = 0 used by step 0
    np.testing.assert_allclose(tau0, 0.7 * np.array(c.params.K) * c.unit * obs.y_ref)
    assert np.all(c.state.d_plus > 0) and np.all(c.state.d_minus == 0)
    z = c.unit * 0.7 * obs.y_ref
    np.testing.assert_allclose(c.state.d_plus, H * 150.0 * z)
    tau1 = c.step(obs)
    np.testing.assert_allclose(tau1 - tau0, c.internals()["tau_F"])
    np.testing.assert_allclose(c.internals()["tau_F"], c.internals()["d_hat_plus"])
    # behind: e < 0 → τ < 0 → d̂₋ decreases (more negative), d̂₊ untouched
    c = _comp_only()
    c.step(observation(zero, zero, -np.array(obs.y_ref), zero))
    assert np.all(c.state.d_minus < 0) and np.all(c.state.d_plus == 0)
    # leakage σ_d pulls d̂ back toward 0
    c = _comp_only(sigma_d=0.5, d_plus0=100.0, d_minus0=-100.0)
    c.step(observation(zero, zero, -np.array(obs.y_ref), zero))
    assert np.all(c.state.d_plus < 100.0) and np.all(c.state.d_plus > 0)


def test_smooth_memberships():
    tau = np.array([-1e3, -50.0, 0.0, 50.0, 1e3])
    tau_F, Xp, Xm = compensator_rule(tau, np.full(5, 400.0), np.full(5, -300.0), width=50.0)
    np.testing.assert_allclose(Xp, 0.5 * (1 + np.tanh(tau / 50.0)))
    np.testing.assert_allclose(Xp + Xm, 1.0)
    np.testing.assert_allclose(tau_F[[0, 2, 4]], [-300.0, 50.0, 400.0], atol=1e-6)


def test_smooth_memberships_per_channel_width():
    tau = np.array([-20.0, -1.0, 0.0, 1.0, 20.0, 3.0])
    width = np.array([0.3, 0.3, 0.3, 10.0, 10.0, 10.0])
    tau_F, Xp, _ = compensator_rule(tau, np.full(6, 400.0), np.full(6, -300.0), width=width)
    np.testing.assert_allclose(Xp, 0.5 * (1 + np.tanh(tau / width)))
    # a per-DOF width in the controller is the same rule channel by channel
    zero = np.zeros(6)
    c = _comp_only(membership="smooth", tau_width=tuple(width), d_plus0=400.0, d_minus0=-300.0)
    obs = observation(zero, zero, [0.01, -0.02, 0.0, 0.001, -0.002, 0.003], zero)
    cmd = c.step(obs)
    tau = 0.7 * np.asarray(c.params.K) * c.unit * obs.y_ref
    np.testing.assert_allclose(cmd, tau + compensator_rule(tau, 400.0, -300.0, width)[0])
    with pytest.raises(ValueError, match="tau_width"):
        make(membership="smooth", tau_width=(1.0, 2.0))  # 2 widths for 6 channels
    with pytest.raises(ValueError, match="tau_width"):
        DRFNNParams(tau_width=(1.0, 0.0, 1.0, 1.0, 1.0, 1.0))


def test_projection_d_max():
    """d̂₊ ∈ [0, d_max], d̂₋ ∈ [−d_max, 0] after every step, however long z pushes."""
    zero = np.zeros(6)
    ahead = observation(zero, zero, [1.0, 1.0, 1.0, 0.1, 0.1, 0.1], zero)  # τ > 0, z > 0
    c = _comp_only(d_max=50.0)
    for _ in range(1000):  # d̂₊ grows by hγ_d z ≥ 0.105 a step
        c.step(ahead)
    np.testing.assert_array_equal(c.state.d_plus, 50.0)
    np.testing.assert_array_equal(c.state.d_minus, 0.0)
    np.testing.assert_array_equal(c.step(ahead) - c.step(ahead), 0.0)  # τ_F = d_max, frozen
    # behind with d̂₊ = d_max: z < 0 brings d̂₊ down, d̂₋ to −d_max; d̂₋ never crosses 0
    behind = observation(zero, zero, -np.asarray(ahead.y_ref), zero)
    for _ in range(1000):
        c.step(behind)
    np.testing.assert_array_equal(c.state.d_minus, -50.0)
    assert np.all(c.state.d_plus == 50.0)  # τ < 0: X₊ = 0, d̂₊ untouched
    # unprojected, the same pushes go far beyond
    free = _comp_only()
    for _ in range(1000):
        free.step(ahead)
    assert np.all(free.state.d_plus > 50.0)
    with pytest.raises(ValueError, match="d_max"):
        DRFNNParams(d_max=10.0, d_plus0=20.0)


def test_width_projection_keeps_the_common_mode():
    """width_max bounds d̂₊ − d̂₋ and leaves (d̂₊ + d̂₋)/2, the integral part, as eq. 32 has it."""
    zero = np.zeros(6)
    obs = observation(zero, zero, [0.1, 0.1, 0.1, 0.01, 0.01, 0.01], zero)  # τ > 0, z > 0
    c = _comp_only(width_max=200.0, d_plus0=100.0, d_minus0=-100.0)
    c.step(obs)
    z = c.unit * 0.7 * np.asarray(obs.y_ref)
    step = H * 150.0 * z  # eq. 32 would give d̂₊ = 100 + step, d̂₋ = −100
    np.testing.assert_allclose(c.state.d_plus - c.state.d_minus, 200.0)
    np.testing.assert_allclose(c.state.d_plus + c.state.d_minus, step, rtol=1e-9)
    with pytest.raises(ValueError, match="width_max"):
        DRFNNParams(width_max=100.0, d_plus0=80.0, d_minus0=-80.0)


def test_offset_estimate():
    """b̂̇ = γ_b z per DOF, added to τ (before the compensator); γ_b = 0 keeps b̂ = 0."""
    zero = np.zeros(6)
    gb = (0.0, 0.0, 0.0, 150.0, 100.0, 50.0)
    c = make(use_nn=False, use_robust=False, use_compensator=False, gamma_b=gb)
    assert c.params.gamma_b == gb
    obs = observation(zero, zero, [0.1, 0.1, 0.1, 0.01, 0.01, 0.01], zero)
    tau0 = c.step(obs)
    np.testing.assert_array_equal(c.internals()["b_hat"], 0.0)  # b̂(0) used by step 0
    z = c.unit * 0.7 * np.asarray(obs.y_ref)
    np.testing.assert_allclose(c.state.b_hat, H * np.asarray(gb) * z)
    tau1 = c.step(obs)
    np.testing.assert_allclose(tau1 - tau0, c.internals()["b_hat"])
    assert np.all(c.state.b_hat[:3] == 0.0) and np.all(c.state.b_hat[3:] > 0.0)
    # a scalar γ_b acts on every DOF; the paper has none
    assert DRFNNParams().gamma_b == 0.0
    c = make(use_nn=False, use_robust=False, use_compensator=False, gamma_b=10.0)
    c.step(obs)
    np.testing.assert_allclose(c.state.b_hat, H * 10.0 * z)
    with pytest.raises(ValueError, match="gamma_b"):
        DRFNNParams(gamma_b=(1.0, -1.0, 0.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("thruster_error", ["pinv", "transpose"])
def test_thruster_compensator_error_map(thruster_error):
    c = _comp_only(compensator_at="thruster", thruster_error=thruster_error)
    assert c.command == "thrusts" and c.internal_sizes()["tau_F"] == 8
    zero = np.zeros(6)
    obs = observation(zero, zero, [0.1, -0.2, 0.05, 0.01, -0.02, 0.03], zero)
    u = c.step(obs)
    e_c = c.unit * obs.y_ref
    np.testing.assert_allclose(u, np.linalg.pinv(TAM) @ (0.7 * np.asarray(c.params.K) * e_c))
    S = np.linalg.pinv(TAM) if thruster_error == "pinv" else TAM.T
    s = S @ (0.7 * e_c)  # z = λe here (ė = 0)
    np.testing.assert_allclose(c.state.d_plus, np.where(u >= 0, H * 150.0 * s, 0.0))
    np.testing.assert_allclose(c.state.d_minus, np.where(u < 0, H * 150.0 * s, 0.0))


# ------------------------------------------------------------------------------------------------
# robust term: δ stays > 0
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("robust_abs", ["abs", "tanh"])
@pytest.mark.parametrize("variant", ["paper", "leakage"])
def test_delta_stays_positive_under_adversarial_z(robust_abs, variant):
    c = make(
        use_nn=False,
        use_compensator=False,
        gamma_Delta=1e3,
        robust_abs=robust_abs,
        robust_variant=variant,
    )
    rng = np.random.default_rng(3)
    zero = np.zeros(6)
    for k in range(4000):
        # alternate huge errors (Δ̂ grows fast) with tiny ones (δ̇ = −γ_Δ|z|Δ̂/δ is then huge)
        scale = 50.0 if k % 7 < 3 else 1e-7
        e = rng.normal(0.0, scale, 6) * np.array([1, 1, 1, 0.01, 0.01, 0.01])
        tau = c.step(observation(zero, zero, e, zero))
        assert np.all(c.state.delta >= c.params.delta_min)
        assert np.all(np.isfinite(tau)) and np.all(np.isfinite(c.state.Delta_hat))
    assert np.any(c.state.delta == c.params.delta_min)  # the projection was active
    # |u_s| ≤ Δ̂ always (z|z|/(z² + δ) ≤ 1)
    assert np.all(np.abs(c.internals()["u_s"]) <= c.internals()["Delta_hat"] + 1e-12)


def test_robust_leakage_variant_is_bounded():
    zero = np.zeros(6)
    obs = observation(zero, zero, np.full(6, 0.01), zero)  # constant |z| (as noise would give)
    paper = make(use_nn=False, use_compensator=False, gamma_Delta=10.0)
    leak = make(
        use_nn=False,
        use_compensator=False,
        gamma_Delta=10.0,
        robust_variant="leakage",
        sigma_Delta=1.0,
    )
    for _ in range(20000):
        paper.step(obs)
        leak.step(obs)
    z = leak.unit * 0.7 * 0.01
    assert np.all(paper.state.Delta_hat > 1.9 * leak.state.Delta_hat)  # paper: still growing
    np.testing.assert_allclose(leak.state.Delta_hat, z / 1.0 * (1 - math.exp(-10 * 20)), rtol=2e-3)


# ------------------------------------------------------------------------------------------------
# the final law
# ------------------------------------------------------------------------------------------------
def test_all_terms_off_is_exactly_lambda_K_e_in_degrees():
    c = make(use_nn=False, use_compensator=False, use_robust=False)
    rng = np.random.default_rng(7)
    K = np.array([300.0, 200.0, 200.0, 300.0, 200.0, 200.0])
    for _ in range(50):
        obs = random_obs(rng)
        e = obs.y_ref - obs.eta
        e[3:] = np.angle(np.exp(1j * e[3:]))  # independent wrap to (−π, π]
        e[3:] = np.degrees(e[3:])
        # atol: ψ carries 2π offsets, so e_ψ itself is only known to ~1e-15 rad
        np.testing.assert_allclose(c.step(obs), 0.7 * K * e, rtol=1e-12, atol=1e-9)
    assert not np.any(c.internals()["u_r"]) and not np.any(c.internals()["u_s"])
    # in radians the attitude part is 57× weaker
    r = make(use_nn=False, use_compensator=False, use_robust=False, angle_unit="rad")
    np.testing.assert_allclose(r.step(obs)[3:] * DEG, c.step(obs)[3:], rtol=1e-12)


def test_kz_feedback():
    c = make(use_nn=False, use_compensator=False, use_robust=False, feedback="kz")
    zero = np.zeros(6)
    obs = observation(zero, zero, zero, [0.1, 0, 0, 0, 0, 0.01])
    K = np.asarray(c.params.K)
    np.testing.assert_allclose(c.step(obs), K * c.unit * obs.y_ref_dot)  # K·z with e = 0


def _with_state(c, rng):
    """Give the NN and robust term a non-trivial state (d̂ stays 0)."""
    c.state.W[...] = rng.normal(0, 0.5, c.state.W.shape)
    c.state.WR[...] = rng.normal(0, 0.5, c.state.WR.shape)
    c.state.Delta_hat[...] = 3.0
    return c


def test_earth_frame_is_J_transpose_of_body_law():
    rng = np.random.default_rng(11)
    eta = np.array([1.0, -2.0, 3.0, math.radians(10), math.radians(-15), math.radians(120)])
    obs = observation(
        eta, rng.normal(0, 0.1, 6), eta + rng.normal(0, 0.05, 6), rng.normal(0, 0.1, 6)
    )
    body = _with_state(make(), np.random.default_rng(1))
    earth = _with_state(make(frame="earth"), np.random.default_rng(1))
    np.testing.assert_allclose(earth.step(obs), obs.J.T @ body.step(obs), rtol=1e-12, atol=1e-9)
    # the compensator sits at the plant input and adapts with z_body = J⁻¹ z
    c = _comp_only(frame="earth")
    c.step(obs)
    e, _, z = (np.asarray(a) for a in _errors(obs, c))
    tau_b = obs.J.T @ (0.7 * np.asarray(c.params.K) * e)
    z_b = np.linalg.solve(obs.J, z)
    np.testing.assert_allclose(c.state.d_plus, np.where(tau_b >= 0, H * 150 * z_b, 0), atol=1e-12)
    np.testing.assert_allclose(c.state.d_minus, np.where(tau_b < 0, H * 150 * z_b, 0), atol=1e-12)


def _errors(obs, c):
    from uvdp_mj.controllers.drfnn import error_signals

    return error_signals(obs, c.unit, c.params.lam)


def test_nn_output_is_bounded_by_output_scale_over_sigma():
    c = make(use_compensator=False, use_robust=False, output_scale=2.0)
    zero = np.zeros(6)
    obs = observation(zero, zero, np.array([0.5, 0.5, 0.5, 0.05, 0.05, 0.05]), zero)
    for _ in range(5000):
        c.step(obs)
    u_r = c.internals()["u_r"]
    assert np.all(u_r > 0) and np.all(u_r <= 2.0 / 6.2)


def test_params_validation_and_config():
    with pytest.raises(ValueError, match="recurrence"):
        DRFNNParams(recurrence="sum")
    with pytest.raises(ValueError, match="K"):
        DRFNNParams(K=(1.0, 2.0))
    with pytest.raises(ValueError, match="delta_min"):
        DRFNNParams(delta_min=0.0)
    with pytest.raises(UvdpInputError, match="unknown"):
        DRFNNController.from_config({"gama": 1.0})
    c = DRFNNController.from_config({"K": [1, 2, 3, 4, 5, 6], "input_scale": [1, 1, 1, 2, 2, 2]})
    assert c.params.K == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert c.params.input_scale == (1.0, 1.0, 1.0, 2.0, 2.0, 2.0)
    assert c.lam == 0.7


# ------------------------------------------------------------------------------------------------
# numba kernel == step()
# ------------------------------------------------------------------------------------------------
KERNEL_CASES = [
    dict(),
    dict(recurrence="global"),
    dict(compensator_at="thruster"),
    dict(compensator_at="thruster", recurrence="global", frame="earth"),
    dict(frame="earth", feedback="kz", robust_abs="tanh", robust_variant="leakage", sigma_d=0.1),
    dict(leakage_update="implicit", angle_unit="rad", output_scale=(1, 2, 3, 4, 5, 6), mu=3.0),
    dict(use_nn=False, compensator_at="thruster", frame="earth", thruster_error="transpose"),
    dict(membership="smooth", compensator_at="thruster", robust_abs="tanh"),
    dict(membership="smooth", tau_width=5.0, recurrence="global", frame="earth"),
    # paper_case_projected: per-DOF widths, projection (active: the init d̂₊ = 20 is near d_max),
    # attitude offset estimate
    dict(
        membership="smooth",
        feedback="kz",
        tau_width=(0.3, 0.3, 0.3, 10.0, 10.0, 10.0),
        d_max=25.0,
        gamma_b=(0.0, 0.0, 0.0, 150.0, 150.0, 150.0),
    ),
    dict(d_max=25.0, width_max=35.0, gamma_b=5.0, frame="earth"),
    # a per-channel bound of 0 turns that channel off (d̂± projected to 0 after the first step)
    dict(d_max=(25.0, 0.0, 25.0, 0.0, 25.0, 0.0)),
    dict(
        compensator_at="thruster",
        membership="smooth",
        tau_width=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0),
        width_max=32.0,
        gamma_b=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0),
        leakage_update="implicit",
    ),
    dict(membership="smooth", tau_width=3.0, membership_filter=0.02, adapt_band=0.03),
    dict(
        compensator_at="thruster",
        membership="crisp",
        membership_filter=0.005,
        adapt_band=(0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07),
    ),
    # the derivative filter (issue 29 item 3): z = ė_f + λe, one DOF unfiltered
    dict(feedback="kz", frame="earth", rate_filter=(0.01, 0.02, 0.0, 0.005, 0.05, 0.1)),
    dict(freeze_on_saturation=True, rate_filter=0.02, membership="smooth", gamma_b=5.0),
]


@pytest.mark.parametrize(
    "kw", KERNEL_CASES, ids=lambda kw: ",".join(f"{k}={v}" for k, v in kw.items())
)
def test_kernel_matches_step(kw):
    rng = np.random.default_rng(2024)
    # non-trivial initial state: recurrence and Δ̂ active from the first step
    init = dict(WR0=0.3, W0=0.1, Delta0=0.5, d_plus0=20.0, d_minus0=-10.0)
    py = make(**init, **kw)
    fk = py.fast_kernel()
    assert fk.kind == 1 and fk.n_cmd == (8 if kw.get("compensator_at") == "thruster" else 6)
    assert fk.internal_sizes == py.internal_sizes()
    state = fk.state.copy()
    cmd = np.zeros(fk.n_cmd)
    internals = np.zeros(sum(fk.internal_sizes.values()))
    for k in range(2000):
        obs = random_obs(rng, t=k * H)
        expected = py.step(obs)
        drfnn_kernel(obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        np.testing.assert_allclose(cmd, expected, rtol=1e-12, atol=1e-12)
        flat = np.concatenate(list(py.internals().values()))
        np.testing.assert_allclose(internals, flat, rtol=1e-12, atol=1e-12)
    n = py.state.flat().size
    np.testing.assert_allclose(state[:n], py.state.flat(), rtol=1e-12, atol=1e-12)
    # the adaptive state has moved, and load_fast_state brings it back into an object
    assert np.any(py.state.flat() != make(**init, **kw).state.flat())
    other = make(**init, **kw)
    other.load_fast_state(state)
    np.testing.assert_array_equal(other.state.flat(), state[:n])


# ------------------------------------------------------------------------------------------------
# closed loop on an independent plant: 6 decoupled double integrators with an input dead-zone
# ------------------------------------------------------------------------------------------------
@njit(cache=False)
def _double_integrators(params, state, n_int, T, h, mass, lo, hi, amp, w, yd, zeta, om, lam):
    """ÿ_i = (D(τ̄_i) + Δf_i sin(wt))/mass, D the dead-zone (eq. 26); exact ZOH integration; the
    reference from the pre-filter of eq. 6. Returns z (controller units) and IAE of e (m, deg)."""
    n = int(round(T / h))
    y = np.zeros(6)
    v = np.zeros(6)
    yr = np.zeros(6)
    yrd = np.zeros(6)
    obs = np.zeros(36)
    J = np.eye(6)
    cmd = np.zeros(6)
    internals = np.zeros(n_int)
    z_log = np.zeros((n, 6))
    iae = np.zeros(6)
    for k in range(n):
        t = k * h
        yrdd = om * om * (yd - yr) - 2.0 * zeta * om * yrd
        obs[0:6] = y
        obs[6:12] = v
        obs[12:18] = v
        obs[18:24] = yr
        obs[24:30] = yrd
        obs[30:36] = yrdd
        drfnn_kernel(t, obs, J, params, state, cmd, internals)
        for i in range(6):
            f = 1.0 if i < 3 else 180.0 / math.pi
            e = yr[i] - y[i]
            z_log[k, i] = f * ((yrd[i] - v[i]) + lam * e)
            iae[i] += f * abs(e) * h
            u = cmd[i]
            dz = u - lo if u < lo else (u - hi if u >= hi else 0.0)
            a = (dz + amp[i] * math.sin(w * t)) / mass
            y[i] += h * v[i] + 0.5 * h * h * a
            v[i] += h * a
        yrd = yrd + h * yrdd
        yr = yr + h * yrd
    return z_log, iae


def run_double_integrators(T=60.0, **kw):
    c = DRFNNController(**kw)
    c.reset(vehicle(np.eye(6)), np.random.default_rng(0), H)
    fk = c.fast_kernel()
    step = np.array([5.0, 5.0, 5.0, math.radians(5), math.radians(5), math.radians(5)])
    amp = np.array([200.0, 200.0, 100.0, 100.0, 100.0, 200.0])  # paper §5
    n_int = sum(fk.internal_sizes.values())
    args = (fk.params, fk.state, n_int, T, H, 2000.0, -300.0, 400.0, amp, 0.05, step, 3.0, 2.0)
    return _double_integrators(*args, c.lam)


def test_closed_loop_double_integrators_with_deadzone():
    """feedback = "kz": the paper's λKe has no damping term (the vehicle's hydrodynamic damping
    supplies it); a pure double integrator needs the K ė of eq. 9."""
    z_on, iae_on = run_double_integrators(feedback="kz")
    z_off, iae_off = run_double_integrators(feedback="kz", use_compensator=False)
    tol = 0.01 * 5.0  # 1 % of the step: 0.05 m/s and 0.05 deg/s
    assert np.all(np.abs(z_on[-1]) < tol), np.abs(z_on[-1])
    assert np.all(np.abs(z_on[-5000:]) < tol)  # and stays there for the last 5 s
    assert np.all(iae_on < iae_off), (iae_on, iae_off)
    assert not np.all(np.abs(z_off[-1]) < tol)  # without the compensator the dead-zone wins


def test_membership_filter_is_the_exact_first_order_lag_and_adapt_band_freezes_d_hat():
    """A held τ: τ_f(t) = τ(1 − e^(−t/T)) exactly at every step; |s| ≤ band: d̂± never move."""
    T, n = 0.05, 120
    c = make(
        use_nn=False,
        use_robust=False,
        membership="smooth",
        tau_width=5.0,
        membership_filter=T,
        adapt_band=1.0,
    )
    obs = observation(
        [0, 0, 0, 0, 0, 0], np.zeros(6), [0.1, -0.2, 0.3, 1e-3, 2e-3, -3e-3], np.zeros(6)
    )
    tau = c.step(obs) - c.internals()["tau_F"]  # the pre-compensation command (held)
    for _ in range(n - 1):
        c.step(obs)
    np.testing.assert_allclose(c.state.v_filt, tau * -np.expm1(-n * H / T), rtol=1e-12)
    # |z| = λ|e| ≤ 0.7·0.3 m (and ≤ 0.12 deg) < band = 1: no adaptation at all
    np.testing.assert_array_equal(c.state.d_plus, 0.0)
    np.testing.assert_array_equal(c.state.d_minus, 0.0)
    # without the band the same run adapts
    c2 = make(use_nn=False, use_robust=False, membership="smooth", tau_width=5.0)
    for _ in range(n):
        c2.step(obs)
    assert np.all(np.abs(c2.state.d_plus - c2.state.d_minus) > 0)
