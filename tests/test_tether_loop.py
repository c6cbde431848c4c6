"""The tether in the closed loop ([plant.tether], issue 22): the core (uvdp_mj.physics.tether, tested in
tests/test_tether.py) coupled to the vehicle through an explicit attach-point wrench.

- a vehicle held at a tilted attitude in still water sees the elastic catenary's end force at its
  attach point p + R r_a (tests/oracles.py), and the recorded body wrench of it;
- a vehicle held on station in a uniform current sees the quasi-static tension and inclination of
  the inclined-cable drag equilibrium (computed independently here, as in test_tether.py);
- a straight tether of zero length change in still water pulls, at the first step, with exactly the
  submerged weight of its last half segment (hand-computed), and that force reaches the Fossen solve
  as an external body-frame wrench while ``tau_dist`` stays the pure disturbance;
- the recorded arrays (``tether_tension``, ``tau_tether``, ``tether_shape``) round-trip through the
  store; an untethered run has none of them;
- bad input: one line naming ``plant.tether.KEY``, exit 2, nothing written.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _factory import make_scenario
from conftest import REPO, assert_input_error, uvdp
from oracles import elastic_catenary

from uvdp_mj.simulation import sim as S

BLUEROV2 = REPO / "scenarios" / "tether" / "bluerov2_tether_pid.toml"
REXROV = REPO / "scenarios" / "tether" / "rexrov_umbilical_pid.toml"


def test_vehicle_held_at_a_tilted_attitude_in_still_water_sees_the_catenary_tension():
    """The RexROV held by the pid at (φ, θ, ψ) = (6°, −4°, 40°) on its umbilical in still water:
    the tension at the attach point p + R r_a (R of the recorded attitude) is the end force of
    Irvine's elastic catenary (tests/oracles.py) between the anchor and that point, and the
    recorded body wrench is [Rᵀf; r_a × Rᵀf]. Measured (20 segments, the last second of 4 s):
    at most 0.13 % of |f| = 100 N (the tether's residual swing); the tilt moves the attach point
    0.8 m from its level position p + r_a, whose catenary is 0.88 % off."""
    att = (6.0, -4.0, 40.0)
    pose = [40.0, 0.0, 60.0, *att]
    scn = make_scenario(
        REXROV, scenario__duration=4.0, vehicle__initial_pose=pose, reference__setpoint=pose,
        plant__current__velocity=[0.0, 0.0, 0.0], plant__current__profile=None,
        plant__tether__relax_time=120.0, output__decimation=50,
    )  # fmt: skip
    res = S.run(scn)
    assert res.status == "ok"
    cfg = scn.plant.tether
    rho, g = 1028.0, 9.81
    w = (cfg.mass_per_length - rho * math.pi * cfg.diameter**2 / 4) * g
    r_a = np.asarray(cfg.attach, float)
    anchor = np.asarray(cfg.anchor, float)
    last = res.t >= 3.0
    errs = []
    for k in np.nonzero(last)[0]:
        R = _rzyx(*res.eta[k, 3:])
        attach = res.eta[k, :3] + R @ r_a
        _, _, (H, V0) = elastic_catenary(cfg.length, w, cfg.EA, anchor, attach)
        u = (attach - anchor)[:2] / np.linalg.norm((attach - anchor)[:2])
        # the force on the vehicle: −(H u, V0 − wL) (the cable pulls towards the anchor, down)
        f_ref = -np.array([H * u[0], H * u[1], V0 - w * cfg.length])
        f = res.tether_tension[k]
        errs.append(np.linalg.norm(f - f_ref) / np.linalg.norm(f_ref))
        fb = R.T @ f
        np.testing.assert_allclose(res.tau_tether[k], np.r_[fb, np.cross(r_a, fb)], rtol=1e-6,
                                   atol=1e-6)  # fmt: skip
    # tilted (the tether's moment holds roll ≈ 0.5° short of the setpoint over these 4 s)
    assert np.abs(res.eta[last, 3:] - np.radians(att)).max() < np.radians(1.0)
    print(f"catenary tension error: max {100 * max(errs):.3f} % of |f| = {np.linalg.norm(f):.1f} N")
    assert max(errs) < 0.003  # 2.4× the measured 0.126 %


def _rzyx(phi, theta, psi):
    """Body → NED rotation R_z(ψ) R_y(θ) R_x(φ) (Fossen 2021 eq. 2.18)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))  # fmt: skip
    Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


