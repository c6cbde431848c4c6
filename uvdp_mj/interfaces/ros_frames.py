"""Frame conventions between the testbed (world NED, body FRD; Fossen) and ROS (REP 103/105).

Pure numpy, no ROS import: the ROS 2 bridge (``ros2_bridge``), the bag writer (``rosbag``) and
their tests share it.

``frames = "ros"`` (the default, REP 103/105): world ENU, frame id ``map`` (x east, y north,
z up); body FLU, frame id ``base_link`` (x forward, y left, z up). With
``T = [[0, 1, 0], [1, 0, 0], [0, 0, −1]]`` (NED → ENU, a rotation of 180° about (1, 1, 0)/√2) and
``B = diag(1, −1, −1)`` (FRD → FLU, 180° about x):

    p_ENU = T p_NED,   R_ENU←FLU = T R_NED←FRD(φ, θ, ψ) B,   v_FLU = B v_FRD,   τ_FRD = B τ_FLU

so heading ψ (NED, from north, clockwise) is the ENU yaw π/2 − ψ, pitch θ (nose up) is −pitch
about the left axis, roll is the same. ``frames = "ned"``: world NED (``map_ned``), body FRD
(``base_link_frd``); every conversion is the identity. Quaternions are (x, y, z, w) as in
``geometry_msgs/Quaternion``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FRAMES = ("ros", "ned")
_T = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # NED → ENU (T = Tᵀ = T⁻¹)
_B = np.diag([1.0, -1.0, -1.0])  # FRD → FLU (B = Bᵀ = B⁻¹)
_I3 = np.eye(3)


@dataclass(frozen=True)
class Frames:
    """One convention: the world and body frame ids and the two axis maps (world W, body B)."""

    name: str
    world: str
    body: str
    W: np.ndarray  # world vector: testbed NED → this convention
    Bm: np.ndarray  # body vector: testbed FRD → this convention

    def sensor(self, name: str) -> str:
        """The frame id of a sensor's own frame (its mounting in the body; no tf is published)."""
        return f"{name}_link" if self.name == "ros" else f"{name}_frd"


def frames(name: str) -> Frames:
    """``"ros"`` (map / base_link, ENU / FLU) or ``"ned"`` (map_ned / base_link_frd)."""
    if name == "ros":
        return Frames("ros", "map", "base_link", _T, _B)
    if name == "ned":
        return Frames("ned", "map_ned", "base_link_frd", _I3, _I3)
    raise ValueError(f"frames: {name!r} is not one of {', '.join(FRAMES)}")


def rot_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = R_z(ψ) R_y(θ) R_x(φ) (body → world, Fossen 2021 eq. 2.31)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))  # fmt: skip
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """(x, y, z, w), w ≥ 0, of a rotation matrix (Shepperd's method: the largest pivot)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    d = (tr, R[0, 0], R[1, 1], R[2, 2])
    i = int(np.argmax(d))
    if i == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    elif i == 1:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [s / 4, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif i == 2:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, s / 4, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, s / 4, (R[1, 0] - R[0, 1]) / s]
    q = np.array(q)
    return -q if q[3] < 0 else q


def matrix_from_quat(q) -> np.ndarray:
    """The rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_zyx(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (φ, θ, ψ) of a rotation matrix (Fossen 2021 eq. 2.68), rad."""
    return np.array(
        [
            math.atan2(R[2, 1], R[2, 2]),
            math.asin(max(-1.0, min(1.0, -R[2, 0]))),
            math.atan2(R[1, 0], R[0, 0]),
        ]
    )


def euler_rates_matrix_inv(phi: float, theta: float) -> np.ndarray:
    """T(Θ)⁻¹: ω_body = T⁻¹ Θ̇ (Fossen 2021 eq. 2.41, inverted)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])


def quat_zyx(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R_z(ψ) R_y(θ) R_x(φ) (closed form of q_z ⊗ q_y ⊗ q_x)."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (sf * ct * cp - cf * st * sp, cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp, cf * ct * cp + sf * st * sp)  # fmt: skip


def _qmul(a, b) -> tuple[float, float, float, float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)  # fmt: skip


_Q_T = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)  # the quaternion of T (NED → ENU)
_Q_B = (1.0, 0.0, 0.0, 0.0)  # of B (FRD → FLU)


