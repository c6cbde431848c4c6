"""Thruster models as data: static thrust curves and exactly discretised rotor dynamics.

Every thruster of a vehicle is described by numbers read from its MJCF (models/README.md, "Bring
your own vehicle"), never by code per vehicle. Two static models:

- ``linear`` (MODEL_LINEAR): the command is the thrust itself (N); the project's eq. (26)
  dead-zone [deadzone_lower, deadzone_upper] (N) and the limits [f_min, f_max] (N) apply.
- ``t200`` (MODEL_T200): the command is a normalised ESC command u ∈ [−1, 1] (PWM 1100–1900 µs),
  F(u) = k₊ (u − d)² for u > d, −k₋ (u + d)² for u < −d, 0 in the dead-band |u| ≤ d, with k±
  such that F(1) = f_max and F(−1) = f_min (Blue Robotics T200 at 16 V: +51.5 / −40.2 N,
  d = 0.075).

Rotor dynamics (both models), a strictly proper transfer function from the static thrust to the
delivered thrust with unity DC gain — none, a first-order lag 1/(τs + 1), or von Benzon's (2022)
third-order K(s) = (6136 s + 108700)/(s³ + 89 s² + 9258 s + 108700) — discretised exactly for a
zero-order-held input (``discretise``) into a state-space update padded to NSTATE = 3 states, so
that one array layout and one loop serve n thrusters of mixed models.

All @njit functions take plain floats / NumPy arrays. Units: thrust N, command u dimensionless
(t200) or N (linear), time s.
"""

from __future__ import annotations

import numpy as np
from numba import njit

MODEL_LINEAR = 0
MODEL_T200 = 1
MODELS = {"linear": MODEL_LINEAR, "t200": MODEL_T200}
MODEL_NAMES = {v: k for k, v in MODELS.items()}

DYN_NONE = 0
DYN_FIRST_ORDER = 1
DYN_THIRD_ORDER = 3
DYNAMICS = {DYN_NONE: "none", DYN_FIRST_ORDER: "first_order", DYN_THIRD_ORDER: "third_order"}

#: states of every discretised rotor model (padded)
NSTATE = 3
#: columns of the static-curve parameter rows (``params``)
NPARAM = 4

#: von Benzon (2022) T200 rotor dynamics K(s) = (b1 s + b0)/(s³ + a2 s² + a1 s + a0)
VON_BENZON_NUM = (6136.0, 108700.0)
VON_BENZON_DEN = (1.0, 89.0, 9258.0, 108700.0)
#: T200 at 16 V (Blue Robotics performance data): 5.25 kgf forward, 4.1 kgf reverse; dead-band
T200_FORWARD = 51.5
T200_REVERSE = 40.2
T200_DEADBAND = 0.075


# -- static curves ---------------------------------------------------------------------------------
def t200_gains(f_forward: float, f_reverse: float, d: float) -> tuple[float, float]:
    """(k₊, k₋) in N so that F(1) = f_forward and F(−1) = −f_reverse (both N, positive)."""
    if not (0.0 <= d < 1.0):
        raise ValueError(f"t200 dead-band {d:g} must be in [0, 1)")
    if f_forward <= 0.0 or f_reverse <= 0.0:
        raise ValueError("t200 forward and reverse thrust must be > 0")
    return f_forward / (1.0 - d) ** 2, f_reverse / (1.0 - d) ** 2


@njit(cache=True)
def t200_thrust(u, d, k_pos, k_neg):
    """Thrust (N) of the normalised command u (clipped to [−1, 1]): the forward curve."""
    u = min(max(u, -1.0), 1.0)
    if u > d:
        return k_pos * (u - d) * (u - d)
    if u < -d:
        return -k_neg * (u + d) * (u + d)
    return 0.0


@njit(cache=True)
def t200_command(thrust, d, k_pos, k_neg):
    """The command u ∈ [−1, 1] that produces ``thrust`` (N): the inverse of ``t200_thrust``.

    Exact for every thrust in [F(−1), F(1)] \\ {0}: t200_thrust(t200_command(F)) == F (to
    round-off); thrusts beyond the limits give ±1. The curve is continuous at the dead-band edge
    (F(d⁺) = 0), so the interval (0, F(d⁺)) is empty: any F > 0, however small, maps to
    u = d + √(F/k₊) > d (just outside the dead-band, never into it), F < 0 to −d − √(−F/k₋), and
    F = 0 exactly to u = 0 (the middle of the dead-band). The inverse therefore jumps from 0 to ±d at
    F = 0; a caller that wants hysteresis there must add it.
    """
    if thrust > 0.0:
        u = d + np.sqrt(thrust / k_pos)
        return min(u, 1.0)
    if thrust < 0.0:
        u = -d - np.sqrt(-thrust / k_neg)
        return max(u, -1.0)
    return 0.0


