"""The tether: a lumped-mass umbilical between an anchor and the vehicle's attach point.

Model (world frame NED, SI units; DESIGN.md §1). The tether of unstretched length L is cut into
N segments of unstretched length l₀ = L/N between N + 1 nodes: node 0 is the **anchor** (fixed, or
moving along a given trajectory), node N the vehicle's **attach point** (kinematically driven by
the vehicle), nodes 1 … N−1 are free point masses. Per segment j (nodes j, j+1), e = p_{j+1} − p_j,
l = |e|, t = e/l:

    axial tension   T_j = max(0, EA (l − l₀)/l₀ + c_ax l̇)  if l > l₀, else 0   (tension only)
                    with l̇ = (v_{j+1} − v_j)·t and c_ax = 2 ζ_ax √(k m) (N·s/m), k = EA/l₀,
                    m = μ l₀: ζ_ax is the damping ratio of one segment's axial mode
    on node j: +T_j t,   on node j+1: −T_j t

Per node i, with its tangent q_i (the unit vector of p_{i+1} − p_{i−1}; the adjacent segment's at
an end), its lumped length λ_i = ½(l_{i−1} + l_i) (current lengths; ½ l at an end) and
λ₀_i = l₀ (½ l₀ at an end) unstretched, and the submerged fraction s_i = clip(½ + z_i/d, 0, 1)
(0 above the mean free surface z = 0, 1 below it, linear over one diameter):

    weight          μ λ₀ g e_z                                  (μ = mass per length in air)
    buoyancy        −s ρ A λ₀ g e_z                             (A = π d²/4)
    Morison drag    −½ ρ d λ s (C_n |v_n| v_n + C_t |v_t| v_t)   on v_r = v_i − u_i (u_i: the fluid
                    velocity at the node, supplied by the caller), v_t = (v_r·q) q, v_n = v_r − v_t
    mass            M_i = μ λ₀ I + ρ A λ₀ (C_an (I − q qᵀ) + C_at q qᵀ)   (added mass of a cylinder:
                    C_an = 1 normal to the axis, C_at = 0 along it), with the velocity-quadratic
                    terms of the turning added mass from Lagrange's equations
                    (:func:`added_mass_terms`; the Kirchhoff form of the vehicle's C_A(ν_r)ν_r)

C_t is referred to the diameter d (as in von Benzon et al. 2022 and its re-implementation; a
coefficient referred to the wetted perimeter π d is π times smaller). M_i⁻¹ is closed-form:
(I − q qᵀ)/(μλ₀ + C_an ρAλ₀) + q qᵀ/(μλ₀ + C_at ρAλ₀).

Integration: semi-implicit (symplectic) Euler, ``n_sub`` substeps per physics step h
(v ← v + h_s M⁻¹F(p, v);  p ← p + h_s v). With drag and damping off and an isotropic added mass
it is symplectic: the energy error stays bounded (0.05 % of a 60 s swing's energy,
tests/test_tether.py); the velocity-quadratic terms of the anisotropic added mass are explicit,
which costs that property slightly (0.6 %). The stability limit is set by the stiffest mode, the
axial chain mode ω_max ≈ 2 √(k/m_t) (m_t = μ l₀ + C_at ρ A l₀):
h_s ≤ (2/ω_max)(√(1+ζ²) − ζ) with the top mode's damping ratio ζ = 2ζ_ax √(μl₀/m_t);
:func:`substeps` takes ``safety`` (default 0.8) of that bound. Measured (tools/tether_bench.py,
20 segments, bisection over 3 s with the attach point oscillating in a 0.3 m/s current): the
estimate is conservative — BlueROV2 set 1.10 ms estimated vs 1.43 ms measured on a taut chain
(2.0 ms sagging), RexROV set 0.83 vs 1.05 ms, an armoured umbilical (EA 1e8 N) 0.59 vs 0.74 ms;
at h = 1 ms that is 2, 2 and 3 substeps. During the substeps the anchor and the attach point
move with their velocities at the start of the step; the fluid velocity per node is held.
Why not an implicit step: the bound is 0.5–1.5 ms for these cables (2–3 substeps of a 1 ms
step, ≈ 0.7–0.9 µs per substep for 20 segments on an unloaded core), so the explicit step is
cheaper than one block-tridiagonal 3×3 solve per step, and, unlike backward Euler, it does not
damp the pendulum modes (backward Euler loses ≈ h ω² of their energy per unit time, ≈ 6 % per
minute for a 1 rad/s swing at 1 ms). An implicit axial step pays off only once the explicit
bound falls below ≈ 0.2 ms (k/m_t ≳ 2e7 s⁻², e.g. a steel wire rope cut into short segments).

Force on the vehicle: the force on the attach node (the last segment's tension + the last
half-segment's weight, buoyancy and drag), averaged over the substeps (the impulse the tether
delivers over the step), world NED. :func:`body_wrench` turns it into the body-frame wrench
about the body origin, [Rᵀ f ; r_a × Rᵀ f]. Not modelled: the inertia of the half segment
carried by the vehicle (≤ μ l₀/2, a few grams for the BlueROV2 tether), bending and torsion
stiffness, the fluid's acceleration (Froude–Krylov and added-mass inertia in waves), the sea bed,
and the tether's contact with itself or the vehicle.

Parameter sets (``PARAMETER_SETS``; TOML for ``[plant.tether]``)::

    # BlueROV2 + Fathom slim tether (von Benzon et al. 2022, J. Mar. Sci. Eng. 10, 1898)
    [plant.tether]
    length = 35.0            # m
    segments = 20
    diameter = 0.0075        # m (Blue Robotics Fathom: 7.6 mm)
    mass_per_length = 0.043  # kg/m in air (≈ neutral in fresh water: ρA = 0.0442 kg/m at 1000)
    EA = 5.0e4               # N (breaking 1.56 kN at ≈ 3 % strain of the aramid strength member)
    cd_normal = 1.2
    cd_tangential = 0.01
    attach = [-0.2, 0.0, 0.0]
    anchor = [0.0, 0.0, 0.0]

    # RexROV work-class soft umbilical (an engineering estimate: see PARAMETER_SETS)
    [plant.tether]
    length = 100.0
    segments = 20
    diameter = 0.030
    mass_per_length = 1.2
    EA = 2.0e7
    cd_normal = 1.2
    cd_tangential = 0.01
    attach = [-1.3, 0.0, -0.8]
    anchor = [0.0, 0.0, 0.0]

(sources and derivations in ``PARAMETER_SETS`` below.)
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from numba import njit
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    Strict,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics.ocean import wave_kinematics
from uvdp_mj.physics.tether_layout import (
    P_CAN,
    P_CAT,
    P_CAX,
    P_CDN,
    P_CDT,
    P_D,
    P_EA,
    P_G,
    P_L0,
    P_MU,
    P_NSUB,
    P_RHO,
    P_SIZE,
)

G = 9.81  # m/s², the MJCF's gravity (DESIGN.md §1)

# -- the packed parameter vector of the kernels -----------------------------------------------------
# (P_*: declared in tether_layout, which the loop state's schema reads without importing numba)

# -- configuration ----------------------------------------------------------------------------------
#: a coordinate or time of the tether's tables: finite, within ±1e7 (m or s; the scenario's
#: own bounds are tighter: its positions ±1e4 m, its durations ≤ 1e7 s)
Float = Annotated[float, Strict(), Field(ge=-1e7, le=1e7, allow_inf_nan=False)]
Vec3 = Annotated[tuple[Float, ...], Field(min_length=3, max_length=3)]
Row4 = Annotated[tuple[Float, ...], Field(min_length=4, max_length=4)]

#: the attach point must lie within this distance of the body origin (m): larger than any ROV
ATTACH_MAX = 10.0


class TetherConfig(BaseModel):
    """[plant.tether]: a lumped-mass tether from an anchor to the vehicle (module docstring).

    Units and accepted ranges:

    - ``length`` (m, 0 < L ≤ 20 000), ``segments`` (1 … 500), ``diameter`` (m, 0 < d ≤ 1),
      ``mass_per_length`` (kg/m in air, 0 < μ ≤ 1000), ``EA`` (N, 0 < EA ≤ 1e11);
    - ``axial_damping`` (the damping ratio ζ of one segment's axial mode, 0 … 2; default 0.2: the
      lumped model's axial modes are numerical, well above any physical frequency of interest);
    - ``cd_normal`` (0 … 10, default 1.2), ``cd_tangential`` (0 … 1, default 0.01; referred to d),
      ``ca_normal`` (added-mass coefficient normal to the axis, 0 … 5, default 1), ``ca_tangential``
      (0 … 5, default 0);
    - ``attach`` (body frame FRD, m, within ``ATTACH_MAX`` = 10 m of the body origin);
    - ``anchor`` (world NED, m) — or ``anchor_trajectory`` = [[t, x, y, z], …] (s, m; strictly
      increasing t; piecewise linear, held before the first and after the last row);
    - ``initial_shape``: ``"catenary"`` (default: the elastic catenary of the submerged weight in
      the vertical plane through the two ends; a straight line when the weight is ≈ 0 or the
      ends are too far apart), ``"straight"`` (nodes evenly on the chord), ``"relaxed"`` (the
      catenary, then settled in the initial fluid for ``relax_time`` s with the ends held);
    - ``relax_time`` (s, ≥ 0, default 60), ``rho`` (kg/m³; None: the vehicle model's
      ``fluid_density``), ``safety`` (fraction of the explicit stability limit, 0 < s ≤ 1).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=False)

    length: Annotated[float, Strict(), Field(gt=0, le=20_000.0, allow_inf_nan=False)] = Field(
        description="unstretched length of the tether", json_schema_extra={"unit": "m"}
    )
    segments: Annotated[StrictInt, Field(ge=1, le=500)] = Field(
        20, description="number of lumped-mass segments", json_schema_extra={"unit": "—"}
    )
    diameter: Annotated[float, Strict(), Field(gt=0, le=1.0, allow_inf_nan=False)] = Field(
        description="outer diameter (buoyancy, drag, added mass)", json_schema_extra={"unit": "m"}
    )
    mass_per_length: Annotated[float, Strict(), Field(gt=0, le=1000.0, allow_inf_nan=False)] = (
        Field(description="mass per length in air", json_schema_extra={"unit": "kg/m"})
    )
    EA: Annotated[float, Strict(), Field(gt=0, le=1e11, allow_inf_nan=False)] = Field(
        description="axial stiffness (Young's modulus × area of the strength member)",
        json_schema_extra={"unit": "N"},
    )
    axial_damping: Annotated[float, Strict(), Field(ge=0, le=2.0, allow_inf_nan=False)] = Field(
        0.2,
        description="damping ratio of one segment's axial mode",
        json_schema_extra={"unit": "—"},
    )
    cd_normal: Annotated[float, Strict(), Field(ge=0, le=10.0, allow_inf_nan=False)] = Field(
        1.2,
        description="drag coefficient normal to the axis (referred to the diameter)",
        json_schema_extra={"unit": "—"},
    )
    cd_tangential: Annotated[float, Strict(), Field(ge=0, le=1.0, allow_inf_nan=False)] = Field(
        0.01,
        description="drag coefficient along the axis (referred to the diameter)",
        json_schema_extra={"unit": "—"},
    )
    ca_normal: Annotated[float, Strict(), Field(ge=0, le=5.0, allow_inf_nan=False)] = Field(
        1.0,
        description="added-mass coefficient normal to the axis",
        json_schema_extra={"unit": "—"},
    )
    ca_tangential: Annotated[float, Strict(), Field(ge=0, le=5.0, allow_inf_nan=False)] = Field(
        0.0, description="added-mass coefficient along the axis", json_schema_extra={"unit": "—"}
    )
    attach: Vec3 = Field(
        (0.0, 0.0, 0.0),
        description="attach point on the vehicle, body frame FRD (within 10 m of the origin)",
        json_schema_extra={"unit": "m"},
    )
    anchor: Vec3 = Field(
        (0.0, 0.0, 0.0), description="fixed anchor, world NED", json_schema_extra={"unit": "m"}
    )
    anchor_trajectory: list[Row4] | None = Field(
        None,
        description="a moving anchor instead: rows [t, x, y, z], piecewise linear",
        json_schema_extra={"unit": "s, m", "default_text": "fixed anchor"},
    )
    initial_shape: Literal["straight", "catenary", "relaxed"] = Field(
        "catenary",
        description="initial shape: straight, catenary or relaxed (settled in the initial fluid)",
        json_schema_extra={"unit": "—"},
    )
    relax_time: Annotated[float, Strict(), Field(ge=0, le=3600.0, allow_inf_nan=False)] = Field(
        60.0,
        description="settling time of the relaxed initial shape",
        json_schema_extra={"unit": "s"},
    )
    rho: Annotated[float, Strict(), Field(gt=0, le=2000.0, allow_inf_nan=False)] | None = Field(
        None,
        description="water density (default: the vehicle model's fluid_density)",
        json_schema_extra={"unit": "kg/m³", "default_text": "the model's"},
    )
    safety: Annotated[float, Strict(), Field(gt=0, le=1.0, allow_inf_nan=False)] = Field(
        0.8,
        description="fraction of the explicit stability limit the substeps keep",
        json_schema_extra={"unit": "—"},
    )

    # field validators: a pydantic error located at the key itself (scenario.py's error paths
    # then name plant.tether.attach, plant.tether.anchor_trajectory)
    @field_validator("attach")
    @classmethod
    def _attach_in_range(cls, v):
        r = math.sqrt(sum(a * a for a in v))
        if r > ATTACH_MAX:
            raise ValueError(
                f"{list(v)} is {r:.3g} m from the body origin (at most {ATTACH_MAX} m)"
            )
        return v

    @field_validator("anchor_trajectory")
    @classmethod
    def _trajectory_rows(cls, v):
        if v is None:
            return v
        if len(v) < 1:
            raise ValueError("needs at least one row [t, x, y, z]")
        ts = [r[0] for r in v]
        if any(b <= a for a, b in zip(ts, ts[1:], strict=False)):
            raise ValueError("the times must be strictly increasing")
        return v

    @model_validator(mode="after")
    def _checks(self):
        if self.anchor_trajectory is not None and "anchor" in self.model_fields_set:
            raise ValueError("anchor_trajectory: give anchor or anchor_trajectory, not both")
        return self

    # -- derived -----------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, where: str = "plant.tether") -> TetherConfig:
        """Validate a ``[plant.tether]`` table; errors → :class:`UvdpInputError` naming the key."""
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(p) for p in err["loc"])
            msg = err["msg"].removeprefix("Value error, ")
            if not loc and ":" in msg:  # the model validator names its key in the message
                loc, msg = msg.split(":", 1)
                msg = msg.strip()
            raise UvdpInputError(f"{where}.{loc}: {msg}" if loc else f"{where}: {msg}") from None

    def anchor_table(self) -> np.ndarray:
        """(n, 4) float64 rows [t, x, y, z] for :func:`anchor_state` (one row: a fixed anchor)."""
        if self.anchor_trajectory is None:
            return np.array([[0.0, *self.anchor]], dtype=float)
        return np.array(self.anchor_trajectory, dtype=float)

    def params(self, h: float, rho: float | None = None, g: float = G) -> np.ndarray:
        """The kernels' packed parameter vector (P_SIZE) for a physics step h (s)."""
        rho = float(self.rho if self.rho is not None else (1028.0 if rho is None else rho))
        n = self.segments
        l0 = self.length / n
        m = self.mass_per_length * l0
        k = self.EA / l0
        P = np.zeros(P_SIZE)
        P[P_L0] = l0
        P[P_EA] = self.EA
        P[P_CAX] = 2.0 * self.axial_damping * math.sqrt(k * m)
        P[P_MU] = self.mass_per_length
        P[P_RHO] = rho
        P[P_D] = self.diameter
        P[P_CDN] = self.cd_normal
        P[P_CDT] = self.cd_tangential
        P[P_CAN] = self.ca_normal
        P[P_CAT] = self.ca_tangential
        P[P_G] = g
        P[P_NSUB] = substeps(self, h, rho, self.safety)
        return P

    def check_reach(self, attach_world, t: float = 0.0, where: str = "plant.tether") -> None:
        """UvdpInputError naming ``length`` if the anchor is farther than L from the attach point."""
        p = np.empty(3)
        v = np.empty(3)
        anchor_state(self.anchor_table(), t, p, v)
        dist = float(np.linalg.norm(np.asarray(attach_world, float) - p))
        if dist > self.length:
            raise UvdpInputError(
                f"{where}.length: {self.length} m cannot reach: the attach point starts "
                f"{dist:.4g} m from the anchor"
            )


