"""uvdp_mj.control.reference against closed forms computed here (mutation-testing gaps, issue 15).

The pre-filter of eq. (6) is x' = A x with A = [[0, 1], [−Ω², −2ξΩ]] for x = (y_ref − y_d, ẏ_ref),
whose exponential has the closed form (Sylvester, distinct eigenvalues s₁ ≠ s₂)

    exp(A t) = (s₁e^{s₂t} − s₂e^{s₁t}) / (s₁ − s₂) · I + (e^{s₁t} − e^{s₂t}) / (s₁ − s₂) · A,

and, at ξ = 1 (s₁ = s₂ = s = −Ω), exp(A t) = e^{st}((1 − s t) I + t A). Every DOF gets its own ξ
and Ω here, so a kernel that reads the wrong DOF's parameters fails.
"""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest

from uvdp_mj.control.reference import (
    activate_setpoint,
    analytic_step_response,
    prefilter_accel,
    prefilter_step,
    transition_matrices,
)

ZETA = np.array([0.3, 0.7, 1.0, 1.5, 3.0, 0.05])  # under-, critically and over-damped
OMEGA = np.array([2.0, 0.5, 1.3, 4.0, 2.0, 7.0])


def expm_closed_form(zeta: float, omega: float, t: float) -> np.ndarray:
    A = np.array([[0.0, 1.0], [-(omega**2), -2.0 * zeta * omega]])
    if zeta == 1.0:
        s = -omega
        return math.exp(s * t) * ((1.0 - s * t) * np.eye(2) + t * A)
    r = cmath.sqrt(zeta * zeta - 1.0) * omega
    s1, s2 = -zeta * omega + r, -zeta * omega - r
    e1, e2 = cmath.exp(s1 * t), cmath.exp(s2 * t)
    c0 = (s1 * e2 - s2 * e1) / (s1 - s2)
    c1 = (e1 - e2) / (s1 - s2)
    return (c0 * np.eye(2) + c1 * A).real


@pytest.mark.parametrize("h", [0.001, 0.01, 0.5])
def test_transition_matrices_equal_the_closed_form_exponential(h):
    Phi = transition_matrices(ZETA, OMEGA, h)
    assert Phi.shape == (6, 2, 2)
    for i in range(6):
        np.testing.assert_allclose(
            Phi[i], expm_closed_form(ZETA[i], OMEGA[i], h), rtol=1e-10, atol=1e-13
        )


def test_transition_matrices_broadcast_scalar_parameters():
    Phi = transition_matrices(3.0, 2.0, 0.01)
    for i in range(6):
        np.testing.assert_allclose(Phi[i], expm_closed_form(3.0, 2.0, 0.01), rtol=1e-12)


def _accel(y_d, y, yd):
    return OMEGA**2 * (y_d - y) - 2.0 * ZETA * OMEGA * yd


def test_prefilter_step_is_the_exact_solution_of_eq6_per_dof():
    """From a non-rest state towards a set-point: after n steps of h the state is exp(A n h) x₀."""
    h, n = 0.01, 137
    Phi = transition_matrices(ZETA, OMEGA, h)
    y_d = np.array([5.0, -2.0, 3.0, 0.4, -0.3, 1.2])
    y0 = np.array([1.0, 0.5, -1.0, -0.2, 0.1, 0.0])
    v0 = np.array([0.3, -0.7, 0.2, 0.05, -0.4, 0.9])
    y, yd, ydd = y0.copy(), v0.copy(), np.zeros(6)
    for _ in range(n):
        prefilter_step(Phi, ZETA, OMEGA, y_d, y, yd, ydd)
    for i in range(6):
        x = expm_closed_form(ZETA[i], OMEGA[i], n * h) @ np.array([y0[i] - y_d[i], v0[i]])
        assert y[i] == pytest.approx(y_d[i] + x[0], rel=1e-9, abs=1e-12)
        assert yd[i] == pytest.approx(x[1], rel=1e-9, abs=1e-12)
    # ÿ_ref at the new time is eq. (6) evaluated on the new state
    np.testing.assert_allclose(ydd, _accel(y_d, y, yd), rtol=1e-12, atol=1e-12)


def test_prefilter_accel_is_eq6_for_any_state():
    y_d = np.array([1.0, 2.0, 3.0, -0.5, 0.25, 2.0])
    y = np.array([-1.0, 0.5, 4.0, 0.1, -0.2, 0.3])
    yd = np.array([0.2, -0.1, 0.7, -0.3, 0.05, 0.4])
    out = np.full(6, np.nan)
    prefilter_accel(ZETA, OMEGA, y_d, y, yd, out)
    np.testing.assert_allclose(out, _accel(y_d, y, yd), rtol=1e-14)


def test_activated_setpoint_is_within_half_a_turn_by_whole_turns():
    rng = np.random.default_rng(7)
    for _ in range(200):
        raw = rng.uniform(-30.0, 30.0, 6)
        ref = rng.uniform(-30.0, 30.0, 6)
        out = np.full(6, np.nan)
        activate_setpoint(raw, ref, out)
        np.testing.assert_array_equal(out[:3], raw[:3])  # positions are not angles
        d = out[3:] - ref[3:]
        assert np.all(d > -math.pi) and np.all(d <= math.pi + 1e-12)
        turns = (out[3:] - raw[3:]) / (2.0 * math.pi)
        np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)


@pytest.mark.parametrize(
    ("raw", "ref", "expected"),
    [
        (math.radians(-170), math.radians(170), math.radians(190)),  # the short way: +20°
        (math.radians(170), math.radians(-170), math.radians(-190)),
        (math.radians(10), math.radians(720), math.radians(730)),
        (math.pi, 0.0, math.pi),  # exactly half a turn ahead stays (the interval is (−π, π])
        (-math.pi, 0.0, math.pi),  # half a turn behind becomes half a turn ahead
        (0.3, 0.3, 0.3),
    ],
)
def test_activated_setpoint_cases(raw, ref, expected):
    y_raw = np.array([7.0, 8.0, 9.0, raw, raw, raw])
    y_ref = np.array([0.0, 0.0, 0.0, ref, ref, ref])
    out = np.zeros(6)
    activate_setpoint(y_raw, y_ref, out)
    np.testing.assert_array_equal(out[:3], [7.0, 8.0, 9.0])
    np.testing.assert_allclose(out[3:], expected, atol=1e-12)


def test_analytic_step_response_solves_eq6_from_rest():
    zeta, omega, step = 1.7, 1.3, 2.5
    t = np.linspace(0.0, 8.0, 8001)
    y, yd, ydd = analytic_step_response(zeta, omega, step, t)
    assert y[0] == pytest.approx(0.0, abs=1e-12) and yd[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(ydd, omega**2 * (step - y) - 2 * zeta * omega * yd, atol=1e-12)
    # derivatives are consistent with y (central differences)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(y, dt)[1:-1], yd[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(yd, dt)[1:-1], ydd[1:-1], atol=5e-5)
    assert analytic_step_response(zeta, omega, step, 60.0)[0] == pytest.approx(step, rel=1e-6)


@pytest.mark.parametrize("zeta", [1.0, 0.5])
def test_analytic_step_response_refuses_the_non_overdamped_case(zeta):
    with pytest.raises(ValueError, match="overdamped"):
        analytic_step_response(zeta, 2.0, 1.0, np.zeros(3))
