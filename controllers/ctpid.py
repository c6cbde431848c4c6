"""Computed-torque PID: feedback linearisation with the vehicle's Fossen model (the suite's anchor).

The model-based baseline of uuv_simulator's controllers (Fossen 2021 §15.3, "feedback
linearisation"): the nominal model cancels the vehicle's dynamics and a PID shapes the error in
acceleration units, so the gains are frequencies, the same for every vehicle::

    e = y_ref − η (angles wrapped, SI: m, rad),  ė = ẏ_ref − η̇,   I(k) = clamp(I + h e, ±I_max)
    a_η = ÿ_ref + K_d ė_f + K_p e + K_i I                      desired η̈ (m/s², rad/s²)
    ė_f(k) = ė_f(k−1) + g (ė(k) − ė_f(k−1)),  g = 1 − e^(−h/T_f)   (rate_filter T_f; 0: ė_f = ė)
    ν̇_d = J(η)⁻¹ (a_η − J̇ ν),   J̇ ≈ (J(η_k) − J(η_{k−1}))/h       (Fossen eq. 2.40 differentiated)
    τ = M ν̇_d + C(ν)ν + D(ν)ν + g(η)                          (Fossen eq. 6.3, M = M_RB + M_A)

with C(ν)ν the parametrisation-free Kirchhoff form of M_RB + M_A (``uvdp_mj.physics.plant.
kirchhoff_coriolis``, Fossen eq. 6.43), D(ν)ν = (D_l + D_q|ν|)ν and g(η) the restoring forces of
weight W at r_g and buoyancy B at r_b (Fossen eq. 4.6). The controller knows the *nominal* model
(the model file): a perturbed plant, the current, Δf and dead-zones are left to the integral.
The damping acts on the velocity relative to the water, ν_r = ν − ν_c, which the controller does
not know: ``cancel_damping = True`` (the textbook law above) cancels D(ν)ν on the ground velocity,
hence the drag of a vehicle the current carries (ν ≈ ν_c, ν_r ≈ 0) — a positive feedback along the
drift. On the BlueROV2 Heavy in a 0.3 ± 0.05 m/s Gauss–Markov current (10 ms) it ran 5.8 m off
in 20 s at the thrust limits (the preset grid: 1.7 m RMS on truth, 29 m on the EKF), so
``preset = "default"`` leaves the damping to the plant (τ = Mν̇_d + C(ν)ν + g(η), dissipative):
0.8 m at 11.9 N there (tests/test_baselines.py).
Per DOF, K_p = ω_n², K_d = 2ζω_n, K_i = K_p/T_i: ``preset = "default"`` (cancel_damping False) takes the pid default's
ω_n (0.85 rad/s in translation, 5 rad/s in rotation), ζ = 1, T_i = 5 s / 3.3 s, and the
anti-windup limit |K_i I| ≤ c_i/m_i (the allocation's capacity per DOF over diag(M), m/s²);
ω_n at most b_max/(2ζ) (the sampled-loop bound of ``common.max_rate_gain``), and with declared
noise the derivative filter's pole 4× above 2ζω_n (``common.derivative_filter_time``).

Compiled kernel: ``ctpid_kernel`` (kind ``KIND``, ``uvdp_mj.controllers.kernels``) computes
``step()`` on flat arrays (held equal by tests/test_baselines.py); J(η)⁻¹ is applied as
diag(Rᵀ, T⁻¹) in both (J = diag(R, T) is block diagonal), with T⁻¹ of Fossen eq. 2.42.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit
from uvdp_mj.controllers.common import filter_gain, filtered_rate, per_dof

from uvdp_mj.control.controller import (
    Controller,
    ControllerContext,
    FastKernel,
    Observation,
    Preset,
    Search,
)
from uvdp_mj.physics.kinematics import wrap_angle, wrap_angles
from uvdp_mj.physics.plant import kirchhoff_coriolis

KIND = 5

# flat params: [h, coriolis, W, B, Kp(6), Kd(6), Ki(6), I_max(6), M(36), D_l(6), D_q(6), r_g, r_b,
# filter gain g(6)]
_P_H, _P_COR, _P_W, _P_B = 0, 1, 2, 3
_P_KP, _P_KD, _P_KI, _P_IMAX = 4, 10, 16, 22
_P_M, _P_DL, _P_DQ, _P_RG, _P_RB, _P_G = 28, 64, 70, 76, 79, 82
_P_SIZE = 88
# flat state: [integral(6), J_prev(36), have_prev(1), scratch(24), ė_f(6), started(1)]
_S_INT, _S_JPREV, _S_HAVE, _S_SCR, _S_EF = 0, 6, 42, 43, 67
_S_SIZE = 74


def t_inverse_times(phi: float, theta: float, v):
    """T(Θ)⁻¹ v: Euler-angle rates → body angular velocity (Fossen 2021 eq. 2.42)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return np.array(
        [v[0] - sth * v[2], cphi * v[1] + cth * sphi * v[2], -sphi * v[1] + cth * cphi * v[2]]
    )