def pose(eta, fr: Frames) -> tuple[tuple, tuple]:
    """η = [x, y, z, φ, θ, ψ] (NED, m, rad) → (position (3, m), quaternion (x, y, z, w), w ≥ 0)
    in ``fr``: q_T ⊗ q(φ, θ, ψ) ⊗ q_B for "ros" (the quaternion of T R B); scalars, as the
    bridge publishes them every step."""
    x, y, z, phi, theta, psi = (float(v) for v in eta[:6])
    q = quat_zyx(phi, theta, psi)
    if fr.name == "ros":
        p = (y, x, -z)
        q = _qmul(_qmul(_Q_T, q), _Q_B)
    else:
        p = (x, y, z)
    if q[3] < 0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return p, q


def eta_from_pose(position, quat, fr: Frames) -> np.ndarray:
    """The inverse of ``pose``: η (NED, m, rad; ψ in (−π, π])."""
    R = fr.W @ matrix_from_quat(quat) @ fr.Bm  # W, Bm are their own inverses
    return np.r_[fr.W @ np.asarray(position, float), euler_zyx(R)]


def body_twist(nu, fr: Frames) -> tuple[tuple, tuple]:
    """ν = [u, v, w, p, q, r] (FRD) → (linear, angular) in the body frame of ``fr``."""
    u, v, w, p, q, r = (float(x) for x in nu[:6])
    if fr.name == "ros":
        return (u, -v, -w), (p, -q, -r)
    return (u, v, w), (p, q, r)


def reference_twist(y_ref, y_ref_dot, fr: Frames) -> tuple[np.ndarray, np.ndarray]:
    """The reference's velocity in the *world* frame of ``fr`` (the reference Odometry's
    child_frame_id is the world frame): linear ẏ_ref[:3] and the angular velocity
    ω_world = R(Θ_ref) T(Θ_ref)⁻¹ Θ̇_ref."""
    y, yd = np.asarray(y_ref, float), np.asarray(y_ref_dot, float)
    w_body = euler_rates_matrix_inv(y[3], y[4]) @ yd[3:]
    w_world = rot_zyx(y[3], y[4], y[5]) @ w_body
    return fr.W @ yd[:3], fr.W @ w_world


def wrench_to_frd(force, torque, fr: Frames) -> np.ndarray:
    """A body wrench in ``fr``'s body frame → τ = [X, Y, Z, K, M, N] (FRD, N, N·m)."""
    return np.r_[fr.Bm @ np.asarray(force, float), fr.Bm @ np.asarray(torque, float)]


def world_vector(v, fr: Frames) -> np.ndarray:
    """A world vector (NED) in ``fr``'s world frame."""
    return fr.W @ np.asarray(v, float)


def body_vector(v, fr: Frames) -> np.ndarray:
    """A body (or sensor) frame vector (FRD convention) in ``fr``'s convention."""
    return fr.Bm @ np.asarray(v, float)


def pose_covariance(std6, fr: Frames) -> np.ndarray:
    """The 6×6 row-major covariance (36) of a pose from the 1σ of η (x, y, z m; φ, θ, ψ rad):
    diagonal, the position axes permuted like the world axes (ENU: σ_x ↔ σ_y), the rotation
    variances those of roll, pitch and heading (exact for small angles)."""
    s = np.asarray(std6, float)
    var = np.r_[np.abs(fr.W) @ s[:3] ** 2, s[3:] ** 2]
    return np.diag(var).ravel()


def twist_covariance(std6) -> np.ndarray:
    """The 6×6 row-major covariance (36) of a body twist from the 1σ of ν (diagonal; a sign
    change of an axis leaves a variance unchanged)."""
    return np.diag(np.asarray(std6, float) ** 2).ravel()


def stamp(t: float) -> tuple[int, int]:
    """Simulated time t (s, ≥ 0) → (sec, nanosec) of ``builtin_interfaces/Time``."""
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def stamp_seconds(sec: int, nanosec: int) -> float:
    return sec + nanosec * 1e-9
