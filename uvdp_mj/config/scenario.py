"""Scenario files (TOML): one file describes one run; typed and validated by pydantic.

Every table and key of the file is a model / attribute below, one to one. Unknown keys, wrong types
and out-of-range values are errors that name the file and the dotted key path
(``paper_case.toml: plant.deadzone.lower: Input should be less than or equal to 0 (got 5)``); the
CLI prints that one line and exits 2.

Units follow DESIGN.md §1: SI everywhere, except that **angles in scenario files are degrees**
(pose angles, angular velocities, attitude noise, angle tolerances). The models keep the values as
written in the file (degrees); ``pose_to_si`` and the ``*_si()`` helpers convert them for the loop.

Every key — its type, unit, default, allowed range and one line of meaning — is documented by
its ``Field`` below (``key(meaning, unit, default, …)``) and its type's bounds; the key reference
docs/SCENARIO.md and ``uvdp keys [PREFIX]`` are generated from them (``uvdp_mj.config.keyref``), and the
relations between keys are ``RELATIONS`` (checked in ``_check_cross_keys``).

Notes

* ``sim.control_period`` must be a whole multiple of ``sim.timestep`` (relative tolerance 1e-9).
* ``plant.deadzone``: at level ``"dof"`` the bounds act on the 6 generalized forces (the paper's
  case study) and are required (a scalar or 6 values); at level ``"thruster"`` they act on each
  thruster (a scalar, one value per thruster — the count is checked at run time — or None for the
  model's per-thruster values); at level ``"none"`` they are ignored. A ``t200`` thruster
  (models/README.md) has its own hard dead-band and is never given eq. 26 from these bounds: at
  level ``"none"`` (or ``"dof"``) the loop maps each desired thrust through the inverse of the
  T200 curve, so the dead-band is compensated by the model; at level ``"thruster"`` the loop
  inverts the curve's shape but not its dead-band, so a thrust command meets eq. 26 with the
  dead-band thrust d·F_max (the model's deadzone_lower/upper; bounds given here are an error).
* ``plant.thrusters``: a ``linear`` thruster has no lag unless ``lag = true`` (first order, the
  model's or this ``time_constant``); a ``t200`` runs its model's rotor dynamics (user field 6:
  none, first order or von Benzon's K(s)), which ``lag = true`` replaces by a first-order lag of
  ``time_constant`` (default: the thruster's, K(s)'s dominant 0.076 s for the BlueROV2).
* ``plant.current``: either the constant ``velocity`` or, with ``speed`` given, Fossen's first-order
  Gauss–Markov process for the speed and the direction of travel (``uvdp_mj.physics.ocean``: an exact
  Ornstein–Uhlenbeck step about the mean with the stationary std, the time constant 1/μ, and the
  bounds applied by reflection or saturation; seeded from ``scenario.seed``). A ``*_std`` > 0 needs
  its ``*_time_constant``; the mean must lie within its bounds.
* ``plant.waves``: an irregular linear sea (``uvdp_mj.physics.ocean`` and docs/OCEAN.md): JONSWAP of
  significant height ``hs`` and peak period ``tp``, ``components`` frequencies with random phases
  from ``scenario.seed``, long-crested along ``direction`` or cos-2s spread with exponent
  ``spreading``; Airy kinematics for ``water_depth`` (absent: deep water); a start-up ramp
  ½(1 − cos(πt/ramp_time)) of ``ramp_time`` (default 2·tp, 0 = none). The loads enter through the
  relative velocity and the fluid acceleration (``uvdp_mj.physics.plant``).
* ``plant.faults``: ``value`` is the stuck thrust (N) for ``"stuck"``, the efficiency in [0, 1] for
  ``"efficiency"``, and must be absent for ``"off"``.
* ``reference``: exactly one of ``setpoint`` / ``waypoints``; waypoint times strictly increase
  from 0, each row is held from its time until the next, and goes through the pre-filter (eq. 6).
* ``controller.params`` is validated by the controller class's ``from_config`` at load time.
  With ``controller.preset``, the preset's values depend on the vehicle: the keys and types of
  ``params`` are checked at load time, the resolved table when the run is built (still exit 2).
* ``expect.duration``: the scenario duration the limits were measured for. A run of another
  ``scenario.duration`` (e.g. ``--set scenario.duration=10``) is warned about (the limits may not
  apply), and so is a duration set on the command line (``--set``, a sweep's ``[set]``) when the
  file does not say it and no ``expect`` key is set alongside.
* Warnings (one line ``<file>: <key>: <message>`` on stderr, and ``Scenario.warnings``): also a
  ``[plant.deadzone]`` with ``lower``/``upper`` but no ``level`` (the level defaults to "none",
  so the bounds would be ignored in silence).
* ``output.z_tolerance``: the "|z_i| stays below" metric uses z_tolerance × |step_i| (m or deg; a
  DOF with a zero step uses z_tolerance × 1 m or 1°).
* Command-line overrides ``--set a.b.c=VALUE``: VALUE is parsed as a TOML value (``30``,
  ``[1, 2]``, ``"text"``, ``{ zeta = 2 }``, ``true``); if it is not valid TOML it is taken as a bare
  string. Values are never evaluated. Intermediate tables are created; ``plant.faults.0.at=5``
  indexes a list.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
import re
import tomllib
import zlib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    Strict,
    StrictBool,
    StrictInt,
    StrictStr,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticUndefined

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics.tether import TetherConfig

__all__ = [
    "Scenario",
    "load_scenario",
    "scenario_to_dict",
    "apply_overrides",
    "pose_to_si",
    "DOF_NAMES",
]

from uvdp_mj.physics.kinematics import DOF_NAMES  # noqa: E402  (one definition, re-exported)

# -- field types -----------------------------------------------------------------------------------
# Every numeric key has a documented physical range (docs/SCENARIO.md, ``uvdp keys``): a value
# outside it is bad input (exit 2), so nothing downstream meets a number it cannot represent
# (e.g. Hs = 1e308 squared, a control period of 2**70 s as a C long). The bounds are generous for
# an underwater vehicle and small enough that every product the run forms stays finite.

#: the longest run (s): ≈ 116 days (the 24 h soak is 8.6e4 s)
MAX_DURATION = 1e7
#: the physics step's range (s)
MIN_TIMESTEP, MAX_TIMESTEP = 1e-5, 0.1
#: |position| (m) and |angle| (deg) of a pose, a set-point or a waypoint
MAX_POSE = 1e4
#: |speed| (m/s) of the vehicle and of the water
MAX_SPEED = 10.0
#: |angular rate| (deg/s) of the initial velocity
MAX_RATE = 1e3
#: |force| (N) and |moment| (N·m) of a dead-zone bound, a disturbance, a stuck thrust
MAX_FORCE = 1e6
#: a model-parameter scale (vehicle.overrides.*) lies in (0, MAX_SCALE]
MAX_SCALE = 100.0
#: the most items of a list-valued key (dead-zone bounds, faults, waypoints) and entries of a table
MAX_ITEMS = 10_000
MAX_WAYPOINTS = 100_000
#: the largest seed (numpy's SeedSequence takes any, the compiled loop an unsigned 64-bit key)
MAX_SEED = 2**63 - 1
#: the most samples of a sweep file (each one a run; the campaign is drawn up front)
MAX_SAMPLES = 10**6


def num_text(x: float) -> str:
    """A bound as the key reference writes it: ``0``, ``0.001``, ``1e-5``, ``1e7``, ``2**63 - 1``."""
    if isinstance(x, int) and x > 2**53:
        return f"2**{x.bit_length()} - 1" if x == 2 ** x.bit_length() - 1 else str(x)
    if abs(x) >= 1e4 and float(x).is_integer():
        mantissa, _, exp = f"{float(x):.6e}".partition("e")
        return f"{mantissa.rstrip('0').rstrip('.')}e{int(exp)}"
    text = f"{x:g}"
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m[1] == "-" else "") + m[2], text)


def Real(*, ge: float | None = None, gt: float | None = None, le: float | None = None,
         lt: float | None = None) -> Any:  # fmt: skip
    """A finite float within the given bounds; ints are accepted (TOML ``5`` for ``5.0``), bools
    and strings are not."""
    return Annotated[float, Strict(), Field(ge=ge, gt=gt, le=le, lt=lt, allow_inf_nan=False)]


def Int(*, ge: int | None = None, le: int | None = None) -> Any:
    """A TOML integer within the given bounds (not a float, not a bool)."""
    return Annotated[StrictInt, Field(ge=ge, le=le)]


def Vec(item: Any, n: int) -> Any:
    """A list of exactly ``n`` items of type ``item``."""
    return Annotated[tuple[item, ...], Field(min_length=n, max_length=n)]


def key(meaning: str, unit: str = "—", default: Any = PydanticUndefined, *,
        default_text: str | None = None, range_text: str | None = None, **kw: Any) -> Any:  # fmt: skip
    """A key of the scenario file: its one-line meaning, unit and (optional) default, as the key
    reference (``uvdp_mj.config.keyref``, docs/SCENARIO.md) shows them. ``default_text``: what the
    default means when it is not a value (e.g. "the model's"); ``range_text``: the range when it
    is not the type's bounds (per-component or relational ranges)."""
    extra = {"unit": unit}
    if default_text is not None:
        extra["default_text"] = default_text
    if range_text is not None:
        extra["range_text"] = range_text
    return Field(default, description=meaning, json_schema_extra=extra, **kw)


#: a finite float (no bounds: only for values bounded by a validator)
Float = Real()
PosFloat = Real(gt=0)
NonNegFloat = Real(ge=0)
NonPosFloat = Real(le=0)
Duration = Real(gt=0, le=MAX_DURATION)  # s
Time = Real(ge=0, le=MAX_DURATION)  # s, a time within a run
TimeConstant = Real(gt=0, le=MAX_DURATION)  # s
Coord = Real(ge=-MAX_POSE, le=MAX_POSE)  # m or deg
Angle = Real(ge=-MAX_POSE, le=MAX_POSE)  # deg
Speed = Real(ge=0, le=MAX_SPEED)  # m/s
Velocity = Real(ge=-MAX_SPEED, le=MAX_SPEED)  # m/s
Force = Real(ge=-MAX_FORCE, le=MAX_FORCE)  # N, N·m
Scale = Real(gt=0, le=MAX_SCALE)
Vec3 = Vec(Float, 3)
Vec6 = Vec(Float, 6)
PosVec6 = Vec(PosFloat, 6)
NonNegVec6 = Vec(NonNegFloat, 6)
Pose6 = Vec(Coord, 6)
Vel3 = Vec(Velocity, 3)
Row7 = Vec(Real(ge=-MAX_DURATION, le=MAX_DURATION), 7)  # [t, η]: bounded per column by a validator

ZEROS3 = (0.0, 0.0, 0.0)
ZEROS6 = (0.0,) * 6


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=False)


# -- tables ----------------------------------------------------------------------------------------
class ScenarioMeta(_Model):
    """[scenario]: identity of the run."""

    name: Annotated[StrictStr, Field(pattern=r"^[A-Za-z0-9_.\-]+$", max_length=100)] = key(
        "the run's name: the default run directory runs/<name> and the summary's label"
    )
    duration: Duration = key("simulated time of the run (a whole number of sim.timestep)", "s")
    seed: Int(ge=0, le=MAX_SEED) = key(
        "seeds every random draw of the run (sensor noise, waves, current)", default=0
    )
    description: Annotated[StrictStr, Field(max_length=10_000)] = key(
        "free text shown by `uvdp list`", default=""
    )
    #: benchmark-suite split (``uvdp suite`` / ``uvdp tune``): tuned on "train", reported on "test"
    split: Literal["train", "test"] | None = key(
        "benchmark-suite split: `uvdp tune` tunes on train, `uvdp suite` reports test",
        default=None,
        default_text="not in a suite",
    )


