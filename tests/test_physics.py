"""Physics verification: the MuJoCo plant moves as Fossen's 6-DOF equations say (DESIGN.md §3).

The reference is an independent implementation of Fossen 2021 (the current model of ch. 10), written
here from the equations and the vehicle description only (uvdp_mj.physics.plant is not used):

    M_RB ν̇ + C_RB(ν)ν + M_A ν̇_r + C_A(ν_r)ν_r + D(ν_r)ν_r + g(η) = τ + τ_dist,  ν_r = ν − ν_c

with ν_c = [Rᵀv_c, 0], ν̇_c = [−ω × Rᵀv_c, 0] (current constant in NED), C_RB in the linear-velocity-
independent form (Fossen 2021 eq. 3.60), C_A in the form of eq. 6.43 (full symmetric M_A), D = D_l +
D_q|ν_r| (diagonal), and g(η) from the weight W Rᵀe_z at r_g and the buoyancy −B Rᵀe_z at r_b. The
state is [p (NED), Θ = (φ, θ, ψ) ZYX, ν], η̇ = J(Θ)ν; it is integrated with scipy's DOP853 (rtol =
atol = 1e-10), piecewise between the switch times of the open-loop schedule.

Scenario files are written into tmp_path and run through ``uvdp_mj.simulation.sim.run(load_scenario(path))``
with the ``open_loop`` controller and no dead-zone, so the applied wrench is exactly the schedule.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pytest
from oracles import Fossen, integrate, rot_zyx, skew
from scipy.spatial.transform import Rotation

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.physics.vehicle import describe, load_model
from uvdp_mj.simulation import assembly
from uvdp_mj.simulation.sim import build, execute, run

MODELS = Path(__file__).resolve().parents[1] / "models"
MODEL = MODELS / "rov6dof.xml"


def _without_rotor_dynamics(path: Path) -> Path:
    """A copy of a T200 model with the rotor dynamics off (user field 6 = 0): these tests check the
    rigid body and the hydrodynamics against Fossen's ODE driven by the commanded wrench, so the
    thrusters must deliver it at once (the T200 curve and its inverse still run, exactly; K(s) is
    tested in tests/test_bluerov2_loop.py)."""
    xml = path.read_text()
    old = 'user="0 0 0 1 0.075 3 '
    assert xml.count(old) == 1, "the BlueROV2's thruster default class changed"
    out = Path(tempfile.mkdtemp(prefix="uvdp_physics_")) / path.name
    out.write_text(xml.replace(old, 'user="0 0 0 1 0.075 0 '))
    return out


BLUEROV2 = _without_rotor_dynamics(MODELS / "bluerov2_heavy.xml")
#: the standard 6-thruster BlueROV2 (Wu 2018): TAM of rank 5, pitch passive (BG = 2 cm)
BLUEROV2_STANDARD = _without_rotor_dynamics(MODELS / "bluerov2.xml")
#: the vehicles every physics test runs on (RexROV: large, slow; BlueROV2 Heavy: small inertia,
#: large damping, 1 cm BG; standard BlueROV2: under-actuated, small damping)
VEHICLE_PATHS = {
    "rexrov": MODEL,
    "bluerov2": BLUEROV2,
    "bluerov2_standard": BLUEROV2_STANDARD,
}
VEHICLES = pytest.mark.parametrize("vehicle", list(VEHICLE_PATHS))
H = 0.001  # physics step, s


def held(schedule, t) -> np.ndarray:
    """The zero-order-hold value of the schedule at the times t (rows)."""
    sched = np.asarray(schedule, float)
    idx = np.searchsorted(sched[:, 0], np.asarray(t) + 1e-9, side="right") - 1
    vals = sched[np.maximum(idx, 0), 1:]
    vals[idx < 0] = 0.0
    return vals


def attitude_error(eta_a, eta_b) -> np.ndarray:
    """Rotation angle (rad) between the attitudes of two pose arrays (rows [x, y, z, φ, θ, ψ])."""
    ra = Rotation.from_euler("ZYX", eta_a[:, [5, 4, 3]])
    rb = Rotation.from_euler("ZYX", eta_b[:, [5, 4, 3]])
    return (ra.inv() * rb).magnitude()


# -- scenarios -----------------------------------------------------------------------------------
def write_scenario(
    tmp_path: Path,
    name: str,
    duration: float,
    *,
    wrench=None,
    thrust=None,
    pose=(0.0,) * 6,
    velocity=(0.0,) * 6,
    current=(0.0, 0.0, 0.0),
    dist_amp=None,
    dist_omega=0.0,
    overrides=None,
    decimation=10,
    model=MODEL,
    timestep=H,
) -> Path:
    """A scenario file for the open-loop controller (JSON number arrays are TOML arrays)."""
    j = json.dumps
    params = f"wrench = {j(wrench)}" if wrench is not None else f"thrust = {j(thrust)}"
    over = "".join(f"{k} = {v!r}\n" for k, v in (overrides or {}).items())
    text = f"""\
