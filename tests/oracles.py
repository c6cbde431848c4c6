"""Independent oracles for the tests: written from the textbooks, not from ``uvdp_mj``.

- ``Fossen``/``integrate``: Fossen's 6-DOF equations (Fossen 2021, the current model of ch. 10)
  integrated with scipy's DOP853 (rtol = atol = 1e-10), from the vehicle description's parameters;
- ``elastic_catenary``: Irvine's (1981) elastic catenary of a cable hanging in still water;
- ``quasi_static``: the static cable in a uniform current, by shooting on the cable ODE.

Tests import them (``from oracles import …``); ``uvdp_mj`` is used only for what it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

E_Z = np.array([0.0, 0.0, 1.0])


# -- the independent Fossen model (tests/test_physics.py, tests/test_loop.py) ----------------------------------------------------------------
def skew(a) -> np.ndarray:
    """S(a), S(a) b = a × b (Fossen 2021 eq. 2.10)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rot_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """R = R_z(ψ) R_y(θ) R_x(φ), body (FRD) → NED, as a product of the elementary rotations."""
    c, s = np.cos, np.sin
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return rz @ ry @ rx


def t_zyx(phi: float, theta: float) -> np.ndarray:
    """T(Θ): ω_body → Θ̇ (Fossen 2021 eq. 2.41)."""
    sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    return np.array([[1.0, sp * tt, cp * tt], [0.0, cp, -sp], [0.0, sp / ct, cp / ct]])


