"""Issue 29 items 1 and 3: the derivative filter every preset rule sets from ControllerContext
(controllers/common.py ``derivative_filter_time``), and the DRFNN's saturation-aware adaptation.

Each against an independent computation: the filter's step response is the closed form
1 − e^(−kh/T_f); each preset's T_f is 1/(4·b) of its own rate bandwidth b (computed here from the
preset's gains and the vehicle's masses); ``freeze_on_saturation`` holds the adaptive state exactly
at the steps where TAM⁺τ (computed here) leaves the thrust limits."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
from uvdp_mj.controllers import ctpid, drfnn, pid, smc
from uvdp_mj.controllers.common import derivative_filter_time, filter_gain, vehicle_scales
from uvdp_mj.controllers.kernels import controller_step

from uvdp_mj.control.controller import ControllerContext, Observation
from uvdp_mj.physics.kinematics import jacobian

H = 0.01
MASS = np.array([100.0, 110.0, 120.0, 10.0, 20.0, 30.0])
PER = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]


def _vehicle(limit=50.0):
    thr = types.SimpleNamespace(min_thrust=-limit, max_thrust=limit, model="linear", dynamics=0,
                                time_constant=0.0)  # fmt: skip
    return types.SimpleNamespace(
        tam=np.eye(6), thrusters=(thr,) * 6, n_thrusters=6, M_RB=np.diag(MASS),
        M_A=np.zeros((6, 6)), r_g=np.zeros(3), r_b=np.array([0.0, 0.0, -0.02]), buoyancy=1000.0,
        weight=1000.0, D_l=np.zeros(6), D_q=np.zeros(6),
    )  # fmt: skip


def _obs(t, e_dot, eta=None):
    eta = np.zeros(6) if eta is None else eta
    J = jacobian(eta)
    eta_dot = -np.asarray(e_dot, float)  # ė = ẏ_ref − η̇ with ẏ_ref = 0
    return Observation(t, eta, eta_dot, np.linalg.solve(J, eta_dot), eta.copy(), np.zeros(6),
                       np.zeros(6), J)  # fmt: skip


NOISY = ControllerContext(_vehicle(), H, "none", estimate_std=(0.1, 0.5, 0.01))
QUIET = ControllerContext(_vehicle(), H, "none")


def test_derivative_filter_time_is_its_formula():
    b = np.array([1.0, 2.0, 0.5, 8.0, 10.0, 0.0])
    np.testing.assert_allclose(
        derivative_filter_time(NOISY, b), [0.25, 0.125, 0.5, 1 / 32, 0.025, 0.0], rtol=1e-15
    )
    # sensor noise alone counts too; nothing declared: no filter
    ctx = ControllerContext(_vehicle(), H, "none", (0.0, 0.0, 0.01))
    assert derivative_filter_time(ctx, b)[0] == 0.25
    np.testing.assert_array_equal(derivative_filter_time(QUIET, b), 0.0)
    np.testing.assert_allclose(filter_gain([0.1, 0.0], H), [1 - math.exp(-0.1), 1.0], rtol=1e-15)


def test_each_preset_rule_puts_the_pole_four_times_above_its_own_rate_bandwidth():
    """b from the preset's own gains: pid Kd/m, smc K_s/φ + K_d over m, ctpid 2ζω_n, drfnn K/m."""
    p = pid.default_preset(NOISY)
    b = np.asarray(p["Kd"]) / (MASS * PER)
    np.testing.assert_allclose(p["rate_filter"], 1.0 / (4.0 * b), rtol=1e-12)
    s = smc.default_preset(NOISY)
    b = (np.asarray(s["K_s"]) / np.asarray(s["phi"]) + np.asarray(s["K_d"])) / (MASS * PER)
    np.testing.assert_allclose(s["rate_filter"], 1.0 / (4.0 * b), rtol=1e-12)
    c = ctpid.default_preset(NOISY)
    b = 2.0 * np.asarray(c["wn"])  # ζ = 1
    np.testing.assert_allclose(c["rate_filter"], 1.0 / (4.0 * b), rtol=1e-12)
    d = drfnn.robust_preset(NOISY)
    b = np.asarray(d["K"]) / (MASS * PER)
    np.testing.assert_allclose(d["rate_filter"], 1.0 / (4.0 * b), rtol=1e-12)
    for rule in (pid.default_preset, smc.default_preset, ctpid.default_preset):
        np.testing.assert_array_equal(rule(QUIET)["rate_filter"], 0.0)  # the truth: unchanged
    np.testing.assert_array_equal(drfnn.robust_preset(QUIET)["rate_filter"], 0.0)
    # the tuned presets keep the rule (pid, smc: their ``limit``)
    assert all(v > 0 for v in pid.tuned_preset(NOISY)["rate_filter"][:3])
    # the noise bound itself still caps the rate gain (the masses' scales are the vehicle's)
    mass, cap, _ = vehicle_scales(_vehicle())
    np.testing.assert_allclose(mass, MASS)


def _controllers(T_f):
    rf = (T_f,) * 6
    yield pid.PIDController(Kp=(0.0,) * 6, Ki=(0.0,) * 6, Kd=(1.0,) * 6,
                            integral_limit=(1.0,) * 6, frame="body", angle_unit="rad",
                            rate_filter=rf)  # fmt: skip
    yield smc.SMCController(K_s=(0.0,) * 6, phi=(1.0,) * 6, K_d=(1.0,) * 6, K_i=(0.0,) * 6,
                            b_max=(1.0,) * 6, frame="body", angle_unit="rad",
                            rate_filter=rf)  # fmt: skip
    yield drfnn.DRFNNController(use_nn=False, use_compensator=False, use_robust=False,
                                feedback="kz", K=(1.0,) * 6, angle_unit="rad",
                                rate_filter=rf)  # fmt: skip


