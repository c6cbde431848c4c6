"""A PD controller with restoring-force compensation, as a plug-in file (no packaging needed).

    e = y_ref − η (angles wrapped), ė = ẏ_ref − η̇,   τ = J(η)ᵀ (Kp e + Kd ė) + g(η)

g(η): weight and buoyancy of the nominal vehicle (Fossen eq. 4.6). Name it in a scenario as
name = "pd.py:PD" (relative to the scenario file), or --controllers examples/pd_controller/pd.py:PD.
``step`` is the reference; ``fast_kernel`` hands the same law as a numba kernel (``pd_kernel``) to
the compiled loop (``engine="python"`` runs ``step``).
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from uvdp_mj.controllers.common import vehicle_scales

from uvdp_mj.control.controller import KIND_PLUGIN, Controller, FastKernel, Preset


@dataclass(frozen=True)
class PDParams:
    Kp: tuple[float, ...] = (1000.0,) * 3 + (10000.0,) * 3  # N/m (x, y, z), N·m/rad (φ, θ, ψ)
    Kd: tuple[float, ...] = (3000.0,) * 3 + (4000.0,) * 3  # N·s/m, N·m·s/rad


def default(context):
    """Per DOF critically damped on m = diag(M_RB + M_A): ω = 0.85 rad/s (x, y, z), 5 rad/s (φ, θ, ψ)."""
    m, _, _ = vehicle_scales(context.vehicle)  # kg, kg·m²
    w = np.r_[[0.85] * 3, [5.0] * 3]  # rad/s
    return {"Kp": tuple(map(float, m * w**2)), "Kd": tuple(map(float, 2 * m * w))}


@njit(cache=True)
def pd_kernel(t, obs, J, params, state, cmd, internals):
    """PD.step on flat arrays: obs (uvdp_mj.control.controller.OBS_*: η, η̇, ν, y_ref, ẏ_ref, ÿ_ref), J (6×6),
    params = [Kp (6), Kd (6), W − B, W r_g − B r_b (3)] (PD.fast_kernel); state, internals: empty."""
    for j in range(6):  # τ = Jᵀ (Kp e + Kd ė)
        acc = 0.0
        for i in range(6):
            e = obs[18 + i] - obs[i]
            if i >= 3:
                e = (e + math.pi) % (2 * math.pi) - math.pi
            acc += J[i, j] * (params[i] * e + params[6 + i] * (obs[24 + i] - obs[6 + i]))
        cmd[j] = acc
    sp, cp, st, ct = math.sin(obs[3]), math.cos(obs[3]), math.sin(obs[4]), math.cos(obs[4])
    d, x, y, z = params[12], params[13], params[14], params[15]  # + g(η), Fossen eq. 4.6
    cmd[0] += d * st
    cmd[1] -= d * ct * sp
    cmd[2] -= d * ct * cp
    cmd[3] += z * ct * sp - y * ct * cp
    cmd[4] += z * st + x * ct * cp
    cmd[5] += -x * ct * sp - y * st


class PD(Controller):
    name = "pd"
    Params = PDParams
    presets = {"default": Preset("critically damped per DOF, gains from the vehicle", default)}

    def reset(self, vehicle, rng, control_period):
        self.Kp, self.Kd = np.array(self.params.Kp), np.array(self.params.Kd)
        W, B = vehicle.weight, vehicle.buoyancy  # N
        self.dW, self.m = W - B, W * np.asarray(vehicle.r_g) - B * np.asarray(vehicle.r_b)  # N, N·m

    def step(
        self, obs
    ):  # obs: uvdp_mj.control.controller.Observation (m, rad, s); returns τ (N, N·m)
        e = obs.y_ref - obs.eta
        e[3:] = (e[3:] + np.pi) % (2 * np.pi) - np.pi
        tau = obs.J.T @ (self.Kp * e + self.Kd * (obs.y_ref_dot - obs.eta_dot))
        phi, theta = obs.eta[3], obs.eta[4]
        sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        (x, y, z), d = self.m, self.dW  # g(η) of Fossen eq. 4.6
        g = [d * st, -d * ct * sp, -d * ct * cp, z * ct * sp - y * ct * cp, z * st + x * ct * cp,
             -x * ct * sp - y * st]  # fmt: skip
        return tau + np.array(g)

    def fast_kernel(self):  # the same law for the compiled loop: params as pd_kernel reads them
        params = np.concatenate([self.Kp, self.Kd, [self.dW], self.m])
        return FastKernel(KIND_PLUGIN, params, np.zeros(0), 6, {}, function=pd_kernel)
