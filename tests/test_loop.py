"""The closed-loop machinery: pre-filter, allocation, thrusters, determinism, divergence."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.control.controller import Controller
from uvdp_mj.control.reference import (
    analytic_step_response,
    prefilter_accel,
    prefilter_step,
    transition_matrices,
)
from uvdp_mj.physics.allocation import allocate, effective_tam
from uvdp_mj.physics.plant import (
    FAULT_EFFICIENCY,
    FAULT_OFF,
    FAULT_STUCK,
    deadzone,
    thruster_update,
)
from uvdp_mj.physics.vehicle import describe, load_model
from uvdp_mj.simulation import assembly
from uvdp_mj.simulation import sim as simmod

MODEL = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"


@pytest.fixture(scope="module")
def vehicle():
    return describe(load_model(MODEL), str(MODEL))


def _scenario(tmp_path, body, name="t"):
    """A scenario from the text after the [scenario] name (the model path is inserted)."""
    model = f'[vehicle]\nmodel = "{MODEL}"\n[reference]'
    return make_scenario(f'[scenario]\nname = "{name}"\n' + body.replace("[reference]", model, 1),
                         keep_expect=True)  # fmt: skip


# -- pre-filter (eq. 6) -------------------------------------------------------------------------------
def test_prefilter_matches_analytic_step_response():
    h = 0.001
    zeta, omega = 3.0, 2.0
    step = np.array([5.0, 2.0, 5.0, 0.1, -0.1, 0.2])
    Phi = transition_matrices(zeta, omega, h)
    z6, w6 = np.full(6, zeta), np.full(6, omega)
    y, yd, ydd = np.zeros(6), np.zeros(6), np.zeros(6)
    prefilter_accel(z6, w6, step, y, yd, ydd)
    np.testing.assert_allclose(ydd, omega**2 * step, rtol=1e-15)  # ÿ_ref(0⁺) = Ω²·step
    worst = 0.0
    for k in range(1, 30001):
        prefilter_step(Phi, z6, w6, step, y, yd, ydd)
        if k % 250 == 0:
            a, b, c = analytic_step_response(zeta, omega, step, k * h)
            worst = max(worst, np.abs(a - y).max(), np.abs(b - yd).max(), np.abs(c - ydd).max())
    assert worst < 1e-6


def test_waypoint_yaw_takes_the_short_way(tmp_path):
    scn = _scenario(
        tmp_path,
        "duration = 30.0\n[reference]\n"
        "waypoints = [[0, 0, 0, 0, 0, 0, 170], [10, 0, 0, 0, 0, 0, -170]]\n"
        '[controller]\nname = "open_loop"\n[output]\ndecimation = 100\n',
    )
    res = simmod.run(scn)
    psi_ref = np.rad2deg(res.eta_ref[:, 5])
    # from 170° to −170° is +20° on the circle, not −340°
    assert psi_ref.max() < 190.5 and psi_ref[-1] == pytest.approx(190.0, abs=0.5)


# -- allocation ----------------------------------------------------------------------------------------
def test_allocation_feasible_exact_infeasible_bounded_and_single_failures(vehicle):
    B = vehicle.tam
    n = B.shape[1]
    lo = np.array([t.min_thrust for t in vehicle.thrusters])
    hi = np.array([t.max_thrust for t in vehicle.thrusters])
    rng = np.random.default_rng(1)
    Bp = np.linalg.pinv(B)
    u = np.zeros(n)
    saturated = 0
    for _ in range(500):
        tau = B @ rng.uniform(lo, hi)  # feasible by construction
        saturated += allocate(tau, B, Bp, lo, hi, u)
        np.testing.assert_allclose(B @ u, tau, atol=1e-6)
        assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
    assert saturated > 20  # the null space was needed, not just TAM⁺
    # minimum norm when unsaturated
    tau = B @ rng.uniform(-100, 100, n)
    allocate(tau, B, Bp, lo, hi, u)
    np.testing.assert_allclose(u, Bp @ tau, rtol=1e-12)
    # infeasible: within limits, and no worse than the best scaled solution
    for _ in range(50):
        tau = B @ rng.uniform(-6000, 6000, n)
        allocate(tau, B, Bp, lo, hi, u)
        assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
        u0 = Bp @ tau
        scaled = u0 * min(1.0, hi[0] / np.abs(u0).max())
        assert np.linalg.norm(B @ u - tau) <= np.linalg.norm(B @ scaled - tau) + 1e-6
    # any single failure: the other seven still reproduce feasible wrenches
    for f in range(n):
        avail = np.ones(n, bool)
        avail[f] = False
        Be, Bep = effective_tam(B, np.ones(n), avail)
        lf, hf = lo.copy(), hi.copy()
        lf[f] = hf[f] = 0.0
        for _ in range(100):
            u_true = rng.uniform(lo, hi) * 0.7
            u_true[f] = 0.0
            tau = B @ u_true
            allocate(tau, Be, Bep, lf, hf, u)
            assert u[f] == 0.0
            np.testing.assert_allclose(B @ u, tau, atol=1e-6)


# -- thrusters -----------------------------------------------------------------------------------------
def test_deadzone_is_eq26_on_both_sides():
    lo, hi = -300.0, 400.0
    for x, want in [(-1000, -700), (-300.0001, -0.0001), (-300, 0), (0, 0), (399.9, 0),
                    (400, 0), (400.5, 0.5), (1000, 600)]:  # fmt: skip
        assert deadzone(float(x), lo, hi) == pytest.approx(want, abs=1e-9)


def test_lagged_thruster_follows_first_order_response_and_faults():
    h, T = 0.001, 0.05
    n = 4
    cmd = np.array([1000.0, -500.0, 800.0, 800.0])
    motor, out = np.zeros(n), np.zeros(n)
    alpha = np.full(n, 1.0 - math.exp(-h / T))
    kinds = np.array([-1.0, -1.0, FAULT_EFFICIENCY, FAULT_STUCK])
    vals = np.array([0.0, 0.0, 0.5, 123.0])
    z = np.zeros(n)
    for k in range(1, 201):
        thruster_update(cmd, z, z, np.full(n, -2000.0), np.full(n, 2000.0), alpha, kinds, vals,
                        motor, out)  # fmt: skip
        want = cmd[:2] * (1.0 - math.exp(-k * h / T))
        np.testing.assert_allclose(out[:2], want, rtol=1e-12)
    assert out[2] == pytest.approx(0.5 * 800.0 * (1.0 - math.exp(-0.2 / T)), rel=1e-12)
    assert out[3] == 123.0
    kinds[0] = FAULT_OFF
    thruster_update(cmd, z, z, np.full(n, -2000.0), np.full(n, 2000.0), alpha, kinds, vals,
                    motor, out)  # fmt: skip
    assert out[0] == 0.0


def test_thruster_deadzone_then_saturation():
    """The thruster layer's order (plant.thruster_update): eq. 26 on the command, then the limit."""
    cmd = np.array([50.0, 100.0, -100.0, -50.0, 3000.0, -3000.0, 2080.0, 2100.0])
    n = cmd.size
    lo, hi = np.full(n, -60.0), np.full(n, 80.0)
    out, motor = np.zeros(n), np.zeros(n)
    thruster_update(cmd, lo, hi, np.full(n, -2000.0), np.full(n, 2000.0), np.ones(n),
                    np.full(n, -1.0), np.zeros(n), motor, out)  # fmt: skip
    np.testing.assert_array_equal(out, [0.0, 20.0, -40.0, 0.0, 2000.0, -2000.0, 2000.0, 2000.0])


