"""Sliding-mode baseline: per-DOF sliding surface with a boundary layer, mapped to the body frame.

    e = y_ref − y (angles wrapped),   ė = ẏ_ref − η̇,   s = ė_f + λe   (the surface of eq. 7)
    ė_f(k) = ė_f(k−1) + g (ė(k) − ė_f(k−1)),  g = 1 − e^(−h/T_f)   (rate_filter T_f; 0: ė_f = ė)
    b̂(k) = clamp(b̂(k−1) + h K_i s(k), ±b_max)              integral action on the surface
    τ_η = K_s·sat(s/φ) + K_d·s + b̂,   sat(x) = min(1, max(−1, x))
    τ_body = J(η)ᵀ τ_η (frame = "earth", default)   or   τ_η (frame = "body")

Units (angle_unit = "deg", default, as in the DRFNN controller): s and φ in m/s and deg/s, K_s in
N and N·m, K_d in N·s/m and N·m·s/deg. Commands are SI.

Gains. ``preset = "default"`` derives them from the vehicle (``default_preset``). λ = 0.7 1/s
(the DRFNN's λ, so the recorded z are comparable); K_d ∝ m_i = diag(M_RB + M_A) (outside the
layer M ṡ ≈ −K_d s − …); the switching gain K_s a fraction of the allocation's capacity, plus the
righting moment at 10° on roll and pitch. The boundary layer φ follows from the sampled loop's
stability (and, with declared noise, a first-order filter on ė with its pole 4× above the
in-layer bandwidth b = K_l/m, ``common.derivative_filter_time``): inside the layer the loop is a PD of rate gain K_l = K_s/φ + K_d, whose bandwidth
b = K_l/m must stay below b_max = 1/(h/0.25 + τ_rotor) (``uvdp_mj.controllers.common.
max_rate_gain``: the ZOH pole 1 − bh ≥ 0.75 and the rotor pair ζ ≥ ½), so φ = K_s/(b_max m − K_d):
the narrowest layer the control period allows — it grows ∝ h and ∝ 1/m, never a fixed velocity.
A steady load beyond K_s (a current's drag on a weak DOF) would push s out of the layer and
leave an offset, so the surface carries an integral b̂ (K_i = K_l/T_I, T_I = 2/λ: the integral
mode twice as slow as the surface's; |b̂| ≤ c_i, the capacity). Inside the layer the error obeys
m ë-dynamics with the roots −K_l/m, −λ and −1/T_I. Gains left out (the dataclass default None)
are filled from the vehicle by the same rule at ``reset``: no vehicle's numbers live in this
module.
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

KIND = 3


@dataclass(frozen=True)
class SMCParams:
    """SMC gains per DOF (x, y, z, φ, θ, ψ); units for angle_unit = "deg" (see module docstring)."""

    lam: float = 0.7  #: λ of s = ė + λe, 1/s
    # None: from the vehicle at reset by the ``default`` preset's rule (no vehicle's numbers here)
    K_s: tuple[float, ...] | None = None  #: switching gain, N, N·m
    phi: tuple[float, ...] | None = None  #: boundary layer, m/s, deg/s
    K_d: tuple[float, ...] | None = None  #: N·s/m, N·m·s/deg
    K_i: tuple[float, ...] | None = None  #: integral gain of b̂̇ = K_i s, N/m, N·m/deg (0 = off)
    b_max: tuple[float, ...] | None = None  #: |b̂| ≤ b_max, N, N·m (anti-windup)
    #: time constant T_f of the first-order low-pass on ė inside s, s, per DOF; 0 = off. Reason:
    #: in the layer the loop is a PD of rate gain K_l, which passes an estimate's noise to the
    #: thrusters; the default rule sets it from the declared noise (``limit``)
    rate_filter: float | tuple[float, ...] = 0.0
    frame: str = "earth"  #: "earth": τ_body = J(η)ᵀ τ_η | "body": τ_body = τ_η
    angle_unit: str = "deg"  #: "deg" | "rad": attitude unit of e, ė, s inside the law

    def __post_init__(self) -> None:
        if not self.lam > 0:
            raise ValueError(f"lam: must be > 0, got {self.lam!r}")
        rf = per_dof("rate_filter", self.rate_filter)
        if min(rf) < 0:
            raise ValueError("rate_filter: must be >= 0")
        object.__setattr__(self, "rate_filter", rf)
        for name in ("K_s", "phi", "K_d", "K_i", "b_max"):
            if getattr(self, name) is None:
                continue
            v = per_dof(name, getattr(self, name))
            if min(v) < 0 or (name == "phi" and min(v) <= 0):
                raise ValueError(f"{name}: must be {'> 0' if name == 'phi' else '>= 0'}")
            object.__setattr__(self, name, v)
        check_frame_and_unit(self.frame, self.angle_unit)


# flat params: [lam, earth, angle factor, h, K_s(6), 1/phi(6), K_d(6), K_i(6), b_max(6), g(6)]
_P_LAM, _P_FRAME, _P_ANGLE, _P_H, _P_HEADER = 0, 1, 2, 3, 4

#: T_I·λ of the default rule's integral (T_I = 2/λ)
TI_LAM = 2.0


def sat(x: np.ndarray) -> np.ndarray:
    """The boundary-layer saturation sat(x) = min(1, max(−1, x))."""
    return np.clip(x, -1.0, 1.0)


def default_preset(context: ControllerContext) -> dict:
    """Gains from the vehicle (``uvdp_mj.controllers.common.vehicle_scales``), by the rule of the
    module docstring: K_d = 1.1·m_i (translation) and 10·m_i (rotation, per degree),
    m_i = diag(M_RB + M_A), at most 0.9·b_max·m_i; K_s = 0.08·c_i (the allocation's capacity)
    plus, on roll and pitch, the righting moment at 10° (B·BG·sin 10°, BG the vertical distance of
    r_b above r_g); λ = 0.7; then ``limit``: the in-layer rate gain K_l = b_max·m_i
    (b_max = ``rate_bound``: lag and declared noise), φ = K_s/(K_l − K_d), K_i = K_l·λ/2, b_max(b̂) = c_i; zero gains
    on DOFs the thrusters do not act on.
    """
    v = context.vehicle
    mass, capacity, _ = vehicle_scales(v)
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]
    K_d = mass * np.r_[np.full(3, 1.1), np.full(3, 10.0)] * per
    bg = abs(float(np.asarray(v.r_g)[2] - np.asarray(v.r_b)[2]))
    K_s = 0.08 * capacity
    K_s[3:5] += float(v.buoyancy) * bg * math.sin(math.radians(10.0))
    values = {
        "lam": 0.7,
        "K_s": tuple(float(x) for x in K_s),
        "phi": (1.0,) * 6,  # placeholder: ``limit`` sets the layer from the bandwidth bound
        "K_d": tuple(float(x) for x in K_d),
    }
    return limit(context, values, layer=True)


def limit(context: ControllerContext, values: dict, layer: bool = False) -> dict:
    """The sampled-bandwidth bound on an SMC gain set (default and tuned): K_d ≤ 0.9·b_max·m; the
    in-layer rate gain K_s/φ + K_d ≤ b_max·m — with ``layer`` (the default rule) φ is set so that
    it equals the bound, otherwise φ is only widened where needed; K_i = (K_s/φ + K_d)·λ/TI_LAM
    (T_I = TI_LAM/λ); |b̂| ≤ c_i; zero gains on passive DOFs; rate_filter =
    ``derivative_filter_time`` of the in-layer bandwidth K_l/m (0 without declared noise)."""
    v = context.vehicle
    mass, capacity, _ = vehicle_scales(v)
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]
    K_cap = rate_bound(context, mass, capacity) * mass * per
    act = actuated_mask(v)
    K_d = np.minimum(np.asarray(values["K_d"], float), 0.9 * K_cap)
    K_s = np.asarray(values["K_s"], float)
    need = K_s / (K_cap - K_d)  # the narrowest layer within the bound
    phi = need if layer else np.maximum(np.asarray(values["phi"], float), need)
    K_l = K_s / phi + K_d
    lam = float(values.get("lam", 0.7))
    K_i = K_l * lam / TI_LAM
    K_s, K_d, K_i = (np.where(act, x, 0.0) for x in (K_s, K_d, K_i))

    def t(a):
        return tuple(float(x) for x in a)

    return {
        **values,
        "K_s": t(K_s),
        "phi": t(phi),
        "K_d": t(K_d),
        "K_i": t(K_i),
        "b_max": t(np.where(act, capacity, 0.0)),
        "rate_filter": t(derivative_filter_time(context, np.where(act, K_l, 0.0) / (mass * per))),
    }


#: ``make retune`` (``uvdp tune scenarios/suite --controller smc --preset default --trials 40 --seed 0``):
#: the best multipliers of the default rule (objective 0.319 → 0.132 on the train split, 40 trials)
TUNED = {
    "lam": 2.9348,
    "K_d_pos": 0.213891,
    "K_d_att": 3.90474,
    "K_s": 2.09982,
    "phi": 0.334502,
}


tuned_preset = tuned_rule(lambda: SMCController, default_preset, TUNED, "0.319 → 0.132", limit)


class SMCController(Controller):
    """Per-DOF boundary-layer sliding-mode control in η-space (baseline)."""

    name: ClassVar[str] = "smc"
    Params: ClassVar[type] = SMCParams
    bound = staticmethod(limit)  # the sampled-loop bound, after multipliers too
    presets: ClassVar[dict[str, Preset]] = {
        "default": Preset("boundary-layer SMC, gains from the vehicle", default_preset),
        "tuned": Preset("default × multipliers tuned on the suite's train split", tuned_preset),
    }
    #: ``uvdp tune``: multipliers of the preset's values (uvdp_mj.control.controller.Search)
    search_space: ClassVar[dict[str, Search]] = {
        "lam": Search("lam", 0.3, 3.0),
        "K_d_pos": Search("K_d", 0.2, 5.0, index=(0, 1, 2)),
        "K_d_att": Search("K_d", 0.2, 5.0, index=(3, 4, 5)),
        "K_s": Search("K_s", 0.2, 5.0),
        "phi": Search("phi", 0.2, 5.0),
    }

    def reset(self, vehicle, rng: np.random.Generator, control_period: float) -> None:
        p = self.params
        missing = [k for k in ("K_s", "phi", "K_d", "K_i", "b_max") if getattr(p, k) is None]
        if missing:  # the dataclass leaves them to the vehicle: the default rule fills them
            rule = default_preset(ControllerContext(vehicle, control_period))
            p = self.params = dataclasses.replace(p, **{k: rule[k] for k in missing})
        self.h = float(control_period)
        self.unit = angle_factors(p.angle_unit)
        self.K_s, self.K_d = np.asarray(p.K_s), np.asarray(p.K_d)
        self.phi = np.asarray(p.phi)
        self.K_i, self.b_lim = np.asarray(p.K_i), np.asarray(p.b_max)
        self.s = np.zeros(6)
        self.b_hat = np.zeros(6)
        self.gain = filter_gain(p.rate_filter, self.h)
        self.e_dot_f = np.zeros(6)
        self.started = False

    def step(self, obs: Observation) -> np.ndarray:
        e, e_dot, s = error_signals(obs, self.unit, self.params.lam)
        if np.any(self.gain < 1.0):  # ė_f (``common.filtered_rate``)
            ef = self.e_dot_f if self.started else e_dot
            ef = np.where(self.gain >= 1.0, e_dot, ef + self.gain * (e_dot - ef))
            s = np.where(self.gain >= 1.0, s, ef + self.params.lam * e)
            e_dot = ef
        self.e_dot_f, self.started = e_dot, True
        self.s = s
        self.b_hat = np.clip(self.b_hat + self.h * self.K_i * s, -self.b_lim, self.b_lim)
        tau_eta = self.K_s * sat(s * (1.0 / self.phi)) + self.K_d * s + self.b_hat
        return obs.J.T @ tau_eta if self.params.frame == "earth" else tau_eta

    def internal_sizes(self) -> dict[str, int]:
        return {"s": 6, "b_hat": 6}

    def internals(self) -> dict[str, np.ndarray]:
        return {"s": self.s.copy(), "b_hat": self.b_hat.copy()}

    def fast_kernel(self) -> FastKernel:
        p = self.params
        header = np.array([p.lam, float(p.frame == "earth"), self.unit[3], self.h])
        params = np.concatenate(
            [header, self.K_s, 1.0 / self.phi, self.K_d, self.K_i, self.b_lim, self.gain]
        )
        return FastKernel(
            kind=KIND,
            params=params,
            # b̂, ė_f, started, scratch τ_η
            state=np.concatenate([self.b_hat, self.e_dot_f, [float(self.started)], np.zeros(6)]),
            n_cmd=6,
            internal_sizes=self.internal_sizes(),
        )

    def load_fast_state(self, state: np.ndarray) -> None:
        self.b_hat = np.array(state[:6], dtype=float)
        self.e_dot_f = np.array(state[6:12], dtype=float)
        self.started = bool(state[12] != 0.0)


@njit(cache=True)
def smc_kernel(t, obs, J, params, state, cmd, internals):
    """SMCController.step on flat arrays (state = [b̂(6), ė_f(6), started, scratch τ_η (6)])."""
    lam = params[_P_LAM]
    earth = params[_P_FRAME] != 0.0
    ang = params[_P_ANGLE]
    h = params[_P_H]
    o = _P_HEADER
    filt = state[6:13]
    for i in range(6):
        e, e_dot = dof_error(obs, i, ang)
        g = params[o + 30 + i]
        s = e_dot + lam * e if g >= 1.0 else filtered_rate(e_dot, filt, i, g) + lam * e
        if g >= 1.0:
            filt[i] = e_dot
        internals[i] = s
        lim = params[o + 24 + i]
        b = state[i] + h * params[o + 18 + i] * s
        if b > lim:
            b = lim
        elif b < -lim:
            b = -lim
        state[i] = b
        internals[6 + i] = b
        x = s * params[o + 6 + i]
        if x > 1.0:
            x = 1.0
        elif x < -1.0:
            x = -1.0
        state[13 + i] = params[o + i] * x + params[o + 12 + i] * s + b
    filt[6] = 1.0
    for j in range(6):
        if earth:
            acc = 0.0
            for i in range(6):
                acc += J[i, j] * state[13 + i]
            cmd[j] = acc
        else:
            cmd[j] = state[13 + j]
