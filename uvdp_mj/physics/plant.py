"""The plant around MuJoCo's rigid body: Fossen's hydrodynamics, thrusters and dead-zones.

MuJoCo integrates the rigid body (M_RB, C_RB and the weight W at r_g). Each physics step, between
``mj_step1`` and ``mj_step2``, this module adds the rest of Fossen's model (Fossen 2021, eq. 10.4,
the current model):

    M_RB ν̇ + C_RB(ν)ν + M_A ν̇_r + C_A(ν_r)ν_r + D(ν_r)ν_r + g(η) = τ + τ_dist,   ν_r = ν − ν_c

as a generalized force ``qfrc_applied``. Added mass is exact for any attitude: the acceleration ν̇
is solved with (M_RB + M_A) *before* MuJoCo's step, and the force −M_A(ν̇ − ν̇_c) that makes
MuJoCo's M_RB produce that same ν̇ is applied (DESIGN.md §3: a lagged −M_A·a_prev is unstable,
a world-frame armature is wrong once the vehicle yaws). MuJoCo's own rigid-body bias
(``qfrc_bias`` = Coriolis + weight, from ``mj_step1``) is used for C_RB ν + g_W, so the two
descriptions of the rigid body cannot disagree.

Free-joint coordinates (P = diag(R, I)): qvel = P·(ν₁, ν₂) up to ν₁ = Rᵀv, generalized force
Q = P·τ_body, qacc = P·(ν̇ + [ω × ν₁; 0]), and MuJoCo's M = P M_RB Pᵀ. Hence the body-frame bias
b = Pᵀ qfrc_bias + M_RB [ω × ν₁; 0] = C_RB(ν)ν + g_W(η).

For a current constant in NED, ν_c = [Rᵀv_c, 0] and ν̇_c = [−ω × Rᵀv_c, 0].

Waves and a time-varying current (``hydro_qfrc_fluid``; ``uvdp_mj.physics.ocean`` gives the kinematics).
The fluid velocity at the vehicle origin v_f = v_c + v_w (NED; v_w the linear Airy particle
velocity) and the fluid's local acceleration a_f (NED; ∂v_w/∂t, plus ∂v_c/∂t = 0 for the current,
whose Gauss–Markov step is a slow random walk) enter Fossen's model in the form of Fossen 2021
§10.1 (eq. 10.4, the relative-velocity model), extended by the Froude–Krylov force of an
accelerating flow (Faltinsen 1990, "Sea loads on ships and offshore structures", §3.3 and ch. 7:
the pressure gradient of the undisturbed flow on a body small against the wave length):

    ν_c  = [Rᵀ v_f ; 0]                    (relative velocity ν_r = ν − ν_c in D(ν_r) and C_A(ν_r))
    ν̇_c  = [Rᵀ a_f − ω × Rᵀ v_f ; 0]       (the body-frame derivative of ν_c; enters −M_A(ν̇ − ν̇_c))
    τ_FK = [ρ∇ Rᵀ a_f ; r_b × ρ∇ Rᵀ a_f]   (the displaced mass ρ∇ = B/g, at the centre of buoyancy)

The flow is evaluated at the body origin only (the long-wave approximation: the vehicle is small
against the wave length, so the field is uniform over the hull; diffraction and the wave-frequency
radiation damping are left out) and the convective term (v·∇)v of the fluid acceleration is second
order in the wave steepness (linear theory). A neutrally buoyant body with r_b = r_g and m = ρ∇
therefore moves with the fluid: (M_RB + M_A)(ν̇ − ν̇_c) = 0 (tests/test_ocean_loop.py).
"""

import numpy as np
from numba import njit

from uvdp_mj.physics.kinematics import euler_from_rotation, rotation_from_quat, tzyx, wrap_angle


@njit(cache=True)
def cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def kirchhoff_coriolis(M, nu, out):
    """C(ν)ν for a symmetric 6×6 inertia M (Fossen 2021 eq. 6.43 form; parametrisation-free).

    With a = M₁₁ν₁ + M₁₂ν₂ and b = M₂₁ν₁ + M₂₂ν₂:  C(ν)ν = [ν₂ × a ; ν₁ × a + ν₂ × b].
    """
    a = np.empty(3)
    b = np.empty(3)
    for i in range(3):
        sa = 0.0
        sb = 0.0
        for j in range(6):
            sa += M[i, j] * nu[j]
            sb += M[3 + i, j] * nu[j]
        a[i] = sa
        b[i] = sb
    t1 = np.empty(3)
    t2 = np.empty(3)
    t3 = np.empty(3)
    cross(nu[3:], a, t1)
    cross(nu[:3], a, t2)
    cross(nu[3:], b, t3)
    for i in range(3):
        out[i] = t1[i]
        out[3 + i] = t2[i] + t3[i]