class SimConfig(_Model):
    """[sim]: physics step, control period (a whole multiple of it), MuJoCo integrator."""

    timestep: Real(ge=MIN_TIMESTEP, le=MAX_TIMESTEP) = key("the physics (MuJoCo) step", "s", 0.001)
    control_period: Real(ge=MIN_TIMESTEP, le=MAX_DURATION) = key(
        "time between controller updates (held in between)",
        "s",
        0.001,
        range_text="a whole multiple of sim.timestep, ≤ scenario.duration",
    )
    integrator: Literal["Euler", "implicitfast"] = key("MuJoCo's integrator", default="Euler")

    @field_validator("control_period")
    @classmethod
    def _multiple_of_timestep(cls, cp: float, info: ValidationInfo) -> float:
        ts = info.data.get("timestep")
        if ts is None:  # timestep itself is invalid; that error is reported
            return cp
        k = round(cp / ts)  # both bounded: finite, at most 1e12
        if k < 1 or not math.isclose(k * ts, cp, rel_tol=1e-9, abs_tol=0.0):
            raise ValueError(f"must be a whole multiple of sim.timestep = {ts} s (got {cp} s)")
        return cp

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control step."""
        return round(self.control_period / self.timestep)


class Overrides(_Model):
    """[vehicle.overrides]: the plant differs from the model file (uncertainty studies)."""

    mass_scale: Scale = key("multiplies the rigid-body mass and inertia", default=1.0)
    added_mass_scale: Scale = key("multiplies the added mass", default=1.0)
    damping_scale: Scale = key("multiplies the linear and quadratic damping", default=1.0)
    buoyancy_scale: Scale = key("multiplies the buoyancy (displaced volume)", default=1.0)


def _existing_file(v: Path, info: ValidationInfo, what: str) -> Path:
    """A path relative to the file being read (context "base_dir"), which must exist."""
    base = (info.context or {}).get("base_dir")
    p = Path(v).expanduser()
    if not p.is_absolute() and base is not None:
        p = Path(base) / p
    try:
        p = p.resolve()
        found = p.is_file()
    except OSError as exc:  # e.g. a name longer than the file system allows (ENAMETOOLONG)
        raise ValueError(f"{what} cannot be read: {exc.strerror or exc}") from None
    if not found:
        raise ValueError(f"{what} not found: {p}")
    return p


class VehicleConfig(_Model):
    """[vehicle]: the model (a shipped model's name, or a file relative to the scenario file) and
    initial state."""

    model: Path = key(
        "a shipped model's name (rov6dof, bluerov2_heavy, …) or an MJCF file relative to this file"
    )
    initial_pose: Pose6 = key(
        "η₀ = x y z (NED) roll pitch yaw",
        "m, deg",
        ZEROS6,
        range_text=f"each |·| ≤ {num_text(MAX_POSE)}; pitch in (−90, 90)",
    )
    initial_velocity: Vec(Real(ge=-MAX_RATE, le=MAX_RATE), 6) = key(
        "ν₀ = u v w (body) p q r",
        "m/s, deg/s",
        ZEROS6,
        range_text=f"u v w: |·| ≤ {num_text(MAX_SPEED)} m/s; p q r: |·| ≤ {num_text(MAX_RATE)} deg/s",
    )
    overrides: Overrides = Overrides()

    @field_validator("model", mode="before")
    @classmethod
    def _model_is_str(cls, v: Any) -> Any:
        if not isinstance(v, str | Path):
            raise ValueError(f"must be a path string (got {v!r})")
        return v

    @field_validator("model")
    @classmethod
    def _resolve_model(cls, v: Path, info: ValidationInfo) -> Path:
        # A shipped model by name ("rov6dof", "bluerov2_heavy", "bluerov2") works from any
        # directory; a path is resolved relative to the scenario file, as before.
        from uvdp_mj.core.data import resolve_model_name, shipped_models

        named = resolve_model_name(str(v))
        if named is not None:
            return named
        base = (info.context or {}).get("base_dir")
        p = Path(v).expanduser()
        if not p.is_absolute() and base is not None:
            p = Path(base) / p
        try:
            found = p.is_file()
        except OSError:  # e.g. a name longer than the file system allows: _existing_file says so
            found = True
        if not str(v).endswith(".xml") and "/" not in str(v) and not found:
            names = ", ".join(shipped_models())
            raise ValueError(
                f"no shipped model named {str(v)!r} (shipped: {names}) and no such file"
            )
        return _existing_file(v, info, "model file")

    @field_validator("initial_pose")
    @classmethod
    def _pitch_in_range(cls, v: tuple) -> tuple:
        _check_pitch(v[4])
        return v

    @field_validator("initial_velocity")
    @classmethod
    def _linear_speed_in_range(cls, v: tuple) -> tuple:
        for i in range(3):
            if abs(v[i]) > MAX_SPEED:
                raise ValueError(
                    f"{'uvw'[i]} = {v[i]:g} m/s: a linear velocity must lie within "
                    f"±{MAX_SPEED:g} m/s"
                )
        return v

    def initial_pose_si(self) -> np.ndarray:
        """η₀ in m and rad."""
        return pose_to_si(self.initial_pose)

    def initial_velocity_si(self) -> np.ndarray:
        """ν₀ in m/s and rad/s."""
        return pose_to_si(self.initial_velocity)


class DeadzoneConfig(_Model):
    """[plant.deadzone]: where the dead-zone acts and its bounds (N or N·m)."""

    level: Literal["dof", "thruster", "none"] = key(
        "where the dead-zone acts: on the 6 generalized forces, on each thruster, or nowhere",
        default="none",
    )
    lower: (
        Real(ge=-MAX_FORCE, le=0)
        | Annotated[list[Real(ge=-MAX_FORCE, le=0)], Field(max_length=MAX_ITEMS)]
        | None
    ) = key(
        "lower bound: a scalar, or one value per DOF ('dof') / per thruster ('thruster')",
        "N, N·m",
        None,
        default_text="the model's",
        validate_default=True,
    )
    upper: (
        Real(ge=0, le=MAX_FORCE)
        | Annotated[list[Real(ge=0, le=MAX_FORCE)], Field(max_length=MAX_ITEMS)]
        | None
    ) = key(
        "upper bound: a scalar, or one value per DOF ('dof') / per thruster ('thruster')",
        "N, N·m",
        None,
        default_text="the model's",
        validate_default=True,
    )

    @field_validator("lower", "upper")
    @classmethod
    def _check_bound(cls, v: Any, info: ValidationInfo) -> Any:
        level = info.data.get("level")
        if isinstance(v, list):
            if len(v) == 0:
                raise ValueError("must not be an empty list")
            if level == "dof" and len(v) != 6:
                raise ValueError(f"needs 6 values (one per DOF) at level 'dof', got {len(v)}")
        if v is None and level == "dof":
            raise ValueError("required at level 'dof' (a scalar or 6 values, N and N·m)")
        return v

    def bounds(self, n: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(lower, upper) as arrays of length n, or None where the model's values apply."""
        if self.lower is None or self.upper is None:
            return None
        return np.broadcast_to(np.asarray(self.lower, float), (n,)).copy(), np.broadcast_to(
            np.asarray(self.upper, float), (n,)
        ).copy()


class DisturbanceConfig(_Model):
    """[plant.disturbance]: τ_dist = amplitude·sin(omega·t + phase), body frame."""

    amplitude: Vec(Force, 6) = key("amplitude of each DOF (body frame)", "N, N·m", ZEROS6)
    omega: Real(ge=0, le=1e3) = key(
        "angular frequency", "rad/s", 0.0, range_text="[0, 1000], ≤ π / sim.timestep"
    )
    phase: Real(ge=-MAX_POSE, le=MAX_POSE) = key("phase at t = 0", "deg", 0.0)

    @property
    def phase_si(self) -> float:
        """The phase in rad (the loop's unit)."""
        return math.radians(self.phase)


class CurrentConfig(_Model):
    """[plant.current]: a constant current (NED, ``velocity``) or, with ``speed``, a Gauss–Markov
    speed and direction of travel: turbulence about a mean (Fossen 2021 §10.3;
    ``uvdp_mj.physics.ocean.make_current``)."""

    velocity: Vel3 = key("a constant current, north east down", "m/s", ZEROS3)
    speed: Speed | None = key(
        "mean speed of a Gauss–Markov current (given: the current varies)",
        "m/s",
        None,
        default_text="constant current",
    )
    speed_std: Speed = key(
        "stationary standard deviation of the speed: the current's turbulence (Gauss–Markov)",
        "m/s", 0.0,
    )  # fmt: skip
    speed_time_constant: TimeConstant | None = key(
        "correlation time of the speed (1/μ); required when speed_std > 0",
        "s",
        None,
        default_text="∞",
        validate_default=True,
    )
    speed_min: Speed = key("lower bound of the speed", "m/s", 0.0)
    speed_max: Speed | None = key(
        "upper bound of the speed", "m/s", None, default_text="∞", validate_default=True
    )
    direction: Angle = key(
        "mean direction of travel (0 = towards north, 90 = towards east)", "deg", 0.0
    )
    direction_std: Real(ge=0, le=MAX_POSE) = key(
        "stationary standard deviation of the direction", "deg", 0.0
    )
    direction_time_constant: TimeConstant | None = key(
        "correlation time of the direction; required when direction_std > 0",
        "s",
        None,
        default_text="∞",
        validate_default=True,
    )
    direction_min: Angle | None = key(
        "lower bound of the direction", "deg", None, default_text="−∞"
    )
    direction_max: Angle | None = key(
        "upper bound of the direction", "deg", None, default_text="∞", validate_default=True
    )
    bounds: Literal["reflect", "saturate"] = key(
        "how the bounds act on the Gauss–Markov process", default="reflect"
    )
    #: a sheared constant current: [[z (m, NED depth), factor], …] (z strictly increasing), the
    #: velocity at depth z is velocity × factor(z), piecewise linear, held beyond the first/last row.
    #: The vehicle sees the factor at its initial depth for the whole run (its Fossen current model is
    #: constant in NED; a DP vehicle holds depth); a [plant.tether]'s nodes each at their own depth.
    profile: (
        Annotated[
            list[Annotated[tuple[Coord, Real(ge=0, le=MAX_SCALE)], Field()]],
            Field(max_length=MAX_ITEMS),
        ]
        | None
    ) = key(
        "a sheared constant current: rows [z, factor], velocity × factor(z), piecewise linear",
        "m, —",
        None,
        default_text="uniform",
        range_text="z in [-1e4, 1e4] m, strictly increasing; factor in [0, 100]; ≤ 1e4 rows",
    )

    @field_validator("profile")
    @classmethod
    def _profile_rows(cls, v, info: ValidationInfo):
        if v is None:
            return v
        if info.data.get("speed") is not None:
            raise ValueError("a depth profile scales a constant velocity, not a Gauss–Markov speed")
        if len(v) < 1:
            raise ValueError("needs at least one row [z, factor]")
        zs = [r[0] for r in v]
        if any(b <= a for a, b in zip(zs, zs[1:], strict=False)):
            raise ValueError("the depths z must be strictly increasing")
        return v

    def profile_factor(self, z: float) -> float:
        """factor(z) of ``profile`` (1 without one)."""
        if self.profile is None:
            return 1.0
        zs, fs = zip(*self.profile, strict=True)
        return float(np.interp(z, zs, fs))

    @field_validator("speed_time_constant", "direction_time_constant")
    @classmethod
    def _time_constant_with_std(cls, v: float | None, info: ValidationInfo) -> float | None:
        what = info.field_name.removesuffix("_time_constant")
        if v is None and info.data.get(f"{what}_std", 0.0) > 0.0:
            raise ValueError(f"required when {what}_std > 0 (the correlation time, s)")
        return v

    @field_validator("speed_max")
    @classmethod
    def _speed_in_bounds(cls, v: float | None, info: ValidationInfo) -> float | None:
        mean, lo = info.data.get("speed"), info.data.get("speed_min", 0.0)
        hi = math.inf if v is None else v
        if mean is not None and lo is not None and not lo <= mean <= hi:
            raise ValueError(f"need speed_min <= speed <= speed_max (got {lo}, {mean}, {v})")
        return v

    @field_validator("direction_max")
    @classmethod
    def _direction_in_bounds(cls, v: float | None, info: ValidationInfo) -> float | None:
        mean = info.data.get("direction", 0.0)
        lo = info.data.get("direction_min")
        lo = -math.inf if lo is None else lo
        hi = math.inf if v is None else v
        if mean is not None and not lo <= mean <= hi:
            raise ValueError(
                f"need direction_min <= direction <= direction_max (got {lo}, {mean}, {v})"
            )
        return v

    @model_validator(mode="after")
    def _constant_or_gauss_markov(self) -> CurrentConfig:
        # keys of the Gauss–Markov process that differ from their defaults (a dumped scenario
        # holds every key, so "given" means "not the default")
        gm_keys = [
            k
            for k, f in type(self).model_fields.items()
            if k not in ("velocity", "speed", "profile") and getattr(self, k) != f.default
        ]
        if self.speed is None and gm_keys:
            raise ValueError(
                f"speed: required with {', '.join(gm_keys)} (a Gauss–Markov current; "
                "a constant current is velocity = [north, east, down])"
            )
        if self.speed is not None and any(v != 0.0 for v in self.velocity):
            raise ValueError(
                "velocity: give either a constant velocity or a Gauss–Markov speed/direction, "
                "not both"
            )
        return self

    @property
    def gauss_markov(self) -> bool:
        return self.speed is not None


class WavesConfig(_Model):
    """[plant.waves]: an irregular linear sea, JONSWAP + optional cos-2s spreading (uvdp_mj.physics.ocean)."""

    hs: Real(ge=0, le=30) = key("significant wave height", "m")
    tp: Real(ge=1, le=100) = key("peak period", "s", range_text="[1, 100], ≥ 20·sim.timestep")
    gamma: Real(ge=1, le=20) = key("JONSWAP peak-enhancement factor", default=3.3)
    direction: Angle = key("mean direction of travel (NED)", "deg", 0.0)
    spreading: Real(gt=0, le=1e3) | None = key(
        "cos-2s spreading exponent s", default=None, default_text="long-crested"
    )
    components: Int(ge=1, le=10_000) = key(
        "frequency components (phases from scenario.seed)", default=100
    )
    water_depth: Real(gt=0, le=1.2e4) | None = key(
        "water depth for Airy kinematics", "m", None, default_text="deep water"
    )
    ramp_time: Time | None = key(
        "start-up ramp ½(1 − cos(πt/ramp_time)); 0 = none", "s", None, default_text="2·tp"
    )


class SensorConfig(_Model):
    """[plant.sensors]: white noise on the measured η and η̇ (seeded from scenario.seed)."""

    position_std: Real(ge=0, le=100) = key("noise on the measured x y z", "m", 0.0)
    attitude_std: Real(ge=0, le=180) = key("noise on the measured roll pitch yaw", "deg", 0.0)
    velocity_std: Real(ge=0, le=100) = key("noise on the measured η̇", "m/s, deg/s", 0.0)


class ThrusterConfig(_Model):
    """[plant.thrusters]: optional first-order lag (replaces a t200's own rotor dynamics)."""

    lag: StrictBool = key("a first-order lag on every thruster", default=False)
    time_constant: Real(gt=0, le=1e3) | None = key(
        "the lag's time constant", "s", None, default_text="the model's"
    )


class FaultConfig(_Model):
    """[[plant.faults]]: a thruster failure from time ``at`` on."""

    thruster: StrictStr | Int(ge=0, le=MAX_ITEMS) = key(
        'the thruster, by name (e.g. "thruster_2", see `uvdp model`); a 0-based index also works',
        range_text="a thruster name of the model, or an index in [0, number of thrusters)",
    )
    at: Time = key("when the fault starts (at or after scenario.duration: never, warned of)", "s")
    kind: Literal["off", "stuck", "efficiency"] = key(
        "off; stuck at value (N); efficiency value (0..1)"
    )
    value: Force | None = key(
        "the stuck thrust (N) or the efficiency (0..1); absent for off",
        "N or —",
        None,
        range_text="stuck: within the thruster's limits; efficiency: [0, 1]",
        validate_default=True,
    )
    detect_after: Time | Literal[math.inf] = key(
        "how long after `at` the allocation learns of the fault and re-allocates around it "
        "(until then it allocates as if the thruster were healthy); inf: never",
        "s",
        0.0,
        range_text="[0, 1e7], or inf (never detected)",
    )

    def detected_at(self, duration: float) -> float | None:
        """When the allocation learns of the fault (s): at + detect_after, None if never within
        a run of ``duration`` (detect_after = inf, or at or after the end)."""
        t = self.at + self.detect_after
        return t if math.isfinite(t) and t < duration else None

    @field_validator("value")
    @classmethod
    def _check_value(cls, v: float | None, info: ValidationInfo) -> float | None:
        kind = info.data.get("kind")
        if kind is None:
            return v
        if kind == "off" and v is not None:
            raise ValueError("must not be given for kind = 'off'")
        if kind in ("stuck", "efficiency") and v is None:
            unit = "the stuck thrust, N" if kind == "stuck" else "the efficiency, 0..1"
            raise ValueError(f"required for kind = '{kind}' ({unit})")
        if kind == "efficiency" and not 0.0 <= v <= 1.0:
            raise ValueError(f"efficiency must be in [0, 1] (got {v})")
        return v

    def resolved(self, names: list[str] | tuple[str, ...]) -> dict[str, Any]:
        """The fault as it ran, for summary.json: the thruster's name and 0-based index in the
        model (``names``), whichever the file gave, with ``given`` what the file said."""
        t = self.thruster
        names = list(names)
        index = (t if t < len(names) else None) if isinstance(t, int) else None
        if isinstance(t, str) and t in names:
            index = names.index(t)
        name = None if index is None else names[index]
        return {"thruster": name, "index": index, "given": t, "at": self.at, "kind": self.kind,
                "value": self.value}  # fmt: skip


class SeabedConfig(_Model):
    """[plant.seabed]: a flat bottom (optionally sloped): a DVL's altitude, and a contact surface
    for the vehicle's collision geometry (a MuJoCo plane; friction and softness below)."""

    depth: Real(gt=0, le=1.2e4) = key("NED z of the bottom under the world origin", "m")
    slope: Vec(Real(ge=-60, le=60), 2) = key(
        "bottom slope along north, along east: z_b = depth + x tan s_n + y tan s_e",
        "deg",
        (0.0, 0.0),
    )

    def depth_at(self, x: float, y: float) -> float:
        """The bottom's z (NED, m) under (x, y)."""
        sn, se = (math.radians(v) for v in self.slope)
        return self.depth + x * math.tan(sn) + y * math.tan(se)

    def seabed(self):
        from uvdp_mj.navigation.sensors import Seabed

        return Seabed(depth=self.depth, slope=tuple(self.slope))


_Frac = Real(ge=0, le=1)
_Noise = Real(ge=0, le=1e4)


class NavBiasConfig(_Model):
    """navigation.sensors[i].bias: constant + a random walk or first-order Gauss–Markov process."""

    constant: Real(ge=-1e4, le=1e4) | Annotated[list[Real(ge=-1e4, le=1e4)], Field(max_length=6)] = (
        key("constant bias per value axis (the sensor's units)", "sensor's", None,
            default_text="0")
    )  # fmt: skip
    model: Literal["none", "random_walk", "gauss_markov"] | None = key(
        "the bias process", default=None, default_text='"random_walk" with sigma, else "none"'
    )
    sigma: _Noise | Annotated[list[_Noise], Field(max_length=6)] | None = key(
        "random walk: unit/√s; gauss_markov: stationary 1σ", "sensor's", None, default_text="none"
    )
    tau: Real(gt=0, le=MAX_DURATION) | None = key(
        "Gauss–Markov time constant", "s", None, default_text="none (needs model gauss_markov)"
    )


class NavDropoutConfig(_Model):
    """navigation.sensors[i].dropout: a two-state Markov chain per channel (per beam for a DVL)."""

    probability: _Frac = key("stationary loss probability per sample", "fraction", 0.0)
    burst: Real(ge=1, le=1e9) = key("mean burst length", "samples", 1.0)


class NavOutlierConfig(_Model):
    """navigation.sensors[i].outliers: Bernoulli per sample, magnitude × a random unit vector."""

    probability: _Frac = key("probability per sample", "fraction", 0.0)
    magnitude: _Noise = key("size of an outlier", "sensor's", 0.0)


class NavSensorConfig(_Model):
    """[[navigation.sensors]]: one sensor (uvdp_mj.navigation.sensors: the kinds' physics, the
    per-kind keys; angles in degrees)."""

    kind: Literal["dvl", "usbl", "depth", "ahrs", "imu", "gps"] = key("the sensor's kind")
    name: Annotated[StrictStr, Field(pattern=r"^[A-Za-z0-9_.\-]+$", max_length=100)] | None = key(
        "label of its measurement table",
        default=None,
        default_text="the kind (numbered if repeated)",
    )
    rate: Real(ge=1e-4, le=1e6) = key("sampling rate (snapped to whole physics steps)", "Hz")
    latency: Real(ge=0, le=MAX_DURATION) = key(
        "processing delay (a USBL adds its two-way travel time); < scenario.duration", "s", 0.0
    )
    noise: _Noise | Annotated[list[_Noise], Field(min_length=1, max_length=3)] | None = key(
        "1σ white noise: usbl fraction of slant range; dvl [fraction of speed, m/s]; depth m; "
        "ahrs [roll, pitch, heading] deg; imu [m/s², deg/s]; gps m",
        "per kind", None, default_text="per kind (sensors._DEFAULT_NOISE)",
    )  # fmt: skip
    bias: NavBiasConfig | None = key("the bias (keys below)", default=None, default_text="none")
    dropout: NavDropoutConfig | None = key("dropouts", default=None, default_text="none")
    outliers: NavOutlierConfig | None = key("outliers", default=None, default_text="none")
    outages: Annotated[list[Vec(Real(ge=0, le=MAX_DURATION), 2)], Field(max_length=8)] | None = key(
        "deterministic outages [[t_start, duration], ...]: no sample with t_start ≤ t < t_start + "
        "duration is delivered",
        "s", None, default_text="no outage",
        range_text="t_start ≥ 0, duration > 0, inside scenario.duration, increasing, "
        "non-overlapping, ≤ 8 windows",
    )  # fmt: skip
    position: Vec(Coord, 3) = key("mounting position (body FRD)", "m", ZEROS3)
    orientation: Vec(Angle, 3) = key("mounting roll pitch yaw (sensor → body)", "deg", ZEROS3)
    transceiver: Vec(Coord, 3) | None = key(
        "usbl: the transceiver's position (world NED)", "m", None, default_text="[0, 0, 0]"
    )
    sound_speed: Real(gt=0, le=1e4) | None = key(
        "usbl: speed of sound", "m/s", None, default_text="1500"
    )
    max_range: Real(gt=0, le=1e4) | None = key(
        "dvl: longest slant range of a locked beam", "m", None, default_text="100"
    )
    min_range: Real(ge=0, le=1e4) | None = key(
        "dvl: shortest slant range of a locked beam", "m", None, default_text="0.3"
    )
    beam_angle: Real(gt=0, le=80) | None = key(
        "dvl: Janus beam angle from the sensor's z axis", "deg", None, default_text="30"
    )
    surface_depth: Real(ge=0, le=1e3) | None = key(
        "gps: valid while the antenna is within this depth", "m", None, default_text="0.5"
    )

    def table(self) -> dict:
        """The table as ``navigation.sensors.parse_sensor`` reads it (the keys given)."""
        return self.model_dump(exclude_none=True, exclude_unset=True)


#: the observers with a compiled kernel (uvdp_mj.navigation.loopstate.OBSERVER_CODES)
OBSERVERS = ("truth", "passive", "ekf")

#: [navigation.params] of each observer: key → (type, unit, default, meaning), as
#: uvdp_mj.navigation.observers reads them (EKF.reset, ekf_params, ekf_initial_cov,
#: passive_gains, Passive.reset); the key reference prints them (keyref.observer_params)
OBSERVER_PARAMS: dict[str, dict[str, tuple[str, str, str, str]]] = {
    "ekf": {
        "initial_std": (
            "9 floats",
            "m, m/s, deg",
            "[1, 1, 1, 0.1, 0.1, 0.1, 2, 2, 2]",
            "1σ of the initial position (NED), velocity (NED) and attitude error: P₀'s first 9 "
            "diagonal entries (the biases' from their sensors' bias specifications)",
        ),
        "gate_probability": (
            "float",
            "—",
            "0.999",
            "χ² innovation gate: a measurement whose NIS exceeds the χ² quantile of this "
            "probability (its dimension's degrees of freedom) is rejected; 1 disables the gate",
        ),
        "delay": (
            '"replay" / "ignore"',
            "—",
            '"replay"',
            "a delayed measurement: replay = fused at its time of validity and the IMU "
            "propagation re-run to now; ignore = fused now as if current",
        ),
        "buffer_window": (
            "float",
            "s",
            "largest latency + 2·2000 m / sound speed + 0.5",
            "how far back the replay buffer reaches (older measurements are dropped, code −2)",
        ),
        "perturb_initial": (
            "bool",
            "—",
            "false",
            "draw the initial state from N(x₀, P₀) (the navigation seed) instead of starting "
            "at the truth: for consistency studies",
        ),
        "g": ("float", "m/s²", "9.81", "gravity in the IMU's specific-force model"),
    },
    "passive": {
        "bandwidth_max": (
            "6 floats",
            "rad/s",
            "[0.1, 0.1, 1, 1, 1, 1]",
            "the largest notch frequency Ω per DOF of the gain rule (the observer's bandwidth)",
        ),
        "omega": ("6 floats", "rad/s", "the gain rule's", "Ω per DOF, replacing the rule's"),
        "omega_velocity": (
            "6 floats",
            "rad/s",
            "the gain rule's",
            "the velocity injection's bandwidth per DOF",
        ),
        "bias_time_constant": ("float", "s", "1000", "T_b of the bias (slowly varying force)"),
        "max_step": ("float", "s", "0.01", "the longest step of its prediction between samples"),
    },
    "truth": {},
}


class NavigationConfig(_Model):
    """[navigation]: sensors with rates, delays and errors, and the observer the controller's
    observation comes from (uvdp_mj.navigation; DESIGN.md §9). Without it: the truth."""

    sensors: Annotated[list[NavSensorConfig], Field(max_length=16)] = key(
        "the sensors ([[navigation.sensors]] tables)", default=[]
    )
    observer: StrictStr = key(
        "truth (the true state; [plant.sensors] noise applies) | passive | ekf",
        default="truth", range_text="truth, passive, ekf",
    )  # fmt: skip
    params: dict[str, Any] = key(
        "the observer's parameters: the table [navigation.params] below (keys per observer)",
        "per key", {}, range_text="the keys of the observer (below)",
    )  # fmt: skip

    @model_validator(mode="after")
    def _known_params(self) -> NavigationConfig:
        known = OBSERVER_PARAMS.get(self.observer, {})
        for name in self.params:
            if name not in known:
                hint = difflib.get_close_matches(name, list(known), n=1)
                said = f"did you mean '{hint[0]}'? " if hint else ""
                raise ValueError(
                    f"params.{name}: not a parameter of the {self.observer} observer ({said}"
                    f"{', '.join(known) or 'it takes none'})"
                )
        return self

    def params_si(self) -> dict[str, Any]:
        """[navigation.params] as the observers read them: ``initial_std``'s attitude (its last
        three, deg in the file) in rad; every other key as given (SI)."""
        out = dict(self.params)
        if "initial_std" in out:
            sd = [float(v) for v in out["initial_std"]]
            out["initial_std"] = sd[:6] + [math.radians(v) for v in sd[6:]]
        return out

    @field_validator("observer")
    @classmethod
    def _known(cls, name: str) -> str:
        if name in OBSERVERS:
            return name
        if ":" in name:
            raise ValueError(
                f"plug-in observer {name!r}: not supported yet (an observer runs in the compiled "
                f"loop; one of {', '.join(OBSERVERS)})"
            )
        raise ValueError(f"unknown observer {name!r} (one of {', '.join(OBSERVERS)})")


class PlantConfig(_Model):
    """[plant]: what the vehicle meets beyond the model file."""

    deadzone: DeadzoneConfig = DeadzoneConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()
    current: CurrentConfig = CurrentConfig()
    waves: WavesConfig | None = None
    sensors: SensorConfig = SensorConfig()
    thrusters: ThrusterConfig = ThrusterConfig()
    faults: Annotated[list[FaultConfig], Field(max_length=MAX_ITEMS)] = []
    tether: TetherConfig | None = key(
        "a tether from an anchor to the vehicle (the keys below)",
        default=None,
        default_text="no tether",
    )
    seabed: SeabedConfig | None = key(
        "a flat bottom: a DVL's altitude and a contact surface (the keys below)",
        default=None,
        default_text="no seabed",
    )
    surface: StrictBool = key(
        "the free surface at z = 0 (NED): the buoyancy and its moment follow the submerged part "
        "of the hull, a thruster above it delivers nothing (false: deep water, z = 0 is only the "
        "origin, as in the paper case)",
        default=False,
    )


_Zeta = Real(gt=0, le=100)
_Omega = Real(gt=0, le=1e3)  # rad/s


class PrefilterConfig(_Model):
    """reference.prefilter: ÿ_ref = Ω²(y_d − y_ref) − 2ξΩ ẏ_ref (eq. 6), scalars or one per DOF."""

    zeta: _Zeta | Vec(_Zeta, 6) = key("damping ratio ξ, a scalar or one per DOF", default=3.0)
    omega: _Omega | Vec(
        _Omega, 6
    ) = key("natural frequency Ω, a scalar or one per DOF", "rad/s", 2.0)

    def zeta_vec(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.zeta, float), (6,)).copy()

    def omega_vec(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.omega, float), (6,)).copy()