@dataclass(frozen=True)
class CTPIDParams:
    """Error dynamics per DOF (x, y, z, φ, θ, ψ), in acceleration units (vehicle-independent)."""

    wn: tuple[float, ...] = (0.85, 0.85, 0.85, 5.0, 5.0, 5.0)  #: natural frequency ω_n, rad/s
    zeta: tuple[float, ...] = (1.0,) * 6  #: damping ratio ζ
    Ti: tuple[float, ...] = (5.0, 5.0, 5.0, 3.3, 3.3, 3.3)  #: integral time T_i, s (0 = no I)
    #: anti-windup |K_i·I| ≤ accel_limit, m/s² and rad/s² (0 = no integral)
    accel_limit: tuple[float, ...] = (0.5, 0.5, 0.5, 2.0, 2.0, 2.0)
    #: time constant T_f of the first-order low-pass on ė (the K_d term), s, per DOF; 0 = off.
    #: Reason: on an estimate K_d·M passes the noise of ė to the thrusters; the default rule sets
    #: it from the declared noise
    rate_filter: tuple[float, ...] = (0.0,) * 6
    #: True: τ includes the damping D(ν)ν of the nominal model on the measured ν (Fossen eq. 6.3,
    #: the textbook law) | False: the plant keeps its damping (τ = Mν̇_d + C(ν)ν + g(η)). Reason:
    #: the damping acts on ν_r = ν − ν_c, and the controller does not know the current: cancelling
    #: D(ν)ν on the ground velocity cancels the drag of a vehicle the current carries (ν_r = 0), a
    #: positive feedback (module docstring)
    cancel_damping: bool = True

    def __post_init__(self) -> None:
        for name in ("wn", "zeta", "Ti", "accel_limit", "rate_filter"):
            v = per_dof(name, getattr(self, name))
            if min(v) < 0 or not all(math.isfinite(x) for x in v):
                raise ValueError(f"{name}: must be finite and >= 0")
            object.__setattr__(self, name, v)


def default_preset(context: ControllerContext) -> dict:
    """The pid default's loop shape (ω_n, ζ, T_i, module docstring) bounded by the sampled loop's
    stability: the rate bandwidth 2ζω_n ≤ b_max = 1/(h/0.25 + τ_rotor)
    (``uvdp_mj.controllers.common.rate_bound``: the lag and the declared noise), i.e. ω_n ≤ b_max/(2ζ); anti-windup
    |K_i I| ≤ c_i/m_i (the allocation's capacity per DOF over diag(M)); DOFs the thrusters do not
    act on (``actuated_mask``) get ω_n = 0 and no integral; rate_filter =
    ``derivative_filter_time`` of 2ζω_n (0 without declared noise)."""
    from uvdp_mj.controllers.common import (
        actuated_mask,
        derivative_filter_time,
        rate_bound,
        vehicle_scales,
    )

    v = context.vehicle
    mass, capacity, _ = vehicle_scales(v)
    p = CTPIDParams()
    zeta = np.asarray(p.zeta)
    wn = np.minimum(np.asarray(p.wn), rate_bound(context, mass, capacity) / (2.0 * zeta))
    act = actuated_mask(v)
    return {
        "cancel_damping": False,
        "wn": tuple(float(x) for x in np.where(act, wn, 0.0)),
        "accel_limit": tuple(float(x) for x in np.where(act, capacity / mass, 0.0)),
        "rate_filter": tuple(
            float(x) for x in derivative_filter_time(context, np.where(act, 2.0 * zeta * wn, 0.0))
        ),
    }


