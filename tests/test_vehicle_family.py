"""Issue 20 item 2: presets that hold on every vehicle, checked on a family generated at test time.

The family (``uvdp_mj.studies.vehicle_family``): the RexROV scaled geometrically (Froude) by 0.15, 0.4, 1
and 2, the BlueROV2 Heavy and a 10 kg vehicle with 3 horizontal + 3 vertical thrusters. On each,
two cases (a 0.2 m/s beam current; a 45° heading step with a 1 m offset in the same current) and
every preset of pid, smc, ctpid and drfnn ``robust`` must end within 2 cm / 0.5°, with a thrust
total variation at most 10× pid ``default``'s on the same case and no thruster at a limit more than
5 % of the time after the transient (the second half). The default run covers the members where
the old rules failed (the 0.15 RexROV, the BlueROV2 Heavy, the 10 kg vehicle); the rest is slow.
"""

from __future__ import annotations

import math
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
from uvdp_mj.controllers.common import actuated_mask, tam_actuated_mask, vehicle_scales

import uvdp_mj
from uvdp_mj.physics.vehicle import describe, load_model
from uvdp_mj.studies.vehicle_family import PRESETS, SHIPPED, family, hex10_xml, run_case, scaled_xml

ROOT = Path(__file__).resolve().parents[1]
ROV = ROOT / "models" / "rov6dof.xml"


@pytest.fixture(scope="module")
def members(tmp_path_factory):
    return {m.name: m for m in family(tmp_path_factory.mktemp("family"))}


def _describe_text(text, tmp_path, name):
    p = tmp_path / f"{name}.xml"
    p.write_text(text)
    return describe(load_model(p), str(p))


# -- the generator --------------------------------------------------------------------------------
def test_scale_one_is_the_rexrov(tmp_path):
    a = describe(load_model(ROV), str(ROV))
    b = _describe_text(scaled_xml(ROV, 1.0), tmp_path, "x1")
    for k in ("M_RB", "M_A", "D_l", "D_q", "tam", "r_b", "r_g"):
        np.testing.assert_allclose(getattr(b, k), getattr(a, k), rtol=1e-9, atol=1e-12, err_msg=k)
    assert b.volume == pytest.approx(a.volume) and b.mass == pytest.approx(a.mass)
    for ta, tb in zip(a.thrusters, b.thrusters, strict=True):
        assert (tb.deadzone_lower, tb.deadzone_upper) == (ta.deadzone_lower, ta.deadzone_upper)
        assert tb.time_constant == ta.time_constant


def test_froude_rules(tmp_path):
    """Each quantity by its stated factor (vehicle_family's table), against the unscaled model."""
    s = 0.4
    a = describe(load_model(ROV), str(ROV))
    b = _describe_text(scaled_xml(ROV, s), tmp_path, "x04")
    assert b.mass == pytest.approx(a.mass * s**3)
    np.testing.assert_allclose(b.inertia, a.inertia * s**5, rtol=1e-9)
    rot = np.r_[0, 0, 0, 1, 1, 1]
    np.testing.assert_allclose(b.M_A, a.M_A * s ** (3 + rot[:, None] + rot[None, :]), rtol=1e-9)
    np.testing.assert_allclose(b.D_l, a.D_l * s ** np.r_[2.5, 2.5, 2.5, 4.5, 4.5, 4.5])
    np.testing.assert_allclose(b.D_q, a.D_q * s ** np.r_[2.0, 2.0, 2.0, 5.0, 5.0, 5.0])
    assert b.volume == pytest.approx(a.volume * s**3)
    np.testing.assert_allclose(b.r_b, a.r_b * s)
    # the TAM: force rows unchanged (unit directions), moment rows × s (lever arms)
    np.testing.assert_allclose(b.tam, a.tam * np.r_[1, 1, 1, s, s, s][:, None], atol=1e-9)
    for ta, tb in zip(a.thrusters, b.thrusters, strict=True):
        assert tb.max_thrust == pytest.approx(ta.max_thrust * s**3)
        assert tb.min_thrust == pytest.approx(ta.min_thrust * s**3)
        assert tb.deadzone_lower == pytest.approx(ta.deadzone_lower * s**3)
        assert tb.deadzone_upper == pytest.approx(ta.deadzone_upper * s**3)
        assert tb.time_constant == pytest.approx(ta.time_constant * math.sqrt(s))
    # similarity: the natural period of a damped DOF (m/D_l) scales as s^½, like Froude time
    np.testing.assert_allclose(
        np.diag(b.M_RB + b.M_A) / b.D_l, np.diag(a.M_RB + a.M_A) / a.D_l * math.sqrt(s), rtol=1e-6
    )