class ReferenceConfig(_Model):
    """[reference]: a setpoint or timed waypoints (m, deg), through the shared pre-filter."""

    setpoint: Pose6 | None = key(
        "the desired pose y_d (x y z roll pitch yaw); or waypoints",
        "m, deg",
        None,
        range_text=f"each |·| ≤ {num_text(MAX_POSE)}; pitch in (−90, 90)",
    )
    waypoints: Annotated[list[Row7], Field(max_length=MAX_WAYPOINTS)] | None = key(
        "rows [t, x, y, z, roll, pitch, yaw], each held from t; or setpoint",
        "s, m, deg",
        None,
        range_text=f"t in [0, {num_text(MAX_DURATION)}] from 0, strictly increasing; each |pose| ≤ "
        f"{num_text(MAX_POSE)}; pitch in (−90, 90)",
    )
    prefilter: PrefilterConfig = PrefilterConfig()

    @field_validator("waypoints")
    @classmethod
    def _check_waypoints(cls, rows: list[tuple[float, ...]] | None) -> Any:
        if rows is None:
            return rows
        if len(rows) == 0:
            raise ValueError("needs at least one row [t, x, y, z, φ, θ, ψ]")
        if rows[0][0] != 0.0:
            raise ValueError(f"the first waypoint must be at t = 0 (got {rows[0][0]})")
        for i in range(1, len(rows)):
            if not rows[i][0] > rows[i - 1][0]:
                raise ValueError(f"times must strictly increase (row {i}: t = {rows[i][0]})")
        for i, row in enumerate(rows):
            big = [v for v in row[1:] if abs(v) > MAX_POSE]
            if big:
                raise ValueError(
                    f"row {i}: {big[0]:g} is outside ±{num_text(MAX_POSE)} (m or deg, the pose's range)"
                )
            _check_pitch(row[5], f"row {i}: ")
        return rows

    @field_validator("setpoint")
    @classmethod
    def _setpoint_pitch(cls, v: tuple | None) -> tuple | None:
        if v is not None:
            _check_pitch(v[4])
        return v

    @model_validator(mode="after")
    def _exactly_one(self) -> ReferenceConfig:
        if (self.setpoint is None) == (self.waypoints is None):
            raise ValueError("give exactly one of 'setpoint' and 'waypoints'")
        return self

    def setpoint_si(self) -> np.ndarray | None:
        """y_d in m and rad (None with waypoints)."""
        return None if self.setpoint is None else pose_to_si(self.setpoint)

    def waypoints_si(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (k,), poses (k, 6) in m and rad); a setpoint is one waypoint at t = 0."""
        if self.waypoints is None:
            return np.zeros(1), pose_to_si(self.setpoint)[None, :]
        rows = np.asarray(self.waypoints, float)
        return rows[:, 0].copy(), pose_to_si(rows[:, 1:])


class ControllerConfig(_Model):
    """[controller]: a registered controller and its parameter table."""

    name: StrictStr = key(
        "a registered controller (`uvdp list`), pkg.mod:Class or path/to/file.py:Class"
    )
    # a named parameter set of the controller (its class's ``presets``), resolved for the vehicle
    # when the run is built; ``params`` override it
    preset: StrictStr | None = key(
        "a named parameter set of the controller, resolved for the vehicle", default=None
    )
    params: dict[str, Any] = key(
        "the controller's parameters (over the preset); checked by the controller class",
        "see class",
        {},
    )

    @field_validator("name")
    @classmethod
    def _registered(cls, name: str, info: ValidationInfo) -> str:
        from uvdp_mj.control.controller import canonical_name, is_reference, registry

        if is_reference(name):  # "package.module:Class" | "path/to/file.py:Class" (from this file)
            return canonical_name(name, (info.context or {}).get("base_dir"))
        reg = registry()
        if name not in reg:
            raise ValueError(f"unknown controller '{name}' (registered: {', '.join(sorted(reg))})")
        return name

    @field_validator("preset")
    @classmethod
    def _preset_file(cls, preset: str | None, info: ValidationInfo) -> str | None:
        from uvdp_mj.control.tuned import (
            canonical_preset,  # "tuned:PATH" (from this file): absolute
        )

        return canonical_preset(preset, (info.context or {}).get("base_dir"))


class ExpectConfig(_Model):
    """[expect]: acceptance limits checked after the run (None = not checked)."""

    final_pose_error_max: Vec(Real(ge=0, le=MAX_FORCE), 6) | None = key(
        "limit on |η(T) − y_d| per DOF", "m, deg", None, default_text="not checked"
    )
    z_settle_time_max: Time | None = key(
        "limit on the time after which |z_i| stays below tolerance", "s", None,
        default_text="not checked",
    )  # fmt: skip
    iae_max: Vec(Real(ge=0, le=1e12), 6) | None = key(
        "limit on the IAE per DOF", "m·s, deg·s", None, default_text="not checked"
    )
    max_abs_thrust_max: Real(ge=0, le=1e9) | None = key(
        "limit on the largest |thrust|", "N", None, default_text="not checked"
    )
    status: Literal["ok", "diverged"] = key("the status the run must end with", default="ok")
    #: s, the scenario.duration the limits were measured for (a run of another one is warned of)
    duration: Duration | None = key(
        "the scenario.duration the limits were measured for (another one is warned of)",
        "s",
        None,
        default_text="not said",
    )

    def has_limits(self) -> bool:
        """Any numeric limit set (``status`` is not one: it holds at any duration)."""
        return any(
            v is not None
            for v in (self.final_pose_error_max, self.z_settle_time_max, self.iae_max,
                      self.max_abs_thrust_max)
        )  # fmt: skip


class OutputConfig(_Model):
    """[output]: what a run writes."""

    rerun: StrictBool = key("write recording.rrd (`uvdp run --no-rerun`)", default=True)
    plots: StrictBool = key("write figures/*.png (`uvdp run --no-plots`)", default=True)
    decimation: Int(ge=1, le=10**9) = key("record every N physics steps", "steps", 10)
    z_tolerance: Real(gt=0, le=100) = key(
        "the |z_i| band of the settling metric, a fraction of each DOF's step", "fraction", 0.01
    )
    # λ of the recorded z = ė + λe (1/s); None: the controller's own λ (1.0 if it has none).
    # `uvdp compare` sets it to the scenario controller's λ so every row measures the same z.
    z_lambda: Real(gt=0, le=1e3) | None = key(
        "λ of the recorded z = ė + λe", "1/s", None, default_text="the controller's λ"
    )
    # [t0, t1] (s) of the steady-state block of summary.json (metrics.steady_state): the
    # station-keeping statistics (watch circle, heading band, per-DOF RMS and max) over it
    steady_state_window: Vec(Time, 2) | None = key(
        "the steady-state statistics' window [t0, t1] (t0 < t1 ≤ scenario.duration)", "s", None,
        default_text="[the transient's end, scenario.duration]",
    )  # fmt: skip
    # label → overrides (--set syntax) of variants run alongside for the figures and the summary,
    # e.g. {"without compensator" = ["controller.params.use_compensator=false"]}
    compare: Annotated[dict[str, list[str]], Field(max_length=100)] = key(
        'variants run alongside: {label = ["key=value", …]} (--set syntax)', default={}
    )
    rosbag: StrictBool = key(
        "write rosbag/ (rosbag2, MCAP storage) with the run's series as ROS 2 messages "
        "(the ros2 extra: pip install 'uvdp-mj[ros2]'; docs/tutorials/ros2.md)",
        default=False,
    )

    @field_validator("steady_state_window")
    @classmethod
    def _window_order(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"[t0, t1] = [{v[0]:g}, {v[1]:g}] s needs t0 < t1")
        return v


class Scenario(_Model):
    """One run. ``source`` is the file it was loaded from (not a TOML key)."""

    scenario: ScenarioMeta
    sim: SimConfig = SimConfig()
    vehicle: VehicleConfig
    plant: PlantConfig = PlantConfig()
    reference: ReferenceConfig
    controller: ControllerConfig
    expect: ExpectConfig = ExpectConfig()
    output: OutputConfig = OutputConfig()
    navigation: NavigationConfig | None = key(
        "sensors and an observer (the keys below)", default=None, default_text="the truth"
    )

    _source: Path | None = PrivateAttr(default=None)
    _warnings: tuple[str, ...] = PrivateAttr(default=())

    def model_post_init(self, context: Any) -> None:
        if isinstance(context, dict) and context.get("source") is not None:
            self._source = Path(context["source"])

    @property
    def source(self) -> Path | None:
        """The scenario file (absolute), or None when built from a dict without one."""
        return self._source

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def warnings(self) -> tuple[str, ...]:
        """The load-time warnings (each ``<file>: <key>: <message>``), also issued with
        ``warnings.warn`` when the scenario was loaded."""
        return self._warnings


# -- helpers ---------------------------------------------------------------------------------------
def _check_pitch(theta: float, where: str = "") -> None:
    # ZYX Euler angles are singular at θ = ±90° (T(Θ), Fossen eq. 2.41); beyond, the pose is
    # another (φ ± 180°, 180° − θ, ψ ± 180°): a run would start, or aim, somewhere else
    if not -90.0 < theta < 90.0:
        raise ValueError(f"{where}pitch θ = {theta:g}° must lie strictly within (−90°, 90°)")


def pose_to_si(values: Any) -> np.ndarray:
    """A pose-like 6-vector (or rows of them) in m and deg → m and rad (last three columns)."""
    a = np.array(values, dtype=float)
    a[..., 3:6] = np.deg2rad(a[..., 3:6])
    return a


def _parse_value(text: str) -> Any:
    """A --set value: TOML if it parses, else the bare string. Never evaluated."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _split_override(item: str) -> tuple[str, Any]:
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise UvdpInputError(f"--set {item!r}: expected KEY=VALUE (e.g. controller.params.K=300)")
    return key, _parse_value(value.strip())