def stable_step(cfg: TetherConfig, rho: float = 1028.0) -> float:
    """The estimated stability limit (s) of one substep: (2/ω_max)(√(1+ζ²) − ζ), ω_max = 2√(k/m_t).

    Semi-implicit Euler on ẍ + 2ζωẋ + ω²x = 0 is stable for ωh ≤ 2(√(1+ζ²) − ζ) (the eigenvalues of
    its one-step map; ζ = 0: ωh ≤ 2); the chain's top mode has ζ_top = 2ζ_ax√(m/m_t).
    """
    l0 = cfg.length / cfg.segments
    A = math.pi * cfg.diameter**2 / 4.0
    m_t = (cfg.mass_per_length + cfg.ca_tangential * rho * A) * l0
    k = cfg.EA / l0
    # the chain's top (alternating) mode: stiffness 4k and damping 4c on m_t, c = 2ζ√(k m),
    # so ω = 2√(k/m_t) and its damping ratio is c/√(k m_t) = 2ζ√(m/m_t)
    w = 2.0 * math.sqrt(k / m_t)
    zeta = 2.0 * cfg.axial_damping * math.sqrt(cfg.mass_per_length * l0 / m_t)
    return 2.0 / w * (math.sqrt(1.0 + zeta * zeta) - zeta)