@njit(cache=True)
def linear_thrust(u, dz_lo, dz_hi, f_min, f_max):
    """Thrust (N) of a linear thruster: eq. (26) dead-zone then saturation (plant.thruster_update)."""
    if u < dz_lo:
        v = u - dz_lo
    elif u < dz_hi:
        v = 0.0
    else:
        v = u - dz_hi
    return min(max(v, f_min), f_max)


@njit(cache=True)
def linear_command(thrust, dz_lo, dz_hi, f_min, f_max):
    """Inverse of ``linear_thrust`` (N → N): the dead-zone added back, F = 0 → 0."""
    thrust = min(max(thrust, f_min), f_max)
    if thrust > 0.0:
        return thrust + dz_hi
    if thrust < 0.0:
        return thrust + dz_lo
    return 0.0


@njit(cache=True)
def static_thrust(model, p, u):
    """Thrust (N) of command u for model code ``model`` with its parameter row p (``NPARAM``).

    linear: p = [dz_lo, dz_hi, f_min, f_max] (N); t200: p = [d, k₊, k₋, 0].
    """
    if model == MODEL_T200:
        return t200_thrust(u, p[0], p[1], p[2])
    return linear_thrust(u, p[0], p[1], p[2], p[3])


@njit(cache=True)
def static_command(model, p, thrust):
    """The command that produces ``thrust`` (N) for model code ``model`` (inverse of static_thrust)."""
    if model == MODEL_T200:
        return t200_command(thrust, p[0], p[1], p[2])
    return linear_command(thrust, p[0], p[1], p[2], p[3])


@njit(cache=True)
def static_thrust_all(models, params, u, out):
    """out[j] = static_thrust(models[j], params[j], u[j]) for n thrusters."""
    for j in range(u.shape[0]):
        out[j] = static_thrust(models[j], params[j], u[j])


@njit(cache=True)
def static_command_all(models, params, thrust, out):
    """out[j] = static_command(models[j], params[j], thrust[j]) for n thrusters."""
    for j in range(thrust.shape[0]):
        out[j] = static_command(models[j], params[j], thrust[j])


# -- rotor dynamics --------------------------------------------------------------------------------
def expm(A: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices, no scipy).

    ‖A/2^s‖₁ ≤ 1/2 and 20 terms: truncation error < 1e-25 relative before squaring.
    """
    A = np.asarray(A, float)
    norm = float(np.abs(A).sum(axis=0).max()) if A.size else 0.0
    s = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    X = A / 2.0**s
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for k in range(1, 21):
        term = term @ X / k
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def state_space(num, den) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Controllable canonical realisation (A, B, C, D) of num(s)/den(s) (coefficients highest
    power first); proper, order ≤ NSTATE. The transfer function is C (sI − A)⁻¹ B + D."""
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0 or den[0] == 0.0:
        raise ValueError("transfer function: empty denominator")
    n = den.size - 1
    if num.size > den.size:
        raise ValueError("transfer function: improper (numerator degree > denominator degree)")
    if n > NSTATE:
        raise ValueError(f"transfer function: order {n} > {NSTATE}")
    num = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    den = den / den[0]
    D = float(num[0])
    num = num - D * den  # strictly proper remainder
    A = np.zeros((n, n))
    if n:
        A[0, :] = -den[1:]
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros(n)
    if n:
        B[0] = 1.0
    C = np.array(num[1:], float)
    return A, B, C, D