@njit(cache=True)
def body_state(qpos, qvel, qpos_adr, qvel_adr, psi_prev, R, eta, nu, eta_dot):
    """R, η (ψ continuous: unwrapped against psi_prev), ν and η̇ = J(η)ν from MuJoCo's free joint."""
    Rq = rotation_from_quat(qpos[qpos_adr + 3 : qpos_adr + 7])
    for i in range(3):
        for j in range(3):
            R[i, j] = Rq[i, j]
    phi, theta, psi = euler_from_rotation(R)
    psi = psi_prev + wrap_angle(psi - psi_prev)
    for i in range(3):
        eta[i] = qpos[qpos_adr + i]
    eta[3] = phi
    eta[4] = theta
    eta[5] = psi
    for i in range(3):
        s = 0.0
        for j in range(3):
            s += R[j, i] * qvel[qvel_adr + j]  # ν₁ = Rᵀ v_world
        nu[i] = s
        nu[3 + i] = qvel[qvel_adr + 3 + i]
    T = tzyx(phi, theta)
    for i in range(3):
        eta_dot[i] = qvel[qvel_adr + i]  # ṗ = R ν₁ = v_world
        s = 0.0
        for j in range(3):
            s += T[i, j] * nu[3 + j]
        eta_dot[3 + i] = s


#: a_f = 0 for hydro_qfrc (a numba global: a compile-time constant, no allocation per call)
_NO_FLUID_ACCELERATION = np.zeros(3)


@njit(cache=True)
def hydro_qfrc(
    R,
    nu,
    qfrc_bias,
    qvel_adr,
    tau_thr,
    tau_dist,
    M_RB,
    M_A,
    M_inv,
    D_l,
    D_q,
    r_b,
    buoyancy,
    v_current,
    qfrc_out,
    nu_dot_out,
):
    """Fill qfrc_out (6, MuJoCo free-joint coordinates) with Fossen's hydrodynamics + τ_dist.

    tau_thr is the body wrench the actuators will apply in this step (TAM·u); nu_dot_out receives
    the Fossen acceleration ν̇ that MuJoCo will then reproduce. A constant current v_current (NED):
    :func:`hydro_qfrc_fluid` with no fluid acceleration (bit-identical to it).
    """
    hydro_qfrc_fluid(
        R, nu, qfrc_bias, qvel_adr, tau_thr, tau_dist, M_RB, M_A, M_inv, D_l, D_q, r_b,
        buoyancy, v_current, _NO_FLUID_ACCELERATION, 0.0, qfrc_out, nu_dot_out,
    )  # fmt: skip


