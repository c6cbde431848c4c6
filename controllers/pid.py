"""PID baseline: per-DOF PID on the η-space error, mapped to the body frame.

    e = y_ref − y (angles wrapped),   ė = ẏ_ref − η̇,   I(k) = clamp(I(k−1) + h e(k), ±I_max)
    ė_f(k) = ė_f(k−1) + g (ė(k) − ė_f(k−1)),  g = 1 − e^(−h/T_f)   (rate_filter T_f; 0: ė_f = ė)
    τ_η = Kp e + Ki I + Kd ė_f
    τ_body = J(η)ᵀ τ_η (frame = "earth", default)   or   τ_η (frame = "body")

Units (angle_unit = "deg", default, as in the DRFNN controller): e in m and deg, ė in m/s and
deg/s, I in m·s and deg·s, so Kp is N/m and N·m/deg, Kd N·s/m and N·m·s/deg, Ki N/(m·s) and
N·m/(deg·s). Commands are SI.

Anti-windup: the integral state is clamped so that |Ki·I| ≤ integral_limit (N, N·m), i.e.
I_max = integral_limit/Ki.

Gains. ``preset = "default"`` derives them from the vehicle (``default_preset``): per DOF a
critically damped loop (ζ = 1) of natural frequency ω_n = 0.85 rad/s in translation and 5 rad/s
in rotation on m_i = diag(M_RB + M_A), integral times 5 s / 3.3 s (they remove the net buoyancy
and the righting moments, and track a slow disturbance), and an anti-windup limit of the
allocation's capacity per DOF; every DOF's rate bandwidth Kd/m bounded by the control period and
the rotor lag (``limit``), and with declared noise (sensors, an estimate) a first-order filter
on the derivative action, its pole 4× above Kd/m (``common.derivative_filter_time``). Gains left out (the dataclass default None) are filled
from the vehicle by the same rule at ``reset``: no vehicle's numbers live in this module.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit
from uvdp_mj.controllers.common import (
    actuated_mask,
    angle_factors,
    check_frame_and_unit,
    derivative_filter_time,
    dof_error,
    error_signals,
    filter_gain,
    filtered_rate,
    per_dof,
    rate_bound,
    time_scale_loop,
    tuned_rule,
    vehicle_scales,
)

from uvdp_mj.control.controller import (
    Controller,
    ControllerContext,
    FastKernel,
    Observation,
    Preset,
    Search,
)

KIND = 2


@dataclass(frozen=True)
class PIDParams:
    """PID gains per DOF (x, y, z, φ, θ, ψ); units for angle_unit = "deg" (see module docstring)."""

    # None: from the vehicle at reset by the ``default`` preset's rule (no vehicle's numbers here)
    Kp: tuple[float, ...] | None = None  #: N/m, N·m/deg
    Ki: tuple[float, ...] | None = None  #: N/(m·s), N·m/(deg·s)
    Kd: tuple[float, ...] | None = None  #: N·s/m, N·m·s/deg
    integral_limit: tuple[float, ...] | None = None  #: |Ki·I| ≤ limit, N and N·m (anti-windup)
    #: time constant T_f of the first-order low-pass on ė (the derivative action), s, per DOF;
    #: 0 = off (ė itself). Reason: on an estimate Kd passes the noise and the fix jumps of ė to
    #: the thrusters; the default rule sets it from the declared noise (``limit``)
    rate_filter: float | tuple[float, ...] = 0.0
    frame: str = "earth"  #: "earth": τ_body = J(η)ᵀ τ_η | "body": τ_body = τ_η
    angle_unit: str = "deg"  #: "deg" | "rad": attitude unit of e, ė, I inside the law

    def __post_init__(self) -> None:
        rf = per_dof("rate_filter", self.rate_filter)
        if min(rf) < 0:
            raise ValueError("rate_filter: must be >= 0")
        object.__setattr__(self, "rate_filter", rf)
        for name in ("Kp", "Ki", "Kd", "integral_limit"):
            if getattr(self, name) is None:
                continue
            v = per_dof(name, getattr(self, name))
            if min(v) < 0:
                raise ValueError(f"{name}: must be >= 0")
            object.__setattr__(self, name, v)
        check_frame_and_unit(self.frame, self.angle_unit)


# flat params: [h, earth, angle factor, Kp(6), Ki(6), Kd(6), I_max(6), filter gain g(6)]
_P_H, _P_FRAME, _P_ANGLE, _P_HEADER = 0, 1, 2, 3


def default_preset(context: ControllerContext) -> dict:
    """Gains from the vehicle by the rule of the module docstring (``uvdp_mj.controllers.common.vehicle_scales``):

    per DOF with m_i = diag(M_RB + M_A) and the allocation's capacity c_i, a critically damped
    loop (ζ = 1) of natural frequency ω_n = 0.85 rad/s in translation and 5 rad/s in rotation:
    Kp = m ω_n², Kd = 2ζ m ω_n, Ki = Kp/T_i with T_i = 5 s (translation) and 3.3 s (rotation),
    converted to per-degree units on the attitudes; anti-windup integral_limit = c_i (the integral
    never asks a DOF for more than the allocation delivers; it carries any steady load up to it).
    Bounded by the sampled loop's stability (``limit``): the rate bandwidth Kd/m ≤ b_max =
    min(1/(h/0.25 + τ), the noise bound) (``uvdp_mj.controllers.common.rate_bound``: τ the
    thrusters' lag, the declared sensor or estimate noise); a DOF above it is slowed down as a whole (ω_n → f ω_n, f = b_max/(2ω_n): the same loop shape in a slower time).
    DOFs the thrusters do not act on (``actuated_mask``) get zero gains.
    """
    mass, capacity, _ = vehicle_scales(context.vehicle)
    wn = np.r_[np.full(3, 0.85), np.full(3, 5.0)]
    Ti = np.r_[np.full(3, 5.0), np.full(3, 3.3)]
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]  # N per rad → N per deg
    Kp = mass * wn**2 * per
    Kd = 2.0 * mass * wn * per

    def t(a):
        return tuple(float(v) for v in a)

    values = {"Kp": t(Kp), "Ki": t(Kp / Ti), "Kd": t(Kd), "integral_limit": t(capacity)}
    return limit(context, values)


def limit(context: ControllerContext, values: dict) -> dict:
    """The sampled-bandwidth bound and the actuated DOFs on a PID gain set (default and tuned):
    per DOF f = min(1, b_max·m/Kd) and (Kp, Ki, Kd) → (f²Kp, f³Ki, f·Kd); zero on passive DOFs;
    rate_filter = ``derivative_filter_time`` of the bounded rate bandwidth Kd/m (0 without
    declared noise)."""
    v = context.vehicle
    mass, capacity, _ = vehicle_scales(v)
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]
    cap = rate_bound(context, mass, capacity) * mass * per
    Kp, Ki, Kd = time_scale_loop(values["Kp"], values["Ki"], values["Kd"], cap)
    act = actuated_mask(v).astype(float)

    def t(a):
        return tuple(float(x) for x in a)

    b = np.asarray(Kd, float) * act / (mass * per)  # the rate bandwidth Kd/m, 1/s
    T_f = derivative_filter_time(context, b)
    return {
        **values,
        "Kp": t(Kp * act),
        "Ki": t(Ki * act),
        "Kd": t(Kd * act),
        "rate_filter": t(T_f),
    }


#: ``make retune`` (``uvdp tune scenarios/suite --controller pid --preset default --trials 40 --seed 0``):
#: the best multipliers of the default rule (objective 1.41 → 0.678 on the train split; 40 trials found
#: no better point than the first 15 of the earlier run)
TUNED = {
    "Kp_pos": 1.2528,
    "Kp_att": 4.55269,
    "Kd_pos": 0.684005,
    "Kd_att": 1.95416,
    "Ki_pos": 0.48056,
    "Ki_att": 9.64772,
}


tuned_preset = tuned_rule(lambda: PIDController, default_preset, TUNED, "1.41 → 0.678", limit)


class PIDController(Controller):
    """Per-DOF PID in η-space with a clamped integral (baseline)."""

    name: ClassVar[str] = "pid"
    Params: ClassVar[type] = PIDParams
    bound = staticmethod(limit)  # the sampled-loop bound, after multipliers too
    presets: ClassVar[dict[str, Preset]] = {
        "default": Preset("critically damped per DOF, gains from the vehicle", default_preset),
        "tuned": Preset("default × multipliers tuned on the suite's train split", tuned_preset),
    }
    #: ``uvdp tune``: multipliers of the preset's values (uvdp_mj.control.controller.Search)
    search_space: ClassVar[dict[str, Search]] = {
        "Kp_pos": Search("Kp", 0.2, 5.0, index=(0, 1, 2)),
        "Kp_att": Search("Kp", 0.2, 5.0, index=(3, 4, 5)),
        "Kd_pos": Search("Kd", 0.2, 5.0, index=(0, 1, 2)),
        "Kd_att": Search("Kd", 0.2, 5.0, index=(3, 4, 5)),
        "Ki_pos": Search("Ki", 0.1, 10.0, index=(0, 1, 2)),
        "Ki_att": Search("Ki", 0.1, 10.0, index=(3, 4, 5)),
    }

    def reset(self, vehicle, rng: np.random.Generator, control_period: float) -> None:
        p = self.params
        missing = [k for k in ("Kp", "Ki", "Kd", "integral_limit") if getattr(p, k) is None]
        if missing:  # the dataclass leaves them to the vehicle: the default rule fills them
            rule = default_preset(ControllerContext(vehicle, control_period))
            p = self.params = dataclasses.replace(p, **{k: rule[k] for k in missing})
        self.h = float(control_period)
        self.unit = angle_factors(p.angle_unit)
        self.Kp, self.Ki, self.Kd = np.asarray(p.Kp), np.asarray(p.Ki), np.asarray(p.Kd)
        Ki_pos = np.where(self.Ki > 0, self.Ki, 1.0)
        self.I_max = np.where(self.Ki > 0, np.asarray(p.integral_limit) / Ki_pos, np.inf)
        self.integral = np.zeros(6)
        self.gain = filter_gain(p.rate_filter, self.h)
        self.e_dot_f = np.zeros(6)
        self.started = False

    def step(self, obs: Observation) -> np.ndarray:
        e, e_dot, _ = error_signals(obs, self.unit, 1.0)
        self.integral = np.clip(self.integral + self.h * e, -self.I_max, self.I_max)
        e_dot = self._filtered(e_dot)
        tau_eta = self.Kp * e + self.Ki * self.integral + self.Kd * e_dot
        return obs.J.T @ tau_eta if self.params.frame == "earth" else tau_eta

    def _filtered(self, e_dot: np.ndarray) -> np.ndarray:
        """ė_f (``common.filtered_rate``: starts at the first sample; gain 1: ė itself)."""
        ef = self.e_dot_f if self.started else e_dot
        ef = np.where(self.gain >= 1.0, e_dot, ef + self.gain * (e_dot - ef))
        self.e_dot_f, self.started = ef, True
        return ef

    def internal_sizes(self) -> dict[str, int]:
        return {"integral": 6}

    def internals(self) -> dict[str, np.ndarray]:
        return {"integral": self.integral.copy()}

    def fast_kernel(self) -> FastKernel:
        header = np.array([self.h, float(self.params.frame == "earth"), self.unit[3]])
        params = np.concatenate([header, self.Kp, self.Ki, self.Kd, self.I_max, self.gain])
        return FastKernel(
            kind=KIND,
            params=params,
            # integral, ė_f, started, scratch τ_η
            state=np.concatenate([self.integral, self.e_dot_f, [float(self.started)], np.zeros(6)]),
            n_cmd=6,
            internal_sizes=self.internal_sizes(),
        )

    def load_fast_state(self, state: np.ndarray) -> None:
        self.integral = np.array(state[:6], dtype=float)
        self.e_dot_f = np.array(state[6:12], dtype=float)
        self.started = bool(state[12] != 0.0)


@njit(cache=True)
def pid_kernel(t, obs, J, params, state, cmd, internals):
    """PIDController.step on flat arrays (state = [integral(6), ė_f(6), started, scratch(6)])."""
    h = params[_P_H]
    filt = state[6:13]
    earth = params[_P_FRAME] != 0.0
    ang = params[_P_ANGLE]
    o = _P_HEADER
    for i in range(6):
        e, e_dot = dof_error(obs, i, ang)
        I_max = params[o + 18 + i]
        integ = state[i] + h * e
        if integ > I_max:
            integ = I_max
        elif integ < -I_max:
            integ = -I_max
        state[i] = integ
        internals[i] = integ
        e_dot = filtered_rate(e_dot, filt, i, params[o + 24 + i])
        state[13 + i] = params[o + i] * e + params[o + 6 + i] * integ + params[o + 12 + i] * e_dot
    filt[6] = 1.0
    for j in range(6):
        if earth:
            acc = 0.0
            for i in range(6):
                acc += J[i, j] * state[13 + i]
            cmd[j] = acc
        else:
            cmd[j] = state[13 + j]
