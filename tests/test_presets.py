"""Issue 9: stable discretisation of the adaptive laws, metrics from the motion, presets.

Each test compares against theory or an independent computation: the analytic solution of the
held leakage ODE, an ODE solver for eq. 35's δ, the measured convergence order of two
discretisations, a trapezoid over the full-rate record, and the presets' documented rules.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from uvdp_mj.controllers.drfnn import DRFNNController, delta_update, leak_update, robust_preset
from uvdp_mj.controllers.pid import PIDController

import uvdp_mj
from uvdp_mj.control.controller import ControllerContext
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics.vehicle import describe, load_model
from uvdp_mj.simulation.metrics import settle_time, summarize

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper_case.toml"
ROV = ROOT / "models" / "rov6dof.xml"


def _run(path, sets):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = uvdp_mj.load_scenario(path, sets)
        return scn, uvdp_mj.run(scn)


# -- discretisation ------------------------------------------------------------------------------
@pytest.mark.parametrize("x", [1e-6, 0.5, 3.0, 100.0])
def test_exact_leakage_is_the_solution_for_any_step(x):
    """Ė = g(d − λE) with d held: E(t) = d/λ + (E0 − d/λ)e^(−gλt), whatever h·g·λ = x."""
    g, lam, d, E0, n = 2.0, 0.7, 1.3, -4.0, 20
    h = x / (g * lam)
    E = np.array([E0])
    for _ in range(n):
        E = leak_update(E, d, h * g, lam, "exact")
    t = n * h
    expected = d / lam + (E0 - d / lam) * math.exp(-g * lam * t)
    assert E[0] == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # the implicit form is stable too; explicit Euler is stable only for x < 2
    Ei = np.array([E0])
    Ee = np.array([E0])
    for _ in range(n):
        Ei = leak_update(Ei, d, h * g, lam, "implicit")
        Ee = leak_update(Ee, d, h * g, lam, "euler")
    assert abs(Ei[0] - d / lam) <= abs(E0 - d / lam)
    if x > 2.0:
        assert abs(Ee[0] - d / lam) > 1e3 * abs(E0 - d / lam)  # Euler's artefact: it blows up


@pytest.mark.parametrize("z, Dhat", [(0.3, 2.0), (0.01, 50.0), (1.5, 0.1)])
def test_exact_delta_matches_an_ode_solver(z, Dhat):
    """δ̇ = −γ_Δ|z|Δ̂/(z² + δ) over one period with z, Δ̂ held, against DOP853."""
    gamma, h, delta0, dmin = 0.1, 0.05, 0.5, 1e-6
    sol = solve_ivp(
        lambda t, d: [-gamma * abs(z) * Dhat / (z * z + d[0])],
        (0.0, h),
        [delta0],
        method="DOP853",
        rtol=1e-12,
        atol=1e-14,
    )
    exact = delta_update(np.array([delta0]), z, abs(z), Dhat, h * gamma, dmin, "exact")[0]
    assert exact == pytest.approx(max(sol.y[0, -1], dmin), rel=1e-9)
    euler = delta_update(np.array([delta0]), z, abs(z), Dhat, h * gamma, dmin, "euler")[0]
    assert abs(euler - sol.y[0, -1]) > abs(exact - sol.y[0, -1])


def test_default_update_and_euler_agree_to_first_order():
    """On the paper case (1 s, timestep = control period = h), the difference between the exact
    and the Euler discretisation of the NN weights and of δ halves with h: measured order ≈ 1
    (0.99–1.06 when written)."""
    diffs = []
    for h in (0.002, 0.001, 0.0005):
        sets = [f"sim.timestep={h}", f"sim.control_period={h}", "scenario.duration=1.0"]
        sets += ["output.compare={}", "output.decimation=1"]
        _, a = _run(PAPER, [*sets, 'controller.params.leakage_update="exact"'])
        _, b = _run(PAPER, [*sets, 'controller.params.leakage_update="euler"'])
        diffs.append(
            [np.max(np.abs(a.internals[k][-1] - b.internals[k][-1])) for k in ("W_norm", "delta")]
        )
    d = np.array(diffs)
    assert np.all(d > 0)
    order = np.log2(d[:-1] / d[1:])
    assert np.all((order > 0.85) & (order < 1.2)), order


@pytest.mark.parametrize(
    "control_period, heading",
    [(0.01, 5.0), (0.005, 5.0), (0.001, 120.0), (0.001, 180.0), (0.01, 180.0)],
)
def test_paper_preset_stays_finite(control_period, heading):
    """No non-finite value with the paper preset for control periods up to 10 ms and heading
    steps up to 180° (explicit Euler diverged to NaN at 4.35 s with h = 10 ms). The paper's
    body-frame split does not converge at 180° (README: beyond 20°); it must stay finite."""
    sets = [
        'controller.preset="paper"',
        "controller.params={}",
        f"sim.control_period={control_period}",
        f"reference.setpoint=[5, 2, 5, 5, 5, {heading}]",
        "output.compare={}",
        "scenario.duration=60.0",
    ]
    scn, res = _run(PAPER, sets)
    assert res.status == "ok", res.status_reason
    for name, arr in res.arrays().items():
        assert np.all(np.isfinite(arr)), name
    if heading <= 5.0:  # the paper's own set-point still converges
        s = summarize(res, scn)
        assert max(abs(v) for v in s["final_pose_error"][:3]) < 0.01


# -- metrics from the motion ---------------------------------------------------------------------
def test_metrics_do_not_depend_on_decimation():
    sums = []
    for dec in (1, 100):
        scn, res = _run(PAPER, [f"output.decimation={dec}", "output.compare={}"])
        sums.append(summarize(res, scn))
    a, b = sums
    assert a["motion_metrics"].startswith("full rate")
    np.testing.assert_allclose(a["iae"], b["iae"], rtol=1e-9, atol=0)
    np.testing.assert_allclose(a["rms_error"], b["rms_error"], rtol=1e-9, atol=0)
    assert a["settling_time"] == b["settling_time"]
    assert a["z_settle_time"] == b["z_settle_time"]


def test_full_rate_metrics_equal_an_independent_computation():
    """With decimation 1 the record holds every step: a trapezoid over it and settle_time() on it
    give the loop's accumulators."""
    scn, res = _run(PAPER, ["output.decimation=1", "output.compare={}", "scenario.duration=40.0"])
    s = summarize(res, scn)
    e = res.e.copy()
    e[:, 3:] = np.rad2deg(e[:, 3:])
    np.testing.assert_allclose(s["iae"], np.trapezoid(np.abs(e), res.t, axis=0), rtol=1e-9)
    z = res.z.copy()
    z[:, 3:] = np.rad2deg(z[:, 3:])
    tol = np.asarray(s["z_settle_time"]["tolerance"])
    assert settle_time(res.t, z, tol) == s["z_settle_time"]["per_dof"]