def apply_overrides(data: dict, overrides: list[str] | dict[str, Any] | None) -> dict:
    """Apply dotted-key overrides to a (nested dict) TOML document, in place; returns it.

    ``overrides`` is a list of ``"a.b.c=VALUE"`` strings (VALUE parsed as TOML) or a mapping
    ``{"a.b.c": value}`` of already-typed values (used by sweeps and ``uvdp compare``).
    """
    if not overrides:
        return data
    items = overrides.items() if isinstance(overrides, dict) else map(_split_override, overrides)
    for key, value in items:
        parts = [p.strip() for p in key.split(".")]
        if any(not p for p in parts):
            raise UvdpInputError(f"--set {key}: empty key segment")
        cur: Any = data
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            where = ".".join(parts[: i + 1])
            if isinstance(cur, list):
                if not part.isdigit() or int(part) >= len(cur):
                    raise UvdpInputError(
                        f"--set {key}: {where}: index out of range (list has {len(cur)} items)"
                    )
                idx = int(part)
                if last:
                    cur[idx] = copy.deepcopy(value)  # never alias the caller's tables
                else:
                    cur = cur[idx]
            elif isinstance(cur, dict):
                if last:
                    # a copy: a later "a.b" must not write into the caller's {} given as "a"
                    cur[part] = copy.deepcopy(value)
                else:
                    nxt = cur.setdefault(part, {})
                    if not isinstance(nxt, dict | list):
                        raise UvdpInputError(
                            f"--set {key}: {where} is a value ({nxt!r}), not a table"
                        )
                    cur = nxt
            else:  # pragma: no cover - guarded above
                raise UvdpInputError(f"--set {key}: {where} is not a table")
    return data


