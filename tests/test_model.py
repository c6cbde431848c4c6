"""models/rov6dof.xml, models/bluerov2_heavy.xml and uvdp_mj.physics.vehicle.

Both models compile and step cleanly, the descriptions read back from them equal the published
numbers (RexROV: uuv_simulator, FLU → FRD; BlueROV2 Heavy: von Benzon 2022 Table A1 and the T200
datasheet, /work/shared/reference/bluerov2_heavy.md), the thrusters produce exactly TAM·u, and
``uvdp model --check`` rejects broken vehicles with one line each.
"""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from uvdp_mj.core.errors import ModelError
from uvdp_mj.interfaces.cli import main as uvdp_main
from uvdp_mj.physics import thruster_models as tm
from uvdp_mj.physics.vehicle import (
    check,
    describe,
    format_report,
    load_model,
    rigid_body_mass_matrix,
)

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "rov6dof.xml"
BLUEROV2 = ROOT / "models" / "bluerov2_heavy.xml"
#: the standard 6-thruster BlueROV2 (Wu 2018): TAM rank 5, pitch passive
BLUEROV2_STANDARD = ROOT / "models" / "bluerov2.xml"
VEHICLES = pytest.mark.parametrize(
    "path", [MODEL, BLUEROV2, BLUEROV2_STANDARD], ids=["rexrov", "bluerov2", "bluerov2_standard"]
)
#: uuv_simulator's published TAM, copied into the repository (tests/data/README.md)
REFERENCE_TAM = ROOT / "tests" / "data" / "rexrov_TAM_uuv_simulator_FLU.yaml"