@njit(cache=True, inline="always")
def hydro_qfrc_fluid(
    R,
    nu,
    qfrc_bias,
    qvel_adr,
    tau_thr,
    tau_dist,
    M_RB,
    M_A,
    M_inv,
    D_l,
    D_q,
    r_b,
    buoyancy,
    v_fluid,
    a_fluid,
    fk_mass,
    qfrc_out,
    nu_dot_out,
):
    """:func:`hydro_qfrc` in a moving fluid (module docstring: Fossen 2021 §10.1 + Froude–Krylov).

    v_fluid (3, NED, m/s): current + wave particle velocity at the body origin; a_fluid (3, NED,
    m/s²): the fluid's local acceleration there; fk_mass (kg): the displaced mass ρ∇ of the
    Froude–Krylov force (0 turns it off). With a_fluid = 0 the result is bit-identical to the
    constant-current model (every added term is an exact 0).
    """
    # fluid (ν_c, ν̇_c) in the body frame: ν_c = [Rᵀv_f; 0], ν̇_c = [Rᵀa_f − ω × Rᵀv_f; 0]
    # (no new arrays: Rᵀa_f is kept in nuc_dot[3:] until the Froude–Krylov force has used it)
    vc_b = np.empty(3)
    nuc_dot = np.zeros(6)
    for i in range(3):
        vc_b[i] = R[0, i] * v_fluid[0] + R[1, i] * v_fluid[1] + R[2, i] * v_fluid[2]
        nuc_dot[3 + i] = R[0, i] * a_fluid[0] + R[1, i] * a_fluid[1] + R[2, i] * a_fluid[2]
    nu_r = nu.copy()
    for i in range(3):
        nu_r[i] -= vc_b[i]
    tmp = np.empty(3)
    cross(nu[3:], vc_b, tmp)
    for i in range(3):
        nuc_dot[i] = nuc_dot[3 + i] - tmp[i]
    # Froude–Krylov: τ_FK = [ρ∇ Rᵀa_f ; r_b × ρ∇ Rᵀa_f] (Faltinsen 1990)
    f0 = fk_mass * nuc_dot[3]
    f1 = fk_mass * nuc_dot[4]
    f2 = fk_mass * nuc_dot[5]
    for i in range(3, 6):
        nuc_dot[i] = 0.0  # ν̇_c has no angular part
    # rigid-body bias from MuJoCo: b = Pᵀ qfrc_bias + M_RB [ω × ν₁; 0]
    w_x_v = np.empty(3)
    cross(nu[3:], nu[:3], w_x_v)
    b = np.empty(6)
    for i in range(3):
        b[i] = (
            R[0, i] * qfrc_bias[qvel_adr]
            + R[1, i] * qfrc_bias[qvel_adr + 1]
            + R[2, i] * qfrc_bias[qvel_adr + 2]
        )
        b[3 + i] = qfrc_bias[qvel_adr + 3 + i]
    for i in range(6):
        s = 0.0
        for j in range(3):
            s += M_RB[i, j] * w_x_v[j]
        b[i] += s
    # added-mass Coriolis and damping on the relative velocity
    ca = np.empty(6)
    kirchhoff_coriolis(M_A, nu_r, ca)
    # buoyancy B at r_b, upward (−z in NED): f_B = −B Rᵀ e_z
    fb = np.empty(3)
    for i in range(3):
        fb[i] = -buoyancy * R[2, i]
    mb = np.empty(3)
    cross(r_b, fb, mb)
    # τ_h without the added-inertia term
    tau_h = np.empty(6)
    for i in range(6):
        tau_h[i] = tau_dist[i] - ca[i] - (D_l[i] + D_q[i] * abs(nu_r[i])) * nu_r[i]
    tau_h[0] += fb[0] + f0
    tau_h[1] += fb[1] + f1
    tau_h[2] += fb[2] + f2
    tau_h[3] += mb[0] + (r_b[1] * f2 - r_b[2] * f1)
    tau_h[4] += mb[1] + (r_b[2] * f0 - r_b[0] * f2)
    tau_h[5] += mb[2] + (r_b[0] * f1 - r_b[1] * f0)
    # (M_RB + M_A) ν̇ = τ_thr + τ_h − b + M_A ν̇_c
    rhs = np.empty(6)
    for i in range(6):
        s = tau_thr[i] + tau_h[i] - b[i]
        for j in range(6):
            s += M_A[i, j] * nuc_dot[j]
        rhs[i] = s
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += M_inv[i, j] * rhs[j]
        nu_dot_out[i] = s
    # the added-inertia force −M_A (ν̇ − ν̇_c)
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += M_A[i, j] * (nu_dot_out[j] - nuc_dot[j])
        tau_h[i] -= s
    # Q = P τ_h
    for i in range(3):
        qfrc_out[qvel_adr + i] = R[i, 0] * tau_h[0] + R[i, 1] * tau_h[1] + R[i, 2] * tau_h[2]
        qfrc_out[qvel_adr + 3 + i] = tau_h[3 + i]


@njit(cache=True)
def deadzone(x, lower, upper):
    """Eq. (26): x − d₋ below d₋, 0 inside [d₋, d₊), x − d₊ from d₊ on."""
    if x < lower:
        return x - lower
    if x < upper:
        return 0.0
    return x - upper


# fault kinds (plant.faults)
FAULT_OFF = 0
FAULT_STUCK = 1
FAULT_EFFICIENCY = 2


@njit(cache=True)
def thruster_update(
    u_cmd, dz_lo, dz_hi, u_min, u_max, lag_alpha, fault_kind, fault_value, u_motor, u_out
):
    """One physics step of the thrusters: dead-zone (eq. 26) → saturation → first-order lag → fault.

    u_motor is the lag state (the force the healthy motor would deliver), u_out the delivered
    force. lag_alpha = 1 − exp(−h/T) (1 = no lag). fault_kind < 0: healthy; FAULT_OFF delivers 0,
    FAULT_STUCK delivers fault_value, FAULT_EFFICIENCY delivers fault_value·u_motor.
    """
    for j in range(u_cmd.shape[0]):
        v = deadzone(u_cmd[j], dz_lo[j], dz_hi[j])
        v = min(max(v, u_min[j]), u_max[j])
        u_motor[j] += lag_alpha[j] * (v - u_motor[j])
        k = fault_kind[j]
        if k == FAULT_OFF:
            u_motor[j] = 0.0
            u_out[j] = 0.0
        elif k == FAULT_STUCK:
            u_motor[j] = fault_value[j]
            u_out[j] = fault_value[j]
        elif k == FAULT_EFFICIENCY:
            u_out[j] = fault_value[j] * u_motor[j]
        else:
            u_out[j] = u_motor[j]