class CTPIDController(Controller):
    """Computed-torque (feedback-linearising) PID on the nominal Fossen model."""

    name: ClassVar[str] = "ctpid"
    Params: ClassVar[type] = CTPIDParams
    presets: ClassVar[dict[str, Preset]] = {
        "default": Preset("pid default's loop shape on the nominal Fossen model", default_preset)
    }
    search_space: ClassVar[dict[str, Search]] = {
        "wn_pos": Search("wn", 0.3, 3.0, index=(0, 1, 2)),
        "wn_att": Search("wn", 0.3, 3.0, index=(3, 4, 5)),
        "zeta": Search("zeta", 0.5, 2.0),
        "Ti": Search("Ti", 0.3, 3.0),
    }

    def reset(self, vehicle, rng: np.random.Generator, control_period: float) -> None:
        p = self.params
        self.h = float(control_period)
        wn, zeta, Ti = np.asarray(p.wn), np.asarray(p.zeta), np.asarray(p.Ti)
        self.Kp = wn**2
        self.Kd = 2.0 * zeta * wn
        self.Ki = np.where(Ti > 0, self.Kp / np.where(Ti > 0, Ti, 1.0), 0.0)
        lim = np.asarray(p.accel_limit)
        self.I_max = np.where(self.Ki > 0, lim / np.where(self.Ki > 0, self.Ki, 1.0), 0.0)
        self.M = np.asarray(vehicle.M_RB + vehicle.M_A, float)
        keep = 1.0 if p.cancel_damping else 0.0  # D = 0: the kernel's damping term vanishes
        self.D_l = keep * np.asarray(vehicle.D_l, float)
        self.D_q = keep * np.asarray(vehicle.D_q, float)
        self.W, self.B = float(vehicle.weight), float(vehicle.buoyancy)
        self.r_g, self.r_b = np.asarray(vehicle.r_g, float), np.asarray(vehicle.r_b, float)
        self.integral = np.zeros(6)
        self.gain = filter_gain(p.rate_filter, self.h)
        self.e_dot_f = np.zeros(6)
        self.started = False
        self.J_prev: np.ndarray | None = None
        self._cnu = np.zeros(6)
        #: the C(ν)ν feed-forward (False only to show what it does: tests/test_baselines.py)
        self.coriolis = True

    def restoring(self, R: np.ndarray) -> np.ndarray:
        """g(η) of Fossen eq. 4.6 for R = R(Θ): −[f_W + f_B; r_g × f_W + r_b × f_B], f along the
        NED z axis."""
        ez_b = R[2, :]  # Rᵀ e_z: the NED down axis in body coordinates
        f_W = self.W * ez_b
        f_B = -self.B * ez_b
        return -np.r_[f_W + f_B, np.cross(self.r_g, f_W) + np.cross(self.r_b, f_B)]

    def step(self, obs: Observation) -> np.ndarray:
        e = obs.y_ref - obs.eta
        e[3:] = wrap_angles(e[3:])
        e_dot = obs.y_ref_dot - obs.eta_dot
        self.integral = np.clip(self.integral + self.h * e, -self.I_max, self.I_max)
        ef = self.e_dot_f if self.started else e_dot  # ė_f (``common.filtered_rate``)
        e_dot = np.where(self.gain >= 1.0, e_dot, ef + self.gain * (e_dot - ef))
        self.e_dot_f, self.started = e_dot, True
        a_eta = obs.y_ref_ddot + self.Kd * e_dot + self.Kp * e + self.Ki * self.integral
        J = obs.J  # J(η) = diag(R, T) of the observed η
        J_dot_nu = np.zeros(6) if self.J_prev is None else (J - self.J_prev) @ obs.nu / self.h
        self.J_prev = J.copy()
        v = a_eta - J_dot_nu
        R = J[:3, :3]
        nu_dot_d = np.r_[R.T @ v[:3], t_inverse_times(obs.eta[3], obs.eta[4], v[3:])]
        nu = obs.nu
        if self.coriolis:
            kirchhoff_coriolis(self.M, nu, self._cnu)
        else:
            self._cnu[:] = 0.0
        damping = (self.D_l + self.D_q * np.abs(nu)) * nu
        return self.M @ nu_dot_d + self._cnu + damping + self.restoring(R)

    def internal_sizes(self) -> dict[str, int]:
        return {"integral": 6}

    def internals(self) -> dict[str, np.ndarray]:
        return {"integral": self.integral.copy()}

    def fast_kernel(self) -> FastKernel:
        params = np.zeros(_P_SIZE)
        params[_P_H] = self.h
        params[_P_COR] = float(self.coriolis)
        params[_P_W], params[_P_B] = self.W, self.B
        params[_P_KP : _P_KP + 6] = self.Kp
        params[_P_KD : _P_KD + 6] = self.Kd
        params[_P_KI : _P_KI + 6] = self.Ki
        params[_P_IMAX : _P_IMAX + 6] = self.I_max
        params[_P_M : _P_M + 36] = self.M.ravel()
        params[_P_DL : _P_DL + 6] = self.D_l
        params[_P_DQ : _P_DQ + 6] = self.D_q
        params[_P_RG : _P_RG + 3] = self.r_g
        params[_P_RB : _P_RB + 3] = self.r_b
        params[_P_G : _P_G + 6] = self.gain
        state = np.zeros(_S_SIZE)
        state[_S_INT : _S_INT + 6] = self.integral
        if self.J_prev is not None:
            state[_S_JPREV : _S_JPREV + 36] = self.J_prev.ravel()
            state[_S_HAVE] = 1.0
        state[_S_EF : _S_EF + 6] = self.e_dot_f
        state[_S_EF + 6] = float(self.started)
        return FastKernel(
            kind=KIND, params=params, state=state, n_cmd=6, internal_sizes=self.internal_sizes()
        )

    def load_fast_state(self, state: np.ndarray) -> None:
        self.integral = np.array(state[_S_INT : _S_INT + 6], dtype=float)
        self.e_dot_f = np.array(state[_S_EF : _S_EF + 6], dtype=float)
        self.started = bool(state[_S_EF + 6] != 0.0)
        if state[_S_HAVE] != 0.0:
            self.J_prev = np.array(state[_S_JPREV : _S_JPREV + 36], dtype=float).reshape(6, 6)
        else:
            self.J_prev = None