def substeps(cfg: TetherConfig, h: float, rho: float = 1028.0, safety: float = 0.8) -> int:
    """Substeps per physics step h: ⌈h / (safety · stable_step)⌉ (at least 1; 1 for a single
    segment, which has no free node)."""
    if cfg.segments == 1:
        return 1
    return max(1, math.ceil(h / (safety * stable_step(cfg, rho)) - 1e-12))


# ==================================================================================================
# Kernels (numba)
# ==================================================================================================
@njit(cache=True)
def anchor_state(traj, t, p_out, v_out):
    """Anchor position and velocity at t from rows [t, x, y, z] (piecewise linear, held at ends)."""
    n = traj.shape[0]
    if n == 1 or t <= traj[0, 0]:
        for i in range(3):
            p_out[i] = traj[0, 1 + i]
            v_out[i] = 0.0
        return
    if t >= traj[n - 1, 0]:
        for i in range(3):
            p_out[i] = traj[n - 1, 1 + i]
            v_out[i] = 0.0
        return
    j = 0
    while traj[j + 1, 0] < t:
        j += 1
    dt = traj[j + 1, 0] - traj[j, 0]
    a = (t - traj[j, 0]) / dt
    for i in range(3):
        d = traj[j + 1, 1 + i] - traj[j, 1 + i]
        p_out[i] = traj[j, 1 + i] + a * d
        v_out[i] = d / dt


