"""The drfnn ``robust`` rule of issue 29 (controllers/drfnn.py: robust_preset) and what it uses:
saturation-aware adaptation, the robust term's bound and boundary layer, the noise-aware rate bound
(controllers/common.py: rate_bound), the ControllerContext the scenario fills in
(uvdp_mj/simulation/assembly.py: controller_context), and one closed loop that failed before."""

from __future__ import annotations

import functools
import math
import types
from pathlib import Path

import numpy as np
import pytest
from uvdp_mj.controllers.common import rate_bound, vehicle_scales
from uvdp_mj.controllers.drfnn import DRFNNController, drfnn_kernel

from tests.test_drfnn import TAM, random_obs
from uvdp_mj.control.controller import ControllerContext
from uvdp_mj.physics.allocation import allocate
from uvdp_mj.simulation.assembly import controller_context

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "scenarios" / "bluerov2_standard" / "harbour_ekf.toml"
H = 1e-3
LIMIT = 2000.0


def _vehicle():
    thr = types.SimpleNamespace(min_thrust=-LIMIT, max_thrust=LIMIT)
    return types.SimpleNamespace(tam=TAM, thrusters=(thr,) * 8, n_thrusters=8, timestep=H)


# large gains so that the random observations saturate the allocation on some steps, not all
FREEZE = dict(
    K=(2e4, 2e4, 2e4, 1500.0, 1500.0, 1500.0),
    membership="smooth",
    tau_width=50.0,
    gamma_b=(5.0, 5.0, 5.0, 50.0, 50.0, 50.0),
    robust_variant="leakage",
    sigma_Delta=0.5,
    Delta_max=(40.0, 40.0, 40.0, 30.0, 30.0, 30.0),
    delta_floor=(0.01, 0.01, 0.01, 2.0, 2.0, 2.0),
    WR0=0.3,
    W0=0.1,
    Delta0=0.5,
    d_plus0=20.0,
    d_minus0=-10.0,
)


def _make(**kw):
    c = DRFNNController(**kw)
    c.reset(_vehicle(), np.random.default_rng(0), H)
    return c


def test_adaptation_freezes_exactly_when_the_allocation_saturates():
    """On every step: frozen ⇔ uvdp_mj.physics.allocation.allocate reports active limits for the
    command (the loop's own allocation, an independent computation); frozen: b̂, d̂±, δ unchanged,
    Δ̂ and W, Wᴿ only leak (Δ̂·e^(−hγ_Δσ_Δ), W·e^(−hγσ|z|)); not frozen: the same update as a
    controller without the option stepped from the same state."""
    rng = np.random.default_rng(7)
    c = _make(freeze_on_saturation=True, **FREEZE)
    p = c.params
    B = TAM.copy()
    B_pinv = np.linalg.pinv(B)
    lo, hi = np.full(8, -LIMIT), np.full(8, LIMIT)
    n_frozen = 0
    for k in range(400):
        obs = random_obs(rng, t=k * H)
        before = {f: getattr(c.state, f).copy() for f in ("W", "WR", "Delta_hat", "delta", "b_hat")}
        before["d_plus"], before["d_minus"] = c.state.d_plus.copy(), c.state.d_minus.copy()
        twin = _make(freeze_on_saturation=False, **FREEZE)
        twin.load_fast_state(c.state.flat())
        cmd = c.step(obs)
        np.testing.assert_array_equal(twin.step(obs), cmd)  # the command does not depend on it
        u = np.zeros(8)
        saturated = allocate(cmd, B, B_pinv, lo, hi, u) == 1
        assert bool(c.internals()["frozen"][0]) == saturated, k
        if saturated:
            n_frozen += 1
            for f in ("b_hat", "delta", "d_plus", "d_minus"):
                np.testing.assert_array_equal(getattr(c.state, f), before[f], err_msg=f)
            decay = math.exp(-H * p.gamma_Delta * p.sigma_Delta)
            np.testing.assert_allclose(c.state.Delta_hat, before["Delta_hat"] * decay, rtol=1e-14)
            z = np.abs(obs.y_ref_dot - obs.eta_dot + p.lam * _err(obs)) * c.unit
            leak = np.exp(-H * p.gamma * p.sigma * z)[:, None]
            np.testing.assert_allclose(c.state.W, before["W"] * leak, rtol=1e-12)
            np.testing.assert_allclose(c.state.WR, before["WR"] * leak, rtol=1e-12)
        else:
            np.testing.assert_allclose(c.state.flat(), twin.state.flat(), rtol=0, atol=0)
    assert 20 <= n_frozen <= 380, n_frozen  # both branches exercised (30 of 400 here)


