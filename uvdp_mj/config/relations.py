"""The relations between keys: each one a function with its documented rule, in one table.

``RELATIONS`` is the table the key reference prints (docs/SCENARIO.md, "Relations between keys")
and the table ``check_relations`` runs when a file is loaded, so the documented rules are the
checked ones. Each ``Relation.check`` takes the validated ``Scenario`` and returns its
``Breach``es: an error (bad input, exit 2, naming the key) or a warning. A rule inside one table
(``sim.control_period`` a multiple of ``sim.timestep``, the current's bounds, a fault's value, the
waypoints' order, the dead-zone bounds at level "dof", the window's order) is also enforced by
that table's validator, which calls the same function, so its error stays among the schema's
errors; ``check_relations`` then holds the rule for a scenario built past the validators too
(``model_construct``, ``model_copy(update=…)``). Rules that need the vehicle (a fault's thruster,
a stuck thrust within its limits) are checked when the run is built (``where = "build"``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from uvdp_mj.core.errors import UvdpInputError

if TYPE_CHECKING:
    from uvdp_mj.config.sections import Scenario

__all__ = ["Breach", "Relation", "RELATIONS", "check_relations"]

#: the relative tolerance of "a whole number of steps" and of "≤ scenario.duration"
REL_TOL = 1e-9


@dataclass(frozen=True)
class Breach:
    """A relation broken by a scenario: the key to name, the message, and whether it is only a
    warning (valid but probably not what was meant)."""

    key: str
    message: str
    warning: bool = False


@dataclass(frozen=True)
class Relation:
    """One rule between keys: the key an error names, the rule as the key reference writes it,
    the check, and where it holds ("load": ``check_relations``; "build": when the run is built,
    which needs the vehicle)."""

    key: str
    rule: str
    check: Callable[[Scenario], Iterator[Breach]] | None
    where: str = "load"


# -- the rules as functions of the values (the tables' validators call these too) -------------------
def control_period_multiple(control_period: float, timestep: float) -> str | None:
    """sim.control_period a whole multiple (≥ 1) of sim.timestep (relative tolerance 1e-9)."""
    k = round(control_period / timestep)  # both bounded: finite, at most 1e12
    if k < 1 or not math.isclose(k * timestep, control_period, rel_tol=REL_TOL, abs_tol=0.0):
        return f"must be a whole multiple of sim.timestep = {timestep} s (got {control_period} s)"
    return None


def control_period_within_duration(control_period: float, duration: float) -> str | None:
    if control_period > duration * (1 + REL_TOL):
        return (
            f"{control_period:g} s is longer than scenario.duration = {duration:g} s (the "
            "controller would never run)"
        )
    return None


def duration_whole_steps(duration: float, timestep: float) -> str | None:
    steps = duration / timestep
    if round(steps) < 1 or abs(steps - round(steps)) > REL_TOL * max(1.0, steps):
        return (
            f"must be a whole number (≥ 1) of sim.timestep = {timestep:g} s (got {duration:g} s "
            f"= {steps:g} steps)"
        )
    return None


def wave_period_resolved(tp: float, timestep: float) -> str | None:
    if tp < 20 * timestep:
        return (
            f"{tp:g} s is too short for sim.timestep = {timestep:g} s (the highest wave "
            f"component, 5·ω_p, needs tp ≥ 20·timestep = {20 * timestep:g} s)"
        )
    return None


def disturbance_below_nyquist(omega: float, timestep: float) -> str | None:
    if omega > math.pi / timestep:
        return (
            f"{omega:g} rad/s is above the Nyquist frequency π / sim.timestep = "
            f"{math.pi / timestep:g} rad/s (the physics step cannot resolve it)"
        )
    return None


def time_constant_with_std(what: str, std: float | None, time_constant: float | None) -> str | None:
    """A Gauss–Markov ``*_std`` > 0 needs its ``*_time_constant``."""
    if time_constant is None and (std or 0.0) > 0.0:
        return f"required when {what}_std > 0 (the correlation time, s)"
    return None


def speed_in_bounds(speed: float | None, lo: float | None, hi: float | None) -> str | None:
    top = math.inf if hi is None else hi
    if speed is not None and lo is not None and not lo <= speed <= top:
        return f"need speed_min <= speed <= speed_max (got {lo}, {speed}, {hi})"
    return None


def direction_in_bounds(direction: float | None, lo: float | None, hi: float | None) -> str | None:
    low = -math.inf if lo is None else lo
    top = math.inf if hi is None else hi
    if direction is not None and not low <= direction <= top:
        return f"need direction_min <= direction <= direction_max (got {low}, {direction}, {hi})"
    return None


def fault_value(kind: str | None, value: float | None) -> str | None:
    if kind is None:
        return None
    if kind == "off" and value is not None:
        return "must not be given for kind = 'off'"
    if kind in ("stuck", "efficiency") and value is None:
        unit = "the stuck thrust, N" if kind == "stuck" else "the efficiency, 0..1"
        return f"required for kind = '{kind}' ({unit})"
    if kind == "efficiency" and not 0.0 <= value <= 1.0:
        return f"efficiency must be in [0, 1] (got {value})"
    return None


def waypoint_times(times: list[float]) -> str | None:
    """The first row at t = 0, the times strictly increasing."""
    if not times:
        return "needs at least one row [t, x, y, z, φ, θ, ψ]"
    if times[0] != 0.0:
        return f"the first waypoint must be at t = 0 (got {times[0]})"
    for i in range(1, len(times)):
        if not times[i] > times[i - 1]:
            return f"times must strictly increase (row {i}: t = {times[i]})"
    return None


def deadzone_bound(level: str | None, bound: Any) -> str | None:
    """At level "dof" a bound is required, a scalar or 6 values; a list is never empty."""
    if isinstance(bound, list | tuple):
        if len(bound) == 0:
            return "must not be an empty list"
        if level == "dof" and len(bound) != 6:
            return f"needs 6 values (one per DOF) at level 'dof', got {len(bound)}"
    if bound is None and level == "dof":
        return "required at level 'dof' (a scalar or 6 values, N and N·m)"
    return None


def window_order(window: tuple[float, float] | None) -> str | None:
    if window is not None and not window[0] < window[1]:
        return f"[t0, t1] = [{window[0]:g}, {window[1]:g}] s needs t0 < t1"
    return None


def window_within_duration(window: tuple[float, float] | None, duration: float) -> str | None:
    if window is not None and window[1] > duration * (1 + REL_TOL):
        return (
            f"t1 = {window[1]:g} s is after the end of the run (scenario.duration = {duration:g} s)"
        )
    return None


# -- the checks on a scenario ------------------------------------------------------------------------
def _one(key: str, message: str | None) -> Iterator[Breach]:
    if message is not None:
        yield Breach(key, message)


def _control_period_multiple(scn: Scenario) -> Iterator[Breach]:
    yield from _one("sim.control_period",
                    control_period_multiple(scn.sim.control_period, scn.sim.timestep))  # fmt: skip


def _control_period_within_duration(scn: Scenario) -> Iterator[Breach]:
    msg = control_period_within_duration(scn.sim.control_period, scn.scenario.duration)
    yield from _one("sim.control_period", msg)


def _duration_whole_steps(scn: Scenario) -> Iterator[Breach]:
    from uvdp_mj.config.limits import check_steps

    duration, ts = scn.scenario.duration, scn.sim.timestep
    try:
        check_steps(duration, ts, "")
    except UvdpInputError as exc:  # its own key (sim.timestep or scenario.duration)
        key, _, msg = str(exc).removeprefix(": ").partition(": ")
        yield Breach(key, msg)
        return
    yield from _one("scenario.duration", duration_whole_steps(duration, ts))


def _wave_period(scn: Scenario) -> Iterator[Breach]:
    if scn.plant.waves is not None:
        yield from _one(
            "plant.waves.tp", wave_period_resolved(scn.plant.waves.tp, scn.sim.timestep)
        )


def _disturbance_nyquist(scn: Scenario) -> Iterator[Breach]:
    msg = disturbance_below_nyquist(scn.plant.disturbance.omega, scn.sim.timestep)
    yield from _one("plant.disturbance.omega", msg)


def _current_bounds(scn: Scenario) -> Iterator[Breach]:
    c = scn.plant.current
    for what in ("speed", "direction"):
        msg = time_constant_with_std(what, getattr(c, f"{what}_std"),
                                     getattr(c, f"{what}_time_constant"))  # fmt: skip
        yield from _one(f"plant.current.{what}_time_constant", msg)
    yield from _one("plant.current.speed_max", speed_in_bounds(c.speed, c.speed_min, c.speed_max))
    msg = direction_in_bounds(c.direction, c.direction_min, c.direction_max)
    yield from _one("plant.current.direction_max", msg)


def _fault_values(scn: Scenario) -> Iterator[Breach]:
    for i, f in enumerate(scn.plant.faults):
        yield from _one(f"plant.faults[{i}].value", fault_value(f.kind, f.value))


def _waypoints(scn: Scenario) -> Iterator[Breach]:
    rows = scn.reference.waypoints
    if rows is None:
        return
    yield from _one("reference.waypoints", waypoint_times([r[0] for r in rows]))
    duration = scn.scenario.duration
    late = [i for i, row in enumerate(rows) if row[0] >= duration]
    if late:
        yield Breach(
            "reference.waypoints",
            f"row {late[0]} (t = {rows[late[0]][0]:g} s) is at or after the end of the run "
            f"(scenario.duration = {duration:g} s): {len(late)} row(s) never reached",
            warning=True,
        )


def _deadzone_bounds(scn: Scenario) -> Iterator[Breach]:
    dz = scn.plant.deadzone
    for side in ("lower", "upper"):
        yield from _one(f"plant.deadzone.{side}", deadzone_bound(dz.level, getattr(dz, side)))


def _steady_window(scn: Scenario) -> Iterator[Breach]:
    win = scn.output.steady_state_window
    yield from _one("output.steady_state_window", window_order(win))
    yield from _one("output.steady_state_window",
                    window_within_duration(win, scn.scenario.duration))  # fmt: skip


def _poses_in_water(scn: Scenario) -> Iterator[Breach]:
    """The vehicle's origin at t = 0 and every set-point between the free surface (plant.surface:
    z ≥ 0, NED) and the seabed ([plant.seabed]: z < its depth under the pose); a set-point exactly
    at the surface is allowed, and warned of (the hull is then partly out of the water)."""
    bed, ref = scn.plant.seabed, scn.reference
    poses = [("vehicle.initial_pose", scn.vehicle.initial_pose)]
    if ref.setpoint is not None:
        poses.append(("reference.setpoint", ref.setpoint))
    for i, row in enumerate(ref.waypoints or []):
        poses.append((f"reference.waypoints[{i}]", tuple(row[1:])))
    for what, pose in poses:
        x, y, z = (float(v) for v in pose[:3])
        if bed is not None:
            zb = bed.depth_at(x, y)
            if z >= zb:
                yield Breach(what, f"z = {z:g} m is at or below the seabed (plant.seabed: "
                                   f"z = {zb:g} m under x = {x:g}, y = {y:g} m; NED, z down)")  # fmt: skip
        if scn.plant.surface and z < 0.0:
            yield Breach(what, f"z = {z:g} m is above the free surface z = 0 (plant.surface = "
                               "true; NED: depth is +z)")  # fmt: skip
        if scn.plant.surface and z == 0.0 and what != "vehicle.initial_pose":
            yield Breach(
                what,
                "z = 0 holds the vehicle's origin at the free surface: the hull is partly out of "
                "the water there (its buoyancy reduced, thrusters above it idle)",
                warning=True,
            )


#: the relations between keys, checked at load time (bad input, exit 2) and listed in the key
#: reference (docs/SCENARIO.md), in the order they are checked
RELATIONS: tuple[Relation, ...] = (
    Relation("sim.control_period",
             "a whole multiple (≥ 1) of sim.timestep (relative tolerance 1e-9)",
             _control_period_multiple),
    Relation("scenario.duration", "a whole number (≥ 1) of sim.timestep (relative tolerance "
             "1e-9), at most 2**40 ≈ 1.1e12 physics steps (uvdp_mj.config.limits.MAX_STEPS)",
             _duration_whole_steps),
    Relation("sim.control_period", "≤ scenario.duration (at least one control step; relative "
             "tolerance 1e-9)", _control_period_within_duration),
    Relation("plant.waves.tp", "≥ 20·sim.timestep: the highest component (5·ω_p) gets ≥ 4 physics "
             "steps per period", _wave_period),
    Relation("output.steady_state_window", "[t0, t1] with t0 < t1 ≤ scenario.duration (relative "
             "tolerance 1e-9)", _steady_window),
    Relation("plant.disturbance.omega", "≤ π / sim.timestep (the Nyquist frequency of the physics "
             "step)", _disturbance_nyquist),
    Relation("plant.current.speed", "speed_min ≤ speed ≤ speed_max; direction_min ≤ direction ≤ "
             "direction_max; a *_std > 0 needs its *_time_constant", _current_bounds),
    Relation("plant.faults[i].value", "kind 'stuck': within the thruster's limits (checked when "
             "the run is built); 'efficiency': in [0, 1]; 'off': absent", _fault_values),
    Relation("plant.faults[i].thruster", "a thruster of the model (by name, or an index below "
             "their number; checked when the run is built)", None, where="build"),
    Relation("plant.deadzone.lower", "at level 'dof': required, a scalar or 6 values (likewise "
             "upper)", _deadzone_bounds),
    Relation("vehicle.initial_pose", "with [plant.seabed]: z above the seabed under (x, y); with "
             "plant.surface: z ≥ 0 (likewise reference.setpoint and every reference.waypoints "
             "row; a set-point at z = 0 is warned of)", _poses_in_water),
    Relation("reference.waypoints", "the first row at t = 0, times strictly increasing; a row at "
             "or after scenario.duration is never reached (warned of)", _waypoints),
)  # fmt: skip


def check_relations(scn: Scenario, file: str) -> list[str]:
    """Run every relation of ``RELATIONS`` checked at load: the first error is an
    ``UvdpInputError`` ``"<file>: <key>: <message>"``; returns the warnings (same form)."""
    notes = []
    for rel in RELATIONS:
        if rel.check is None:
            continue
        for b in rel.check(scn):
            if not b.warning:
                raise UvdpInputError(f"{file}: {b.key}: {b.message}")
            notes.append(f"{file}: {b.key}: {b.message}")
    return notes