@njit(cache=True)
def tether_forces(pos, vel, fluid, P, force, tension, q, geo):
    """Force on every node (force, (N+1, 3), N) and the segments' tensions (tension, N, N).

    Axial springs (tension only) with axial damping, weight, buoyancy and Morison drag on the
    velocity relative to ``fluid`` ((N+1, 3) m/s, NED, the fluid at each node). Also leaves the
    node tangents in q (N+1, 3) and, in geo (N+1, 3), the segment lengths (column 0, rows < N)
    and the norms |p_{i+1} − p_{i−1}| of the internal nodes' chords (column 1).
    """
    n = pos.shape[0] - 1
    l0 = P[P_L0]
    ea = P[P_EA]
    cax = P[P_CAX]
    mu = P[P_MU]
    rho = P[P_RHO]
    d = P[P_D]
    cdn = P[P_CDN]
    cdt = P[P_CDT]
    g = P[P_G]
    area = math.pi * d * d * 0.25
    for i in range(n + 1):
        force[i, 0] = 0.0
        force[i, 1] = 0.0
        force[i, 2] = 0.0
    # segments: tension (force[j] += T t, force[j+1] −= T t)
    for j in range(n):
        ex = pos[j + 1, 0] - pos[j, 0]
        ey = pos[j + 1, 1] - pos[j, 1]
        ez = pos[j + 1, 2] - pos[j, 2]
        ln = math.sqrt(ex * ex + ey * ey + ez * ez)
        geo[j, 0] = ln
        T = 0.0
        if ln > l0:
            tx = ex / ln
            ty = ey / ln
            tz = ez / ln
            ldot = (
                (vel[j + 1, 0] - vel[j, 0]) * tx
                + (vel[j + 1, 1] - vel[j, 1]) * ty
                + (vel[j + 1, 2] - vel[j, 2]) * tz
            )
            T = ea * (ln - l0) / l0 + cax * ldot
            if T < 0.0:
                T = 0.0
            force[j, 0] += T * tx
            force[j, 1] += T * ty
            force[j, 2] += T * tz
            force[j + 1, 0] -= T * tx
            force[j + 1, 1] -= T * ty
            force[j + 1, 2] -= T * tz
        tension[j] = T
    # nodes: weight, buoyancy, drag
    for i in range(n + 1):
        if i == 0:
            qx = pos[1, 0] - pos[0, 0]
            qy = pos[1, 1] - pos[0, 1]
            qz = pos[1, 2] - pos[0, 2]
            lam = 0.5 * geo[0, 0]
            lam0 = 0.5 * l0
        elif i == n:
            qx = pos[n, 0] - pos[n - 1, 0]
            qy = pos[n, 1] - pos[n - 1, 1]
            qz = pos[n, 2] - pos[n - 1, 2]
            lam = 0.5 * geo[n - 1, 0]
            lam0 = 0.5 * l0
        else:
            qx = pos[i + 1, 0] - pos[i - 1, 0]
            qy = pos[i + 1, 1] - pos[i - 1, 1]
            qz = pos[i + 1, 2] - pos[i - 1, 2]
            lam = 0.5 * (geo[i - 1, 0] + geo[i, 0])
            lam0 = l0
        qn = math.sqrt(qx * qx + qy * qy + qz * qz)
        geo[i, 1] = qn
        if qn > 0.0:
            qx /= qn
            qy /= qn
            qz /= qn
        q[i, 0] = qx
        q[i, 1] = qy
        q[i, 2] = qz
        s = 0.5 + pos[i, 2] / d
        if s < 0.0:
            s = 0.0
        elif s > 1.0:
            s = 1.0
        force[i, 2] += (mu - s * rho * area) * lam0 * g
        rx = vel[i, 0] - fluid[i, 0]
        ry = vel[i, 1] - fluid[i, 1]
        rz = vel[i, 2] - fluid[i, 2]
        vt = rx * qx + ry * qy + rz * qz
        nx = rx - vt * qx
        ny = ry - vt * qy
        nz = rz - vt * qz
        vn = math.sqrt(nx * nx + ny * ny + nz * nz)
        c = 0.5 * rho * d * lam * s
        cn = c * cdn * vn
        ct = c * cdt * abs(vt) * vt
        force[i, 0] -= cn * nx + ct * qx
        force[i, 1] -= cn * ny + ct * qy
        force[i, 2] -= cn * nz + ct * qz