# -- a vehicle held in a uniform current: the quasi-static tension ---------------------------------
def quasi_static(L, w, EA, rho, d, cn, ct, U, anchor, attach):
    """F(L) of the static cable in a uniform current (tests/test_tether.py's independent shooting
    solution): the force the vehicle applies on the cable's end (the tether pulls with −F(L))."""
    from oracles import quasi_static as solve

    return solve(L, w, EA, rho, d, cn, ct, U, anchor, attach)[1]


def test_vehicle_held_in_a_uniform_current_sees_the_quasi_static_tension():
    # the RexROV on its umbilical, held by the pid; the tether starts settled in the current
    # (relaxed for 240 s with the ends held: its slowest mode decays in ≈ 20 s)
    scn = make_scenario(
        REXROV, scenario__duration=30.0, plant__tether__relax_time=240.0,
        plant__current__profile=None,  # uniform 0.5 m/s
    )  # fmt: skip
    res = S.run(scn)
    assert res.status == "ok"
    held = res.t >= 20.0
    drift = np.abs(res.eta[held, :3] - res.setpoint[held, :3]).max()
    assert drift < 0.01  # held within 1 cm
    f = res.tether_tension[held].mean(axis=0)
    cfg = scn.plant.tether
    rho = 1028.0
    area = math.pi * cfg.diameter**2 / 4
    w = (cfg.mass_per_length - rho * area) * 9.81
    attach = np.asarray(scn.vehicle.initial_pose[:3], float) + np.asarray(cfg.attach)
    FL = quasi_static(
        cfg.length, w, cfg.EA, rho, cfg.diameter, cfg.cd_normal, cfg.cd_tangential,
        scn.plant.current.velocity, np.asarray(cfg.anchor, float), attach,
    )  # fmt: skip
    f_ref = -FL
    t_err = abs(np.linalg.norm(f) - np.linalg.norm(f_ref)) / np.linalg.norm(f_ref)
    incl = math.atan2(f[2], math.hypot(f[0], f[1]))
    incl_ref = math.atan2(f_ref[2], math.hypot(f_ref[0], f_ref[1]))
    print(f"tension {f} N (quasi-static {f_ref}); err {100 * t_err:.2f} %")
    assert t_err < 0.05
    assert abs(incl - incl_ref) / abs(incl_ref) < 0.05
    # the recorded wrench is the body-frame wrench of the recorded force at the attach point
    R = np.eye(3)  # the vehicle holds zero attitude (within a few millidegrees)
    fb = R.T @ res.tether_tension[-1]
    r_a = np.asarray(cfg.attach)
    np.testing.assert_allclose(res.tau_tether[-1, :3], fb, rtol=1e-3, atol=1e-6)
    np.testing.assert_allclose(res.tau_tether[-1, 3:], np.cross(r_a, fb), rtol=1e-2, atol=1e-3)


@pytest.mark.parametrize("att", [(0.0, 0.0, 0.0), (10.0, -5.0, 40.0)], ids=["level", "tilted"])
def test_straight_tether_in_still_water_adds_its_submerged_weight(att):
    # vertical, exactly its length between the surface anchor and the attach point: no tension,
    # no drag at t = 0, so the force at the attach point is the last half segment's submerged
    # weight; at a non-zero attitude the attach point is p + R r_a and the body wrench
    # [Rᵀf; r_a × Rᵀf] (R = R_zyx(φ, θ, ψ), written out here)
    R = _rzyx(*np.radians(att))
    r_a0 = np.array([-1.3, 0.0, -0.8])
    pose = [*(np.array([0.0, 0.0, 20.0]) - R @ r_a0).tolist(), *att]  # attach point at (0, 0, 20)
    scn = make_scenario(
        REXROV, scenario__duration=0.01, vehicle__initial_pose=pose, reference__setpoint=pose,
        output__decimation=1,
        plant__current__velocity=[0.0, 0.0, 0.0], plant__tether__length=20.0,
        plant__tether__segments=4, plant__tether__initial_shape="straight",
        controller={"name": "open_loop", "params": {"wrench": [[0, 0, 0, 0, 0, 0, 0]]}},
    )  # fmt: skip
    res = S.run(scn)
    cfg = scn.plant.tether
    l0 = cfg.length / cfg.segments
    area = math.pi * cfg.diameter**2 / 4
    fz = (cfg.mass_per_length - 1028.0 * area) * 9.81 * l0 / 2
    np.testing.assert_allclose(res.tether_tension[0], [0.0, 0.0, fz], rtol=1e-9, atol=1e-9)
    r_a = np.asarray(cfg.attach)
    np.testing.assert_allclose(r_a, r_a0)
    fb = R.T @ np.array([0.0, 0.0, fz])  # the world force in the body frame
    np.testing.assert_allclose(res.tau_tether[0], np.r_[fb, np.cross(r_a, fb)], rtol=1e-9,
                               atol=1e-9)  # fmt: skip
    np.testing.assert_array_equal(res.tau_dist, 0.0)  # tau_dist stays the pure disturbance
    # the wrench reaches the vehicle: after one step its velocity differs from the untethered
    # one by h (M_RB + M_A)⁻¹ τ_tether
    free = S.run(make_scenario(
        REXROV, scenario__duration=0.01, vehicle__initial_pose=pose, reference__setpoint=pose,
        output__decimation=1,
        plant__current__velocity=[0.0, 0.0, 0.0], plant__tether=None,
        controller={"name": "open_loop", "params": {"wrench": [[0, 0, 0, 0, 0, 0, 0]]}},
    ))  # fmt: skip
    sim = S.build(scn)
    M = sim.vehicle.M_RB + sim.vehicle.M_A
    dnu = np.linalg.solve(M, res.tau_tether[0]) * scn.sim.timestep
    np.testing.assert_allclose(res.nu[1] - free.nu[1], dnu, rtol=1e-4, atol=1e-12)