def test_hex10_and_the_family_list(tmp_path, members):
    v = _describe_text(hex10_xml(), tmp_path, "hex10")
    assert v.mass == 10.0 and v.n_thrusters == 6
    assert np.linalg.matrix_rank(v.tam) == 6 and actuated_mask(v).all()
    horiz = np.abs(v.tam[2]) < 1e-12  # no heave force: the horizontal three
    assert horiz.sum() == 3
    np.testing.assert_allclose(v.tam[:2, ~horiz], 0.0, atol=1e-12)  # the vertical three
    assert v.buoyancy > v.weight  # slightly positive
    assert set(members) == {
        "rexrov_x0.15",
        "rexrov_x0.4",
        "rexrov_x1",
        "rexrov_x2",
        "bluerov2_heavy",
        "bluerov2",
        "hex10",
    }
    assert set(SHIPPED) == {"bluerov2_heavy", "bluerov2"}


# -- the actuated DOFs ---------------------------------------------------------------------------
def test_actuated_mask_of_hand_made_tams():
    """DOF i is actuated iff e_i lies in the TAM's column space."""
    c = math.sqrt(0.5)
    # standard BlueROV2-like: 4 vectored horizontal thrusters (X, Y, N) + 2 vertical on the
    # centreline (Z, M at ±x): roll is left to the righting moment
    tam = np.zeros((6, 6))
    for j, (x, y, sx, sy) in enumerate(
        [(1, 1, 1, -1), (1, -1, 1, 1), (-1, 1, -1, -1), (-1, -1, -1, 1)]
    ):
        f = np.array([sx * c, sy * c, 0.0])
        tam[:3, j] = f
        tam[3:, j] = np.cross([0.15 * x, 0.1 * y, 0.0], f)
    for j, x in ((4, 0.1), (5, -0.1)):
        tam[:3, j] = [0, 0, 1]
        tam[3:, j] = np.cross([x, 0.0, 0.0], [0, 0, 1])
    assert np.linalg.matrix_rank(tam) == 5
    np.testing.assert_array_equal(tam_actuated_mask(tam), [1, 1, 1, 0, 1, 1])
    # a coupled missing direction: roll and pitch only together (K + M) → neither alone
    t2 = np.eye(6)[:, [0, 1, 2, 5]]
    t2 = np.column_stack([t2, np.r_[0, 0, 0, 1, 1, 0]])
    np.testing.assert_array_equal(tam_actuated_mask(t2), [1, 1, 1, 0, 0, 1])
    assert tam_actuated_mask(np.eye(6)).all()
    # the description's own actuated_dofs (another branch adds it) wins over the TAM
    v = types.SimpleNamespace(tam=np.eye(6), actuated_dofs=("x", "y", "z", "pitch", "yaw"))
    np.testing.assert_array_equal(actuated_mask(v), [1, 1, 1, 0, 1, 1])


def test_presets_act_on_actuated_dofs_only():
    """With a passive roll, every preset rule puts zero gain (and no integral) on it."""
    from uvdp_mj.controllers.ctpid import CTPIDController
    from uvdp_mj.controllers.drfnn import DRFNNController
    from uvdp_mj.controllers.pid import PIDController
    from uvdp_mj.controllers.smc import SMCController

    from uvdp_mj.control.controller import ControllerContext

    v0 = describe(load_model(ROV), str(ROV))
    import dataclasses

    v = dataclasses.replace(v0, actuated=(True, True, True, False, True, True))
    assert v.actuated_dofs == ("x", "y", "z", "pitch", "yaw")
    ctx = ControllerContext(v, 0.001)
    for cls, preset, keys in (
        (PIDController, "default", ("Kp", "Ki", "Kd")),
        (PIDController, "tuned", ("Kp", "Ki", "Kd")),
        (SMCController, "default", ("K_s", "K_d", "K_i")),
        (SMCController, "tuned", ("K_s", "K_d", "K_i")),
        (CTPIDController, "default", ("wn", "accel_limit")),
        (DRFNNController, "robust", ("K", "gamma_b", "d_max")),
    ):
        p = cls.presets[preset].rule(ctx)
        for k in keys:
            assert p[k][3] == 0.0, (cls.name, preset, k)
            assert all(x > 0 for i, x in enumerate(p[k]) if i != 3), (cls.name, preset, k)


