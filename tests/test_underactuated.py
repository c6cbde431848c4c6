"""Under-actuated vehicles (issue 20): a TAM of rank < 6 whose missing directions are passively
stable (roll/pitch with a positive righting stiffness), the allocation in the actuated subspace,
the model check (MuJoCo's fluid model refused, the largest physics step) and the warnings of a run.

Every expected value is computed here independently: the pseudo-inverse of the actuated rows by
hand (Bᵀ(BBᵀ)⁻¹), the natural period in closed form from the published numbers, the bounded least
squares with scipy, the TAM from the published thruster geometry.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario
from scipy.optimize import lsq_linear

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import ModelError, UvdpInputError
from uvdp_mj.interfaces.cli import main as uvdp_main
from uvdp_mj.physics.allocation import allocate, effective_tam, refresh_effective_tam
from uvdp_mj.physics.vehicle import (
    DOF_NAMES,
    STEP_DIVISOR,
    classify_dofs,
    describe,
    load_model,
    restoring_stiffness,
)
from uvdp_mj.simulation.sim import build, run

ROOT = Path(__file__).resolve().parents[1]
STANDARD = ROOT / "models" / "bluerov2.xml"
HEAVY = ROOT / "models" / "bluerov2_heavy.xml"
REXROV = ROOT / "models" / "rov6dof.xml"

#: Wu 2018 (shared/reference/bluerov2_heavy.md), NED/FRD, body origin = CB
WU = {"m": 11.5, "I": 0.16, "z_g": 0.02, "B": 114.8, "A_pq": 0.12, "g": 9.81}
#: standard frame (HKPolyU-UAV/bluerov2 actuators.xacro, FLU from the CG), converted here
H_FLU = [
    ((0.1355, -0.1, -0.0725), math.pi / 4),
    ((0.1355, 0.1, -0.0725), -math.pi / 4),
    ((-0.1475, -0.1, -0.0725), 3 * math.pi / 4),
    ((-0.1475, 0.1, -0.0725), -3 * math.pi / 4),
]
V_FLU = [(0.0025, -0.1105, -0.005), (0.0025, 0.1105, -0.005)]


def published_tam() -> np.ndarray:
    """[d; r × d] from the published FLU poses: FRD = (x, −y, −z), origin 2 cm above the CG."""
    cols = []
    shift = np.array([0.0, 0.0, WU["z_g"]])
    for p, yaw in H_FLU:
        r = np.array([p[0], -p[1], -p[2]]) + shift
        d = np.array([math.cos(yaw), -math.sin(yaw), 0.0])  # link x axis, FLU -> FRD
        cols.append(np.r_[d, np.cross(r, d)])
    for p in V_FLU:
        r = np.array([p[0], -p[1], -p[2]]) + shift
        d = np.array([0.0, 0.0, -1.0])  # pitched −90° in FLU: up
        cols.append(np.r_[d, np.cross(r, d)])
    return np.column_stack(cols)


@pytest.fixture(scope="module")
def std():
    return describe(load_model(STANDARD), STANDARD)


# -- the vehicle ---------------------------------------------------------------------------------
def test_standard_bluerov2_is_rank_5_with_pitch_passive(std):
    np.testing.assert_allclose(std.tam, published_tam(), rtol=0, atol=1e-9)
    assert np.linalg.matrix_rank(std.tam) == 5
    assert std.actuated_dofs == ("x", "y", "z", "roll", "yaw")
    assert std.passive_dofs == ("pitch",)
    np.testing.assert_array_equal(std.actuated_mask, [1, 1, 1, 1, 0, 1])
    # the missing direction: the horizontals' pitch moment comes with their surge force
    # (M = 0.0925 X − 0.0025 Z): the left null vector of the TAM, by hand
    n = np.array([0.0925, 0.0, -0.0025, 0.0, -1.0, 0.0])
    np.testing.assert_allclose(n @ std.tam, 0.0, atol=1e-12)
    # Wu's published numbers
    assert std.mass == WU["m"] and std.weight == pytest.approx(112.815)
    assert std.buoyancy == pytest.approx(WU["B"], rel=1e-8)
    np.testing.assert_allclose(std.r_g, [0, 0, 0.02])
    np.testing.assert_allclose(std.r_b, [0, 0, 0])
    np.testing.assert_allclose(np.diag(std.M_A), [5.5, 12.7, 14.57, 0.12, 0.12, 0.12])
    np.testing.assert_allclose(std.D_l, [4.03, 6.22, 5.18, 0.07, 0.07, 0.07])
    np.testing.assert_allclose(std.D_q, [18.18, 21.66, 36.99, 1.55, 1.55, 1.55])


def test_natural_period_closed_form(std):
    """T = 2π √((I_yy + m z_g² + A_qq) / (z_g W − z_b B)), from the published numbers."""
    W = WU["m"] * WU["g"]
    G = WU["z_g"] * W  # z_b = 0
    J = WU["I"] + WU["m"] * WU["z_g"] ** 2 + WU["A_pq"]
    T = 2 * math.pi * math.sqrt(J / G)
    print(f"\n[natural period] pitch: G = {G:.4f} N m/rad, J = {J:.4f} kg m^2, T = {T:.4f} s")
    assert std.restoring_stiffness[4] == pytest.approx(G, rel=1e-12)
    assert std.natural_periods["pitch"] == pytest.approx(T, rel=1e-12)
    assert T == pytest.approx(2.2315, abs=1e-4)
    np.testing.assert_array_equal(restoring_stiffness(1.0, 1.0, [0, 0, 0.1], [0, 0, 0])[[0, 5]], 0)


def test_full_rank_vehicles_unchanged():
    for path in (REXROV, HEAVY):
        d = describe(load_model(path), path)
        assert d.actuated_dofs == DOF_NAMES and d.passive_dofs == ()


def test_classify_refuses_missing_yaw_naming_it():
    tam = np.eye(6)[:, [0, 1, 2, 3, 4]]  # nothing makes yaw
    with pytest.raises(ModelError, match=r"rank 5 < 6: the direction yaw is not actuated") as e:
        classify_dofs(tam, np.array([0, 0, 0, 1.0, 1.0, 0]), "v.xml")
    assert "\n" not in str(e.value) and "v.xml" in str(e.value)


def test_classify_refuses_unstable_pitch():
    tam = np.eye(6)[:, [0, 1, 2, 3, 5]]  # pitch missing
    assert classify_dofs(tam, np.array([0, 0, 0, 1.0, 1.0, 0]))[4] is False
    with pytest.raises(
        ModelError, match="direction pitch is not actuated and not passively stable"
    ):
        classify_dofs(tam, np.array([0, 0, 0, -1.0, -1.0, 0]))


def test_classify_two_passive_dofs():
    tam = np.eye(6)[:, [0, 1, 2, 5]]  # roll and pitch both left to the righting moment
    assert classify_dofs(tam, np.array([0, 0, 0, 1.0, 1.0, 0])) == (
        True, True, True, False, False, True,
    )  # fmt: skip


def _copy(tmp_path: Path, name: str, edit) -> Path:
    text = STANDARD.read_text()
    new = edit(text)
    assert new != text
    out = tmp_path / name
    out.write_text(new)
    return out


def _check_exit(capsys, path) -> tuple[int, str]:
    code = uvdp_main(["model", "--check", str(path)])
    out, err = capsys.readouterr()
    return code, out + err


def test_cg_above_cb_is_refused(tmp_path, capsys):
    path = _copy(
        tmp_path,
        "cg_above.xml",
        lambda s: s.replace('inertial pos="0 0 0.02"', 'inertial pos="0 0 -0.02"'),
    )
    code, text = _check_exit(capsys, path)
    print(f"\n[cg above cb] {text.strip()}")
    assert code == 2 and text.count("\n") == 1 and "cg_above.xml" in text
    assert "rank 5 < 6" in text and "pitch" in text and "not passively stable" in text


def test_check_accepts_the_standard_bluerov2(capsys):
    code, text = _check_exit(capsys, STANDARD)
    assert code == 0 and "TAM rank 5, passive pitch" in text


@pytest.mark.parametrize(
    "attr, edit",
    [
        ("density", lambda s: s.replace('density="0"', 'density="1000"')),
        ("viscosity", lambda s: s.replace('viscosity="0"', 'viscosity="0.0009"')),
        (
            "fluidshape",
            lambda s: s.replace(
                '<geom name="hull_collision" class="collision"',
                '<geom name="hull_collision" class="collision" fluidshape="ellipsoid"',
            ),
        ),
    ],
)
def test_mujoco_fluid_model_is_refused(tmp_path, capsys, attr, edit):
    path = _copy(tmp_path, f"fluid_{attr}.xml", edit)
    code, text = _check_exit(capsys, path)
    print(f"\n[fluid {attr}] {text.strip()}")
    assert code == 2 and text.count("\n") == 1 and f"fluid_{attr}.xml" in text
    assert attr in text and "Fossen" in text


def test_model_json_and_text(std):
    out = subprocess.run(
        [sys.executable, "-m", "uvdp_mj.interfaces.cli", "model", "bluerov2", "--json"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    report = json.loads(out.stdout)
    assert report["actuated_dofs"] == ["x", "y", "z", "roll", "yaw"]
    assert report["passive_dofs"] == ["pitch"]
    assert report["max_timestep"] == pytest.approx(std.max_timestep)
    assert report["natural_periods"]["pitch"] == pytest.approx(2.2315, abs=1e-4)
    text = subprocess.run(
        [sys.executable, "-m", "uvdp_mj.interfaces.cli", "model", str(STANDARD)],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "actuated DOFs: x y z roll yaw" in text
    assert re.search(r"passive DOFs .*pitch .*natural period 2\.23\d* s", text)
    assert "largest physics step for accuracy: 0.000888 s" in text


def test_max_timestep_rule(std):
    """h_max = min over the modes, recomputed here: roll/pitch 1/ω_n, (M_ii)/(D_l + 2 D_q 0.2),
    rotor K(s) fastest pole / 10."""
    M = np.diag(std.M_RB + std.M_A)
    tau = list(M / (std.D_l + 2 * std.D_q * 0.2))
    tau += [math.sqrt(M[i] / std.restoring_stiffness[i]) for i in (3, 4)]
    rotor = 1.0 / np.abs(np.roots([1, 89, 9258, 108700])).max()
    h = min(min(tau) / STEP_DIVISOR, rotor / 10.0)
    assert std.max_timestep == pytest.approx(h, rel=1e-12)
    assert 0.0005 < std.max_timestep < 0.001  # the scenarios' 0.5 ms passes, 10 ms warns


# -- the allocation --------------------------------------------------------------------------------
def test_allocation_in_the_actuated_subspace(std):
    B = std.tam
    n = B.shape[1]
    B_eff, B_pinv = effective_tam(B, np.ones(n), np.ones(n, bool), std.actuated)
    A = std.actuated_mask
    Ba = B[A]  # 5 × 6, full row rank
    hand = Ba.T @ np.linalg.inv(Ba @ Ba.T)  # the minimum-norm right inverse
    tau = np.array([3.0, -2.0, 4.0, 0.3, 5.0, -0.4])  # asks pitch for 5 N m: dropped
    u = np.zeros(n)
    sat = allocate(tau, B_eff, B_pinv, np.full(n, -40.2), np.full(n, 51.5), u)
    assert sat == 0
    np.testing.assert_allclose(u, hand @ tau[A], rtol=1e-12, atol=1e-12)
    applied = B @ u
    np.testing.assert_allclose(applied[A], tau[A], atol=1e-12)  # actuated: exact
    assert applied[4] == pytest.approx(0.0925 * applied[0] - 0.0025 * applied[2], abs=1e-12)
    # plain B⁺ of the rank-5 TAM (least squares over all six) would give up actuated wrench
    u_ls = np.linalg.pinv(B) @ tau
    assert np.abs((B @ u_ls)[A] - tau[A]).max() > 0.1


def test_saturated_allocation_minimises_the_actuated_residual(std):
    B = std.tam
    n = B.shape[1]
    lo, hi = np.full(n, -40.2), np.full(n, 51.5)
    B_eff, B_pinv = effective_tam(B, np.ones(n), np.ones(n, bool), std.actuated)
    A = std.actuated_mask
    tau = np.array([150.0, 60.0, -30.0, 2.0, 10.0, 8.0])  # beyond the capacity in surge
    u = np.zeros(n)
    assert allocate(tau, B_eff, B_pinv, lo, hi, u) == 1
    assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
    ref = lsq_linear(B[A], tau[A], bounds=(lo, hi), tol=1e-12)
    r_ours = np.linalg.norm(B[A] @ u - tau[A])
    r_ref = np.linalg.norm(B[A] @ ref.x - tau[A])
    print(f"\n[saturated] actuated residual {r_ours:.6f} vs scipy lsq_linear {r_ref:.6f}")
    assert r_ours == pytest.approx(r_ref, rel=1e-5, abs=1e-6)


def test_refresh_after_a_fault_keeps_the_passive_rows(std):
    B = std.tam
    n = B.shape[1]
    B_eff, B_pinv = effective_tam(B, np.ones(n), np.ones(n, bool), std.actuated)
    eff = np.ones(n)
    eff[0] = 0.5
    refresh_effective_tam(B, eff, B_eff, B_pinv)
    expected = B * eff[None, :] * std.actuated_mask[:, None]
    np.testing.assert_allclose(B_eff, expected, atol=0)
    np.testing.assert_allclose(B_pinv, np.linalg.pinv(expected), atol=1e-12)
    assert not B_pinv[:, 4].any()


# -- runs ------------------------------------------------------------------------------------------
#: the standard BlueROV2 held at 5 m by the pid for 2 s (0.5 ms physics, 1 ms control):
#: ``make_scenario(BLUEROV2, scenario__name=..., **changes)``
BLUEROV2 = {
    "scenario": {"name": "bluerov2", "duration": 2.0},
    "sim": {"timestep": 0.0005, "control_period": 0.001},
    "vehicle": {"model": str(STANDARD), "initial_pose": [0, 0, 5, 0, 0, 0]},
    "reference": {"setpoint": [0, 0, 5, 0, 0, 0]},
    "controller": {"name": "pid", "preset": "default"},
    "output": {"rerun": False, "plots": False, "decimation": 100},
}
#: a 10 ms physics step (and control period)
COARSE = {"sim.timestep": 0.01, "sim.control_period": 0.01}


def _build_warnings(scn) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        build(scn)
    return [str(w.message) for w in caught]


def test_large_timestep_warns_with_the_number(std):
    msgs = _build_warnings(make_scenario(BLUEROV2, scenario__name="coarse", **COARSE))
    hits = [m for m in msgs if "sim.timestep" in m]
    print(f"\n[10 ms] {hits}")
    assert len(hits) == 1 and "\n" not in hits[0]
    assert f"{std.max_timestep:.3g} s" in hits[0] and "0.01 s" in hits[0]
    assert not [
        m
        for m in _build_warnings(make_scenario(BLUEROV2, scenario__name="fine"))
        if "sim.timestep" in m
    ]


def test_heavy_bluerov2_at_10ms_warns():
    msgs = _build_warnings(
        make_scenario(BLUEROV2, scenario__name="heavy", **COARSE, vehicle__model=str(HEAVY))
    )
    assert any("sim.timestep = 0.01 s is larger than 0.000594 s" in m for m in msgs)


def test_reference_on_a_passive_dof_warns():
    msgs = _build_warnings(
        make_scenario(BLUEROV2, scenario__name="pitchref", reference__setpoint=[0, 0, 5, 0, 5, 0])
    )
    hits = [m for m in msgs if "passive" in m]
    print(f"\n[passive reference] {hits}")
    assert len(hits) == 1 and "pitch 5 deg" in hits[0] and "\n" not in hits[0]
    assert not [
        m for m in _build_warnings(make_scenario(BLUEROV2, scenario__name="ok")) if "passive" in m
    ]


def test_fault_that_lowers_the_rank_is_refused():
    fault = [{"thruster": "thruster_5", "at": 1.0, "kind": "off"}]
    with pytest.raises(UvdpInputError) as e:
        build(make_scenario(BLUEROV2, scenario__name="vertical_off", plant__faults=fault))
    message = str(e.value)
    print(f"\n[vertical off] {message}")
    assert "thruster_5" in message and "rank 4 < 5" in message and "\n" not in message


def test_horizontal_fault_keeps_the_actuated_rank_and_runs():
    fault = [{"thruster": "thruster_1", "at": 0.5, "kind": "off"}]
    res = run(make_scenario(BLUEROV2, scenario__name="horizontal_off", plant__faults=fault))
    assert res.status == "ok"
    assert np.all(res.thrust[res.t > 0.6, 0] == 0.0)


def test_pid_station_keeping_runs_on_the_standard_bluerov2():
    """The pid preset acts on the actuated DOFs only (zero gain, no integral on the passive
    pitch); the applied pitch moment is the horizontals' coupling alone; the actuated DOFs hold (20 s from rest at the setpoint; the vehicle is 2 N buoyant, so depth
    takes the integrator's time: measured 3.6 mm at 20 s, 8e-7 m at 60 s in the scenario)."""
    res = run(make_scenario(BLUEROV2, scenario__name="hold", scenario__duration=20.0))
    assert res.status == "ok"
    err = np.abs(res.eta[-1] - np.array([0, 0, 5, 0, 0, 0]))
    print(f"\n[pid hold, 20 s] |error| {err} (m, rad); pitch command {res.tau_cmd[-1, 4]:.3f} N m")
    assert err[[0, 1, 3, 5]].max() < 1e-4 and err[2] < 0.01
    assert err[4] < math.radians(0.5)  # pitch: the righting moment holds it
    # nothing asked of the passive DOF (≤ 1e-30 N·m: the earth frame's J(η)ᵀ mixes in roundoff)
    assert np.abs(res.tau_cmd[:, 4]).max() < 1e-20
    np.testing.assert_allclose(
        res.tau_applied[1:, 4],
        0.0925 * res.tau_applied[1:, 0] - 0.0025 * res.tau_applied[1:, 2],
        atol=1e-9,
    )