def test_records_round_trip_and_untethered_runs_have_none(tmp_path):
    from uvdp_mj.simulation.store import load_timeseries, write_result

    res = S.run(make_scenario(BLUEROV2, scenario__duration=0.5))
    n1 = make_scenario(BLUEROV2).plant.tether.segments + 1
    assert res.tether_tension.shape == (len(res.t), 3)
    assert res.tau_tether.shape == (len(res.t), 6)
    assert res.tether_shape.shape == (len(res.t), 3 * n1)
    np.testing.assert_allclose(res.tether_shape[:, :3], 0.0)  # node 0: the anchor
    write_result(res, tmp_path / "timeseries.parquet")
    ts = load_timeseries(tmp_path)
    for key in ("tether_tension", "tau_tether", "tether_shape"):
        np.testing.assert_array_equal(ts[key], getattr(res, key))
    plain = S.run(make_scenario(BLUEROV2, scenario__duration=0.5, plant__tether=None))
    assert plain.tether_tension is None and "tether_tension" not in plain.arrays()


# -- bad input: one line naming the key, exit 2, nothing written ---------------------------------------
@pytest.mark.parametrize(
    "setting, key",
    [
        ("plant.tether.length=0.0", "plant.tether.length"),
        ("plant.tether.length=-5.0", "plant.tether.length"),
        ("plant.tether.segments=0", "plant.tether.segments"),
        ("plant.tether.attach=[50.0, 0.0, 0.0]", "plant.tether.attach"),
        ("plant.tether.length=15.0", "plant.tether.length"),  # the anchor is 22.4 m away
    ],
)
def test_bad_tether_input_is_one_line_exit_2(tmp_path, setting, key):
    out = tmp_path / "run"
    proc = uvdp("run", BLUEROV2, "--out", out, "--set", setting, "--no-rerun", "--no-plots")
    err = assert_input_error(proc, key, str(BLUEROV2.name))
    if setting.endswith("=15.0"):
        assert "cannot reach" in err
    assert not out.exists()


def test_recording_draws_the_tether_and_the_figure_is_written(tmp_path):
    from collections import defaultdict

    from rerun.chunk import RrdReader

    from uvdp_mj.interfaces.figures import write_figures
    from uvdp_mj.interfaces.rerun_sink import write_recording

    res = S.run(make_scenario(BLUEROV2, scenario__duration=0.5))
    n = len(res.t)
    rows: dict[str, int] = defaultdict(int)
    path = write_recording(res, tmp_path / "rec.rrd")
    for c in RrdReader(path).stream().to_chunks():
        if not c.is_static:
            rows[c.entity_path] += c.num_rows
    assert rows["/world/tether"] == n  # one line strip per recorded row
    for comp in ("n", "e", "d", "abs"):
        assert rows[f"/plots/tether_tension/{comp}"] == n
    paths = write_figures(res, tmp_path / "figures")
    assert (tmp_path / "figures" / "fig10_tether.png") in paths
    assert (tmp_path / "figures" / "fig10_tether.png").stat().st_size > 10_000


