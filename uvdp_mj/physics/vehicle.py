"""The vehicle description, read from the compiled MuJoCo model (never typed twice).

The MJCF is the single source of truth (DESIGN.md §3): rigid-body inertia from the vehicle
body's ``<inertial>``, hydrodynamic coefficients from ``<custom><numeric>`` elements (by name),
thrusters from the actuators with a site transmission on the vehicle body, their dead-zone and time
constant, thruster model (``linear`` | ``t200``) and rotor dynamics from the actuator ``user``
fields (layout: ``USER_FIELDS``; models/README.md, "Bring your own vehicle"). Everything is in
Fossen's convention: world NED, body FRD, SI units.

Symbols (Fossen 2021): ν = [u, v, w, p, q, r] body velocity, τ = [X, Y, Z, K, M, N] body wrench
about the body origin; M_RB about the body origin (eq. 3.44); M_A the full symmetric 6×6 added mass
(ch. 6); D(ν_r) = diag(D_l) + diag(D_q)|ν_r| with positive coefficients (ch. 6); the restoring
forces g(η) from W = m g at r_g and B = ρ g V at r_b (ch. 4); thrust allocation τ = T u (ch. 11),
here ``tam``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from uvdp_mj.core.errors import ModelError
from uvdp_mj.physics import thruster_models as tm

#: custom numerics the model must define: name -> size
NUMERICS = {
    "added_mass": 36,
    "damping_linear": 6,
    "damping_quadratic": 6,
    "volume": 1,
    "fluid_density": 1,
    "center_of_buoyancy": 3,
}

DOF_LABELS = ("X", "Y", "Z", "K", "M", "N")
#: the DOF names of DESIGN.md §1 (``actuated_dofs`` / ``passive_dofs``)
DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
#: the DOFs that a righting moment can hold (roll, pitch): the only ones allowed to be passive
RIGHTING_DOFS = (3, 4)
#: classify_dofs: the least share (singular value) of a missing direction in the passive DOFs
PASSIVE_SHARE = 1.0 / math.sqrt(2.0)
#: the largest physics step is the fastest vehicle time constant over this (``max_timestep``)
STEP_DIVISOR = 400.0
#: ... and the fastest rotor time constant over this
ROTOR_STEP_DIVISOR = 10.0
#: m/s and rad/s: the speed at which the quadratic damping is linearised for ``max_timestep``
REFERENCE_SPEED = 0.2

#: actuator user fields, in order (a model may give fewer: the rest read as 0, i.e. a linear
#: thruster with a first-order lag of time_constant, 0 = none; models/README.md)
USER_FIELDS = (
    "deadzone_lower",  # N, <= 0 (linear only)
    "deadzone_upper",  # N, >= 0 (linear only)
    "time_constant",  # s, first-order lag (0: none, or K(s)'s dominant lag if fields 7-11 are set)
    "model",  # 0 = linear, 1 = t200
    "deadband",  # normalised command d, 0 <= d < 1 (t200 only)
    "dynamics",  # 0 = none, 1 = first-order lag, 3 = third-order K(s) of fields 7-11
    "tf_b1",  # K(s) = (b1 s + b0) / (s^3 + a2 s^2 + a1 s + a0)
    "tf_b0",
    "tf_a2",
    "tf_a1",
    "tf_a0",
)


def _one_line(text: str) -> str:
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip())


#: the seabed plane's contact (load_model(seabed=…)): Coulomb friction μ = 0.5 (sliding; MuJoCo's
#: torsional and rolling 0.005, 0.0001), MuJoCo's soft contact with a 20 ms time constant,
#: critically damped (dampratio 1: no bounce — no restitution), impedance 0.9 → 0.95 over 1 mm.
#: priority 1: these, not the vehicle geom's, set the pair's parameters
SEABED_FRICTION = (0.5, 0.005, 0.0001)
SEABED_SOLREF = (0.02, 1.0)
SEABED_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


def seabed_plane(depth: float, slope=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit normal into the water) of the bottom z_b = depth + x tan s_n + y tan s_e
    (NED, m; slope in deg): the normal points up (−z) and is tilted by the slope."""
    tn, te = (math.tan(math.radians(float(v))) for v in slope)
    n = np.array([tn, te, -1.0])
    return np.array([0.0, 0.0, float(depth)]), n / np.linalg.norm(n)


def load_model(path, seabed=None) -> mujoco.MjModel:
    """Compile the MJCF at ``path``; ModelError (one line, names the file) if missing or invalid.

    ``seabed`` = (depth, (slope_n, slope_e)) (m, deg) adds the bottom as a MuJoCo plane named
    "seabed" in the world body (the model files describe only the vehicle), with the contact
    parameters SEABED_*; it collides with every geom whose contype/conaffinity match (the
    models' ``hull_collision`` boxes)."""
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{p}: file not found")
    try:
        if seabed is None:
            return mujoco.MjModel.from_xml_path(str(p))
        spec = mujoco.MjSpec.from_file(str(p))
        point, normal = seabed_plane(*seabed)
        g = spec.worldbody.add_geom()
        g.name = "seabed"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0.0, 0.0, 1.0]  # infinite; 1 m grid spacing when drawn
        g.pos = point
        quat = np.zeros(4)  # the plane's z axis (its collision side) along the normal
        mujoco.mju_quatZ2Vec(quat, normal)
        g.quat = quat
        g.contype, g.conaffinity, g.priority, g.condim = 1, 1, 1, 3
        g.friction = SEABED_FRICTION
        g.solref = SEABED_SOLREF
        g.solimp = SEABED_SOLIMP
        g.rgba = [0.55, 0.5, 0.4, 1.0]
        return spec.compile()
    except ValueError as exc:
        raise ModelError(f"{p}: MJCF error: {_one_line(exc)}") from None


