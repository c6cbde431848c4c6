"""Reference generator shared by every controller: the pre-filter of eq. (6).

    M_r ÿ_ref + D_r ẏ_ref + G_r y_ref = G_r y_d,  D_r = 2 M_r ξ Ω,  G_r = M_r Ω²   (M_r = I)
    ⇒ ÿ_ref = Ω²(y_d − y_ref) − 2ξΩ ẏ_ref, per DOF.

The set-point y_d is piecewise constant (a set-point, or timed waypoints each held from its time),
so each step uses the exact discrete transition Φ = exp(A h) of the 2nd-order system (no
integration error). A step in y_d gives ÿ_ref(0⁺) = Ω²·step.

Yaw on the circle: when a new y_d becomes active its attitude angles are moved by whole turns to
lie within ±180° of the current reference, so the vehicle never turns the long way round.
"""

import math

import numpy as np
from numba import njit


def transition_matrices(zeta, omega, h):
    """Φ (6×2×2) = exp(A_i h) for A_i = [[0, 1], [−Ω_i², −2ξ_iΩ_i]] (eq. 6, M_r = I)."""
    from scipy.linalg import expm

    zeta = np.broadcast_to(np.asarray(zeta, float), (6,))
    omega = np.broadcast_to(np.asarray(omega, float), (6,))
    Phi = np.empty((6, 2, 2))
    for i in range(6):
        A = np.array([[0.0, 1.0], [-(omega[i] ** 2), -2.0 * zeta[i] * omega[i]]])
        Phi[i] = expm(A * h)
    return Phi


@njit(cache=True)
def activate_setpoint(y_d_raw, y_ref, y_d_out):
    """The active y_d: attitudes (3..5) moved by whole turns to within ±π of the current y_ref."""
    for i in range(6):
        v = y_d_raw[i]
        if i >= 3:
            d = v - y_ref[i]
            v = y_ref[i] + (d - 2.0 * math.pi * math.ceil((d - math.pi) / (2.0 * math.pi)))
        y_d_out[i] = v


@njit(cache=True)
def prefilter_step(Phi, zeta, omega, y_d, y_ref, y_ref_dot, y_ref_ddot):
    """Advance (y_ref, ẏ_ref) by one step h (exact) and set ÿ_ref from eq. (6) at the new time."""
    for i in range(6):
        x0 = y_ref[i] - y_d[i]
        x1 = y_ref_dot[i]
        y_ref[i] = y_d[i] + Phi[i, 0, 0] * x0 + Phi[i, 0, 1] * x1
        y_ref_dot[i] = Phi[i, 1, 0] * x0 + Phi[i, 1, 1] * x1
        y_ref_ddot[i] = (
            omega[i] * omega[i] * (y_d[i] - y_ref[i]) - 2.0 * zeta[i] * omega[i] * (y_ref_dot[i])
        )


@njit(cache=True)
def prefilter_accel(zeta, omega, y_d, y_ref, y_ref_dot, y_ref_ddot):
    """ÿ_ref from eq. (6) for the current state (used at t = 0 and when y_d switches)."""
    for i in range(6):
        y_ref_ddot[i] = (
            omega[i] * omega[i] * (y_d[i] - y_ref[i]) - 2.0 * zeta[i] * omega[i] * (y_ref_dot[i])
        )


def analytic_step_response(zeta, omega, step, t):
    """Closed form of eq. (6) from rest for a step (overdamped ξ > 1): y_ref(t), ẏ_ref(t), ÿ_ref(t).

    Roots s₁,₂ = −ξΩ ± Ω√(ξ²−1); y = step·(1 + (s₂e^{s₁t} − s₁e^{s₂t})/(s₁ − s₂)).
    Independent of the discrete implementation: used by the tests.
    """
    if zeta <= 1.0:
        raise ValueError("analytic_step_response is written for the overdamped case ξ > 1")
    r = omega * math.sqrt(zeta * zeta - 1.0)
    s1, s2 = -zeta * omega + r, -zeta * omega - r
    e1, e2 = np.exp(s1 * t), np.exp(s2 * t)
    y = step * (1.0 + (s2 * e1 - s1 * e2) / (s1 - s2))
    yd = step * (s1 * s2 * (e1 - e2) / (s1 - s2))
    ydd = step * (s1 * s2 * (s1 * e1 - s2 * e2) / (s1 - s2))
    return y, yd, ydd