# -- presets --------------------------------------------------------------------------------------
def _rexrov():
    return describe(load_model(ROV), str(ROV))


def _scaled(v, mass=1.0, thrust=1.0):
    thrusters = tuple(
        dataclasses.replace(t, min_thrust=t.min_thrust * thrust, max_thrust=t.max_thrust * thrust)
        for t in v.thrusters
    )
    return dataclasses.replace(v, M_RB=v.M_RB * mass, M_A=v.M_A * mass, thrusters=thrusters)


def test_robust_preset_follows_its_rule():
    v = _rexrov()
    h = 0.001
    p = robust_preset(ControllerContext(v, h, "dof"))
    m = np.diag(v.M_RB + v.M_A)
    K_expected = np.r_[1.0 * m[:3], 10.0 * m[3:] * math.pi / 180.0]
    np.testing.assert_allclose(p["K"], K_expected, rtol=1e-12)
    # integral action on every DOF: γ_b = 0.2·m on positions, 0.75·K on attitudes; |b̂| ≤ capacity
    np.testing.assert_allclose(p["gamma_b"], np.r_[0.2 * m[:3], 0.75 * K_expected[3:]])
    cap = _capacity(v)
    np.testing.assert_allclose(p["b_limit"], cap, rtol=1e-9)
    # the position PID K ė + (λK + γ_b) e + λγ_b ∫e is Hurwitz (Routh, independently)
    for i in range(3):
        K, gb, lam = p["K"][i], p["gamma_b"][i], 0.7
        roots = np.roots([m[i], K, lam * K + gb, lam * gb])
        assert np.all(roots.real < 0), roots
    # twice the mass: twice K; the boundary layer (∝ K/m) and the projection (∝ capacity) stay
    p2 = robust_preset(ControllerContext(_scaled(v, mass=2.0), h, "dof"))
    np.testing.assert_allclose(p2["K"], 2.0 * np.asarray(p["K"]), rtol=1e-12)
    np.testing.assert_allclose(p2["tau_width"], p["tau_width"], rtol=1e-12)
    np.testing.assert_allclose(p2["d_max"], p["d_max"], rtol=1e-12)
    # half the thrust: half the projection bound, half the width, half γ_d
    p3 = robust_preset(ControllerContext(_scaled(v, thrust=0.5), h, "dof"))
    np.testing.assert_allclose(p3["d_max"], 0.5 * np.asarray(p["d_max"]), rtol=1e-9)
    np.testing.assert_allclose(p3["tau_width"], 0.5 * np.asarray(p["tau_width"]), rtol=1e-9)
    assert p3["gamma_d"] == pytest.approx(0.5 * p["gamma_d"], rel=1e-9)
    # the width follows the control period: w = d_max·K/(m·0.1/h)
    np.testing.assert_allclose(p["tau_width"], 0.2 * cap * np.r_[1.0, 1, 1, 10, 10, 10] * h / 0.1)
    p4 = robust_preset(ControllerContext(v, 10 * h, "dof"))
    np.testing.assert_allclose(p4["tau_width"], 10 * np.asarray(p["tau_width"]), rtol=1e-12)
    # a long control period caps the attitude rate gain K/m at 1/(h/0.25) (here 5 1/s at 50 ms)
    p5 = robust_preset(ControllerContext(v, 0.05, "dof"))
    np.testing.assert_allclose(p5["K"][3:], 5.0 * m[3:] * math.pi / 180.0, rtol=1e-12)
    # a dead-zone on each thruster: the same DOF-space compensator (measured better, see the rule)
    pt = robust_preset(ControllerContext(v, h, "thruster"))
    assert pt["compensator_at"] == "dof" and pt["tau_width"] == p["tau_width"]
    assert p["membership_filter"] == 0.0  # noise-free sensors: no filter
    pn = robust_preset(ControllerContext(v, h, "dof", (0.005, 0.05, 0.01)))
    assert pn["membership_filter"] == pytest.approx(0.03)