def _err(obs):
    e = obs.y_ref - obs.eta
    e[3:] = (e[3:] + math.pi) % (2 * math.pi) - math.pi
    return e


@pytest.mark.parametrize("at", ["dof", "thruster"])
def test_freeze_kernel_matches_step(at):
    """The compiled kernel freezes on the same steps and leaves the same state as step()."""
    rng = np.random.default_rng(11)
    kw = dict(FREEZE, compensator_at=at, freeze_on_saturation=True, frame="earth", feedback="kz")
    py = _make(**kw)
    fk = py.fast_kernel()
    state = fk.state.copy()
    cmd = np.zeros(fk.n_cmd)
    internals = np.zeros(sum(fk.internal_sizes.values()))
    frozen = 0
    for k in range(600):
        obs = random_obs(rng, t=k * H)
        expected = py.step(obs)
        drfnn_kernel(obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        np.testing.assert_allclose(cmd, expected, rtol=1e-12, atol=1e-12)
        flat = np.concatenate(list(py.internals().values()))
        np.testing.assert_allclose(internals, flat, rtol=1e-12, atol=1e-12)
        frozen += int(py.internals()["frozen"][0])
    n = py.state.flat().size
    np.testing.assert_allclose(state[:n], py.state.flat(), rtol=1e-12, atol=1e-12)
    assert 0 < frozen < 600


def test_robust_bound_and_boundary_layer():
    """Δ̂ ≤ Delta_max after every step, δ ≥ delta_floor (and δ(0) raised to it); a DOF with
    Delta_max = 0 has no robust term; a compensator channel with d_max = 0 has no compensation."""
    rng = np.random.default_rng(3)
    Dm = (0.2, 0.0, 5.0, 1.0, 0.3, 2.0)
    fl = (0.5, 0.0, 1.0, 4.0, 9.0, 0.0)
    c = _make(Delta_max=Dm, delta_floor=fl, gamma_Delta=50.0, d_max=(30.0, 0.0, 30, 30, 0, 30))
    np.testing.assert_array_equal(c.state.delta, np.maximum(0.5, fl))
    for k in range(300):
        c.step(random_obs(rng, t=k * H))
        assert np.all(c.state.Delta_hat <= np.asarray(Dm))
        assert np.all(c.state.delta >= np.maximum(np.asarray(fl), c.params.delta_min))
    assert np.all(c.internals()["u_s"][[1]] == 0.0)
    assert c.state.Delta_hat[0] == pytest.approx(0.2)  # γ_Δ = 50: at its bound
    assert c.state.Delta_hat[3] == pytest.approx(1.0)
    np.testing.assert_array_equal(c.state.d_plus[[1, 4]], 0.0)
    np.testing.assert_array_equal(c.state.d_minus[[1, 4]], 0.0)


def test_noise_aware_rate_bound_equals_its_formula():
    """rate_bound: b_i = min(1/(h/0.25 + τ), 0.05·c_i/(m_i·σ_ν,i)), σ_ν in m/s and rad/s, from the
    larger of [plant.sensors] and the estimate's std; τ from [plant.thrusters] lag if given."""
    thr = types.SimpleNamespace(min_thrust=-40.0, max_thrust=50.0, model="linear", dynamics=0,
                                time_constant=0.0)  # fmt: skip
    arms = np.array([3.0, -4.0, 2.0, 0.5, -0.8, 1.5])
    M = np.diag([100.0, 110.0, 120.0, 10.0, 20.0, 30.0])
    v = types.SimpleNamespace(tam=np.diag(arms), thrusters=(thr,) * 6, n_thrusters=6, M_RB=M,
                              M_A=0.5 * M)  # fmt: skip
    mass = 1.5 * np.diag(M)
    cap = 40.0 * np.abs(arms)
    h = 0.01
    np.testing.assert_allclose(rate_bound(ControllerContext(v, h)), 1.0 / (h / 0.25), rtol=1e-14)
    ctx = ControllerContext(v, h, sensor_noise=(0.0, 0.0, 0.002), estimate_std=(0.1, 0.5, 0.02),
                            thruster_lag=0.05)  # fmt: skip
    sv = np.r_[np.full(3, 0.02), np.full(3, math.radians(0.02))]
    want = np.minimum(1.0 / (h / 0.25 + 0.05), 0.05 * cap / (mass * sv))
    np.testing.assert_allclose(rate_bound(ctx), want, rtol=1e-14)
    assert np.all(want[:3] < 1.0 / (h / 0.25 + 0.05))  # the noise bound binds on x, y, z here
    m2, c2, _ = vehicle_scales(v)
    np.testing.assert_allclose(m2, mass)
    np.testing.assert_allclose(c2, cap)


def test_harbour_context_carries_noise_lag_and_time_scale():
    """controller_context on the harbour case: the EKF's declared estimate std (USBL 1 % of the
    slant range from the quay, AHRS mean 0.233°, DVL 1 mm/s per beam), the current's 5 s
    correlation time; with the truth observer no estimate std."""
    import uvdp_mj
    from uvdp_mj.physics.vehicle import describe, load_model

    scn = uvdp_mj.load_scenario(HARBOUR)
    nominal = describe(load_model(scn.vehicle.model), str(scn.vehicle.model))
    ctx = controller_context(scn, nominal)
    rng = math.dist((15.0, 0.0, 9.0), (15.0, -15.0, 1.0))
    assert ctx.estimate_std == pytest.approx((0.01 * rng, (0.1 + 0.1 + 0.5) / 3, 0.001))
    assert ctx.disturbance_time_scale == 5.0
    assert ctx.control_period == 0.01 and ctx.thruster_lag is None
    scn2 = uvdp_mj.load_scenario(HARBOUR, {"navigation.observer": "truth"})
    assert controller_context(scn2, nominal).estimate_std is None


@functools.cache
def _harbour(observer: str, T: float = 40.0):
    """The harbour case with drfnn robust on ``observer``, T s: (Result, summary)."""
    import uvdp_mj
    from uvdp_mj.simulation.metrics import summarize
    from uvdp_mj.simulation.sim import run

    scn = uvdp_mj.load_scenario(
        HARBOUR,
        {
            "controller.name": "drfnn",
            "controller.preset": "robust",
            "navigation.observer": observer,
            "scenario.duration": T,
            "expect.duration": T,
        },
    )
    r = run(scn)
    return r, summarize(r, scn)


@pytest.mark.parametrize("observer", ["truth", "ekf"])
def test_robust_holds_the_standard_bluerov2_in_a_gauss_markov_current(observer):
    """Issue 29's harbour case, 40 s: standard BlueROV2 (pitch passive), Gauss–Markov current
    0.3 ± 0.05 m/s (5 s), 30 m tether, 10 ms control at 0.5 ms physics. Before (the old rule):
    the robust term's Δ̂ grew past the roll and yaw capacity (δ → 0 made u_s a relay of amplitude
    Δ̂), 32–53 % of the time at a thrust limit, yaw 19° off (truth) — now within the issue's
    harbour bars: horizontal RMS after 10 s ≤ 0.15 m, no thruster at a limit."""
    r, _ = _harbour(observer)
    k = r.t > 10.0
    e = r.eta - r.setpoint
    hor = np.hypot(e[k, 0], e[k, 1])
    assert np.sqrt(np.mean(hor**2)) <= 0.15
    assert abs(math.degrees(e[-1, 5])) <= 3.0 and abs(math.degrees(e[-1, 3])) <= 3.0
    assert np.max(np.abs(r.thrust[k])) < 0.9 * 51.5  # far from the T200's forward limit


@pytest.mark.parametrize("model", ["bluerov2_heavy.xml", "bluerov2.xml", "rov6dof.xml"])
def test_thruster_dead_band_inverse_equals_the_dead_band(model):
    """Issue 29 item 2: with the dead-zone on each thruster, preset "deadband" inverts each
    thruster's specified dead-band after the allocation: D(u + τ_F(u)) = u outside the layer
    (|u| ≥ 5 w_j), D the dead-zone of eq. 26 written out here, τ_F the controller's own rule."""
    from uvdp_mj.controllers.drfnn import compensator_rule, deadband_preset, robust_preset

    from uvdp_mj.physics.vehicle import describe, load_model

    v = describe(load_model(ROOT / "models" / model), model)
    p = deadband_preset(ControllerContext(v, 0.01, "thruster"))
    lo = np.array([t.deadzone_lower for t in v.thrusters])
    hi = np.array([t.deadzone_upper for t in v.thrusters])
    assert p["compensator_at"] == "thruster" and p["gamma_d"] == 0.0
    assert p["use_robust"] is False  # no relay u_s = Δ̂·sign(z) on top of the known inverse
    np.testing.assert_array_equal(p["d_plus0"], hi)
    np.testing.assert_array_equal(p["d_minus0"], lo)
    w = np.asarray(p["tau_width"])
    c = DRFNNController.from_config(
        DRFNNController.resolve("deadband", {}, ControllerContext(v, 0.01, "thruster"))
    )
    c.reset(v, np.random.default_rng(0), 0.01)
    np.testing.assert_array_equal(c.state.d_plus, hi)
    for s in (-1.0, 1.0):
        for mult in (5.0, 20.0, 100.0):
            u = s * mult * w
            tau_F, _, _ = compensator_rule(u, c.state.d_plus, c.state.d_minus, w)
            x = u + tau_F
            applied = np.where(x > hi, x - hi, np.where(x < lo, x - lo, 0.0))  # eq. 26
            np.testing.assert_allclose(applied, u, atol=1e-3 * np.max(hi - lo))
    # robust keeps its DOF-space compensator; without the thruster-level dead-zone, deadband is
    # robust
    assert robust_preset(ControllerContext(v, 0.01, "thruster"))["compensator_at"] == "dof"
    ctx = ControllerContext(v, 0.01, "dof")
    assert deadband_preset(ctx) == robust_preset(ctx)


def test_robust_on_the_ekf_moves_the_thrusters_no_more_than_10x_the_truth():
    """Issue 29 item 1 on the harbour case (40 s, 10 ms, T200 lag 76 ms): drfnn robust's thrust
    total variation on the EKF ≤ 10× the same run on the truth, no chatter, horizontal RMS no
    worse than 1.5× the truth's. Before (derivative filter 1/(4b) on roll and yaw, whose rate
    bandwidth sits at b_max): a 3 Hz attitude limit cycle, 50–56× the truth's TV, chatter 24; the
    rule's filter now fits the rate loop's lag budget (``rate_filter_time``): 0 on roll and yaw."""
    rt, st = _harbour("truth")
    re_, se = _harbour("ekf")
    assert se["thrust_tv"] <= 10.0 * st["thrust_tv"], (se["thrust_tv"], st["thrust_tv"])
    assert se["health"]["chatter_index"] <= 30.0
    k = rt.t > 10.0

    def rms(r):
        e = r.eta[k] - r.setpoint[k]
        return float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))

    assert rms(re_) <= 1.5 * rms(rt) + 0.01, (rms(re_), rms(rt))
    p = re_.controller_params
    assert p["rate_filter"][3] == 0.0 and p["rate_filter"][5] == 0.0  # roll, yaw at b_max
    assert p["rate_filter"][0] == pytest.approx(0.25)  # x: k = 1 1/s, pole at 4 1/s