[scenario]
name = "{name}"
duration = {float(duration)!r}
seed = 0

[sim]
timestep = {timestep!r}
control_period = {timestep!r}

[vehicle]
model = "{model}"
initial_pose = {j([float(v) for v in pose])}
initial_velocity = {j([float(v) for v in velocity])}

[vehicle.overrides]
{over}
[plant.deadzone]
level = "none"

[plant.current]
velocity = {j([float(v) for v in current])}

[plant.disturbance]
amplitude = {j([float(v) for v in (dist_amp or [0.0] * 6)])}
omega = {float(dist_omega)!r}

[reference]
setpoint = [0, 0, 0, 0, 0, 0]

[controller]
name = "open_loop"
[controller.params]
{params}

[output]
rerun = false
plots = false
decimation = {int(decimation)}
"""
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def initial_state(pose, velocity) -> np.ndarray:
    """x₀ = [p, Θ, ν] (SI) from a scenario's pose (m, deg) and body velocity (m/s, deg/s)."""
    pose = np.asarray(pose, float)
    vel = np.asarray(velocity, float)
    return np.concatenate([pose[:3], np.deg2rad(pose[3:]), vel[:3], np.deg2rad(vel[3:])])


_DESC: dict = {}


def describe_vehicle(vehicle: str):
    if vehicle not in _DESC:
        path = VEHICLE_PATHS[vehicle]
        _DESC[vehicle] = describe(load_model(path), str(path))
    return _DESC[vehicle]


@pytest.fixture(scope="module")
def desc():
    return describe_vehicle("rexrov")


def neutral_scale(desc) -> float:
    """buoyancy_scale that makes B = W."""
    return desc.weight / desc.buoyancy


# -- 0. the reference model itself ----------------------------------------------------------------
def test_reference_model_identities(desc):
    """The test's own Fossen model: C_RB(ν)ν is Newton–Euler about the body origin (r_g ≠ 0), C_RB
    and C_A do no work, and without current or forcing the energy ½νᵀMν + U(η) decays at νᵀD(ν)ν
    (U = −W z_CG + B z_CB, NED): the signs of g(η) and of the Coriolis terms are consistent."""
    rng = np.random.default_rng(5)
    r_g = np.array(CG_OFFSET)
    S = skew(r_g)
    I_o = desc.inertia - desc.mass * S @ S
    m = desc.mass
    M_RB = np.block([[m * np.eye(3), -m * S], [m * S, I_o]])  # Fossen 2021 eq. 3.44
    model = Fossen(**{**Fossen.of(desc).__dict__, "r_g": r_g, "I_o": I_o, "M": M_RB + desc.M_A})
    for _ in range(5):
        nu = rng.normal(size=6)
        v, w = nu[:3], nu[3:]
        newton_euler = np.concatenate(
            [
                m * (np.cross(w, v) + np.cross(w, np.cross(w, r_g))),
                np.cross(w, I_o @ w) + m * np.cross(r_g, np.cross(w, v)),
            ]
        )
        np.testing.assert_allclose(model.c_rb(nu) @ nu, newton_euler, rtol=1e-12, atol=1e-9)
        assert abs(nu @ model.c_rb(nu) @ nu) < 1e-9
        assert abs(nu @ model.c_a(nu) @ nu) < 1e-9

        # energy balance of the unforced model (M symmetric: M_RB and the symmetrised M_A)
        x = np.concatenate([rng.normal(size=3), rng.uniform(-0.5, 0.5, 3), nu])
        xd = model.rhs(x, np.zeros(6), np.zeros(3))
        R_dot = rot_zyx(*x[3:6]) @ skew(w)
        u_dot = -model.W * (xd[2] + (R_dot @ r_g)[2]) + model.B * (xd[2] + (R_dot @ model.r_b)[2])
        e_dot = nu @ model.M @ xd[6:] + u_dot
        dissipation = nu @ ((model.D_l + model.D_q * np.abs(nu)) * nu)
        assert e_dot == pytest.approx(-dissipation, rel=1e-9)