def hull_box(model: mujoco.MjModel, body: int) -> np.ndarray:
    """The hull's box in the body frame, [centre (3), half sizes (3)] (m): the bounding box of the
    vehicle body's collision geoms (contype or conaffinity ≠ 0), else of all its geoms (zeros
    without geoms: the caller then uses a cube of the displaced volume). The free surface's and
    the seabed's hull (uvdp_mj.physics.plant.submerged_buoyancy, seabed_clearance)."""
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
    hit = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
    geoms = hit or geoms
    if not geoms:
        return np.zeros(6)
    corners = []
    for g in geoms:
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        R = R.reshape(3, 3)
        for sign in itertools.product((-1.0, 1.0), repeat=3):
            corners.append(model.geom_pos[g] + R @ (c + np.array(sign) * h))
    corners = np.array(corners)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return np.r_[0.5 * (lo + hi), 0.5 * (hi - lo)]


def _frozen(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class ThrusterSpec:
    """One thruster: an actuator with a site transmission on the vehicle body.

    position: site position (m, body FRD, from the body origin); direction: unit thrust direction
    in the body frame (the force part of the site's gear); min_thrust, max_thrust: limits of the
    command (N, from ctrlrange, tightened by forcerange if set); deadzone_lower ≤ 0 ≤ deadzone_upper
    (N): thrust commands in between produce no thrust; time_constant (s): first-order thrust lag
    (0 = none; for the third-order dynamics its dominant time constant, which a scenario's
    ``[plant.thrusters] lag = true`` uses instead of K(s)).

    model: ``linear`` (the command is the thrust, N) or ``t200`` (a normalised command u ∈ [−1, 1],
    F(u) = k₊(u − d)² / −k₋(u + d)² outside the dead-band |u| ≤ d = ``deadband_command``, with
    F(±1) = max_thrust / min_thrust; uvdp_mj.physics.thruster_models). For a t200, deadzone_lower/upper are
    derived: −d·max_thrust_reverse and d·max_thrust_forward (N), the dead-band's thrust: the
    eq.-26 dead-zone a thrust command meets when the loop leaves the dead-band to the controller
    (``plant.deadzone.level = "thruster"``, uvdp_mj.simulation.loop.t200_thrusters). dynamics: DYN_NONE,
    DYN_FIRST_ORDER (time_constant) or DYN_THIRD_ORDER (tf_num/tf_den, s-polynomials, highest
    power first, unity DC gain). gain: actuator force per unit ctrl.
    """

    name: str
    actuator_id: int
    site_name: str
    position: np.ndarray
    direction: np.ndarray
    min_thrust: float
    max_thrust: float
    deadzone_lower: float
    deadzone_upper: float
    time_constant: float
    model: str = "linear"
    deadband_command: float = 0.0
    dynamics: int = tm.DYN_FIRST_ORDER
    tf_num: tuple = ()
    tf_den: tuple = ()
    gain: float = 1.0

    @property
    def max_thrust_forward(self) -> float:
        """Largest forward thrust (N, positive)."""
        return self.max_thrust

    @property
    def max_thrust_reverse(self) -> float:
        """Largest reverse thrust (N, positive): −min_thrust."""
        return -self.min_thrust

    @property
    def deadband(self) -> tuple[float, float]:
        """(lower, upper) of the dead-band in ``deadband_unit``: command units for a t200
        (±d), N for a linear thruster (its dead-zone)."""
        if self.model == "t200":
            return (-self.deadband_command, self.deadband_command)
        return (self.deadzone_lower, self.deadzone_upper)

    @property
    def deadband_unit(self) -> str:
        return "command" if self.model == "t200" else "N"

    @property
    def thrust_coefficients(self) -> tuple[float, float] | None:
        """(k₊, k₋) of a t200 (N per squared command unit), else None."""
        if self.model != "t200":
            return None
        return tm.t200_gains(
            self.max_thrust_forward, self.max_thrust_reverse, self.deadband_command
        )


@dataclass(frozen=True)
class VehicleDescription:
    """Fossen's parameters of the vehicle (NED/FRD, SI), as compiled by MuJoCo.

    mass (kg); inertia (kg·m², 3×3 about the CG, body axes); r_g, r_b (m, CG and centre of
    buoyancy from the body origin, body frame); volume (m³); rho (kg/m³); g (m/s², |gravity|);
    weight = m g and buoyancy = ρ g V (N, ch. 4); M_RB (6×6 about the body origin, eq. 3.44);
    M_A (6×6 added mass); D_l, D_q (6, positive, D(ν_r) = diag(D_l) + diag(D_q)|ν_r|); thrusters and
    tam (6×n, τ = tam·u with u the actuator controls, N); qpos_adr/qvel_adr: the free joint's
    addresses in qpos/qvel; timestep (s).
    """

    model_path: str | None
    body_name: str
    body_id: int
    qpos_adr: int
    qvel_adr: int
    timestep: float
    mass: float
    inertia: np.ndarray
    r_g: np.ndarray
    r_b: np.ndarray
    volume: float
    rho: float
    g: float
    weight: float
    buoyancy: float
    M_RB: np.ndarray
    M_A: np.ndarray
    D_l: np.ndarray
    D_q: np.ndarray
    thrusters: tuple[ThrusterSpec, ...]
    tam: np.ndarray
    #: per DOF (x y z roll pitch yaw): True where the thrusters can set the wrench component
    #: independently of the others; False for a passive DOF, left to the righting moment
    actuated: tuple = (True,) * 6

    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    @property
    def actuated_mask(self) -> np.ndarray:
        """(6,) bool, True on the actuated DOFs."""
        return np.array(self.actuated, dtype=bool)

    @property
    def actuated_dofs(self) -> tuple[str, ...]:
        """Names (DOF_NAMES) of the DOFs the thrusters control."""
        return tuple(n for n, a in zip(DOF_NAMES, self.actuated, strict=True) if a)

    @property
    def passive_dofs(self) -> tuple[str, ...]:
        """Names of the DOFs left to the righting moment (roll and/or pitch; empty if rank 6)."""
        return tuple(n for n, a in zip(DOF_NAMES, self.actuated, strict=True) if not a)

    @property
    def restoring_stiffness(self) -> np.ndarray:
        """(6,) diagonal of ∂g/∂η at upright rest (Fossen 2021 §4.1): roll and pitch
        G = z_g W − z_b B (N·m/rad; W·BG when W = B), 0 for x y z yaw."""
        return restoring_stiffness(self.weight, self.buoyancy, self.r_g, self.r_b)

    @property
    def natural_periods(self) -> dict[str, float]:
        """Undamped righting periods (s) of roll and pitch where G > 0:
        T = 2π √((M_RB + M_A)_ii / G_ii), the added-mass-corrected inertia about the body origin."""
        return natural_periods(self.M_RB + self.M_A, self.restoring_stiffness)

    @property
    def time_constants(self) -> dict[str, float]:
        """The vehicle's fast modes (s), ``max_timestep``'s basis (see there)."""
        return time_constants(self)

    @property
    def step_limits(self) -> dict[str, float]:
        """Per mode the largest step it allows (s): its time constant over its divisor."""
        return {
            k: v / (ROTOR_STEP_DIVISOR if k.startswith("rotor_") else STEP_DIVISOR)
            for k, v in self.time_constants.items()
        }

    @property
    def max_timestep(self) -> float:
        """The largest physics step (s) for the accuracy of Fossen's model: min(step_limits).

        Rule: h_max = min(τ_min / STEP_DIVISOR, τ_rotor / ROTOR_STEP_DIVISOR) over

        1. the added-mass-corrected damping time constants (M_RB + M_A)_ii / D_ii, with the
           damping linearised at a station-keeping speed: D_ii = D_l,ii + 2 D_q,ii·REFERENCE_SPEED
           (0.2 m/s, rad/s; the slope of D_l v + D_q v² there). Linear damping alone misses the
           small vehicles' fast modes: the BlueROV2 Heavy has D_l = 0 in sway, roll and yaw;
        2. the righting modes' 1/ω_n = √((M_RB + M_A)_ii / G_ii) (roll, pitch with G > 0);
        3. each thruster's rotor dynamics, τ of a first-order lag or 1/|p| of K(s)'s fastest pole.

        STEP_DIVISOR = 400 is measured: the 60 s open-loop manoeuvre of tests/test_physics.py (a
        90°+ turn across ±180°, current, disturbance) against an independent integration of
        Fossen's equations reaches 1 mm / 0.05° at h = 1.29 ms (RexROV), 0.87 ms (BlueROV2
        Heavy), 0.92 ms (standard BlueROV2), with the CG moved 1.43 / 0.78 / 0.77 ms (the error
        is Euler's, ∝ h); 400 is the round divisor that keeps every one of them within those
        bounds at h_max (1.09 / 0.59 / 0.89 ms). The rotor dynamics are discretised exactly for a
        held command (uvdp_mj.physics.thruster_models), so they only err by MuJoCo holding the delivered
        thrust over one step, ≈ h/(2τ) of a transient: ROTOR_STEP_DIVISOR = 10 keeps that ≤ 5 %
        (it binds no shipped vehicle). models/README.md, "Largest physics step", has the table.
        """
        limits = self.step_limits
        return min(limits.values()) if limits else math.inf

    def report(self) -> dict:
        """JSON-ready parameters (DESIGN.md §6 ``uvdp model --json``); unbounded limits are None."""

        def lim(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        return {
            "frame": "NED/FRD, SI",
            "mass": self.mass,
            "inertia": self.inertia.tolist(),
            "r_g": self.r_g.tolist(),
            "r_b": self.r_b.tolist(),
            "volume": self.volume,
            "rho": self.rho,
            "g": self.g,
            "weight": self.weight,
            "buoyancy": self.buoyancy,
            "M_RB": self.M_RB.tolist(),
            "added_mass": self.M_A.tolist(),
            "damping_linear": self.D_l.tolist(),
            "damping_quadratic": self.D_q.tolist(),
            "thrusters": [
                {
                    "name": t.name,
                    "position": t.position.tolist(),
                    "direction": t.direction.tolist(),
                    "min_thrust": lim(t.min_thrust),
                    "max_thrust": lim(t.max_thrust),
                    "deadzone_lower": t.deadzone_lower,
                    "deadzone_upper": t.deadzone_upper,
                    "time_constant": t.time_constant,
                    "model": t.model,
                    "max_thrust_forward": lim(t.max_thrust_forward),
                    "max_thrust_reverse": lim(t.max_thrust_reverse),
                    "deadband": list(t.deadband),
                    "deadband_unit": t.deadband_unit,
                    "dynamics": tm.DYNAMICS[t.dynamics],
                    "transfer_function": (
                        {"num": list(t.tf_num), "den": list(t.tf_den)} if t.tf_den else None
                    ),
                    "thrust_coefficients": (
                        list(t.thrust_coefficients) if t.thrust_coefficients else None
                    ),
                }
                for t in self.thrusters
            ],
            "tam": self.tam.tolist(),
            "tam_rank": int(np.linalg.matrix_rank(self.tam)),
            "actuated_dofs": list(self.actuated_dofs),
            "passive_dofs": list(self.passive_dofs),
            "restoring_stiffness": self.restoring_stiffness.tolist(),
            "natural_periods": self.natural_periods,
            "time_constants": self.time_constants,
            "step_limits": self.step_limits,
            "max_timestep": self.max_timestep if math.isfinite(self.max_timestep) else None,
        }


def restoring_stiffness(weight: float, buoyancy: float, r_g, r_b) -> np.ndarray:
    """(6,) the diagonal of g(η)'s Jacobian at η = 0 (Fossen 2021 eq. 4.6 linearised): roll and
    pitch get z_g W − z_b B (N·m/rad), the other DOFs 0 (a vehicle with W ≠ B in heave is not
    held by a stiffness either)."""
    G = np.zeros(6)
    G[3] = G[4] = float(r_g[2]) * weight - float(r_b[2]) * buoyancy
    return G


def natural_periods(M: np.ndarray, G: np.ndarray) -> dict[str, float]:
    """{roll|pitch: T} (s) for the righting DOFs with G_ii > 0: T = 2π √(M_ii / G_ii)."""
    return {
        DOF_NAMES[i]: 2.0 * math.pi * math.sqrt(M[i, i] / G[i]) for i in RIGHTING_DOFS if G[i] > 0
    }


def time_constants(desc: VehicleDescription) -> dict[str, float]:
    """The fast modes behind ``max_timestep`` (s), by name: ``damping_<dof>`` = (M_RB + M_A)_ii /
    (D_l,ii + 2 D_q,ii REFERENCE_SPEED) (DOFs with damping), ``righting_<dof>`` = 1/ω_n (roll, pitch with G > 0),
    ``rotor_<thruster>`` = a first-order lag's τ, or 1/|p| of K(s)'s fastest pole."""
    M = desc.M_RB + desc.M_A
    out: dict[str, float] = {}
    D = desc.D_l + 2.0 * desc.D_q * REFERENCE_SPEED
    for i, name in enumerate(DOF_NAMES):
        if D[i] > 0.0:
            out[f"damping_{name}"] = float(M[i, i] / D[i])
    for name, T in natural_periods(M, desc.restoring_stiffness).items():
        out[f"righting_{name}"] = T / (2.0 * math.pi)
    for t in desc.thrusters:
        if t.dynamics == tm.DYN_THIRD_ORDER and t.tf_den:
            out[f"rotor_{t.name}"] = float(1.0 / np.abs(np.roots(t.tf_den)).max())
        elif t.dynamics == tm.DYN_FIRST_ORDER and t.time_constant > 0.0:
            out[f"rotor_{t.name}"] = float(t.time_constant)
    return out


def _direction_text(n: np.ndarray) -> str:
    """A wrench direction as a sum of DOFs, largest first: "pitch - 0.093 x"."""
    n = n / n[np.argmax(np.abs(n))]
    parts = []
    for i in np.argsort(-np.abs(n)):
        c = float(n[i])
        if abs(c) < 1e-3:
            continue
        mag = "" if abs(abs(c) - 1.0) < 1e-9 else f"{abs(c):.3g} "
        sign = "-" if c < 0 else "+"
        parts.append(f"{sign} {mag}{DOF_NAMES[i]}")
    text = " ".join(parts)
    return text[2:] if text.startswith("+ ") else text


def classify_dofs(tam: np.ndarray, stiffness: np.ndarray, src: str = "<model>") -> tuple:
    """The actuated mask (6 bools) of a TAM, or ModelError naming the uncontrollable direction.

    A TAM of rank r < 6 leaves 6 − r wrench directions (the left null space N of the TAM, 6 ×
    (6 − r)) that no thrust produces. They are accepted when 6 − r of the righting DOFs (roll,
    pitch) with positive stiffness G can be declared passive: the set P is valid when N's rows P
    are invertible, i.e. the TAM's remaining rows (the actuated DOFs) have full rank r, so every
    actuated wrench is produced exactly and the passive components take whatever the thrusters
    give them. "Missing direction is a roll/pitch one" is required quantitatively: the smallest
    singular value of N_P must be ≥ PASSIVE_SHARE = 1/√2, i.e. every missing direction has at
    least half its squared norm in the passive DOFs; equivalently the passive moment that comes
    with an actuated force has a lever arm of at most about 1 m (the standard BlueROV2: pitch
    moment 0.0925 m × surge force, singular value 0.996). Without it a TAM whose missing
    direction is mostly surge (say, four near-vertical thrusters) would be "actuated" in surge
    only through huge pitch moments. Among valid sets the best conditioned is taken. Anything
    else — a missing x, y, z or yaw, or roll/pitch with G ≤ 0 — is refused.
    """
    rank = int(np.linalg.matrix_rank(tam))
    if rank == 6:
        return (True,) * 6
    k = 6 - rank
    U, _, _ = np.linalg.svd(tam)
    N = U[:, rank:]  # 6 × k, orthonormal: the wrenches no thrust produces
    head = f"{src}: the thrust allocation matrix has rank {rank} < 6"
    stable = [i for i in RIGHTING_DOFS if stiffness[i] > 0.0]
    best, best_sv = None, 0.0
    for P in itertools.combinations(stable, k):
        sv = float(np.linalg.svd(N[list(P), :], compute_uv=False).min())
        if sv > best_sv:
            best, best_sv = P, sv
    if best is not None and best_sv >= PASSIVE_SHARE:
        return tuple(i not in best for i in range(6))
    # name the direction: the null-space vector with the least roll/pitch in it
    share = np.linalg.norm(N[list(RIGHTING_DOFS), :], axis=0)
    n = N[:, int(np.argmin(share))]
    if k <= 2 and any(stiffness[i] <= 0.0 for i in RIGHTING_DOFS) and share.min() > 1e-6:
        G = stiffness[3]
        raise ModelError(
            f"{head}: the direction {_direction_text(n)} is not actuated and not passively stable "
            f"(righting stiffness z_g W - z_b B = {G:.4g} N m/rad <= 0: the CG must be below "
            "the centre of buoyancy)"
        )
    raise ModelError(
        f"{head}: the direction {_direction_text(n)} is not actuated and has no restoring "
        "force (only roll and pitch may be left to the righting moment)"
    )


def rigid_body_mass_matrix(mass: float, inertia: np.ndarray, r_g: np.ndarray) -> np.ndarray:
    """M_RB about the body origin (Fossen 2021 eq. 3.44).

    M_RB = [[m I₃, −m S(r_g)], [m S(r_g), I_g − m S(r_g)²]] with I_g the inertia about the CG.
    """
    x, y, z = r_g
    S = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    M = np.empty((6, 6))
    M[:3, :3] = mass * np.eye(3)
    M[:3, 3:] = -mass * S
    M[3:, :3] = mass * S
    M[3:, 3:] = inertia - mass * S @ S
    return M


def _numeric(model: mujoco.MjModel, name: str, size: int, src: str) -> np.ndarray:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if i < 0:
        raise ModelError(f'{src}: missing <custom><numeric name="{name}" size="{size}">')
    n = int(model.numeric_size[i])
    if n != size:
        raise ModelError(f"{src}: numeric '{name}' has size {n}, expected {size}")
    adr = int(model.numeric_adr[i])
    return np.array(model.numeric_data[adr : adr + n], dtype=float)


def _vehicle_body(model: mujoco.MjModel, src: str) -> tuple[int, int]:
    """The unique body with a free joint and that joint's id."""
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    bodies = sorted({int(model.jnt_bodyid[j]) for j in free})
    if len(bodies) != 1:
        raise ModelError(f"{src}: expected exactly one body with a free joint, found {len(bodies)}")
    return bodies[0], free[0]


def _thruster(
    model: mujoco.MjModel, i: int, body: int, src: str
) -> tuple[ThrusterSpec, np.ndarray]:
    """ThrusterSpec of actuator i and its TAM column [f; p × f + t] (body frame, per unit ctrl)."""
    name = model.actuator(i).name or f"actuator {i}"
    site, refsite = (int(k) for k in model.actuator_trnid[i])
    if int(model.site_bodyid[site]) != body:
        raise ModelError(f"{src}: thruster '{name}' uses a site that is not on the vehicle body")
    if refsite >= 0:
        raise ModelError(
            f"{src}: thruster '{name}': a site transmission with refsite is not supported"
        )
    direct = (
        model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_NONE
        and model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
        and model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
    )
    if not direct:
        raise ModelError(f"{src}: thruster '{name}' must be a direct force actuator (<motor>)")
    gain = float(model.actuator_gainprm[i, 0])

    # force gear[:3] and torque gear[3:] in the site frame, applied at the site
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.site_quat[site])
    R = R.reshape(3, 3)
    p = np.array(model.site_pos[site], dtype=float)
    gear = np.array(model.actuator_gear[i], dtype=float)
    f = gain * (R @ gear[:3])
    column = np.concatenate([f, gain * (R @ gear[3:]) + np.cross(p, f)])
    norm = float(np.linalg.norm(f))
    direction = f / norm if norm > 0.0 else np.zeros(3)

    lo, hi = -np.inf, np.inf
    if model.actuator_ctrllimited[i]:
        lo, hi = (float(v) for v in model.actuator_ctrlrange[i])
    if model.actuator_forcelimited[i] and gain > 0.0:
        flo, fhi = (float(v) / gain for v in model.actuator_forcerange[i])
        lo, hi = max(lo, flo), min(hi, fhi)

    fields = np.zeros(len(USER_FIELDS))
    nu = min(int(model.nuser_actuator), len(USER_FIELDS))
    fields[:nu] = model.actuator_user[i, :nu]
    dz_lo, dz_hi, tc, code, d, dyn = (float(v) for v in fields[:6])
    b1, b0, a2, a1, a0 = (float(v) for v in fields[6:11])
    where = f"{src}: thruster '{name}'"
    if code not in tm.MODEL_NAMES:
        known = ", ".join(f"{v} = {k}" for k, v in tm.MODELS.items())
        raise ModelError(f"{where}: unknown thruster model {code:g} (user field 4: {known})")
    kind = tm.MODEL_NAMES[int(code)]
    if nu < 6:  # older layout (3 fields): a first-order lag of time_constant (0 = none)
        dyn = float(tm.DYN_FIRST_ORDER)
    if dyn not in tm.DYNAMICS:
        raise ModelError(
            f"{where}: unknown dynamics {dyn:g} (user field 6: 0 = none, 1 = first-order, "
            "3 = third-order K(s))"
        )
    dyn = int(dyn)
    if tc < 0.0:
        raise ModelError(f"{where}: time constant {tc:g} s must be >= 0")
    num: tuple = ()
    den: tuple = ()
    if any(v != 0.0 for v in (b1, b0, a2, a1, a0)):
        num, den = (b1, b0), (1.0, a2, a1, a0)
        try:
            tau_k = tm.dominant_time_constant(den)
        except ValueError:
            raise ModelError(f"{where}: K(s) (user fields 7-11) has an unstable pole") from None
        if a0 <= 0.0 or abs(b0 / a0 - 1.0) > 1e-9:
            raise ModelError(
                f"{where}: K(s) (user fields 7-11) must have unity DC gain (b0 = a0), "
                f"got b0/a0 = {b0 / a0 if a0 else float('inf'):g}"
            )
    if dyn == tm.DYN_THIRD_ORDER:
        if nu < len(USER_FIELDS) or not den:
            raise ModelError(
                f"{where}: dynamics 3 needs K(s) in user fields 7-11 "
                f'(<size nuser_actuator="{len(USER_FIELDS)}"/>)'
            )
        if tc != 0.0:
            raise ModelError(
                f"{where}: time_constant (user field 3) must be 0 with dynamics 3: "
                "it is derived from K(s)"
            )
        tc = tau_k
    elif dyn == tm.DYN_FIRST_ORDER:
        if tc == 0.0 and den:
            tc = tau_k  # K(s)'s dominant first-order lag
    else:
        tc = 0.0
    if kind == "t200":
        if dz_lo != 0.0 or dz_hi != 0.0:
            raise ModelError(
                f"{where}: a t200 has its dead-band in user field 5 (command units); "
                "dead-zone fields 1-2 (N) must be 0"
            )
        if not 0.0 <= d < 1.0:
            raise ModelError(f"{where}: t200 dead-band {d:g} must be in [0, 1) (user field 5)")
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < 0.0 < hi):
            raise ModelError(
                f'{where}: a t200 needs ctrlrange="-reverse forward" (N) with reverse, forward > 0'
            )
        dz_lo, dz_hi = d * lo, d * hi  # the linear-equivalent dead-zone (N)
    else:
        if d != 0.0:
            raise ModelError(f"{where}: dead-band (user field 5) is for t200 thrusters only")
        d = 0.0
    if dz_lo > 0.0 or dz_hi < 0.0:
        raise ModelError(f"{where}: dead-zone [{dz_lo:g}, {dz_hi:g}] needs lower <= 0 <= upper")

    spec = ThrusterSpec(
        name=name,
        actuator_id=i,
        site_name=model.site(site).name,
        position=_frozen(p),
        direction=_frozen(direction),
        min_thrust=lo,
        max_thrust=hi,
        deadzone_lower=dz_lo,
        deadzone_upper=dz_hi,
        time_constant=tc,
        model=kind,
        deadband_command=d,
        dynamics=dyn,
        tf_num=num,
        tf_den=den,
        gain=gain,
    )
    return spec, column