@njit(cache=True)
def added_mass_terms(vel, P, q, geo, force):
    """force[1:N] += the velocity-quadratic added-mass forces on the free nodes.

    The added mass of node i, M_a,i = ρAλ₀ (C_an (I − q qᵀ) + C_at q qᵀ), turns with its tangent
    q_i = r_i/|r_i|, r_i = p_{i+1} − p_{i−1} (q and |r| from :func:`tether_forces`). Lagrange's
    equations with the fluid's kinetic energy T_a = Σ ½ vᵀ M_a v (the Kirchhoff form the
    vehicle's C_A term comes from) add to M v̇ = F:
        − Ṁ_a,i v_i + g_{i−1} − g_{i+1},   Ṁ_a v = Δm [(q̇·v) q + (q·v) q̇],   q̇ = (I − q qᵀ) ṙ/|r|,
        g_j = Δm (q_j·v_j)(I − q_j q_jᵀ) v_j/|r_j|   (= ∂T_a,j/∂p_{j+1} = −∂T_a,j/∂p_{j−1}),
    Δm = ρAλ₀(C_at − C_an). Without them a turning tether with anisotropic added mass gains or
    loses energy (5 % of a 60 s swing; tests/test_tether.py). The node velocity v, not v − u, is
    used: in a steady current the potential-flow (Munk-type) static terms of v − u would shift
    the equilibrium away from the cross-flow (Morison) one, which the drag already represents.
    Two passes over the nodes (g_j of the previous node is carried), no scratch array.
    """
    n = vel.shape[0] - 1
    area = math.pi * P[P_D] * P[P_D] * 0.25
    dm = (P[P_CAT] - P[P_CAN]) * P[P_RHO] * area * P[P_L0]
    if dm == 0.0 or n < 2:
        return
    # g of nodes i−1, i, i+1 carried in scalars
    gpx = 0.0  # g_{i−1} (g_0 = 0: the anchor is not a free node)
    gpy = 0.0
    gpz = 0.0
    gx, gy, gz = _g_node(vel, q, geo, dm, 1)
    for i in range(1, n):
        if i + 1 < n:
            hx, hy, hz = _g_node(vel, q, geo, dm, i + 1)
        else:
            hx = 0.0  # g_N = 0: the attach point is not a free node
            hy = 0.0
            hz = 0.0
        rn = geo[i, 1]
        if rn > 0.0:
            qx = q[i, 0]
            qy = q[i, 1]
            qz = q[i, 2]
            dx = vel[i + 1, 0] - vel[i - 1, 0]
            dy = vel[i + 1, 1] - vel[i - 1, 1]
            dz = vel[i + 1, 2] - vel[i - 1, 2]
            dq = dx * qx + dy * qy + dz * qz
            qdx = (dx - dq * qx) / rn
            qdy = (dy - dq * qy) / rn
            qdz = (dz - dq * qz) / rn
            qu = qx * vel[i, 0] + qy * vel[i, 1] + qz * vel[i, 2]
            qdu = qdx * vel[i, 0] + qdy * vel[i, 1] + qdz * vel[i, 2]
            force[i, 0] -= dm * (qdu * qx + qu * qdx)
            force[i, 1] -= dm * (qdu * qy + qu * qdy)
            force[i, 2] -= dm * (qdu * qz + qu * qdz)
        force[i, 0] += gpx - hx
        force[i, 1] += gpy - hy
        force[i, 2] += gpz - hz
        gpx, gpy, gpz = gx, gy, gz
        gx, gy, gz = hx, hy, hz


@njit(cache=True, inline="always")
def _g_node(vel, q, geo, dm, j):
    """g_j = Δm (q_j·v_j)(I − q_j q_jᵀ) v_j / |r_j| (see :func:`added_mass_terms`)."""
    rn = geo[j, 1]
    if rn == 0.0:
        return 0.0, 0.0, 0.0
    qu = q[j, 0] * vel[j, 0] + q[j, 1] * vel[j, 1] + q[j, 2] * vel[j, 2]
    c = dm * qu / rn
    return (
        c * (vel[j, 0] - qu * q[j, 0]),
        c * (vel[j, 1] - qu * q[j, 1]),
        c * (vel[j, 2] - qu * q[j, 2]),
    )


@njit(cache=True)
def tether_step(
    pos, vel, fluid, P, anchor_p, anchor_v, attach_p, attach_v, h, f_out, work, tension
):
    """Advance the tether over one physics step h (s); f_out (3) ← the force on the vehicle (N, NED).

    pos, vel (N+1, 3): node states, updated in place (the end nodes are set from the anchor's and
    the attach point's position and velocity at the start of the step, moved with that velocity);
    fluid (N+1, 3): the fluid velocity at each node (held over the step); work (3, N+1, 3) and
    tension (N) scratch: work[0] is left with the last substep's force on each node (the
    anchor's reaction in work[0, 0]; the free nodes' including the added-mass terms), tension
    with its segment tensions. P[P_NSUB] substeps of semi-implicit Euler; f_out is the average
    over the substeps of the force on the attach node.
    """
    n = pos.shape[0] - 1
    force = work[0]
    q = work[1]
    geo = work[2]
    nsub = int(P[P_NSUB])
    hs = h / nsub
    l0 = P[P_L0]
    area = math.pi * P[P_D] * P[P_D] * 0.25
    m = P[P_MU] * l0
    inv_n = 1.0 / (m + P[P_CAN] * P[P_RHO] * area * l0)
    inv_t = 1.0 / (m + P[P_CAT] * P[P_RHO] * area * l0)
    dinv = inv_t - inv_n
    f_out[0] = 0.0
    f_out[1] = 0.0
    f_out[2] = 0.0
    w = 1.0 / nsub
    for s in range(nsub):
        tau = s * hs
        for k in range(3):
            pos[0, k] = anchor_p[k] + anchor_v[k] * tau
            vel[0, k] = anchor_v[k]
            pos[n, k] = attach_p[k] + attach_v[k] * tau
            vel[n, k] = attach_v[k]
        tether_forces(pos, vel, fluid, P, force, tension, q, geo)
        for k in range(3):
            f_out[k] += w * force[n, k]
        added_mass_terms(vel, P, q, geo, force)
        for i in range(1, n):
            fx = force[i, 0]
            fy = force[i, 1]
            fz = force[i, 2]
            fq = dinv * (fx * q[i, 0] + fy * q[i, 1] + fz * q[i, 2])
            vel[i, 0] += hs * (inv_n * fx + fq * q[i, 0])
            vel[i, 1] += hs * (inv_n * fy + fq * q[i, 1])
            vel[i, 2] += hs * (inv_n * fz + fq * q[i, 2])
        for i in range(1, n):
            pos[i, 0] += hs * vel[i, 0]
            pos[i, 1] += hs * vel[i, 1]
            pos[i, 2] += hs * vel[i, 2]
    for k in range(3):
        pos[0, k] = anchor_p[k] + anchor_v[k] * h
        pos[n, k] = attach_p[k] + attach_v[k] * h