T3 = np.diag([1.0, -1.0, -1.0])  # FLU -> FRD for 3-vectors
T6 = np.diag([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # ... for 6-vectors, 6×6 as T M T

# published (uuv_simulator rexrov_base.xacro, Berg 2012), FLU
MASS = 1862.87
INERTIA_FLU = np.array([[525.39, 1.44, 33.41], [1.44, 794.20, 2.6], [33.41, 2.6, 691.23]])
ADDED_MASS_FLU = np.array(
    [
        [779.79, -6.8773, -103.32, 8.5426, -165.54, -7.8033],
        [-6.8773, 1222, 51.29, 409.44, -5.8488, 62.726],
        [-103.32, 51.29, 3659.9, 6.1112, -386.42, 10.774],
        [8.5426, 409.44, 6.1112, 534.9, -10.027, 21.019],
        [-165.54, -5.8488, -386.42, -10.027, 842.69, -1.1162],
        [-7.8033, 62.726, 10.775, 21.019, -1.1162, 224.32],
    ]
)
LINEAR_DAMPING_FLU = -np.array([74.82, 69.48, 728.4, 268.8, 309.77, 105])  # Fossen's X_u, ...
QUADRATIC_DAMPING_FLU = -np.array([748.22, 992.53, 1821.01, 672, 774.44, 523.27])


@pytest.fixture(scope="module")
def model():
    return load_model(MODEL)


@pytest.fixture(scope="module")
def desc(model):
    return describe(model, MODEL)


@VEHICLES
def test_compiles_and_steps_10s_without_any_warning(path):
    messages = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)  # compiler and runtime warnings both go here
    try:
        model = load_model(path)
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
        rng = np.random.default_rng(1234)
        lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
        for _ in range(int(round(10.0 / model.opt.timestep))):
            data.ctrl[:] = rng.uniform(lo, hi)
            mujoco.mj_step(model, data)
    finally:
        mujoco.set_mju_user_warning(previous)
    assert messages == []
    counts = {mujoco.mjtWarning(i).name: data.warning[i].number for i in range(len(data.warning))}
    assert all(n == 0 for n in counts.values()), counts
    assert data.time == pytest.approx(10.0)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@VEHICLES
def test_everything_is_named(path):
    model = load_model(path)
    kinds = {
        mujoco.mjtObj.mjOBJ_BODY: range(1, model.nbody),  # 0 is the world
        mujoco.mjtObj.mjOBJ_GEOM: range(model.ngeom),
        mujoco.mjtObj.mjOBJ_SITE: range(model.nsite),
        mujoco.mjtObj.mjOBJ_JOINT: range(model.njnt),
        mujoco.mjtObj.mjOBJ_ACTUATOR: range(model.nu),
        mujoco.mjtObj.mjOBJ_SENSOR: range(model.nsensor),
    }
    unnamed = [
        f"{kind.name} {i}"
        for kind, ids in kinds.items()
        for i in ids
        if not mujoco.mj_id2name(model, kind, i)
    ]
    assert unnamed == []
    assert model.nkey == 1 and model.key(0).name == "home"
    np.testing.assert_array_equal(model.key("home").qpos, [0, 0, 0, 1, 0, 0, 0])


#: per model: |gravity| (the world is NED: gravity along +z), body name, collision box (m), the
#: file's timestep (s)
CONVENTIONS = {
    "rov6dof.xml": (9.81, "rov", [2.6, 1.5, 1.6], 0.001),
    "bluerov2_heavy.xml": (
        9.82,
        "bluerov2",
        [0.457, 0.575, 0.254],
        0.001,
    ),  # von Benzon's g; Heavy outline
    # Wu's W = m g = 112.8 N; the standard frame's outline; a step below its max_timestep
    "bluerov2.xml": (9.81, "bluerov2", [0.457, 0.338, 0.254], 0.0005),
}


@VEHICLES
def test_model_conventions(path):
    model = load_model(path)
    desc = describe(model, path)
    g, body, box, h = CONVENTIONS[path.name]
    np.testing.assert_array_equal(model.opt.gravity, [0, 0, g])  # the world is NED
    assert desc.g == g
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert model.opt.timestep == h and desc.timestep == h
    assert model.opt.density == 0 and model.opt.viscosity == 0  # MuJoCo's fluid model is off
    assert desc.body_name == body and (desc.qpos_adr, desc.qvel_adr) == (0, 0)
    # the hull: display (group 2, no contact) and one collision box (group 3)
    for i in range(model.ngeom):
        if model.geom_group[i] == 2:
            assert model.geom_contype[i] == 0 and model.geom_conaffinity[i] == 0
    collision = [i for i in range(model.ngeom) if model.geom_group[i] == 3]
    assert [model.geom(i).name for i in collision] == ["hull_collision"]
    np.testing.assert_allclose(2 * model.geom_size[collision[0]], box)
    assert mujoco.MjSpec.from_file(str(path)).body(body).explicitinertial


def test_tam_matches_uuv_reference(desc):
    tam_flu = np.array(yaml.safe_load(REFERENCE_TAM.read_text())["tam"], dtype=float)
    assert tam_flu.shape == (6, 8)
    expected = T6 @ tam_flu
    assert [t.name for t in desc.thrusters] == [f"thruster_{j}" for j in range(8)]
    assert desc.tam.shape == (6, 8)
    for j in range(8):  # column for column, to the yaml's own rounding
        np.testing.assert_allclose(desc.tam[:, j], expected[:, j], rtol=0, atol=1e-6)
    print(f"max |TAM_MJCF - T TAM_uuv| = {np.abs(desc.tam - expected).max():.3e}")


def test_thruster_specs(desc):
    for t in desc.thrusters:
        np.testing.assert_allclose(np.linalg.norm(t.direction), 1.0, rtol=1e-12)
        np.testing.assert_allclose(desc.tam[:3, t.actuator_id], t.direction, atol=1e-15)
        np.testing.assert_allclose(
            desc.tam[3:, t.actuator_id], np.cross(t.position, t.direction), atol=1e-15
        )
        assert (t.min_thrust, t.max_thrust) == (-2000.0, 2000.0)
        assert (t.deadzone_lower, t.deadzone_upper, t.time_constant) == (-60.0, 80.0, 0.05)
        assert t.site_name == t.name


@VEHICLES
def test_thruster_wrench_equals_tam_u(path):
    model = load_model(path)
    desc = describe(model, path)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    R = np.empty(9)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        data.qpos[:3] = rng.uniform(-50, 50, size=3)
        data.qpos[3:7] = q
        data.qvel[:] = rng.normal(size=6)
        u = rng.uniform(lo, hi)
        data.ctrl[:] = u
        mujoco.mj_forward(model, data)
        mujoco.mju_quat2Mat(R, q)
        Rm = R.reshape(3, 3)
        f = data.qfrc_actuator
        wrench = np.concatenate([Rm.T @ f[:3], f[3:6]])  # free joint: force world, torque body
        np.testing.assert_allclose(wrench, desc.tam @ u, rtol=1e-12, atol=1e-9)


def _hand_m_rb(m, I_g, r):
    """Fossen eq. 3.44 written out entry by entry (independent of vehicle.py)."""
    x, y, z = r
    M = np.zeros((6, 6))
    M[0, 0] = M[1, 1] = M[2, 2] = m
    # upper right: -m S(r_g); lower left: m S(r_g)
    M[0, 4], M[0, 5] = m * z, -m * y
    M[1, 3], M[1, 5] = -m * z, m * x
    M[2, 3], M[2, 4] = m * y, -m * x
    M[3:, :3] = M[:3, 3:].T
    # I_o = I_g - m S(r)^2 = I_g + m (|r|^2 I - r r^T) (parallel-axis theorem)
    M[3:, 3:] = I_g + m * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    return M


@VEHICLES
def test_rigid_body_mass_matrix(path):
    desc = describe(load_model(path), path)
    M = desc.M_RB
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    np.testing.assert_allclose(M, _hand_m_rb(desc.mass, desc.inertia, desc.r_g), atol=1e-9)
    # an off-centre CG: the formula against the hand computation and the kinetic energy
    rng = np.random.default_rng(3)
    r_g = np.array([0.1, -0.2, 0.3])
    M = rigid_body_mass_matrix(desc.mass, desc.inertia, r_g)
    np.testing.assert_allclose(M, _hand_m_rb(desc.mass, desc.inertia, r_g), rtol=1e-13, atol=1e-9)
    for _ in range(5):
        nu = rng.normal(size=6)
        v_g = nu[:3] + np.cross(nu[3:], r_g)  # velocity of the CG
        T = 0.5 * desc.mass * v_g @ v_g + 0.5 * nu[3:] @ desc.inertia @ nu[3:]
        np.testing.assert_allclose(0.5 * nu @ M @ nu, T, rtol=1e-12)


def test_description_equals_published_numbers(desc):
    assert desc.mass == MASS
    np.testing.assert_allclose(desc.inertia, T3 @ INERTIA_FLU @ T3, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(desc.inertia, desc.inertia.T, atol=1e-12)
    np.testing.assert_array_equal(desc.r_g, [0, 0, 0])
    np.testing.assert_array_equal(desc.r_b, [0, 0, -0.3])  # 0.3 m above the CG (z down)
    assert desc.g == 9.81 and desc.rho == 1028 and desc.volume == 1.83826
    assert desc.weight == pytest.approx(1862.87 * 9.81, rel=1e-14)
    assert desc.buoyancy == pytest.approx(1028 * 9.81 * 1.83826, rel=1e-14)
    assert desc.buoyancy > desc.weight  # slightly positively buoyant, as published
    M_A = T6 @ ADDED_MASS_FLU @ T6
    np.testing.assert_allclose(desc.M_A, 0.5 * (M_A + M_A.T), rtol=1e-14)
    np.testing.assert_array_equal(desc.M_A, desc.M_A.T)
    assert desc.M_A[2, 5] == 10.7745  # the published 10.774 / 10.775 asymmetry, averaged
    assert np.linalg.eigvalsh(desc.M_RB + desc.M_A).min() > 0
    np.testing.assert_allclose(desc.D_l, -LINEAR_DAMPING_FLU)  # diagonal: T D T = D
    np.testing.assert_allclose(desc.D_q, -QUADRATIC_DAMPING_FLU)


def test_report_keys_and_text(desc):
    report = desc.report()
    assert set(report) == {
        "frame",
        "mass",
        "inertia",
        "r_g",
        "r_b",
        "volume",
        "rho",
        "g",
        "weight",
        "buoyancy",
        "M_RB",
        "added_mass",
        "damping_linear",
        "damping_quadratic",
        "thrusters",
        "tam",
        "tam_rank",
        "actuated_dofs",
        "passive_dofs",
        "restoring_stiffness",
        "natural_periods",
        "time_constants",
        "step_limits",
        "max_timestep",
    }
    assert report["frame"] == "NED/FRD, SI"
    assert set(report["thrusters"][0]) == {
        "name",
        "position",
        "direction",
        "min_thrust",
        "max_thrust",
        "deadzone_lower",
        "deadzone_upper",
        "time_constant",
        "model",
        "max_thrust_forward",
        "max_thrust_reverse",
        "deadband",
        "deadband_unit",
        "dynamics",
        "transfer_function",
        "thrust_coefficients",
    }
    t = report["thrusters"][0]
    assert (t["model"], t["deadband"], t["deadband_unit"]) == ("linear", [-60.0, 80.0], "N")
    assert (t["max_thrust_forward"], t["max_thrust_reverse"]) == (2000.0, 2000.0)
    assert (t["dynamics"], t["time_constant"], t["transfer_function"]) == (
        "first_order",
        0.05,
        None,
    )
    back = json.loads(json.dumps(report, allow_nan=False))
    np.testing.assert_array_equal(back["tam"], desc.tam)
    text = format_report(desc)
    assert all(t.name in text for t in desc.thrusters) and "1862.87" in text
    with pytest.raises(AttributeError):
        desc.mass = 1.0  # frozen
    with pytest.raises(ValueError):
        desc.tam[0, 0] = 1.0  # read-only arrays


# -- errors ----------------------------------------------------------------------------------------

NUMERICS = """
  <custom>
    <numeric name="added_mass" size="36"/>
    <numeric name="damping_linear" size="6" data="1 1 1 1 1 1"/>
    <numeric name="damping_quadratic" size="6" data="1 1 1 1 1 1"/>
    <numeric name="volume" size="1" data="0.01"/>
    <numeric name="fluid_density" size="1" data="1000"/>
    <numeric name="center_of_buoyancy" size="3" data="0 0 -0.01"/>
  </custom>"""

BOX_THRUSTERS = """
      <site name="t0" pos="0 0.1 0" zaxis="1 0 0"/>
      <site name="t1" pos="0 -0.1 0" zaxis="1 0 0"/>
      <site name="t2" pos="0.1 0 0" zaxis="0 1 0"/>
      <site name="t3" pos="0 0 0.1" zaxis="0 1 0"/>
      <site name="t4" pos="0.1 0 0" zaxis="0 0 1"/>
      <site name="t5" pos="0 0.1 0" zaxis="0 0 1"/>"""

BOX_MOTORS = "".join(
    f'\n    <motor name="m{j}" site="t{j}" gear="0 0 1 0 0 0" ctrlrange="-10 10"/>'
    for j in range(6)
)


def _write(tmp_path, name, sites="", actuators="", numerics=NUMERICS, user=""):
    text = f"""<mujoco>
  <option gravity="0 0 9.81"/>{user}{numerics}
  <worldbody>
    <body name="vehicle">
      <freejoint name="root"/>
      <geom name="hull" type="box" size="0.2 0.1 0.1" mass="10"/>{sites}
    </body>
  </worldbody>
  <actuator>{actuators}
  </actuator>
</mujoco>
"""
    path = tmp_path / name
    path.write_text(text)
    return path


def _error(path) -> str:
    with pytest.raises(ModelError) as info:
        describe(load_model(path), path)
    message = str(info.value)
    assert path.name in message and "\n" not in message
    return message


def test_tiny_valid_model(tmp_path):
    path = _write(tmp_path, "ok.xml", BOX_THRUSTERS, BOX_MOTORS)
    d = describe(load_model(path), path)
    assert d.n_thrusters == 6 and np.linalg.matrix_rank(d.tam) == 6
    assert all(t.deadzone_lower == t.deadzone_upper == t.time_constant == 0 for t in d.thrusters)


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.xml"
    with pytest.raises(ModelError, match="nowhere.xml: file not found"):
        load_model(path)


def test_mjcf_error(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><geom size='x'/></worldbody></mujoco>")
    with pytest.raises(ModelError, match="broken.xml: MJCF error") as info:
        load_model(path)
    assert "\n" not in str(info.value)


def test_no_actuators(tmp_path):
    assert "no thrusters" in _error(_write(tmp_path, "no_actuators.xml"))


def test_parallel_thrusters_rank_deficient(tmp_path):
    sites = "".join(
        f'\n      <site name="t{j}" pos="0 {0.1 * j} {0.05 * j * j}" zaxis="1 0 0"/>'
        for j in range(6)
    )
    message = _error(_write(tmp_path, "parallel.xml", sites, BOX_MOTORS))
    assert "rank 3" in message


def test_missing_and_wrong_size_numeric(tmp_path):
    missing = NUMERICS.replace('<numeric name="volume" size="1" data="0.01"/>', "")
    assert "volume" in _error(_write(tmp_path, "no_volume.xml", BOX_THRUSTERS, BOX_MOTORS, missing))
    wrong = NUMERICS.replace('name="added_mass" size="36"', 'name="added_mass" size="6"')
    message = _error(_write(tmp_path, "wrong_size.xml", BOX_THRUSTERS, BOX_MOTORS, wrong))
    assert "added_mass" in message and "36" in message


def test_bad_deadzone(tmp_path):
    user = '\n  <size nuser_actuator="3"/>\n  <default><motor user="5 80 0.05"/></default>'
    message = _error(_write(tmp_path, "deadzone.xml", BOX_THRUSTERS, BOX_MOTORS, user=user))
    assert "dead-zone" in message


def test_thruster_site_on_another_body(tmp_path):
    path = _write(tmp_path, "other_body.xml", BOX_THRUSTERS, BOX_MOTORS)
    text = path.read_text().replace(
        "  </worldbody>",
        '    <body name="buoy" pos="0 0 -5"><site name="s"/></body>\n  </worldbody>',
    )
    text = text.replace('site="t0"', 'site="s"')
    path.write_text(text)
    assert "not on the vehicle body" in _error(path)


def test_no_free_body(tmp_path):
    path = _write(tmp_path, "fixed.xml", BOX_THRUSTERS, BOX_MOTORS)
    path.write_text(path.read_text().replace('<freejoint name="root"/>', ""))
    assert "free joint" in _error(path)


# -- BlueROV2 Heavy: von Benzon 2022 Table A1 (Heavy), T200 datasheet ------------------------------

#: /work/shared/reference/bluerov2_heavy.md §1 (von Benzon 2022, Heavy), NED/FRD, magnitudes
BLUE = {
    "mass": 13.5,
    "volume": 0.0134,
    "rho": 1000.0,
    "g": 9.82,
    "r_g": [0.0, 0.0, 0.0],
    "r_b": [0.0, 0.0, -0.01],
    "inertia": [0.26, 0.23, 0.37],
    "added_mass": [6.36, 7.12, 18.68, 0.189, 0.135, 0.222],
    "damping_linear": [13.7, 0.0, 33.0, 0.0, 0.8, 0.0],
    "damping_quadratic": [141.0, 217.0, 190.0, 1.19, 0.47, 1.5],
}
#: §2: positions (m) and unit directions of positive thrust, T1..T8
BLUE_THRUSTERS = [
    ((0.156, 0.111, 0.085), (0.7071, -0.7071, 0.0)),
    ((0.156, -0.111, 0.085), (0.7071, 0.7071, 0.0)),
    ((-0.156, 0.111, 0.085), (-0.7071, -0.7071, 0.0)),
    ((-0.156, -0.111, 0.085), (-0.7071, 0.7071, 0.0)),
    ((0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ((0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
    ((-0.120, 0.218, 0.0), (0.0, 0.0, -1.0)),
    ((-0.120, -0.218, 0.0), (0.0, 0.0, -1.0)),
]


@pytest.fixture(scope="module")
def blue_json():
    """What ``uvdp model models/bluerov2_heavy.xml --json`` prints (in a subprocess)."""
    out = subprocess.run(
        [sys.executable, "-m", "uvdp_mj.interfaces.cli", "model", str(BLUEROV2), "--json"],
        capture_output=True, text=True, check=True, cwd=ROOT,
    )  # fmt: skip
    return json.loads(out.stdout)


def test_bluerov2_json_equals_von_benzon(blue_json):
    r = blue_json
    close = {"rtol": 0.02, "atol": 0.0}  # within 2 % of the reference table
    np.testing.assert_allclose(r["mass"], BLUE["mass"], **close)
    np.testing.assert_allclose(r["volume"], BLUE["volume"], **close)
    assert (r["rho"], r["g"]) == (BLUE["rho"], BLUE["g"])
    np.testing.assert_allclose(r["inertia"], np.diag(BLUE["inertia"]), **close)
    np.testing.assert_allclose(r["added_mass"], np.diag(BLUE["added_mass"]), **close)
    np.testing.assert_allclose(r["damping_linear"], BLUE["damping_linear"], **close)
    np.testing.assert_allclose(r["damping_quadratic"], BLUE["damping_quadratic"], **close)
    np.testing.assert_allclose(r["r_g"], BLUE["r_g"], atol=1e-12)
    np.testing.assert_allclose(r["r_b"], BLUE["r_b"], atol=1e-12)
    # W − B as published: 132.6 − 131.6 ≈ 1 N heavy (it sinks slowly)
    w_minus_b = r["weight"] - r["buoyancy"]
    assert r["weight"] == pytest.approx(132.6, abs=0.05)
    assert r["buoyancy"] == pytest.approx(131.6, abs=0.05)
    assert 0.9 < w_minus_b < 1.1
    # T200 at 16 V: 51.5 N forward, 40.2 N reverse (within 3 %), dead-band 0.075 command units
    assert len(r["thrusters"]) == 8
    for t in r["thrusters"]:
        assert t["model"] == "t200"
        assert t["max_thrust_forward"] == pytest.approx(51.5, rel=0.03)
        assert t["max_thrust_reverse"] == pytest.approx(40.2, rel=0.03)
        assert (t["max_thrust"], t["min_thrust"]) == (t["max_thrust_forward"], -40.2)
        assert t["deadband"] == [-0.075, 0.075] and t["deadband_unit"] == "command"
        assert t["dynamics"] == "third_order"
        assert t["transfer_function"] == {
            "num": [6136.0, 108700.0],
            "den": [1.0, 89.0, 9258.0, 108700.0],
        }
        assert t["time_constant"] == pytest.approx(0.0760, abs=5e-4)  # dominant pole −13.16 rad/s
        k_pos, k_neg = t["thrust_coefficients"]
        assert k_pos * (1 - 0.075) ** 2 == pytest.approx(51.5) and k_neg * 0.925**2 == 40.2
        # the linear-equivalent dead-zone (N): d·F_max
        assert t["deadzone_upper"] == pytest.approx(0.075 * 51.5)
        assert t["deadzone_lower"] == pytest.approx(-0.075 * 40.2)
    assert np.linalg.matrix_rank(np.array(r["tam"])) == 6


def test_bluerov2_tam_against_hand_computation(blue_json):
    """TAM column j = [d_j; r_j × d_j] from the reference table (B[:3] = d, B[3:] = r × d)."""
    tam = np.array(blue_json["tam"])
    assert tam.shape == (6, 8)
    for j, ((x, y, z), (dx, dy, dz)) in enumerate(BLUE_THRUSTERS):
        expected = [dx, dy, dz, y * dz - z * dy, z * dx - x * dz, x * dy - y * dx]
        np.testing.assert_allclose(tam[:, j], expected, rtol=0, atol=2e-5)  # table: 4 digits
    names = [t["name"] for t in blue_json["thrusters"]]
    assert names == [f"thruster_{j}" for j in range(1, 9)]
    # the vertical thrusters push up (−z) and the horizontals do not heave
    assert np.all(tam[2, 4:] == -1.0) and np.abs(tam[2, :4]).max() < 1e-15


def test_bluerov2_thruster_specs():
    desc = describe(load_model(BLUEROV2), BLUEROV2)
    for t in desc.thrusters:
        assert t.site_name == t.name and t.gain == 1.0
        assert (t.min_thrust, t.max_thrust) == (-40.2, 51.5)
        assert t.deadband == (-0.075, 0.075) and t.dynamics == tm.DYN_THIRD_ORDER
        np.testing.assert_allclose(desc.tam[3:, t.actuator_id], np.cross(t.position, t.direction))
    text = format_report(desc)
    assert "t200" in text and "13.5" in text


# -- uvdp model --check ----------------------------------------------------------------------------

INERTIAL = '\n      <inertial pos="0 0 0" mass="10" diaginertia="0.1 0.2 0.3"/>'
T200_USER = '\n  <size nuser_actuator="11"/>'


def _vehicle(tmp_path, name, *, sites=BOX_THRUSTERS, motors=BOX_MOTORS, numerics=NUMERICS,
             user="", inertial=INERTIAL, edit=None):  # fmt: skip
    """A small valid vehicle (6 thrusters, rank 6), optionally broken by ``edit(text)``."""
    path = _write(tmp_path, name, sites, motors, numerics, user)
    text = path.read_text().replace(
        '<freejoint name="root"/>', '<freejoint name="root"/>' + inertial
    )
    path.write_text(edit(text) if edit else text)
    return path


def _check_cli(capsys, path) -> tuple[int, str, str]:
    code = uvdp_main(["model", "--check", str(path)])
    out, err = capsys.readouterr()
    return code, out, err


@VEHICLES
def test_check_ok(capsys, path):
    code, out, err = _check_cli(capsys, path)
    assert code == 0 and err == ""
    assert out.count("\n") == 1 and "OK" in out and path.name in out
    rank = "TAM rank 5, passive pitch" if path == BLUEROV2_STANDARD else "TAM rank 6, max"
    assert rank in out and "max timestep" in out


def test_check_ok_tiny(tmp_path, capsys):
    code, out, _ = _check_cli(capsys, _vehicle(tmp_path, "tiny.xml"))
    assert code == 0 and "6 thrusters (linear)" in out


def _t200_motors(user: str) -> str:
    return "".join(
        f'\n    <motor name="m{j}" site="t{j}" gear="0 0 1 0 0 0" ctrlrange="-40 50" user="{user}"/>'
        for j in range(6)
    )


#: broken model -> the text its one-line error must contain
BROKEN = {
    "no_free_body": (
        {"edit": lambda s: s.replace('<freejoint name="root"/>', "")},
        "exactly one body with a free joint",
    ),
    "no_thrusters": ({"sites": "", "motors": ""}, "no thrusters"),
    "no_volume": (
        {"numerics": NUMERICS.replace('<numeric name="volume" size="1" data="0.01"/>', "")},
        'missing <custom> <numeric name="volume"',
    ),
    "no_added_mass": (
        {"numerics": NUMERICS.replace('<numeric name="added_mass" size="36"/>', "")},
        'missing <custom> <numeric name="added_mass"',
    ),
    "no_damping": (
        {
            "numerics": NUMERICS.replace(
                '<numeric name="damping_linear" size="6" data="1 1 1 1 1 1"/>', ""
            ).replace('<numeric name="damping_quadratic" size="6" data="1 1 1 1 1 1"/>', "")
        },
        "damping_linear",
    ),
    "no_inertial": ({"inertial": ""}, "has no <inertial>"),
    "zero_inertia": (
        {"inertial": '\n      <inertial pos="0 0 0" mass="10" diaginertia="0 0 0"/>'},
        "inertia",
    ),
    "zero_volume": (
        {"numerics": NUMERICS.replace('data="0.01"', 'data="0"')},
        "'volume' must be > 0",
    ),
    "rank_deficient": (
        {"sites": BOX_THRUSTERS.replace('zaxis="0 0 1"', 'zaxis="1 0 0"')},
        "rank 4 < 6",
    ),
    "unknown_model": (
        {"user": T200_USER, "motors": _t200_motors("0 0 0 7")},
        "unknown thruster model 7",
    ),
    "t200_no_range": (
        {
            "user": T200_USER,
            "motors": _t200_motors("0 0 0 1 0.075 1").replace(' ctrlrange="-40 50"', ""),
        },
        "needs ctrlrange",
    ),
    "t200_third_order_without_tf": (
        {"user": T200_USER, "motors": _t200_motors("0 0 0 1 0.075 3")},
        "dynamics 3 needs K(s)",
    ),
    "tf_not_unity_dc_gain": (
        {"user": T200_USER, "motors": _t200_motors("0 0 0 1 0.075 3 6136 1000 89 9258 108700")},
        "unity DC gain",
    ),
    "asymmetric_added_mass": (
        {
            "numerics": NUMERICS.replace(
                '<numeric name="added_mass" size="36"/>',
                '<numeric name="added_mass" size="36" data="1 2 0 0 0 0  0 1"/>',
            )
        },
        "symmetric",
    ),
}


@pytest.mark.parametrize("case", list(BROKEN))
def test_check_rejects_broken_models(tmp_path, capsys, case):
    kwargs, expected = BROKEN[case]
    path = _vehicle(tmp_path, f"{case}.xml", **kwargs)
    code, out, err = _check_cli(capsys, path)
    print(f"\n[{case}] {err.strip()}")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("uvdp: error: ") and "Traceback" not in err
    assert path.name in err and expected in err


def test_check_t200_variants(tmp_path):
    """A t200 with the first-order option takes K(s)'s dominant lag (field 3 = 0), or field 3."""
    k = "6136 108700 89 9258 108700"
    path = _vehicle(
        tmp_path, "first.xml", user=T200_USER, motors=_t200_motors(f"0 0 0 1 0.1 1 {k}")
    )
    d, _ = check(path)
    t = d.thrusters[0]
    assert (t.model, t.dynamics, t.deadband_command) == ("t200", tm.DYN_FIRST_ORDER, 0.1)
    assert t.time_constant == pytest.approx(1 / 13.15988109, rel=1e-8)
    assert (t.max_thrust_forward, t.max_thrust_reverse) == (50.0, 40.0)
    path = _vehicle(tmp_path, "tau.xml", user=T200_USER, motors=_t200_motors("0 0 0.2 1 0.1 1"))
    assert check(path)[0].thrusters[0].time_constant == 0.2
    path = _vehicle(tmp_path, "none.xml", user=T200_USER, motors=_t200_motors("0 0 0.2 1 0.1 0"))
    t = check(path)[0].thrusters[0]
    assert (t.dynamics, t.time_constant) == (tm.DYN_NONE, 0.0)


@VEHICLES
def test_seabed_plane_touches_only_the_collision_box(path):
    """load_model(seabed=…) adds the floor; with the hull's box 1 mm into it, MuJoCo's contacts
    are between the plane and the collision box only (the display geoms never collide), at the
    box's lowest corners; the box is vehicle.hull_box."""
    from uvdp_mj.physics import vehicle as V

    m = load_model(path, seabed=(10.0, (0.0, 0.0)))
    assert m.ngeom == load_model(path).ngeom + 1
    desc = describe(m, path)
    hull = V.hull_box(m, desc.body_id)
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "hull_collision")
    np.testing.assert_allclose(hull[:3], m.geom_pos[g], atol=1e-12)
    np.testing.assert_allclose(hull[3:], m.geom_size[g], atol=1e-12)
    d = mujoco.MjData(m)
    d.qpos[desc.qpos_adr + 2] = 10.0 - (hull[2] + hull[5]) + 1e-3
    mujoco.mj_forward(m, d)
    plane = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "seabed")
    pairs = {tuple(sorted((int(c.geom1), int(c.geom2)))) for c in d.contact[: d.ncon]}
    assert d.ncon == 4 and pairs == {tuple(sorted((g, plane)))}
    np.testing.assert_allclose(d.contact.dist[: d.ncon], -1e-3, atol=1e-9)
    # the floor's parameters win the pair (priority): friction 0.5, the documented solref
    np.testing.assert_allclose(d.contact.friction[0, :2], 0.5)
    np.testing.assert_allclose(d.contact.solref[0], V.SEABED_SOLREF)