# -- the family cases ------------------------------------------------------------------------------
DEFAULT = [
    ("rexrov_x0.15", "beam_current"),
    ("rexrov_x0.15", "heading_offset"),
    ("bluerov2_heavy", "heading_offset"),
    ("hex10", "heading_offset"),
]
SLOW = [
    (m, c)
    for m in ("rexrov_x0.4", "rexrov_x1", "rexrov_x2", "bluerov2_heavy", "bluerov2", "hex10")
    for c in ("beam_current", "heading_offset")
    if (m, c) not in DEFAULT
]


def _check_member_case(members, name, case, tmp_path):
    m = members[name]
    rows = {f"{c}:{p}": run_case(m, case, c, p, tmp_path) for c, p in PRESETS}
    ref = rows["pid:default"]["tv"]
    bad = []
    for label, r in rows.items():
        r["tv_ratio"] = r["tv"] / ref
        ok = (
            r["status"] == "ok"
            and r["pos_err"] < 0.02
            and r["att_err"] < 0.5
            and r["tv_ratio"] <= 10.0
            and r["sat_share"] <= 0.05
        )
        if not ok:
            bad.append((label, r))
    assert not bad, bad


@pytest.mark.parametrize("name, case", DEFAULT, ids=[f"{m}-{c}" for m, c in DEFAULT])
def test_every_preset_holds(members, name, case, tmp_path):
    _check_member_case(members, name, case, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name, case", SLOW, ids=[f"{m}-{c}" for m, c in SLOW])
def test_every_preset_holds_slow(members, name, case, tmp_path):
    _check_member_case(members, name, case, tmp_path)


# -- the heavy payload -----------------------------------------------------------------------------
HEAVY = [
    "vehicle.overrides.mass_scale=1.3",  # a payload: 30 % more mass and inertia ...
    "vehicle.overrides.buoyancy_scale=1.0",  # ... and no more buoyancy: ≈ 5.2 kN net weight
    "vehicle.overrides.added_mass_scale=0.7",
    "vehicle.overrides.damping_scale=0.7",
    "plant.thrusters.lag=false",
    "output.compare={}",
]


def test_heavy_payload_holds_with_robust():
    """RexROV, mass × 1.3 with buoyancy unchanged (W − B ≈ 5.2 kN, 0.68 of the heave capacity),
    added mass and damping × 0.7, the paper's DOF dead-zone and Δf, sensor noise, 0.3 m/s current
    (scenarios/robustness/combined_mismatch_noise.toml without its thruster lag): drfnn robust
    ends within 2 cm (it sank 10 m with the old rule: no integral on the positions); b̂ carries
    the load and stays within the capacity."""
    path = ROOT / "scenarios" / "robustness" / "combined_mismatch_noise.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = uvdp_mj.load_scenario(path, HEAVY)
        res = uvdp_mj.run(scn)
    assert res.status == "ok"
    e = np.abs(res.e[-1])
    assert np.all(e[:3] < 0.02), e[:3]
    assert np.all(np.degrees(e[3:]) < 0.5), np.degrees(e[3:])
    v = describe(load_model(ROV), str(ROV))
    _, cap, _ = vehicle_scales(v)
    b_z = res.internals["b_hat"][-1][2]
    net = 0.3 * v.weight + (v.weight - v.buoyancy)  # the payload's weight, N (NED z down)
    assert 0.5 * net < -b_z < cap[2], (b_z, net)  # b̂ pushes up, by about the load