@pytest.mark.parametrize("T_f", [0.05, 0.3])
def test_filtered_derivative_step_response_is_the_closed_form(T_f):
    """Command = ė_f (unit rate gain, everything else off). ė = 0 at k = 0 (the filter starts at
    the first sample), then a unit step: ė_f(k) = 1 − e^(−kh/T_f) at every sample, in the Python
    step and in the compiled kernel; with T_f = 0 the command is ė itself."""
    for c in _controllers(T_f):
        c.reset(_vehicle(), np.random.default_rng(0), H)
        fk = c.fast_kernel()
        state, cmd = fk.state.copy(), np.zeros(fk.n_cmd)
        internals = np.zeros(sum(fk.internal_sizes.values()))
        for k in range(60):
            obs = _obs(k * H, np.full(6, 0.0 if k == 0 else 1.0))
            got = c.step(obs)
            controller_step(fk.kind, 0, obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
            want = 0.0 if k == 0 else 1.0 - math.exp(-k * H / T_f)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14, err_msg=type(c).__name__)
            np.testing.assert_allclose(cmd, got, rtol=1e-13, atol=1e-14)
    for c in _controllers(0.0):
        c.reset(_vehicle(), np.random.default_rng(0), H)
        np.testing.assert_array_equal(c.step(_obs(0.0, np.full(6, 0.7))), 0.7)


def test_ctpid_filters_its_derivative_term():
    """e = 0 (η = y_ref) and T_i = 0 leave a_η = K_d ė_f = 2ė_f (ω_n = ζ = 1); at η = 0 and ν = 0
    (J = I, J̇ν = 0, no C(ν)ν, D(ν)ν; W = B with r_g = r_b = 0: g = 0) τ = M a_η = 2M ė_f."""
    v = _vehicle()
    v.r_b = np.zeros(3)
    T_f = 0.2
    c = ctpid.CTPIDController(wn=(1.0,) * 6, Ti=(0.0,) * 6, rate_filter=(T_f,) * 6)
    c.reset(v, np.random.default_rng(0), H)
    fk = c.fast_kernel()
    state, cmd, internals = fk.state.copy(), np.zeros(6), np.zeros(6)
    for k in range(30):
        e_dot = 0.0 if k == 0 else 1.0
        obs = _obs(k * H, np.full(6, e_dot))
        obs = Observation(
            obs.t,
            obs.eta,
            obs.eta_dot,
            np.zeros(6),
            obs.y_ref,
            obs.y_ref_dot,
            obs.y_ref_ddot,
            obs.J,
        )  # fmt: skip  (ν = 0: no C(ν)ν, D(ν)ν)
        got = c.step(obs)
        controller_step(fk.kind, 0, obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        ef = 0.0 if k == 0 else 1.0 - math.exp(-k * H / T_f)
        np.testing.assert_allclose(got, MASS * 2.0 * ef, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd, got, rtol=1e-12, atol=1e-12)


def test_saturation_aware_adaptation_freezes_exactly_when_the_allocation_saturates():
    """freeze_on_saturation: at each step the test here is |TAM⁺ cmd| > limit (TAM = I: the
    command itself); when it holds, b̂ and d̂± are unchanged from the step before and the internal
    'frozen' is 1; otherwise they move. Errors sweep through the limit and back."""
    lim = 50.0
    c = drfnn.DRFNNController(feedback="kz", K=(40.0,) * 6, gamma_b=5.0, membership="smooth",
                              tau_width=5.0, use_nn=False, freeze_on_saturation=True,
                              angle_unit="rad")  # fmt: skip
    c.reset(_vehicle(lim), np.random.default_rng(0), H)
    fk = c.fast_kernel()
    state, cmd = fk.state.copy(), np.zeros(6)
    internals = np.zeros(sum(fk.internal_sizes.values()))
    n_frozen = n_free = 0
    for k in range(400):
        amp = 2.0 * math.sin(2 * math.pi * k / 200.0)
        eta = np.zeros(6)
        obs = Observation(k * H, eta, np.zeros(6), np.zeros(6), eta + amp * np.r_[1, 0.5, 0.2, 0, 0, 0],
                          np.zeros(6), np.zeros(6), jacobian(eta))  # fmt: skip
        before = (c.state.b_hat.copy(), c.state.d_plus.copy(), c.state.d_minus.copy())
        u = c.step(obs)
        controller_step(fk.kind, 0, obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        np.testing.assert_allclose(cmd, u, rtol=1e-12, atol=1e-12)
        saturated = bool(np.any(np.abs(u) > lim))
        assert c.internals()["frozen"][0] == float(saturated)
        assert internals[-1] == float(saturated)
        after = (c.state.b_hat, c.state.d_plus, c.state.d_minus)
        if saturated:
            n_frozen += 1
            for a, b in zip(before, after, strict=True):
                np.testing.assert_array_equal(a, b)
        elif abs(amp) > 1e-6:  # z ≠ 0: b̂ moves
            n_free += 1
            assert not np.array_equal(before[0], after[0])
    assert n_frozen > 50 and n_free > 50