@njit(cache=True)
def ctpid_kernel(t, obs, J, params, state, cmd, internals):
    """CTPIDController.step on flat arrays (params and state layouts: _P_*, _S_*)."""
    h = params[_P_H]
    a = state[_S_SCR : _S_SCR + 6]  # a_η − J̇ν
    nud = state[_S_SCR + 6 : _S_SCR + 12]  # ν̇_d
    cnu = state[_S_SCR + 12 : _S_SCR + 18]
    filt = state[_S_EF : _S_EF + 7]
    for i in range(6):
        e = obs[18 + i] - obs[i]
        if i >= 3:
            e = wrap_angle(e)
        e_dot = filtered_rate(obs[24 + i] - obs[6 + i], filt, i, params[_P_G + i])
        lim = params[_P_IMAX + i]
        integ = state[_S_INT + i] + h * e
        if integ > lim:
            integ = lim
        elif integ < -lim:
            integ = -lim
        state[_S_INT + i] = integ
        internals[i] = integ
        a[i] = (
            obs[30 + i]
            + params[_P_KD + i] * e_dot
            + params[_P_KP + i] * e
            + params[_P_KI + i] * integ
        )
    filt[6] = 1.0
    have = state[_S_HAVE] != 0.0
    for i in range(6):
        if have:
            acc = 0.0
            for j in range(6):
                acc += (J[i, j] - state[_S_JPREV + 6 * i + j]) * obs[12 + j]
            a[i] -= acc / h
    for i in range(6):
        for j in range(6):
            state[_S_JPREV + 6 * i + j] = J[i, j]
    state[_S_HAVE] = 1.0
    for i in range(3):  # Rᵀ v (R = J[:3, :3])
        acc = 0.0
        for j in range(3):
            acc += J[j, i] * a[j]
        nud[i] = acc
    phi, theta = obs[3], obs[4]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    nud[3] = a[3] - sth * a[5]
    nud[4] = cphi * a[4] + cth * sphi * a[5]
    nud[5] = -sphi * a[4] + cth * cphi * a[5]
    M = params[_P_M : _P_M + 36].reshape(6, 6)
    nu = obs[12:18]
    if params[_P_COR] != 0.0:
        kirchhoff_coriolis(M, nu, cnu)
    else:
        for i in range(6):
            cnu[i] = 0.0
    # g(η): f_W = W·(Rᵀe_z), f_B = −B·(Rᵀe_z); g = −[f_W + f_B; r_g × f_W + r_b × f_B]
    W, B = params[_P_W], params[_P_B]
    ez0, ez1, ez2 = J[2, 0], J[2, 1], J[2, 2]
    fw0, fw1, fw2 = W * ez0, W * ez1, W * ez2
    fb0, fb1, fb2 = -B * ez0, -B * ez1, -B * ez2
    g0, g1, g2 = params[_P_RG], params[_P_RG + 1], params[_P_RG + 2]
    b0, b1, b2 = params[_P_RB], params[_P_RB + 1], params[_P_RB + 2]
    rest = state[_S_SCR + 18 : _S_SCR + 24]
    rest[0] = -(fw0 + fb0)
    rest[1] = -(fw1 + fb1)
    rest[2] = -(fw2 + fb2)
    rest[3] = -((g1 * fw2 - g2 * fw1) + (b1 * fb2 - b2 * fb1))
    rest[4] = -((g2 * fw0 - g0 * fw2) + (b2 * fb0 - b0 * fb2))
    rest[5] = -((g0 * fw1 - g1 * fw0) + (b0 * fb1 - b1 * fb0))
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += M[i, j] * nud[j]
        v = nu[i]
        damp = (params[_P_DL + i] + params[_P_DQ + i] * abs(v)) * v
        cmd[i] = acc + cnu[i] + damp + rest[i]