def test_rate_filter_time_is_its_formula():
    """rate_filter_time: T_f,i = min(1/(4 b_i), max(0, 1/b_i − (h/0.25 + τ))) with declared noise,
    0 without, 0 where b = 0; hand values at h = 10 ms, τ = 0.05 s (lag sum 0.09 s)."""
    from uvdp_mj.controllers.drfnn import rate_filter_time

    thr = types.SimpleNamespace(min_thrust=-40.0, max_thrust=50.0, model="linear", dynamics=0,
                                time_constant=0.0)  # fmt: skip
    v = types.SimpleNamespace(tam=np.eye(6), thrusters=(thr,) * 6, n_thrusters=6,
                              M_RB=np.eye(6), M_A=np.zeros((6, 6)))  # fmt: skip
    b = np.array([1.0, 2.0, 10.0, 1.0 / 0.09, 20.0, 0.0])
    noisy = ControllerContext(v, 0.01, estimate_std=(0.01, 0.1, 0.001), thruster_lag=0.05)
    want = [0.25, 0.125, 0.01, 0.0, 0.0, 0.0]  # 1/(4b) fits; 0.1 − 0.09; at the bound; beyond
    np.testing.assert_allclose(rate_filter_time(noisy, b), want, rtol=1e-12, atol=1e-15)
    quiet = ControllerContext(v, 0.01, thruster_lag=0.05)
    np.testing.assert_array_equal(rate_filter_time(quiet, b), 0.0)