def _is_union_tag(item: Any, cur: Any) -> bool:
    return isinstance(item, str) and not isinstance(cur, dict)


#: a union member's name that pydantic puts into an error location ('constrained-float',
#: 'list[constrained-float]', 'function-after[...]', 'float', 'DeadzoneConfig'); a key of the
#: schema is snake_case, so it never looks like one
_GENERATED_TAG = re.compile(r"[\[\-]|^(float|int|str|bool|none|list|tuple|dict)$|^[A-Z]")


def _error_path(loc: tuple, data: Any) -> tuple[str, tuple]:
    """Dotted path of a pydantic error location, walking the input (drops union-member tags).

    Returns (path, group): errors of one (untagged) union share a group (the path up to the tag).
    Keys that contain a dot are quoted (``parameters."plant.deadzone.upper"``).
    """
    parts: list[str] = []
    cur: Any = data
    group: tuple | None = None
    for k, item in enumerate(loc):
        nxt = loc[k + 1] if k + 1 < len(loc) else None
        if isinstance(item, int):
            parts.append(f"[{item}]")
            cur = cur[item] if isinstance(cur, list | tuple) and item < len(cur) else None
        elif isinstance(cur, dict) and item not in cur and _GENERATED_TAG.search(item):
            # a member tag of a union whose input is a table (e.g. lower = { a = 1 })
            if group is None:
                group = tuple(parts)
        elif isinstance(cur, dict):
            child = cur.get(item)
            if (
                isinstance(nxt, str)
                and nxt in cur
                and not (isinstance(child, dict) and nxt in child)
            ):
                continue  # a tagged-union tag that happens to equal a key of this table
            parts.append(f'"{item}"' if "." in item else item)
            cur = child
        elif group is None:  # a union member tag like 'constrained-float'
            group = tuple(parts)
    path = ".".join(parts).replace(".[", "[")
    return path, (group if group is not None else tuple(parts) + ("#",))


# -- error messages in TOML's words ----------------------------------------------------------------
# Every pydantic error type the scenario and sweep schemas can produce (found by the adversarial
# test, tests/test_adversarial.py), and what the one error line says instead of pydantic's words:
#
#   type errors (float_type, int_type, string_type, bool_type, list_type, tuple_type, dict_type,
#   model_type, path_type)      "expected <what the key takes> (got <value as TOML>)", e.g.
#                               "expected a list of 6 numbers", "a number > 0", "a table",
#                               "true or false", "a number ≤ 0 or a list of numbers ≤ 0"
#   finite_number               "must be a finite number (not nan or ±inf)"
#   greater_than[_equal], less_than[_equal]   "must be greater than (or equal to) N" …
#   literal_error               'must be one of "a", "b" or "c"' (TOML strings)
#   missing                     "required key (not given)"
#   extra_forbidden             "unknown key"
#   too_short / too_long        "needs N values, has M" / "needs at most N values, has M"
#   string_pattern_mismatch     "may contain only letters, digits, '_', '.' and '-'"
#   string_too_long             "must have at most N characters"
#   value_error                 the validator's own message ("Value error, " dropped)
#   distribution (sweeps)       the discriminator's own message (the distributions it takes)
# Anything else keeps pydantic's message with its "Input should be" turned into "must be".
_TYPE_ERRORS = frozenset(
    {"float_type", "int_type", "string_type", "bool_type", "list_type", "tuple_type", "dict_type",
     "model_type", "model_attributes_type", "path_type", "union_tag_invalid"}
)  # fmt: skip
_NAME_PATTERN = r"^[A-Za-z0-9_.\-]+$"


def _unwrap(ann: Any) -> tuple[Any, list]:
    """(the bare type, its metadata) of a possibly nested ``Annotated``."""
    import typing

    meta: list = []
    while typing.get_origin(ann) is Annotated:
        base, *extra = typing.get_args(ann)
        for m in extra:
            meta.extend(getattr(m, "metadata", None) or [m])  # a FieldInfo holds constraints
        ann = base
    return ann, meta


def _union_members(ann: Any) -> list | None:
    import types
    import typing

    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        return list(typing.get_args(ann))
    return None


def _member_by_tag(members: list, tag: str) -> Any:
    for m in members:
        _, meta = _unwrap(m)
        if any(isinstance(x, Tag) and x.tag == tag for x in meta):
            return m
    return None


def _annotation_at(model: type, loc: tuple) -> Any:
    """The annotation of the schema at an error location, up to the first union-member tag
    (whose error belongs to the union as a whole), or None when the path leaves the schema."""
    import typing

    ann: Any = model
    for item in loc:
        bare, _ = _unwrap(ann)
        members = _union_members(bare)
        if members is not None:
            members = [m for m in members if m is not type(None)]  # optional: no tag in loc
            if len(members) == 1:
                bare, _ = _unwrap(members[0])
                members = _union_members(bare)
        if members is not None:
            member = _member_by_tag(members, item) if isinstance(item, str) else None
            if member is None:
                return ann  # an untagged union's member tag: describe the union
            ann = member
            continue
        origin = typing.get_origin(bare)
        if isinstance(bare, type) and issubclass(bare, BaseModel):
            if not isinstance(item, str) or item not in bare.model_fields:
                return None
            f = bare.model_fields[item]
            ann = Annotated[(f.annotation, *f.metadata)] if f.metadata else f.annotation
        elif origin in (list, tuple) and isinstance(item, int):
            ann = typing.get_args(bare)[0]
        elif origin is dict:
            ann = typing.get_args(bare)[1]
        else:
            return None
    return ann


def bounds_of(meta: list) -> tuple[tuple[float, bool] | None, tuple[float, bool] | None]:
    """((low, inclusive) | None, (high, inclusive) | None) of a type's constraints."""
    from annotated_types import Ge, Gt, Le, Lt

    lo = hi = None
    for m in meta:
        if isinstance(m, Gt):
            lo = (m.gt, False)
        elif isinstance(m, Ge):
            lo = (m.ge, True)
        elif isinstance(m, Lt):
            hi = (m.lt, False)
        elif isinstance(m, Le):
            hi = (m.le, True)
    return lo, hi


