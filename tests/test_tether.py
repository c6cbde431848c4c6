"""The lumped-mass tether (uvdp_mj.physics.tether) against closed forms and independent computations.

- the compiled kernels equal their plain NumPy twin to 1e-12;
- still water: the hanging tether's shape and end forces match the elastic catenary (Irvine 1981,
  "Cable Structures" §2.2, solved here with scipy) with the submerged weight, to 1 %;
- uniform current: the steady tension and inclination at the vehicle match the quasi-static
  cable equations (weight + Morison drag, elastic) integrated along the arc length with scipy and
  shot onto the two ends, within 5 % at 20 segments and converging as the segments double;
- drag and damping off: the mechanical energy of a swinging tether does not drift (< 1 % of the
  swing's energy over 60 s);
- one segment: a spring–damper–drag link whose force is computed here by hand;
- the body wrench, the anchor trajectory, the configuration's validation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracles import elastic_catenary, quasi_static

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics import tether as T

RHO = 1028.0
G = 9.81

#: a test cable with a clear submerged weight and a soft EA (elasticity visible: ≈ 0.1 % strain)
CABLE = dict(
    length=50.0,
    diameter=0.02,
    mass_per_length=0.6,
    EA=2.0e5,
    cd_normal=1.2,
    cd_tangential=0.01,
    rho=RHO,
)
W_SUB = (0.6 - RHO * math.pi * 0.02**2 / 4) * G  # N/m, submerged weight per unstretched length
ANCHOR = np.array([0.0, 0.0, 5.0])  # a TMS 5 m below the surface: every node stays submerged
ATTACH = np.array([30.0, 0.0, 30.0])


def simulate(cfg, anchor, attach, fluid_velocity, duration, h=1e-3, pos=None, vel=None):
    """Run the tether with both ends held; returns (pos, vel, f_vehicle, force, tension)."""
    assert np.array_equal(cfg.anchor, anchor)
    P = cfg.params(h, RHO)
    if pos is None:
        pos, vel = T.initial_state(cfg, attach, RHO)
    n = cfg.segments
    fluid = np.tile(np.asarray(fluid_velocity, float), (n + 1, 1))
    z = np.zeros(3)
    T.relax(pos, vel, fluid, P, np.asarray(anchor, float), np.asarray(attach, float), h, duration)
    f = np.empty(3)
    work = np.empty((3, *pos.shape))
    tension = np.empty(n)
    T.tether_step(pos, vel, fluid, P, anchor, z, attach, z, h, f, work, tension)
    return pos, vel, f, work[0], tension


# -- the kernels and their NumPy twin ---------------------------------------------------------------
@pytest.mark.parametrize("segments", [1, 2, 7, 20])
def test_kernel_equals_numpy_reference(segments):
    cfg = T.TetherConfig(**CABLE, segments=segments, axial_damping=0.3, ca_tangential=0.2)
    h = 2e-3
    P = cfg.params(h, RHO)
    P[T.P_NSUB] = 3
    rng = np.random.default_rng(segments)
    ap, av = np.array([0.0, 0.0, 0.01]), np.array([0.1, -0.05, 0.02])  # z ≈ 0: partly emerged
    bp, bv = np.array([20.0, 5.0, 30.0]), np.array([0.3, 0.2, -0.1])
    pos, vel = T.initial_state(cfg, bp, RHO)
    pos[1:-1] += rng.normal(0.0, 0.3, pos[1:-1].shape)
    vel[1:-1] = rng.normal(0.0, 0.2, vel[1:-1].shape)
    fluid = rng.normal(0.0, 0.3, pos.shape)
    f = np.empty(3)
    work = np.empty((3, *pos.shape))
    tension = np.empty(segments)
    # every step from the same state (a long trajectory of this stiff, perturbed system would
    # amplify the last-bit differences of summation order, not compare the equations)
    for _ in range(200):
        p2, v2, f2 = T.tether_step_py(pos, vel, fluid, P, ap, av, bp, bv, h)
        T.tether_step(pos, vel, fluid, P, ap, av, bp, bv, h, f, work, tension)
        ap, bp = ap + av * h, bp + bv * h
        assert np.abs(pos - p2).max() <= 1e-12 * max(1.0, np.abs(p2).max())
        assert np.abs(vel - v2).max() <= 1e-12 * max(1.0, np.abs(v2).max())
        assert np.abs(f - f2).max() <= 1e-12 * max(1.0, np.abs(f2).max())
    F_py, T_py = T.tether_forces_py(pos, vel, fluid, P)
    force = work[0]
    T.tether_forces(pos, vel, fluid, P, force, tension, work[1], work[2])
    assert np.abs(force - F_py).max() <= 1e-12 * max(1.0, np.abs(F_py).max())
    assert np.abs(tension - T_py).max() <= 1e-12 * max(1.0, np.abs(T_py).max())


# -- still water: the elastic catenary --------------------------------------------------------------
@pytest.mark.parametrize("segments", [20])
def test_hanging_tether_matches_elastic_catenary(segments):
    # starts straight (all segments slack) and falls; strong drag settles it (drag does not change
    # the equilibrium in still water)
    cfg = T.TetherConfig(
        **{**CABLE, "cd_normal": 10.0, "cd_tangential": 1.0},
        segments=segments,
        axial_damping=1.0,
        initial_shape="straight",
        anchor=tuple(ANCHOR),
    )
    pos, vel, f, force, tension = simulate(cfg, ANCHOR, ATTACH, (0, 0, 0), 200.0)
    assert np.abs(vel).max() < 1e-3  # at rest (quadratic drag leaves a slow residual swing)
    x, z, (H, V0) = elastic_catenary(cfg.length, W_SUB, cfg.EA, ANCHOR, ATTACH)
    s = np.linspace(0.0, cfg.length, segments + 1)
    u = (ATTACH - ANCHOR)[:2] / np.linalg.norm((ATTACH - ANCHOR)[:2])
    ref = np.empty_like(pos)
    ref[:, 0] = ANCHOR[0] + x(s) * u[0]
    ref[:, 1] = ANCHOR[1] + x(s) * u[1]
    ref[:, 2] = ANCHOR[2] + z(s)
    shape_err = np.linalg.norm(pos - ref, axis=1).max() / cfg.length
    sag = (ref[:, 2] - (ANCHOR[2] + s / cfg.length * (ATTACH[2] - ANCHOR[2]))).max()
    # the force on the vehicle: −(H, V0 − wL); on the anchor: (H, V0)
    f_ref = -np.array([H * u[0], H * u[1], V0 - W_SUB * cfg.length])
    a_ref = np.array([H * u[0], H * u[1], V0])
    f_err = np.linalg.norm(f - f_ref) / np.linalg.norm(f_ref)
    a_err = np.linalg.norm(force[0] - a_ref) / np.linalg.norm(a_ref)
    print(
        f"catenary N={segments}: shape {100 * shape_err:.3f} % of L (sag {sag:.2f} m), "
        f"vehicle force {100 * f_err:.3f} %, anchor force {100 * a_err:.3f} %, "
        f"|F| = {np.linalg.norm(f):.2f} N (ref {np.linalg.norm(f_ref):.2f} N)"
    )
    assert shape_err < 0.01
    assert f_err < 0.01
    assert a_err < 0.01


# -- uniform current: the quasi-static drag equilibrium ---------------------------------------------
def test_tether_in_uniform_current_matches_quasi_static_solution():
    U = np.array([0.0, 0.5, 0.0])  # towards east, across the ends' vertical plane: a 3-D shape
    anchor, attach = ANCHOR, np.array([25.0, 0.0, 35.0])
    F0, FL, _ = quasi_static(
        CABLE["length"], W_SUB, CABLE["EA"], RHO, CABLE["diameter"], CABLE["cd_normal"],
        CABLE["cd_tangential"], U, anchor, attach,
    )  # fmt: skip
    f_ref = -FL
    T_ref = np.linalg.norm(f_ref)
    incl_ref = math.degrees(math.atan2(f_ref[2], math.hypot(f_ref[0], f_ref[1])))
    errs = []
    for n in (20, 40, 80):
        cfg = T.TetherConfig(**CABLE, segments=n, axial_damping=0.5, anchor=tuple(anchor))
        # the slowest mode (the whole tether swinging against its weight, overdamped by the drag)
        # decays with a time constant of ≈ 20 s
        _, vel, f, _, _ = simulate(cfg, anchor, attach, U, 240.0)
        assert np.abs(vel).max() < 1e-4  # steady
        t_err = abs(np.linalg.norm(f) - T_ref) / T_ref
        incl = math.degrees(math.atan2(f[2], math.hypot(f[0], f[1])))
        i_err = abs(incl - incl_ref) / abs(incl_ref)
        errs.append((t_err, i_err))
        print(
            f"current N={n}: tension {np.linalg.norm(f):.3f} N (ref {T_ref:.3f}) "
            f"err {100 * t_err:.3f} %, inclination {incl:.3f}° (ref {incl_ref:.3f}°) "
            f"err {100 * i_err:.3f} %"
        )
    assert errs[0][0] < 0.05 and errs[0][1] < 0.05
    # converging as the segments double
    assert errs[2][0] < errs[1][0] < errs[0][0]
    assert errs[2][1] < errs[1][1] < errs[0][1]


# -- energy: drag and damping off -------------------------------------------------------------------
#: max |E − E0| / swing over 60 s; measured 0.053 % (isotropic added mass) and 0.645 %
#: (anisotropic): bounds 2× and 1.55×
DRIFT_BOUND = {(1.0, 1.0): 0.0011, (1.0, 0.0): 0.01}


@pytest.mark.parametrize("ca", [(1.0, 1.0), (1.0, 0.0)])
def test_energy_is_not_created(ca):
    """A tether swung 60° out of its vertical plane and released (ends held), drag and damping
    off: the mechanical energy stays within twice its measured drift (DRIFT_BOUND) over 60 s,
    and at the bottom of the swing 90 % of that energy is kinetic — with isotropic added mass
    (C_an = C_at: M constant) and with the default anisotropic one (M turns with the tangent;
    conservative thanks to the Lagrangian terms of ``tether.added_mass_terms``)."""
    cfg = T.TetherConfig(
        **{**CABLE, "cd_normal": 0.0, "cd_tangential": 0.0},
        segments=20,
        axial_damping=0.0,
        ca_normal=ca[0],
        ca_tangential=ca[1],
        anchor=(0.0, 0.0, 10.0),
    )
    anchor, attach = np.array([0.0, 0.0, 10.0]), np.array([40.0, 0.0, 10.0])
    h = 1e-3
    P = cfg.params(h, RHO)
    pos, vel = T.initial_state(cfg, attach, RHO)
    # rotate the hanging shape by 60° about the chord (the x axis)
    c, s = math.cos(math.radians(60)), math.sin(math.radians(60))
    dz = pos[:, 2] - anchor[2]
    pos[:, 1], pos[:, 2] = -s * dz, anchor[2] + c * dz
    E_rest = T.energy(T.initial_state(cfg, attach, RHO)[0], np.zeros_like(pos), P)
    n = cfg.segments
    fluid = np.zeros((n + 1, 3))
    z = np.zeros(3)
    f = np.empty(3)
    work = np.empty((3, *pos.shape))
    tension = np.empty(n)
    E0 = T.energy(pos, vel, P)
    swing = E0 - E_rest
    Es, kes = [], []
    for _ in range(600):  # 60 s, energy every 0.1 s
        for _ in range(100):
            T.tether_step(pos, vel, fluid, P, anchor, z, attach, z, h, f, work, tension)
        Es.append(T.energy(pos, vel, P))
        kes.append(Es[-1] - T.energy(pos, np.zeros_like(vel), P))  # kinetic part (added mass in)
    Es = np.array(Es)
    drift = np.abs(Es - E0).max() / swing
    ke_max = max(kes)
    print(
        f"energy (C_an, C_at) = {ca}: swing {swing:.2f} J, max |E − E0| = {100 * drift:.4f} % "
        f"of it over 60 s (final − initial {100 * (Es[-1] - E0) / swing:+.4f} %)"
    )
    # the tether did swing: its potential energy became kinetic (at the bottom of the swing)
    assert ke_max > 0.9 * swing, (ke_max, swing)  # measured 0.98 of the swing's energy
    assert drift < DRIFT_BOUND[ca], drift


# -- one segment: a spring–damper–drag link ---------------------------------------------------------
def test_one_segment_is_a_spring_drag_link():
    cfg = T.TetherConfig(**CABLE, segments=1, axial_damping=0.4, anchor=(0.0, 0.0, 5.0))
    h = 1e-3
    P = cfg.params(h, RHO)
    assert P[T.P_NSUB] == 1
    anchor = np.array([0.0, 0.0, 5.0])
    b = np.array([30.0, 40.0, 5.0 + 0.0]) * (50.2 / 50.0)  # 50.2 m away: stretched 0.4 %
    b[2] = 5.0
    b = anchor + (b - anchor) * (50.2 / np.linalg.norm(b - anchor))
    v = np.array([0.3, -0.2, 0.1])
    u = np.array([0.1, 0.4, 0.0])  # the fluid at the vehicle end
    pos = np.array([anchor, b])
    vel = np.array([np.zeros(3), v])
    fluid = np.array([np.zeros(3), u])
    f = np.empty(3)
    T.tether_step(
        pos, vel, fluid, P, anchor, np.zeros(3), b, v, h, f, np.empty((3, 2, 3)), np.empty(1)
    )
    # by hand
    L, EA, mu, d = 50.0, 2.0e5, 0.6, 0.02
    A = math.pi * d * d / 4
    e = b - anchor
    ln = np.linalg.norm(e)
    t = e / ln
    c_ax = 2 * 0.4 * math.sqrt(EA / L * mu * L)
    Tn = EA * (ln - L) / L + c_ax * (v @ t)
    spring = -Tn * t  # pulls the vehicle towards the anchor
    weight = np.array([0.0, 0.0, (mu - RHO * A) * (L / 2) * G])
    vr = v - u
    vt = vr @ t
    vn = vr - vt * t
    drag = -0.5 * RHO * d * (ln / 2) * (1.2 * np.linalg.norm(vn) * vn + 0.01 * abs(vt) * vt * t)
    f_hand = spring + weight + drag
    assert np.allclose(f, f_hand, rtol=1e-12, atol=1e-12)
    # slack: only the half segment's weight, buoyancy and drag
    b2 = anchor + (b - anchor) * 0.9
    pos = np.array([anchor, b2])
    T.tether_step(
        pos, vel, fluid, P, anchor, np.zeros(3), b2, v, h, f, np.empty((3, 2, 3)), np.empty(1)
    )
    ln2 = np.linalg.norm(b2 - anchor)
    drag2 = -0.5 * RHO * d * (ln2 / 2) * (1.2 * np.linalg.norm(vn) * vn + 0.01 * abs(vt) * vt * t)
    assert np.allclose(f, weight + drag2, rtol=1e-12, atol=1e-12)


# -- coupling helpers ---------------------------------------------------------------------------------
def test_body_wrench_and_attach_point():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    r_a = np.array([-0.2, 0.1, -0.3])
    f = np.array([3.0, -4.0, 12.0])
    out = np.empty(6)
    T.body_wrench(R, r_a, f, out)
    fb = R.T @ f
    assert np.allclose(out[:3], fb, atol=1e-14)
    assert np.allclose(out[3:], np.cross(r_a, fb), atol=1e-14)
    p, v, w = np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), np.array([0.5, -0.2, 0.7])
    po, vo = np.empty(3), np.empty(3)
    T.attach_point(R, p, v, w, r_a, po, vo)
    assert np.allclose(po, p + R @ r_a, atol=1e-14)
    assert np.allclose(vo, v + R @ np.cross(w, r_a), atol=1e-14)


def test_vehicle_step_composes_the_kernels():
    cfg = T.TetherConfig(**T.PARAMETER_SETS["bluerov2"])
    h = 1e-3
    P = cfg.params(h, RHO)
    rng = np.random.default_rng(5)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    R = q * np.sign(np.linalg.det(q))
    p_body, v_world, w_body = (
        np.array([20.0, 1.0, 10.0]),
        np.array([0.2, 0, 0]),
        np.array([0, 0, 0.1]),
    )
    r_a = np.asarray(cfg.attach, float)
    traj = np.array([[0.0, 0.0, 0.0, 0.0], [100.0, 10.0, 0.0, 0.0]])  # a ship at 0.1 m/s
    pos, vel = T.initial_state(cfg, p_body + R @ r_a, RHO)
    fluid = np.tile([0.3, 0.0, 0.0], (cfg.segments + 1, 1))
    p2, v2 = pos.copy(), vel.copy()
    work = np.empty((3, *pos.shape))
    f, wr = np.empty(3), np.empty(6)
    T.tether_vehicle_step(
        R, p_body, v_world, w_body, r_a, traj, 2.0, h, pos, vel, fluid, P, work,
        np.empty(cfg.segments), np.empty((4, 3)), f, wr,
    )  # fmt: skip
    ap, av = np.array([0.2, 0.0, 0.0]), np.array([0.1, 0.0, 0.0])
    bp, bv = p_body + R @ r_a, v_world + R @ np.cross(w_body, r_a)
    p2, v2, f2 = T.tether_step_py(p2, v2, fluid, P, ap, av, bp, bv, h)
    assert np.allclose(pos, p2, rtol=0, atol=1e-12) and np.allclose(f, f2, rtol=1e-12, atol=1e-12)
    assert np.allclose(wr[:3], R.T @ f2, atol=1e-12)
    assert np.allclose(wr[3:], np.cross(r_a, R.T @ f2), atol=1e-12)


def test_fluid_at_nodes_is_current_plus_waves_at_each_node():
    from uvdp_mj.physics import ocean

    sea = ocean.realise_sea(np.random.default_rng(0), hs=2.0, tp=8.0, components=20)
    pos = np.array([[0.0, 0.0, 0.0], [5.0, 1.0, 3.0], [10.0, -2.0, 12.0]])
    vc = np.array([0.2, -0.1, 0.0])
    out = np.empty((3, 3))
    T.fluid_at_nodes(pos, 30.0, vc, *sea.args, out, np.empty((2, 3)))
    for i in range(3):
        v, a = np.empty(3), np.empty(3)
        ocean.wave_kinematics(30.0, *pos[i], *sea.args, v, a)
        assert np.allclose(out[i], vc + v, rtol=0, atol=1e-15)
    T.fluid_at_nodes(pos, 30.0, vc, *(np.empty(0),) * 6, np.inf, 0.0, out, np.empty((2, 3)))
    assert np.array_equal(out, np.tile(vc, (3, 1)))


def test_anchor_trajectory():
    traj = np.array([[0.0, 0.0, 0.0, 0.0], [10.0, 5.0, 0.0, 1.0], [20.0, 5.0, 10.0, 1.0]])
    p, v = np.empty(3), np.empty(3)
    T.anchor_state(traj, 5.0, p, v)
    assert np.allclose(p, [2.5, 0.0, 0.5]) and np.allclose(v, [0.5, 0.0, 0.1])
    T.anchor_state(traj, 15.0, p, v)
    assert np.allclose(p, [5.0, 5.0, 1.0]) and np.allclose(v, [0.0, 1.0, 0.0])
    T.anchor_state(traj, -1.0, p, v)
    assert np.allclose(p, 0.0) and np.allclose(v, 0.0)
    T.anchor_state(traj, 30.0, p, v)
    assert np.allclose(p, [5.0, 10.0, 1.0]) and np.allclose(v, 0.0)


def test_substeps_follow_the_stability_estimate():
    cfg = T.TetherConfig(**T.PARAMETER_SETS["bluerov2"])
    hs = T.stable_step(cfg, RHO)
    assert 0.5e-3 < hs < 3e-3
    n = T.substeps(cfg, 1e-3, RHO, 0.8)
    assert (n - 1) * 0.8 * hs < 1e-3 <= n * 0.8 * hs
    # stiffer → more substeps
    stiff = T.TetherConfig(**{**T.PARAMETER_SETS["bluerov2"], "EA": 5e6})
    assert T.substeps(stiff, 1e-3, RHO) > n


# -- configuration --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"length": 0.0}, "plant.tether.length"),
        ({"length": -3.0}, "plant.tether.length"),
        ({"segments": 0}, "plant.tether.segments"),
        ({"diameter": 0.0}, "plant.tether.diameter"),
        ({"EA": -1.0}, "plant.tether.EA"),
        ({"attach": [25.0, 0.0, 0.0]}, "plant.tether.attach"),
        ({"attach": [0.0, 0.0]}, "plant.tether.attach"),
        ({"anchor_trajectory": [[0, 0, 0, 0], [0, 1, 1, 1]]}, "plant.tether.anchor_trajectory"),
        (
            {"anchor_trajectory": [[0, 0, 0, 0]], "anchor": [1, 2, 3]},
            "plant.tether.anchor_trajectory",
        ),
        ({"anchor_trajectory": []}, "plant.tether.anchor_trajectory"),
        ({"initial_shape": "wavy"}, "plant.tether.initial_shape"),
        ({"colour": "yellow"}, "plant.tether.colour"),
    ],
)
def test_config_errors_name_the_key(change, key):
    data = {**T.PARAMETER_SETS["bluerov2"], **change}
    if "anchor_trajectory" in change and "anchor" not in change:
        del data["anchor"]
    with pytest.raises(UvdpInputError) as exc:
        T.TetherConfig.from_dict(data)
    assert str(exc.value).startswith(key + ":"), str(exc.value)
    assert "\n" not in str(exc.value)


def test_cannot_reach():
    cfg = T.TetherConfig.from_dict(T.PARAMETER_SETS["bluerov2"])
    cfg.check_reach([20.0, 0.0, 10.0])
    with pytest.raises(UvdpInputError, match=r"^plant\.tether\.length: .*cannot reach"):
        cfg.check_reach([30.0, 0.0, 20.0])


def test_parameter_sets_validate_and_initial_shapes():
    for name, data in T.PARAMETER_SETS.items():
        cfg = T.TetherConfig.from_dict(data)
        end = np.array([0.6, 0.0, 0.5]) * cfg.length
        for shape in ("straight", "catenary", "relaxed"):
            c = cfg.model_copy(update={"initial_shape": shape, "relax_time": 2.0})
            pos, vel = T.initial_state(c, end, RHO, fluid=[0.3, 0.0, 0.0])
            assert pos.shape == (cfg.segments + 1, 3), name
            assert np.allclose(pos[0], cfg.anchor) and np.allclose(pos[-1], end)
            assert np.all(np.isfinite(pos)) and np.all(vel == 0.0)
            seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
            assert seg.sum() <= cfg.length * 1.01  # never created longer than the tether


# -- explicit coupling with a vehicle ---------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "mass", "dq"), [("bluerov2", 13.5 + 6.4, 141.0), ("rexrov", 3000.0, 750.0)]
)
def test_coupled_point_vehicle_drifts_to_the_tether_equilibrium(name, mass, dq):
    """The coupling of the integration plan: each physics step the tether is advanced with the
    vehicle's state at t_k and its force enters the vehicle's acceleration explicitly (here a
    neutrally buoyant point mass with quadratic drag, semi-implicit Euler like MuJoCo's). In a
    current the vehicle drifts downstream until the tether holds it (the buoyant BlueROV2 tether
    lifts it to the surface, the heavy RexROV umbilical pulls it down): stable at h = 1 ms, nearly
    at rest after 300 s (the last, slow pendulum mode is overdamped), the pull balancing the
    drag."""
    cfg = T.TetherConfig(**T.PARAMETER_SETS[name], rho=RHO)
    h = 1e-3
    P = cfg.params(h, RHO)
    U = np.array([0.3, 0.0, 0.0])
    L = cfg.length
    x = np.array([0.5 * L, 0.0, 0.3 * L])  # the attach point is the vehicle's origin here
    v = np.zeros(3)
    pos, vel = T.initial_state(cfg, x, RHO)
    n = cfg.segments
    fluid = np.tile(U, (n + 1, 1))
    work = np.empty((3, *pos.shape))
    ten = np.empty(n)
    buf = np.empty((4, 3))
    f, wr = np.empty(3), np.empty(6)
    R = np.eye(3)
    zero = np.zeros(3)
    traj = cfg.anchor_table()
    fmax = 0.0
    vmax = 0.0
    for k in range(300_000):  # 300 s
        T.tether_vehicle_step(
            R, x, v, zero, zero, traj, k * h, h, pos, vel, fluid, P, work, ten, buf, f, wr
        )  # fmt: skip
        vr = v - U
        drag = -dq * np.linalg.norm(vr) * vr
        v = v + h * (f + drag) / mass
        x = x + h * v
        fmax = max(fmax, float(np.linalg.norm(f)))
        vmax = max(vmax, float(np.linalg.norm(v)))
    drag = -dq * np.linalg.norm(v - U) * (v - U)
    print(
        f"coupled {name}: final |v| {np.linalg.norm(v):.2e} m/s, pull {f} N, drag {drag} N, "
        f"max |f| {fmax:.1f} N, max |v| {vmax:.3f} m/s, vehicle at {x}"
    )
    assert np.all(np.isfinite(x)) and vmax < 1.0  # stable: no numerical energy
    assert np.linalg.norm(v) < 0.05
    assert np.linalg.norm(f + drag) < 0.05 * np.linalg.norm(drag)
    assert np.linalg.norm(x - cfg.anchor) <= L * 1.01  # held by the tether


def test_catenary_initial_shape_is_the_elastic_catenary():
    cfg = T.TetherConfig(**CABLE, segments=20, anchor=tuple(ANCHOR))
    pos = T.catenary_shape(cfg, ANCHOR, ATTACH, RHO)
    x, z, _ = elastic_catenary(cfg.length, W_SUB, cfg.EA, ANCHOR, ATTACH)
    s = np.linspace(0.0, cfg.length, 21)
    u = (ATTACH - ANCHOR)[:2] / np.linalg.norm((ATTACH - ANCHOR)[:2])
    ref = np.stack([ANCHOR[0] + x(s) * u[0], ANCHOR[1] + x(s) * u[1], ANCHOR[2] + z(s)], axis=1)
    assert np.abs(pos - ref).max() < 1e-8 * cfg.length
    # a buoyant tether between two points at the surface floats there instead of arching above it
    buoyant = T.TetherConfig(**T.PARAMETER_SETS["bluerov2"])
    p = T.catenary_shape(buoyant, np.zeros(3), np.array([20.0, 0.0, 0.0]), RHO)
    assert p is not None and np.all(p[:, 2] >= 0.0)