def _refuse_fluid_model(model: mujoco.MjModel, src: str) -> None:
    """ModelError when MuJoCo's own fluid model is on: its drag (and, for fluidshape, its
    added-mass terms) would be added to Fossen's, which the project applies itself."""
    why = "MuJoCo's fluid model would add its drag to Fossen's damping (set it to 0)"
    for attr in ("density", "viscosity"):
        value = float(getattr(model.opt, attr))
        if value != 0.0:
            raise ModelError(f'{src}: <option {attr}="{value:g}">: {why}')
    for gid in range(model.ngeom):
        if model.geom_fluid[gid, 0] != 0.0:  # fluidshape="ellipsoid"
            name = model.geom(gid).name or f"geom {gid}"
            raise ModelError(
                f"{src}: geom '{name}' has fluidshape=\"ellipsoid\": MuJoCo's ellipsoid fluid "
                "model would add its drag and added-mass forces to Fossen's (remove it)"
            )


def describe(model: mujoco.MjModel, model_path=None) -> VehicleDescription:
    """Read the vehicle's Fossen parameters, thrusters and TAM from a compiled model.

    The rigid body is the free body's own ``<inertial>`` (child bodies must be massless). Raises
    ModelError (one line, naming ``model_path``) when the model is not a usable vehicle.
    """
    src = str(model_path) if model_path is not None else "<model>"
    body, joint = _vehicle_body(model, src)

    mass = float(model.body_mass[body])
    children = float(model.body_subtreemass[body]) - mass
    if children > 1e-6 * mass:  # tiny helper bodies (e.g. a buoyancy site) are tolerated
        raise ModelError(
            f"{src}: child bodies of '{model.body(body).name}' carry {children:g} kg; "
            "M_RB is the vehicle body's own inertial (not supported)"
        )
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.body_iquat[body])
    R = R.reshape(3, 3)
    inertia = R @ np.diag(model.body_inertia[body]) @ R.T  # about the CG, body axes
    inertia = 0.5 * (inertia + inertia.T)  # exactly symmetric (round-off of the rotation)
    r_g = np.array(model.body_ipos[body], dtype=float)

    gravity = np.array(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gravity))
    if g > 0.0 and not np.allclose(gravity / g, [0.0, 0.0, 1.0]):
        raise ModelError(f"{src}: gravity {gravity.tolist()} must point along +z (NED world)")

    _refuse_fluid_model(model, src)

    missing = [
        f'<numeric name="{name}" size="{size}">'
        for name, size in NUMERICS.items()
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name) < 0
    ]
    if missing:
        raise ModelError(f"{src}: missing <custom> " + ", ".join(missing))
    num = {name: _numeric(model, name, size, src) for name, size in NUMERICS.items()}
    for name in ("damping_linear", "damping_quadratic"):
        if np.any(num[name] < 0.0):
            raise ModelError(f"{src}: numeric '{name}' must be >= 0 (positive coefficients)")
    volume = float(num["volume"][0])
    rho = float(num["fluid_density"][0])

    thrusters, columns = [], []
    for i in range(model.nu):
        if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_SITE:
            continue
        spec, column = _thruster(model, i, body, src)
        thrusters.append(spec)
        columns.append(column)
    body_name = model.body(body).name
    if not thrusters:
        raise ModelError(f"{src}: no thrusters (actuators with a site on body '{body_name}')")
    tam = np.column_stack(columns)
    r_b = num["center_of_buoyancy"]
    stiffness = restoring_stiffness(mass * g, rho * g * volume, r_g, r_b)
    actuated = classify_dofs(tam, stiffness, src)

    return VehicleDescription(
        model_path=str(model_path) if model_path is not None else None,
        body_name=body_name,
        body_id=body,
        qpos_adr=int(model.jnt_qposadr[joint]),
        qvel_adr=int(model.jnt_dofadr[joint]),
        timestep=float(model.opt.timestep),
        mass=mass,
        inertia=_frozen(inertia),
        r_g=_frozen(r_g),
        r_b=_frozen(num["center_of_buoyancy"]),
        volume=volume,
        rho=rho,
        g=g,
        weight=mass * g,
        buoyancy=rho * g * volume,
        M_RB=_frozen(rigid_body_mass_matrix(mass, inertia, r_g)),
        M_A=_frozen(num["added_mass"].reshape(6, 6)),
        D_l=_frozen(num["damping_linear"]),
        D_q=_frozen(num["damping_quadratic"]),
        thrusters=tuple(thrusters),
        tam=_frozen(tam),
        actuated=actuated,
    )