def range_words(meta: list) -> str:
    """A type's bounds as an interval (``[0, 30]``, ``(0, 1e7]``) or one side (``≥ 0``)."""
    lo, hi = bounds_of(meta)
    if lo is not None and hi is not None:
        return (f"{'[' if lo[1] else '('}{num_text(lo[0])}, "
                f"{num_text(hi[0])}{']' if hi[1] else ')'}")  # fmt: skip
    if lo is not None:
        return f"{'≥' if lo[1] else '>'} {num_text(lo[0])}"
    if hi is not None:
        return f"{'≤' if hi[1] else '<'} {num_text(hi[0])}"
    return ""


def _bound_words(meta: list) -> str:
    """A type's bounds in an error line: `` > 0 and ≤ 1e7``."""
    lo, hi = bounds_of(meta)
    words = []
    if lo is not None:
        words.append(f"{'≥' if lo[1] else '>'} {num_text(lo[0])}")
    if hi is not None:
        words.append(f"{'≤' if hi[1] else '<'} {num_text(hi[0])}")
    return (" " + " and ".join(words)) if words else ""


def _length(meta: list) -> tuple[int | None, int | None]:
    from annotated_types import MaxLen, MinLen

    lo = next((m.min_length for m in meta if isinstance(m, MinLen)), None)
    hi = next((m.max_length for m in meta if isinstance(m, MaxLen)), None)
    return lo, hi


def _describe(ann: Any, plural: bool = False) -> str:
    """What a key of the schema takes, in TOML's words ("a list of 6 numbers ≥ 0")."""
    import typing

    bare, meta = _unwrap(ann)
    members = _union_members(bare)
    if members is not None:
        words = [_describe(m, plural) for m in members if m is not type(None)]
        words = list(dict.fromkeys(words))
        return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]
    origin = typing.get_origin(bare)
    if bare is bool:
        return "true or false"
    if bare is float:
        return ("numbers" if plural else "a number") + _bound_words(meta)
    if bare is int:
        return ("integers" if plural else "an integer") + _bound_words(meta)
    if bare is str:
        return "strings" if plural else "a string"
    if bare is Path:
        return "paths (strings)" if plural else "a path (a string)"
    if origin is Literal:
        opts = [f'"{a}"' if isinstance(a, str) else repr(a) for a in typing.get_args(bare)]
        text = opts[0] if len(opts) == 1 else ", ".join(opts[:-1]) + " or " + opts[-1]
        return ("each " if plural else "") + f"one of {text}"
    if origin in (list, tuple):
        lo, hi = _length(meta)
        item = _describe(typing.get_args(bare)[0], plural=True)
        if lo is not None and lo == hi:
            what = f"list{'s' if plural else ''} of {lo} {item}"
        elif lo:
            what = f"list{'s' if plural else ''} of at least {lo} {item}"
        else:
            what = f"list{'s' if plural else ''} of {item}"
        return what if plural else f"a {what}"
    if origin is dict or (isinstance(bare, type) and issubclass(bare, BaseModel)):
        return "tables" if plural else "a table"
    if bare is Any:
        return "values" if plural else "a value"
    return "values" if plural else "a value"


def toml_repr(v: Any, basic: bool = False) -> str:
    """A value as TOML writes it (``true``, ``nan``, ``'text'``, ``[1, 2]``, ``{ a = 1 }``,
    ``2026-01-01``), for the "(got …)" of an error line; ``basic``: strings in double quotes
    (TOML basic strings, as in a ``--set`` of a shell command)."""
    import datetime

    if basic and isinstance(v, str):
        return json.dumps(v)
    if basic and isinstance(v, list | tuple):
        return "[" + ", ".join(toml_repr(x, True) for x in v) + "]"
    if basic and isinstance(v, dict) and v:
        keys = [k if re.fullmatch(r"[A-Za-z0-9_-]+", str(k)) else json.dumps(str(k)) for k in v]
        items = (f"{k} = {toml_repr(x, True)}" for k, x in zip(keys, v.values(), strict=True))
        return "{ " + ", ".join(items) + " }"

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return f"'{v}'" if "'" not in v and "\n" not in v else json.dumps(v, ensure_ascii=False)
    if isinstance(v, datetime.date | datetime.time):
        return v.isoformat()
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_repr(x) for x in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        keys = [k if re.fullmatch(r"[A-Za-z0-9_-]+", str(k)) else json.dumps(str(k)) for k in v]
        items = (f"{k} = {toml_repr(x)}" for k, x in zip(keys, v.values(), strict=True))
        return "{ " + ", ".join(items) + " }"
    if v is None:
        return "nothing"
    return repr(v)


def _toml_message(err: dict, model: type | None) -> str:
    """One pydantic error in TOML's words (the table above)."""
    kind, ctx = err["type"], err.get("ctx") or {}
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if kind in _TYPE_ERRORS:
        ann = _annotation_at(model, err["loc"]) if model is not None else None
        return f"expected {_describe(ann)}" if ann is not None else "has the wrong type"
    if kind == "finite_number":
        return "must be a finite number (not nan or ±inf)"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        bound = next(iter(ctx.values()), "")
        bound = num_text(bound) if isinstance(bound, float | int) else bound
        words = {"greater_than": "greater than", "greater_than_equal": "greater than or equal to",
                 "less_than": "less than", "less_than_equal": "less than or equal to"}  # fmt: skip
        return f"must be {words[kind]} {bound}"
    if kind == "literal_error":
        expected = str(ctx.get("expected", "")).replace("'", '"')
        return f"must be one of {expected}" if " or " in expected else f"must be {expected}"
    if kind == "missing":
        ann = _annotation_at(model, err["loc"]) if model is not None else None
        what = "table" if ann is not None and _describe(ann) == "a table" else "key"
        return f"required {what} (not given)"
    if kind == "extra_forbidden":
        return "unknown key" + _did_you_mean(err["loc"], model)
    if kind == "too_short":
        return f"needs {ctx.get('min_length')} values, has {ctx.get('actual_length')}"
    if kind == "too_long":
        return f"needs at most {ctx.get('max_length')} values, has {ctx.get('actual_length')}"
    if kind == "string_pattern_mismatch":
        if ctx.get("pattern") == _NAME_PATTERN:
            return "may contain only letters, digits, '_', '.' and '-'"
        return f"must match the pattern {ctx.get('pattern')}"
    if kind == "string_too_long":
        return f"must have at most {ctx.get('max_length')} characters"
    return msg.replace("Input should be", "must be")


