"""Baselines (controllers/pid.py, controllers/smc.py): kernel == step(), integral action, SMC."""

from __future__ import annotations

import math
import sys
import types

import numpy as np
import pytest
from numba import njit
from uvdp_mj.controllers.pid import PIDController, PIDParams, pid_kernel
from uvdp_mj.controllers.smc import SMCController, SMCParams, smc_kernel

from uvdp_mj.control.controller import Observation
from uvdp_mj.physics.kinematics import jacobian

H = 1e-3


def vehicle():
    tam = np.eye(6)
    thr = types.SimpleNamespace(min_thrust=-2000.0, max_thrust=2000.0)
    # a mass matrix and buoyancy too: gains left out are derived from the vehicle at reset
    return types.SimpleNamespace(
        tam=tam, thrusters=(thr,) * 6, n_thrusters=6, timestep=H,
        M_RB=np.diag([2000.0, 2000.0, 2000.0, 500.0, 500.0, 500.0]), M_A=np.zeros((6, 6)),
        r_g=np.zeros(3), r_b=np.array([0.0, 0.0, -0.1]), buoyancy=1.8e4,
    )  # fmt: skip


def make(cls, **kw):
    c = cls(**kw)
    c.reset(vehicle(), np.random.default_rng(0), H)
    return c


def random_obs(rng, t):
    eta = rng.normal(0.0, [2.0, 2.0, 2.0, 0.2, 0.2, 3.0])
    y_ref = eta + rng.normal(0.0, [0.5, 0.5, 0.5, 0.05, 0.05, 0.05])
    y_ref[5] += 2.0 * math.pi * rng.integers(-1, 2)
    J = jacobian(eta)
    eta_dot = rng.normal(0.0, 0.1, 6)
    return Observation(
        t,
        eta,
        eta_dot,
        np.linalg.solve(J, eta_dot),
        y_ref,
        eta_dot + rng.normal(0.0, 0.1, 6),
        rng.normal(0.0, 0.1, 6),
        J,
    )


CASES = [
    (PIDController, pid_kernel, 2, dict()),
    (PIDController, pid_kernel, 2, dict(frame="body", angle_unit="rad")),
    (PIDController, pid_kernel, 2, dict(Ki=(5e4,) * 6, integral_limit=(100.0,) * 6)),  # clamping
    (SMCController, smc_kernel, 3, dict()),
    (SMCController, smc_kernel, 3, dict(frame="body", angle_unit="rad", lam=2.0)),
    (SMCController, smc_kernel, 3, dict(K_i=(5e5,) * 6, b_max=(50.0,) * 6)),  # b̂ clamping
    # the derivative filter (issue 29 item 3), one DOF unfiltered
    (PIDController, pid_kernel, 2, dict(rate_filter=(0.01, 0.1, 0.0, 0.003, 0.02, 0.5))),
    (SMCController, smc_kernel, 3, dict(rate_filter=(0.01, 0.1, 0.0, 0.003, 0.02, 0.5))),
]


