"""uvdp_mj.physics.thruster_models: the T200 curve and its inverse, and the exact discretisation of the rotor
dynamics (checked against scipy.signal), read from the models' actuator user fields."""

from pathlib import Path

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm as scipy_expm

from uvdp_mj.physics import thruster_models as tm
from uvdp_mj.physics.vehicle import describe, load_model

ROOT = Path(__file__).resolve().parents[1]
D = tm.T200_DEADBAND
K_POS, K_NEG = tm.t200_gains(tm.T200_FORWARD, tm.T200_REVERSE, D)
H = 0.001


def test_t200_end_points_and_dead_band():
    assert tm.t200_thrust(1.0, D, K_POS, K_NEG) == pytest.approx(51.5, rel=1e-14)
    assert tm.t200_thrust(-1.0, D, K_POS, K_NEG) == pytest.approx(-40.2, rel=1e-14)
    assert tm.t200_thrust(1.7, D, K_POS, K_NEG) == pytest.approx(51.5, rel=1e-14)  # clipped
    assert tm.t200_thrust(-3.0, D, K_POS, K_NEG) == pytest.approx(-40.2, rel=1e-14)
    for u in np.linspace(-D, D, 41):
        assert tm.t200_thrust(u, D, K_POS, K_NEG) == 0.0
    # just outside the band: quadratic onset, continuous at ±d
    eps = 1e-3
    assert tm.t200_thrust(D + eps, D, K_POS, K_NEG) == pytest.approx(K_POS * eps**2)
    assert tm.t200_thrust(-D - eps, D, K_POS, K_NEG) == pytest.approx(-K_NEG * eps**2)
    # monotone
    u = np.linspace(-1, 1, 2001)
    f = np.array([tm.t200_thrust(v, D, K_POS, K_NEG) for v in u])
    assert np.all(np.diff(f) >= 0.0)
    np.testing.assert_allclose([K_POS, K_NEG], [51.5 / 0.925**2, 40.2 / 0.925**2])


def test_t200_inverse_round_trip():
    f = np.concatenate([np.linspace(-40.2, -1e-9, 500), np.linspace(1e-9, 51.5, 500)])
    u = np.array([tm.t200_command(v, D, K_POS, K_NEG) for v in f])
    assert np.all(np.abs(u) > D) and np.all(np.abs(u) <= 1.0)
    back = np.array([tm.t200_thrust(v, D, K_POS, K_NEG) for v in u])
    np.testing.assert_allclose(back, f, rtol=1e-12, atol=1e-12)
    # commands outside the band round-trip too
    uu = np.concatenate([np.linspace(-1, -D - 1e-6, 300), np.linspace(D + 1e-6, 1, 300)])
    ff = [tm.t200_thrust(v, D, K_POS, K_NEG) for v in uu]
    np.testing.assert_allclose([tm.t200_command(v, D, K_POS, K_NEG) for v in ff], uu, atol=1e-9)
    # zero thrust → the middle of the band; beyond the limits → ±1; tiny thrust → just above d
    assert tm.t200_command(0.0, D, K_POS, K_NEG) == 0.0
    assert tm.t200_command(80.0, D, K_POS, K_NEG) == 1.0
    assert tm.t200_command(-80.0, D, K_POS, K_NEG) == -1.0
    assert D < tm.t200_command(1e-12, D, K_POS, K_NEG) < D + 1e-6
    assert -D - 1e-6 < tm.t200_command(-1e-12, D, K_POS, K_NEG) < -D


def test_vectorised_static_curves_and_linear_model():
    models = np.array([tm.MODEL_T200, tm.MODEL_LINEAR], np.int64)
    params = np.array([[D, K_POS, K_NEG, 0.0], [-60.0, 80.0, -2000.0, 2000.0]])
    out = np.empty(2)
    tm.static_thrust_all(models, params, np.array([0.5, 500.0]), out)
    np.testing.assert_allclose(out, [K_POS * (0.5 - D) ** 2, 420.0])
    cmd = np.empty(2)
    tm.static_command_all(models, params, out, cmd)
    np.testing.assert_allclose(cmd, [0.5, 500.0])
    assert tm.linear_thrust(50.0, -60.0, 80.0, -2000.0, 2000.0) == 0.0
    assert tm.linear_thrust(-100.0, -60.0, 80.0, -2000.0, 2000.0) == -40.0
    assert tm.linear_thrust(5000.0, -60.0, 80.0, -2000.0, 2000.0) == 2000.0


def test_expm_matches_scipy():
    rng = np.random.default_rng(0)
    for scale in (1e-3, 1.0, 30.0):
        A = rng.normal(size=(4, 4)) * scale
        np.testing.assert_allclose(tm.expm(A), scipy_expm(A), rtol=1e-11, atol=1e-13)


def _simulate(sys, u):
    Ad, Bd, C, Dd = sys
    x = np.zeros(tm.NSTATE)
    return np.array([tm.dynamics_step(Ad, Bd, C, Dd, x, v) for v in u])