def _matrix(rows: np.ndarray, labels=None, fmt: str = "{:11.4g}") -> list[str]:
    out = []
    for k, row in enumerate(np.atleast_2d(rows)):
        head = f"  {labels[k]:>2} " if labels else "  "
        out.append(head + " ".join(fmt.format(v + 0.0) for v in row))  # + 0.0: no "-0"
    return out


def _model_text(t: ThrusterSpec) -> str:
    dyn = {
        tm.DYN_NONE: "no lag",
        tm.DYN_FIRST_ORDER: f"lag {t.time_constant:.3g} s" if t.time_constant else "no lag",
        tm.DYN_THIRD_ORDER: "K(s) 3rd order",
    }[t.dynamics]
    if t.model == "t200":
        return f"t200 |u|<={t.deadband_command:g} dead, {dyn}"
    return f"linear, {dyn}"


def format_report(desc: VehicleDescription) -> str:
    """Human-readable summary of the description (``uvdp model`` without ``--json``)."""
    vec = " ".join
    lines = [
        f"vehicle '{desc.body_name}' from {desc.model_path or '<model>'}  (NED/FRD, SI)",
        f"  mass {desc.mass:.6g} kg   volume {desc.volume:.6g} m^3   rho {desc.rho:.6g} kg/m^3"
        f"   g {desc.g:.6g} m/s^2   timestep {desc.timestep:g} s",
        f"  weight W {desc.weight:.2f} N   buoyancy B {desc.buoyancy:.2f} N"
        f"   B - W {desc.buoyancy - desc.weight:+.2f} N",
        "  r_g "
        + vec(f"{v:+.4f}" for v in desc.r_g)
        + " m   r_b "
        + vec(f"{v:+.4f}" for v in desc.r_b)
        + " m",
        "inertia about the CG (kg m^2):",
        *_matrix(desc.inertia),
        "M_RB about the body origin (Fossen eq. 3.44):",
        *_matrix(desc.M_RB, DOF_LABELS),
        "added mass M_A:",
        *_matrix(desc.M_A, DOF_LABELS),
        "damping (positive): D = diag(D_l) + diag(D_q)|nu_r|",
        "  D_l " + vec(f"{v:10.6g}" for v in desc.D_l),
        "  D_q " + vec(f"{v:10.6g}" for v in desc.D_q),
        f"thrusters ({desc.n_thrusters}):",
        f"  {'name':<14}{'position (m)':>26}  {'direction':>26}  {'min/max (N)':>15}"
        f"  {'dead-zone (N)':>15}  {'tau (s)':>7}  model",
    ]
    for t in desc.thrusters:
        lines.append(
            f"  {t.name:<14}{vec(f'{v:+8.4f}' for v in t.position):>26}"
            f"  {vec(f'{v:+8.4f}' for v in t.direction):>26}"
            f"  {f'{t.min_thrust:g}/{t.max_thrust:g}':>15}"
            f"  {f'{t.deadzone_lower:.3g}/{t.deadzone_upper:.3g}':>15}  {t.time_constant:7.3g}"
            f"  {_model_text(t)}"
        )
    rank = int(np.linalg.matrix_rank(desc.tam))
    lines.append(f"thrust allocation matrix (tau = TAM u), rank {rank}:")
    lines.extend(_matrix(desc.tam, DOF_LABELS, "{:+9.5f}"))
    periods = desc.natural_periods
    G = desc.restoring_stiffness
    lines.append("actuated DOFs: " + " ".join(desc.actuated_dofs))
    if desc.passive_dofs:
        lines.append(
            "passive DOFs (held by the righting moment): "
            + ", ".join(
                f"{n} (G {G[DOF_NAMES.index(n)]:.4g} N m/rad, natural period {periods[n]:.4g} s)"
                for n in desc.passive_dofs
            )
        )
    else:
        lines.append("passive DOFs: none")
    if periods:
        lines.append(
            "righting natural periods 2 pi sqrt((M_RB+M_A)_ii / G_ii): "
            + ", ".join(f"{n} {T:.4g} s" for n, T in periods.items())
        )
    limits = desc.step_limits
    if limits:
        mode = min(limits.items(), key=lambda kv: kv[1])[0]
        div = ROTOR_STEP_DIVISOR if mode.startswith("rotor_") else STEP_DIVISOR
        lines.append(
            f"largest physics step for accuracy: {desc.max_timestep:.3g} s (fastest mode "
            f"{mode} {desc.time_constants[mode]:.4g} s / {div:g}; the file's timestep "
            f"{desc.timestep:g} s)"
        )
    return "\n".join(lines)


