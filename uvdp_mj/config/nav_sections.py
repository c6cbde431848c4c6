"""The [navigation] section: sensors with rates, delays and errors, and the observer (with its
[navigation.params], ``OBSERVER_PARAMS``, as ``uvdp_mj.navigation.observers`` reads them)."""

from __future__ import annotations

import difflib
import math
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    StrictStr,
    field_validator,
    model_validator,
)

from uvdp_mj.config.fields import (
    MAX_DURATION,
    ZEROS3,
    Angle,
    Coord,
    Real,
    Vec,
    _Model,
    key,
)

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
