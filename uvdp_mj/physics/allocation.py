"""Thrust allocation from the model's TAM (DESIGN.md §4).

Given a requested body wrench τ (6) and the thrust-allocation matrix B (6×n, derived from the
model's sites and gears), find thrusts u with lo ≤ u ≤ hi and B u = τ.

Method (chosen for exactness and a cheap common case):

1. the minimum-norm solution u₀ = B⁺ τ (Moore–Penrose). If it is within the limits it *is* the
   minimum-norm allocation — the usual case in station keeping, one 8×6 mat-vec;
2. otherwise a box-constrained least-squares problem, solved by a primal active-set method:
   minimise  w‖B u − τ‖² + ε‖u‖²  subject to lo ≤ u ≤ hi,
   with w ≫ ε. A feasible wrench is then reproduced exactly (to ≈ ε/w relative: 1e-12), using the
   null space of B to move thrust away from saturated thrusters; an infeasible wrench gets the
   closest achievable wrench (least squares) with the smallest thrusts. Plain scaling of u₀ was not
   chosen: it shrinks the whole wrench even when the null space could still reproduce it.

A failed thruster is handled by the caller through the bounds: "off" → lo = hi = 0, "stuck at s" →
lo = hi = s (its wrench is then accounted for automatically), "efficiency η" → column scaled by η.

Under-actuated vehicles (a TAM of rank r < 6, the missing directions left to the righting moment,
uvdp_mj.physics.vehicle.classify_dofs): the allocation works in the actuated subspace. The rows of the
passive DOFs are zeroed in B (``effective_tam(..., actuated=mask)``): B⁺ then has zero columns
there, the requested passive components are dropped, and the actuated components are produced
exactly (the actuated rows have full rank r), with the minimum thrust norm; the passive
components are whatever those thrusts give (τ_applied = TAM u). Saturation and failures use the
same rows (the box QP above minimises the actuated residual only). Plain B⁺ of the
rank-deficient TAM would instead trade actuated wrench for a passive one it can never produce.
"""

import numpy as np
from numba import njit

W_WRENCH = 1.0e6  # weight on the wrench residual, relative to the thrust-norm weight 1
EPS_NORM = 1.0e-6  # ε: the thrust-norm regulariser (N² per N²)


@njit(cache=True)
def _solve_box_qp(H, f, lo, hi, u0, max_iter):
    """Primal active-set for min ½uᵀHu + fᵀu, lo ≤ u ≤ hi (H symmetric positive definite).

    u0 is any point inside the box (the start). Returns the minimiser.
    """
    n = H.shape[0]
    u = np.minimum(np.maximum(u0, lo), hi)
    # status: 0 free, -1 at lower bound, +1 at upper bound
    status = np.zeros(n, dtype=np.int64)
    for j in range(n):
        if lo[j] == hi[j]:
            status[j] = -1
    for _ in range(max_iter):
        nf = 0
        for j in range(n):
            if status[j] == 0:
                nf += 1
        # the unconstrained minimiser on the free set, bound variables fixed
        target = u.copy()
        if nf > 0:
            idx = np.empty(nf, dtype=np.int64)
            c = 0
            for j in range(n):
                if status[j] == 0:
                    idx[c] = j
                    c += 1
            Hff = np.empty((nf, nf))
            rhs = np.empty(nf)
            for a in range(nf):
                ja = idx[a]
                s = -f[ja]
                for j in range(n):
                    if status[j] != 0:
                        s -= H[ja, j] * u[j]
                rhs[a] = s
                for b in range(nf):
                    Hff[a, b] = H[ja, idx[b]]
            sol = np.linalg.solve(Hff, rhs)
            for a in range(nf):
                target[idx[a]] = sol[a]
        # step towards target; stop at the first bound hit
        alpha = 1.0
        block = -1
        for j in range(n):
            if status[j] == 0:
                d = target[j] - u[j]
                if d > 0.0 and target[j] > hi[j]:
                    a = (hi[j] - u[j]) / d
                    if a < alpha:
                        alpha, block = a, j
                elif d < 0.0 and target[j] < lo[j]:
                    a = (lo[j] - u[j]) / d
                    if a < alpha:
                        alpha, block = a, j
        for j in range(n):
            if status[j] == 0:
                u[j] += alpha * (target[j] - u[j])
        if block >= 0:
            if target[block] > hi[block]:
                u[block] = hi[block]
                status[block] = 1
            else:
                u[block] = lo[block]
                status[block] = -1
            continue
        # optimal on this active set: release the bound with the most wrongly signed multiplier
        g = H @ u + f
        worst = 0.0
        release = -1
        for j in range(n):
            if lo[j] == hi[j]:
                continue
            if status[j] == -1 and g[j] < -worst:  # would decrease by moving up
                worst, release = -g[j], j
            elif status[j] == 1 and g[j] > worst:
                worst, release = g[j], j
        if release < 0 or worst <= 1e-12 * (1.0 + np.abs(f).max()):
            return u
        status[release] = 0
    return u


@njit(cache=True)
def allocate(tau, B, B_pinv, lo, hi, u_out):
    """Thrusts u_out (n) for the body wrench tau (6); returns 1 if the limits were active, else 0.

    B is the effective TAM (failed columns scaled/zeroed by the caller), B_pinv its pseudo-inverse.
    """
    n = B.shape[1]
    for i in range(6):
        if not np.isfinite(tau[i]):  # a diverging controller: pass it on, the loop's guard stops
            u_out[:] = np.nan
            return 0
    inside = True
    for j in range(n):
        s = 0.0
        for i in range(6):
            s += B_pinv[j, i] * tau[i]
        u_out[j] = s
        if s < lo[j] or s > hi[j]:
            inside = False
    if inside:
        return 0
    H = W_WRENCH * (B.T @ B)
    for j in range(n):
        H[j, j] += EPS_NORM
    f = -W_WRENCH * (B.T @ tau)
    if not np.all(np.isfinite(f)):  # an absurd wrench (|τ| ≈ 1e300): no allocation exists
        u_out[:] = np.nan
        return 1
    start = np.minimum(np.maximum(u_out, lo), hi)
    u = _solve_box_qp(H, f, lo, hi, start, 8 * n + 20)
    for j in range(n):
        u_out[j] = u[j]
    return 1


def effective_tam(tam, efficiency, available, actuated=None):
    """(B_eff, B_eff⁺): columns scaled by efficiency (0..1), zeroed where not available; rows of
    the passive DOFs (``actuated`` False, a (6,) mask; None = all actuated) zeroed."""
    scale = np.where(available, efficiency, 0.0)
    B = tam * scale[None, :]
    if actuated is not None:
        B = B * np.asarray(actuated, float)[:, None]
    return B, np.linalg.pinv(B)


@njit(cache=True)
def refresh_effective_tam(tam, efficiency, B_eff, B_pinv):
    """In place, after a fault: B_eff = tam·diag(efficiency) on the rows that B_eff had non-zero
    (the passive rows of an under-actuated vehicle stay zero), and B_pinv = B_eff⁺.

    For the loop's fault handling (uvdp_mj.simulation.loop._apply_faults), so that a fault re-allocates in
    the same actuated subspace; a row is passive iff it is all zero before the fault.
    """
    n = tam.shape[1]
    for i in range(6):
        keep = False
        for j in range(n):
            if B_eff[i, j] != 0.0:
                keep = True
        for j in range(n):
            B_eff[i, j] = tam[i, j] * efficiency[j] if keep else 0.0
    P = np.linalg.pinv(B_eff)
    for j in range(n):
        for i in range(6):
            B_pinv[j, i] = P[j, i]
