"""uvdp_mj.physics.allocation against scipy's bounded least squares (mutation-testing gaps, issue 15).

allocate() documents its problem: minimise w‖B u − τ‖² + ε‖u‖² subject to lo ≤ u ≤ hi
(w = W_WRENCH, ε = EPS_NORM), with the plain pseudo-inverse when that is inside the box. The same
problem is solved here by scipy.optimize.lsq_linear on the stacked system [√w B; √ε I] u ≈ [√w τ; 0].
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from uvdp_mj.physics.allocation import EPS_NORM, W_WRENCH, _solve_box_qp, allocate, effective_tam


def _geometry(seed=0):
    """An 8-thruster TAM of full rank 6: horizontal vectored thrusters and vertical ones."""
    rng = np.random.default_rng(seed)
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False) + rng.uniform(-0.2, 0.2, 8)
    pos = np.c_[np.cos(ang), np.sin(ang), rng.uniform(-0.4, 0.4, 8)]
    dirs = np.c_[np.cos(ang + 0.8), np.sin(ang + 0.8), np.zeros(8)]
    dirs[4:] = [[0.1, 0.0, 1.0], [0.0, 0.1, 1.0], [-0.1, 0.0, 1.0], [0.0, -0.1, 1.0]]
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    return np.vstack([dirs.T, np.cross(pos, dirs).T])


def _reference(B, tau, lo, hi):
    """The optimum by scipy; variables with lo = hi are fixed and moved to the right-hand side."""
    fixed = lo == hi
    u = np.where(fixed, lo, 0.0)
    Bf = B[:, ~fixed]
    w, e = np.sqrt(W_WRENCH), np.sqrt(EPS_NORM)
    A = np.vstack([w * Bf, e * np.eye(Bf.shape[1])])
    b = np.r_[w * (tau - B[:, fixed] @ lo[fixed]), np.zeros(Bf.shape[1])]
    u[~fixed] = lsq_linear(A, b, bounds=(lo[~fixed], hi[~fixed]), method="bvls", tol=1e-14).x
    return u


def _cost(B, u, tau):
    return W_WRENCH * np.sum((B @ u - tau) ** 2) + EPS_NORM * np.sum(u**2)


@pytest.mark.parametrize("seed", range(4))
def test_saturated_allocation_is_the_bounded_least_squares_optimum(seed):
    B = _geometry(seed)
    Bp = np.linalg.pinv(B)
    rng = np.random.default_rng(100 + seed)
    lo = -rng.uniform(200, 400, 8)
    hi = rng.uniform(300, 500, 8)
    n_sat = 0
    for scale in (0.8, 1.5, 3.0, 10.0):
        tau = B @ (rng.uniform(lo, hi) * scale)
        u = np.full(8, np.nan)
        flag = allocate(tau, B, Bp, lo, hi, u)
        u0 = Bp @ tau
        inside = np.all((u0 >= lo) & (u0 <= hi))
        assert flag == (0 if inside else 1)
        n_sat += flag
        assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
        ref = _reference(B, tau, lo, hi)
        # the same optimum: equal cost (relative 1e-9) and the same thrusts (to 1e-4 N)
        assert _cost(B, u, tau) <= _cost(B, ref, tau) * (1 + 1e-9) + 1e-9
        np.testing.assert_allclose(u, ref, atol=1e-4 * max(1.0, np.abs(ref).max() / 100))
    assert n_sat >= 2


def test_unsaturated_allocation_is_the_minimum_norm_solution():
    B = _geometry(7)
    Bp = np.linalg.pinv(B)
    tau = np.array([30.0, -20.0, 15.0, 5.0, -4.0, 3.0])
    lo, hi = np.full(8, -1e4), np.full(8, 1e4)
    u = np.zeros(8)
    assert allocate(tau, B, Bp, lo, hi, u) == 0
    np.testing.assert_allclose(B @ u, tau, atol=1e-9)
    np.testing.assert_allclose(u, np.linalg.lstsq(B, tau, rcond=None)[0], rtol=1e-9, atol=1e-9)
    # a bound exactly at the min-norm thrust still counts as inside
    lo2, hi2 = np.minimum(u, 0) - 1.0, u.copy()
    u2 = np.zeros(8)
    assert allocate(tau, B, Bp, lo2, hi2, u2) == 0
    lo3, hi3 = u.copy(), np.maximum(u, 0) + 1.0  # and at the lower bound
    assert allocate(tau, B, Bp, lo3, hi3, u2) == 0


def test_stuck_thrusters_hold_their_value_and_the_rest_compensate():
    B = _geometry(3)
    Bp = np.linalg.pinv(B)
    lo, hi = np.full(8, -600.0), np.full(8, 600.0)
    lo[2] = hi[2] = 150.0  # stuck at 150 N
    lo[6] = hi[6] = 0.0  # off
    u_true = np.array([100.0, -200.0, 150.0, 50.0, 80.0, -40.0, 0.0, 30.0])
    tau = B @ u_true
    u = np.zeros(8)
    assert allocate(tau, B, Bp, lo, hi, u) == 1
    assert u[2] == 150.0 and u[6] == 0.0
    np.testing.assert_allclose(B @ u, tau, atol=1e-5)
    np.testing.assert_allclose(u, _reference(B, tau, lo, hi), atol=1e-4)


def test_non_finite_and_absurd_wrenches():
    B = _geometry(1)
    Bp = np.linalg.pinv(B)
    lo, hi = np.full(8, -500.0), np.full(8, 500.0)
    u = np.zeros(8)
    for i in range(6):  # a non-finite command on any DOF is passed on as NaN thrusts, flag 0
        for bad in (np.inf, -np.inf, np.nan):
            tau = np.zeros(6)
            tau[i] = bad
            u[:] = 0.0
            assert allocate(tau, B, Bp, lo, hi, u) == 0
            assert np.all(np.isnan(u))
    u[:] = 0.0
    assert allocate(np.array([0, 0, 0, 0, 0, 1e305]), B, Bp, lo, hi, u) == 1
    assert np.all(np.isnan(u))


@pytest.mark.parametrize("scale", [1.0, 1e-3])
@pytest.mark.parametrize("seed", range(10))
def test_box_qp_solver_matches_bounded_least_squares(seed, scale):
    """Any scale s > 0 of (H, f) has the same minimiser: the stopping rule must not depend on |f|."""
    rng = np.random.default_rng(seed)
    n = 6
    A = rng.normal(size=(n, n))
    H = (A @ A.T + 0.5 * np.eye(n)) * scale
    f = rng.normal(size=n) * 5 * scale
    lo, hi = -rng.uniform(0.1, 1.0, n), rng.uniform(0.1, 1.0, n)
    lo[0] = hi[0] = 0.3 * (seed % 3 - 1)  # a fixed variable
    u0 = np.clip(rng.normal(size=n), lo, hi)
    u = _solve_box_qp(H, f, lo, hi, u0, 8 * n + 20)
    # ½uᵀHu + fᵀu = ½‖Lᵀu + L⁻¹f‖² + const with H = L Lᵀ
    L = np.linalg.cholesky(H)
    # (the fixed variable gets a 1e-12 wide box: scipy wants lo < hi)
    ref = lsq_linear(L.T, -np.linalg.solve(L, f), bounds=(lo, hi + (lo == hi) * 1e-12),
                     method="bvls", tol=1e-14).x  # fmt: skip
    np.testing.assert_allclose(u, ref, atol=1e-8)
    assert u[0] == lo[0]
    # KKT: the gradient pushes each bound variable against its bound, zero on free ones
    g = H @ u + f
    for j in range(1, n):
        if lo[j] + 1e-9 < u[j] < hi[j] - 1e-9:
            assert abs(g[j]) < 1e-8
        elif u[j] <= lo[j] + 1e-9:
            assert g[j] >= -1e-8
        else:
            assert g[j] <= 1e-8


def test_box_qp_with_an_interior_optimum_returns_it():
    H = np.diag([2.0, 4.0, 8.0])
    f = np.array([-1.0, 2.0, -4.0])
    u = _solve_box_qp(H, f, np.full(3, -10.0), np.full(3, 10.0), np.zeros(3), 44)
    np.testing.assert_allclose(u, [0.5, -0.5, 0.5], atol=1e-14)
    # from a start on the boundary: the bounds are released
    u = _solve_box_qp(H, f, np.full(3, -10.0), np.full(3, 10.0), np.full(3, 10.0), 44)
    np.testing.assert_allclose(u, [0.5, -0.5, 0.5], atol=1e-12)


def test_effective_tam_scales_and_zeroes_columns():
    B = _geometry(5)
    eff = np.array([1.0, 0.5, 1.0, 0.25, 1.0, 1.0, 0.9, 1.0])
    avail = np.array([True, True, False, True, True, True, True, False])
    Be, Bp = effective_tam(B, eff, avail)
    want = B * np.where(avail, eff, 0.0)
    np.testing.assert_allclose(Be, want, rtol=1e-15)
    np.testing.assert_allclose(B @ np.zeros(8), 0)
    np.testing.assert_allclose(Be @ Bp, np.eye(6), atol=1e-10)  # still full rank
    np.testing.assert_allclose(Bp[[2, 7]], 0.0, atol=1e-12)  # no thrust for missing ones
