"""Observers: Fossen & Strand's passive observer (6-DOF ROV) and an error-state Kalman filter.

Interface (both)::

    obs = make_observer("ekf" | "passive", engine="numba" | "python")
    obs.reset(vehicle, sensors, params, rng)     # VehicleDescription, SensorSpec tuple, dict, Generator
    obs.predict(t, tau)                           # advance to t (passive: integrates with τ; ekf: no-op)
    obs.update(sensor_index, (t_valid, value, valid))   # one measurement row, in t_avail order
    eta_hat, nu_hat, std12 = obs.estimate()

``engine="numba"`` runs the compiled kernels (flat arrays: what the closed loop will call);
``engine="python"`` is the independent NumPy reference (different data structures: rotation
matrices instead of quaternions, Python lists for the delay buffer), held equal to 1e-12 in
tests/test_nav_observers.py.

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
from uvdp_mj.navigation.sensors import (
    KINDS,
    janus_directions,
    rot_zyx,
)
from uvdp_mj.physics.kinematics import euler_from_rotation, rotation_from_quat, tzyx

G0 = 9.81
assert set(KIND_CODE) == set(KINDS)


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
    dims = {K_USBL: 3, K_DVL: 3, K_DEPTH: 1, K_AHRS: 3, K_IMU: 6, K_GPS: 2}
    for i, s in enumerate(sensors):
        code = KIND_CODE[s.kind]
        T[i, S_KIND] = code
        T[i, S_POS : S_POS + 3] = s.position
        T[i, S_RM : S_RM + 9] = s.R_m.ravel()
        nz = np.zeros(3)
        nz[: s.noise.size] = s.noise
        T[i, S_N0 : S_N0 + 3] = nz
        T[i, S_BEAM] = getattr(s, "beam_angle", 0.0)
        T[i, S_GATE] = (
            chi2_quantile(gate_probability, dims[code]) if gate_probability < 1 else np.inf
        )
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


class EKFReference(EKF):
    """The EKF in plain NumPy (rotation matrix, Python lists for the buffer): the reference the
    kernel is held equal to. Same parameters and tables as ``EKF``."""

    def reset(self, vehicle, sensors, params=None, rng=None):
        super().reset(vehicle, sensors, params, rng)
        from uvdp_mj.physics.kinematics import rotation_from_quat as rq

        self.p = self.x[:3].copy()
        self.v = self.x[3:6].copy()
        self.R = np.asarray(rq.py_func(self.x[6:10]))
        self.ba = self.x[10:13].copy()
        self.bg = self.x[13:16].copy()
        self.bpsi = float(self.x[16])
        self.snaps = []  # list of dicts: t, state, P, u, meas (list of (s, value, valid))
        self.window = self.ist[I_NB]
        self.n_replays = 0
        return self

    # -- state packing --
    def _state(self):
        return (
            self.p.copy(),
            self.v.copy(),
            self.R.copy(),
            self.ba.copy(),
            self.bg.copy(),
            self.bpsi,
        )

    def _set(self, st):
        self.p, self.v, self.R, self.ba, self.bg, self.bpsi = (
            st[0].copy(), st[1].copy(), st[2].copy(), st[3].copy(), st[4].copy(), st[5],
        )  # fmt: skip

    @staticmethod
    def _S(a):
        return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

    def _Exp(self, th):
        n = np.linalg.norm(th)
        K = self._S(th)
        if n < 1e-12:
            return np.eye(3) + K
        return np.eye(3) + np.sin(n) / n * K + (1 - np.cos(n)) / n**2 * (K @ K)

    def _prop(self, u, dt):
        prm = self.prm
        Rmi = prm[P_RMI : P_RMI + 9].copy().reshape(3, 3)
        f = Rmi @ u[:3] - self.ba
        w = Rmi @ u[3:] - self.bg
        R = self.R
        a = R @ f + np.array([0.0, 0.0, prm[P_G]])
        self.p = self.p + self.v * dt + 0.5 * a * dt * dt
        self.v = self.v + a * dt
        E = self._Exp(w * dt)
        self.R = R @ E
        Z, I3 = np.zeros((3, 3)), np.eye(3)

        def bq(sig, tau):
            if np.isinf(tau):
                return sig**2 * dt, 1.0
            e = np.exp(-dt / tau)
            return sig**2 * (1 - e * e), e

        qa, ea = zip(*[bq(prm[P_SBA + i], prm[P_TA]) for i in range(3)], strict=True)
        qg, eg = zip(*[bq(prm[P_SBG + i], prm[P_TG]) for i in range(3)], strict=True)
        qp, ep = bq(prm[P_SBPSI], prm[P_TPSI])
        RS = R @ self._S(f)
        F = np.block(
            [
                [I3, I3 * dt, -0.5 * RS * dt**2, -0.5 * R * dt**2, Z, np.zeros((3, 1))],
                [Z, I3, -RS * dt, -R * dt, Z, np.zeros((3, 1))],
                [Z, Z, self._Exp(w * dt).T, Z, -I3 * dt, np.zeros((3, 1))],
                [Z, Z, Z, np.diag(ea), Z, np.zeros((3, 1))],
                [Z, Z, Z, Z, np.diag(eg), np.zeros((3, 1))],
                [np.zeros((1, 15)), np.array([[ep]])],
            ]
        )
        sf2, sg2 = prm[P_SF] ** 2, prm[P_SG] ** 2
        Gn = np.vstack([-0.5 * dt * dt * I3, -dt * I3])  # position/velocity from the accel noise
        Q = np.zeros((NE, NE))
        Q[:6, :6] = Gn @ Gn.T * sf2
        Q[6:9, 6:9] = I3 * dt * dt * sg2
        Q[9:12, 9:12] = np.diag(qa)
        Q[12:15, 12:15] = np.diag(qg)
        Q[15, 15] = qp
        self.ba = self.ba * np.array(ea)
        self.bg = self.bg * np.array(eg)
        self.bpsi = self.bpsi * ep
        Pn = F @ self.P @ F.T + Q
        self.P = 0.5 * (Pn + Pn.T)

    def _model(self, s, value, valid, u):
        k = int(self.sens[s, S_KIND])
        sn = self.sensors[s]
        R = self.R
        r = sn.position
        Rm = sn.R_m
        wrap = lambda a: a - 2 * np.pi * np.ceil((a - np.pi) / (2 * np.pi))  # noqa: E731
        if k in (K_USBL, K_GPS, K_DEPTH):
            if not valid[0]:
                return None
            rows = {K_USBL: [0, 1, 2], K_GPS: [0, 1], K_DEPTH: [2]}[k]
            h_full = self.p + R @ r
            Hfull = np.hstack([np.eye(3), np.zeros((3, 3)), -R @ self._S(r), np.zeros((3, 7))])
            if k == K_USBL:
                sig = sn.noise[0] * np.linalg.norm(h_full - sn.transceiver)
            else:
                sig = sn.noise[0]
            m = len(rows)
            return value[:m] - h_full[rows], Hfull[rows], sig**2 * np.eye(m)
        if k == K_AHRS:
            if not valid[0]:
                return None
            Rs = R @ Rm
            th = np.array(euler_from_rotation.py_func(Rs))
            T = np.asarray(tzyx.py_func(th[0], th[1]))
            H = np.zeros((3, NE))
            H[:, 6:9] = T @ Rm.T
            H[2, 15] = 1.0
            y = wrap(value[:3] - th - np.array([0.0, 0.0, self.bpsi]))
            return y, H, np.diag(sn.noise**2)
        if k == K_DVL:
            if not valid[0]:
                return None
            D = janus_directions(sn.beam_angle)[np.asarray(valid[4:8], bool)]
            Rmi = self.prm[P_RMI : P_RMI + 9].reshape(3, 3)
            w = Rmi @ u[3:] - self.bg
            vb = R.T @ self.v
            h = Rm.T @ (vb + np.cross(w, r))
            H = np.zeros((3, NE))
            H[:, 3:6] = Rm.T @ R.T
            H[:, 6:9] = Rm.T @ self._S(vb)
            H[:, 12:15] = Rm.T @ self._S(r)
            sig = sn.noise[0] * np.linalg.norm(vb) + sn.noise[1]
            return value[:3] - h, H, np.linalg.inv(D.T @ D) * sig**2
        return None

    def _fuse(self, s, value, valid, u):
        mod = self._model(s, value, valid, u)
        if mod is None:
            self.diag[s, DG_DIM] = 0
            self.diag[s, DG_INIS:] = np.nan
            return -1
        y, H, Rn = mod
        S = H @ self.P @ H.T + Rn
        nis = float(y @ np.linalg.solve(S, y))
        m = len(y)
        d = self.diag[s]
        d[DG_NIS] = nis
        d[DG_DIM], d[DG_INIS] = m, nis
        d[DG_Y : DG_Y + MV] = np.nan
        d[DG_SY : DG_SY + MV] = np.nan
        d[DG_Y : DG_Y + m] = y
        d[DG_SY : DG_SY + m] = np.sqrt(np.maximum(np.diag(S), 0.0))
        if nis > self.sens[s, S_GATE]:
            d[DG_ACC] = 0.0
            d[DG_NREJ] += 1
            return 0
        d[DG_ACC] = 1.0
        K = np.linalg.solve(S, H @ self.P).T  # P Hᵀ S⁻¹ (S, P symmetric)
        dx = K @ y
        A = np.eye(NE) - K @ H
        Pn = A @ self.P @ A.T + K @ Rn @ K.T
        self.p = self.p + dx[:3]
        self.v = self.v + dx[3:6]
        self.R = self.R @ self._Exp(dx[6:9])
        self.ba = self.ba + dx[9:12]
        self.bg = self.bg + dx[12:15]
        self.bpsi = self.bpsi + dx[15]
        Gr = np.eye(NE)
        Gr[6:9, 6:9] -= self._S(0.5 * dx[6:9])
        Pn = Gr @ Pn @ Gr.T
        self.P = 0.5 * (Pn + Pn.T)
        return 1

    def update(self, sensor_index, measurement):
        tv, value, valid = measurement
        tv = float(tv)
        if sensor_index == self.imu_index:
            valid = np.asarray(valid, bool)
            if not valid.all():
                return -1
            u = np.asarray(value, float).copy()
            if self.snaps:
                last = self.snaps[-1]
                self._prop(last["u"], tv - last["t"])
            self.snaps.append(
                {"t": tv, "state": self._state(), "P": self.P.copy(), "u": u, "meas": []}
            )
            if len(self.snaps) > self.window:
                self.snaps.pop(0)
            self.u = u
            return 1
        if self.sensors[sensor_index].kind == "imu":
            return -1
        value, valid = _pad(value, valid)
        code = self._measure(sensor_index, tv, value, valid)
        self.diag[sensor_index, DG_CODE] = code
        return code

    def _measure(self, sensor_index, tv, value, valid):
        if not self.snaps:
            return self._fuse(sensor_index, value, valid, np.zeros(6))
        j = len(self.snaps) - 1
        if self.prm[P_DELAY] > 0.5:
            while j > 0 and self.snaps[j]["t"] > tv + 1e-9:
                j -= 1
            if self.snaps[j]["t"] > tv + 1e-9:
                self.diag[sensor_index, DG_DIM] = 0
                self.diag[sensor_index, DG_INIS:] = np.nan
                return -2
        item = (sensor_index, value, valid)
        if j == len(self.snaps) - 1:
            self.snaps[j]["meas"].append(item)
            return self._fuse(sensor_index, value, valid, self.snaps[j]["u"])
        self.n_replays += 1
        sn = self.snaps[j]
        self._set(sn["state"])
        self.P = sn["P"].copy()
        for m in sn["meas"]:
            self._fuse(m[0], m[1], m[2], sn["u"])
        code = self._fuse(sensor_index, value, valid, sn["u"])
        mine = self.diag[sensor_index, DG_DIM:].copy()  # its innovation, not a re-fuse's
        sn["meas"].append(item)
        for i in range(j + 1, len(self.snaps)):
            prev, cur = self.snaps[i - 1], self.snaps[i]
            self._prop(prev["u"], cur["t"] - prev["t"])
            cur["state"] = self._state()
            cur["P"] = self.P.copy()
            for m in cur["meas"]:
                self._fuse(m[0], m[1], m[2], cur["u"])
        self.diag[sensor_index, DG_DIM:] = mine
        return code

    def estimate(self):
        R = self.R
        th = np.array(euler_from_rotation.py_func(R))
        vb = R.T @ self.v
        Rmi = self.prm[P_RMI : P_RMI + 9].reshape(3, 3)
        w = Rmi @ self.u[3:] - self.bg
        T = np.asarray(tzyx.py_func(th[0], th[1]))
        Gm = np.zeros((12, NE))
        Gm[:3, :3] = np.eye(3)
        Gm[3:6, 6:9] = T
        Gm[6:9, 3:6] = R.T
        Gm[6:9, 6:9] = self._S(vb)
        Gm[9:12, 12:15] = -np.eye(3)
        C = Gm @ self.P @ Gm.T
        var = np.diag(C).copy()
        var[9:] += self.prm[P_SG] ** 2
        return np.concatenate([self.p, th]), np.concatenate([vb, w]), np.sqrt(np.maximum(var, 0.0))

    def error_state(self, eta, nu):
        from uvdp_mj.physics.kinematics import quat_from_euler

        self.x[:3], self.x[3:6] = self.p, self.v
        th = euler_from_rotation.py_func(self.R)
        self.x[6:10] = quat_from_euler.py_func(*th)
        self.P = np.asarray(self.P)
        return super().error_state(eta, nu)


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
    for s in sensors:
        if s.kind in ("usbl",):
            for i in range(3):
                rates[i].append(s.rate)
        elif s.kind == "gps":
            rates[0].append(s.rate)
            rates[1].append(s.rate)
        elif s.kind == "depth":
            rates[2].append(s.rate)
        elif s.kind == "ahrs":
            for i in range(3, 6):
                rates[i].append(s.rate)
        elif s.kind == "dvl":
            for i in range(3):
                vrates[i].append(s.rate)
        elif s.kind == "imu":
            for i in range(3, 6):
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
    """Fossen & Strand's passive observer, 6 DOF (module docstring). params: ``initial_eta``,
    ``initial_nu`` (6), ``omega`` (6, rad/s: overrides the rule), ``omega_velocity``,
    ``bandwidth_max`` (rad/s), ``bias_time_constant`` T_b (s), ``max_step`` (s, RK4 sub-step)."""

    name = "passive"
    python = False

    def reset(self, vehicle, sensors, params=None, rng=None):
        params = dict(params or {})
        self.sensors = tuple(sensors)
        self.vehicle = vehicle
        self.K2, self.K4, self.K3, self.Kv, self.omega = passive_gains(vehicle, sensors, params)
        M = vehicle.M_RB + vehicle.M_A
        self.M_inv = np.linalg.inv(M)
        self.Dl = np.asarray(vehicle.D_l, float).copy()
        self.Tb = float(params.get("bias_time_constant", 1000.0))
        self.max_step = float(params.get("max_step", 0.01))
        self.W, self.B = float(vehicle.weight), float(vehicle.buoyancy)
        self.r_g = np.asarray(vehicle.r_g, float).copy()
        self.r_b = np.asarray(vehicle.r_b, float).copy()
        self.z = np.zeros(18)
        self.z[:6] = np.asarray(params.get("initial_eta", np.zeros(6)), float)
        self.z[6:12] = np.asarray(params.get("initial_nu", np.zeros(6)), float)
        self.y = np.zeros(6)
        self.hy = np.zeros(6, dtype=np.bool_)
        self.vm = np.zeros(6)
        self.hv = np.zeros(6, dtype=np.bool_)
        self.att = np.zeros(3)  # latest AHRS attitude (for lever arms)
        self.t = None
        return self

    def _args(self, tau):
        return (
            tau, self.y, self.hy, self.vm, self.hv, self.M_inv, self.Dl, self.K2, self.K4,
            self.K3, self.Kv, self.Tb, self.W, self.B, self.r_g, self.r_b,
        )  # fmt: skip

    def _step(self, dt, tau):
        passive_step(self.z, dt, *self._args(tau))

    def predict(self, t, tau=None):
        tau = np.zeros(6) if tau is None else np.asarray(tau, float)
        if self.t is None:
            self.t = float(t)
            return
        T = float(t) - self.t
        if T <= 0:
            return
        n = max(1, int(math.ceil(T / self.max_step - 1e-9)))
        for _ in range(n):
            self._step(T / n, tau)
        self.t = float(t)

    def update(self, sensor_index, measurement):
        tv, value, valid = measurement
        s = self.sensors[sensor_index]
        value = np.asarray(value, float)
        valid = np.asarray(valid, bool)
        R = rot_zyx(*(self.att if self.hy[3:].all() else self.z[3:6]))
        if s.kind in ("usbl", "gps", "depth"):
            if not valid[0]:
                return -1
            off = R @ s.position
            if s.kind == "usbl":
                for i in range(3):
                    if (
                        s.kind == "usbl"
                        and not any(o.kind == "depth" for o in self.sensors)
                        or i < 2
                    ):
                        self.y[i] = value[i] - off[i]
                        self.hy[i] = True
            elif s.kind == "gps":
                self.y[:2] = value[:2] - off[:2]
                self.hy[:2] = True
            else:
                self.y[2] = value[0] - off[2]
                self.hy[2] = True
            return 1
        if s.kind == "ahrs":
            if not valid[0]:
                return -1
            Rb = rot_zyx(*value[:3]) @ s.R_m.T
            th = np.array(euler_from_rotation(Rb))
            # continuous heading against the estimate
            th[2] = self.z[5] + float(_wrap(th[2] - self.z[5]))
            self.y[3:] = th
            self.hy[3:] = True
            self.att = th
            return 1
        if s.kind == "dvl":
            if not valid[0]:
                self.hv[:3] = False
                return -1
            w = self.vm[3:] if self.hv[3:].all() else self.z[9:12]
            self.vm[:3] = s.R_m @ value[:3] - np.cross(w, s.position)
            self.hv[:3] = True
            return 1
        if s.kind == "imu":
            if not valid[3]:
                return -1
            self.vm[3:] = s.R_m @ value[3:6]
            self.hv[3:] = True
            return 1
        return -1

    def estimate(self):
        eta = self.z[:6].copy()
        return eta, self.z[6:12].copy(), np.full(12, np.nan)


class PassiveReference(Passive):
    """The passive observer in plain NumPy (the reference the kernel is held equal to)."""

    python = True

    def _rhs(self, z, tau):
        eta, nu, b = z[:6], z[6:12], z[12:]
        J = np.zeros((6, 6))
        J[:3, :3] = rot_zyx(*eta[3:6])
        ph, th = eta[3], eta[4]
        J[3:, 3:] = [
            [1, np.sin(ph) * np.tan(th), np.cos(ph) * np.tan(th)],
            [0, np.cos(ph), -np.sin(ph)],
            [0, np.sin(ph) / np.cos(th), np.cos(ph) / np.cos(th)],
        ]
        yt = np.where(self.hy, self.y - eta, 0.0)
        yt[3:] = np.where(self.hy[3:], (yt[3:] + np.pi) % (2 * np.pi) - np.pi, 0.0)
        zeta = np.linalg.solve(J, yt)
        R = J[:3, :3]
        fg = R.T @ np.array([0, 0, self.W])
        fb = -R.T @ np.array([0, 0, self.B])
        g = -np.concatenate([fg + fb, np.cross(self.r_g, fg) + np.cross(self.r_b, fb)])
        vt = np.where(self.hv, self.vm - nu, 0.0)
        force = -self.Dl * nu - g + tau + J.T @ b + self.K4 @ zeta + self.Kv @ vt
        return np.concatenate(
            [
                J @ nu + J @ self.K2 @ zeta,
                self.M_inv @ force,
                -b / self.Tb + np.linalg.solve(J.T, self.K3 @ zeta),
            ]
        )

    def _step(self, dt, tau):
        z = self.z
        k1 = self._rhs(z, tau)
        k2 = self._rhs(z + 0.5 * dt * k1, tau)
        k3 = self._rhs(z + 0.5 * dt * k2, tau)
        k4 = self._rhs(z + dt * k3, tau)
        self.z = z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


OBSERVERS = {
    "ekf": (EKF, EKFReference),
    "passive": (Passive, PassiveReference),
    "truth": (TruthObserver, TruthObserver),
}


def make_observer(name: str, engine: str = "numba") -> Observer:
    """An observer by name (``ekf`` | ``passive`` | ``truth``); engine ``numba`` or ``python``."""
    if name not in OBSERVERS:
        raise ValueError(
            f"navigation.observer: unknown observer {name!r} (one of {', '.join(OBSERVERS)})"
        )
    return OBSERVERS[name][0 if engine == "numba" else 1]()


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

    # the innovation columns of every table (loopstate.innovation_columns' layout), filled as the
    # EKF processes each sample
    from uvdp_mj.navigation.loopstate import innovation_columns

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
