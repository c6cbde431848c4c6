"""What every navigation sensor shares: frames (ZYX rotations, the Janus beams), the seabed, the
bias process, the common ``SensorSpec`` fields, the key checks of ``[[navigation.sensors]]``, and
the flat rows the compiled measurement kernel reads (``SP_*`` spec row, ``ER_*`` error row).

The kinds themselves (their own keys, measurement models, columns) are in ``kinds``; generation
and parsing in ``sensors`` (whose docstring documents the keys).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.navigation.layout import Columns

G = 9.81  # m/s² (the MJCF's gravity, DESIGN.md §1)
#: the most ``outages`` windows a sensor may have (fixed columns of its ``spec_row``)
MAX_OUTAGES = 8
#: a sample at t is inside [t0, t1) when t0 − ε ≤ t < t1 − ε: the physics grid's k·h carries
#: round-off (e.g. 30000 · 0.001 = 30.000000000000004), so a window edge on a sample instant is
#: decided by the nominal time
OUTAGE_EPS = 1e-9
BIAS_MODELS = ("none", "random_walk", "gauss_markov")
#: Janus beam azimuths (rad) in the sensor frame
JANUS_AZIMUTHS = tuple(math.radians(a) for a in (45.0, 135.0, 225.0, 315.0))


def rot_zyx(phi, theta, psi) -> np.ndarray:
    """R = R_z(ψ)R_y(θ)R_x(φ) (Fossen 2021 eq. 2.31), vectorised: arrays of angles → (..., 3, 3)."""
    phi, theta, psi = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (phi, theta, psi)))
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    R = np.empty(phi.shape + (3, 3))
    R[..., 0, 0] = cp * ct
    R[..., 0, 1] = -sp * cf + cp * st * sf
    R[..., 0, 2] = sp * sf + cp * cf * st
    R[..., 1, 0] = sp * ct
    R[..., 1, 1] = cp * cf + sf * st * sp
    R[..., 1, 2] = -cp * sf + st * sp * cf
    R[..., 2, 0] = -st
    R[..., 2, 1] = ct * sf
    R[..., 2, 2] = ct * cf
    return R


def euler_zyx(R: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (..., 3) of rotation matrices (..., 3, 3) (Fossen 2021 eq. 2.68)."""
    phi = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    theta = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    psi = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def janus_directions(beam_angle: float) -> np.ndarray:
    """(4, 3) unit beam directions (sensor frame, z down) for a beam angle (rad) from the z axis."""
    sa, ca = math.sin(beam_angle), math.cos(beam_angle)
    return np.array([[sa * math.cos(a), sa * math.sin(a), ca] for a in JANUS_AZIMUTHS])


# ==================================================================================================
# Configuration
# ==================================================================================================
@dataclass(frozen=True)
class Seabed:
    """``[plant.seabed]``: depth (m, NED z of the bottom under the world origin, > 0) and slope
    (deg, [along north, along east]): z_b(x, y) = depth + x tan(slope_n) + y tan(slope_e)."""

    depth: float
    slope: tuple[float, float] = (0.0, 0.0)

    def gradient(self) -> tuple[float, float]:
        return (math.tan(math.radians(self.slope[0])), math.tan(math.radians(self.slope[1])))

    def z_at(self, x, y):
        gx, gy = self.gradient()
        return self.depth + np.asarray(x) * gx + np.asarray(y) * gy


@dataclass(frozen=True)
class Bias:
    """constant (per value axis, SI) + a process: ``model`` none | random_walk (sigma: unit/√s) |
    gauss_markov (sigma: stationary 1σ, unit; tau: time constant, s)."""

    constant: np.ndarray
    model: str = "none"
    sigma: np.ndarray | None = None
    tau: float = math.inf


