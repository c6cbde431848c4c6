"""Observers: Fossen & Strand's passive observer (6-DOF ROV) and an error-state Kalman filter.

Interface (both)::

    obs = make_observer("ekf" | "passive", engine="numba" | "python")
    obs.reset(vehicle, sensors, params, rng)     # VehicleDescription, SensorSpec tuple, dict, Generator
    obs.predict(t, tau)                           # advance to t (passive: integrates with τ; ekf: no-op)
    obs.update(sensor_index, (t_valid, value, valid))   # one measurement row, in t_avail order
    eta_hat, nu_hat, std12 = obs.estimate()

``engine="numba"`` runs the loop's own compiled kernels (``EKF`` on its flat arrays, ``Passive``
on a block of the loop's layout: the same code the closed loop calls); ``engine="python"`` returns
the independent NumPy oracles of ``reference`` (rotation matrices instead of quaternions, Python
lists for the delay buffer, the kinds' textbook h/H/R), held equal to 1e-12 in
tests/test_nav_observers.py and used by tests only.

Error-state Kalman filter (ESKF; Solà 2017, "Quaternion kinematics for the error-state Kalman
filter", arXiv:1711.02508, §5 and §7; Fossen 2021 §13.4 "INS aided by position and velocity")
------------------------------------------------------------------------------------------------
Nominal state x (17): p (NED, m), v (NED, m/s), q (body → NED, w x y z), b_a (m/s², body), b_g
(rad/s, body), b_ψ (rad, the AHRS heading bias). Error state δx (16): δp, δv, δθ (local: R = R̂
Exp(δθ)), δb_a, δb_g, δb_ψ. Propagation at each IMU sample (time t_k, the sample at t_{k−1} held over
dt = t_k − t_{k−1}; f and ω rotated to the body by the IMU mounting R_m; lever arm not modelled)::

    a = R (f − b_a) + g,  p ← p + v dt + ½ a dt²,  v ← v + a dt,  q ← q ⊗ Exp((ω − b_g) dt)
    b ← e^{−dt/τ} b  (τ = ∞: random walk)

    F = I + …:  F_pv = I dt, F_pθ = −½ R[f−b_a]× dt², F_pa = −½ R dt², F_vθ = −R[f−b_a]× dt,
               F_va = −R dt, F_θθ = Exp((ω−b_g)dt)ᵀ, F_θg = −I dt, F_bb = e^{−dt/τ}
    Q: the IMU's white noise per sample σ_f (m/s²), σ_g (rad/s) enters as δv += −R dt n_f,
       δp += −½R dt² n_f, δθ += −dt n_g (so Q_pp = ¼dt⁴σ_f², Q_pv = ½dt³σ_f², Q_vv = dt²σ_f²,
       Q_θθ = dt²σ_g²); the biases: σ² dt (random walk, σ in unit/√s) or σ²(1 − e^{−2dt/τ})
       (Gauss–Markov, stationary σ) — the same exact discretisation as the sensor model.

Updates (Joseph form; injection x ← x ⊕ δx and the reset Jacobian G = I − [½δθ]× on the attitude
block, Solà §7.2): USBL p + R r (H_p = I, H_θ = −R[r]×, noise (k·|p − transceiver|)² per axis); depth
p_z + (R r)_z; GPS p_xy + (R r)_xy; AHRS Θ(R R_m) + [0, 0, b_ψ] (H_θ = T(Θ_s) R_mᵀ since
R R_m Exp(R_mᵀδθ); residual wrapped); DVL R_mᵀ(Rᵀ v + (ω − b_g) × r) (H_v = R_mᵀRᵀ,
H_θ = R_mᵀ[Rᵀv]×, H_g = R_mᵀ[r]×) with the beams' covariance σ_b²(AᵀA)⁻¹ over the locked beams
(σ_b = f|v̂| + c). The tuning is the sensors' specification (noise, bias processes) — nothing else.

Innovation gate (χ²): a measurement whose NIS yᵀS⁻¹y exceeds the χ²_m quantile at
``gate_probability`` (0.999 default; m its dimension) is rejected (outliers; Bar-Shalom, Li &
Kirubarajan 2001 §5.4).

Delay (``delay = "replay"``, default): every IMU step's prior (state, covariance, IMU sample) is kept
for ``buffer_window`` seconds, with the log of the measurements fused at each; a measurement valid
at t_v < now restores the prior at the last IMU step ≤ t_v, fuses the measurements of that step
(old, then new, in arrival order) and replays the IMU steps and logged measurements to now. This is
exact (the same as processing in time-of-validity order) up to the quantisation of t_v to the IMU
step before it (zero when sensor instants lie on the IMU grid). ``delay = "ignore"`` fuses every
measurement as if valid on arrival (the baseline of the delay test).

Passive observer (Fossen & Strand 1999, "Passive nonlinear observer design for ships using Lyapunov
methods: full-scale experiments with a supply vessel", Automatica 35(1):3–16; Fossen 2021 §13.3)
----------------------------------------------------------------------------------------------------
Extended to 6 DOF for an ROV without wave states. With ỹ = y − η̂ (the latest measured pose, held
between samples: x, y from USBL/GPS, z from depth (else USBL), φ, θ, ψ from the AHRS; angles
wrapped), J = J(η̂), M = M_RB + M_A and D = D_l of the nominal vehicle::

    η̂̇ = J ν̂ + J K₂ J⁻¹ ỹ
    M ν̂̇ = −D ν̂ − g(η̂) + τ + Jᵀ b̂ + K₄ J⁻¹ ỹ + K_v (ν_m − ν̂)
    b̂̇ = −b̂ / T_b + J⁻ᵀ K₃ J⁻¹ ỹ

(b̂ an η-frame bias — slowly varying environmental force, constant in NED as in Fossen & Strand;
ν_m the DVL velocity (linear) and the IMU's gyro (angular) when present, held). With ζ = J⁻¹η̃,
β = Jᵀb̃ and J, g linearised (G = ∂g/∂η at η̂ = 0) the error dynamics are
ζ̇ = ν̃ − K₂ζ, M ν̃̇ = −(D + K_v)ν̃ − (K₄ + G)ζ + β, β̇ = −K₃ζ (T_b → ∞), so the characteristic
matrix is M s² + (M K₂ + D + K_v) s + ((D + K_v)K₂ + K₄ + G) + K₃/s.

**Gain rule**: poles at −Ω, −2Ω, −3Ω per DOF, i.e. M(s² + 6Ωs + 11Ω² + 6Ω³/s)::

    K₂ = 6Ω − M⁻¹(D + K_v),  K₄ = 11 M Ω² − (D + K_v) K₂ − G,  K₃ = 6 M Ω³

with Ω = diag(ω_i), ω_i = 2π f_i / 10 (f_i the rate of the fastest sensor measuring DOF i: a
tenth of it, so the held measurement is a good continuous-time signal), capped at
``bandwidth_max`` = [0.1, 0.1, 1, 1, 1, 1] rad/s (x, y: USBL/GPS fixes are decimetres to metres
noisy, so the horizontal position is filtered slowly and the DVL carries the fast motion; measured
on the RexROV at 100 m: 0.26 m horizontal RMS at 0.1 rad/s against 1.1 m at 0.63 rad/s, worse than
the raw fixes); K_v = 3 M Ω_v on the DOFs whose velocity is measured (DVL: u v w; IMU gyro: p q r),
Ω_v = Ω (larger K_v makes K₂ negative and amplifies the position noise). The error then decays as
e^{−ω_i t} (the slowest pole) — the "documented rate" the tests check. ``params["omega"]`` (6, rad/s) overrides Ω. T_b = 1000 s default. The passive
observer has no covariance: its std12 is NaN. It does not compensate measurement delay.

Integration: RK4 over each predict interval with τ and the held measurements constant.
"""