STANDARD_SCENARIOS = sorted((ROOT / "scenarios" / "bluerov2_standard").glob("*.toml"))


@pytest.mark.parametrize("path", STANDARD_SCENARIOS, ids=[p.stem for p in STANDARD_SCENARIOS])
def test_standard_bluerov2_scenario_meets_its_expectations(path):
    from uvdp_mj.simulation.metrics import check_expectations, summarize

    scn = load_scenario(path)
    assert Path(scn.vehicle.model).name == "bluerov2.xml"  # resolved by name
    result = run(scn)
    checks = check_expectations(summarize(result, scn), scn.expect)
    assert len(checks) > 1
    failed = [c for c in checks if not c["passed"]]
    assert not failed, f"{scn.name}: {failed}"
    assert np.all(result.thrust <= 51.5 + 1e-9) and np.all(result.thrust >= -40.2 - 1e-9)


def test_standard_scenarios_cover_pid_drfnn_and_a_turn():
    names = {p.stem for p in STANDARD_SCENARIOS}
    assert {"station_keeping_pid", "station_keeping_drfnn_robust", "heading_turn_pid"} <= names


def test_a_fault_keeps_the_allocation_in_the_actuated_subspace():
    from uvdp_mj.simulation.sim import execute

    fault = [{"thruster": "thruster_1", "at": 0.5, "kind": "efficiency", "value": 0.5}]
    sim = build(
        make_scenario(BLUEROV2, scenario__name="eff", plant__faults=fault, scenario__duration=1.0)
    )
    assert not sim.loop.B_eff[4].any()  # before: the passive row is zero
    execute(sim)
    assert not sim.loop.B_eff[4].any()  # after the fault too