def discretise(num, den, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Exact zero-order-hold discretisation of num(s)/den(s) at step h (s), padded to NSTATE.

    Returns (Ad (3×3), Bd (3), C (3), D): x_{k+1} = Ad x_k + Bd u_k, y = C x + D u, from
    exp([[A, B], [0, 0]] h) = [[Ad, Bd], [0, 1]] (Van Loan). Unused states have zero rows.
    """
    if not h > 0.0:
        raise ValueError(f"time step {h!r} must be > 0")
    A, B, C, D = state_space(num, den)
    n = A.shape[0]
    Ad = np.zeros((NSTATE, NSTATE))
    Bd = np.zeros(NSTATE)
    Cp = np.zeros(NSTATE)
    if n:
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A * h
        M[:n, n] = B * h
        E = expm(M)
        Ad[:n, :n] = E[:n, :n]
        Bd[:n] = E[:n, n]
        Cp[:n] = C
    return Ad, Bd, Cp, D


def first_order(tau: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """1/(τs + 1) discretised exactly (ZOH) at step h; τ = 0: no dynamics (y = u)."""
    if tau < 0.0:
        raise ValueError(f"time constant {tau:g} must be >= 0")
    if tau == 0.0:
        return discretise([1.0], [1.0], h)
    if not h > 0.0:
        raise ValueError(f"time step {h!r} must be > 0")
    Ad = np.zeros((NSTATE, NSTATE))
    Bd = np.zeros(NSTATE)
    C = np.zeros(NSTATE)
    Ad[0, 0] = np.exp(-h / tau)
    Bd[0] = -np.expm1(-h / tau)  # α = 1 − e^(−h/τ), the plant's lag_alpha
    C[0] = 1.0  # the state is the delivered thrust
    return Ad, Bd, C, 0.0


def poles(den) -> np.ndarray:
    return np.roots(np.asarray(den, float))


def dominant_time_constant(den) -> float:
    """1/|Re p| of the slowest pole of den(s) (s); the dominant first-order lag of K(s)."""
    p = poles(den)
    if p.size == 0:
        return 0.0
    re = -p.real
    if np.any(re <= 0.0):
        raise ValueError("transfer function is not asymptotically stable")
    return float(1.0 / re.min())


@njit(cache=True)
def dynamics_step(Ad, Bd, C, D, x, u):
    """One step of a discretised rotor model; returns the output at the end of the step.

    x ← Ad x + Bd u (u held over the step), y = C x + D u with the *updated* x: the same convention
    as plant.thruster_update's lag (the delivered thrust over the step is the state it reaches),
    so the first-order option reproduces it exactly (Ad = e^(−h/τ), Bd = 1 − e^(−h/τ)).
    """
    n = x.shape[0]
    xn = np.empty(n)
    for i in range(n):
        s = Bd[i] * u
        for k in range(n):
            s += Ad[i, k] * x[k]
        xn[i] = s
    y = D * u
    for i in range(n):
        x[i] = xn[i]
        y += C[i] * xn[i]
    return y


@njit(cache=True)
def dynamics_step_all(Ad, Bd, C, D, x, u, y):
    """y[j] = dynamics_step(Ad[j], Bd[j], C[j], D[j], x[j], u[j]) for n thrusters.

    Shapes: Ad (n, 3, 3), Bd (n, 3), C (n, 3), D (n,), x (n, 3) state (in/out), u, y (n,).
    """
    for j in range(u.shape[0]):
        y[j] = dynamics_step(Ad[j], Bd[j], C[j], D[j], x[j], u[j])


def bank(thrusters, h: float) -> dict:
    """Plain arrays for n thrusters (ThrusterSpec-like objects) at physics step h (s).

    Keys: ``model`` (n,) int64 codes; ``params`` (n, NPARAM) static-curve rows (static_thrust);
    ``Ad`` (n, 3, 3), ``Bd`` (n, 3), ``C`` (n, 3), ``D`` (n,) the discretised rotor models;
    ``x`` (n, 3) zero initial state.
    """
    n = len(thrusters)
    out = {
        "model": np.zeros(n, np.int64),
        "params": np.zeros((n, NPARAM)),
        "Ad": np.zeros((n, NSTATE, NSTATE)),
        "Bd": np.zeros((n, NSTATE)),
        "C": np.zeros((n, NSTATE)),
        "D": np.zeros(n),
        "x": np.zeros((n, NSTATE)),
    }
    for j, t in enumerate(thrusters):
        code = MODELS[t.model]
        out["model"][j] = code
        if code == MODEL_T200:
            k_pos, k_neg = t200_gains(
                t.max_thrust_forward, t.max_thrust_reverse, t.deadband_command
            )
            out["params"][j] = [t.deadband_command, k_pos, k_neg, 0.0]
        else:
            out["params"][j] = [t.deadzone_lower, t.deadzone_upper, t.min_thrust, t.max_thrust]
        if t.dynamics == DYN_THIRD_ORDER:
            sys = discretise(t.tf_num, t.tf_den, h)
        elif t.dynamics == DYN_FIRST_ORDER:
            sys = first_order(t.time_constant, h)
        else:
            sys = first_order(0.0, h)
        out["Ad"][j], out["Bd"][j], out["C"][j], out["D"][j] = sys
    return out