from __future__ import annotations

import math

import numpy as np

from uvdp_mj.navigation.kernels import (  # noqa: F401 (re-exported)
    DG_ACC,
    DG_CODE,
    DG_DIM,
    DG_INIS,
    DG_NIS,
    DG_NREJ,
    DG_SIZE,
    DG_SY,
    DG_Y,
    I_ISIZE,
    I_NB,
    I_NFUSED,
    I_NL,
    I_NLOG,
    I_NOLD,
    I_NREJ,
    I_NREPLAY,
    I_NSNAP,
    K_AHRS,
    K_DEPTH,
    K_DVL,
    K_GPS,
    K_IMU,
    K_USBL,
    KIND_CODE,
    MV,
    NE,
    NX,
    P_DELAY,
    P_G,
    P_RMI,
    P_SBA,
    P_SBG,
    P_SBPSI,
    P_SF,
    P_SG,
    P_SIZE,
    P_TA,
    P_TG,
    P_TPSI,
    S_BEAM,
    S_GATE,
    S_KIND,
    S_N0,
    S_N1,
    S_N2,
    S_POS,
    S_RM,
    S_SIZE,
    S_TX,
    _bias_q,
    _fuse_logged,
    _passive_rhs,
    _qexp,
    _qmul,
    _rexp,
    _sandwich,
    _skew,
    _wrap,
    ekf_estimate,
    ekf_fuse,
    ekf_imu,
    ekf_measure,
    ekf_model,
    ekf_propagate,
    passive_step,
    restoring,
)
from uvdp_mj.navigation.kinds import KIND, innovation_columns
from uvdp_mj.navigation.layout import Regions
from uvdp_mj.navigation.loopkernels import (
    H_FOBS,
    H_FSP,
    H_HAS_DEPTH,
    H_IOBS,
    H_NS,
    H_SIZE,
    PI_SIZE,
    PS_B,
    PS_DL,
    PS_K2,
    PS_K3,
    PS_K4,
    PS_KV,
    PS_MAXSTEP,
    PS_MINV,
    PS_RB,
    PS_RG,
    PS_SIZE,
    PS_T,
    PS_TB,
    PS_W,
    PS_Z,
    _passive_predict,
    _passive_update,
)
from uvdp_mj.navigation.sensors import spec_row
from uvdp_mj.navigation.spec import SP_SIZE, rot_zyx
from uvdp_mj.physics.kinematics import rotation_from_quat