@njit(cache=True)
def attach_point(R, p_body, v_world, omega_body, r_a, p_out, v_out):
    """World position and velocity of the attach point r_a (body): p + R r_a, v + R (ω × r_a)."""
    wx = omega_body[1] * r_a[2] - omega_body[2] * r_a[1]
    wy = omega_body[2] * r_a[0] - omega_body[0] * r_a[2]
    wz = omega_body[0] * r_a[1] - omega_body[1] * r_a[0]
    for i in range(3):
        p_out[i] = p_body[i] + R[i, 0] * r_a[0] + R[i, 1] * r_a[1] + R[i, 2] * r_a[2]
        v_out[i] = v_world[i] + R[i, 0] * wx + R[i, 1] * wy + R[i, 2] * wz


@njit(cache=True)
def body_wrench(R, r_a, f_world, out):
    """out (6) ← the body-frame wrench of f_world (NED) at r_a (body): [Rᵀf ; r_a × Rᵀf]."""
    fx = R[0, 0] * f_world[0] + R[1, 0] * f_world[1] + R[2, 0] * f_world[2]
    fy = R[0, 1] * f_world[0] + R[1, 1] * f_world[1] + R[2, 1] * f_world[2]
    fz = R[0, 2] * f_world[0] + R[1, 2] * f_world[1] + R[2, 2] * f_world[2]
    out[0] = fx
    out[1] = fy
    out[2] = fz
    out[3] = r_a[1] * fz - r_a[2] * fy
    out[4] = r_a[2] * fx - r_a[0] * fz
    out[5] = r_a[0] * fy - r_a[1] * fx


@njit(cache=True)
def tether_vehicle_step(
    R, p_body, v_world, omega_body, r_a, traj, t, h, pos, vel, fluid, P, work, tension, buf,
    f_world, wrench,
):  # fmt: skip
    """One physics step of the tether coupled to the vehicle (what the closed loop calls).

    R (3×3, body → NED, from qpos), p_body (NED), v_world (qvel[:3]), omega_body (qvel[3:6]) of
    the vehicle at t_k; r_a the attach point (body); traj the anchor rows [t, x, y, z]. Advances
    the tether from t_k to t_k + h and returns, for the step, f_world (3, N, NED: the force the
    tether applies at the attach point, the time series' ``tether_tension``) and wrench (6, the
    body-frame wrench about the body origin, to add to τ in the Fossen acceleration). buf (4, 3)
    scratch: anchor position/velocity and attach position/velocity.
    """
    anchor_state(traj, t, buf[0], buf[1])
    attach_point(R, p_body, v_world, omega_body, r_a, buf[2], buf[3])
    tether_step(pos, vel, fluid, P, buf[0], buf[1], buf[2], buf[3], h, f_world, work, tension)
    body_wrench(R, r_a, f_world, wrench)


@njit(cache=True)
def fluid_at_nodes(
    pos, t, v_current, amp, omega, k, cos_beta, sin_beta, phase, depth, ramp_T, out, scratch
):  # fmt: skip
    """out (N+1, 3) ← the fluid velocity at each node: v_current (3, NED) + the Airy particle
    velocity of the sea (``ocean.Sea.args``; no waves: amp of size 0) at the node's position.

    scratch (2, 3). The cost is that of ``ocean.wave_kinematics`` per node (one sincos and one exp
    per component and node): with 100 components and 21 nodes ≈ 2100 of each, far more than the
    tether itself — evaluate it every few physics steps (the loop's choice) when there are waves.
    """
    n1 = pos.shape[0]
    for i in range(n1):
        for j in range(3):
            out[i, j] = v_current[j]
    if amp.size == 0:
        return
    for i in range(n1):
        wave_kinematics(
            t, pos[i, 0], pos[i, 1], pos[i, 2], amp, omega, k, cos_beta, sin_beta, phase, depth,
            ramp_T, scratch[0], scratch[1],
        )  # fmt: skip
        for j in range(3):
            out[i, j] += scratch[0, j]


# ==================================================================================================
# Reference implementation (plain NumPy, for the tests) and state set-up
# ==================================================================================================
def tether_forces_py(pos, vel, fluid, P):
    """NumPy twin of :func:`tether_forces`: (force (N+1, 3), tension (N))."""
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    n = pos.shape[0] - 1
    l0, ea, cax, mu, rho, d = P[P_L0], P[P_EA], P[P_CAX], P[P_MU], P[P_RHO], P[P_D]
    area = math.pi * d * d * 0.25
    e = pos[1:] - pos[:-1]
    ln = np.sqrt(np.sum(e * e, axis=1))
    t = e / ln[:, None]
    ldot = np.sum((vel[1:] - vel[:-1]) * t, axis=1)
    T = np.where(ln > l0, np.maximum(ea * (ln - l0) / l0 + cax * ldot, 0.0), 0.0)
    force = np.zeros_like(pos)
    force[:-1] += T[:, None] * t
    force[1:] -= T[:, None] * t
    q = np.empty_like(pos)
    q[0] = e[0]
    q[n] = e[n - 1]
    q[1:n] = e[:-1] + e[1:]
    q /= np.linalg.norm(q, axis=1)[:, None]
    lam = np.empty(n + 1)
    lam[0] = 0.5 * ln[0]
    lam[n] = 0.5 * ln[n - 1]
    lam[1:n] = 0.5 * (ln[:-1] + ln[1:])
    lam0 = np.full(n + 1, l0)
    lam0[0] = lam0[n] = 0.5 * l0
    s = np.clip(0.5 + pos[:, 2] / d, 0.0, 1.0)
    force[:, 2] += (mu - s * rho * area) * lam0 * P[P_G]
    r = vel - np.asarray(fluid, float)
    vt = np.sum(r * q, axis=1)
    nv = r - vt[:, None] * q
    vn = np.linalg.norm(nv, axis=1)
    c = 0.5 * rho * d * lam * s
    force -= (c * P[P_CDN] * vn)[:, None] * nv + (c * P[P_CDT] * np.abs(vt) * vt)[:, None] * q
    return force, T