@dataclass(frozen=True)
class Fossen:
    """Fossen's parameters, from the vehicle description (the plant reads the same MJCF)."""

    m: float
    r_g: np.ndarray
    r_b: np.ndarray
    I_o: np.ndarray  # inertia about the body origin, I_g − m S(r_g)²
    M: np.ndarray  # M_RB + M_A
    M_A: np.ndarray
    D_l: np.ndarray
    D_q: np.ndarray
    W: float
    B: float

    @classmethod
    def of(cls, desc, buoyancy_scale: float = 1.0) -> Fossen:
        S = skew(desc.r_g)
        I_o = desc.inertia - desc.mass * S @ S
        # the description's M_RB is eq. 3.44 with these m, r_g, I_o
        np.testing.assert_allclose(desc.M_RB[3:, 3:], I_o, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(desc.M_RB[3:, :3], desc.mass * S, rtol=1e-12, atol=1e-9)
        return cls(
            m=desc.mass,
            r_g=np.array(desc.r_g),
            r_b=np.array(desc.r_b),
            I_o=I_o,
            M=desc.M_RB + desc.M_A,
            M_A=np.array(desc.M_A),
            D_l=np.array(desc.D_l),
            D_q=np.array(desc.D_q),
            W=desc.mass * desc.g,
            B=desc.rho * desc.g * desc.volume * buoyancy_scale,
        )

    def c_rb(self, nu: np.ndarray) -> np.ndarray:
        """C_RB(ν), Fossen 2021 eq. 3.60 (independent of the linear velocity ν₁)."""
        m, Sg, S2 = self.m, skew(self.r_g), skew(nu[3:])
        return np.block([[m * S2, -m * S2 @ Sg], [m * Sg @ S2, -skew(self.I_o @ nu[3:])]])

    def c_a(self, nu_r: np.ndarray) -> np.ndarray:
        """C_A(ν_r), Fossen 2021 eq. 6.43 (full symmetric M_A)."""
        a = self.M_A[:3] @ nu_r
        b = self.M_A[3:] @ nu_r
        return np.block([[np.zeros((3, 3)), -skew(a)], [-skew(a), -skew(b)]])

    def g(self, R: np.ndarray) -> np.ndarray:
        """g(η): minus the wrench of W at r_g and B at r_b (Fossen eq. 4.6, vector r_g, r_b)."""
        ez_b = R.T @ E_Z
        f_w = self.W * ez_b
        f_b = -self.B * ez_b
        return -np.concatenate([f_w + f_b, np.cross(self.r_g, f_w) + np.cross(self.r_b, f_b)])

    def nu_dot(self, R, nu, tau, v_current) -> np.ndarray:
        vc_b = R.T @ v_current
        nu_r = nu - np.concatenate([vc_b, np.zeros(3)])
        nuc_dot = np.concatenate([-np.cross(nu[3:], vc_b), np.zeros(3)])
        damping = (self.D_l + self.D_q * np.abs(nu_r)) * nu_r
        rhs = (
            tau
            - self.c_rb(nu) @ nu
            - self.c_a(nu_r) @ nu_r
            - damping
            - self.g(R)
            + self.M_A @ nuc_dot
        )
        return np.linalg.solve(self.M, rhs)

    def rhs(self, x, tau, v_current) -> np.ndarray:
        """ẋ for x = [p, Θ, ν]: ṗ = R ν₁, Θ̇ = T(Θ) ν₂, ν̇ from the kinetics."""
        phi, theta, psi = x[3:6]
        R = rot_zyx(phi, theta, psi)
        nu = x[6:]
        return np.concatenate(
            [R @ nu[:3], t_zyx(phi, theta) @ nu[3:], self.nu_dot(R, nu, tau, v_current)]
        )


def integrate(
    model: Fossen,
    x0,
    schedule,
    t_eval,
    *,
    v_current=(0.0, 0.0, 0.0),
    dist_amp=None,
    dist_omega=0.0,
):
    """x(t_eval) (rows) with τ = the schedule row held from its time on + amplitude·sin(ωt)."""
    sched = np.asarray(schedule, float)
    t_eval = np.asarray(t_eval, float)
    vc = np.asarray(v_current, float)
    amp = np.zeros(6) if dist_amp is None else np.asarray(dist_amp, float)
    t_end = t_eval[-1]
    breaks = [0.0] + [t for t in sched[:, 0] if 0.0 < t < t_end] + [t_end]
    out = np.empty((t_eval.size, 12))
    x = np.asarray(x0, float)
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        rows = np.nonzero(sched[:, 0] <= a + 1e-12)[0]
        tau0 = sched[rows[-1], 1:] if rows.size else np.zeros(6)
        sel = np.nonzero((t_eval >= a - 1e-9) & (t_eval < b - 1e-9))[0]
        ts = np.append(t_eval[sel], b)

        def f(t, x, tau0=tau0):
            return model.rhs(x, tau0 + amp * np.sin(dist_omega * t), vc)

        sol = solve_ivp(f, (a, b), x, method="DOP853", t_eval=ts, rtol=1e-10, atol=1e-10)
        assert sol.success, sol.message
        out[sel] = sol.y[:, :-1].T
        x = sol.y[:, -1]
    out[-1] = x
    return out


# -- the tether at rest and in a uniform current (tests/test_tether*.py) -----------------------
def elastic_catenary(L, w, EA, anchor, attach):
    """Irvine's elastic catenary (NED, z down) from anchor (s = 0) to attach (s = L), in the vertical
    plane through them. Returns (x(s), z(s) callables in that plane, (H, V0)): the force the
    cable beyond s applies on [0, s] is (H, V0 − w s) (horizontal along the chord, vertical down)."""
    d = np.asarray(attach) - np.asarray(anchor)
    X = math.hypot(d[0], d[1])
    Z = d[2]

    def xs(s, H, V0):
        return H * s / EA + H / w * (np.arcsinh(V0 / H) - np.arcsinh((V0 - w * s) / H))

    def zs(s, H, V0):
        return (V0 * s - w * s * s / 2) / EA + (np.hypot(H, V0) - np.hypot(H, V0 - w * s)) / w

    def res(u):
        H, V0 = u
        return [xs(L, H, V0) - X, zs(L, H, V0) - Z]

    # H < 0 solves the equations too (the mirrored cable, up to the tiny H s/EA term): keep H > 0
    for guess in ([w * L / 4, w * L / 2], [w * L / 10, w * L / 2], [w * L, w * L]):
        H, V0 = fsolve(res, guess, xtol=1e-14)
        if H > 0 and np.max(np.abs(res([H, V0]))) < 1e-9:
            break
    assert H > 0 and np.max(np.abs(res([H, V0]))) < 1e-9, (H, V0, res([H, V0]))
    return (lambda s: xs(s, H, V0)), (lambda s: zs(s, H, V0)), (H, V0)


def quasi_static(L, w, EA, rho, d, cn, ct, U, anchor, attach):
    """The static cable in a uniform current U (NED): along the unstretched arc length s,
    dF/ds = −[w e_z + (1 + T/EA) ½ρd (C_n|U_n|U_n + C_t|U_t|U_t)],  dp/ds = (1 + T/EA) F/T,
    with F the force the cable beyond s applies on [0, s] (T = |F|); F(0) shot so that
    p(L) = attach. Returns (F(0), F(L), p along s)."""
    U = np.asarray(U, float)

    def rhs(_s, y):
        F = y[3:]
        Tn = np.linalg.norm(F)
        t = F / Tn
        st = 1.0 + Tn / EA
        ut = U @ t
        Un = U - ut * t
        drag = 0.5 * rho * d * (cn * np.linalg.norm(Un) * Un + ct * abs(ut) * ut * t)
        return np.concatenate([st * t, -(w * np.array([0.0, 0.0, 1.0]) + st * drag)])

    def shoot(F0):
        sol = solve_ivp(
            rhs, (0.0, L), np.concatenate([anchor, F0]), rtol=1e-11, atol=1e-11, dense_output=True
        )
        return sol

    def res(F0):
        return shoot(F0).y[:3, -1] - attach

    F0 = fsolve(res, [w * L / 2, 0.0, w * L / 2], xtol=1e-12)
    assert np.max(np.abs(res(F0))) < 1e-7
    sol = shoot(F0)
    return F0, sol.y[3:, -1], sol