# -- whole loop ----------------------------------------------------------------------------------------
OPEN_LOOP = """duration = 3.0
seed = 7
[reference]
setpoint = [1, 0, 0, 0, 0, 10]
[plant.sensors]
position_std = 0.01
attitude_std = 0.1
velocity_std = 0.01
[plant.disturbance]
amplitude = [50, 20, 10, 5, 5, 20]
omega = 0.5
[controller]
name = "open_loop"
[controller.params]
wrench = [[0, 300, -100, 200, 0, 0, 80], [1.5, -100, 0, 0, 30, 0, 0]]
[output]
decimation = 10
"""


def test_same_scenario_and_seed_bit_identical(tmp_path):
    scn = _scenario(tmp_path, OPEN_LOOP)
    a, b = simmod.run(scn), simmod.run(scn)
    for name, arr in a.arrays().items():
        np.testing.assert_array_equal(arr, b.arrays()[name], err_msg=name)
    assert a.accum == b.accum
    other = _scenario(tmp_path, OPEN_LOOP.replace("seed = 7", "seed = 8"), name="u")
    c = simmod.run(other)
    assert not np.array_equal(a.eta_meas, c.eta_meas)  # the seed reaches the sensors


#: the one driver-equality case: every block of the loop at once (the EKF on five sensors with a
#: latency, waves and a Gauss–Markov current, the umbilical, a sinusoidal disturbance, the pid on
#: the estimate at a 10 ms control period), so that each block's wiring in both drivers is compared
EVERY_BLOCK = {
    "scenario__duration": 1.0,
    "plant__waves": {"hs": 2.0, "tp": 9.0, "direction": 30.0, "components": 30, "ramp_time": 0.5},
    "plant__current": {"speed": 0.4, "speed_std": 0.1, "speed_time_constant": 20.0,
                       "direction": 45.0, "direction_std": 10.0, "direction_time_constant": 50.0},
    "plant__tether": {"length": 100.0, "segments": 6, "diameter": 0.03, "mass_per_length": 1.2,
                      "EA": 2.0e7, "attach": [-1.3, 0.0, -0.8], "anchor": [-40.0, 0.0, 40.0],
                      "initial_shape": "catenary"},
    "output__decimation": 10,
}  # fmt: skip


