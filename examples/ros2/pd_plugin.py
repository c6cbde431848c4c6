"""The PD law of ``pd_node.py`` as an in-process plug-in (``pd_plugin.py:PDStationKeeping``), in
the testbed's frames (world NED, body FRD): the reference a ROS node cannot beat on speed, and
the twin of the node in tests/test_ros2.py (the same trajectory within float rounding).

    f_w = −Kp_p (p − p_r) − Kd_p (η̇[:3] − ẏ_ref[:3]) + [0, 0, net_buoyancy]      (NED: z down)
    f_b = Rᵀ f_w
    m_b = −Kp_a log(R_rᵀ R) − Kd_a (ν[3:] − Rᵀ ω_r),   ω_r = R_r T(Θ_r)⁻¹ Θ̇_r

The node computes the same in ENU/FLU: the maps between the conventions are rotations, so f_b,
m_b and log(R_rᵀR) map as body vectors and the horizontal gains must be equal.
"""

import math
from dataclasses import dataclass

import numpy as np

from uvdp_mj.control.controller import Controller
from uvdp_mj.interfaces.ros_frames import euler_rates_matrix_inv, rot_zyx


@dataclass(frozen=True)
class PDParams:
    kp: tuple[float, ...] = (2000.0, 2000.0, 2000.0, 8000.0, 8000.0, 8000.0)  # N/m, N·m/rad
    kd: tuple[float, ...] = (4000.0, 4000.0, 4000.0, 6000.0, 6000.0, 6000.0)  # N·s/m, N·m·s/rad
    net_buoyancy: float = 0.0  # N: buoyancy − weight (pushed down when positive)


def rotation_log(R):
    """The rotation vector (axis · angle, rad) of R through its quaternion (w ≥ 0; < 180°)."""
    w = 0.5 * math.sqrt(max(1e-18, 1.0 + R[0, 0] + R[1, 1] + R[2, 2]))
    u = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4.0 * w)
    s = float(np.linalg.norm(u))
    if s < 1e-12:
        return 2.0 * u
    return u * (2.0 * math.atan2(s, w) / s)


class PDStationKeeping(Controller):
    name = "pd_station_keeping"
    Params = PDParams

    def reset(self, vehicle, rng, control_period):
        self.kp, self.kd = np.array(self.params.kp), np.array(self.params.kd)

    def step(self, obs):
        eta, y, yd = obs.eta, obs.y_ref, obs.y_ref_dot
        R, Rr = rot_zyx(*eta[3:]), rot_zyx(*y[3:])
        w_r = Rr @ (euler_rates_matrix_inv(y[3], y[4]) @ yd[3:])
        f_w = -self.kp[:3] * (eta[:3] - y[:3]) - self.kd[:3] * (R @ obs.nu[:3] - yd[:3])
        f_w[2] += self.params.net_buoyancy
        m_b = -self.kp[3:] * rotation_log(Rr.T @ R) - self.kd[3:] * (obs.nu[3:] - R.T @ w_r)
        return np.r_[R.T @ f_w, m_b]