# -- 1. the central test: MuJoCo run == independent Fossen ODE -----------------------------------
#: 60 s open-loop manoeuvre, written for the RexROV (body wrench rows [t, X, Y, Z, K, M, N], N and
#: N·m): surge, sway and heave pushes (each braked), a yaw turn (moment, brake, coast), roll and pitch
#: excitation, a combined heave/roll/pitch push, then coasting in the current. Other vehicles get the
#: same schedule with each DOF's column scaled (``manoeuvre_scale``). The heading starts at 150° and
#: the turn carries it past ±180° (to ≈ 283° peak, ≈ 243° at the end for the RexROV; the current
#: is rotated with the start heading, so the body-frame motion is the one of a start at −26°, nose
#: into the current): a wrapped or badly unwrapped heading fails the heading comparison.
MANOEUVRE = [
    [0.0, 400.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [4.0, -400.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [6.0, 0.0, 300.0, 0.0, 0.0, 0.0, 0.0],
    [9.0, 0.0, -300.0, 0.0, 0.0, 0.0, 0.0],
    [10.5, 0.0, 0.0, -600.0, 0.0, 0.0, 0.0],
    [13.0, 0.0, 0.0, 600.0, 0.0, 0.0, 0.0],
    [14.5, 0.0, 0.0, 0.0, 0.0, 0.0, 400.0],
    [18.0, 0.0, 0.0, 0.0, 0.0, 0.0, -400.0],
    [19.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [24.0, 0.0, 0.0, 0.0, 500.0, 0.0, 0.0],
    [28.0, 0.0, 0.0, 0.0, -300.0, -600.0, 0.0],
    [32.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [34.0, 0.0, 0.0, 200.0, 200.0, 300.0, 0.0],
    [40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
]
PSI0 = 150.0  # deg, start heading
_ROT = np.deg2rad(PSI0 - (-26.0))  # the RexROV manoeuvre was designed from ψ₀ = −26°
CURRENT = (
    rot_zyx(0.0, 0.0, _ROT) @ np.array([0.2, -0.1, 0.05])
).tolist()  # NED, m/s: 0.2 / −0.1 / 0.05 rotated with the start heading
DIST_AMP = [60.0, 40.0, 30.0, 20.0, 25.0, 15.0]  # τ_dist = amplitude·sin(ωt), body frame (RexROV)
DIST_OMEGA = 0.3
POSE0 = [1.0, -2.0, 3.0, 2.0, -1.0, PSI0]  # m, deg
VEL0 = [0.1, 0.0, -0.05, 0.0, 0.0, 1.0]  # m/s, deg/s
DURATION = 60.0
SAMPLE = 0.01  # s between recorded samples (decimation × timestep)
#: a moved centre of gravity (exercises r_g), per vehicle (about 2 % of the hull length)
CG_OFFSETS = {
    "rexrov": (0.04, -0.03, 0.06),
    "bluerov2": (0.006, -0.004, 0.008),
    "bluerov2_standard": (0.006, -0.004, 0.028),  # the file's CG is 2 cm below the origin
}
CG_OFFSET = CG_OFFSETS["rexrov"]
OVERRIDES = {
    "mass_scale": 1.2,
    "added_mass_scale": 0.8,
    "damping_scale": 1.3,
    "buoyancy_scale": 1.1,
}
#: the vehicle as in the model file, with its CG moved, and with [vehicle.overrides]
VARIANTS = {"model": False, "cg_offset": False, "overrides": True}
#: physics step of the equivalence runs: the BlueROV2 (inertia/damping time constants of ≈ 0.1 s
#: in yaw) needs a finer step than the RexROV for the same accuracy; see EQUIVALENCE_BOUNDS
STEPS = {"rexrov": 0.001, "bluerov2": 0.0005, "bluerov2_standard": 0.0005}
#: (max position error m, max attitude error deg, max heading error deg) over the manoeuvre,
#: ≈ 1.5× what was measured (in the comments, MuJoCo 4.1.0), per vehicle and variant
EQUIVALENCE_BOUNDS = {
    ("rexrov", "model"): (1.2e-3, 0.052, 0.052),  # measured 0.773 mm, 0.0345°, 0.0345°
    ("rexrov", "cg_offset"): (0.85e-3, 0.053, 0.053),  # measured 0.562 mm, 0.0349°, 0.0348°
    ("rexrov", "overrides"): (1.55e-3, 0.042, 0.042),  # measured 1.026 mm, 0.0281°, 0.0281°
    # at 1 ms the BlueROV2 gives 1.150 mm / 0.0529° (model), 1.256 mm / 0.0645° (cg_offset),
    # 0.470 mm / 0.0433° (overrides): over 1 mm / 0.05°, hence h = 0.5 ms (errors halve)
    ("bluerov2", "model"): (0.86e-3, 0.040, 0.040),  # measured 0.574 mm, 0.0264°, 0.0261°
    ("bluerov2", "cg_offset"): (0.95e-3, 0.048, 0.049),  # measured 0.628 mm, 0.0322°, 0.0325°
    ("bluerov2", "overrides"): (0.36e-3, 0.033, 0.031),  # measured 0.235 mm, 0.0217°, 0.0207°
    # the standard BlueROV2 (rank 5, the manoeuvre's pitch moment is what the allocation gives):
    # at 1 ms 0.512 mm / 0.0543° (model), 0.649 mm / 0.0649° (cg_offset), 0.500 mm / 0.0375°
    ("bluerov2_standard", "model"): (0.38e-3, 0.041, 0.041),  # measured 0.256 mm, 0.0272°, 0.0271°
    ("bluerov2_standard", "cg_offset"): (0.49e-3, 0.049, 0.049),  # 0.324 mm, 0.0325°, 0.0322°
    ("bluerov2_standard", "overrides"): (0.38e-3, 0.028, 0.028),  # 0.250 mm, 0.0187°, 0.0187°
}

_ODE_CACHE: dict = {}


def manoeuvre_scale(desc) -> np.ndarray:
    """Per-DOF factor from the RexROV's manoeuvre to this vehicle's (6; ones for the RexROV).

    X, Y, Z: half the ratio of the forces that hold 0.5 m/s against each vehicle's damping
    (D_l v + D_q v²); N: the ratio of the moments that hold 0.3 rad/s; K, M: the ratio of the
    hydrostatic stiffnesses W·BG. With the full force ratio the BlueROV2 reaches 0.94 m/s and its
    Munk moments (≈ (Z_ẇ − X_u̇) u w ≈ 5 N·m against a righting stiffness W·BG = 1.3 N·m/rad) roll
    and pitch it by 60°; with half it moves like the RexROV (peak surge 0.71 vs 0.66 m/s, roll and
    pitch ≈ 21–23° vs 10–11°, a 139° turn vs 133°).
    """
    rex = describe_vehicle("rexrov")
    if desc.model_path == rex.model_path:
        return np.ones(6)

    def hold(d):
        v = np.array([0.5, 0.5, 0.5, 0.0, 0.0, 0.3])
        return d.D_l * v + d.D_q * v * v

    def stiffness(d):
        return d.weight * (d.r_g[2] - d.r_b[2])

    s = hold(desc) / np.where(hold(rex) > 0, hold(rex), 1.0)
    s[:3] *= 0.5
    s[3:5] = stiffness(desc) / stiffness(rex)
    return s


def applied_wrench(desc, tau) -> np.ndarray:
    """The wrench the allocation really applies for a request τ (no saturation): τ itself on a
    fully actuated vehicle; on an under-actuated one TAM·(S TAM)⁺ S τ with S the actuated rows
    (the actuated components exact, the passive ones whatever those thrusts give), computed
    here from the TAM and the mask (uvdp_mj.physics.allocation not used)."""
    S = np.diag(desc.actuated_mask.astype(float))
    return desc.tam @ np.linalg.pinv(S @ desc.tam) @ S @ np.asarray(tau, float)


def manoeuvre_for(desc) -> list:
    s = manoeuvre_scale(desc)
    rows = [[row[0], *(np.asarray(row[1:]) * s).tolist()] for row in MANOEUVRE]
    if desc.actuated_mask.all():
        return rows
    return [[row[0], *applied_wrench(desc, row[1:]).tolist()] for row in rows]


def reference_model(desc, overrides) -> Fossen:
    """The independent model of the file's vehicle with [vehicle.overrides] applied here, from
    their documented meaning (mass and inertia, M_A, D_l and D_q, displaced volume scaled)."""
    ms = overrides.get("mass_scale", 1.0)
    a = overrides.get("added_mass_scale", 1.0)
    ds = overrides.get("damping_scale", 1.0)
    f = Fossen.of(desc, overrides.get("buoyancy_scale", 1.0))
    return dataclasses.replace(
        f, m=f.m * ms, I_o=f.I_o * ms, M=desc.M_RB * ms + desc.M_A * a, M_A=f.M_A * a,
        D_l=f.D_l * ds, D_q=f.D_q * ds, W=f.W * ms,
    )  # fmt: skip


def manoeuvre_model(tmp_path: Path, vehicle: str, cg) -> Path:
    """The model file, or a copy with the centre of gravity moved to cg."""
    path = VEHICLE_PATHS[vehicle]
    if cg is None:
        return path
    xml = path.read_text()
    assert len(re.findall(r'<inertial pos="[^"]*"', xml)) == 1
    out = tmp_path / f"{path.stem}_cg.xml"
    out.write_text(re.sub(r'<inertial pos="[^"]*"', '<inertial pos="{} {} {}"'.format(*cg), xml))
    return out


def manoeuvre_errors(tmp_path: Path, variant: str, timestep: float, vehicle: str = "rexrov"):
    """Run the manoeuvre in MuJoCo and compare with the ODE at every sample (every 10 ms).

    Returns (Result, ODE states, position error (m), attitude error (deg), heading error (deg))
    per sample; the heading error compares the continuous (unwrapped) ψ of both.
    """
    cg = CG_OFFSETS[vehicle] if variant == "cg_offset" else None
    overrides = OVERRIDES if VARIANTS[variant] else {}
    desc = describe_vehicle(vehicle)
    scale = manoeuvre_scale(desc)
    schedule = manoeuvre_for(desc)
    dist_amp = (np.asarray(DIST_AMP) * scale).tolist()
    model_path = manoeuvre_model(tmp_path, vehicle, cg)
    path = write_scenario(
        tmp_path, f"manoeuvre_{vehicle}_{timestep:g}", DURATION, wrench=schedule, pose=POSE0,
        velocity=VEL0, current=CURRENT, dist_amp=dist_amp, dist_omega=DIST_OMEGA,
        model=model_path, timestep=timestep, decimation=int(round(SAMPLE / timestep)),
        overrides=overrides,
    )  # fmt: skip
    res = run(load_scenario(path))
    assert res.status == "ok"
    t_samples = np.arange(int(round(DURATION / SAMPLE)) + 1) * SAMPLE
    np.testing.assert_allclose(res.t, t_samples, rtol=0, atol=1e-9)
    # the wrench really applied is the schedule (allocation exact, no saturation, no dead-zone)
    np.testing.assert_allclose(res.tau_applied, held(schedule, res.t), rtol=0, atol=1e-9)
    key = (vehicle, variant)
    if key not in _ODE_CACHE:
        d = describe(load_model(model_path), str(model_path))
        if cg is not None:
            np.testing.assert_allclose(d.r_g, cg, rtol=0, atol=1e-15)
        _ODE_CACHE[key] = integrate(
            reference_model(d, overrides), initial_state(POSE0, VEL0), schedule, t_samples,
            v_current=CURRENT, dist_amp=dist_amp, dist_omega=DIST_OMEGA,
        )  # fmt: skip
    x = _ODE_CACHE[key]
    pos_err = np.linalg.norm(res.eta[:, :3] - x[:, :3], axis=1)
    att_err = np.rad2deg(attitude_error(res.eta, x[:, :6]))
    psi_err = np.rad2deg(np.abs(res.eta[:, 5] - x[:, 5]))
    return res, x, pos_err, att_err, psi_err


@VEHICLES
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_open_loop_manoeuvre_matches_independent_fossen_ode(tmp_path, vehicle, variant):
    h = STEPS[vehicle]
    res, x, pos_err, att_err, psi_err = manoeuvre_errors(tmp_path, variant, h, vehicle)
    vel_err = np.abs(res.nu - x[:, 6:]).max(axis=0)
    yaw = np.rad2deg(res.eta[:, 5])
    yaw_turn = yaw[-1] - yaw[0]
    yaw_turn_ode = np.rad2deg(x[-1, 5] - x[0, 5])
    print(
        f"\n[manoeuvre, {vehicle}, {variant}, h = {h * 1e3:g} ms] max position error "
        f"{pos_err.max() * 1e3:.3f} mm, max attitude error {att_err.max():.4f} deg, max heading "
        f"error {psi_err.max():.4f} deg; max |ν error| (m/s, rad/s) "
        f"{np.array2string(vel_err, formatter={'float_kind': '{:.1e}'.format})}; yaw turn "
        f"{yaw_turn:.2f} deg "
        f"(ODE {yaw_turn_ode:.2f}), yaw {yaw[0]:.1f} → max {yaw.max():.1f} → {yaw[-1]:.1f} deg, "
        f"max |roll| {np.rad2deg(abs(res.eta[:, 3])).max():.1f} deg, "
        f"max |pitch| {np.rad2deg(abs(res.eta[:, 4])).max():.1f} deg, "
        f"max |ν| {np.array2string(abs(res.nu).max(axis=0), precision=2)}"
    )
    # the equivalence (ψ compared unwrapped: a heading that wraps or unwraps wrongly at ±180° is
    # off by 360° here, while the rotation-based attitude error cannot see it)
    pos_max, att_max, psi_max = EQUIVALENCE_BOUNDS[vehicle, variant]
    assert psi_err.max() < psi_max
    assert pos_err.max() < pos_max
    assert att_err.max() < att_max
    # the manoeuvre is what it claims to be (the variants change the motion, not the checks)
    if variant == "model" and vehicle == "rexrov":
        assert 75.0 < yaw_turn < 110.0  # ≈ 93° (ODE and MuJoCo agree); ends past 180°
    assert yaw.max() - POSE0[5] > 60.0  # a turn of ≥ 84° (RexROV ≥ 128°)
    assert yaw.max() > 200.0  # the heading crossed ±180° (the BlueROV2 also crosses back)
    assert np.rad2deg(abs(res.eta[:, 3:5]).max(axis=0)).min() > 4.0  # roll and pitch excited
    assert (abs(res.nu[:, :3]).max(axis=0) > 0.2).all()  # surge, sway, heave all moved


@VEHICLES
def test_manoeuvre_error_is_the_integrators_first_order_error(tmp_path, vehicle):
    """Halving the step halves the error: what is left is Euler's O(h), not a model mismatch."""
    h = STEPS[vehicle]
    _, _, pos_1, att_1, _ = manoeuvre_errors(tmp_path, "model", h, vehicle)
    _, _, pos_2, att_2, _ = manoeuvre_errors(tmp_path, "model", 2 * h, vehicle)
    r_pos = pos_2.max() / pos_1.max()
    r_att = att_2.max() / att_1.max()
    print(
        f"\n[convergence, {vehicle}] h = {2 * h * 1e3:g} ms: {pos_2.max() * 1e3:.3f} mm, "
        f"{att_2.max():.4f} deg; h = {h * 1e3:g} ms: {pos_1.max() * 1e3:.3f} mm, "
        f"{att_1.max():.4f} deg; ratios {r_pos:.3f}, {r_att:.3f}"
    )
    assert 1.8 < r_pos < 2.2
    assert 1.8 < r_att < 2.2


#: the bounds of the issue (#20): the motion at the step ``uvdp model`` recommends
RECOMMENDED_BOUNDS = (1.0e-3, 0.05)  # m, deg


@VEHICLES
def test_manoeuvre_within_bounds_at_the_recommended_step(tmp_path, vehicle):
    """At the largest step that divides the 10 ms sample and is ≤ max_timestep, the manoeuvre
    stays within 1 mm / 0.05° of the independent ODE (the rule of VehicleDescription.max_timestep
    is calibrated on this manoeuvre; measured, MuJoCo 4.1.0: RexROV 1 ms 0.773 mm / 0.0345°,
    Heavy 0.588 ms 0.676 mm / 0.0311°, standard BlueROV2 0.833 ms 0.427 mm / 0.0453°)."""
    desc = describe_vehicle(vehicle)
    h = SAMPLE / int(np.ceil(SAMPLE / desc.max_timestep - 1e-9))
    assert h <= desc.max_timestep
    _, _, pos_err, att_err, psi_err = manoeuvre_errors(tmp_path, "model", h, vehicle)
    print(
        f"\n[recommended step, {vehicle}] max_timestep {desc.max_timestep * 1e3:.3f} ms, run at "
        f"{h * 1e3:.3f} ms: {pos_err.max() * 1e3:.3f} mm, {att_err.max():.4f} deg, heading "
        f"{psi_err.max():.4f} deg"
    )
    assert pos_err.max() < RECOMMENDED_BOUNDS[0]
    assert att_err.max() < RECOMMENDED_BOUNDS[1]
    assert psi_err.max() < RECOMMENDED_BOUNDS[1]


# -- 2. added mass acts along the body axes ------------------------------------------------------
def test_yawed_body_accelerates_with_body_frame_added_mass(tmp_path, desc):
    """Yawed 90°, at rest, B = W: ν̇(0) = (M_RB + M_A)⁻¹ τ along the body axes.

    A world-frame added mass (e.g. a free-joint armature) would give (M_RB + Pᵀ M_A P)⁻¹ τ with
    P = diag(R, I): ≈ 15 % off in surge and sway here (M_A,xx = 780 kg, M_A,yy = 1222 kg).
    """
    tau = np.array([500.0, 300.0, 200.0, 0.0, 0.0, 0.0])
    path = write_scenario(
        tmp_path, "yawed", 0.02, wrench=[[0.0, *tau]], pose=[0, 0, 0, 0, 0, 90],
        overrides={"buoyancy_scale": neutral_scale(desc)}, decimation=1,
    )  # fmt: skip
    res = run(load_scenario(path))
    assert res.status == "ok"
    # ν over the first 10 steps: the slope at t = 0 of a quadratic fit is ν̇(0) (the plain
    # difference quotient also carries the damping that builds up, ≈ 1e-3 in roll over 10 ms)
    n = 10
    a_dq = (res.nu[n] - res.nu[0]) / (res.t[n] - res.t[0])
    a_fd = np.polyfit(res.t[: n + 1], res.nu[: n + 1], 2)[1]
    a_body = np.linalg.solve(desc.M_RB + desc.M_A, tau)
    P = np.zeros((6, 6))
    P[:3, :3] = rot_zyx(0.0, 0.0, np.pi / 2)
    P[3:, 3:] = np.eye(3)
    a_world = np.linalg.solve(desc.M_RB + P.T @ desc.M_A @ P, tau)
    rel = np.abs(a_fd / a_body - 1.0)
    print(
        f"\n[yawed] ν̇ measured {np.array2string(a_fd, precision=6)} (Δν/Δt over 10 steps "
        f"{np.array2string(a_dq, precision=6)})\n"
        f"        (M_RB+M_A)⁻¹τ {np.array2string(a_body, precision=6)}  max rel. error "
        f"{rel.max():.2e}\n        world-frame M_A would give "
        f"{np.array2string(a_world, precision=6)}"
    )
    np.testing.assert_allclose(a_fd, a_body, rtol=1e-3)
    np.testing.assert_allclose(a_dq[:3], a_body[:3], rtol=1e-3)
    # the check discriminates: the world-frame prediction is far outside the tolerance
    assert np.abs(a_fd[:2] / a_world[:2] - 1.0).max() > 0.05


# -- 3. hydrostatic roll stiffness and roll inertia ----------------------------------------------
def numerical_jacobian(f, x0, eps=1e-6) -> np.ndarray:
    J = np.empty((x0.size, x0.size))
    for i in range(x0.size):
        dx = np.zeros_like(x0)
        dx[i] = eps
        J[:, i] = (f(x0 + dx) - f(x0 - dx)) / (2 * eps)
    return J


def zero_crossings(t, y) -> np.ndarray:
    """Times where y changes sign (linear interpolation between samples)."""
    i = np.nonzero((y[:-1] > 0) != (y[1:] > 0))[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


#: per vehicle: (duration s (≥ 4 periods), bound on |T_measured/T_linearised − 1|, ≈ 1.5× measured)
ROLL = {
    "rexrov": (14.0, 0.0012),  # measured +0.081 % (2.6948 s vs 2.6926 s)
    "bluerov2": (20.0, 0.0012),  # measured +0.080 % (3.6596 s vs 3.6566 s; ζ = 0: D_l,p = 0)
    # measured +0.200 % (2.2296 s vs 2.2252 s) at 1 ms
    "bluerov2_standard": (20.0, 0.003),
}


@VEHICLES
def test_roll_righting_period_matches_linearised_fossen_model(tmp_path, vehicle):
    """B = W, released at rest with 10° roll: period from the zero-crossings of φ vs. the damped
    period 2π/|Im λ| of the roll mode of the independent model linearised about upright rest."""
    desc = describe_vehicle(vehicle)
    duration, bound = ROLL[vehicle]
    scale = neutral_scale(desc)
    path = write_scenario(
        tmp_path, "roll", duration, wrench=[[0.0] * 7], pose=[0, 0, 0, 10, 0, 0],
        overrides={"buoyancy_scale": scale}, decimation=1, model=VEHICLE_PATHS[vehicle],
    )  # fmt: skip
    res = run(load_scenario(path))
    assert res.status == "ok"
    tc = zero_crossings(res.t, res.eta[:, 3])
    assert tc.size >= 9
    t_meas = (tc[8] - tc[0]) / 4.0  # four full cycles

    model = Fossen.of(desc, scale)
    assert model.B == pytest.approx(model.W, rel=1e-12)
    J = numerical_jacobian(lambda x: model.rhs(x, np.zeros(6), np.zeros(3)), np.zeros(12))
    lam, vec = np.linalg.eig(J)
    osc = np.nonzero(lam.imag > 1e-6)[0]
    share = np.abs(vec[3, osc]) / np.linalg.norm(vec[3:6, osc], axis=0)  # roll share of attitude
    k = osc[np.argmax(share)]
    t_pred = 2 * np.pi / abs(lam[k].imag)
    zeta = -lam[k].real / abs(lam[k])
    bg = desc.r_g[2] - desc.r_b[2]
    t_simple = 2 * np.pi * np.sqrt((desc.inertia[0, 0] + desc.M_A[3, 3]) / (desc.weight * bg))
    print(
        f"\n[roll, {vehicle}] measured period {t_meas:.4f} s (half-periods "
        f"{np.array2string(np.diff(tc[:9]), precision=4)}), linearised model {t_pred:.4f} s "
        f"(λ = {lam[k]:.4f}, ζ = {zeta:.3f}, roll share {share.max():.3f}), "
        f"relative difference {t_meas / t_pred - 1.0:+.3%}; "
        f"2π√((I_xx+A_pp)/(W·BG)) = {t_simple:.4f} s"
    )
    assert abs(t_meas / t_pred - 1.0) < bound


# -- 4. buoyancy and heave damping ---------------------------------------------------------------
#: per vehicle: (duration s, bound on |w_measured/w_predicted − 1|, ≈ 1.5× measured)
TERMINAL = {
    "rexrov": (60.0, 2.0e-5),  # measured −1.36e-5 (−0.229771 vs −0.229774 m/s, still settling)
    # measured −3.0e-12 (+0.025896 m/s: settled to round-off, time constant ≈ 0.75 s); the bound
    # is a round-off floor, not 1.5× that
    "bluerov2": (20.0, 1.0e-10),
    "bluerov2_standard": (20.0, 2.5e-6),  # measured −1.67e-6 (−0.171984 m/s: 2 N buoyant, rises)
}


@VEHICLES
def test_terminal_vertical_speed(tmp_path, vehicle):
    """Released upright at rest with its own B − W (RexROV ≈ 264 N buoyant: it rises; BlueROV2
    ≈ 1 N heavy: it sinks): w → w_t with D_l |w_t| + D_q w_t² = |B − W|, w_t < 0 (up) if B > W."""
    desc = describe_vehicle(vehicle)
    duration, bound = TERMINAL[vehicle]
    path = write_scenario(
        tmp_path, "vertical", duration, wrench=[[0.0] * 7], decimation=100,
        model=VEHICLE_PATHS[vehicle],
    )  # fmt: skip
    res = run(load_scenario(path))
    assert res.status == "ok"
    net = desc.buoyancy - desc.weight
    dl, dq = desc.D_l[2], desc.D_q[2]
    speed = (-dl + np.sqrt(dl * dl + 4.0 * dq * abs(net))) / (2.0 * dq)
    w_pred = -np.sign(net) * speed  # NED: negative = up
    w_end = res.nu[-1, 2]
    i_late = int(np.argmin(abs(res.t - (duration - 10.0))))
    dz = res.eta[-1, 2] - res.eta[0, 2]
    print(
        f"\n[vertical, {vehicle}] B − W = {net:.3f} N, predicted terminal w = {w_pred:.6f} m/s, "
        f"measured w({duration:g} s) = {w_end:.6f} m/s (w({res.t[i_late]:g} s) = "
        f"{res.nu[i_late, 2]:.6f}), relative difference {w_end / w_pred - 1.0:+.2e}; "
        f"moved {dz:+.3f} m (z, down +), final roll/pitch {np.rad2deg(res.eta[-1, 3:5])} deg"
    )
    assert np.sign(w_end) == np.sign(w_pred) != 0.0
    assert abs(w_end / w_pred - 1.0) < bound
    assert dz / (w_pred * duration) > 0.8  # it did move at about w_t for the whole run


# -- 5. thrusters ----------------------------------------------------------------------------------
#: per vehicle: (thrust as a fraction of the smaller limit, physics step s, bounds (m, deg) on the
#: motion vs the ODE, ≈ 1.5× measured)
THRUST_RUN = {
    "rexrov": (0.4, 0.001, 0.28e-3, 0.030),  # measured 0.188 mm, 0.0199°
    "bluerov2": (0.4, 0.0005, 0.62e-3, 0.14),  # measured 0.411 mm, 0.0922°
    "bluerov2_standard": (0.4, 0.0005, 1.0e-3, 0.14),  # measured 0.670 mm, 0.0938°
}


@VEHICLES
def test_thruster_wrench_is_tam_times_thrust_in_closed_loop(tmp_path, vehicle, monkeypatch):
    """A random thrust schedule (no dead-zone, within limits): the recorded wrench is TAM·u at every
    sample, MuJoCo's actuator force is TAM·u, and the motion is Fossen's with τ = TAM·u."""
    desc = describe_vehicle(vehicle)
    fraction, h, pos_bound, att_bound = THRUST_RUN[vehicle]
    rng = np.random.default_rng(2024)
    n = desc.n_thrusters
    limit = min(min(-t.min_thrust, t.max_thrust) for t in desc.thrusters)
    rows = [[0.25 * k, *rng.uniform(-fraction * limit, fraction * limit, n)] for k in range(16)]
    path = write_scenario(
        tmp_path, "thrust", 4.0, thrust=rows, decimation=int(round(0.001 / h)),
        model=VEHICLE_PATHS[vehicle], timestep=h,
    )  # fmt: skip
    sim = build(load_scenario(path))
    tam = np.asarray(desc.tam)
    qa, va = desc.qpos_adr, desc.qvel_adr
    checks = []

    def mujoco_wrench(_fraction):
        # what MuJoCo applies for the current ctrl (free joint: world force, body torque about
        # the body origin), at every chunk boundary of the run
        model, data = sim.model, sim.data
        mujoco.mj_forward(model, data)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, data.qpos[qa + 3 : qa + 7])
        q = data.qfrc_actuator[va : va + 6]
        wrench = np.concatenate([R.reshape(3, 3).T @ q[:3], q[3:]])
        u = np.array([data.ctrl[t.actuator_id] for t in desc.thrusters])
        checks.append(np.abs(wrench - tam @ u).max() / max(1.0, np.abs(tam @ u).max()))

    monkeypatch.setattr(assembly, "CHUNK", int(round(0.1 / h)))
    res = execute(sim, progress=mujoco_wrench)
    assert res.status == "ok"
    assert len(checks) == 40
    assert max(checks) < 1e-13  # MuJoCo's actuator wrench is TAM·u (relative)
    np.testing.assert_allclose(res.thrust, held(rows, res.t), rtol=1e-12, atol=0)

    # closed-loop motion with τ = TAM·u
    wrench_rows = [[r[0], *(tam @ np.asarray(r[1:]))] for r in rows]
    x = integrate(Fossen.of(desc), np.zeros(12), wrench_rows, res.t)
    pos_err = np.linalg.norm(res.eta[:, :3] - x[:, :3], axis=1).max()
    att_err = np.rad2deg(attitude_error(res.eta, x[:, :6])).max()
    print(
        f"\n[thrust, {vehicle}] MuJoCo actuator wrench vs "
        f"TAM·u {max(checks):.2e} (relative, 40 instants); motion vs ODE (τ = TAM·u): "
        f"{pos_err * 1e3:.3f} mm, {att_err:.4f} deg"
    )
    assert pos_err < pos_bound
    assert att_err < att_bound