def _capacity(v):
    """Per-DOF capacity by hand for symmetric limits: c_i = u_max / max_j |(TAM⁺)_ji|."""
    lim = np.array([t.max_thrust for t in v.thrusters])
    assert np.allclose(lim, [-t.min_thrust for t in v.thrusters])
    pinv = np.linalg.pinv(np.asarray(v.tam))
    return np.array([np.min(lim / np.abs(pinv[:, i])) for i in range(6)])


def test_pid_default_preset_follows_its_rule():
    v = _scaled(_rexrov(), mass=3.0)
    p = PIDController.presets["default"].rule(ControllerContext(v, 0.001))
    m = np.diag(v.M_RB + v.M_A)
    wn = np.r_[np.full(3, 0.85), np.full(3, 5.0)]
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]
    np.testing.assert_allclose(p["Kp"], m * wn**2 * per, rtol=1e-12)
    np.testing.assert_allclose(p["Kd"], 2 * m * wn * per, rtol=1e-12)
    Ti = np.r_[np.full(3, 5.0), np.full(3, 3.3)]
    np.testing.assert_allclose(p["Ki"], m * wn**2 * per / Ti, rtol=1e-12)
    np.testing.assert_allclose(p["integral_limit"], _capacity(v), rtol=1e-9)
    # at h = 50 ms the rate bound is 0.25/h = 5 1/s: rotation (2ω = 10) runs at ω = 2.5 rad/s,
    # the same loop shape in twice the time (Kp/4, Ki/8, Kd/2); translation (1.7 1/s) unchanged
    q = PIDController.presets["default"].rule(ControllerContext(v, 0.05))
    f = np.r_[np.ones(3), np.full(3, 0.5)]
    np.testing.assert_allclose(q["Kp"], np.asarray(p["Kp"]) * f**2, rtol=1e-12)
    np.testing.assert_allclose(q["Ki"], np.asarray(p["Ki"]) * f**3, rtol=1e-12)
    np.testing.assert_allclose(q["Kd"], np.asarray(p["Kd"]) * f, rtol=1e-12)
    # tuned: the multipliers, then the same bound (Kd_att × 1.82 → capped at 5 1/s at 50 ms)
    t = PIDController.presets["tuned"].rule(ControllerContext(v, 0.05))
    np.testing.assert_allclose(np.asarray(t["Kd"])[3:] / (m[3:] * per[3:]), 5.0, rtol=1e-12)


