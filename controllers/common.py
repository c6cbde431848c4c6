"""Helpers shared by the built-in controllers: parameter checks, angle units, error signals (the
Python path and the kernels'), vehicle scales for the preset rules."""

import math

import numpy as np
from numba import njit

from uvdp_mj.physics.kinematics import wrap_angle, wrap_angles


def per_dof(name: str, value, n: int = 6) -> tuple[float, ...]:
    """A scalar or a length-n sequence → a length-n tuple of floats (ValueError names the field)."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size not in (1, n):
        raise ValueError(f"{name}: expected a number or {n} numbers, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return tuple(float(v) for v in np.broadcast_to(arr, (n,)))


def angle_factors(angle_unit: str) -> np.ndarray:
    """Per-DOF factor SI → controller units: 1 for positions, 180/π for attitudes in degrees."""
    c = 180.0 / math.pi if angle_unit == "deg" else 1.0
    return np.array([1.0, 1.0, 1.0, c, c, c])


def error_signals(obs, unit: np.ndarray, lam: float):
    """e = y_ref − y (angles wrapped), ė = ẏ_ref − η̇, z = ė + λe (eq. 7), in controller units."""
    e = obs.y_ref - obs.eta
    e[3:] = wrap_angles(e[3:])
    e = unit * e
    e_dot = unit * (obs.y_ref_dot - obs.eta_dot)
    return e, e_dot, e_dot + lam * e


@njit(cache=True)
def dof_error(obs, i, angle_factor):
    """(e_i, ė_i) of DOF i in controller units from the flat observation (uvdp_mj.control.controller OBS_*).

    e = y_ref − y (attitudes wrapped to (−π, π]), ė = ẏ_ref − η̇; attitudes (i ≥ 3) are multiplied
    by angle_factor (180/π when the controller works in degrees).
    """
    f = 1.0 if i < 3 else angle_factor
    e = obs[18 + i] - obs[i]
    if i >= 3:
        e = wrap_angle(e)
    return f * e, f * (obs[24 + i] - obs[6 + i])


def check_frame_and_unit(frame: str, angle_unit: str) -> None:
    """The two options every built-in η-space controller has (Params.__post_init__)."""
    if frame not in ("earth", "body"):
        raise ValueError(f"frame: must be 'earth' or 'body', got {frame!r}")
    if angle_unit not in ("deg", "rad"):
        raise ValueError(f"angle_unit: must be 'deg' or 'rad', got {angle_unit!r}")


def vehicle_scales(vehicle):
    """Per-DOF scales of a vehicle description, for presets whose gains follow the vehicle.

    Returns (mass, capacity, thrust):

    * mass (6): the diagonal of M_RB + M_A (kg, kg·m²), the inertia each DOF's loop moves;
    * capacity (6): the largest |τ_i| (N, N·m) the minimum-norm allocation TAM⁺ delivers for a
      wrench on DOF i alone within every thruster's limits, the smaller of the two signs;
    * thrust (n): each thruster's smaller limit, min(max_thrust, −min_thrust) (N).
    """
    import numpy as np

    tam = np.asarray(vehicle.tam, float)
    lo = np.array([t.min_thrust for t in vehicle.thrusters], float)
    hi = np.array([t.max_thrust for t in vehicle.thrusters], float)
    # an under-actuated vehicle: the actuated DOFs' capacities from the allocation the loop
    # uses (the passive rows of the TAM dropped, allocation.effective_tam); a passive DOF's from
    # the whole TAM (finite, and unused: the presets put no gain on it)
    act = actuated_mask(vehicle)
    pinv_act = np.linalg.pinv(tam * act[:, None].astype(float))
    pinv_all = np.linalg.pinv(tam)
    capacity = np.empty(6)
    for i in range(6):
        col = (pinv_act if act[i] else pinv_all)[:, i]  # thrusts per unit τ_i
        with np.errstate(divide="ignore"):
            up = np.where(col > 0, hi / col, np.where(col < 0, lo / col, np.inf))
            down = np.where(col > 0, -lo / col, np.where(col < 0, -hi / col, np.inf))
        capacity[i] = min(up.min(), down.min())
    mass = np.diag(np.asarray(vehicle.M_RB) + np.asarray(vehicle.M_A)).copy()
    return mass, capacity, np.minimum(hi, -lo)


#: the sampled loop's bound h·b ≤ HW_LIMIT on the rate bandwidth b (see ``max_rate_gain``)
HW_LIMIT = 0.25

#: SVD residual below which a unit DOF direction lies in the TAM's column space
ACTUATED_TOL = 1e-9


def actuated_mask(vehicle) -> np.ndarray:
    """Which of the 6 DOFs the thrusters act on (bool, 6).

    ``vehicle.actuated_dofs`` when the description has it (names of DESIGN §1 — x y z roll pitch
    yaw — or indices); otherwise from the TAM: DOF i is actuated iff the unit wrench e_i lies in
    the TAM's column space, i.e. ‖(I − U_r U_rᵀ) e_i‖ < 1e-9 with U_r the left singular vectors
    of the non-zero singular values (rank r: s_k > 1e-9·s_max).
    """
    given = getattr(vehicle, "actuated_dofs", None)
    if given is not None:
        names = ("x", "y", "z", "roll", "pitch", "yaw")
        mask = np.zeros(6, bool)
        for d in given:
            mask[names.index(d) if isinstance(d, str) else int(d)] = True
        return mask
    return tam_actuated_mask(vehicle.tam)


def tam_actuated_mask(tam) -> np.ndarray:
    """``actuated_mask`` from a 6×n TAM alone (bool, 6)."""
    tam = np.asarray(tam, float)
    U, sv, _ = np.linalg.svd(tam, full_matrices=False)
    r = int(np.sum(sv > 1e-9 * max(sv.max(initial=0.0), 1e-300)))
    Ur = U[:, :r]
    resid = np.linalg.norm(np.eye(6) - Ur @ Ur.T, axis=0)  # column i: residual of e_i
    return resid < ACTUATED_TOL


def max_rate_gain(vehicle, control_period: float) -> float:
    """The largest rate bandwidth b = K_ė/m (1/s) a preset may give a DOF's sampled loop.

    Derivation (a DOF's loop: m ÿ = u, the command u = −K_ė ẏ − K_e y held over the period h,
    zero-order hold). With b = K_ė/m and k = K_e h²/m the sampled closed loop is
    x(k+1) = (Φ − ΓK) x(k), Φ = [[1, h], [0, 1]], Γ = [h²/2m, h/m]; its characteristic polynomial
    z² − (2 − bh − k/2) z + (1 − bh + k/2) has, by Jury's test, its roots inside the unit circle
    iff k > 0, bh < 2 and bh > k/2. The rate loop alone (k → 0) has the pole z = 1 − bh: real
    and positive (no sampled oscillation) for bh < 1, negative — a period-2 chatter, each sample
    the opposite sign — for 1 < bh < 2, unstable beyond. The PD and the SMC boundary layer
    (K_ė = K_s/φ + K_d) are of this form. A thruster lag τ adds the pair τ s² + s + b, damped
    with ζ = 1/(2√(bτ)): ζ ≥ ½ (phase margin ≈ 52°) for bτ ≤ 1. The bound

        b ≤ b_max = 1 / (h/HW_LIMIT + τ_rotor),  HW_LIMIT = 0.25

    keeps both (b·4h ≤ 1 and bτ ≤ 1 each hold when their sum does): bh ≤ 0.25 puts the sampled
    pole at z ≥ 0.75 — a gain margin of 4 to the chatter onset bh = 1 and of 8 to instability
    bh = 2 — and the rotor pair at ζ ≥ ½. τ_rotor: ``rotor_time_constant`` (0 for linear
    thrusters, whose lag the preset does not see). At h = 1 ms and no rotor dynamics,
    b_max = 250 1/s; on the BlueROV2's T200 (τ ≈ 0.076 s) 12.5 1/s.
    """
    return 1.0 / (float(control_period) / HW_LIMIT + rotor_time_constant(vehicle))


def context_lag(context) -> float:
    """The thrusters' lag a preset designs for, s: ``context.thruster_lag`` ([plant.thrusters] lag)
    when given, else the vehicle's own rotor dynamics (``rotor_time_constant``)."""
    lag = getattr(context, "thruster_lag", None)
    return float(lag) if lag is not None else rotor_time_constant(context.vehicle)