G0 = 9.81


# ==================================================================================================
# chi-square quantile (no scipy at run time)
# ==================================================================================================
def _gammainc_lower(a: float, x: float) -> float:
    """Regularised lower incomplete gamma P(a, x) (series / continued fraction; Numerical Recipes §6.2)."""
    if x <= 0.0:
        return 0.0
    gln = math.lgamma(a)
    if x < a + 1.0:
        s = term = 1.0 / a
        ap = a
        for _ in range(500):
            ap += 1.0
            term *= x / ap
            s += term
            if abs(term) < abs(s) * 1e-16:
                break
        return s * math.exp(-x + a * math.log(x) - gln)
    b = x + 1.0 - a
    c = 1e300
    d = 1.0 / b
    h = d
    for i in range(1, 500):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1.0 / d
        de = d * c
        h *= de
        if abs(de - 1.0) < 1e-16:
            break
    return 1.0 - math.exp(-x + a * math.log(x) - gln) * h


def chi2_quantile(p: float, dof: int) -> float:
    """x with P(χ²_dof ≤ x) = p (bisection on the regularised gamma; |error| < 1e-10)."""
    lo, hi = 0.0, max(10.0, dof + 40.0 * math.sqrt(2.0 * dof))
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _gammainc_lower(0.5 * dof, 0.5 * mid) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# ==================================================================================================
# tables from the specifications
# ==================================================================================================
def sensor_table(sensors, gate_probability: float = 0.999) -> np.ndarray:
    """(n_sensors, S_SIZE) float table of the sensors' mounting, noise and gate thresholds."""
    T = np.zeros((len(sensors), S_SIZE))
    for i, s in enumerate(sensors):
        k = KIND[s.kind]
        m = k.innovation_dim or k.dim  # χ²_m of its innovation (the IMU, never fused: its 6)
        T[i, S_KIND] = k.code
        T[i, S_POS : S_POS + 3] = s.position
        T[i, S_RM : S_RM + 9] = s.R_m.ravel()
        nz = np.zeros(3)
        nz[: s.noise.size] = s.noise
        T[i, S_N0 : S_N0 + 3] = nz
        T[i, S_BEAM] = getattr(s, "beam_angle", 0.0)
        T[i, S_GATE] = chi2_quantile(gate_probability, m) if gate_probability < 1 else np.inf
        if s.kind == "usbl":
            T[i, S_TX : S_TX + 3] = s.transceiver
    return T


def _imu_of(sensors):
    idx = [i for i, s in enumerate(sensors) if s.kind == "imu"]
    return idx[0] if idx else None


def ekf_params(sensors, params: dict) -> np.ndarray:
    """The EKF's parameter vector from the IMU's specification (and the AHRS heading-bias process)."""
    prm = np.zeros(P_SIZE)
    prm[P_G] = params.get("g", G0)
    i = _imu_of(sensors)
    if i is None:
        raise ValueError("navigation.observer: the ekf needs an imu in [[navigation.sensors]]")
    imu = sensors[i]
    prm[P_SF] = imu.noise[0]
    prm[P_SG] = imu.noise[1]
    b = imu.bias
    if b.model != "none":
        prm[P_SBA : P_SBA + 3] = b.sigma[:3]
        prm[P_SBG : P_SBG + 3] = b.sigma[3:]
    prm[P_TA] = prm[P_TG] = b.tau
    prm[P_TPSI] = math.inf
    for s in sensors:
        if s.kind == "ahrs" and s.bias.model != "none":
            prm[P_SBPSI] = s.bias.sigma[2]
            prm[P_TPSI] = s.bias.tau
    prm[P_RMI : P_RMI + 9] = imu.R_m.ravel()
    prm[P_DELAY] = {"replay": 1.0, "ignore": 0.0}[params.get("delay", "replay")]
    return prm


