"""Sensor kinds, one place: a ``SensorKind`` record per kind and its spec class.

A record holds everything about a kind that is not its compiled kernel: its code (the integer the
kernels dispatch on: ``K_USBL`` … are taken from here and nowhere else), its own keys and how they
are parsed into its spec (``parse``) and into the flat spec row (``fill_row``), its value columns
(name, unit), its error draws (normals, bias axes, dropout channels), its noise's default and
units, the DOFs it measures for the passive observer, and its measurement model for the EKF in
textbook form: ``h(spec, X, w)`` the predicted measurement of the nominal state ``X`` (``Nominal``:
p, v NED, R body → NED, b_a, b_g, b_ψ) with the IMU's body rate ``w`` (rad/s, before the gyro
bias), ``H(spec, X, w)`` its Jacobian in the error state (δp, δv, δθ local: R = R̂ Exp(δθ), δb_a,
δb_g, δb_ψ; 16) and ``R(spec, X, w, beams)`` the measurement noise covariance
(``observers``' docstring for the models' sources). ``reference.EKFReference`` fuses with these;
the compiled ``kernels.ekf_model`` is held equal to them (tests/test_nav_observers.py) and
``H`` to a finite difference of ``h`` (tests/test_nav_kinds.py).

Adding a kind: its spec class and record here (``SENSOR_KINDS``), its branch of
``loopkernels.measure_one`` (the sample) and, when the EKF fuses it, of ``kernels.ekf_model``
(docs/explanation/layout.md, "Adding a sensor kind").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from uvdp_mj.navigation.spec import (
    SP_C,
    SP_D,
    SP_MAXR,
    SP_MINR,
    SP_SURF,
    SP_TX,
    SensorSpec,
    _err,
    _number,
    _vector,
    euler_zyx,
    janus_directions,
)

NE = 16  # the EKF's error state (δp, δv, δθ, δb_a, δb_g, δb_ψ)


# ==================================================================================================
# spec classes (the kinds' own keys, SI)
# ==================================================================================================
@dataclass(frozen=True)
class USBLSpec(SensorSpec):
    """USBL: noise = fraction of slant range (1σ per axis); transceiver (m, world NED);
    sound_speed (m/s)."""

    transceiver: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sound_speed: float = 1500.0
    DIM = 3
    BIAS_DIM = 3


@dataclass(frozen=True)
class DVLSpec(SensorSpec):
    """DVL: noise = [fraction of speed, constant m/s] per beam; max_range, min_range (m, slant);
    beam_angle (rad, from the sensor's z axis)."""

    max_range: float = 100.0
    min_range: float = 0.3
    beam_angle: float = math.radians(30.0)
    DIM = 8
    BIAS_DIM = 3
    CHANNELS = 4
    NOISE_LEN = 2


@dataclass(frozen=True)
class DepthSpec(SensorSpec):
    """Depth (pressure): noise (m)."""

    DIM = 1
    BIAS_DIM = 1


@dataclass(frozen=True)
class AHRSSpec(SensorSpec):
    """AHRS: noise [roll, pitch, heading] (rad inside; deg in the file)."""

    DIM = 3
    BIAS_DIM = 3
    NOISE_LEN = 3


@dataclass(frozen=True)
class IMUSpec(SensorSpec):
    """IMU: noise [specific force m/s², angular rate rad/s (deg/s in the file)]; bias (6)."""

    DIM = 6
    BIAS_DIM = 6
    NOISE_LEN = 2


@dataclass(frozen=True)
class GPSSpec(SensorSpec):
    """GPS: noise (m, per horizontal axis); valid while the antenna's z ≤ surface_depth (m)."""

    surface_depth: float = 0.5
    DIM = 2
    BIAS_DIM = 2


# ==================================================================================================
# measurement models (textbook NumPy, on a rotation matrix)
# ==================================================================================================
class Nominal(NamedTuple):
    """The EKF's nominal state in matrix form: p, v (NED, m, m/s), R (body → NED), b_a (m/s²),
    b_g (rad/s), b_ψ (rad)."""

    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    bpsi: float


def skew(a) -> np.ndarray:
    """[a]×: skew(a) b = a × b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def tzyx(phi: float, theta: float) -> np.ndarray:
    """T(Θ): body angular velocity → ZYX Euler rates (Fossen 2021 eq. 2.41)."""
    sf, cf, ct, tt = math.sin(phi), math.cos(phi), math.cos(theta), math.tan(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def wrap(a):
    """Angles to (−π, π]."""
    return a - 2.0 * np.pi * np.ceil((a - np.pi) / (2.0 * np.pi))


def _position_rows(rows):
    """h, H, R of a measurement of the sensor's NED position p + R r on the axes ``rows``."""

    def h(spec, X, w):
        return (X.p + X.R @ spec.position)[rows]

    def H(spec, X, w):
        Hf = np.zeros((3, NE))
        Hf[:, 0:3] = np.eye(3)
        Hf[:, 6:9] = -X.R @ skew(spec.position)
        return Hf[rows]

    return h, H


def _usbl_R(spec, X, w, beams=None):
    return usbl_covariance(spec, X.p + X.R @ spec.position)


def usbl_covariance(spec, position) -> np.ndarray:
    """(k R)² I: the USBL's noise at a slant range R = |position − transceiver| (m)."""
    rng = float(np.linalg.norm(np.asarray(position, float) - spec.transceiver))
    return (spec.noise[0] * rng) ** 2 * np.eye(3)


def _white_R(m):
    def R(spec, X, w, beams=None):
        return spec.noise[0] ** 2 * np.eye(m)

    return R


def _ahrs_h(spec, X, w):
    return euler_zyx(X.R @ spec.R_m) + np.array([0.0, 0.0, X.bpsi])


def _ahrs_H(spec, X, w):
    th = euler_zyx(X.R @ spec.R_m)
    H = np.zeros((3, NE))
    H[:, 6:9] = tzyx(th[0], th[1]) @ spec.R_m.T  # R R_m Exp(R_mᵀ δθ)
    H[2, 15] = 1.0
    return H


def _ahrs_R(spec, X, w, beams=None):
    return np.diag(spec.noise[:3] ** 2)


def _dvl_h(spec, X, w):
    vb = X.R.T @ X.v
    return spec.R_m.T @ (vb + np.cross(w - X.bg, spec.position))


def _dvl_H(spec, X, w):
    vb = X.R.T @ X.v
    H = np.zeros((3, NE))
    H[:, 3:6] = spec.R_m.T @ X.R.T
    H[:, 6:9] = spec.R_m.T @ skew(vb)
    H[:, 12:15] = spec.R_m.T @ skew(spec.position)
    return H


def _dvl_R(spec, X, w, beams=None):
    return dvl_covariance(spec, float(np.linalg.norm(X.R.T @ X.v)), beams)


def dvl_covariance(spec, speed: float, beams=None) -> np.ndarray:
    """σ_b² (AᵀA)⁻¹ over the locked beams (all four when ``beams`` is None), σ_b = f·speed + c."""
    A = janus_directions(spec.beam_angle)
    if beams is not None:
        A = A[np.asarray(beams, bool)]
    sb = spec.noise[0] * speed + spec.noise[1]
    return sb**2 * np.linalg.inv(A.T @ A)


# ==================================================================================================
# the kinds' own keys → spec fields and spec-row columns
# ==================================================================================================
def _parse_usbl(d, p, seabed):
    return {
        "transceiver": _vector(d.get("transceiver", [0.0, 0.0, 0.0]), 3, f"{p}.transceiver"),
        "sound_speed": _number(d, "sound_speed", p, 1500.0, lo=0.0, lo_open=True),
    }


def _parse_dvl(d, p, seabed):
    if seabed is None:
        raise _err(f"{p}.kind", "a dvl needs a seabed ([plant.seabed] depth)")
    kw = {
        "max_range": _number(d, "max_range", p, 100.0, lo=0.0, lo_open=True),
        "min_range": _number(d, "min_range", p, 0.3, lo=0.0),
    }
    if kw["min_range"] >= kw["max_range"]:
        raise _err(f"{p}.min_range", "must be < max_range")
    kw["beam_angle"] = math.radians(
        _number(d, "beam_angle", p, 30.0, lo=0.0, lo_open=True, hi=80.0)
    )
    return kw


def _parse_gps(d, p, seabed):
    return {"surface_depth": _number(d, "surface_depth", p, 0.5, lo=0.0)}


def _row_usbl(s, r):
    r[SP_TX : SP_TX + 3] = s.transceiver
    r[SP_C] = s.sound_speed


def _row_dvl(s, r):
    r[SP_MINR] = s.min_range
    r[SP_MAXR] = s.max_range
    r[SP_D : SP_D + 12] = janus_directions(s.beam_angle).ravel()


def _row_gps(s, r):
    r[SP_SURF] = s.surface_depth


def _no_parse(d, p, seabed):
    return {}


def _no_row(s, r):
    pass


# ==================================================================================================
# the records
# ==================================================================================================
@dataclass(frozen=True)
class SensorKind:
    """One sensor kind (module docstring). ``columns``: (name, unit) of each value column (the
    measurement table's and the loop's log); ``normals``: unit normals drawn per sample;
    ``noise_default`` in file units, ``noise_angles`` the noise entries in deg (rad inside),
    ``bias_angles`` the value/bias axes in deg; ``keys`` its own keys; ``pose_dofs`` /
    ``velocity_dofs`` the DOFs of η / ν it measures (the passive observer's gain rule);
    ``innovation_dim`` m of the EKF's innovation (0: not fused — the IMU drives the propagation);
    ``ros_type`` its ROS 2 message."""

    name: str
    code: int
    spec: type
    columns: tuple[tuple[str, str], ...]
    normals: int
    noise_default: tuple[float, ...]
    noise_angles: tuple[bool, ...]
    bias_angles: tuple[bool, ...]
    keys: frozenset = frozenset()
    parse: Callable = _no_parse
    fill_row: Callable = _no_row
    pose_dofs: tuple[int, ...] = ()
    velocity_dofs: tuple[int, ...] = ()
    innovation_dim: int = 0
    h: Callable | None = None
    H: Callable | None = None
    R: Callable | None = None
    ros_type: str = ""

    @property
    def dim(self) -> int:
        return len(self.columns)


_h_usbl, _H_usbl = _position_rows([0, 1, 2])
_h_gps, _H_gps = _position_rows([0, 1])
_h_depth, _H_depth = _position_rows([2])

# the code of a kind is its index in this tuple (the kernels' K_* below)
SENSOR_KINDS: tuple[SensorKind, ...] = (
    SensorKind(
        "usbl", 0, USBLSpec, (("x", "m"), ("y", "m"), ("z", "m")), normals=3,
        noise_default=(0.005,), noise_angles=(False,), bias_angles=(False,) * 3,
        keys=frozenset({"transceiver", "sound_speed"}), parse=_parse_usbl, fill_row=_row_usbl,
        pose_dofs=(0, 1, 2), innovation_dim=3, h=_h_usbl, H=_H_usbl, R=_usbl_R,
        ros_type="geometry_msgs/msg/PoseWithCovarianceStamped",
    ),
    SensorKind(
        "dvl", 1, DVLSpec,
        (("u", "m/s"), ("v", "m/s"), ("w", "m/s"), ("altitude", "m"), ("r1", "m"), ("r2", "m"),
         ("r3", "m"), ("r4", "m")),
        normals=4, noise_default=(0.002, 0.002), noise_angles=(False, False),
        bias_angles=(False,) * 3, keys=frozenset({"max_range", "min_range", "beam_angle"}),
        parse=_parse_dvl, fill_row=_row_dvl, velocity_dofs=(0, 1, 2), innovation_dim=3,
        h=_dvl_h, H=_dvl_H, R=_dvl_R, ros_type="geometry_msgs/msg/TwistWithCovarianceStamped",
    ),
    SensorKind(
        "depth", 2, DepthSpec, (("z", "m"),), normals=1, noise_default=(0.01,),
        noise_angles=(False,), bias_angles=(False,), pose_dofs=(2,), innovation_dim=1,
        h=_h_depth, H=_H_depth, R=_white_R(1), ros_type="sensor_msgs/msg/FluidPressure",
    ),
    SensorKind(
        "ahrs", 3, AHRSSpec, (("roll", "rad"), ("pitch", "rad"), ("heading", "rad")), normals=3,
        noise_default=(0.1, 0.1, 0.5), noise_angles=(True,) * 3, bias_angles=(True,) * 3,
        pose_dofs=(3, 4, 5), innovation_dim=3, h=_ahrs_h, H=_ahrs_H, R=_ahrs_R,
        ros_type="sensor_msgs/msg/Imu",
    ),
    SensorKind(
        "imu", 4, IMUSpec,
        (("f_x", "m/s²"), ("f_y", "m/s²"), ("f_z", "m/s²"), ("omega_x", "rad/s"),
         ("omega_y", "rad/s"), ("omega_z", "rad/s")),
        normals=6, noise_default=(0.01, 0.01), noise_angles=(False, True),
        bias_angles=(False,) * 3 + (True,) * 3, velocity_dofs=(3, 4, 5),
        ros_type="sensor_msgs/msg/Imu",
    ),
    SensorKind(
        "gps", 5, GPSSpec, (("x", "m"), ("y", "m")), normals=2, noise_default=(1.0,),
        noise_angles=(False,), bias_angles=(False,) * 2, keys=frozenset({"surface_depth"}),
        parse=_parse_gps, fill_row=_row_gps, pose_dofs=(0, 1), innovation_dim=2, h=_h_gps,
        H=_H_gps, R=_white_R(2), ros_type="sensor_msgs/msg/NavSatFix",
    ),
)  # fmt: skip
KIND = {k.name: k for k in SENSOR_KINDS}
KINDS = tuple(KIND)
KIND_CODE = {k.name: k.code for k in SENSOR_KINDS}
assert [k.code for k in SENSOR_KINDS] == list(range(len(SENSOR_KINDS)))
# the kernels' codes (module-level ints: numba folds them)
K_USBL, K_DVL, K_DEPTH, K_AHRS, K_IMU, K_GPS = (KIND_CODE[n] for n in KINDS)
#: the dimension of the EKF innovation of each kind's sample
INNOVATION_DIM = {k.name: k.innovation_dim for k in SENSOR_KINDS}
#: ``gate`` of a sample: 1 fused, 0 rejected by the χ² gate, −1 nothing to fuse (invalid), −2
#: older than the replay buffer, −3 not processed (still pending at the end, the IMU, or an
#: observer without innovations: truth, passive)
GATE_NOT_PROCESSED = -3


def innovation_columns(kind: str, n: int, rows: np.ndarray) -> dict:
    """The innovation columns of a sensor's n samples from its compact innovation-log rows
    [j, code, NIS, y (m), σ_y (m)] (``NavBlock.flush``; j the sample index = the table's row):
    ``innovation`` (n × m, the sensor's units), ``innovation_std`` (n × m, √diag S), ``nis`` (n),
    ``gate`` (n, int8, GATE_* codes); NaN / −3 where a sample was not processed."""
    m = INNOVATION_DIM[kind]
    y = np.full((n, m), np.nan)
    sy = np.full((n, m), np.nan)
    nis = np.full(n, np.nan)
    gate = np.full(n, GATE_NOT_PROCESSED, dtype=np.int8)
    if len(rows):
        j = rows[:, 0].astype(np.int64)
        ok = (j >= 0) & (j < n)
        j, rows = j[ok], rows[ok]
        gate[j] = rows[:, 1].astype(np.int8)
        nis[j] = rows[:, 2]
        y[j] = rows[:, 3 : 3 + m]
        sy[j] = rows[:, 3 + m : 3 + 2 * m]
    return {"innovation": y, "innovation_std": sy, "nis": nis, "gate": gate}