#: noise-aware bandwidth: the rate gain may turn the declared velocity noise into at most this
#: fraction of a DOF's capacity (1σ thrust noise), see ``rate_bound``
NOISE_FRACTION = 0.05


def rate_bound(context, mass=None, capacity=None) -> np.ndarray:
    """Per DOF, the largest rate bandwidth b_i = K_ė,i/m_i (1/s) a preset may use (6,):

        b_i = min(1/(h/HW_LIMIT + τ),  NOISE_FRACTION·c_i/(m_i·σ_ν,i))

    The first bound is ``max_rate_gain`` with τ = ``context_lag`` (the sampled loop and the
    thruster lag). The second is the noise bound: a rate gain K_ė = b·m turns the velocity noise
    σ_ν (``context.noise()``: [plant.sensors] and the estimate's, m/s on x y z and deg/s → rad/s on
    the attitudes) into a thrust noise b·m·σ_ν, which must stay below NOISE_FRACTION (5 %) of the
    DOF's capacity c_i (``vehicle_scales``); without declared noise it is inactive. mass,
    capacity: ``vehicle_scales`` (computed when not given)."""
    if mass is None or capacity is None:
        mass, capacity, _ = vehicle_scales(context.vehicle)
    h = float(context.control_period)
    b = np.full(6, 1.0 / (h / HW_LIMIT + context_lag(context)))
    noise = context.noise() if hasattr(context, "noise") else (0.0, 0.0, 0.0)
    sv = np.r_[np.full(3, noise[2]), np.full(3, math.radians(noise[2]))]
    with np.errstate(divide="ignore"):
        bn = np.where(
            sv > 0, NOISE_FRACTION * np.asarray(capacity) / (np.asarray(mass) * sv), np.inf
        )
    return np.minimum(b, bn)