def ekf_initial_cov(sensors, params: dict) -> np.ndarray:
    """P₀: ``initial_std`` (9: position m, velocity m/s, attitude rad; default [1, 1, 1, 0.1 ×3,
    2° ×3]) and the biases from their specification (constant² + stationary σ² for Gauss–Markov; for
    a random walk its σ² · 1 s)."""
    sd = np.asarray(
        params.get("initial_std", [1.0] * 3 + [0.1] * 3 + [math.radians(2.0)] * 3), float
    )
    P0 = np.zeros((NE, NE))
    P0[:9, :9] = np.diag(sd**2)
    i = _imu_of(sensors)
    imu = sensors[i]
    b = imu.bias

    def var(bias, k):
        v = bias.constant[k] ** 2
        if bias.model == "gauss_markov":
            v += bias.sigma[k] ** 2
        elif bias.model == "random_walk":
            v += bias.sigma[k] ** 2 * 1.0
        return v

    for k in range(3):
        P0[9 + k, 9 + k] = var(b, k)
        P0[12 + k, 12 + k] = var(b, 3 + k)
    for s in sensors:
        if s.kind == "ahrs":
            P0[15, 15] = var(s.bias, 2)
    return P0


def _nominal_from(eta, nu):
    x = np.zeros(NX)
    R = rot_zyx(*eta[3:6])
    x[:3] = eta[:3]
    x[3:6] = R @ nu[:3]
    from uvdp_mj.physics.kinematics import quat_from_euler

    x[6:10] = quat_from_euler(*eta[3:6])
    return x


def _inject(x, dx):
    x = x.copy()
    x[:6] += dx[:6]
    x[6:10] = _qmul(x[6:10], _qexp(dx[6:9]))
    x[10:17] += dx[9:16]
    return x


# ==================================================================================================
# Observer classes
# ==================================================================================================
class Observer:
    """Base of the plug-in protocol (reset / predict / update / estimate)."""

    name = "observer"

    def reset(self, vehicle, sensors, params=None, rng=None):
        raise NotImplementedError

    def predict(self, t, tau=None):
        pass

    def update(self, sensor_index, measurement):
        raise NotImplementedError

    def estimate(self):
        raise NotImplementedError


class TruthObserver(Observer):
    """Today's behaviour: the estimate is whatever the caller sets (``set_truth``); std 0."""

    name = "truth"

    def reset(self, vehicle, sensors, params=None, rng=None):
        self.eta = np.zeros(6)
        self.nu = np.zeros(6)

    def set_truth(self, eta, nu):
        self.eta, self.nu = np.asarray(eta, float), np.asarray(nu, float)

    def update(self, sensor_index, measurement):
        pass

    def estimate(self):
        return self.eta.copy(), self.nu.copy(), np.zeros(12)


def _pad(value, valid):
    v = np.zeros(MV)
    b = np.zeros(MV, dtype=np.bool_)
    value = np.asarray(value, float)
    valid = np.asarray(valid, bool)
    v[: value.size] = np.where(valid, value, 0.0)
    b[: valid.size] = valid
    return v, b