def added_mass_terms_py(pos, vel, P):
    """NumPy twin of :func:`added_mass_terms`: the (N+1, 3) extra forces."""
    n = pos.shape[0] - 1
    area = math.pi * P[P_D] ** 2 / 4.0
    dm = (P[P_CAT] - P[P_CAN]) * P[P_RHO] * area * P[P_L0]
    extra = np.zeros_like(pos)
    if dm == 0.0 or n < 2:
        return extra
    r = pos[2:] - pos[:-2]
    rn = np.linalg.norm(r, axis=1)
    q = r / rn[:, None]
    u = vel[1:n]
    d = vel[2:] - vel[:-2]
    qd = (d - np.sum(d * q, axis=1)[:, None] * q) / rn[:, None]
    qu = np.sum(q * u, axis=1)
    qdu = np.sum(qd * u, axis=1)
    extra[1:n] = -dm * (qdu[:, None] * q + qu[:, None] * qd)
    g = np.zeros_like(pos)
    g[1:n] = (dm * qu / rn)[:, None] * (u - qu[:, None] * q)
    extra[1:n] += g[0 : n - 1] - g[2 : n + 1]
    return extra


def tether_step_py(pos, vel, fluid, P, anchor_p, anchor_v, attach_p, attach_v, h):
    """NumPy twin of :func:`tether_step`: returns (pos, vel, f_vehicle) (new arrays)."""
    pos = np.array(pos, float)
    vel = np.array(vel, float)
    n = pos.shape[0] - 1
    nsub = int(P[P_NSUB])
    hs = h / nsub
    l0 = P[P_L0]
    area = math.pi * P[P_D] ** 2 / 4.0
    m = P[P_MU] * l0
    inv_n = 1.0 / (m + P[P_CAN] * P[P_RHO] * area * l0)
    inv_t = 1.0 / (m + P[P_CAT] * P[P_RHO] * area * l0)
    ap, av = np.asarray(anchor_p, float), np.asarray(anchor_v, float)
    bp, bv = np.asarray(attach_p, float), np.asarray(attach_v, float)
    f = np.zeros(3)
    for s in range(nsub):
        pos[0], vel[0] = ap + av * (s * hs), av
        pos[n], vel[n] = bp + bv * (s * hs), bv
        force, _ = tether_forces_py(pos, vel, fluid, P)
        f += force[n] / nsub
        force = force + added_mass_terms_py(pos, vel, P)
        q = pos[2:] - pos[:-2]
        q /= np.linalg.norm(q, axis=1)[:, None]
        F = force[1:n]
        a = inv_n * F + ((inv_t - inv_n) * np.sum(F * q, axis=1))[:, None] * q
        vel[1:n] += hs * a
        pos[1:n] += hs * vel[1:n]
    pos[0] = ap + av * h
    pos[n] = bp + bv * h
    return pos, vel, f


def catenary_shape(cfg: TetherConfig, anchor, attach, rho: float = 1028.0, g: float = G):
    """Node positions (N+1, 3) of the elastic catenary from anchor to attach (NED), or None.

    Irvine (1981, "Cable Structures", §2.2) with the submerged weight w = (μ − ρA) g per unstretched
    length, in the vertical plane through the ends; Newton on the end's horizontal and vertical
    force. None when |w| is negligible or the solve does not converge (the caller falls back).
    """
    a = np.asarray(anchor, float)
    b = np.asarray(attach, float)
    n = cfg.segments
    L = cfg.length
    w = (cfg.mass_per_length - rho * math.pi * cfg.diameter**2 / 4.0) * g
    d = b - a
    X = math.hypot(d[0], d[1])
    Z = -d[2]  # up
    if abs(w) * L < 1e-9 * cfg.EA or math.hypot(X, Z) >= L:
        return None
    ea = cfg.EA

    def ends(H, V0, s):
        # z up, weight w > 0 down; V(s) = V0 + w s the vertical force carried at s (toward b)
        V = V0 + w * s
        x = H * s / ea + H / w * (np.arcsinh(V / H) - math.asinh(V0 / H))
        z = (w * s * s / 2.0 + V0 * s) / ea + (np.hypot(H, V) - math.hypot(H, V0)) / w
        return x, z

    H = max(abs(w) * L * 0.1, 1e-6)
    V0 = -w * L / 2.0 + Z / max(X, 1e-3) * H
    for _ in range(200):
        x, z = ends(H, V0, L)
        r = np.array([x - max(X, 1e-9), z - Z])
        if np.max(np.abs(r)) < 1e-12 * L:
            break
        eps_h = 1e-7 * max(H, 1e-6)
        eps_v = 1e-7 * max(abs(V0), H, 1e-6)
        x1, z1 = ends(H + eps_h, V0, L)
        x2, z2 = ends(H, V0 + eps_v, L)
        J = np.array([[(x1 - x) / eps_h, (x2 - x) / eps_v], [(z1 - z) / eps_h, (z2 - z) / eps_v]])
        try:
            step = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return None
        lam = 1.0
        while H + lam * step[0] <= 0.0:
            lam *= 0.5
        H += lam * step[0]
        V0 += lam * step[1]
    else:
        return None
    s = np.linspace(0.0, L, n + 1)
    x, z = ends(H, V0, s)
    u = d[:2] / X if X > 0 else np.array([1.0, 0.0])
    pos = np.empty((n + 1, 3))
    pos[:, 0] = a[0] + x * u[0]
    pos[:, 1] = a[1] + x * u[1]
    pos[:, 2] = a[2] - z
    pos[0] = a
    pos[n] = b
    if a[2] >= 0.0 and b[2] >= 0.0:
        # a buoyant tether's catenary arches above the surface, where it has no buoyancy: it
        # floats at z = 0 instead (the segments there are slack; the dynamics settle the rest)
        np.maximum(pos[:, 2], 0.0, out=pos[:, 2])
    return pos