@dataclass(frozen=True)
class SensorSpec:
    """Common fields of every sensor (SI, radians). Subclasses add the kind's own keys.

    kind; name; rate (Hz); latency (s, processing); noise (kind-specific, SI); bias (Bias);
    dropout_probability (stationary loss probability per sample), dropout_burst (mean burst length,
    samples); outlier_probability, outlier_magnitude (SI); position (m, body); orientation (rad,
    ZYX of the sensor frame in the body frame); outages ((t_start, t_end) windows, s).
    """

    kind: str
    name: str
    rate: float
    latency: float
    noise: np.ndarray
    bias: Bias
    dropout_probability: float = 0.0
    dropout_burst: float = 1.0
    outlier_probability: float = 0.0
    outlier_magnitude: float = 0.0
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    outages: tuple[tuple[float, float], ...] = ()  # (t_start, t_end) s, increasing, disjoint

    #: value columns and the columns the bias / outliers act on
    DIM = 0
    BIAS_DIM = 0
    CHANNELS = 1  # independent dropout chains
    NOISE_LEN = 1  # entries of the ``noise`` key

    @property
    def R_m(self) -> np.ndarray:
        """Mounting rotation, sensor → body."""
        return rot_zyx(*self.orientation)

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    def in_outage(self, t) -> np.ndarray:
        """bool per sample instant t (s): inside one of the ``outages`` windows."""
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape, dtype=bool)
        for t0, t1 in self.outages:
            out |= (t >= t0 - OUTAGE_EPS) & (t < t1 - OUTAGE_EPS)
        return out


def _err(key: str, msg: str):
    return UvdpInputError(f"{key}: {msg}")


def _number(d, key, path, default, lo=None, lo_open=False, hi=None):
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(f"{path}.{key}", f"must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise _err(f"{path}.{key}", f"must be finite, got {v}")
    if lo is not None and (v <= lo if lo_open else v < lo):
        raise _err(f"{path}.{key}", f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise _err(f"{path}.{key}", f"must be <= {hi:g}, got {v:g}")
    return v


def _vector(v, n, key, nonneg=False):
    if isinstance(v, int | float) and not isinstance(v, bool):
        v = [v] * n
    if not isinstance(v, list | tuple | np.ndarray) or len(v) not in (1, n):
        raise _err(key, f"must be a number or a list of {n} numbers, got {v!r}")
    try:
        a = np.array(v, dtype=float)
    except (TypeError, ValueError):
        raise _err(key, f"must be numbers, got {v!r}") from None
    if a.size == 1:
        a = np.full(n, a[0])
    if not np.all(np.isfinite(a)):
        raise _err(key, f"must be finite, got {v!r}")
    if nonneg and np.any(a < 0):
        raise _err(key, f"must be >= 0, got {v!r}")
    return a


# ==================================================================================================
# The flat rows ``loopkernels.measure_one`` reads (``sensors.spec_row`` / ``sensors.error_rows``)
# ==================================================================================================
#: error row: unit normals (≤ 6), bias (≤ 6, SI), dropped channels (≤ 4, 0/1), outlier flag (0/1),
#: outlier vector (≤ 6, SI)
ER = Columns("error row")
ER_NORMAL, ER_BIAS, ER_DROP, ER_OUTLIER, ER_OUTVEC = ER.take(
    "normal:6 bias:6 drop:4 outlier outvec:6"
)
ER_SIZE = ER.take("spare") + 1  # one spare column (the row was 24 wide)
#: spec row: kind code, position (3), R_m (9, row-major), noise (3, SI), latency, then the kinds'
#: own parameters (USBL transceiver (3), sound speed; DVL min_range, max_range; GPS surface_depth;
#: DVL Janus directions (4 × 3)), the outage windows' count and (t_start, t_end) pairs
SP = Columns("spec row")
SP_KIND, SP_POS, SP_RM, SP_NOISE, SP_LAT = SP.take("kind pos:3 rm:9 noise:3 lat")
SP_TX, SP_C, SP_MINR, SP_MAXR, SP_SURF, SP_D = SP.take("tx:3 c minr maxr surf d:12")
SP_NOUT, SP_OUT = SP.take(f"nout out:{2 * MAX_OUTAGES}")
SP_SIZE = SP.size