def test_smc_default_preset_follows_its_rule():
    """The rule derived by hand: b_max = 1/(h/0.25 + τ_rotor) = 250 1/s at h = 1 ms (linear
    thrusters); K_d = 1.1·m, 10·m per deg; K_s = 0.08·c (+ B·BG·sin 10° on roll and pitch);
    φ = K_s/(b_max·m − K_d) so the in-layer rate gain (K_s/φ + K_d)/m is b_max;
    K_i = b_max·m·λ/2; |b̂| ≤ c."""
    from uvdp_mj.controllers.smc import SMCController

    v = _rexrov()
    p = SMCController.presets["default"].rule(ControllerContext(v, 0.001))
    m = np.diag(v.M_RB + v.M_A)
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]
    cap = _capacity(v)
    K_d = m * np.r_[1.1, 1.1, 1.1, 10.0, 10.0, 10.0] * per
    bg = 0.3  # the model's r_b is 0.3 m above r_g
    K_s = 0.08 * cap + np.r_[0, 0, 0, 1, 1, 0] * v.rho * v.g * v.volume * bg * math.sin(0.17453292)
    b_max = 250.0
    phi = K_s / (b_max * m * per - K_d)
    np.testing.assert_allclose(p["K_d"], K_d, rtol=1e-12)
    np.testing.assert_allclose(p["K_s"], K_s, rtol=1e-6)
    np.testing.assert_allclose(p["phi"], phi, rtol=1e-6)
    np.testing.assert_allclose(p["K_i"], b_max * m * per * 0.7 / 2.0, rtol=1e-9)
    np.testing.assert_allclose(p["b_max"], cap, rtol=1e-9)
    assert p["lam"] == 0.7
    # h = 10 ms: the layer widens 10×; h·(K_s/φ + K_d)/m stays 0.25 (the sampled pole 0.75)
    q = SMCController.presets["default"].rule(ControllerContext(v, 0.01))
    b = (np.asarray(q["K_s"]) / np.asarray(q["phi"]) + np.asarray(q["K_d"])) / (m * per)
    np.testing.assert_allclose(b * 0.01, 0.25, rtol=1e-9)


@pytest.mark.parametrize("bh", [0.25, 0.9, 1.5, 2.1])
def test_sampled_rate_loop_bound(bh):
    """max_rate_gain's derivation checked by an independent discretisation: a unit mass under
    the PD u = −b ẏ − k y (k = λb, λ = 0.7) held over h (ZOH, scipy's expm of the augmented
    matrix): its fast (rate) pole is real and positive for bh < 1, negative (a period-2 chatter)
    for 1 < bh < 2, outside the unit circle beyond 2; the bound bh = 0.25 puts it at ≈ 0.75.
    The slow pole (≈ 1 − λh) stays real and inside."""
    from scipy.linalg import expm
    from uvdp_mj.controllers.common import HW_LIMIT

    h = 0.001
    b = bh / h
    k = 0.7 * b
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    aug = expm(np.block([[A, B], [np.zeros((1, 3))]]) * h)
    Phi, Gam = aug[:2, :2], aug[:2, 2:]
    poles = np.linalg.eigvals(Phi - Gam @ np.array([[k, b]]))
    assert np.all(np.abs(poles.imag) < 1e-9)
    fast = poles[np.argmax(np.abs(1.0 - poles))].real
    if bh < 1.0:
        assert 0 < fast < 1
    elif bh < 2.0:
        assert -1 < fast < 0  # period-2 chatter
    else:
        assert fast < -1
    if bh == HW_LIMIT:
        assert fast == pytest.approx(0.75, abs=2e-3)


def test_ctpid_default_rate_bound():
    from uvdp_mj.controllers.ctpid import CTPIDController

    v = _rexrov()
    p = CTPIDController.presets["default"].rule(ControllerContext(v, 0.001))
    np.testing.assert_allclose(p["wn"], [0.85, 0.85, 0.85, 5.0, 5.0, 5.0])
    np.testing.assert_allclose(p["accel_limit"], _capacity(v) / np.diag(v.M_RB + v.M_A))
    q = CTPIDController.presets["default"].rule(ControllerContext(v, 0.05))  # b_max = 5 1/s
    np.testing.assert_allclose(q["wn"], [0.85, 0.85, 0.85, 2.5, 2.5, 2.5])


