"""A PD controller with restoring-force compensation, as a plug-in file (no packaging needed).

    e = y_ref − η (angles wrapped), ė = ẏ_ref − η̇,   τ = J(η)ᵀ (Kp e + Kd ė) + g(η)

g(η): weight and buoyancy of the nominal vehicle (Fossen eq. 4.6). Name it in a scenario as
name = "pd.py:PD" (relative to the scenario file), or --controllers examples/pd_controller/pd.py:PD.
"""

import math
from dataclasses import dataclass

import numpy as np

from controllers.common import vehicle_scales
from uvdp_mj.controller import Controller, Preset


@dataclass(frozen=True)
class PDParams:
    Kp: tuple[float, ...] = (1000.0,) * 3 + (10000.0,) * 3  # N/m (x, y, z), N·m/rad (φ, θ, ψ)
    Kd: tuple[float, ...] = (3000.0,) * 3 + (4000.0,) * 3  # N·s/m, N·m·s/rad


def default(context):
    """Per DOF critically damped on m = diag(M_RB + M_A): ω = 0.85 rad/s (x, y, z), 5 rad/s (φ, θ, ψ)."""
    m, _, _ = vehicle_scales(context.vehicle)  # kg, kg·m²
    w = np.r_[[0.85] * 3, [5.0] * 3]  # rad/s
    return {"Kp": tuple(map(float, m * w**2)), "Kd": tuple(map(float, 2 * m * w))}


class PD(Controller):
    name = "pd"
    Params = PDParams
    presets = {"default": Preset("critically damped per DOF, gains from the vehicle", default)}

    def reset(self, vehicle, rng, control_period):
        self.Kp, self.Kd = np.array(self.params.Kp), np.array(self.params.Kd)
        W, B = vehicle.weight, vehicle.buoyancy  # N
        self.dW, self.m = W - B, W * np.asarray(vehicle.r_g) - B * np.asarray(vehicle.r_b)  # N, N·m

    def step(self, obs):  # obs: uvdp_mj.controller.Observation (m, rad, s); returns τ (N, N·m)
        e = obs.y_ref - obs.eta
        e[3:] = (e[3:] + np.pi) % (2 * np.pi) - np.pi
        tau = obs.J.T @ (self.Kp * e + self.Kd * (obs.y_ref_dot - obs.eta_dot))
        phi, theta = obs.eta[3], obs.eta[4]
        sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        (x, y, z), d = self.m, self.dW  # g(η) of Fossen eq. 4.6
        g = [d * st, -d * ct * sp, -d * ct * cp, z * ct * sp - y * ct * cp, z * st + x * ct * cp,
             -x * ct * sp - y * st]  # fmt: skip
        return tau + np.array(g)