def test_robust_ends_within_1cm_on_the_heavy_with_a_dead_band_on_each_thruster(tmp_path):
    """Issue 29 item 2: BlueROV2 Heavy, the T200 dead-band on each thruster left to the controller
    (plant.deadzone.level = "thruster"), 0.2 m/s beam current, the vehicle family's 45° turn + 1 m,
    1 ms, 60 s: within 1 cm and 0.2° at the end (measured 4.4 mm). Before (γ_b = 0.2·m on the
    positions): the loop hunted through two thrusters' bands, 25 mm off at 60 s (41 mm at 54 s)."""
    from uvdp_mj.studies.vehicle_family import family, run_case

    (member,) = family(tmp_path, scales=(), shipped=("bluerov2_heavy",), hex10=False)
    r = run_case(member, "heading_offset", "drfnn", "robust", tmp_path, deadzone="thruster")
    assert r["status"] == "ok"
    assert r["pos_err"] <= 0.01 and r["att_err"] <= 0.2, r


def test_robust_ends_within_0p2deg_with_the_dead_band_on_each_dof(tmp_path):
    """Item 2 measured on the other level: the standard BlueROV2 with a −3.0/+3.9 N (N·m) dead-zone
    on each DOF command (plant.deadzone.level = "dof"), 0.2 m/s beam current, 1 ms, 60 s: within
    1 cm and 0.2° at the end (measured 1.7 mm / 0.0006°). Before (γ_d = 0.03·c at every level):
    0.565° off in attitude (a 3.9 N·m band is 44 % of the roll capacity, 8.9 N·m)."""
    from uvdp_mj.studies.vehicle_family import family, run_case

    (member,) = family(tmp_path, scales=(), shipped=("bluerov2",), hex10=False)
    sets = ["plant.deadzone.lower=-3.0", "plant.deadzone.upper=3.9"]
    r = run_case(member, "beam_current", "drfnn", "robust", tmp_path, deadzone="dof", sets=sets)
    assert r["status"] == "ok"
    assert r["pos_err"] <= 0.01 and r["att_err"] <= 0.2, r