def check(path) -> tuple[VehicleDescription, str]:
    """Validate a user's MJCF as a vehicle (``uvdp model --check``): (description, one-line OK).

    On top of ``describe``: the free body has an explicit ``<inertial>`` with positive mass and
    inertia (else MuJoCo would take them from the display geoms), volume, density and g are > 0,
    M_A is symmetric and M_RB + M_A positive definite. Raises ModelError, one line naming the file.
    """
    p = Path(path)
    model = load_model(p)
    src = str(p)
    body, _ = _vehicle_body(model, src)
    name = model.body(body).name
    try:
        spec = mujoco.MjSpec.from_file(str(p))
        sbody = spec.body(name) if name else None
        explicit = bool(sbody.explicitinertial) if sbody is not None else True
    except Exception:  # noqa: BLE001 - the compiled model is authoritative; the spec only adds info
        explicit = True
    if not explicit:
        raise ModelError(
            f"{src}: body '{name}' has no <inertial> (mass and inertia would come from its geoms)"
        )
    desc = describe(model, p)
    if not desc.mass > 0.0 or np.linalg.eigvalsh(desc.inertia).min() <= 0.0:
        raise ModelError(f"{src}: body '{name}' needs a mass and an inertia > 0")
    for label, value in (("volume", desc.volume), ("fluid_density", desc.rho)):
        if not value > 0.0:
            raise ModelError(f"{src}: numeric '{label}' must be > 0, got {value:g}")
    if not desc.g > 0.0:
        raise ModelError(f'{src}: <option gravity="0 0 g"> needs g > 0 (NED: down is +z)')
    scale = max(1.0, float(np.abs(desc.M_A).max()))
    if np.abs(desc.M_A - desc.M_A.T).max() > 1e-9 * scale:
        raise ModelError(f"{src}: numeric 'added_mass' must be symmetric (M_A = M_A^T)")
    if np.linalg.eigvalsh(desc.M_RB + desc.M_A).min() <= 0.0:
        raise ModelError(f"{src}: M_RB + M_A is not positive definite")
    models = sorted({t.model for t in desc.thrusters})
    summary = (
        f"{src}: OK: vehicle '{desc.body_name}', {desc.mass:g} kg, "
        f"B - W {desc.buoyancy - desc.weight:+.3g} N, {desc.n_thrusters} thrusters "
        f"({', '.join(models)}), TAM rank {int(np.linalg.matrix_rank(desc.tam))}"
        + (f", passive {' '.join(desc.passive_dofs)}" if desc.passive_dofs else "")
        + f", max timestep {desc.max_timestep:.3g} s"
    )
    return desc, summary