def test_sheared_current_profile_at_the_nodes_and_at_the_vehicle():
    # [plant.current] profile: velocity × factor(z), piecewise linear; the vehicle sees the factor
    # of its initial depth, each node that of its own depth
    scn = make_scenario(REXROV, scenario__duration=0.01, output__decimation=1)
    cur = scn.plant.current
    assert cur.profile is not None
    sim = S.build(scn)
    res = S.execute(sim)
    z0 = scn.vehicle.initial_pose[2]
    np.testing.assert_allclose(
        res.fluid_velocity[0], np.asarray(cur.velocity) * cur.profile_factor(z0)
    )
    zs, fs = np.array(cur.profile).T
    TN = sim.loop.TN
    expected = np.asarray(cur.velocity) * np.interp(TN[0][:, 2], zs, fs)[:, None]
    # the fluid was set at the start of the last step, from the node positions then (≤ mm away)
    np.testing.assert_allclose(TN[2], expected, atol=1e-4)
    assert TN[2][0, 1] == pytest.approx(0.5) and TN[2][-1, 1] < 0.26


def test_bad_current_profile_is_one_line_exit_2(tmp_path):
    out = tmp_path / "run"
    proc = uvdp(
        "run", REXROV, "--out", out, "--set", "plant.current.profile=[[10.0, 1.0], [5.0, 0.5]]"
    )
    assert_input_error(proc, "plant.current.profile", "increasing")
    assert not out.exists()


def test_waves_reach_the_nodes_every_fluid_period():
    # with waves the nodes' fluid is current + the Airy particle velocity at each node, refreshed
    # every sim.TETHER_FLUID_PERIOD (20 ms = 40 steps at 0.5 ms) and held in between
    from uvdp_mj.physics.tether import fluid_at_nodes

    scn = make_scenario(
        BLUEROV2, scenario__duration=0.04, plant__waves={"hs": 0.5, "tp": 5.0, "ramp_time": 0.0}
    )
    sim = S.build(scn)
    assert sim.loop.I[S.L.I_TETHER_FLUID_EVERY] == 40
    res = S.execute(sim)
    assert res.status == "ok"
    # refreshed at steps 0, 40 and 80 = N (the final evaluation, t = 0.04 s)
    TN = sim.loop.TN
    sea = sim.sea
    out = np.zeros_like(TN[2])
    scratch = np.zeros((2, 3))
    a = sea.args
    fluid_at_nodes(
        TN[0], 0.04, np.asarray(scn.plant.current.velocity, float), *a[:6], sea.depth,
        sea.ramp_time, out, scratch,
    )  # fmt: skip
    # the node positions moved by < 1 mm since the refresh at the start of the final evaluation
    np.testing.assert_allclose(TN[2], out, atol=1e-4)
    assert np.abs(TN[2] - np.asarray(scn.plant.current.velocity)).max() > 1e-3  # waves are there


def test_summary_has_the_full_rate_tether_block():
    """Recorded at every step, the record's |f| and |τ_applied[:3]| give the summary's tether
    block by hand: max and mean tension, the thrusters' mean force and the tension's share of it
    (measured: 1.99 N, 1.85 N, share 1.075)."""
    from uvdp_mj.simulation.metrics import summarize

    scn = make_scenario(BLUEROV2, scenario__duration=0.5, output__decimation=1)
    res = S.run(scn)
    tb = summarize(res, scn)["tether"]
    T = np.linalg.norm(res.tether_tension, axis=1)[:-1]  # the applied steps (not the final row)
    U = np.linalg.norm(np.asarray(res.tau_applied)[:-1, :3], axis=1)
    assert tb["max_tension"] == pytest.approx(T.max(), rel=1e-9)
    assert tb["mean_tension"] == pytest.approx(T.mean(), rel=1e-9)
    assert tb["mean_thrust_force"] == pytest.approx(U.mean(), rel=1e-9)
    assert tb["tension_share"] == pytest.approx(T.mean() / U.mean(), rel=1e-9)
    assert 0.5 < tb["tension_share"] < 2.0 and tb["segments"] == 20
    plain = S.run(make_scenario(BLUEROV2, scenario__duration=0.5, plant__tether=None))
    assert "tether" not in summarize(plain, scn)


def test_a_stiff_last_segment_against_a_light_vehicle_is_warned_of():
    # h·√(k/m) > 0.5 with k = EA/l₀ of the last segment and m the vehicle's mass
    scn = make_scenario(BLUEROV2, plant__tether__EA=1.0e9, plant__tether__initial_shape="catenary")
    with pytest.warns(UserWarning, match="plant.tether.EA: .*explicit coupling"):
        S.build(scn)


def test_output_estimate_counts_the_tether_columns():
    from uvdp_mj.simulation import output_size as limits

    scn = make_scenario(BLUEROV2)
    sim = S.build(make_scenario(BLUEROV2, scenario__duration=0.01))
    assert limits.tether_columns(scn) == sum(
        sim.layout[k].stop - sim.layout[k].start
        for k in ("tether_tension", "tau_tether", "tether_shape")
    )
    assert limits.tether_columns(make_scenario(BLUEROV2, plant__tether=None)) == 0