class EKF(Observer):
    """Error-state Kalman filter (module docstring), compiled kernels on flat arrays.

    params: ``initial_eta``, ``initial_nu`` (6, SI), ``initial_std`` (9), ``perturb_initial``
    (bool: draw the initial state from N(x₀, P₀) with the rng — for consistency studies),
    ``gate_probability`` (0.999; 1 disables the gate), ``delay`` (replay | ignore),
    ``buffer_window`` (s; default the largest sensor latency + 2·2000 m/c + 0.5 s).
    """

    name = "ekf"

    def reset(self, vehicle, sensors, params=None, rng=None):
        params = dict(params or {})
        self.sensors = tuple(sensors)
        self.imu_index = _imu_of(self.sensors)
        self.prm = ekf_params(self.sensors, params)
        self.sens = sensor_table(self.sensors, params.get("gate_probability", 0.999))
        P0 = ekf_initial_cov(self.sensors, params)
        x0 = _nominal_from(
            np.asarray(params.get("initial_eta", np.zeros(6)), float),
            np.asarray(params.get("initial_nu", np.zeros(6)), float),
        )
        if params.get("perturb_initial", False):
            rng = rng if rng is not None else np.random.default_rng(0)
            L = np.linalg.cholesky(P0 + 1e-30 * np.eye(NE))
            x0 = _inject(x0, L @ rng.standard_normal(NE))
        self.x = x0
        self.P = P0.copy()
        rate = max(s.rate for s in self.sensors if s.kind == "imu")
        lat = max([s.latency for s in self.sensors] + [0.0])
        usbl = [s for s in self.sensors if s.kind == "usbl"]
        acoustic = max([2.0 * 2000.0 / s.sound_speed for s in usbl] + [0.0])
        window = params.get("buffer_window", lat + acoustic + 0.5)
        nb = int(math.ceil(window * rate)) + 2
        nl = (
            2 * int(sum(math.ceil(s.rate * window) + 4 for s in self.sensors if s.kind != "imu"))
            + 8
        )
        self.bx = np.zeros((nb, NX))
        self.bP = np.zeros((nb, NE, NE))
        self.bt = np.zeros(nb)
        self.bu = np.zeros((nb, 6))
        self.ist = np.zeros(I_ISIZE, dtype=np.int64)
        self.ist[I_NB] = nb
        self.ist[I_NL] = nl
        self.lt = np.zeros(nl)
        self.lsnap = np.zeros(nl, dtype=np.int64)
        self.ls = np.zeros(nl, dtype=np.int64)
        self.lval = np.zeros((nl, MV))
        self.lvld = np.zeros((nl, MV), dtype=np.bool_)
        self.diag = np.zeros((len(self.sensors), DG_SIZE))  # kernels.DG_*
        self.u = np.zeros(6)
        self.u[2] = -self.prm[P_G]
        self._eta = np.zeros(6)
        self._nu = np.zeros(6)
        self._std = np.zeros(12)
        return self

    def update(self, sensor_index, measurement):
        tv, value, valid = measurement
        if sensor_index == self.imu_index:
            valid = np.asarray(valid, bool)
            if not valid.all():
                return -1
            u = np.asarray(value, float).copy()
            ekf_imu(
                float(tv), u, self.x, self.P, self.prm, self.bx, self.bP, self.bt, self.bu, self.ist
            )
            self.u = u
            return 1
        if self.sensors[sensor_index].kind == "imu":
            return -1
        v, b = _pad(value, valid)
        return ekf_measure(
            sensor_index, float(tv), v, b, self.x, self.P, self.prm, self.sens, self.diag,
            self.bx, self.bP, self.bt, self.bu, self.ist, self.lt, self.lsnap, self.ls, self.lval,
            self.lvld,
        )  # fmt: skip

    def innovation(self, sensor_index):
        """(code, y, σ_y, NIS) of sensor ``sensor_index``'s latest measurement as ``update``
        processed it (kernels.DG_*: code 1 fused, 0 gated out, −1 nothing to fuse, −2 too old;
        y = z − h(x̂⁻) at its time of validity, σ_y = √diag S, both of its dimension m)."""
        d = self.diag[sensor_index]
        m = int(d[DG_DIM])
        return int(d[DG_CODE]), d[DG_Y : DG_Y + m].copy(), d[DG_SY : DG_SY + m].copy(), d[DG_INIS]

    def estimate(self):
        ekf_estimate(self.x, self.P, self.u, self.prm, self._eta, self._nu, self._std)
        return self._eta.copy(), self._nu.copy(), self._std.copy()

    def error_state(self, eta, nu):
        """(δx₉, P₉) of the truth (η, ν) against the estimate: [δp, δv (NED), δθ (local)]."""
        R_true = rot_zyx(*eta[3:6])
        R_hat = np.asarray(rotation_from_quat(self.x[6:10]))
        dR = R_hat.T @ R_true
        ang = math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(dR) - 1.0))))
        w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        dth = w * (0.5 if ang < 1e-8 else ang / (2.0 * math.sin(ang)))
        e = np.concatenate([eta[:3] - self.x[:3], R_true @ nu[:3] - self.x[3:6], dth])
        return e, self.P[:9, :9].copy()