# -- the checks a run makes on its vehicle (uvdp_mj.simulation.sim.build) -------------------------------------
def timestep_warning(desc: VehicleDescription, timestep: float) -> str | None:
    """A one-line warning when ``sim.timestep`` exceeds the vehicle's ``max_timestep``."""
    h_max = desc.max_timestep
    if not timestep > h_max * (1.0 + 1e-9):
        return None
    mode = min(desc.step_limits.items(), key=lambda kv: kv[1])[0]
    return (
        f"sim.timestep = {timestep:g} s is larger than {h_max:.3g} s, the largest step for "
        f"this vehicle's accuracy (from its fastest mode, {mode} = "
        f"{desc.time_constants[mode]:.3g} s; uvdp model)"
    )


def passive_reference_warning(desc: VehicleDescription, poses: np.ndarray) -> str | None:
    """A one-line warning when a reference pose (m, rad; rows of 6) asks a passive DOF for a
    non-zero value: nothing actuates it, the righting moment holds it near 0."""
    bad = [
        (DOF_NAMES[i], float(np.rad2deg(np.abs(poses[:, i]).max())))
        for i in range(6)
        if not desc.actuated[i] and np.abs(poses[:, i]).max() > 1e-9
    ]
    if not bad:
        return None
    asks = ", ".join(f"{name} {deg:g} deg" for name, deg in bad)
    return (
        f"reference: asks the passive DOF(s) {asks}, which no thruster actuates on this "
        f"vehicle (actuated: {' '.join(desc.actuated_dofs)}); the righting moment holds them "
        "near 0"
    )


def fault_rank_error(desc: VehicleDescription, lost: list[tuple[float, int]]) -> str | None:
    """A one-line error when thrusters lost by faults (a list of (time s, thruster column),
    in time order: off, stuck or efficiency 0) leave the actuated DOFs without full rank: the
    allocation could no longer set them independently (such a run is refused, not simulated)."""
    A = desc.actuated_mask
    need = int(A.sum())
    cols = np.ones(desc.n_thrusters, bool)
    for at, j in lost:
        cols[j] = False
        B = desc.tam[A][:, cols]
        rank = int(np.linalg.matrix_rank(B)) if cols.any() else 0
        if rank < need:
            U, _, _ = np.linalg.svd(B if cols.any() else np.zeros((need, 1)))
            n = np.zeros(6)
            n[A] = U[:, -1]
            return (
                f"plant.faults: without thruster '{desc.thrusters[j].name}' (at {at:g} s) the thrusters "
                f"can no longer set {_direction_text(n)} (rank {rank} < {need} actuated DOFs); "
                "not supported"
            )
    return None
