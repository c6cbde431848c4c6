"""Scenario files (TOML): one file describes one run; typed and validated by pydantic.

Every table and key of the file is a model / attribute below, one to one. Unknown keys, wrong types
and out-of-range values are errors that name the file and the dotted key path
(``paper_case.toml: plant.deadzone.lower: Input should be less than or equal to 0 (got 5)``); the
CLI prints that one line and exits 2.

Units follow DESIGN.md §1: SI everywhere, except that **angles in scenario files are degrees**
(pose angles, angular velocities, attitude noise, angle tolerances). The models keep the values as
written in the file (degrees); ``pose_to_si`` and the ``*_si()`` helpers convert them for the loop.

This module is the loader (``load_scenario``, ``validate_scenario``) and keeps every public name of
the scenario layer, which lives in ``uvdp_mj.config`` by concern:

==================  ==============================================================================
``fields``          the field vocabulary: bounded types (``Real``, ``Int``, ``Vec``), ``key``, bounds
``sections``        the section models and ``Scenario`` (``plant_sections``: [plant];
                    ``nav_sections``: [navigation] and ``OBSERVER_PARAMS``)
``relations``       the relations between keys: ``RELATIONS``, each a function with its rule
``notices``         the load-time warnings
``errors``          pydantic's errors as one line naming the file and the key
``overrides``       ``--set`` and sweep overrides: one parser
``tomlio``          ``read_toml`` and the one TOML writer (``toml_value``, ``toml_repr``)
``sweep_schema``    the sweep file (``SweepConfig``, ``load_sweep``)
==================  ==============================================================================

Every key — its type, unit, default, allowed range and one line of meaning — is documented by
its ``Field`` (``key(meaning, unit, default, …)``) and its type's bounds; the key reference
docs/SCENARIO.md and ``uvdp keys [PREFIX]`` are generated from them (``uvdp_mj.config.keyref``), and
the relations between keys are ``relations.RELATIONS`` (each checked at load by
``check_relations``).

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
  indexes a list; a quoted segment keeps its dots (``output.compare."a.b"=[...]``). One parser
  (``overrides``) serves ``--set``, a sweep file's ``--set`` and the values a sweep draws.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from uvdp_mj.config.errors import (  # noqa: F401 (re-exported)
    _GENERATED_TAG,
    _NAME_PATTERN,
    _PYDANTIC_PHRASES,
    _TYPE_ERRORS,
    _annotation_at,
    _bound_words,
    _describe,
    _did_you_mean,
    _error_path,
    _is_union_tag,
    _member_by_tag,
    _toml_message,
    format_validation_error,
    toml_words,
)
from uvdp_mj.config.fields import *  # noqa: F403 (re-exported: the field vocabulary)
from uvdp_mj.config.fields import (  # noqa: F401 (re-exported)
    _check_pitch,
    _existing_file,
    _length,
    _Model,
    _union_members,
    _unwrap,
    bounds_of,
    num_text,
    pose_to_si,
    range_words,
)
from uvdp_mj.config.nav_sections import *  # noqa: F403 (re-exported)
from uvdp_mj.config.nav_sections import OBSERVER_PARAMS, OBSERVERS, _Frac, _Noise  # noqa: F401
from uvdp_mj.config.notices import scenario_warnings
from uvdp_mj.config.overrides import (  # noqa: F401 (re-exported)
    apply_overrides,
    flatten_set,
    key_parts,
    override_keys,
    parse_value,
    split_override,
)
from uvdp_mj.config.plant_sections import *  # noqa: F403 (re-exported)
from uvdp_mj.config.relations import RELATIONS, check_relations  # noqa: F401 (re-exported)
from uvdp_mj.config.sections import *  # noqa: F403 (re-exported)
from uvdp_mj.config.sections import Scenario, _Omega, _Zeta  # noqa: F401
from uvdp_mj.config.sweep_schema import *  # noqa: F403 (re-exported)
from uvdp_mj.config.sweep_schema import (  # noqa: F401 (re-exported)
    _DIST_HELP,
    _as_vector,
    _component_kind,
    _distribution_kind,
    _Sampled,
    load_sweep,
)
from uvdp_mj.config.tomlio import read_toml, toml_key, toml_repr, toml_value  # noqa: F401
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.physics.kinematics import DOF_NAMES  # noqa: F401 (one definition, re-exported)

__all__ = [
    "Scenario",
    "load_scenario",
    "scenario_to_dict",
    "apply_overrides",
    "pose_to_si",
    "DOF_NAMES",
]

# the former private names, kept for their importers (envs, tests)
_parse_value = parse_value
_split_override = split_override
_override_keys = override_keys
_flatten_set = flatten_set
_format_validation_error = format_validation_error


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
        raise UvdpInputError(format_validation_error(exc, data, file, Scenario)) from None
    relation_notes = check_relations(scn, file)
    _check_tether(scn, file)
    _check_navigation(scn, file)
    _check_controller_params(scn, file)
    _check_rosbag(scn, file)
    found = relation_notes + scenario_warnings(scn, file, override_keys(overrides))
    if found:
        import warnings

        scn._warnings = tuple(found)
        for w in found:
            warnings.warn(w, UserWarning, stacklevel=3)
    return scn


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
            check_passive(specs, nav.params_si())
    except UvdpInputError as exc:
        raise UvdpInputError(f"{file}: {exc}") from None


def passive_pose_dofs() -> dict[str, tuple[int, ...]]:
    """The DOFs whose pose each sensor kind measures (its ``SensorKind.pose_dofs``), as the
    passive observer's gain rule reads them (``uvdp_mj.navigation.observers.passive_gains``: a
    notch Ω per DOF from the fastest of them; tests/test_scenario_passive.py holds the two equal)."""
    from uvdp_mj.navigation.kinds import SENSOR_KINDS

    return {k.name: k.pose_dofs for k in SENSOR_KINDS if k.pose_dofs}


#: [navigation.params] of the passive observer that are per-DOF vectors, and their bound
_PASSIVE_VECTORS = {"bandwidth_max": "> 0", "omega": "> 0", "omega_velocity": "≥ 0"}


def check_passive(specs: tuple, params: dict) -> None:
    """The passive observer's inputs that do not depend on the vehicle (the gains, which do, are
    built with the run): its per-DOF parameters are a number or 6 numbers within their bound,
    the scalar ones numbers > 0, and every DOF has a pose measurement (or ``omega`` is given).
    ``UvdpInputError`` naming the key."""
    for name, bound in _PASSIVE_VECTORS.items():
        if name not in params:
            continue
        v = params[name]
        items = list(v) if isinstance(v, list | tuple) else [v]
        ok = len(items) in (1, 6) and all(
            isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
            and (x > 0 if bound == "> 0" else x >= 0) for x in items
        )  # fmt: skip
        if not ok:
            raise UvdpInputError(
                f"navigation.params.{name}: expected a number {bound} or 6 of them, one per DOF "
                f"(got {toml_repr(v)})"
            )
    for name in ("bias_time_constant", "max_step"):
        v = params.get(name, 1.0)
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v < math.inf:
            raise UvdpInputError(
                f"navigation.params.{name}: expected a number > 0 (got {toml_repr(v)})"
            )
    if "omega" in params:
        return  # Ω given for every DOF (checked > 0 above)
    pose_dofs = passive_pose_dofs()
    measured = {d for s in specs for d in pose_dofs.get(s.kind, ())}
    missing = [d for d in range(6) if d not in measured]
    if missing:
        raise UvdpInputError(
            f"navigation.observer: passive needs a pose measurement of DOF {missing}"
        )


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
