"""The [plant] sections of a scenario file: what the vehicle meets beyond its model file (dead-zone,
disturbance, current, waves, sensor noise, thruster lag, faults, seabed, tether, free surface)."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    Field,
    StrictBool,
    StrictStr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from uvdp_mj.config import relations
from uvdp_mj.config.fields import (
    MAX_FORCE,
    MAX_ITEMS,
    MAX_POSE,
    MAX_SCALE,
    ZEROS3,
    ZEROS6,
    Angle,
    Coord,
    Force,
    Int,
    Real,
    Speed,
    Time,
    TimeConstant,
    Vec,
    Vel3,
    _Model,
    key,
)
from uvdp_mj.physics.tether import TetherConfig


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
        msg = relations.deadzone_bound(info.data.get("level"), v)
        if msg is not None:
            raise ValueError(msg)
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
        msg = relations.time_constant_with_std(what, info.data.get(f"{what}_std", 0.0), v)
        if msg is not None:
            raise ValueError(msg)
        return v

    @field_validator("speed_max")
    @classmethod
    def _speed_in_bounds(cls, v: float | None, info: ValidationInfo) -> float | None:
        msg = relations.speed_in_bounds(info.data.get("speed"), info.data.get("speed_min", 0.0), v)
        if msg is not None:
            raise ValueError(msg)
        return v

    @field_validator("direction_max")
    @classmethod
    def _direction_in_bounds(cls, v: float | None, info: ValidationInfo) -> float | None:
        msg = relations.direction_in_bounds(
            info.data.get("direction", 0.0), info.data.get("direction_min"), v
        )
        if msg is not None:
            raise ValueError(msg)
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
        msg = relations.fault_value(info.data.get("kind"), v)
        if msg is not None:
            raise ValueError(msg)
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