def test_deadband_preset_does_not_relay_after_the_turn(tmp_path):
    """Preset "deadband" on the BlueROV2 Heavy with the T200 dead-band on each thruster, the
    family's 45° turn + 1 m in a 0.2 m/s beam current, 1 ms, 60 s: within 1 cm / 0.2° and a thrust
    TV of the order of pid default's (44 N; measured 56.5 N). Before (with the robust term): the
    roll's u_s = Δ̂·sign(z) relayed the vertical thrusters, TV 5.5e4 N."""
    from uvdp_mj.studies.vehicle_family import family, run_case

    (member,) = family(tmp_path, scales=(), shipped=("bluerov2_heavy",), hex10=False)
    r = run_case(member, "heading_offset", "drfnn", "deadband", tmp_path, deadzone="thruster")
    assert r["status"] == "ok"
    assert r["pos_err"] <= 0.01 and r["att_err"] <= 0.2, r
    assert r["tv"] <= 200.0, r


def _grid_cell(observer: str, sets: dict | None = None, T: float = 40.0):
    """tools/preset_grid.py's cell: the standard BlueROV2 in a constant 0.2 m/s current, 10 ms."""
    import importlib.util
    import tempfile

    import uvdp_mj
    from uvdp_mj.simulation.metrics import summarize
    from uvdp_mj.simulation.sim import run

    spec = importlib.util.spec_from_file_location("preset_grid", ROOT / "tools" / "preset_grid.py")
    grid = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(grid)
    text = grid.scenario_text("bluerov2", "constant", 0.01, observer, "drfnn:robust", 0, T)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cell.toml"
        path.write_text(text)
        scn = uvdp_mj.load_scenario(path, sets or {})
    r = run(scn)
    return r, summarize(r, scn)


def test_robust_term_leaks_by_the_declared_noise_on_the_ekf():
    """The grid's constant-current EKF cell (standard BlueROV2, 10 ms, 80 s; no disturbance time
    scale): Δ̂'s leakage time is bounded by the declared noise (γ_Δ·T_leak·E|z| ≤ 0.1·Δ_max), so
    the robust term does not grow to Δ_max and relay: thrust TV on the EKF ≤ 10× the truth's
    (measured 3.6×), chatter ≤ 30 (16). Before (T_leak = 1000 s): Δ̂ at Δ_max in roll and yaw,
    u_s a relay once Δ̂ has grown, 127× the truth's TV at 80 s (315× at 120 s), chatter 45."""
    rt, st = _grid_cell("truth", T=80.0)
    re_, se = _grid_cell("ekf", T=80.0)
    T_leak = 1.0 / (re_.controller_params["gamma_Delta"] * re_.controller_params["sigma_Delta"])
    assert 1.0 / 0.7 <= T_leak < 20.0, T_leak
    assert se["thrust_tv"] <= 10.0 * st["thrust_tv"], (se["thrust_tv"], st["thrust_tv"])
    assert se["health"]["chatter_index"] <= 30.0