#: the derivative filter's pole lies DERIV_RATIO times above the loop's rate bandwidth
DERIV_RATIO = 4.0


def derivative_filter_time(context, rate_bandwidth) -> np.ndarray:
    """Per DOF, the time constant T_f (s) of the first-order low-pass a preset puts on the error
    rate ė (the derivative action), from what the controller is told (``ControllerContext``):

        T_f,i = 1/(DERIV_RATIO·b_i)  when noise is declared (``context.noise()`` ≠ 0), else 0

    b_i = K_ė,i/m_i the DOF's rate bandwidth (1/s, the loop's own after ``rate_bound``). Reason:
    on an estimate (the EKF, a noisy sensor) ė carries the estimate's noise and the jumps at each
    fix; K_ė passes them to the thrusters unfiltered (thrust TV tens to thousands × its value on
    the truth). A pole DERIV_RATIO = 4 above b costs the rate loop atan(1/4) ≈ 14° of phase at
    its bandwidth and divides the per-step change of white noise in ė by ≈ T_f/h. Without
    declared noise the filter is off (T_f = 0): the truth loop is unchanged. A DOF with b = 0 (no
    rate gain, a passive DOF) gets 0."""
    b = np.asarray(rate_bandwidth, float)
    if not any(n > 0 for n in context.noise()):
        return np.zeros(6)
    with np.errstate(divide="ignore"):
        return np.where(b > 0, 1.0 / (DERIV_RATIO * np.where(b > 0, b, 1.0)), 0.0)


