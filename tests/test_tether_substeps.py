"""The tether's force on the vehicle is the average over the substeps of a physics step
(uvdp_mj.physics.tether.tether_step and its NumPy twin tether_step_py).

A force that changes within the step: the attach point moves at 2 m/s along a taut one-segment
tether (no free node; the anchor moves too), so over the substeps the segment stretches by v·τ and its tension
EA(l − l₀)/l₀ + c_ax l̇ grows; the force on the attach node is −T t plus the half segment's
submerged weight, written out here at each substep instant and averaged by hand. For a 20-segment
tether (free nodes, ⌈h/h_stable⌉ substeps), the step's force equals the mean of the forces of
its substeps run one at a time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uvdp_mj.physics import tether as T

RHO = 1028.0
G = 9.81


def _one_segment(nsub):
    cfg = T.TetherConfig(length=10.0, segments=1, diameter=0.02, mass_per_length=0.6, EA=2.0e5,
                         cd_normal=0.0, cd_tangential=0.0, axial_damping=0.3, rho=RHO,
                         anchor=(0.0, 0.0, 20.0))  # fmt: skip
    h = 0.02
    P = cfg.params(h, RHO)
    P[T.P_NSUB] = nsub
    return cfg, P, h


def _hand_average(cfg, a, b, v, h, nsub, va):
    """The mean over τ_s = s·h/nsub (s = 0 … nsub−1) of the force on the attach node (the anchor
    at a + va τ, the attach point at b + v τ)."""
    l0 = cfg.length
    k = cfg.EA / l0
    m = cfg.mass_per_length * l0
    cax = 2.0 * cfg.axial_damping * math.sqrt(k * m)
    area = math.pi * cfg.diameter**2 / 4.0
    w_half = (cfg.mass_per_length - RHO * area) * 0.5 * l0 * G  # submerged (z ≫ d)
    out = np.zeros(3)
    for s in range(nsub):
        tau = s * h / nsub
        e = (b + v * tau) - (a + va * tau)
        ln = np.linalg.norm(e)
        t = e / ln
        ten = max(0.0, cfg.EA * (ln - l0) / l0 + cax * float((v - va) @ t)) if ln > l0 else 0.0
        out += -ten * t + np.array([0.0, 0.0, w_half])
    return out / nsub


@pytest.mark.parametrize("nsub", [2, 5])
@pytest.mark.parametrize("engine", ["numba", "python"])
def test_one_segment_force_is_the_substep_average(engine, nsub):
    cfg, P, h = _one_segment(nsub)
    a = np.array([0.0, 0.0, 20.0])
    d = np.array([0.6, 0.0, 0.8])  # unit chord
    b = a + 10.01 * d  # 1 mm stretched: T ≈ 20 N at the start of the step
    v = 2.0 * d  # + 40 mm over the step: T grows by ≈ 800 N within it
    va = np.array([0.0, 0.5, -0.2])  # the anchor (a moving TMS) too
    pos = np.array([a, b])
    vel = np.array([va, v])
    fluid = np.zeros((2, 3))
    if engine == "numba":
        f = np.empty(3)
        T.tether_step(pos, vel, fluid, P, a, va, b, v, h, f, np.empty((3, 2, 3)),
                      np.empty(1))  # fmt: skip
    else:
        _, _, f = T.tether_step_py(pos, vel, fluid, P, a, va, b, v, h)
    want = _hand_average(cfg, a, b, v, h, nsub, va)
    tl = (nsub - 1) * h / nsub
    last = _hand_average(cfg, a + va * tl, b + v * tl, v, h / nsub, 1, va)
    assert np.linalg.norm(want - last) > 100.0  # the force does change within the step
    np.testing.assert_allclose(f, want, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("engine", ["numba", "python"])
def test_multi_segment_step_force_is_the_mean_of_its_substeps(engine):
    """20 segments, the attach point moving at 0.5 m/s across a 0.3 m/s current: one h = 10 ms step (5 substeps)
    of n substeps gives the mean of the n forces of the same substeps run as n steps of h/n."""
    cfg = T.TetherConfig(length=50.0, segments=20, diameter=0.02, mass_per_length=0.6, EA=2.0e5,
                         cd_normal=1.2, cd_tangential=0.01, rho=RHO,
                         anchor=(0.0, 0.0, 5.0))  # fmt: skip
    h = 0.01
    P = cfg.params(h, RHO)
    nsub = int(P[T.P_NSUB])
    assert nsub == 5  # tether.substeps: ⌈h / (0.8 · stable_step)⌉
    a, av = np.array([0.0, 0.0, 5.0]), np.zeros(3)
    b, bv = np.array([30.0, 0.0, 30.0]), np.array([0.3, -0.4, 0.2])
    pos0, vel0 = T.initial_state(cfg, b, RHO)
    for _ in range(20):  # let the chain move (nodes with velocities, tensions changing)
        pos0, vel0, _ = T.tether_step_py(pos0, vel0, np.zeros((21, 3)), P, a, av, b, np.zeros(3), h)
    fluid = np.tile([0.3, 0.0, 0.0], (21, 1))

    def step(pos, vel, P_, hh, bp):
        if engine == "numba":
            pos, vel, f = pos.copy(), vel.copy(), np.empty(3)
            T.tether_step(pos, vel, fluid, P_, a, av, bp, bv, hh, f, np.empty((3, 21, 3)),
                          np.empty(20))  # fmt: skip
            return pos, vel, f
        return T.tether_step_py(pos, vel, fluid, P_, a, av, bp, bv, hh)

    pos_n, vel_n, f_n = step(pos0, vel0, P, h, b)
    P1 = P.copy()
    P1[T.P_NSUB] = 1
    pos, vel, fs = pos0, vel0, []
    for s in range(nsub):
        pos, vel, f = step(pos, vel, P1, h / nsub, b + bv * (s * h / nsub))
        fs.append(f)
    fs = np.array(fs)
    np.testing.assert_allclose(pos, pos_n, rtol=0, atol=1e-12)
    assert np.ptp(fs, axis=0).max() > 1e-3 * np.abs(fs).max()  # it changes within the step
    np.testing.assert_allclose(f_n, fs.mean(axis=0), rtol=1e-10, atol=1e-12)