def test_preset_in_a_scenario_params_override_and_auto(tmp_path):
    text = PAPER.read_text()
    start = text.index("[controller]")
    end = text.index("[expect]")
    body = text[:start] + '[controller]\nname = "drfnn"\npreset = "robust"\n[controller.params]\n'
    body += "K = [1, 2, 3, 4, 5, 6]\n\n" + text[end:]
    body = body.replace("../models/", f"{ROOT}/models/")
    p = tmp_path / "s.toml"
    p.write_text(body)
    from uvdp_mj.simulation import sim

    b = sim.build(uvdp_mj.load_scenario(p, ["scenario.duration=0.01", "output.compare={}"]))
    assert b.controller.params.K == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)  # the override wins
    assert b.controller.params.membership == "smooth"  # the preset's value
    thr = ['plant.deadzone={ level = "thruster" }', "output.compare={}"]
    b = sim.build(uvdp_mj.load_scenario(p, thr))
    assert b.controller.params.compensator_at == "dof" and b.controller.command == "wrench"
    # the paper preset's compensator_at = "auto" follows the plant's dead-zone level
    paper = ['controller.preset="paper"', "controller.params={}"]
    b = sim.build(uvdp_mj.load_scenario(p, paper + ["output.compare={}"]))
    assert b.controller.params.compensator_at == "dof"
    b = sim.build(uvdp_mj.load_scenario(p, paper + thr))
    assert b.controller.params.compensator_at == "thruster" and b.controller.command == "thrusts"
    with pytest.raises(UvdpInputError, match=r"controller\.preset: 'drfnn' has no preset 'nope'"):
        uvdp_mj.load_scenario(p, ['controller.preset="nope"'])
    with pytest.raises(UvdpInputError, match=r"controller\.params\.bogus"):
        uvdp_mj.load_scenario(p, ["controller.params.bogus=1"])


def test_auto_must_be_resolved_before_reset():
    c = DRFNNController(compensator_at="auto")
    with pytest.raises(ValueError, match="compensator_at"):
        c.reset(_rexrov(), np.random.default_rng(0), 0.001)


# -- the robustness cases -------------------------------------------------------------------------
ROBUSTNESS = sorted((ROOT / "scenarios" / "robustness").glob("*.toml"))


@pytest.mark.parametrize("path", ROBUSTNESS, ids=[p.stem for p in ROBUSTNESS])
def test_robustness_case_holds_its_expectations(path):
    scn, res = _run(path, ["output.compare={}"])
    s = summarize(res, scn)
    assert s["passed"], [e for e in s["expectations"] if not e["passed"]]


def test_robust_preset_by_hand_at_the_thrusters_and_rotor_lag_rule():
    """compensator_at = "thruster" given by hand: per-thruster channels by their rule; and the
    attitude boundary layer follows max(h, τ_rotor) (T200 K(s): its dominant lag)."""
    from uvdp_mj.controllers.common import rotor_time_constant, vehicle_scales

    v = _rexrov()
    ctx = ControllerContext(v, 0.001, "thruster")
    vals = DRFNNController.resolve("robust", {"compensator_at": "thruster"}, ctx)
    _, _, thrust = vehicle_scales(v)
    np.testing.assert_allclose(vals["d_max"], 0.2 * thrust)
    np.testing.assert_allclose(vals["tau_width"], 0.2 * thrust * 1.0 * 0.001 / 0.1)
    DRFNNController.from_config(vals).reset(v, np.random.default_rng(0), 0.001)  # 8 channels build
    blue = describe(load_model(ROOT / "models" / "bluerov2_heavy.xml"), "bluerov2")
    tau = rotor_time_constant(blue)
    assert tau > 0.005 and rotor_time_constant(v) == 0.0
    pb = robust_preset(ControllerContext(blue, 0.001, "dof"))
    m, cap, _ = vehicle_scales(blue)
    k = np.r_[np.full(3, 1.0), np.full(3, 10.0)]
    k = np.minimum(k, 1.0 / (0.001 / 0.25 + tau))  # the rate bound with the rotor lag
    h = 0.001 + tau  # every DOF's boundary layer sees the rotor lag
    np.testing.assert_allclose(pb["K"], k * m * np.r_[1, 1, 1, [math.pi / 180.0] * 3])
    np.testing.assert_allclose(pb["tau_width"], 0.2 * cap * k * h / 0.1, rtol=1e-12)


@pytest.mark.parametrize("model", ["rov6dof.xml", "bluerov2_heavy.xml"])
def test_pid_and_smc_without_gains_take_the_default_rule_of_their_vehicle(model):
    """No vehicle's numbers in the dataclasses: gains left out are the default preset's, per vehicle."""
    from uvdp_mj.controllers.smc import SMCController

    v = describe(load_model(ROOT / "models" / model), model)
    for cls in (PIDController, SMCController):
        c = cls()
        c.reset(v, np.random.default_rng(0), 0.001)
        rule = cls.presets["default"].rule(ControllerContext(v, 0.001))
        for k, val in rule.items():
            assert getattr(c.params, k) == pytest.approx(val), (cls.name, k)
