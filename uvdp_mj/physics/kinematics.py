"""Fossen's kinematics in NED/FRD with ZYX Euler angles (Fossen 2021, ch. 2).

η = [x, y, z, φ, θ, ψ] (earth-fixed NED pose), ν = [u, v, w, p, q, r] (body-fixed FRD velocity),
η̇ = J(η) ν (Fossen 2021 eq. 2.40). MuJoCo's free joint stores the position, the quaternion
(w, x, y, z) body→world, the linear velocity in the *world* frame and the angular velocity in the
*body* frame, so ν[:3] = Rᵀ qvel[:3] and ν[3:] = qvel[3:].

The functions are numba-compiled (cached on disk) so the closed-loop kernel can call them; they are
ordinary callables from Python too (``wrap_angles``, for arrays, is plain NumPy).
"""

import math

import numpy as np
from numba import njit

#: the six DOF of η, in order (positions m, attitudes rad in the code, deg in files and outputs)
DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """wrap_angle for arrays: to (−π, π] (the same formula, vectorised)."""
    return a - 2.0 * math.pi * np.ceil((a - math.pi) / (2.0 * math.pi))


@njit(cache=True)
def wrap_angle(a):
    """Wrap an angle (rad) to (−π, π]."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


@njit(cache=True)
def skew(a):
    """S(a): the skew-symmetric matrix with S(a) b = a × b (Fossen 2021 eq. 2.10)."""
    S = np.zeros((3, 3))
    S[0, 1] = -a[2]
    S[0, 2] = a[1]
    S[1, 0] = a[2]
    S[1, 2] = -a[0]
    S[2, 0] = -a[1]
    S[2, 1] = a[0]
    return S


@njit(cache=True)
def rzyx(phi, theta, psi):
    """R(Θ) = R_z(ψ) R_y(θ) R_x(φ): body (FRD) → NED rotation (Fossen 2021 eq. 2.31)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    R = np.empty((3, 3))
    R[0, 0] = cpsi * cth
    R[0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[0, 2] = spsi * sphi + cpsi * cphi * sth
    R[1, 0] = spsi * cth
    R[1, 1] = cpsi * cphi + sphi * sth * spsi
    R[1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[2, 0] = -sth
    R[2, 1] = cth * sphi
    R[2, 2] = cth * cphi
    return R


@njit(cache=True)
def tzyx(phi, theta):
    """T(Θ): body angular velocity → Euler-angle rates (Fossen 2021 eq. 2.41); singular at θ = ±90°."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    T = np.empty((3, 3))
    T[0, 0] = 1.0
    T[0, 1] = sphi * sth / cth
    T[0, 2] = cphi * sth / cth
    T[1, 0] = 0.0
    T[1, 1] = cphi
    T[1, 2] = -sphi
    T[2, 0] = 0.0
    T[2, 1] = sphi / cth
    T[2, 2] = cphi / cth
    return T


@njit(cache=True)
def jacobian(eta):
    """J(η) = diag(R(Θ), T(Θ)) so that η̇ = J(η) ν (Fossen 2021 eq. 2.40)."""
    J = np.zeros((6, 6))
    R = rzyx(eta[3], eta[4], eta[5])
    T = tzyx(eta[3], eta[4])
    for i in range(3):  # element copies: a slice assignment compiles numba's shape-error
        for j in range(3):  # message formatting (≈ 4 s of the first run's compile)
            J[i, j] = R[i, j]
            J[3 + i, 3 + j] = T[i, j]
    return J


@njit(cache=True)
def rotation_from_quat(q):
    """Rotation matrix body → world from a MuJoCo quaternion (w, x, y, z); normalises q."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


@njit(cache=True)
def euler_from_rotation(R):
    """ZYX Euler angles (φ, θ, ψ) of R = R_z(ψ)R_y(θ)R_x(φ) (Fossen 2021 eq. 2.68)."""
    phi = math.atan2(R[2, 1], R[2, 2])
    s = -R[2, 0]
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    theta = math.asin(s)
    psi = math.atan2(R[1, 0], R[0, 0])
    return phi, theta, psi


@njit(cache=True)
def quat_from_euler(phi, theta, psi):
    """MuJoCo quaternion (w, x, y, z) of the ZYX Euler angles (φ, θ, ψ) (Fossen 2021 eq. 2.84)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    q = np.empty(4)
    q[0] = cr * cp * cy + sr * sp * sy
    q[1] = sr * cp * cy - cr * sp * sy
    q[2] = cr * sp * cy + sr * cp * sy
    q[3] = cr * cp * sy - sr * sp * cy
    return q