def test_compiled_and_python_drivers_agree_on_every_block():
    """The one test of the two drivers against each other (the physics of each block is checked
    against an oracle elsewhere: tests/test_physics.py, test_tether_loop.py, test_ocean_loop.py,
    test_nav_health.py): the compiled chunk loop and the Python step loop call the same stage
    functions in the same order, so every recorded array, the measurements and the full-rate
    accumulators agree to rounding."""
    scn = make_scenario("scenarios/navigation/rexrov_usbl_ekf.toml", **EVERY_BLOCK)
    a = simmod.run(scn, engine="compiled")
    b = simmod.run(scn, engine="python")
    assert a.status == b.status == "ok"
    assert np.linalg.norm(a.tether_tension, axis=1).min() > 1.0  # the tether pulls
    assert np.abs(a.wave_elevation).max() > 0.01 and np.isfinite(a.nees[1:]).all()
    for name, arr in a.arrays().items():
        scale = max(1.0, float(np.nanmax(np.abs(arr)))) if arr.size else 1.0
        np.testing.assert_allclose(arr, b.arrays()[name], rtol=0, atol=1e-9 * scale,
                                   err_msg=name)  # fmt: skip
    for mc, mp in zip(a.measurements, b.measurements, strict=True):
        np.testing.assert_allclose(mc.value, mp.value, atol=1e-9, equal_nan=True, err_msg=mc.name)
    # the full-rate accumulators too (health included: low-passed TV, saturation counts, NEES)
    assert a.accum.keys() == b.accum.keys() and a.health_inputs == b.health_inputs
    _assert_same_tree(a.accum, b.accum, "accum")


def _assert_same_tree(x, y, where):
    if isinstance(x, dict):
        assert isinstance(y, dict) and x.keys() == y.keys(), where
        for k in x:
            _assert_same_tree(x[k], y[k], f"{where}.{k}")
    else:
        np.testing.assert_allclose(y, x, rtol=1e-9, atol=0, err_msg=where)


class _NaNAfter(Controller):
    name = "nan_after"
    Params = object

    def __init__(self, t_nan):
        self.t_nan = t_nan
        self.params = None

    def reset(self, vehicle, rng, control_period):
        pass

    def step(self, obs):
        return np.full(6, np.nan) if obs.t >= self.t_nan else np.zeros(6)

    @property
    def lam(self):
        return 1.0


def test_nan_from_controller_ends_run_as_diverged(tmp_path):
    scn = _scenario(tmp_path, OPEN_LOOP)
    res = simmod.run(scn, controller=_NaNAfter(1.0))
    assert res.status == "diverged"
    assert res.diverged_at == pytest.approx(1.0, abs=2e-3)
    assert np.all(np.isfinite(res.eta)) and res.t[-1] <= 1.0 + 1e-9