def _did_you_mean(loc: tuple, model: type | None) -> str:
    """`` (did you mean plant.waves.hs?)`` for an unknown key of the scenario schema: the nearest
    known key (``uvdp_mj.config.keyref.suggest``, difflib), or ``""``."""
    if model is not Scenario or not loc:
        return ""
    from uvdp_mj.config.keyref import suggest

    path = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[")
    near = suggest(path)
    return f" (did you mean {near}?)" if near else ""


def _format_validation_error(exc: ValidationError, data: dict, file: str) -> str:
    errors = exc.errors(include_url=False)
    # a list with a bad item is also reported "too short after validation" (the bad item does not
    # count): that length error is pydantic's artefact, the item's error is the one to show
    items = [e["loc"] for e in errors]
    errors = [
        e
        for e in errors
        if e["type"] not in ("too_short", "too_long")
        or not any(len(o) > len(e["loc"]) and o[: len(e["loc"])] == e["loc"] for o in items)
    ]
    model = exc.title and {"Scenario": Scenario, "SweepConfig": SweepConfig}.get(exc.title)
    # one representative per location; within a union prefer a value error over a type mismatch
    best: dict[tuple, tuple[tuple, str]] = {}
    order: list[tuple] = []
    for err in errors:
        path, group = _error_path(err["loc"], data)
        msg = _toml_message(err, model)
        if err["type"] not in ("missing", "extra_forbidden", "value_error") and "input" in err:
            inp = err["input"]
            if isinstance(inp, dict) and "(got " not in msg and err["type"] in _TYPE_ERRORS:
                msg = f"{msg} (got a table)"
            elif not isinstance(inp, dict) and "(got " not in msg:
                text = toml_repr(inp)
                msg = f"{msg} (got {text if len(text) <= 60 else text[:57] + '...'})"
        score = (err["type"] not in _TYPE_ERRORS, path.count(".") + path.count("["))
        if group not in best:
            order.append(group)
            best[group] = (score, f"{path or '<top level>'}: {msg}")
        elif score > best[group][0]:
            best[group] = (score, f"{path or '<top level>'}: {msg}")
    # a misspelt key first: its "did you mean" also explains the "required key" of the real one
    first = next((g for g in order if "(did you mean " in best[g][1]), order[0])
    line = f"{file}: {best[first][1]}"
    if len(order) > 1:
        more = len(order) - 1
        line += f" (and {more} more error{'s' if more > 1 else ''})"
    return line


def validate_scenario(
    data: dict, source: str | Path | None = None, overrides: Any = None
) -> Scenario:
    """Validate a TOML document (nested dict) into a Scenario; errors → one-line UvdpInputError.

    The controller's parameter table is checked with its class's ``from_config`` too.
    ``overrides``: the ``--set`` items already applied to ``data`` (their keys decide the
    duration warning, see ``scenario_warnings``).
    """
    file = str(source) if source is not None else "<scenario>"
    base_dir = Path(source).resolve().parent if source is not None else Path.cwd()
    context = {"base_dir": base_dir, "source": Path(source).resolve() if source else None}
    try:
        scn = Scenario.model_validate(data, context=context)
    except ValidationError as exc:
        raise UvdpInputError(_format_validation_error(exc, data, file)) from None
    _check_cross_keys(scn, file)
    bounds_notes = _check_bounds(scn, file)
    _check_tether(scn, file)
    _check_navigation(scn, file)
    _check_controller_params(scn, file)
    _check_rosbag(scn, file)
    found = bounds_notes + scenario_warnings(scn, file, _override_keys(overrides))
    if found:
        import warnings

        scn._warnings = tuple(found)
        for w in found:
            warnings.warn(w, UserWarning, stacklevel=3)
    return scn


def _override_keys(overrides: Any) -> list[str]:
    if not overrides:
        return []
    if isinstance(overrides, dict):
        return [str(k).strip() for k in overrides]
    return [item.partition("=")[0].strip() for item in overrides]


def scenario_warnings(scn: Scenario, file: str, override_keys: list[str] = ()) -> list[str]:
    """Inputs that are valid but probably not what was meant (each ``<file>: <key>: <message>``):

    * ``[plant.deadzone]`` bounds without a ``level``: the level defaults to "none", which
      ignores them;
    * ``[expect]`` limits measured for another duration: ``expect.duration`` differs from
      ``scenario.duration``; or ``scenario.duration`` was set by an override (``--set``, a
      sweep's ``[set]``/parameters) while ``expect.duration`` is not given and no ``expect`` key
      is overridden alongside.
    """
    out = []
    dz = scn.plant.deadzone
    if "level" not in dz.model_fields_set and (dz.lower is not None or dz.upper is not None):
        given = " and ".join(k for k in ("lower", "upper") if getattr(dz, k) is not None)
        out.append(
            f'{file}: plant.deadzone.level: not given, so it is "none" and the {given} '
            'bound(s) are ignored; set level = "dof" (per DOF) or "thruster" (per thruster)'
        )
    nav, sn = scn.navigation, scn.plant.sensors
    if nav is not None and nav.observer != "truth":
        given = [k for k in ("position_std", "attitude_std", "velocity_std") if getattr(sn, k) > 0]
        if given:
            out.append(
                f"{file}: plant.sensors.{given[0]}: ignored with navigation.observer = "
                f'"{nav.observer}" (the controller sees the estimate; [plant.sensors] is the '
                'shorthand of the "truth" observer)'
            )
    ex, duration = scn.expect, scn.scenario.duration
    rows = scn.reference.waypoints or []
    late = [i for i, row in enumerate(rows) if row[0] >= duration]
    if late:
        out.append(
            f"{file}: reference.waypoints: row {late[0]} (t = {rows[late[0]][0]:g} s) is at or "
            f"after the end of the run (scenario.duration = {duration:g} s): "
            f"{len(late)} row(s) never reached"
        )
    if ex.has_limits():
        if ex.duration is not None and not math.isclose(ex.duration, duration, rel_tol=1e-9):
            out.append(
                f"{file}: expect.duration: the [expect] limits were measured for "
                f"{ex.duration:g} s but scenario.duration = {duration:g} s: they may not apply"
            )
        elif ex.duration is None:
            durs = [k for k in override_keys if k in ("scenario.duration", "scenario")]
            exps = [k for k in override_keys if k == "expect" or k.startswith("expect.")]
            if durs and not exps:
                out.append(
                    f"{file}: expect.duration: scenario.duration is overridden "
                    f"({duration:g} s) but the [expect] limits were written for the file's "
                    "duration: they may not apply (say expect.duration in the file, or set the "
                    "limits alongside)"
                )
    return out


#: the relations between keys, checked at load time (bad input, exit 2) and listed in the key
#: reference (docs/SCENARIO.md): (the key named in the error, the rule)
RELATIONS = (
    ("sim.control_period", "a whole multiple (≥ 1) of sim.timestep (relative tolerance 1e-9)"),
    ("sim.control_period", "≤ scenario.duration (at least one control step)"),
    ("scenario.duration", "a whole number (≥ 1) of sim.timestep, at most 2**40 ≈ 1.1e12 physics "
     "steps (uvdp_mj.config.limits.MAX_STEPS)"),
    ("plant.waves.tp", "≥ 20·sim.timestep: the highest component (5·ω_p) gets ≥ 4 physics steps "
     "per period"),
    ("plant.disturbance.omega", "≤ π / sim.timestep (the Nyquist frequency of the physics step)"),
    ("plant.current.speed", "speed_min ≤ speed ≤ speed_max; direction_min ≤ direction ≤ "
     "direction_max; a *_std > 0 needs its *_time_constant"),
    ("plant.faults[i].value", "kind 'stuck': within the thruster's limits (checked when the run "
     "is built); 'efficiency': in [0, 1]; 'off': absent"),
    ("plant.faults[i].thruster", "a thruster of the model (by name, or an index below their "
     "number; checked when the run is built)"),
    ("reference.waypoints", "the first row at t = 0, times strictly increasing; a row at or after "
     "scenario.duration is never reached (warned of)"),
    ("plant.deadzone.lower", "at level 'dof': required, a scalar or 6 values (likewise upper)"),
    ("output.steady_state_window", "[t0, t1] with t0 < t1 ≤ scenario.duration"),
    ("vehicle.initial_pose", "with [plant.seabed]: z above the seabed under (x, y); with "
     "plant.surface: z ≥ 0 (likewise reference.setpoint and every reference.waypoints row; a "
     "set-point at z = 0 is warned of)"),
)  # fmt: skip


def _check_cross_keys(scn: Scenario, file: str) -> None:
    """Constraints between sections (``RELATIONS``; the duration is a whole number of physics
    steps, ≥ 1, and at most ``uvdp_mj.config.limits.MAX_STEPS``)."""
    from uvdp_mj.config.limits import check_steps

    duration, ts = scn.scenario.duration, scn.sim.timestep
    check_steps(duration, ts, file)
    steps = duration / ts
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise UvdpInputError(
            f"{file}: scenario.duration: must be a whole number (≥ 1) of sim.timestep = "
            f"{ts:g} s (got {duration:g} s = {steps:g} steps)"
        )
    cp = scn.sim.control_period
    if cp > duration * (1 + 1e-9):
        raise UvdpInputError(
            f"{file}: sim.control_period: {cp:g} s is longer than scenario.duration = "
            f"{duration:g} s (the controller would never run)"
        )
    waves = scn.plant.waves
    if waves is not None and waves.tp < 20 * ts:
        raise UvdpInputError(
            f"{file}: plant.waves.tp: {waves.tp:g} s is too short for sim.timestep = {ts:g} s "
            f"(the highest wave component, 5·ω_p, needs tp ≥ 20·timestep = {20 * ts:g} s)"
        )
    win = scn.output.steady_state_window
    if win is not None and win[1] > duration * (1 + 1e-9):
        raise UvdpInputError(
            f"{file}: output.steady_state_window: t1 = {win[1]:g} s is after the end of the run "
            f"(scenario.duration = {duration:g} s)"
        )
    omega = scn.plant.disturbance.omega
    if omega > math.pi / ts:
        raise UvdpInputError(
            f"{file}: plant.disturbance.omega: {omega:g} rad/s is above the Nyquist frequency "
            f"π / sim.timestep = {math.pi / ts:g} rad/s (the physics step cannot resolve it)"
        )


def _check_bounds(scn: Scenario, file: str) -> list[str]:
    """The vehicle's origin at t = 0 and every set-point (reference.setpoint, each row of
    reference.waypoints) between the free surface (plant.surface: z ≥ 0, NED) and the seabed
    ([plant.seabed]: z < its depth under the pose): else exit 2 naming the key. A set-point
    exactly at the surface is allowed, and warned of (the hull is then partly out of the water)."""
    bed = scn.plant.seabed
    ref = scn.reference
    poses = [("vehicle.initial_pose", scn.vehicle.initial_pose)]
    if ref.setpoint is not None:
        poses.append(("reference.setpoint", ref.setpoint))
    for i, row in enumerate(ref.waypoints or []):
        poses.append((f"reference.waypoints[{i}]", tuple(row[1:])))
    notes = []
    for what, pose in poses:
        x, y, z = (float(v) for v in pose[:3])
        if bed is not None:
            zb = bed.depth_at(x, y)
            if z >= zb:
                raise UvdpInputError(
                    f"{file}: {what}: z = {z:g} m is at or below the seabed (plant.seabed: "
                    f"z = {zb:g} m under x = {x:g}, y = {y:g} m; NED, z down)"
                )
        if scn.plant.surface and z < 0.0:
            raise UvdpInputError(
                f"{file}: {what}: z = {z:g} m is above the free surface z = 0 (plant.surface = "
                "true; NED: depth is +z)"
            )
        if scn.plant.surface and z == 0.0 and what != "vehicle.initial_pose":
            notes.append(
                f"{file}: {what}: z = 0 holds the vehicle's origin at the free surface: the hull "
                "is partly out of the water there (its buoyancy reduced, thrusters above it idle)"
            )
    return notes


def _check_tether(scn: Scenario, file: str) -> None:
    """A [plant.tether] must reach from its anchor (at t = 0) to the initial attach point."""
    tether = scn.plant.tether
    if tether is None:
        return
    from uvdp_mj.physics.kinematics import rzyx

    pose = np.asarray(scn.vehicle.initial_pose, float)
    attach = pose[:3] + rzyx(*np.deg2rad(pose[3:])) @ np.asarray(tether.attach, float)
    try:
        tether.check_reach(attach)
    except UvdpInputError as exc:
        raise UvdpInputError(f"{file}: {exc}") from None


def navigation_specs(scn: Scenario) -> tuple:
    """The parsed sensor specs of [[navigation.sensors]] (SI; ``UvdpInputError`` naming the key:
    kind-specific keys, a latency not shorter than the run, a DVL without [plant.seabed])."""
    from uvdp_mj.navigation.sensors import parse_sensors

    nav = scn.navigation
    if nav is None or not nav.sensors:
        return ()
    seabed = scn.plant.seabed.seabed() if scn.plant.seabed is not None else None
    return parse_sensors(
        [s.table() for s in nav.sensors], duration=scn.scenario.duration, seabed=seabed
    )


def _check_navigation(scn: Scenario, file: str) -> None:
    """[navigation]: the sensors parse, and the observer can be built from them (at load time:
    bad input is exit 2 with nothing written)."""
    nav = scn.navigation
    if nav is None:
        return
    try:
        specs = navigation_specs(scn)
        if nav.observer == "ekf" and not any(s.kind == "imu" for s in specs):
            raise UvdpInputError(
                "navigation.observer: the ekf needs an imu in [[navigation.sensors]]"
            )
        if nav.observer == "passive":
            from uvdp_mj.navigation.observers import passive_gains

            class _Unit:  # the gain rule's sensor check only needs the rates
                M_RB = M_A = np.eye(6)
                D_l = np.ones(6)

            try:
                passive_gains(_Unit, specs, nav.params_si())
            except ValueError as exc:
                if "pose measurement" in str(exc):
                    raise UvdpInputError(str(exc)) from None
            except Exception:
                pass  # the rest is checked against the vehicle when the run is built
    except UvdpInputError as exc:
        raise UvdpInputError(f"{file}: {exc}") from None


def _check_rosbag(scn: Scenario, file: str) -> None:
    """output.rosbag needs the bag writer (rosbags) and the message packages (the ros2 extra)."""
    if not scn.output.rosbag:
        return
    import importlib.util

    missing = [m for m in ("rosbags", "rclpy", "nav_msgs") if importlib.util.find_spec(m) is None]
    if missing:
        raise UvdpInputError(
            f"{file}: output.rosbag: needs ROS 2's Python packages ({', '.join(missing)} not "
            "installed): pip install 'uvdp-mj[ros2]'"
        )


def _check_controller_params(scn: Scenario, file: str) -> None:
    from uvdp_mj.control.controller import get_controller_class, registry

    name = scn.controller.name
    try:
        cls = get_controller_class(name)
    except UvdpInputError as exc:
        raise UvdpInputError(f"{file}: {exc}") from None
    except Exception as exc:  # a registered plug-in that cannot be imported
        raise UvdpInputError(
            f"{file}: controller.name: cannot load controller '{name}' "
            f"({registry()[name]}): {type(exc).__name__}: {exc}"
        ) from None
    preset = scn.controller.preset
    try:
        if preset is not None:
            cls.get_preset(preset)
        if preset is None:
            cls.from_config(dict(scn.controller.params))
        else:  # the preset's values need the vehicle: the whole table is checked at build
            cls.check_keys(dict(scn.controller.params))
    except UvdpInputError as exc:
        msg = toml_words(str(exc))
        if not msg.startswith("controller."):
            msg = f"controller.params: {msg}"
        raise UvdpInputError(f"{file}: {msg}") from None


#: pydantic's phrases in a message that did not come through ``_format_validation_error`` (the
#: controller's parameter check, ``uvdp_mj.control.controller._checked``) → TOML's words
_PYDANTIC_PHRASES = (
    (r"Input should be a valid number(, unable to parse string as a number)?", "expected a number"),
    (r"Input should be a valid integer(, [^(]*)?", "expected an integer"),
    (r"Input should be a valid string", "expected a string"),
    (r"Input should be a valid boolean(, [^(]*)?", "expected true or false"),
    (r"Input should be a valid (tuple|list)", "expected an array [...]"),
    (r"Input should be an array", "expected an array"),
    (r"Input should be a valid dictionary( or instance of \w+)?", "expected a table"),
    (r"Input should be a finite number", "must be a finite number (not nan or ±inf)"),
    (r"(Tuple|List) should have at least (\d+) items? after validation, not (\d+)",
     r"needs \2 values, has \3"),
    (r"(Tuple|List) should have at most (\d+) items? after validation, not (\d+)",
     r"needs at most \2 values, has \3"),
    (r"Field required", "required key (not given)"),
    (r"Extra inputs are not permitted", "unknown key"),
    (r"Input should be", "must be"),
)  # fmt: skip


def toml_words(msg: str) -> str:
    """A message with pydantic's phrases replaced by TOML's words (``_PYDANTIC_PHRASES``)."""

    for pattern, words in _PYDANTIC_PHRASES:
        msg = re.sub(pattern, words, msg)
    return msg


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; missing file and syntax errors → UvdpInputError naming the file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise UvdpInputError(f"{p}: file not found") from None
    except IsADirectoryError:
        raise UvdpInputError(f"{p}: is a directory, not a scenario file") from None
    except PermissionError:
        raise UvdpInputError(f"{p}: permission denied") from None
    except UnicodeDecodeError as exc:
        raise UvdpInputError(f"{p}: not UTF-8 text ({exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UvdpInputError(f"{p}: TOML syntax error: {exc}") from None


def load_scenario(
    path: str | Path, overrides: list[str] | dict[str, Any] | None = None
) -> Scenario:
    """Read, override (``--set``), validate. Every input problem is one ``UvdpInputError`` line
    ``"<file>: <dotted.key.path>: <message>"``."""
    data = read_toml(path)
    try:
        apply_overrides(data, overrides)
    except UvdpInputError as exc:
        raise UvdpInputError(f"{path}: {exc}") from None
    return validate_scenario(data, source=path, overrides=overrides)


def scenario_to_dict(scn: Scenario) -> dict[str, Any]:
    """The resolved configuration (JSON-ready, defaults filled in) plus ``source``."""
    out = scn.model_dump(mode="json")
    out["source"] = str(scn.source) if scn.source is not None else None
    return out


# -- sweep files -----------------------------------------------------------------------------------
Pair = Annotated[tuple[Float, ...], Field(min_length=2, max_length=2)]


class Uniform(_Model):
    """{ uniform = [low, high] }"""

    uniform: Pair

    @field_validator("uniform")
    @classmethod
    def _ordered(cls, v):
        if not v[0] < v[1]:
            raise ValueError(f"needs low < high (got {list(v)})")
        if not math.isfinite(v[1] - v[0]):  # numpy draws from low + (high − low)·u
            raise ValueError(f"needs a finite width high − low (got {list(v)})")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list:
        return [float(x) for x in rng.uniform(self.uniform[0], self.uniform[1], n)]


class LogUniform(_Model):
    """{ loguniform = [low, high] }, 0 < low < high"""

    loguniform: Pair

    @field_validator("loguniform")
    @classmethod
    def _ordered(cls, v):
        if not 0 < v[0] < v[1]:
            raise ValueError(f"needs 0 < low < high (got {list(v)})")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list:
        lo, hi = np.log(self.loguniform[0]), np.log(self.loguniform[1])
        return [float(x) for x in np.exp(rng.uniform(lo, hi, n))]


class Normal(_Model):
    """{ normal = [mean, std] }, std ≥ 0"""

    normal: Pair

    @field_validator("normal")
    @classmethod
    def _std(cls, v):
        if v[1] < 0:
            raise ValueError(f"needs std >= 0 (got {v[1]})")
        return (v[0], abs(v[1]))  # -0.0 is ≥ 0, but numpy refuses it as a scale

    def sample(self, rng: np.random.Generator, n: int) -> list:
        return [float(x) for x in rng.normal(self.normal[0], self.normal[1], n)]


class Choice(_Model):
    """{ choice = [a, b, …] } (any TOML values; uniform over the list)"""

    choice: Annotated[list[Any], Field(min_length=1)]

    def sample(self, rng: np.random.Generator, n: int) -> list:
        return [self.choice[int(i)] for i in rng.integers(0, len(self.choice), n)]


class SameAs(_Model):
    """{ same_as = "other.dotted.key" }: the value sampled for another parameter (e.g. a
    buoyancy scale that follows the mass scale, so the vehicle stays trimmed)."""

    same_as: StrictStr


def _distribution_kind(v: Any) -> str | None:
    if isinstance(v, list | tuple):
        return "vector"
    if isinstance(v, dict):
        kinds = [k for k in ("uniform", "loguniform", "normal", "choice", "same_as") if k in v]
        return kinds[0] if len(kinds) == 1 else None
    if isinstance(v, BaseModel):  # serialising: a model's one field is its tag
        return next(iter(type(v).model_fields))
    return getattr(v, "kind", None)


_DIST_HELP = (
    "expected one of { uniform = [lo, hi] }, { loguniform = [lo, hi] }, { normal = [mean, std] }, "
    "{ choice = [...] }"
)


def _component_kind(v: Any) -> str | None:
    if isinstance(v, int | float) and not isinstance(v, bool):
        return "fixed"
    return _distribution_kind(v) if isinstance(v, dict | BaseModel) else None


Component = Annotated[
    Annotated[Uniform, Tag("uniform")]
    | Annotated[LogUniform, Tag("loguniform")]
    | Annotated[Normal, Tag("normal")]
    | Annotated[Choice, Tag("choice")]
    | Annotated[Float, Tag("fixed")],
    Discriminator(
        _component_kind,
        custom_error_type="distribution",
        custom_error_message=_DIST_HELP + " or a number (a fixed component)",
    ),
]


class Vector(_Model):
    """[d0, d1, …]: one distribution (or a fixed number) per component of a list-valued key,
    e.g. ``"plant.current.velocity" = [{ uniform = [-0.3, 0.3] }, { normal = [0, 0.1] }, 0.0]``;
    component j is drawn from its own stream."""

    vector: Annotated[list[Component], Field(min_length=1)]

    def sample_vector(self, seed: int, i: int, key: int) -> list:
        out = []
        for j, d in enumerate(self.vector):
            if isinstance(d, float | int):
                out.append(float(d))
                continue
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, key, j)))
            out.append(d.sample(rng, 1)[0])
        return out


