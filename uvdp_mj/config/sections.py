"""The section models of a scenario file, one pydantic model per table, and ``Scenario``, the file.

Every table and key of the file is a model / attribute, one to one ([plant] in ``plant_sections``,
[navigation] in ``nav_sections``); the types and bounds are ``fields``' vocabulary. The models keep
the values as written (degrees); ``*_si()`` converts them for the loop.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    Field,
    PrivateAttr,
    StrictBool,
    StrictStr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from uvdp_mj.config import relations
from uvdp_mj.config.fields import (
    MAX_DURATION,
    MAX_FORCE,
    MAX_POSE,
    MAX_RATE,
    MAX_SEED,
    MAX_SPEED,
    MAX_TIMESTEP,
    MAX_WAYPOINTS,
    MIN_TIMESTEP,
    ZEROS6,
    Duration,
    Int,
    Pose6,
    Real,
    Row7,
    Scale,
    Time,
    Vec,
    _check_pitch,
    _existing_file,
    _Model,
    key,
    num_text,
    pose_to_si,
)
from uvdp_mj.config.nav_sections import NavigationConfig
from uvdp_mj.config.plant_sections import PlantConfig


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
        msg = relations.control_period_multiple(cp, ts)
        if msg is not None:
            raise ValueError(msg)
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
        msg = relations.waypoint_times([r[0] for r in rows])
        if msg is not None:
            raise ValueError(msg)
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
        msg = relations.window_order(v)
        if msg is not None:
            raise ValueError(msg)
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