# ----------------------------------------------------------------------------------------------------
def passive_gains(vehicle, sensors, params=None):
    """(K2, K4, K3, Kv, Ω) by the gain rule of the module docstring."""
    params = params or {}
    M = vehicle.M_RB + vehicle.M_A
    Dl = np.diag(vehicle.D_l)
    wmax = np.broadcast_to(
        np.asarray(params.get("bandwidth_max", [0.1, 0.1, 1.0, 1.0, 1.0, 1.0]), float), (6,)
    )
    rates = [[] for _ in range(6)]
    vrates = [[] for _ in range(6)]
    for s in sensors:  # the DOFs of η and ν each kind measures (kinds.SensorKind)
        for i in KIND[s.kind].pose_dofs:
            rates[i].append(s.rate)
        for i in KIND[s.kind].velocity_dofs:
            vrates[i].append(s.rate)
    om = np.array(
        [min(2 * np.pi * max(r) / 10.0, wmax[i]) if r else 0.0 for i, r in enumerate(rates)]
    )
    if "omega" in params:
        om = np.broadcast_to(np.asarray(params["omega"], float), (6,)).copy()
    if np.any(om <= 0):
        missing = [i for i in range(6) if om[i] <= 0]
        raise ValueError(f"navigation.observer: passive needs a pose measurement of DOF {missing}")
    omv = np.array([om[i] if r else 0.0 for i, r in enumerate(vrates)])
    if "omega_velocity" in params:
        omv = np.broadcast_to(np.asarray(params["omega_velocity"], float), (6,)).copy()
        omv[[not r for r in vrates]] = 0.0  # only where a velocity is measured
    Kv = 3.0 * M @ np.diag(omv)
    Om = np.diag(om)
    Dk = Dl + Kv
    Gl = restoring_jacobian(vehicle)
    K2 = 6.0 * Om - np.linalg.solve(M, Dk)
    K4 = 11.0 * M @ Om @ Om - Dk @ K2 - Gl
    K3 = 6.0 * M @ Om @ Om @ Om
    return K2, K4, K3, Kv, om


def restoring_jacobian(vehicle, eta0=None, h=1e-6):
    """G = ∂g/∂η at η₀ (0 by default), central differences."""
    eta0 = np.zeros(6) if eta0 is None else eta0
    G = np.zeros((6, 6))
    for j in range(6):
        e1, e2 = eta0.copy(), eta0.copy()
        e1[j] += h
        e2[j] -= h
        g1, g2 = np.empty(6), np.empty(6)
        restoring(e1, vehicle.weight, vehicle.buoyancy, vehicle.r_g, vehicle.r_b, g1)
        restoring(e2, vehicle.weight, vehicle.buoyancy, vehicle.r_g, vehicle.r_b, g2)
        G[:, j] = (g1 - g2) / (2 * h)
    return G


class Passive(Observer):
    """Fossen & Strand's passive observer, 6 DOF (module docstring): the loop's kernels
    (``loopkernels._passive_predict`` / ``_passive_update``) on a block of the loop's layout
    (``passive_block``). params: ``initial_eta``, ``initial_nu`` (6), ``omega`` (6, rad/s:
    overrides the rule), ``omega_velocity``, ``bandwidth_max`` (rad/s), ``bias_time_constant``
    T_b (s), ``max_step`` (s, RK4 sub-step)."""

    name = "passive"

    def reset(self, vehicle, sensors, params=None, rng=None):
        params = dict(params or {})
        self.sensors = tuple(sensors)
        self.vehicle = vehicle
        self.K2, self.K4, self.K3, self.Kv, self.omega = passive_gains(vehicle, sensors, params)
        self.M_inv = np.linalg.inv(vehicle.M_RB + vehicle.M_A)
        self.Tb = float(params.get("bias_time_constant", 1000.0))
        self.max_step = float(params.get("max_step", 0.01))
        z0 = np.zeros(18)
        z0[:6] = np.asarray(params.get("initial_eta", np.zeros(6)), float)
        z0[6:12] = np.asarray(params.get("initial_nu", np.zeros(6)), float)
        self.floats = passive_floats(self, vehicle, z0)
        # the observer alone on the loop's layout: the sensors' spec rows, its floats, integers
        ns = len(self.sensors)
        reg = Regions()
        fsp, fobs = reg.add("sp", ns * SP_SIZE), reg.add("obs", PS_SIZE)
        self.nf = np.zeros(reg.size)
        self.ni = np.zeros(H_SIZE + PI_SIZE, dtype=np.int64)
        for i, sen in enumerate(self.sensors):
            self.nf[fsp + i * SP_SIZE : fsp + (i + 1) * SP_SIZE] = spec_row(sen)
        self.nf[fobs : fobs + PS_SIZE] = self.floats
        self.ni[H_NS], self.ni[H_FSP], self.ni[H_FOBS], self.ni[H_IOBS] = ns, fsp, fobs, H_SIZE
        self.ni[H_HAS_DEPTH] = has_depth(self.sensors)
        self._val = np.zeros(MV)
        self._vld = np.zeros(MV, dtype=np.int64)
        return self

    @property
    def z(self) -> np.ndarray:
        """The state [η̂, ν̂, b̂] (18; a view: writing it sets the state)."""
        o = int(self.ni[H_FOBS]) + PS_Z
        return self.nf[o : o + 18]

    def predict(self, t, tau=None):
        tau = np.zeros(6) if tau is None else np.ascontiguousarray(tau, dtype=float)
        _passive_predict(float(t), tau, self.nf, self.ni)

    def update(self, sensor_index, measurement):
        tv, value, valid = measurement
        value = np.asarray(value, float)
        valid = np.asarray(valid, bool)
        self._val[:] = 0.0
        self._vld[:] = 0
        self._val[: value.size] = np.where(valid, value, 0.0)
        self._vld[: valid.size] = valid
        _passive_update(sensor_index, self._val, self._vld, self.nf, self.ni)

    def estimate(self):
        z = self.z
        return z[:6].copy(), z[6:12].copy(), np.full(12, np.nan)