def initial_state(
    cfg: TetherConfig, attach_world, rho: float = 1028.0, g: float = G, fluid=None, h: float = 1e-3
):
    """(pos, vel) (N+1, 3) of the tether at t = 0 for ``cfg.initial_shape`` (velocities zero).

    ``fluid``: the fluid velocity (3, or (N+1, 3)) used to settle a ``"relaxed"`` shape
    (default still water) for ``cfg.relax_time`` s at step h with the ends held.
    """
    table = cfg.anchor_table()
    a = np.empty(3)
    av = np.empty(3)
    anchor_state(table, 0.0, a, av)
    b = np.asarray(attach_world, float)
    n = cfg.segments
    pos = None
    if cfg.initial_shape in ("catenary", "relaxed"):
        pos = catenary_shape(cfg, a, b, rho, g)
    if pos is None:
        pos = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
    vel = np.zeros((n + 1, 3))
    if cfg.initial_shape == "relaxed" and n > 1 and cfg.relax_time > 0:
        P = cfg.params(h, rho, g)
        fl = np.zeros((n + 1, 3)) if fluid is None else np.broadcast_to(fluid, (n + 1, 3)).copy()
        relax(pos, vel, fl, P, a, b, h, cfg.relax_time)
        vel[:] = 0.0
    return pos, vel


@njit(cache=True)
def relax(pos, vel, fluid, P, anchor_p, attach_p, h, duration):
    """Integrate with the ends held for ``duration`` s (settles the shape in the given fluid)."""
    z = np.zeros(3)
    f = np.empty(3)
    work = np.empty((3, pos.shape[0], 3))
    tension = np.empty(pos.shape[0] - 1)
    for _ in range(int(duration / h)):
        tether_step(pos, vel, fluid, P, anchor_p, z, attach_p, z, h, f, work, tension)


def energy(pos, vel, P) -> float:
    """Mechanical energy (J) of the free nodes and springs: kinetic (with the added mass) +
    gravity/buoyancy potential (submerged nodes, reference z = 0) + elastic ½k(l − l₀)² of taut
    segments. Exact for the model's equations when the added mass is isotropic (C_an = C_at)."""
    pos = np.asarray(pos, float)
    vel = np.asarray(vel, float)
    n = pos.shape[0] - 1
    l0 = P[P_L0]
    area = math.pi * P[P_D] ** 2 / 4.0
    m = P[P_MU] * l0
    ma_n = P[P_CAN] * P[P_RHO] * area * l0
    ma_t = P[P_CAT] * P[P_RHO] * area * l0
    q = pos[2:] - pos[:-2]
    q /= np.linalg.norm(q, axis=1)[:, None]
    v = vel[1:n]
    vt = np.sum(v * q, axis=1)
    ke = 0.5 * np.sum((m + ma_n) * (np.sum(v * v, axis=1) - vt * vt) + (m + ma_t) * vt * vt)
    w = (P[P_MU] - P[P_RHO] * area) * l0 * P[P_G]
    pe = -w * np.sum(pos[1:n, 2])
    e = pos[1:] - pos[:-1]
    ln = np.linalg.norm(e, axis=1)
    ee = 0.5 * P[P_EA] / l0 * np.sum(np.where(ln > l0, (ln - l0) ** 2, 0.0))
    return float(ke + pe + ee)


# ==================================================================================================
# Parameter sets
# ==================================================================================================
PARAMETER_SETS: dict[str, dict] = {
    # von Benzon, Sørensen, Uth, Jouffroy, Liniger, Pedersen (2022), "An Open-Source Benchmark
    # Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10(12), 1898
    # (doi:10.3390/jmse10121898): a lumped-mass tether, L = 35 m, d = 7.5 mm, 0.043 kg/m,
    # C_n = 1.2, C_t = 0.01, as in the public Python re-implementation (V. N. Fernandez-Ayala 2025,
    # github ViktorNfa/bluerov2_dynamics, BlueROV2.py class Tether). Checked there: it also uses
    # ρ = 1000, E = 6.437e10 Pa on the full cross-section (EA = 2.8e6 N), internal damping
    # 100 N·s/m, no weight or buoyancy, no added mass, and applies C_n to the *tangential* and C_t
    # to the normal component (its v_perp is the projection on the axis) — not carried over.
    # The Blue Robotics Fathom tether (bluerobotics.github.io fathom-r2): 7.6 mm, "neutrally
    # buoyant", 350+ lb (1.56 kN) breaking strength. EA here = breaking force / ≈3 % breaking
    # strain of its aramid strength member ≈ 5e4 N (the re-implementation's 2.8e6 N would break
    # at 0.06 % strain). At 0.043 kg/m and d = 7.5 mm the tether is 0.0024 kg/m buoyant in sea
    # water (ρ = 1028): it floats; in fresh water (ρA = 0.0442) it is neutral, as sold.
    "bluerov2": {
        "length": 35.0,
        "segments": 20,
        "diameter": 0.0075,
        "mass_per_length": 0.043,
        "EA": 5.0e4,
        "cd_normal": 1.2,
        "cd_tangential": 0.01,
        "attach": (-0.2, 0.0, 0.0),
        "anchor": (0.0, 0.0, 0.0),
    },
    # RexROV: a work-class ROV's soft umbilical / excursion tether. No public datasheet was found
    # in the sources available to this project, so this set is an engineering estimate, stated as
    # such: d = 30 mm, 1.2 kg/m in air (0.47 kg/m submerged in sea water: a lightly negative
    # tether), EA = 2e7 N (an aramid strength member, E ≈ 3e10 Pa effective over ≈ 7e-4 m²;
    # breaking ≈ 200 kN at ≈ 1 % strain), C_n = 1.2 (a smooth cylinder in the subcritical
    # Reynolds range, Re = U d/ν ≈ 1e4 at 0.3 m/s; DNV-RP-C205 §6.7), C_t = 0.01 as for the
    # BlueROV2 set. Lumped-mass models of this class were validated at sea by Driscoll, Lueck &
    # Nahon (2000), "Development and validation of a lumped-mass dynamics model of a deep-sea ROV
    # system", Applied Ocean Research 22, 169–182. Armoured lift umbilicals are stiffer and
    # heavier (d ≈ 35–45 mm, 2–4 kg/m, EA ≈ 1e8 N): tools/tether_bench.py measures the step
    # such a cable needs ("armoured").
    "rexrov": {
        "length": 100.0,
        "segments": 20,
        "diameter": 0.030,
        "mass_per_length": 1.2,
        "EA": 2.0e7,
        "cd_normal": 1.2,
        "cd_tangential": 0.01,
        "attach": (-1.3, 0.0, -0.8),
        "anchor": (0.0, 0.0, 0.0),
    },
}
