"""A sea with a surface and a floor (plant.surface, [plant.seabed]) on the RexROV, the BlueROV2
Heavy and the standard BlueROV2, against waterlines and resting depths computed here by hand.

Free surface (z = 0, NED): the displaced volume ∇ spread uniformly over the hull's collision
box; a level vehicle floats where the submerged share s = (W − T_up)/B, i.e. with its box's
bottom s·2h below the surface: z = s·2h − (c_z + h). Seabed: a negatively buoyant vehicle rests
with its box's lowest point on the floor, z = depth − (c_z + h), and the floor carries W − B."""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics import vehicle as V
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation.metrics import summarize

ROOT = Path(__file__).resolve().parents[1]
MODELS = {"rexrov": "rov6dof", "bluerov2_heavy": "bluerov2_heavy", "bluerov2": "bluerov2"}
H = {"rov6dof": 0.001, "bluerov2_heavy": 0.0005, "bluerov2": 0.0005}


def _scenario(tmp_path, model, body="", pose=(0, 0, 5), duration=5.0, setpoint=None, name="b"):
    """A scenario FILE (its load-time errors and warnings, and ``uvdp run``, are tested on it;
    ``_run`` reads it through ``make_scenario``)."""
    sp = setpoint if setpoint is not None else pose
    text = (
        f'[scenario]\nname = "{name}"\nduration = {duration}\n'
        f"[sim]\ntimestep = {H[model]}\ncontrol_period = 0.01\n"
        f'[vehicle]\nmodel = "{model}"\ninitial_pose = [{pose[0]}, {pose[1]}, {pose[2]}, 0, 0, 0]\n'
        f"[reference]\nsetpoint = [{sp[0]}, {sp[1]}, {sp[2]}, 0, 0, 0]\n"
        '[controller]\nname = "open_loop"\n'
        f"{body}\n[output]\nrerun = false\nplots = false\ndecimation = 20\n"
    )
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