def _as_vector(v: Any) -> Any:
    return {"vector": list(v)} if isinstance(v, list | tuple) else v


Distribution = Annotated[
    Annotated[Uniform, Tag("uniform")]
    | Annotated[LogUniform, Tag("loguniform")]
    | Annotated[Normal, Tag("normal")]
    | Annotated[Choice, Tag("choice")]
    | Annotated[Vector, BeforeValidator(_as_vector), Tag("vector")]
    | Annotated[SameAs, Tag("same_as")],
    Discriminator(
        _distribution_kind,
        custom_error_type="distribution",
        custom_error_message=_DIST_HELP + ", a list of them (one per component) or "
        '{ same_as = "another.parameter" }',
    ),
]


def _flatten_set(table: dict, prefix: str = "") -> dict[str, Any]:
    """[set] → {dotted key: value}: a non-empty table is merged key by key; {} stays a value."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(_flatten_set(v, f"{key}."))
        else:
            out[key] = v
    return out


def _toml_key_parts(key: str) -> list[str]:
    """A dotted key as TOML reads it: ``parameters."vehicle.overrides.mass_scale"`` → 2 parts."""
    try:
        doc = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        raise UvdpInputError(
            f"--set {key}: not a TOML key (quote a dotted name: "
            f'parameters."vehicle.overrides.mass_scale"=...)'
        ) from None
    parts = []
    while isinstance(doc, dict):
        ((k, doc),) = doc.items()
        parts.append(k)
    return parts


class SweepConfig(_Model):
    """A Monte-Carlo campaign (``uvdp sweep``): a base scenario and distributions over its keys.

    ========== ======================================= ===============================
    key        type                                    default
    ========== ======================================= ===============================
    base       path to a scenario (rel. to this file)  required
    name       str                                     the sweep file's stem
    samples    int in [1, 1e6]                         required
    seed       int in [0, 2**63 - 1]                   0
    parameters { "dotted.key" = distribution }         {}
    set        { "dotted.key" = value } (base overrides) {}
    ========== ======================================= ===============================

    Distributions: ``{ uniform = [low, high] }``, ``{ loguniform = [low, high] }``,
    ``{ normal = [mean, std] }``, ``{ choice = [v1, v2, …] }``, or a list of them (a number for
    a fixed component) for a list-valued key: one distribution per component. Sample i gets
    scenario.seed from ``SeedSequence(seed)`` (unless ``scenario.seed`` is itself a parameter);
    each (sample, key[, component]) value has its own stream, so the same file gives the same
    campaign. ``[set]``: fixed overrides of the base scenario, applied to every sample before
    the sampled keys (a table is merged key by key; ``{}`` empties one, e.g. ``expect = {}``);
    a key may not be both set and sampled. docs/SWEEPS.md.
    """

    base: Path
    name: Annotated[StrictStr, Field(pattern=r"^[A-Za-z0-9_.\-]+$")] | None = None
    samples: Int(ge=1, le=MAX_SAMPLES)
    seed: Int(ge=0, le=MAX_SEED) = 0
    parameters: dict[str, Distribution] = {}
    set: dict[str, Any] = {}

    @field_validator("set", mode="before")
    @classmethod
    def _flat(cls, v: Any) -> Any:
        return _flatten_set(v) if isinstance(v, dict) else v

    @field_validator("base")
    @classmethod
    def _resolve_base(cls, v: Path, info: ValidationInfo) -> Path:
        return _existing_file(v, info, "base scenario")

    def draw(self) -> list[dict[str, Any]]:
        """The campaign: one ``{dotted key: value}`` override mapping per sample."""
        # each (sample, parameter) has its own stream, keyed by the sample index and the key's
        # name: sample i is the same whatever `samples` is and whatever the order of the keys
        out = []
        for i in range(self.samples):
            seq = np.random.SeedSequence(self.seed, spawn_key=(i,))
            ov: dict[str, Any] = {"scenario.seed": int(seq.generate_state(1)[0]), **self.set}
            for k, d in self.parameters.items():
                key = zlib.crc32(k.encode())
                if isinstance(d, Vector):
                    ov[k] = d.sample_vector(self.seed, i, key)
                    continue
                if isinstance(d, SameAs):
                    continue
                rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i, key)))
                ov[k] = d.sample(rng, 1)[0]
            for k, d in self.parameters.items():
                if isinstance(d, SameAs):
                    ov[k] = ov[d.same_as]
            out.append(ov)
        return out


_Sampled = Uniform | LogUniform | Normal | Choice | Vector


def load_sweep(
    path: str | Path, overrides: list[str] | dict[str, Any] | None = None
) -> SweepConfig:
    """Read and validate a sweep file. ``--set`` overrides its keys, TOML-style dotted keys
    (``samples=20``, ``parameters."vehicle.overrides.mass_scale"={ normal = [1, 0.1] }``);
    ``set.<scenario key>=VALUE`` (``set.scenario.duration=20``) overrides a key of the base
    scenario in every sample (the ``[set]`` table)."""
    data = read_toml(path)
    try:
        for item in overrides.items() if isinstance(overrides, dict) else overrides or []:
            key, value = item if isinstance(overrides, dict) else _split_override(item)
            parts = _toml_key_parts(key)
            if parts[0] == "set" and len(parts) > 1:
                table = data.setdefault("set", {})
                if not isinstance(table, dict):
                    raise UvdpInputError(f"--set {key}: set is a value, not a table")
                table[".".join(parts[1:])] = value
                continue
            cur = data
            for i, part in enumerate(parts[:-1]):
                cur = cur.setdefault(part, {})
                if not isinstance(cur, dict):
                    where = ".".join(parts[: i + 1])
                    raise UvdpInputError(f"--set {key}: {where} is a value, not a table")
            cur[parts[-1]] = value
    except UvdpInputError as exc:
        raise UvdpInputError(f"{path}: {exc}") from None
    context = {"base_dir": Path(path).resolve().parent}
    try:
        cfg = SweepConfig.model_validate(data, context=context)
    except ValidationError as exc:
        raise UvdpInputError(_format_validation_error(exc, data, str(path))) from None
    for k, d in cfg.parameters.items():
        if isinstance(d, SameAs) and not isinstance(cfg.parameters.get(d.same_as), _Sampled):
            raise UvdpInputError(
                f'{path}: parameters."{k}": same_as: "{d.same_as}" is not a sampled parameter '
                f"of this file (one of: {', '.join(cfg.parameters)})"
            )
    both = [k for k in cfg.set if k in cfg.parameters]
    if both:
        raise UvdpInputError(f'{path}: set."{both[0]}": is sampled too (parameters."{both[0]}")')
    if cfg.name is None:
        cfg = cfg.model_copy(update={"name": Path(path).stem})
    return cfg