@njit(cache=True)
def wrench_of(tam, u, out):
    """τ = TAM·u (body frame)."""
    for i in range(6):
        s = 0.0
        for j in range(u.shape[0]):
            s += tam[i, j] * u[j]
        out[i] = s


# -- the sea's bounds: the free surface at z = 0 (NED) and the seabed ----------------------------
#: columns per side of the hull's box in submerged_buoyancy (HULL_COLUMNS² vertical columns)
HULL_COLUMNS = 8


@njit(cache=True)
def hull_extent(R, z, hull):
    """(z_top, z_bottom): the world z (NED, m) of the highest and the lowest point of the hull's
    box (hull = [centre (3), half sizes (3)], body frame) for the body at depth z with R."""
    c = z + R[2, 0] * hull[0] + R[2, 1] * hull[1] + R[2, 2] * hull[2]
    e = abs(R[2, 0]) * hull[3] + abs(R[2, 1]) * hull[4] + abs(R[2, 2]) * hull[5]
    return c - e, c + e


@njit(cache=True)
def submerged_buoyancy(R, z, hull, r_b, r_out):
    """The submerged share s ∈ [0, 1] of the displaced volume ∇ below the free surface z = 0, and
    the centre of buoyancy of that part in r_out[:3] (body frame, m).

    The approximation (models/README.md, "The free surface"): ∇ is spread uniformly over the
    hull's box (the vehicle's collision geometry), as HULL_COLUMNS² columns along the body's z
    axis; each column's submerged length is exact (the surface cuts it at one point), so s and
    the centroid are continuous in the pose. The centroid is shifted so that the whole box's is
    the model's r_b: fully below the surface s = 1 and r_out = r_b (the model's buoyancy,
    exactly), fully above s = 0.
    """
    n = HULL_COLUMNS
    h = hull[5]
    sub = 0.0
    cx = 0.0
    cy = 0.0
    cz = 0.0
    for a in range(n):
        x = hull[0] + hull[3] * ((2.0 * a + 1.0) / n - 1.0)
        for b in range(n):
            y = hull[1] + hull[4] * ((2.0 * b + 1.0) / n - 1.0)
            zc = z + R[2, 0] * x + R[2, 1] * y + R[2, 2] * hull[2]
            top = zc - R[2, 2] * h  # the column's end at body z = c_z − h
            bot = zc + R[2, 2] * h
            if top == bot:
                f = 1.0 if zc > 0.0 else 0.0
                m = 0.5
            else:
                s0 = min(max(-top / (bot - top), 0.0), 1.0)  # where the surface cuts it
                if bot > top:  # the submerged part is s ∈ [s0, 1]
                    f = 1.0 - s0
                    m = 0.5 * (s0 + 1.0)
                else:  # upside down: s ∈ [0, s0]
                    f = s0
                    m = 0.5 * s0
            sub += f
            cx += f * x
            cy += f * y
            cz += f * (hull[2] - h + 2.0 * h * m)
    if sub <= 0.0:
        for i in range(3):
            r_out[i] = r_b[i]
        return 0.0
    r_out[0] = r_b[0] + cx / sub - hull[0]
    r_out[1] = r_b[1] + cy / sub - hull[1]
    r_out[2] = r_b[2] + cz / sub - hull[2]
    return sub / (n * n)


@njit(cache=True)
def seabed_clearance(R, eta, hull, plane):
    """The hull box's least distance to the seabed plane (m; ≤ 0: in contact, penetrating):
    plane = [unit normal into the water (3, NED), the plane's z under the world origin]."""
    d = plane[0] * eta[0] + plane[1] * eta[1] + plane[2] * (eta[2] - plane[3])
    e = 0.0
    for i in range(3):
        nr = plane[0] * R[0, i] + plane[1] * R[1, i] + plane[2] * R[2, i]  # n · R e_i
        d += nr * hull[i]
        e += abs(nr) * hull[3 + i]
    return d - e