def _run(path, sets=()):
    scn = make_scenario(path, sets=sets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = simmod.build(scn)
        res = simmod.execute(sim)
    return scn, sim, res


def _hand(model, buoyancy_scale=1.0):
    m = V.load_model(ROOT / "models" / f"{model}.xml")
    d = V.describe(m)
    return d, V.hull_box(m, d.body_id), buoyancy_scale * d.buoyancy


def _waterline(model, thrust_up=0.0):
    d, hull, B = _hand(model)
    s = (d.weight - thrust_up) / B
    assert 0 < s < 1
    return s * 2 * hull[5] - (hull[2] + hull[5])


@pytest.mark.parametrize("key", ["rexrov", "bluerov2"])
def test_positively_buoyant_vehicle_floats_at_its_waterline(tmp_path, key):
    """Released at its hand-computed waterline it stays there (the buoyancy of the submerged
    part balances the weight exactly), and the whole run is counted surfaced."""
    model = MODELS[key]
    z = _waterline(model)  # RexROV 0.7773 m, BlueROV2 0.1026 m
    scn, _, res = _run(_scenario(tmp_path, model, "[plant]\nsurface = true", (0, 0, z), 3.0))
    assert res.status == "ok"
    assert np.abs(res.eta[:, 2] - z).max() < 5e-4, (z, res.eta[:, 2].min(), res.eta[:, 2].max())
    assert np.abs(np.degrees(res.eta[:, 3:5])).max() < 1e-3  # level stays level
    b = summarize(res, scn)["bounds"]
    assert b["surfaced_time"] == pytest.approx(3.0, abs=1e-9)
    assert b["seabed_contact_time"] is None and b["min_altitude"] is None


def test_released_bluerov2_rises_and_floats(tmp_path):
    """From 0.4 m deep the standard BlueROV2 (B − W = +2 N) rises, stops at the surface and
    oscillates about its waterline (heave is lightly damped: no wave radiation is modelled)."""
    z = _waterline("bluerov2")
    p = _scenario(tmp_path, "bluerov2", "[plant]\nsurface = true", (0, 0, 0.4), 30.0)
    scn, _, res = _run(p, ["output.decimation=1"])
    late = res.t >= 20.0
    assert abs(res.eta[late, 2].mean() - z) < 2e-3, res.eta[late, 2].mean()
    assert res.eta[:, 2].min() > z - 0.06  # never lifted out of the water
    assert summarize(res, scn)["bounds"]["surfaced_time"] > 10.0  # its top bobs through it
    # without the surface (the deep-water model) it would simply keep rising
    scn, _, res = _run(p, ["plant.surface=false", "scenario.duration=10"])
    assert res.eta[-1, 2] < -0.5
    assert summarize(res, scn)["bounds"]["surfaced_time"] is None


def test_bluerov2_driven_up_floats_lower(tmp_path):
    """20 N up on the two vertical thrusters (open loop): s = (W − 20 N)/B, z = 0.058 m; the
    thrusters (9.25 and 2.5 cm below the origin) stay in the water."""
    z = _waterline("bluerov2", 20.0)
    body = "[plant]\nsurface = true\n[controller.params]\nthrust = [[0, 0, 0, 0, 0, 10, 10]]\n"
    p = _scenario(tmp_path, "bluerov2", body, (0, 0, z), 6.0)
    _, _, res = _run(p, ["output.decimation=1"])
    # the rotors spin up from rest (von Benzon's K(s)): it dips, then bobs about z (≈ 0.8 s)
    late = res.t >= 1.0
    assert abs(res.eta[late, 2].mean() - z) < 1e-3, (z, res.eta[late, 2].mean())
    assert np.abs(res.eta[late, 2] - z).max() < 6e-3


def test_rexrov_driven_up_at_full_thrust_stops_at_the_surface(tmp_path):
    """Its vertical thrusters (site z = −0.53 m: above the origin) lose their thrust once out of
    the water, so 4 × 2000 N up cannot lift the RexROV out; without a surface it flies."""
    body = (
        "[plant]\nsurface = true\n[controller.params]\nthrust = [[0, "
        + ", ".join(["2000"] * 4 + ["0"] * 4)
        + "]]\n"
    )
    p = _scenario(tmp_path, "rov6dof", body, (0, 0, 2), 10.0)
    _, _, res = _run(p)
    assert res.status == "ok"
    # at 2.5 m/s it broaches (its origin 0.12 m above the water at most, measured), falls back
    # and bobs with its vertical thrusters' sites (0.53 m above the origin) at the surface
    assert res.eta[:, 2].min() > -0.3, res.eta[:, 2].min()
    late = res.eta[res.t >= 6.0, 2]
    assert 0.15 < late.min() and late.max() < 0.9, (late.min(), late.max())
    _, _, res = _run(p, ["plant.surface=false"])
    assert res.eta[:, 2].min() < -1.0


def test_vehicle_below_the_surface_sees_exactly_todays_forces(tmp_path):
    p = _scenario(tmp_path, "bluerov2", "[plant]\nsurface = true", (0, 0, 3), 2.0)
    _, _, on = _run(p)
    _, _, off = _run(p, ["plant.surface=false"])
    assert on.eta[-1, 2] < 3.0 and on.eta[:, 2].min() > 1.0  # it rose, far from the surface
    np.testing.assert_array_equal(on.eta, off.eta)
    np.testing.assert_array_equal(on.tau_applied, off.tau_applied)


@pytest.mark.parametrize(
    "key,scale", [("rexrov", 0.95), ("bluerov2_heavy", 1.0), ("bluerov2", 0.9)]
)
def test_negatively_buoyant_vehicle_settles_on_the_floor(tmp_path, key, scale):
    """It rests with its box's lowest point on the floor (MuJoCo's soft contact: ≤ 2 mm into it),
    the floor carrying W − B (the contact enters Fossen's acceleration: not the M_RB/(M_RB+M_A)
    share a contact against MuJoCo's rigid body alone would carry); contact time counted."""
    model = MODELS[key]
    d, hull, B = _hand(model, scale)
    depth = 10.0
    z_rest = depth - (hull[2] + hull[5])
    body = f"[plant.seabed]\ndepth = {depth}\n[vehicle.overrides]\nbuoyancy_scale = {scale}\n"
    p = _scenario(tmp_path, model, body, (0, 0, z_rest - 0.01), 6.0, setpoint=(0, 0, 9))
    scn, sim, res = _run(p)
    assert res.status == "ok"
    pen = res.eta[-1, 2] - z_rest
    assert 0.0 <= pen < 2e-3, pen
    assert np.abs(np.degrees(res.eta[-1, 3:5])).max() < 0.05
    fz = -sim.data.qfrc_constraint[sim.vehicle.qvel_adr + 2]  # the floor's push, up (N)
    assert fz == pytest.approx(d.weight - B, rel=0.02)
    b = summarize(res, scn)["bounds"]
    assert 0.5 * 6.0 < b["seabed_contact_time"] <= 6.0
    assert -2e-3 < b["min_altitude"] <= 0.0
    assert b["surfaced_time"] is None


def test_floor_holds_against_a_push_below_friction(tmp_path):
    """On the floor (μ = 0.5) a horizontal push below μ·(W − B) barely moves the vehicle; one
    above it slides it (open loop, BlueROV2 Heavy at buoyancy_scale 0.5: W − B ≈ 64 N)."""
    d, hull, B = _hand("bluerov2_heavy", 0.5)
    N = d.weight - B
    z_rest = 10.0 - (hull[2] + hull[5])
    moved = {}
    for frac in (0.3, 2.0):
        X = frac * V.SEABED_FRICTION[0] * N
        body = (
            "[plant.seabed]\ndepth = 10\n[vehicle.overrides]\nbuoyancy_scale = 0.5\n"
            f'[controller]\nname = "open_loop"\n[controller.params]\n'
            f"wrench = [[0, 0, 0, 0, 0, 0, 0], [1, {X}, 0, 0, 0, 0, 0]]\n"
        )
        text = _scenario(tmp_path, "bluerov2_heavy", "", (0, 0, z_rest), 3.0).read_text()
        text = text.replace('[controller]\nname = "open_loop"\n', "") + body
        p = tmp_path / f"f{frac}.toml"
        p.write_text(text)
        _, _, res = _run(p)
        moved[frac] = res.eta[-1, 0] - res.eta[res.t >= 1.0][0, 0]
    assert abs(moved[0.3]) < 0.01 and moved[2.0] > 0.1, moved


@pytest.mark.parametrize(
    "body,sets,key",
    [
        ("[plant.seabed]\ndepth = 10", ["reference.setpoint=[0, 0, 12, 0, 0, 0]"],
         "reference.setpoint"),
        ("[plant.seabed]\ndepth = 10", ["vehicle.initial_pose=[0, 0, 10, 0, 0, 0]"],
         "vehicle.initial_pose"),
        ("[plant.seabed]\ndepth = 10\nslope = [10, 0]", ["reference.setpoint=[20, 0, 12, 0, 0, 0]"],
         None),  # 12 m is above the sloped floor at x = 20 m (13.5 m): fine
        ("[plant]\nsurface = true", ["vehicle.initial_pose=[0, 0, -1, 0, 0, 0]"],
         "vehicle.initial_pose"),
        ("[plant]\nsurface = true", ["reference.setpoint=[0, 0, -0.5, 0, 0, 0]"],
         "reference.setpoint"),
    ],
)  # fmt: skip
def test_poses_outside_the_water_are_refused(tmp_path, body, sets, key):
    p = _scenario(tmp_path, "bluerov2", body, (0, 0, 5))
    if key is None:
        load_scenario(p, sets)
        return
    with pytest.raises(UvdpInputError, match=re.escape(key) + ": z = "):
        load_scenario(p, sets)


def test_waypoint_below_the_seabed_names_its_row(tmp_path):
    p = _scenario(tmp_path, "bluerov2", "[plant.seabed]\ndepth = 10", (0, 0, 5))
    text = p.read_text().replace(
        "setpoint = [0, 0, 5, 0, 0, 0]",
        "waypoints = [[0, 0, 0, 5, 0, 0, 0], [2, 0, 0, 11, 0, 0, 0]]",
    )
    p.write_text(text)
    with pytest.raises(UvdpInputError, match=r"reference\.waypoints\[1\]: z = 11 m"):
        load_scenario(p)


def test_setpoint_at_the_surface_is_warned_of(tmp_path):
    p = _scenario(tmp_path, "bluerov2", "[plant]\nsurface = true", (0, 0, 5), setpoint=(0, 0, 0))
    with pytest.warns(UserWarning, match=r"reference\.setpoint: z = 0 holds"):
        load_scenario(p)


def test_bounds_warnings_give_the_numbers():
    from uvdp_mj.simulation.metrics import bounds_warnings

    assert bounds_warnings({"surfaced_time": None, "seabed_contact_time": None}) == []
    assert bounds_warnings({"surfaced_time": 0.0, "seabed_contact_time": 0.0}) == []
    (s, g) = bounds_warnings(
        {"surfaced_time": 22.65, "seabed_contact_time": 14.69, "min_altitude": -0.00306}
    )
    assert "22.6 s" in s and "surface" in s
    assert "14.7 s" in g and "3.06 mm" in g


@pytest.mark.parametrize("key", list(MODELS))
def test_clearance_is_mujocos_contact_distance_on_a_sloped_floor(key):
    """seabed_clearance (the loop's count of contact and min_altitude) against MuJoCo's own
    box–plane distance, on a 10°/−5° slope with the vehicle rolled, pitched and turned."""
    import mujoco

    from uvdp_mj.physics.kinematics import quat_from_euler, rzyx
    from uvdp_mj.physics.plant import seabed_clearance

    model = MODELS[key]
    slope = (10.0, -5.0)
    m = V.load_model(ROOT / "models" / f"{model}.xml", seabed=(10.0, slope))
    desc = V.describe(m)
    hull = V.hull_box(m, desc.body_id)
    point, normal = V.seabed_plane(10.0, slope)
    plane = np.r_[normal, point[2], 0.0, 0.0]
    d = mujoco.MjData(m)
    m.geom_margin[:] = 5.0  # MuJoCo reports the distance of every pair within 5 m
    att = np.radians([7.0, -4.0, 30.0])
    for x, z in ((3.0, 9.0), (-2.0, 9.4), (1.0, 10.2)):
        eta = np.r_[x, 1.5, z, att]
        d.qpos[desc.qpos_adr : desc.qpos_adr + 3] = eta[:3]
        d.qpos[desc.qpos_adr + 3 : desc.qpos_adr + 7] = quat_from_euler(*att)
        mujoco.mj_forward(m, d)
        dist = min(float(c.dist) for c in d.contact[: d.ncon])
        R = np.ascontiguousarray(rzyx(*att))
        assert seabed_clearance(R, eta, hull, plane) == pytest.approx(dist, abs=1e-9)


def test_submerged_part_against_a_fine_voxel_count():
    """submerged_buoyancy (8 × 8 columns, each cut exactly) against a 80³ voxel count of the
    uniform box under z = 0, tilted: the share to 0.5 %, the centre of buoyancy to 3 mm; and
    exactly the model's (s = 1, r_b) when the box's top is just at the surface."""
    from uvdp_mj.physics.kinematics import rzyx
    from uvdp_mj.physics.plant import hull_extent, submerged_buoyancy

    d, hull, _ = _hand("bluerov2")
    r_b = np.asarray(d.r_b, float)
    n = 80
    u = (np.arange(n) + 0.5) / n * 2 - 1
    X, Y, Z = np.meshgrid(u, u, u, indexing="ij")
    pts = hull[:3] + np.c_[X.ravel(), Y.ravel(), Z.ravel()] * hull[3:]
    out = np.zeros(6)
    for att, z in (((10.0, 5.0, 30.0), 0.02), ((-25.0, 15.0, 0.0), 0.08), ((0.0, 0.0, 0.0), 0.0)):
        R = np.ascontiguousarray(rzyx(*np.radians(att)))
        wet = z + pts @ R[2] > 0.0
        s = submerged_buoyancy(R, z, hull, r_b, out)
        assert s == pytest.approx(wet.mean(), abs=5e-3), att
        want = r_b + pts[wet].mean(axis=0) - hull[:3]
        np.testing.assert_allclose(out[:3], want, atol=3e-3, err_msg=str(att))
    R = np.ascontiguousarray(rzyx(*np.radians((10.0, 5.0, 30.0))))
    top, _ = hull_extent(R, 0.0, hull)
    z = -top  # the box's top exactly at z = 0
    assert submerged_buoyancy(R, z, hull, r_b, out) == 1.0
    np.testing.assert_allclose(out[:3], r_b, atol=1e-15)


def test_cli_refuses_a_setpoint_below_the_seabed(tmp_path, capsys):
    from uvdp_mj.interfaces.cli import main

    p = _scenario(
        tmp_path, "bluerov2", "[plant.seabed]\ndepth = 10", (0, 0, 5), setpoint=(0, 0, 12)
    )
    rc = main(["run", str(p), "--out", str(tmp_path / "out"), "--no-plots", "--no-rerun"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and not (tmp_path / "out").exists()
    assert "reference.setpoint: z = 12 m is at or below the seabed" in err[0]