def filter_gain(T_f, h: float) -> np.ndarray:
    """The exact zero-order-hold gain of a first-order low-pass over one period h:
    g = 1 − e^(−h/T_f) per DOF (x_f ← x_f + g·(x − x_f)); 1 (pass-through) where T_f = 0."""
    T = np.asarray(T_f, float)
    with np.errstate(divide="ignore"):
        return np.where(T > 0, -np.expm1(-h / np.where(T > 0, T, 1.0)), 1.0)


@njit(cache=True)
def filtered_rate(e_dot, state, i, gain):
    """ė_f of DOF i: state[i] ← state[i] + gain·(ė − state[i]) (``filter_gain``); gain ≥ 1: ė
    itself (no filter, bit for bit). state[6] = 0 before the first sample: the filter starts at
    the first ė (no start-up transient)."""
    if gain >= 1.0:
        state[i] = e_dot
        return e_dot
    if state[6] == 0.0:
        state[i] = e_dot
    else:
        state[i] = state[i] + gain * (e_dot - state[i])
    return state[i]


def time_scale_loop(Kp, Ki, Kd, b_cap_K):
    """Slow a PID loop down where its rate gain K_d exceeds the cap ``b_cap_K`` (= b_max·m, same
    units): f = min(1, cap/K_d) per DOF and (K_p, K_i, K_d) → (f² K_p, f³ K_i, f K_d), the same
    loop in a time scaled by 1/f (its damping ratio and integral ratio kept)."""
    Kd = np.asarray(Kd, float)
    f = np.minimum(1.0, np.asarray(b_cap_K, float) / np.where(Kd > 0, Kd, np.inf))
    return np.asarray(Kp, float) * f**2, np.asarray(Ki, float) * f**3, Kd * f


def cap_rate_gain(K_rate, mass, vehicle, control_period: float, per=None) -> np.ndarray:
    """``K_rate`` (6, SI or per degree with ``per``) limited to ``max_rate_gain``·m per DOF."""
    per = np.ones(6) if per is None else np.asarray(per, float)
    cap = max_rate_gain(vehicle, control_period) * np.asarray(mass, float) * per
    return np.minimum(np.asarray(K_rate, float), cap)


def rotor_time_constant(vehicle) -> float:
    """The slowest rotor dynamics the loop applies by default (s): the largest time_constant of the
    thrusters whose model brings its own dynamics (``t200``: the model's first-order lag or K(s)'s
    dominant lag); 0 when none does (``linear`` thrusters get a lag only from
    ``[plant.thrusters] lag = true``, which a preset does not see)."""
    taus = [
        float(t.time_constant)
        for t in vehicle.thrusters
        if getattr(t, "model", "linear") != "linear" and getattr(t, "dynamics", 0) != 0
    ]
    return max(taus, default=0.0)


#: the budget every ``tuned`` preset was given (``uvdp tune``; the README's "Against the baselines")
TUNE_BUDGET = (
    "40 trials of ``uvdp tune`` (Optuna TPE, seed 0) on the train split of scenarios/suite "
    "(5 RexROV scenarios; ``make retune``)"
)


def tuned_rule(get_class, base_rule, multipliers: dict, objective: str, limit=None):
    """A ``tuned`` preset's rule: ``base_rule(context)`` × ``multipliers`` (labels of the class's
    search space), so it follows the vehicle like its base; then ``limit(context, values)`` (the
    base rule's sampled-bandwidth bound, ``max_rate_gain``) when given. ``get_class``: a callable
    returning the controller class (defined after the rule)."""

    def rule(context) -> dict:
        from uvdp_mj.control.controller import apply_scale

        values = apply_scale(get_class(), base_rule(context), multipliers)
        return limit(context, values) if limit is not None else values

    rule.__doc__ = (
        f"{base_rule.__name__} × the multipliers found with {TUNE_BUDGET}, the same budget as "
        f"every ``tuned`` preset; objective (the suite score against ctpid:default, "
        f"uvdp_mj/studies/study.py): {objective}."
    )
    return rule