@pytest.mark.parametrize(
    "value, reason",
    [(np.nan, "non-finite"), (2.0 * simmod.VELOCITY_LIMIT, "left the bounds")],
    ids=["nan", "out_of_bounds"],
)
def test_bad_state_injected_mid_run_ends_compiled_run_as_diverged(
    tmp_path, monkeypatch, value, reason
):
    scn = _scenario(tmp_path, OPEN_LOOP)
    monkeypatch.setattr(assembly, "CHUNK", 500)
    sim = simmod.build(scn)

    def inject(frac):
        if frac >= 0.5:
            sim.data.qvel[1] = value

    res = simmod.execute(sim, progress=inject)
    assert res.status == "diverged"
    assert res.diverged_at == pytest.approx(1.5, abs=2e-3)
    assert reason in res.status_reason
    assert np.all(np.isfinite(res.eta)) and np.all(np.isfinite(res.nu))
    assert np.abs(res.nu).max() < simmod.VELOCITY_LIMIT  # the bad state is never recorded


def test_dof_deadzone_and_allocation_in_the_closed_loop():
    """Paper case (DOF dead-zone [−300, 400]): on every recorded step where no thruster is at its
    limit, the wrench the thrusters produce is exactly D(τ_cmd) per DOF (eq. 26), and TAM·u."""
    path = Path(__file__).resolve().parents[1] / "scenarios" / "paper_case.toml"
    scn = load_scenario(path, ["scenario.duration=20", "output.rerun=false"])
    res = simmod.run(scn)
    tam = describe(load_model(MODEL), str(MODEL)).tam
    free = np.all(np.abs(res.thrust) < 2000.0 - 1e-6, axis=1)
    assert 0.3 < free.mean() < 1.0  # both kinds of step occur in the first 20 s
    dz = np.vectorize(deadzone)(res.tau_cmd, -300.0, 400.0)
    np.testing.assert_allclose(res.tau_applied[free], dz[free], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.tau_applied, res.thrust @ tam.T, rtol=1e-12, atol=1e-9)
    assert np.all(np.abs(res.thrust) <= 2000.0 + 1e-9)


def test_thruster_failure_reallocates(tmp_path):
    body = OPEN_LOOP.replace("[plant.sensors]", '[[plant.faults]]\nthruster = "thruster_4"\n'
                             'at = 0.5\nkind = "off"\n[plant.sensors]')  # fmt: skip
    res = simmod.run(_scenario(tmp_path, body))
    after = res.t > 0.5 + 1e-9
    j = res.thruster_names.index("thruster_4")
    assert np.all(res.thrust[after, j] == 0.0)
    # the other seven still produce the commanded wrench
    np.testing.assert_allclose(res.tau_applied[after], res.tau_cmd[after], atol=1e-6)


@pytest.mark.parametrize(
    "overrides",
    [[], ['controller.params.compensator_at="thruster"', 'plant.deadzone.level="thruster"',
          "plant.deadzone.lower=-60.0", "plant.deadzone.upper=80.0",
          'controller.params.frame="earth"']],
    ids=["paper_case", "thruster_compensator_earth"],
)  # fmt: skip
def test_compiled_drfnn_loop_equals_python_reference(overrides):
    """The compiled closed loop (numba kernel) against the readable numpy ``step()`` in the Python
    loop, through the same plant, over 2 s of the paper case (2000 control steps)."""
    paper = Path(__file__).resolve().parents[1] / "scenarios" / "paper_case.toml"
    scn = load_scenario(
        paper, ["scenario.duration=2.0", "output.compare={}", "output.decimation=1", *overrides]
    )
    a = simmod.run(scn, engine="compiled")
    b = simmod.run(scn, engine="python")
    assert a.status == b.status == "ok"
    for name, arr in a.arrays().items():
        np.testing.assert_allclose(arr, b.arrays()[name], rtol=0, atol=1e-9, err_msg=name)
    # τ is O(10³) N: 1e-9 absolute is ~1e-12 relative
    np.testing.assert_allclose(a.eta, b.eta, rtol=0, atol=1e-12)
    # the health accumulators (low-passed thrust TV, saturation after the transient) agree too
    for key in ("thrust_tv", "thrust_tv_lowpass", "saturated_steps", "post_transient_steps",
                "saturated_steps_per_thruster"):  # fmt: skip
        np.testing.assert_allclose(b.accum[key], a.accum[key], rtol=1e-9, atol=0, err_msg=key)