def has_depth(sensors) -> int:
    """1 when a depth sensor is present (the passive observer then takes z from it, not the USBL)."""
    return int(any(s.kind == "depth" for s in sensors))


def passive_floats(pas, vehicle, z0) -> np.ndarray:
    """The passive observer's float block (``loopkernels.PS_*``) from its gains and the nominal
    vehicle: state z0, no time yet (NaN: the first predict only sets it), M⁻¹, D_l, K₂, K₄, K₃,
    K_v, T_b, W, B, r_g, r_b, the RK4 sub-step."""
    z = np.zeros(PS_SIZE)
    z[PS_Z : PS_Z + 18] = z0
    z[PS_T] = np.nan
    for off, arr in (
        (PS_MINV, pas.M_inv), (PS_DL, vehicle.D_l), (PS_K2, pas.K2), (PS_K4, pas.K4),
        (PS_K3, pas.K3), (PS_KV, pas.Kv), (PS_RG, vehicle.r_g), (PS_RB, vehicle.r_b),
    ):  # fmt: skip
        a = np.ravel(np.asarray(arr, float))
        z[off : off + a.size] = a
    z[PS_TB] = pas.Tb
    z[PS_W] = float(vehicle.weight)
    z[PS_B] = float(vehicle.buoyancy)
    z[PS_MAXSTEP] = pas.max_step
    return z


#: name → the compiled observer (``engine="numba"``); ``engine="python"`` takes the independent
#: NumPy oracle of the same name from ``reference`` (tests only)
OBSERVERS = {"ekf": EKF, "passive": Passive, "truth": TruthObserver}


def make_observer(name: str, engine: str = "numba") -> Observer:
    """An observer by name (``ekf`` | ``passive`` | ``truth``); engine ``numba`` or ``python``."""
    if name not in OBSERVERS:
        raise ValueError(
            f"navigation.observer: unknown observer {name!r} (one of {', '.join(OBSERVERS)})"
        )
    if engine == "numba" or name == "truth":
        return OBSERVERS[name]()
    from uvdp_mj.navigation import reference

    return {"ekf": reference.EKFReference, "passive": reference.PassiveReference}[name]()


# ==================================================================================================
# Offline replay
# ==================================================================================================
def inverse_dynamics(vehicle, eta, nu, nu_dot):
    """τ = M ν̇ + D_l ν + g(η) of the nominal low-speed model (the passive observer's plant)."""
    M = vehicle.M_RB + vehicle.M_A
    tau = nu_dot @ M.T + nu * vehicle.D_l
    g = np.empty(6)
    for k in range(len(eta)):
        restoring(eta[k], vehicle.weight, vehicle.buoyancy, vehicle.r_g, vehicle.r_b, g)
        tau[k] += g
    return tau


