"""Navigation sensors: configuration (one frozen dataclass per kind) and measurement generation.

Conventions (DESIGN.md §1, §9): world NED, body FRD, ZYX Euler angles, SI inside; in the
configuration (a ``[[navigation.sensors]]`` table) angles are in **degrees** (AHRS noise and bias,
gyro noise and bias in deg/s, mounting orientation, DVL beam angle, seabed slope).

Common keys (every kind):

- ``kind`` — ``dvl`` | ``usbl`` | ``depth`` | ``ahrs`` | ``imu`` | ``gps``;
- ``name`` — label of the measurement table (default: the kind, numbered if repeated);
- ``rate`` (Hz, > 0) — samples at t_j = j / rate (snapped to the physics grid);
- ``latency`` (s, ≥ 0) — processing delay: t_avail = t_valid + latency (USBL: + 2·R/c);
- ``noise`` — per kind (below), 1σ of a white Gaussian error per sample;
- ``bias`` — ``{constant = [...], model = "none" | "random_walk" | "gauss_markov", sigma = [...],
  tau = s}``: b = constant + x, x a random walk (x_{j+1} = x_j + σ√Δ ξ, σ in unit/√s, x_0 = 0) or a
  first-order Gauss–Markov process (stationary σ, time constant τ, discretised exactly:
  x_{j+1} = e^{−Δ/τ} x_j + σ√(1 − e^{−2Δ/τ}) ξ, x_0 ~ N(0, σ²); Fossen 2021 §10.3 writes the same
  process for the current, ``uvdp_mj.physics.ocean``), Δ = 1/rate, ξ ~ N(0, 1);
- ``dropout`` — ``{probability = p, burst = L}``: a two-state Markov chain (Gilbert 1960) per
  channel (per beam for the DVL) with stationary loss probability p and mean burst length L samples:
  P(lost → ok) = 1/L, P(ok → lost) = p / (L (1 − p)); needs p ≤ L/(L + 1);
- ``outliers`` — ``{probability = p, magnitude = m}``: each sample independently (Bernoulli p) gets
  m times a uniformly random unit vector added (a sign for a 1-D value);
- ``outages`` — ``[[t_start, duration], ...]`` (s): deterministic windows in which the sensor
  delivers nothing: every sample whose time of validity t satisfies t_start ≤ t < t_start +
  duration is lost (all channels; its row is kept, invalid, as in a dropout). Inside the run
  (t_start ≥ 0, duration > 0, t_start + duration ≤ ``scenario.duration``), in increasing order and
  non-overlapping, at most ``MAX_OUTAGES``; they use no random draws (a scenario's other errors
  stay the same draws with and without them);
- ``position`` (m, body FRD) and ``orientation`` (deg, ZYX roll/pitch/yaw of the sensor frame in the
  body frame, R_m: sensor → body) — the mounting.

Kinds (value columns; the ``valid`` mask has the same shape):

- ``usbl``: [x, y, z] (m, NED) of the transponder (vehicle origin + R r_m) seen from the
  ``transceiver`` (world NED, m); noise = fraction of the slant range R (1σ per axis, isotropic).
  A USBL's error is dominated by its bearing (phase) error, so it grows ∝ R (Cerulean Sonar, "ROV
  Locator accuracy test: 110 m slant range", docs.ceruleansonar.com: ≈ 90 % of the scatter from the
  relative bearing and the heading; Morgado, Oliveira & Silvestre, "Experimental evaluation of a
  USBL underwater positioning system", ELMAR 2010); the isotropic sphere is the usual
  simplification of the range/bearing ellipsoid. Latency = 2R/``sound_speed`` + ``latency`` (the
  two-way acoustic travel time; ``sound_speed`` 1500 m/s default).
- ``dvl``: [u, v, w, altitude, r₁, r₂, r₃, r₄] — the bottom-track velocity (m/s, sensor frame, of
  the sensor over the ground), the altitude (m, vertical distance from the DVL to the bottom, mean of
  the beams' vertical extents) and the four beams' slant ranges (m). Janus geometry (Brokloff 1994;
  Teledyne RDI "ADCP principles of operation"): beam i points along
  d_i = [sin a cos α_i, sin a sin α_i, cos a] (sensor frame, z down), a = ``beam_angle``,
  α_i = 45°, 135°, 225°, 315°; it measures b_i = d_i · v_s + ε_i. A beam is locked while its slant
  range to the seabed (``[plant.seabed]``: a flat bottom, optional slope) is in
  [``min_range``, ``max_range``] and it is not in a dropout. The velocity is the least-squares
  solution over the locked beams (4: redundant; 3: exactly determined), none with fewer than 3.
  ``noise = [f, c]``: each beam's error has σ_b = f·|v| + c (the Doppler error of the beam), so the
  velocity covariance is σ_b² (AᵀA)⁻¹ (A: the locked beams' d_iᵀ; four beams:
  diag(1/(2 sin²a), 1/(2 sin²a), 1/(4 cos²a))·σ_b²). Bias (3) is added to the velocity.
  For a level vehicle over a flat bottom the slant range is altitude / cos a.
- ``depth``: [z] (m): the sensor's depth from pressure, p = p_atm + ρ g z, inverted with the same ρ g
  (so z itself); noise in m.
- ``ahrs``: [φ, θ, ψ] (rad in the tables) of the sensor frame (R R_m); noise
  ``[roll, pitch, heading]`` deg; the heading bias drift is the ``bias`` process (deg, deg/√s).
- ``imu``: [f_x, f_y, f_z, ω_x, ω_y, ω_z] in the sensor frame: the specific force
  f = R_mᵀ Rᵀ (a_P − g) (m/s²; a_P the NED acceleration of the IMU point, g = [0, 0, 9.81], so
  f = [0, 0, −9.81] at rest, level) and the angular rate ω = R_mᵀ ω_b (rad/s); noise
  ``[specific force m/s², angular rate deg/s]``; bias (6) random walk or Gauss–Markov. Point samples
  (no coning/sculling, no integration over the sample interval).
- ``gps``: [x, y] (m, NED) of the antenna, valid only while the antenna is within ``surface_depth``
  (0.5 m) of the surface (z ≤ 0.5); noise in m.

Generation is split in two, so the closed loop can evaluate the deterministic part in its kernel and
draw the random part in windows: ``draw_errors`` (the stochastic part, independent of the motion:
unit normals, bias path, dropout chain, outliers; one seeded ``numpy.random.Generator``) and
``measure`` (the physics at the sample instants: the loop's kernel ``loopkernels.measure_one``).
``generate`` does both for a recorded trajectory. The kinds' own keys and models are their
``kinds.SensorKind`` records.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from uvdp_mj.navigation.kinds import (  # noqa: F401 (re-exported: the spec classes)
    KIND,
    KIND_CODE,
    KINDS,
    AHRSSpec,
    DepthSpec,
    DVLSpec,
    GPSSpec,
    IMUSpec,
    USBLSpec,
)
from uvdp_mj.navigation.spec import (  # noqa: F401 (re-exported)
    BIAS_MODELS,
    ER_BIAS,
    ER_DROP,
    ER_NORMAL,
    ER_OUTLIER,
    ER_OUTVEC,
    ER_SIZE,
    JANUS_AZIMUTHS,
    MAX_OUTAGES,
    OUTAGE_EPS,
    SP_KIND,
    SP_LAT,
    SP_NOISE,
    SP_NOUT,
    SP_OUT,
    SP_POS,
    SP_RM,
    SP_SIZE,
    Bias,
    G,
    Seabed,
    SensorSpec,
    _err,
    _number,
    _vector,
    euler_zyx,
    janus_directions,
    rot_zyx,
)

SPEC_CLASSES = {k.name: k.spec for k in KIND.values()}
#: per kind: extra keys accepted (besides the common ones)
_KIND_KEYS = {k.name: set(k.keys) for k in KIND.values()}
_COMMON_KEYS = {
    "kind", "name", "rate", "latency", "noise", "bias", "dropout", "outliers", "outages",
    "position", "orientation",
}  # fmt: skip
#: default noise per kind (file units)
_DEFAULT_NOISE = {k.name: list(k.noise_default) for k in KIND.values()}


def _angle_scale(kind: str, n: int) -> np.ndarray:
    """Factor file units → SI for the value/bias axes (deg → rad on angles and rates)."""
    return np.where(np.asarray(KIND[kind].bias_angles[:n], bool), math.pi / 180.0, 1.0)


def parse_sensor(
    d: dict,
    index: int = 0,
    *,
    duration: float | None = None,
    seabed: Seabed | None = None,
    path: str = "navigation.sensors",
) -> SensorSpec:
    """One ``[[navigation.sensors]]`` table → its spec (SI). Errors are ``UvdpInputError`` naming the
    key (``navigation.sensors[i].key``): unknown kind or key, wrong type, negative rate, latency ≥
    the run's ``duration`` (when given), a DVL without a seabed, dropout beyond its chain's range."""
    p = f"{path}[{index}]"
    if not isinstance(d, dict):
        raise _err(p, f"must be a table, got {d!r}")
    kind = d.get("kind")
    if kind not in KINDS:
        raise _err(f"{p}.kind", f"unknown sensor kind {kind!r} (one of {', '.join(KINDS)})")
    unknown = set(d) - _COMMON_KEYS - _KIND_KEYS[kind]
    if unknown:
        raise _err(f"{p}.{sorted(unknown)[0]}", f"unknown key for a {kind} sensor")
    cls = SPEC_CLASSES[kind]
    name = d.get("name", kind)
    if not isinstance(name, str) or not name:
        raise _err(f"{p}.name", f"must be a non-empty string, got {name!r}")
    rate = _number(d, "rate", p, None if "rate" in d else -1.0)
    if "rate" not in d:
        raise _err(f"{p}.rate", "is required (Hz)")
    if rate <= 0.0:
        raise _err(f"{p}.rate", f"must be > 0 Hz, got {rate:g}")
    latency = _number(d, "latency", p, 0.0)
    if latency < 0.0:
        raise _err(f"{p}.latency", f"must be >= 0 s, got {latency:g}")
    if duration is not None and latency >= duration:
        raise _err(f"{p}.latency", f"{latency:g} s is not shorter than the run ({duration:g} s)")
    noise = _vector(d.get("noise", _DEFAULT_NOISE[kind]), cls.NOISE_LEN, f"{p}.noise", nonneg=True)
    noise = np.where(np.asarray(KIND[kind].noise_angles), np.radians(noise), noise)
    # bias
    b = d.get("bias", {})
    bp = f"{p}.bias"
    if not isinstance(b, dict):
        raise _err(bp, f"must be a table, got {b!r}")
    bad = set(b) - {"constant", "model", "sigma", "tau"}
    if bad:
        raise _err(f"{bp}.{sorted(bad)[0]}", "unknown key (constant, model, sigma, tau)")
    scale = _angle_scale(kind, cls.BIAS_DIM)
    constant = _vector(b.get("constant", 0.0), cls.BIAS_DIM, f"{bp}.constant") * scale
    model = b.get("model", "none" if "sigma" not in b else "random_walk")
    if model not in BIAS_MODELS:
        raise _err(f"{bp}.model", f"must be one of {', '.join(BIAS_MODELS)}, got {model!r}")
    sigma = None
    tau = math.inf
    if model != "none":
        if "sigma" not in b:
            raise _err(f"{bp}.sigma", f"is required with model = {model!r}")
        sigma = _vector(b["sigma"], cls.BIAS_DIM, f"{bp}.sigma", nonneg=True) * scale
        if model == "gauss_markov":
            if "tau" not in b:
                raise _err(f"{bp}.tau", "is required with model = 'gauss_markov' (s)")
            tau = _number(b, "tau", bp, None, lo=0.0, lo_open=True)
    elif "tau" in b:
        raise _err(f"{bp}.tau", "needs model = 'gauss_markov'")
    bias = Bias(constant=constant, model=model, sigma=sigma, tau=tau)
    # dropout / outliers
    dr = d.get("dropout", {})
    if not isinstance(dr, dict) or set(dr) - {"probability", "burst"}:
        raise _err(f"{p}.dropout", "must be a table {probability, burst}")
    dp = _number(dr, "probability", f"{p}.dropout", 0.0, lo=0.0, hi=1.0)
    burst = _number(dr, "burst", f"{p}.dropout", 1.0, lo=1.0)
    if dp > burst / (burst + 1.0) + 1e-15:
        raise _err(
            f"{p}.dropout.probability",
            f"{dp:g} needs a mean burst >= p/(1-p) = {dp / (1.0 - dp) if dp < 1 else math.inf:g} samples",
        )
    ou = d.get("outliers", {})
    if not isinstance(ou, dict) or set(ou) - {"probability", "magnitude"}:
        raise _err(f"{p}.outliers", "must be a table {probability, magnitude}")
    op = _number(ou, "probability", f"{p}.outliers", 0.0, lo=0.0, hi=1.0)
    om = _number(ou, "magnitude", f"{p}.outliers", 0.0, lo=0.0)
    outages = _outages(d.get("outages", []), f"{p}.outages", duration)
    position = _vector(d.get("position", [0.0, 0.0, 0.0]), 3, f"{p}.position")
    orientation = np.radians(_vector(d.get("orientation", [0.0, 0.0, 0.0]), 3, f"{p}.orientation"))
    kw = dict(
        kind=kind, name=name, rate=rate, latency=latency, noise=noise, bias=bias,
        dropout_probability=dp, dropout_burst=burst, outlier_probability=op,
        outlier_magnitude=om, position=position, orientation=orientation, outages=outages,
    )  # fmt: skip
    kw.update(KIND[kind].parse(d, p, seabed))
    return cls(**kw)


def _outages(v, key: str, duration: float | None) -> tuple[tuple[float, float], ...]:
    """``outages = [[t_start, duration], ...]`` (s) → ((t_start, t_end), ...), checked: numbers,
    t_start ≥ 0, duration > 0, inside the run (when its duration is given), increasing and
    non-overlapping, at most MAX_OUTAGES."""
    if not isinstance(v, list | tuple):
        raise _err(key, f"must be a list of [t_start, duration] pairs (s), got {v!r}")
    if len(v) > MAX_OUTAGES:
        raise _err(key, f"at most {MAX_OUTAGES} windows, got {len(v)}")
    out: list[tuple[float, float]] = []
    for i, w in enumerate(v):
        ok = isinstance(w, list | tuple) and len(w) == 2
        ok = ok and all(isinstance(a, int | float) and not isinstance(a, bool) for a in w)
        if not ok or not all(math.isfinite(a) for a in w):
            raise _err(key, f"window {i} must be [t_start, duration] (s), got {w!r}")
        t0, dur = float(w[0]), float(w[1])
        if t0 < 0.0 or dur <= 0.0:
            raise _err(key, f"window {i} {list(w)}: t_start must be >= 0 s and duration > 0 s")
        if duration is not None and t0 + dur > duration + OUTAGE_EPS:
            raise _err(key, f"window {i} {list(w)} ends after the run ({duration:g} s)")
        if out and t0 < out[-1][1]:
            raise _err(key, f"window {i} {list(w)} starts before window {i - 1} ends")
        out.append((t0, t0 + dur))
    return tuple(out)


def parse_sensors(
    tables, *, duration: float | None = None, seabed: Seabed | None = None,
    path: str = "navigation.sensors",
) -> tuple[SensorSpec, ...]:  # fmt: skip
    """All ``[[navigation.sensors]]`` tables; repeated default names get a suffix (``usbl``,
    ``usbl_1``, …); an explicitly repeated name is an error."""
    if not isinstance(tables, list | tuple):
        raise _err(path, "must be an array of tables ([[navigation.sensors]])")
    out = []
    names: set[str] = set()
    for i, d in enumerate(tables):
        s = parse_sensor(d, i, duration=duration, seabed=seabed, path=path)
        name = s.name
        if name in names:
            if "name" in d:
                raise _err(f"{path}[{i}].name", f"repeats the name {name!r}")
            j = 1
            while f"{name}_{j}" in names:
                j += 1
            name = f"{name}_{j}"
            s = _replace(s, name=name)
        names.add(name)
        out.append(s)
    return tuple(out)


def _replace(spec, **kw):
    vals = {f.name: getattr(spec, f.name) for f in fields(spec)}
    vals.update(kw)
    return type(spec)(**vals)


# ==================================================================================================
# Measurements
# ==================================================================================================
@dataclass
class Measurements:
    """One sensor's table: t_valid (n, s: the instant the value describes), t_avail (n, s: when the
    observer may use it), value (n × dim, SI), valid (n × dim, bool). ``extra`` holds diagnostics
    (DVL ``lock`` n × 4, ``outlier`` n, ``dropout`` n × channels, ``bias`` n × bias_dim, the
    ``truth`` index of each sample)."""

    name: str
    kind: str
    t_valid: np.ndarray
    t_avail: np.ndarray
    value: np.ndarray
    valid: np.ndarray
    extra: dict = field(default_factory=dict)


@dataclass
class Errors:
    """The stochastic part of n samples of one sensor (independent of the motion)."""

    normals: np.ndarray  # (n, k) unit normals for the white noise
    bias: np.ndarray  # (n, bias_dim), SI: constant + process
    dropped: np.ndarray  # (n, channels) bool: channel lost by the dropout chain
    outlier: np.ndarray  # (n,) bool
    outlier_vec: np.ndarray  # (n, bias_dim): magnitude · unit vector (0 where no outlier)


def bias_path(bias: Bias, n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    """n samples (spacing dt) of constant + random walk / Gauss–Markov, discretised exactly."""
    m = bias.constant.size
    out = np.tile(bias.constant, (n, 1))
    if bias.model == "none" or n == 0:
        return out
    xi = rng.standard_normal((n, m))
    s = bias.sigma
    if bias.model == "random_walk":
        x = np.zeros((n, m))
        x[1:] = np.cumsum(s * math.sqrt(dt) * xi[1:], axis=0)
    else:
        a = math.exp(-dt / bias.tau)
        q = s * math.sqrt(1.0 - a * a)
        x = np.empty((n, m))
        x[0] = s * xi[0]
        for j in range(1, n):
            x[j] = a * x[j - 1] + q * xi[j]
    return out + x


def dropout_chain(p: float, burst: float, n: int, channels: int, rng) -> np.ndarray:
    """(n, channels) bool: lost samples of a two-state Markov chain with stationary loss
    probability p and mean burst length ``burst`` (samples); the first sample is drawn from the
    stationary distribution."""
    lost = np.zeros((n, channels), dtype=bool)
    if p <= 0.0 or n == 0:
        return lost
    u = rng.random((n, channels))
    if p >= 1.0:
        lost[:] = True
        return lost
    b = 1.0 / burst
    a = p * b / (1.0 - p)
    state = u[0] < p
    lost[0] = state
    for j in range(1, n):
        state = np.where(state, u[j] >= b, u[j] < a)
        lost[j] = state
    return lost


def draw_errors(spec: SensorSpec, n: int, rng: np.random.Generator) -> Errors:
    """The random part of n samples, in a fixed order of draws (normals, bias, dropout, outliers)."""
    normals = rng.standard_normal((n, KIND[spec.kind].normals))
    bias = bias_path(spec.bias, n, spec.period, rng)
    dropped = dropout_chain(spec.dropout_probability, spec.dropout_burst, n, spec.CHANNELS, rng)
    m = spec.BIAS_DIM
    outlier = rng.random(n) < spec.outlier_probability
    d = rng.standard_normal((n, m))
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    vec = np.where(outlier[:, None], spec.outlier_magnitude * d, 0.0)
    return Errors(normals=normals, bias=bias, dropped=dropped, outlier=outlier, outlier_vec=vec)


def sample_indices(spec: SensorSpec, truth_t: np.ndarray) -> np.ndarray:
    """Indices into the physics-rate record of the sample instants j/rate (nearest physics step)."""
    t0, t1 = float(truth_t[0]), float(truth_t[-1])
    h = (t1 - t0) / max(len(truth_t) - 1, 1)
    n = int(math.floor((t1 - t0) * spec.rate + 1e-9)) + 1
    ts = t0 + np.arange(n) / spec.rate
    idx = np.rint((ts - t0) / h).astype(np.int64)
    return np.unique(np.clip(idx, 0, len(truth_t) - 1))


def measure(
    spec: SensorSpec,
    t: np.ndarray,
    eta: np.ndarray,
    nu: np.ndarray,
    nu_dot: np.ndarray,
    err: Errors,
    seabed: Seabed | None = None,
) -> Measurements:
    """The physics of one sensor at its n sample instants (rows of t, η, ν, ν̇) with errors ``err``:
    the loop's own kernel (``loopkernels.measure_rows``: ``measure_one`` per row), so an offline
    table and the closed loop's measure alike; ``reference.measure`` is the vectorised NumPy
    oracle it is tested against (tests/test_nav_loop.py)."""
    from uvdp_mj.navigation.loopkernels import MV, measure_rows  # numba: only when measuring

    if spec.kind == "dvl" and seabed is None:
        raise ValueError(f"{spec.name}: a dvl needs a seabed")
    n, d = len(t), spec.DIM
    val, vld, ta = np.zeros((n, MV)), np.zeros((n, MV)), np.zeros(n)
    f64 = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
    measure_rows(
        spec_row(spec), error_rows(spec, err), seabed_row(seabed), f64(t), f64(eta), f64(nu),
        f64(nu_dot), val, vld, ta,
    )  # fmt: skip
    valid = vld[:, :d] != 0.0
    extra: dict = {"outlier": err.outlier.copy(), "dropout": err.dropped.copy(), "bias": err.bias}
    extra["outage"] = spec.in_outage(t)  # an outage loses the sample like a dropout of all
    if spec.kind == "dvl":
        extra["lock"] = valid[:, 4:8].copy()
    return Measurements(
        spec.name, spec.kind, np.array(t, float), ta, val[:, :d].copy(), valid, extra
    )


def generate(
    specs,
    truth_t: np.ndarray,
    eta: np.ndarray,
    nu: np.ndarray,
    nu_dot: np.ndarray,
    rng: np.random.Generator,
    seabed: Seabed | None = None,
) -> list[Measurements]:
    """Every sensor's table from a recorded true trajectory (physics rate, rows of t, η, ν, ν̇).

    One seeded Generator is passed down; sensors draw in their order, each ``draw_errors`` once."""
    out = []
    for spec in specs:
        idx = sample_indices(spec, truth_t)
        err = draw_errors(spec, len(idx), rng)
        m = measure(spec, truth_t[idx], eta[idx], nu[idx], nu_dot[idx], err, seabed)
        m.extra["truth_index"] = idx
        out.append(m)
    return out


# ==================================================================================================
# Streamed errors (the closed loop's windows) and the flat rows the compiled loop reads
# ==================================================================================================
KIND_CODES = KIND_CODE  # the name of earlier rounds


class ErrorStream:
    """The random part of one sensor's samples, drawn in consecutive pieces (``draw(n)``) that
    join into exactly the same sequence as one draw of their total (tests/test_nav_loop.py).

    Five independent children of ``rng`` (``rng.spawn(5)``): the white-noise normals, the bias
    process's normals, the dropout chain's uniforms, the outlier flags' uniforms and the outlier
    directions' normals; the bias process and the dropout chain carry their state across pieces.
    The model is ``draw_errors``' (same processes, same discretisation); the values differ from
    ``draw_errors(spec, n, rng)``, which draws all from one generator in one piece.
    """

    def __init__(self, spec: SensorSpec, rng: np.random.Generator):
        self.spec = spec
        self.g_noise, self.g_bias, self.g_drop, self.g_out, self.g_dir = rng.spawn(5)
        self.n = 0  # samples drawn so far
        self.x = np.zeros(spec.BIAS_DIM)  # bias process state
        self.lost = np.zeros(spec.CHANNELS, dtype=bool)  # dropout chain state

    def draw(self, n: int) -> Errors:
        s = self.spec
        m = s.BIAS_DIM
        normals = self.g_noise.standard_normal((n, KIND[s.kind].normals))
        b = s.bias
        bias = np.tile(b.constant, (n, 1))
        if b.model != "none" and n > 0:
            xi = self.g_bias.standard_normal((n, m))
            dt = s.period
            x = self.x
            if b.model == "random_walk":
                q = b.sigma * math.sqrt(dt)
                a = None
            else:
                a = math.exp(-dt / b.tau)
                q = b.sigma * math.sqrt(1.0 - a * a)
            for j in range(n):
                if self.n + j == 0:
                    x = np.zeros(m) if a is None else b.sigma * xi[j]
                elif a is None:
                    x = x + q * xi[j]
                else:
                    x = a * x + q * xi[j]
                bias[j] += x
            self.x = x
        lost = np.zeros((n, s.CHANNELS), dtype=bool)
        p, burst = s.dropout_probability, s.dropout_burst
        if p >= 1.0:
            lost[:] = True
        elif p > 0.0 and n > 0:
            u = self.g_drop.random((n, s.CHANNELS))
            bb = 1.0 / burst
            aa = p * bb / (1.0 - p)
            state = self.lost
            for j in range(n):
                state = (u[j] < p) if self.n + j == 0 else np.where(state, u[j] >= bb, u[j] < aa)
                lost[j] = state
            self.lost = state
        outlier = self.g_out.random(n) < s.outlier_probability
        d = self.g_dir.standard_normal((n, m))
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        vec = np.where(outlier[:, None], s.outlier_magnitude * d, 0.0)
        self.n += n
        return Errors(normals=normals, bias=bias, dropped=lost, outlier=outlier, outlier_vec=vec)


def error_streams(specs, rng: np.random.Generator) -> list[ErrorStream]:
    """One ErrorStream per sensor, from ``rng.spawn(len(specs))`` (sensor order)."""
    return [ErrorStream(s, g) for s, g in zip(specs, rng.spawn(len(specs)), strict=True)]


def error_rows(spec: SensorSpec, err: Errors) -> np.ndarray:
    """(n, ER_SIZE) float rows of ``err`` (the layout ``loopkernels.measure_one`` reads)."""
    n = err.normals.shape[0]
    rows = np.zeros((n, ER_SIZE))
    rows[:, ER_NORMAL : ER_NORMAL + err.normals.shape[1]] = err.normals
    rows[:, ER_BIAS : ER_BIAS + err.bias.shape[1]] = err.bias
    rows[:, ER_DROP : ER_DROP + err.dropped.shape[1]] = err.dropped
    rows[:, ER_OUTLIER] = err.outlier
    rows[:, ER_OUTVEC : ER_OUTVEC + err.outlier_vec.shape[1]] = err.outlier_vec
    return rows


def spec_row(spec: SensorSpec) -> np.ndarray:
    """(SP_SIZE,) float row of a sensor's deterministic parameters (``measure_one`` reads it)."""
    r = np.zeros(SP_SIZE)
    r[SP_KIND] = KIND_CODES[spec.kind]
    r[SP_POS : SP_POS + 3] = spec.position
    r[SP_RM : SP_RM + 9] = spec.R_m.ravel()
    r[SP_NOISE : SP_NOISE + spec.noise.size] = spec.noise
    r[SP_LAT] = spec.latency
    KIND[spec.kind].fill_row(spec, r)
    r[SP_NOUT] = len(spec.outages)
    for i, (t0, t1) in enumerate(spec.outages):
        r[SP_OUT + 2 * i] = t0
        r[SP_OUT + 2 * i + 1] = t1
    return r


def seabed_row(seabed: Seabed | None) -> np.ndarray:
    """[depth, tan slope_n, tan slope_e] (zeros without a seabed: only a DVL reads it)."""
    if seabed is None:
        return np.zeros(3)
    gx, gy = seabed.gradient()
    return np.array([seabed.depth, gx, gy])


def generate_streamed(specs, truth_t, eta, nu, nu_dot, rng, seabed=None) -> list[Measurements]:
    """``generate`` with the errors of ``error_streams(specs, rng)`` (each drawn in one piece):
    the same draws as the closed loop's windows (``loopstate.NavBlock``) for the same ``rng``."""
    out = []
    for spec, st in zip(specs, error_streams(specs, rng), strict=True):
        idx = sample_indices(spec, truth_t)
        m = measure(spec, truth_t[idx], eta[idx], nu[idx], nu_dot[idx], st.draw(len(idx)), seabed)
        m.extra["truth_index"] = idx
        out.append(m)
    return out
