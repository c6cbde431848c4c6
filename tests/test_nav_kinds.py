"""navigation/kinds.py: every SensorKind record is complete and is the one definition of its kind.

- completeness: columns = the spec's value dimension, noise / bias axes as long as the spec's,
  own keys accepted by the parser; a fused kind has h, H and R with H equal to a central finite
  difference of h through the error-state injection (R̂ Exp(δθ), scipy's rotation vector: not the
  code's), R symmetric positive definite;
- the compiled EKF's measurement model (``kernels.ekf_model``) gives the record's y = z − h, H, R;
- the kind codes agree everywhere they are read (kernels, loop kernels, spec rows, the EKF's sensor
  table, the loop block's sensor table, the scenario schema, the ROS registry).
"""

from __future__ import annotations

import typing
from dataclasses import fields

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uvdp_mj.navigation import kernels, loopkernels
from uvdp_mj.navigation.kinds import (
    KIND,
    KIND_CODE,
    KINDS,
    NE,
    SENSOR_KINDS,
    Nominal,
    wrap,
)
from uvdp_mj.navigation.layout import Columns
from uvdp_mj.navigation.observers import ekf_params, sensor_table
from uvdp_mj.navigation.sensors import Seabed, parse_sensors, spec_row
from uvdp_mj.navigation.spec import SP_KIND

SEABED = Seabed(depth=60.0)
# one sensor of each kind, mounted off the origin and rotated (lever arms and R_m matter)
TABLES = {
    "usbl": {"kind": "usbl", "rate": 1.0, "noise": 0.01, "position": [0.3, -0.2, 0.4],
             "orientation": [5, -3, 20], "transceiver": [10.0, -5.0, 2.0]},
    "dvl": {"kind": "dvl", "rate": 5.0, "noise": [0.01, 0.003], "position": [-0.4, 0.1, 0.3],
            "orientation": [2, 4, 45]},
    "depth": {"kind": "depth", "rate": 10.0, "noise": 0.02, "position": [0.1, 0.2, -0.3]},
    "ahrs": {"kind": "ahrs", "rate": 20.0, "noise": [0.2, 0.3, 1.0], "orientation": [4, -6, 30],
             "bias": {"model": "random_walk", "sigma": [0, 0, 0.01]}},
    "imu": {"kind": "imu", "rate": 100.0, "orientation": [3, 1, -20],
            "bias": {"model": "random_walk", "sigma": [1e-3] * 6}},
    "gps": {"kind": "gps", "rate": 1.0, "noise": 1.5, "position": [0.0, 0.1, -0.4]},
}  # fmt: skip


@pytest.fixture(scope="module")
def rexrov():
    from uvdp_mj.core.data import models_dir
    from uvdp_mj.physics.vehicle import describe, load_model

    return describe(load_model(models_dir() / "rov6dof.xml"))


def _specs():
    return parse_sensors([TABLES[k] for k in KINDS], seabed=SEABED)


def _state(seed=4):
    g = np.random.default_rng(seed)
    X = Nominal(
        p=g.normal(0, 5, 3), v=g.normal(0, 0.5, 3),
        R=Rotation.from_euler("ZYX", g.normal(0, 0.3, 3)[::-1] * [3, 1, 1]).as_matrix(),
        ba=g.normal(0, 0.01, 3), bg=g.normal(0, 0.01, 3), bpsi=float(g.normal(0, 0.05)),
    )  # fmt: skip
    return X, g.normal(0, 0.3, 3)  # the state and the IMU's body rate w (rad/s)


def _inject(X, dx):
    """X ⊕ δx: additive but for the attitude, R Exp(δθ) (local)."""
    return Nominal(
        X.p + dx[0:3], X.v + dx[3:6], X.R @ Rotation.from_rotvec(dx[6:9]).as_matrix(),
        X.ba + dx[9:12], X.bg + dx[12:15], X.bpsi + dx[15],
    )  # fmt: skip


@pytest.mark.parametrize("name", KINDS)
def test_every_kind_is_complete(name):
    k = KIND[name]
    (spec,) = parse_sensors([TABLES[name]], seabed=SEABED)
    assert isinstance(spec, k.spec) and spec.kind == name
    assert k.dim == len(k.columns) == spec.DIM and all(u for _, u in k.columns)
    assert len(k.noise_default) == len(k.noise_angles) == spec.NOISE_LEN
    assert len(k.bias_angles) == spec.BIAS_DIM
    assert k.normals >= 1 and spec.CHANNELS in (1, 4)
    assert k.keys <= {f.name for f in fields(spec)}  # each own key sets a field of its spec
    assert set(k.pose_dofs) | set(k.velocity_dofs) and set(k.pose_dofs) <= set(range(6))
    if k.innovation_dim == 0:  # not fused: the IMU drives the EKF's propagation
        assert k.h is k.H is k.R is None
        return
    X, w = _state()
    m = k.innovation_dim
    h0 = k.h(spec, X, w)
    H = k.H(spec, X, w)
    R = k.R(spec, X, w, np.ones(4, bool))
    assert h0.shape == (m,) and H.shape == (m, NE) and R.shape == (m, m)
    np.testing.assert_allclose(R, R.T, rtol=0, atol=1e-15)
    assert np.linalg.eigvalsh(R).min() > 0.0
    eps = 1e-6
    Hfd = np.zeros((m, NE))
    for j in range(NE):
        d = np.zeros(NE)
        d[j] = eps
        diff = k.h(spec, _inject(X, d), w) - k.h(spec, _inject(X, -d), w)
        Hfd[:, j] = (wrap(diff) if name == "ahrs" else diff) / (2 * eps)
    np.testing.assert_allclose(H, Hfd, rtol=0, atol=1e-6 * max(1.0, np.abs(H).max()))
    assert np.abs(H).max() > 0.1  # not a vacuous comparison


