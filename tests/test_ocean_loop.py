"""Issue 12: the ocean (uvdp_mj.physics.ocean) in the plant and the loop — schema, recorded series, physics.

The ocean module's own statistics against theory are tests/test_ocean.py: the realised elevation
spectrum against JONSWAP (``test_elevation_variance_and_peak``: variance within 10 %, peak within
5 %), the particle-velocity variance at depth against ∫S ω² e^(−2kz) dω and its finite-depth form
(``test_velocity_variance_deep`` / ``_finite_depth``) and the Gauss–Markov mean, variance and
correlation time (``test_gauss_markov_statistics``). Here: that the scenario keys reach those
objects, that the loop applies them (a neutrally buoyant body moves with the fluid), that two
runs with one seed agree bit for bit, and that a constant current is unchanged. The two
drivers (compiled, Python) are compared once, on every block at once: tests/test_loop.py.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics.plant import hydro_qfrc, hydro_qfrc_fluid
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation.metrics import check_expectations, summarize
from uvdp_mj.simulation.store import load_timeseries

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "rov6dof.xml"
WAVE_SCENARIOS = sorted((ROOT / "scenarios" / "waves").glob("*.toml"))

BASE = """
[scenario]
name = "{name}"
duration = {duration}
seed = {seed}

[sim]
timestep = 0.001
control_period = 0.001

[vehicle]
model = "{model}"
initial_pose = [0, 0, 10, 0, 0, 0]

{plant}

[reference]
setpoint = [0, 0, 10, 0, 0, 0]

[controller]
{controller}