def run_observer(
    truth_t, eta, nu, nu_dot, sensors, observer="ekf", seed=0, *, seabed=None, vehicle=None,
    params=None, tau=None, engine="numba", measurements=None, record_every=None, nees=False,
    causal=False, rng_observer=None,
):  # fmt: skip
    """Replay an observer on a recorded true trajectory (offline, before closed-loop wiring).

    Measurements are generated from the truth with ``numpy.random.default_rng(seed)`` (or passed
    in ``measurements``), then fed in t_avail order (at equal t_avail: sensor order); the passive
    observer is predicted to each t_avail with τ (given, N × 6, or the nominal inverse dynamics).
    The estimate is sampled after the events of each recorded truth instant (every
    ``record_every`` physics rows; default: the IMU period or 10 ms). Returns a dict: t, eta_hat,
    nu_hat, estimate_std (n × 12), error (η̂ − η, angles wrapped; ν̂ − ν), rms_position (m, 3-D),
    measurements, innovations (per sensor, ``loopstate.innovation_columns``: the EKF's innovation,
    its 1σ, NIS and gate code of each sample; NaN / −3 for other observers), and with
    ``nees=True`` the 9-state NEES per recorded instant (ekf only).

    ``causal=True``: the closed loop's order (``loopstate``): at a record instant t_k only the
    samples taken at physics rows < k are deliverable (a zero-latency sample at t_k waits for the
    next instant); among them those with t_avail ≤ t_k, in (t_avail, sensor, sample) order.
    ``rng_observer``: the Generator handed to the observer's reset (default: the measurement
    generator after the draws).
    """
    from uvdp_mj.navigation.sensors import generate

    rng = np.random.default_rng(seed)
    if measurements is None:
        measurements = generate(sensors, truth_t, eta, nu, nu_dot, rng, seabed)
    params = dict(params or {})
    params.setdefault("initial_eta", eta[0])
    params.setdefault("initial_nu", nu[0])
    obs = make_observer(observer, engine)
    obs.reset(vehicle, sensors, params, rng if rng_observer is None else rng_observer)
    if observer == "passive" and tau is None:
        tau = inverse_dynamics(vehicle, eta, nu, nu_dot)
    h = float(truth_t[1] - truth_t[0])
    if record_every is None:
        imu = [s for s in sensors if s.kind == "imu"]
        period = 1.0 / imu[0].rate if imu else 0.01
        record_every = max(1, int(round(period / h)))
    rec_idx = np.arange(0, len(truth_t), record_every)
    events = []
    for si, m in enumerate(measurements):
        for j in range(len(m.t_valid)):
            events.append((float(m.t_avail[j]), si, j))
    events.sort(key=lambda e: (e[0], e[1], e[2]))
    pending: list = []  # causal: the events of samples taken before the record instant

    def _row(ev):
        return int(measurements[ev[1]].extra["truth_index"][ev[2]])

    # the innovation columns of every table (kinds.innovation_columns' layout), filled as the EKF
    # processes each sample
    innovations = [innovation_columns(s.kind, len(m.t_valid), np.zeros((0, 1)))
                   for s, m in zip(sensors, measurements, strict=True)]  # fmt: skip
    by_row = sorted(events, key=_row) if causal else []
    br = 0
    out_eta = np.zeros((len(rec_idx), 6))
    out_nu = np.zeros((len(rec_idx), 6))
    out_std = np.zeros((len(rec_idx), 12))
    out_nees = np.full(len(rec_idx), np.nan)
    e = 0
    psi_prev = float(eta[0, 5])
    for r, k in enumerate(rec_idx):
        tk = float(truth_t[k])
        if causal:
            while br < len(by_row) and _row(by_row[br]) < k:
                pending.append(by_row[br])
                br += 1
            due = sorted(ev for ev in pending if ev[0] <= tk + 1e-9)
            pending = [ev for ev in pending if ev[0] > tk + 1e-9]
        else:
            due = []
            while e < len(events) and events[e][0] <= tk + 1e-9:
                due.append(events[e])
                e += 1
        for ta, si, j in due:
            m = measurements[si]
            if observer == "passive":
                obs.predict(ta, tau[min(int(round((ta - truth_t[0]) / h)), len(truth_t) - 1)])
            obs.update(si, (m.t_valid[j], m.value[j], m.valid[j]))
            if observer == "ekf" and sensors[si].kind != "imu":
                code, y, sy, nis = obs.innovation(si)
                inn = innovations[si]
                inn["innovation"][j, : len(y)] = y
                inn["innovation_std"][j, : len(sy)] = sy
                inn["nis"][j], inn["gate"][j] = nis, code
        if observer == "passive":
            obs.predict(tk, tau[k])
        if observer == "truth":
            obs.set_truth(eta[k], nu[k])
        a, b, c = obs.estimate()
        a = a.copy()
        a[5] = psi_prev + float(_wrap(a[5] - psi_prev))
        psi_prev = a[5]
        out_eta[r], out_nu[r], out_std[r] = a, b, c
        if nees and observer == "ekf":
            err, P9 = obs.error_state(eta[k], nu[k])
            out_nees[r] = float(err @ np.linalg.solve(P9, err))
    err_eta = out_eta - eta[rec_idx]
    err_eta[:, 3:] = (err_eta[:, 3:] + np.pi) % (2 * np.pi) - np.pi
    err_nu = out_nu - nu[rec_idx]
    return {
        "t": truth_t[rec_idx],
        "eta_hat": out_eta,
        "nu_hat": out_nu,
        "estimate_std": out_std,
        "error_eta": err_eta,
        "error_nu": err_nu,
        "nees": out_nees,
        "measurements": measurements,
        "innovations": innovations,
        "observer": obs,
    }