def test_the_compiled_measurement_model_is_the_records():
    """kernels.ekf_model on the quaternion state gives y = z − h, H and R of the records."""
    specs = _specs()
    prm = ekf_params(specs, {})
    sens = sensor_table(specs)
    X, _ = _state(9)
    g = np.random.default_rng(2)
    u = np.r_[g.normal(0, 0.2, 3) + [0, 0, -9.81], g.normal(0, 0.3, 3)]
    w = prm[kernels.P_RMI : kernels.P_RMI + 9].reshape(3, 3) @ u[3:]
    x = np.zeros(kernels.NX)
    x[:3], x[3:6] = X.p, X.v
    qx, qy, qz, qw = Rotation.from_matrix(X.R).as_quat()
    x[6:10] = [qw, qx, qy, qz]
    x[10:13], x[13:16], x[16] = X.ba, X.bg, X.bpsi
    for s, spec in enumerate(specs):
        k = KIND[spec.kind]
        if not k.innovation_dim:
            continue
        m = k.innovation_dim
        z = k.h(spec, X, w) + g.normal(0, 0.01, m)
        val = np.zeros(kernels.MV)
        val[:m] = z
        vld = np.ones(kernels.MV, dtype=np.bool_)
        if spec.kind == "dvl":
            vld[4 + 2] = False  # three beams locked: R over those
        y, H, Rn = np.zeros(kernels.MV), np.zeros((kernels.MV, NE)), np.zeros((kernels.MV,) * 2)
        got = kernels.ekf_model(s, val, vld, x, u, prm, sens, y, H, Rn)
        assert got == m, spec.kind
        want_y = z - k.h(spec, X, w)
        np.testing.assert_allclose(y[:m], wrap(want_y), rtol=0, atol=1e-12, err_msg=spec.kind)
        np.testing.assert_allclose(H[:m], k.H(spec, X, w), rtol=0, atol=1e-12, err_msg=spec.kind)
        want_R = k.R(spec, X, w, vld[4:8])
        np.testing.assert_allclose(Rn[:m, :m], want_R, rtol=1e-12, atol=0, err_msg=spec.kind)


def test_kind_codes_agree_everywhere(rexrov):
    from uvdp_mj.config.scenario import NavSensorConfig
    from uvdp_mj.interfaces import ros_messages as rm
    from uvdp_mj.navigation.loopstate import NavBlock
    from uvdp_mj.navigation.sensors import KIND_CODES

    assert [k.name for k in SENSOR_KINDS] == list(KINDS)
    assert [k.code for k in SENSOR_KINDS] == list(range(len(KINDS)))
    assert kernels.KIND_CODE == KIND_CODE == KIND_CODES
    for name in KINDS:
        c = KIND_CODE[name]
        assert getattr(kernels, f"K_{name.upper()}") == c
        assert getattr(loopkernels, f"K_{name.upper()}") == c
    specs = _specs()
    assert [int(spec_row(s)[SP_KIND]) for s in specs] == [KIND_CODE[s.kind] for s in specs]
    T = sensor_table(specs)
    assert T[:, kernels.S_KIND].astype(int).tolist() == [KIND_CODE[s.kind] for s in specs]
    blk = NavBlock.build(specs, "ekf", {}, rexrov, 0.01, 2.0, np.random.default_rng(0))
    b0 = int(blk.ni[loopkernels.H_ISEN])
    codes = [int(blk.ni[b0 + i * loopkernels.SI_SIZE + loopkernels.SI_KIND]) for i in range(6)]
    assert codes == [KIND_CODE[s.kind] for s in specs]
    # the scenario schema's vocabulary and the ROS registry name the same kinds
    ann = NavSensorConfig.model_fields["kind"].annotation
    assert set(typing.get_args(ann)) == set(KINDS)
    assert set(rm.SENSOR_TYPES) == set(rm._SENSOR_BUILDERS) == set(KINDS)
    # the figures label each fused kind's innovation components
    from uvdp_mj.interfaces.figures import INNOVATION_LABELS

    fused = {k.name: k.innovation_dim for k in SENSOR_KINDS if k.innovation_dim}
    assert {k: len(v) for k, v in INNOVATION_LABELS.items()} == fused


def test_columns_allocator_packs_and_refuses_a_name_twice():
    c = Columns("row")
    assert c.take("a b:3 c") == (0, 1, 4) and c.size == 5
    with pytest.raises(ValueError, match="b taken twice"):
        c.take("b")
    # the passive block's constants follow its state without a gap (PS_K4 was numbered by hand)
    lk = loopkernels
    assert (lk.PS_Z, lk.PS_Y, lk.PS_K2, lk.PS_K4, lk.PS_SIZE) == (0, 18, 76, 112, 230)