@pytest.mark.parametrize("cls,kernel,kind,kw", CASES)
def test_kernel_matches_step(cls, kernel, kind, kw):
    rng = np.random.default_rng(5)
    py = make(cls, **kw)
    fk = py.fast_kernel()
    assert fk.kind == kind and fk.n_cmd == 6 and fk.internal_sizes == py.internal_sizes()
    state = fk.state.copy()
    cmd = np.zeros(6)
    internals = np.zeros(sum(fk.internal_sizes.values()))
    for k in range(2000):
        obs = random_obs(rng, k * H)
        expected = py.step(obs)
        kernel(obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        np.testing.assert_allclose(cmd, expected, rtol=1e-12, atol=1e-12)
        flat = np.concatenate(list(py.internals().values()))
        np.testing.assert_allclose(internals, flat, rtol=1e-12, atol=1e-12)
    if cls is PIDController:
        np.testing.assert_allclose(state[:6], py.integral, rtol=1e-12, atol=1e-12)
        if "integral_limit" in kw:  # the clamp was active: |Ki·I| = limit
            np.testing.assert_allclose(np.max(np.abs(py.integral * 5e4)), 100.0)
        other = make(cls, **kw)
        other.load_fast_state(state)
        np.testing.assert_array_equal(other.integral, state[:6])


def test_frame_earth_is_J_transpose():
    rng = np.random.default_rng(8)
    obs = random_obs(rng, 0.0)
    for cls in (PIDController, SMCController):
        earth, body = make(cls), make(cls, frame="body")
        np.testing.assert_allclose(earth.step(obs), obs.J.T @ body.step(obs), rtol=1e-12)


def test_params_validation():
    with pytest.raises(ValueError, match="frame"):
        PIDParams(frame="ned")
    with pytest.raises(ValueError, match="phi"):
        SMCParams(phi=0.0)
    assert PIDController.from_config({"Kp": [1, 2, 3, 4, 5, 6]}).params.Kp[5] == 6.0


# ------------------------------------------------------------------------------------------------
# closed loop: 6 decoupled double integrators (mass 2000) under a constant disturbance
# ------------------------------------------------------------------------------------------------
@njit(cache=False)
def _double_integrators(kernel, params, state, T, h, mass, dist, yd):
    """ÿ = (τ + d)/mass (SI, rad), exact ZOH integration, constant setpoint y_d (no pre-filter)."""
    n = int(round(T / h))
    y = np.zeros(6)
    v = np.zeros(6)
    obs = np.zeros(36)
    obs[18:24] = yd
    J = np.eye(6)
    cmd = np.zeros(6)
    internals = np.zeros(6)
    s_log = np.zeros((n, 6))
    for k in range(n):
        obs[0:6] = y
        obs[6:12] = v
        obs[12:18] = v
        kernel(k * h, obs, J, params, state, cmd, internals)
        s_log[k] = internals
        for i in range(6):
            a = (cmd[i] + dist[i]) / mass
            y[i] += h * v[i] + 0.5 * h * h * a
            v[i] += h * a
    return y, v, s_log


STEP = np.array([5.0, 2.0, 5.0, math.radians(5), math.radians(5), math.radians(5)])


def test_pid_integral_action_removes_constant_disturbance():
    c = make(PIDController)
    fk = c.fast_kernel()
    dist = np.array([300.0, -250.0, 263.0, 150.0, -150.0, 200.0])  # N, N·m
    y, v, integ = _double_integrators(pid_kernel, fk.params, fk.state, 60.0, H, 2000.0, dist, STEP)
    err = STEP - y
    err[3:] = np.degrees(err[3:])
    assert np.all(np.abs(err) < 1e-4), err  # zero steady-state error (m, deg)
    assert np.all(np.abs(v) < 1e-4)
    # the integral carries the disturbance: Ki·I = −d
    np.testing.assert_allclose(np.asarray(c.params.Ki) * integ[-1], -dist, rtol=1e-3)


def test_smc_reaches_the_boundary_layer():
    c = make(SMCController)
    fk = c.fast_kernel()
    dist = np.array([100.0, -100.0, 150.0, 50.0, -50.0, 80.0])  # below the switching gains
    y, v, s = _double_integrators(smc_kernel, fk.params, fk.state, 30.0, H, 2000.0, dist, STEP)
    phi = np.asarray(c.params.phi)
    inside = np.abs(s) < phi
    reach = np.array([np.argmax(inside[:, i]) for i in range(6)]) * H
    assert np.all(inside.any(axis=0)) and np.all(reach < 10.0), reach
    assert np.all(inside[int(15.0 / H) :]), "left the boundary layer"
    err = STEP - y
    err[3:] = np.degrees(err[3:])
    assert np.all(np.abs(err) < 5 * phi / c.params.lam)  # residual |e| ≲ |s|/λ


def test_controllers_are_found_through_the_entry_point_group(monkeypatch):
    """The installed package declares the built-ins under ``uvdp_mj.controllers`` (pyproject), and
    a third-party plug-in registered there is found by name without touching the built-ins."""
    from importlib.metadata import EntryPoint, entry_points

    import uvdp_mj.control.controller as ctl

    declared = {ep.name: ep.value for ep in entry_points(group=ctl.ENTRY_POINT_GROUP)}
    assert {"drfnn", "pid", "smc", "open_loop"} <= set(declared)
    for name, value in declared.items():
        assert ctl.registry()[name] == value

    class ThirdParty(ctl.Controller):
        name = "third_party"

    mod = types.ModuleType("uvdp_third_party_plugin")
    mod.ThirdParty = ThirdParty
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    plugin = EntryPoint("third_party", f"{mod.__name__}:ThirdParty", ctl.ENTRY_POINT_GROUP)
    monkeypatch.setattr(ctl, "entry_points", lambda group: [*entry_points(group=group), plugin])
    assert ctl.get_controller_class("third_party") is ThirdParty
    assert ctl.get_controller_class("pid").__name__ == "PIDController"


# ------------------------------------------------------------------------------------------------
# ctpid: compiled kernel == step(), and the C(ν)ν feed-forward excited
# ------------------------------------------------------------------------------------------------
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _rexrov():
    from uvdp_mj.physics.vehicle import describe, load_model

    return describe(load_model(ROOT / "models" / "rov6dof.xml"), "rov6dof")


@pytest.mark.parametrize(
    "kw",
    [
        dict(),
        dict(Ti=(0.5,) * 6, accel_limit=(0.01,) * 6),
        dict(rate_filter=(0.01, 0.1, 0.0, 0.003, 0.02, 0.5)),
    ],
)
def test_ctpid_kernel_matches_step(kw):
    """The kernel (dispatched by kind through controller_step, as the compiled loop calls it)
    against CTPIDController.step on random observations of the RexROV; the second case keeps the
    integral clamped. The J̇ν term differences J over steps, so the state carries J_prev."""
    from uvdp_mj.controllers.ctpid import KIND, CTPIDController
    from uvdp_mj.controllers.kernels import controller_step

    rng = np.random.default_rng(11)
    py = CTPIDController(**kw)
    py.reset(_rexrov(), np.random.default_rng(0), H)
    fk = py.fast_kernel()
    assert fk.kind == KIND and fk.n_cmd == 6 and fk.internal_sizes == {"integral": 6}
    params0 = fk.params.copy()
    state, cmd, internals = fk.state.copy(), np.zeros(6), np.zeros(6)
    for k in range(1000):
        obs = random_obs(rng, k * H)
        expected = py.step(obs)
        controller_step(KIND, 0, obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        # |J̇ν| of random jumps is ~1e3 per step: compare relative to the command's size
        np.testing.assert_allclose(cmd, expected, rtol=1e-11, atol=1e-11 * np.abs(expected).max())
        np.testing.assert_allclose(internals, py.integral, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(fk.params, params0)
    other = CTPIDController(**kw)
    other.reset(_rexrov(), np.random.default_rng(0), H)
    other.load_fast_state(state)
    np.testing.assert_array_equal(other.integral, py.integral)
    np.testing.assert_array_equal(other.J_prev, py.J_prev)


CORIOLIS = """
[scenario]
name = "ct_coriolis"
duration = 6.0
[sim]
timestep = 0.001
control_period = 0.001
[vehicle]
model = "{model}"
initial_pose = [0, 0, 5, 0, 0, 0]
initial_velocity = [0.5, 0.3, 0.1, 3, 3, 10]   # m/s, deg/s (body): every C(ν)ν cross term
[reference]
setpoint = [0, 0, 5, 0, 0, 0]
prefilter = {{ zeta = 1.0, omega = 0.3 }}      # slow: no thruster saturates
[controller]
name = "ctpid"
[controller.params]
Ti = [0, 0, 0, 0, 0, 0]
[output]
rerun = false
plots = false
decimation = 1
"""


def test_ctpid_coriolis_feed_forward_is_needed(tmp_path):
    """Released at ν = [0.5, 0.3, 0.1 m/s, 3, 3, 10 deg/s] (surge, sway and yaw together: the
    Munk and C_RB cross terms of M_A ≈ 780–3660 kg are hundreds of N), the linearised error obeys
    ë + 2ωė + ω²e = 0 from zero, so e ≡ 0 up to the integrators' first-order mismatch, which the
    Richardson extrapolation 2e(h/2) − e(h) removes. Measured when written: e(1 ms)/motion
    ≤ 3.2e-4 and the extrapolation ≤ 3.1e-8 per DOF; without C(ν)ν (``coriolis = False``, which
    the kernel reads too): 7e-3 … 6e-2 and 7e-3 … 6e-2."""
    from uvdp_mj.controllers.ctpid import CTPIDController

    import uvdp_mj

    class NoCoriolis(CTPIDController):
        def reset(self, vehicle, rng, control_period):
            super().reset(vehicle, rng, control_period)
            self.coriolis = False

    path = tmp_path / "s.toml"
    path.write_text(CORIOLIS.format(model=(ROOT / "models" / "rov6dof.xml").as_posix()))

    def run(cls, h):
        scn = uvdp_mj.load_scenario(path, [f"sim.timestep={h}", f"sim.control_period={h}"])
        r = uvdp_mj.run(scn, controller=cls(Ti=(0.0,) * 6))
        assert r.status == "ok"
        return r

    def errors(cls):
        r1, r2 = run(cls, 0.001), run(cls, 0.0005)
        motion = np.abs(r1.eta - r1.eta[0]).max(axis=0)
        e0 = np.abs(2.0 * r2.e[::2] - r1.e).max(axis=0)
        return np.abs(r1.e).max(axis=0) / motion, e0 / motion, motion

    e1, e0, motion = errors(CTPIDController)
    assert np.all(motion > [0.3, 0.2, 0.05, 0.03, 0.03, 0.1])  # m, rad: the release moves
    assert np.all(e1 < 1e-3), e1
    assert np.all(e0 < 1e-7), e0
    n1, n0, _ = errors(NoCoriolis)
    assert np.all(n0 > 1e-3), n0  # ≥ 1e4× the full model's in every DOF
    assert np.max(n1) > 0.03


def test_ctpid_cancel_damping_is_exactly_the_nominal_damping():
    """cancel_damping = False removes exactly (D_l + D_q|ν|)ν (Fossen eq. 6.3's D(ν)ν, computed here
    by hand from the model) from the command, in the Python step and in the kernel."""
    from uvdp_mj.controllers.ctpid import KIND, CTPIDController
    from uvdp_mj.controllers.kernels import controller_step

    veh = _rexrov()
    rng = np.random.default_rng(5)
    on, off = CTPIDController(), CTPIDController(cancel_damping=False)
    for c in (on, off):
        c.reset(veh, np.random.default_rng(0), H)
    fk = off.fast_kernel()
    state, cmd, internals = fk.state.copy(), np.zeros(6), np.zeros(6)
    for k in range(50):
        obs = random_obs(rng, k * H)
        a, b = on.step(obs), off.step(obs)
        nu = obs.nu
        d = (np.asarray(veh.D_l) + np.asarray(veh.D_q) * np.abs(nu)) * nu
        np.testing.assert_allclose(a - b, d, rtol=1e-9, atol=1e-9 * np.abs(a).max())
        controller_step(KIND, 0, obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        np.testing.assert_allclose(cmd, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())


def test_ctpid_default_is_not_carried_away_by_a_current(make_scenario):
    """The BlueROV2 Heavy at rest in the grid's Gauss–Markov current (0.3 ± 0.05 m/s towards east,
    10 ms loop, 20 s, seed 0): the current carries
    it at first (ν ≈ ν_c, ν_r ≈ 0), and cancelling D(ν)ν on that ground velocity pushes it along
    its drift — a positive feedback: 5.8 m off with the thrusters at their 51.5 N limit (the grid's
    120 s cell: 1.7 m RMS on truth, 29 m on the EKF). The default (the plant keeps its damping)
    stays within 0.8 m at 11.9 N (measured when written)."""
    import uvdp_mj

    def run(cancel):
        scn = make_scenario(
            None, vehicle__model=str(ROOT / "models" / "bluerov2_heavy.xml"),
            vehicle__initial_pose=[0, 0, 5, 0, 0, 0], reference__setpoint=[0, 0, 5, 0, 0, 0],
            sim__timestep=0.0005, sim__control_period=0.01, scenario__duration=20.0,
            plant__current={"speed": 0.3, "speed_std": 0.05, "speed_time_constant": 5.0,
                            "direction": 90.0, "direction_std": 10.0,
                            "direction_time_constant": 5.0},
            controller={"name": "ctpid", "preset": "default", "params": {"cancel_damping": cancel}},
        )  # fmt: skip
        r = uvdp_mj.run(scn)
        return np.abs(r.eta[:, 1] - r.setpoint[:, 1]).max(), np.abs(r.thrust).max()

    y_kept, u_kept = run(False)
    y_cancel, u_cancel = run(True)
    assert y_kept < 1.0 and u_kept < 0.9 * 51.5, (y_kept, u_kept)
    assert y_cancel > 2.0 * y_kept, (y_cancel, y_kept)
