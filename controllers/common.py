"""Helpers shared by the built-in controllers: parameter checks, angle units, error signals (the
Python path and the kernels'), vehicle scales for the preset rules."""

import math

import numpy as np
from numba import njit

from uvdp_mj.kinematics import wrap_angle, wrap_angles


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
    """(e_i, ė_i) of DOF i in controller units from the flat observation (uvdp_mj.controller OBS_*).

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
    pinv = np.linalg.pinv(tam)
    capacity = np.empty(6)
    for i in range(6):
        col = pinv[:, i]  # thrusts per unit τ_i
        with np.errstate(divide="ignore"):
            up = np.where(col > 0, hi / col, np.where(col < 0, lo / col, np.inf))
            down = np.where(col > 0, -lo / col, np.where(col < 0, -hi / col, np.inf))
        capacity[i] = min(up.min(), down.min())
    mass = np.diag(np.asarray(vehicle.M_RB) + np.asarray(vehicle.M_A)).copy()
    return mass, capacity, np.minimum(hi, -lo)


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
    "(5 RexROV scenarios)"
)


def tuned_rule(get_class, base_rule, multipliers: dict, objective: str):
    """A ``tuned`` preset's rule: ``base_rule(context)`` × ``multipliers`` (labels of the class's
    search space), so it follows the vehicle like its base. ``get_class``: a callable returning the
    controller class (defined after the rule)."""

    def rule(context) -> dict:
        from uvdp_mj.controller import apply_scale

        return apply_scale(get_class(), base_rule(context), multipliers)

    rule.__doc__ = (
        f"{base_rule.__name__} × the multipliers found with {TUNE_BUDGET}, the same budget as "
        f"every ``tuned`` preset; objective (the suite score against ctpid:default, "
        f"uvdp_mj/study.py): {objective}."
    )
    return rule