@pytest.mark.parametrize("h", [1e-3, 5e-3, 2e-2])
def test_third_order_discretisation_equals_scipy(h):
    num, den = tm.VON_BENZON_NUM, tm.VON_BENZON_DEN
    Ad, Bd, C, Dd = tm.discretise(num, den, h)
    # the same ZOH discretisation by scipy (same realisation: compare the transfer functions)
    nd, dd, _ = signal.cont2discrete((num, den), h, method="zoh")
    zeros_poles = signal.ss2tf(Ad, Bd[:, None], C[None, :], [[Dd]])
    np.testing.assert_allclose(zeros_poles[1], dd, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(zeros_poles[0].ravel()[-3:], nd.ravel()[-3:], rtol=1e-8, atol=1e-12)
    # unity DC gain: C (I − Ad)⁻¹ Bd + D = 1
    dc = C @ np.linalg.solve(np.eye(3) - Ad, Bd) + Dd
    assert dc == pytest.approx(1.0, abs=1e-12)


def test_third_order_step_response_and_lsim():
    num, den = tm.VON_BENZON_NUM, tm.VON_BENZON_DEN
    sys = tm.discretise(num, den, H)
    n = 1000
    t = np.arange(n + 1) * H
    y = _simulate(sys, np.ones(n))  # the output at the end of each step: t[1:]
    _, y_ref = signal.step((num, den), T=t)
    y_ref = y_ref[1:]
    err = np.abs(y - y_ref).max()
    print(f"\n[K(s) step] max |y_ZOH − y_continuous| = {err:.2e} over 1 s at h = 1 ms")
    assert err < 1e-9  # exact at the sample instants for a step
    assert y[-1] == pytest.approx(1.0, abs=1e-6)  # unity DC gain
    # a piecewise-constant random input: lsim with a held input is exact too
    rng = np.random.default_rng(4)
    levels = rng.uniform(-40, 50, size=20)
    u = np.repeat(levels, 50)
    t_all = np.arange(u.size + 1) * H
    _, y_lsim, _ = signal.lsim((num, den), np.append(u, u[-1]), t_all, interp=False)
    y = _simulate(sys, u)
    err = np.abs(y - y_lsim[1:]).max()
    print(f"[K(s) lsim] max error {err:.2e} N for steps of ±50 N")
    assert err < 1e-7


def test_first_order_option_is_the_plants_lag():
    tau = tm.dominant_time_constant(tm.VON_BENZON_DEN)
    assert tau == pytest.approx(1 / 13.15988109, rel=1e-8)  # dominant pole ≈ −13.16 rad/s
    Ad, Bd, C, Dd = tm.first_order(tau, H)
    alpha = 1.0 - np.exp(-H / tau)
    assert Ad[0, 0] == pytest.approx(1.0 - alpha, rel=1e-14)
    assert Bd[0] == pytest.approx(alpha, rel=1e-12) and C[0] == 1.0 and Dd == 0.0
    u = np.ones(500)
    y = _simulate((Ad, Bd, C, Dd), u)
    lag, ref = 0.0, []
    for v in u:  # plant.thruster_update's lag: u_motor += α (v − u_motor)
        lag += alpha * (v - lag)
        ref.append(lag)
    np.testing.assert_allclose(y, ref, rtol=1e-12)
    _, y_ref = signal.step(([1.0], [tau, 1.0]), T=np.arange(501) * H)
    np.testing.assert_allclose(y, y_ref[1:], atol=1e-12)
    # no dynamics: pass-through
    assert _simulate(tm.first_order(0.0, H), [3.0, -2.0]).tolist() == [3.0, -2.0]


def test_bank_from_the_models():
    blue = describe(load_model(ROOT / "models" / "bluerov2_heavy.xml"))
    rex = describe(load_model(ROOT / "models" / "rov6dof.xml"))
    b = tm.bank(blue.thrusters, H)
    assert b["model"].tolist() == [tm.MODEL_T200] * 8
    np.testing.assert_allclose(b["params"][0], [D, K_POS, K_NEG, 0.0], rtol=1e-12)
    r = tm.bank(rex.thrusters, H)
    assert r["model"].tolist() == [tm.MODEL_LINEAR] * 8
    np.testing.assert_allclose(r["params"][0], [-60.0, 80.0, -2000.0, 2000.0])
    np.testing.assert_allclose(r["Ad"][:, 0, 0], np.exp(-H / 0.05), rtol=1e-12)
    # one loop over mixed thrusters: steady state = the static thrust (unity DC gain)
    models = np.concatenate([b["model"][:2], r["model"][:2]])
    params = np.concatenate([b["params"][:2], r["params"][:2]])
    arrays = [np.concatenate([b[k][:2], r[k][:2]]) for k in ("Ad", "Bd", "C", "D", "x")]
    cmd = np.array([0.6, -0.6, 500.0, -500.0])
    static = np.empty(4)
    y = np.empty(4)
    tm.static_thrust_all(models, params, cmd, static)
    for _ in range(3000):
        tm.dynamics_step_all(*arrays, static, y)
    np.testing.assert_allclose(y, static, rtol=1e-9)
    np.testing.assert_allclose(static, [K_POS * 0.525**2, -K_NEG * 0.525**2, 420.0, -440.0])