[output]
rerun = false
plots = false
decimation = {decimation}
"""

WAVES = """
[plant.waves]
hs = 2.0
tp = 9.0
direction = 30.0
components = 60
ramp_time = 1.0
"""

GM_CURRENT = """
[plant.current]
speed = 0.5
speed_std = 0.1
speed_time_constant = 20.0
speed_min = 0.1
speed_max = 0.9
direction = 45.0
direction_std = 10.0
direction_time_constant = 50.0
"""

PID = 'name = "pid"\npreset = "default"'
OPEN_LOOP = 'name = "open_loop"\n[controller.params]\nwrench = [[0, 0, 0, 0, 0, 0, 0]]'


def _scenario(tmp_path, *, plant="", controller=PID, duration=3.0, seed=0, decimation=1,
              model=MODEL, name="t", overrides=None):  # fmt: skip
    text = BASE.format(name=name, duration=duration, seed=seed, model=model, plant=plant,
                       controller=controller, decimation=decimation)  # fmt: skip
    return make_scenario(text, keep_expect=True, sets=overrides or ())


# -- schema ------------------------------------------------------------------------------------------
def test_wave_and_current_keys_and_defaults(tmp_path):
    scn = _scenario(tmp_path, plant="[plant.waves]\nhs = 1.0\ntp = 8.0")
    w = scn.plant.waves
    assert (w.gamma, w.direction, w.spreading, w.components, w.water_depth, w.ramp_time) == (
        3.3, 0.0, None, 100, None, None
    )  # fmt: skip
    sim = simmod.build(scn)
    assert sim.sea.n_components == 100 and sim.sea.ramp_time == 16.0  # 2·Tp
    assert sim.current is None
    scn = _scenario(tmp_path, plant=GM_CURRENT)
    c = simmod.build(scn).current
    assert c.speed.mean == 0.5 and c.speed.std == 0.1 and c.speed.time_constant == 20.0
    assert c.direction.mean == pytest.approx(math.radians(45.0))
    assert c.direction.std == pytest.approx(math.radians(10.0))
    assert (c.speed.lower, c.speed.upper) == (0.1, 0.9)
    # the default scenario: no ocean objects at all
    assert simmod.build(_scenario(tmp_path)).sea is None


@pytest.mark.parametrize(
    "plant, key",
    [
        ("[plant.waves]\ntp = 8.0", "plant.waves.hs"),
        ("[plant.waves]\nhs = 1.0\ntp = 8.0\ncomponents = 0", "plant.waves.components"),
        ("[plant.waves]\nhs = 1.0\ntp = 8.0\ngamma = 0.5", "plant.waves.gamma"),
        ("[plant.waves]\nhs = 1.0\ntp = -1.0", "plant.waves.tp"),
        ("[plant.waves]\nhs = 1.0\ntp = 8.0\nheight = 2", "plant.waves.height"),
        ("[plant.current]\nspeed = 0.5\nspeed_std = 0.1", "speed_time_constant"),
        ("[plant.current]\nspeed = 1.5\nspeed_max = 1.0", "plant.current.speed_max"),
        ("[plant.current]\ndirection = 20.0", "plant.current: speed: required with direction"),
        ("[plant.current]\nspeed = 0.5\nvelocity = [0.1, 0, 0]", "velocity"),
    ],
)
def test_bad_ocean_keys_are_named(tmp_path, plant, key):
    with pytest.raises(UvdpInputError) as exc:
        _scenario(tmp_path, plant=plant)
    assert key in str(exc.value)


def test_cli_exit_code_2_on_a_bad_wave_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(BASE.format(name="bad", duration=1.0, seed=0, model=MODEL, plant=WAVES,
                             controller=PID, decimation=10))  # fmt: skip
    cli = Path(sys.executable).with_name("uvdp")
    out = subprocess.run(
        [str(cli), "run", str(p), "--set", "plant.waves.hs=-1", "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert "plant.waves.hs" in out.stderr and "Traceback" not in out.stderr


# -- the recorded fluid, both engines, seeds ----------------------------------------------------------
def test_recorded_fluid_is_the_ocean_at_the_vehicle(tmp_path):
    scn = _scenario(tmp_path, plant=WAVES + GM_CURRENT, duration=4.0)
    sim = simmod.build(scn)
    res = simmod.execute(sim)
    assert res.status == "ok"
    speed, beta = sim.current.series(sim.n_steps + 1, scn.sim.timestep)
    k = np.rint(res.t / scn.sim.timestep).astype(int)
    for row in range(0, len(res.t), 97):
        eta_w, v_w, _ = sim.sea.kinematics(res.t[row], res.eta[row, :3])
        v_c = speed[k[row]] * np.array([math.cos(beta[k[row]]), math.sin(beta[k[row]]), 0.0])
        np.testing.assert_allclose(res.fluid_velocity[row], v_c + v_w, rtol=0, atol=1e-12)
        assert res.wave_elevation[row] == pytest.approx(eta_w, abs=1e-12)
    assert res.waves["hs"] == 2.0 and len(res.waves["amp"]) == 60
    assert np.all(res.wave_elevation[res.t == 0.0] == 0.0)  # the ramp starts from a calm sea


def test_same_seed_bit_identical_other_seed_not(tmp_path):
    plant = WAVES.replace("components = 60", "components = 30\nspreading = 4.0") + GM_CURRENT
    a = simmod.run(_scenario(tmp_path, plant=plant, duration=1.5, name="a"))
    b = simmod.run(_scenario(tmp_path, plant=plant, duration=1.5, name="b"))
    for name, arr in a.arrays().items():
        np.testing.assert_array_equal(arr, b.arrays()[name], err_msg=name)
    assert a.waves == b.waves
    c = simmod.run(_scenario(tmp_path, plant=plant, duration=1.5, name="c", seed=1))
    assert not np.array_equal(a.wave_elevation, c.wave_elevation)
    assert not np.array_equal(a.fluid_velocity, c.fluid_velocity)


def test_scenario_current_has_the_gauss_markov_statistics(tmp_path):
    """The Current built from the scenario keys (deg → rad, s) has the requested mean, std and
    correlation time within 10 % (the loop sees exactly this sequence, see above)."""
    plant = GM_CURRENT.replace("speed_min = 0.1", "speed_min = 0.0").replace(
        "speed_max = 0.9", "speed_max = 2.0"
    )
    current = simmod.build(_scenario(tmp_path, plant=plant)).current
    h = 0.5
    speed, beta = current.series(2_000_000, h)  # 10⁶ s: 5·10⁴ speed correlation times
    for x, mean, std, tau in ((speed, 0.5, 0.1, 20.0), (np.degrees(beta), 45.0, 10.0, 50.0)):
        assert abs(x.mean() - mean) < 0.1 * std
        assert abs(x.std() / std - 1.0) < 0.1
        d = x - x.mean()
        lag = int(round(tau / h))
        rho = np.dot(d[:-lag], d[lag:]) / np.dot(d, d)  # e^(−1) at one time constant
        tau_hat = -lag * h / math.log(rho)
        assert abs(tau_hat / tau - 1.0) < 0.1


# -- constant current unchanged -------------------------------------------------------------------------
def test_constant_current_path_is_bit_identical():
    rng = np.random.default_rng(3)
    M_RB = np.diag(rng.uniform(100, 200, 6))
    A = rng.normal(size=(6, 6))
    M_A = A @ A.T + 6 * np.eye(6)
    M_inv = np.linalg.inv(M_RB + M_A)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    args = (rng.normal(size=6), rng.normal(size=6), 0, rng.normal(size=6), rng.normal(size=6),
            M_RB, M_A, M_inv, rng.uniform(1, 5, 6), rng.uniform(1, 5, 6), rng.normal(size=3),
            1234.5)  # fmt: skip
    v_c = np.array([0.3, -0.2, 0.05])
    q1, n1, q2, n2 = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)
    hydro_qfrc(R, *args, v_c, q1, n1)
    hydro_qfrc_fluid(R, *args, v_c, np.zeros(3), 1500.0, q2, n2)
    assert np.array_equal(q1, q2) and np.array_equal(n1, n2)


# -- physics: a neutrally buoyant body moves with the fluid -------------------------------------------
def _neutral_model(tmp_path) -> Path:
    """RexROV with B = W (∇ = m/ρ), r_b = r_g = 0 and the displaced-fluid added mass ρ∇ in surge,
    sway and heave (the rotational added inertia kept, no coupling)."""
    text = MODEL.read_text()
    m, rho = 1862.87, 1028.0
    vol = m / rho
    ma = np.diag([rho * vol] * 3 + [534.9, 842.69, 224.32])
    start = text.index('<numeric name="added_mass"')
    end = text.index("/>", start) + 2
    text = (
        text[:start]
        + f'<numeric name="added_mass" size="36" data="{" ".join(f"{x:.10g}" for x in ma.ravel())}"/>'
        + text[end:]
    )
    text = text.replace('data="1.83826"', f'data="{vol:.17g}"')
    text = text.replace('<numeric name="center_of_buoyancy" size="3" data="0 0 -0.3"/>',
                        '<numeric name="center_of_buoyancy" size="3" data="0 0 0"/>')  # fmt: skip
    p = tmp_path / "neutral.xml"
    p.write_text(text)
    return p


def _released_in_waves(tmp_path, hs: float):
    """Relative max errors (velocity, displacement, velocity against the fluid at the body) of a
    neutral body released at rest at 10 m in a long-crested Tp = 40 s sea (λ_p ≈ 2.5 km)."""
    plant = f"[plant.waves]\nhs = {hs}\ntp = 40.0\ndirection = 60.0\nramp_time = 10.0"
    scn = _scenario(tmp_path, plant=plant, controller=OPEN_LOOP, duration=60.0, decimation=10,
                    model=_neutral_model(tmp_path), name=f"neutral{hs:g}")  # fmt: skip
    sim = simmod.build(scn)
    assert sim.vehicle.buoyancy == pytest.approx(sim.vehicle.weight, rel=1e-12)
    res = simmod.execute(sim)
    assert res.status == "ok"
    p0 = np.array([0.0, 0.0, 10.0])
    # linear theory: the particle velocity at the mean position and its integral (the orbit)
    tf = np.arange(0.0, 60.0 + 1e-9, 0.001)
    _, v0, _ = sim.sea.series(tf, p0)
    disp = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (v0[1:] + v0[:-1]) * 0.001, axis=0)])
    k = np.rint(res.t / 0.001).astype(int)
    v_body = res.eta_dot[:, :3]
    scale_v, scale_x = np.abs(v0).max(), np.abs(disp).max()
    assert scale_v > 0.04 * hs and scale_x > 0.3 * hs  # a real wave: ≈ 0.66 m orbits per m of Hs
    assert np.abs(res.eta[:, 3:]).max() < 1e-9  # uniform acceleration at r_b = r_g: no rotation
    return (
        np.abs(v_body - v0[k]).max() / scale_v,
        np.abs(res.eta[:, :3] - p0 - disp[k]).max() / scale_x,
        np.abs(v_body - res.fluid_velocity).max() / scale_v,
    )


def test_neutral_body_moves_with_the_fluid(tmp_path):
    """(M_RB + M_A)(ν̇ − ν̇_c) = 0 when m = ρ∇ and r_b = r_g: released at rest while the sea ramps
    up, the body keeps the fluid's velocity. Against linear (Airy) theory at its mean position p₀,
    its velocity is the particle velocity u(p₀, t) and its displacement ∫u dt (the particle orbit)
    up to the second-order terms (the convective (v·∇)v, the orbit's Stokes drift): within 3 %
    here, and those relative errors halve with Hs (measured 1.1 %, 1.5 %, 0.35 % at Hs = 2 m;
    at Tp = 20 s, 5.3 %, 13 % (the drift), 3.1 %)."""
    big = _released_in_waves(tmp_path, 2.0)
    small = _released_in_waves(tmp_path, 1.0)
    assert max(big) < 0.03, big
    for b, s in zip(big, small, strict=True):  # second order: relative error ∝ Hs
        assert 1.8 < b / s < 2.2, (big, small)


# -- outputs -------------------------------------------------------------------------------------------
def test_run_directory_has_the_ocean_series_figure_and_recording(tmp_path):
    from uvdp_mj.interfaces.output import vehicle_geometry, write_run

    scn = _scenario(tmp_path, plant=WAVES, duration=20.0, decimation=10)
    res = simmod.run(scn)
    out = write_run(res, scn, tmp_path / "run", rerun=True, plots=True,
                    geometry=vehicle_geometry(scn))  # fmt: skip
    npz = load_timeseries(out)
    n = len(npz["t"])
    assert npz["fluid_velocity"].shape == (n, 3) and npz["wave_elevation"].shape == (n,)
    assert npz["thruster_command"].shape == (n, 8)
    np.testing.assert_array_equal(npz["thruster_command"], npz["thrust_cmd"])  # linear: N
    units = npz["units"]
    assert units["fluid_velocity"] == "m/s" and units["wave_elevation"] == "m"
    assert "N (linear)" in units["thruster_command"]
    assert (out / "figures" / "fig9_wave_spectrum.png").stat().st_size > 10_000
    assert (out / "recording.rrd").stat().st_size > 0
    assert np.std(npz["wave_elevation"][npz["t"] > 1.0]) > 0.2


def test_rerun_thrust_arrows_scale_with_the_vehicle():
    from uvdp_mj.interfaces.rerun_sink import DEFAULT_MAX_THRUST, max_thrust

    assert max_thrust({"thrust_limits": [(-40.2, 51.5), (-40.2, 51.5)]}) == 51.5
    assert max_thrust({"thrust_limits": [(None, None)]}) == DEFAULT_MAX_THRUST
    assert max_thrust({}) == DEFAULT_MAX_THRUST


# -- the wave scenarios --------------------------------------------------------------------------------
def test_every_wave_scenario_has_pid_and_drfnn_robust_and_a_suite_copy():
    names = {p.stem for p in WAVE_SCENARIOS}
    for v in ("rexrov", "bluerov2"):
        assert {f"{v}_station_keeping_waves", f"{v}_station_keeping_waves_pid"} <= names
        suite = load_scenario(ROOT / "scenarios" / "suite" / f"waves_{v}.toml")
        main = load_scenario(ROOT / "scenarios" / "waves" / f"{v}_station_keeping_waves.toml")
        assert suite.scenario.split == "test"
        assert suite.plant == main.plant and suite.reference == main.reference
        assert suite.sim == main.sim and suite.vehicle == main.vehicle


@pytest.mark.parametrize("path", WAVE_SCENARIOS, ids=[p.stem for p in WAVE_SCENARIOS])
def test_wave_scenario_meets_its_expectations(path):
    scn = load_scenario(path, ["output.rerun=false", "output.plots=false"])
    assert scn.plant.waves is not None
    result = simmod.run(scn)
    checks = check_expectations(summarize(result, scn), scn.expect)
    assert len(checks) > 1
    failed = [c for c in checks if not c["passed"]]
    assert not failed, f"{scn.name}: {failed}"
    assert np.std(result.wave_elevation) > 0.0