def test_allocation_passes_a_diverging_command_on_as_nan(vehicle):
    B = vehicle.tam
    lo, hi = np.full(8, -2000.0), np.full(8, 2000.0)
    u = np.zeros(8)
    for tau in (np.array([np.nan, 0, 0, 0, 0, 0]), np.array([0, 0, 0, 8e302, 0, 0])):
        allocate(tau, B, np.linalg.pinv(B), lo, hi, u)
        assert np.all(np.isnan(u))  # the loop's guard then ends the run as diverged


def test_final_state_recorded_and_accumulators_cover_every_applied_step(tmp_path):
    """Duration 1.005 s with decimation 10: the last row is t = 1.005 s. A 1500 N kick in the first
    step only: max |u| = 1500, energy = Σ u²·h over the 1005 applied steps (hand computation)."""
    scn = _scenario(
        tmp_path,
        "duration = 1.005\n[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n"
        '[controller]\nname = "open_loop"\n[controller.params]\n'
        "thrust = [[0, 1500, 0, 0, 0, 0, 0, 0, 0], [0.001, 100, 0, 0, 0, 0, 0, 0, 0]]\n"
        "[output]\ndecimation = 10\n",
    )
    res = simmod.run(scn)
    assert res.t[-1] == pytest.approx(1.005, abs=1e-12) and res.t[-2] == pytest.approx(1.0)
    assert res.accum["max_abs_thrust"] == 1500.0
    h = 0.001
    assert res.accum["thrust_energy"] == pytest.approx((1500.0**2 + 1004 * 100.0**2) * h, rel=1e-12)
    assert res.accum["thrust_tv"] == pytest.approx(1500.0 + 1400.0, rel=1e-12)


def test_duration_must_be_whole_steps(tmp_path):
    from uvdp_mj.core.errors import UvdpInputError

    for bad in ("0.0004", "0.0015"):
        with pytest.raises(UvdpInputError, match="scenario.duration"):
            _scenario(tmp_path, f"duration = {bad}\n[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n"
                      '[controller]\nname = "open_loop"\n')  # fmt: skip


def test_out_of_range_fault_and_pitch_are_bad_input(tmp_path):
    from uvdp_mj.core.errors import UvdpInputError

    body = ("duration = 1.0\n[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n"
            '[[plant.faults]]\nthruster = 0\nat = 0.5\nkind = "stuck"\nvalue = 1e12\n'
            '[controller]\nname = "open_loop"\n')  # fmt: skip
    with pytest.raises(UvdpInputError, match=r"plant.faults\[0\].value"):
        simmod.run(_scenario(tmp_path, body))
    body = "duration = 1.0\n[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n" + (
        '[controller]\nname = "open_loop"\n'
    )
    text = body.replace(
        "[reference]", "[vehicle]\ninitial_pose = [0, 0, 0, 0, 100, 0]\n[reference]"
    )
    p = tmp_path / "p.toml"
    p.write_text(
        f'[scenario]\nname = "p"\n{text}'.replace("[vehicle]\n", f'[vehicle]\nmodel = "{MODEL}"\n')
    )
    with pytest.raises(UvdpInputError, match="vehicle.initial_pose"):
        load_scenario(p)


def test_body_frame_beyond_its_measured_heading_warns():
    path = Path(__file__).resolve().parents[1] / "scenarios" / "paper_case.toml"
    far = ["reference.setpoint=[5, 2, 5, 5, 5, 30]"]
    with pytest.warns(UserWarning, match='frame = "body" with a heading of 30°'):
        simmod.build(load_scenario(path, far))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        simmod.build(load_scenario(path))  # ψ_d = 5°
        simmod.build(load_scenario(path, [*far, 'controller.params.frame="earth"']))
