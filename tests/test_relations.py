"""uvdp_mj.config.relations: each relation between keys at its boundary, and the documented table
(docs/SCENARIO.md, ``RELATIONS``) is the checked one.

Every rule is tried just inside its limit (passes) and just outside (fails), 1e-9 relative or one
ulp-scale step away, so a limit moved by a factor (``> 1.5·duration``, ``< 18·ts``, a tolerance of
2e-9) is caught. Then each relation of the table is broken in a real scenario file and the load
must refuse it naming the relation's key; a scenario made past the validators
(``model_copy(update=…)``) is still refused by ``check_relations``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import pytest

from uvdp_mj.config import keyref
from uvdp_mj.config import relations as R
from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError

REXROV = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"
IN, OUT = 1 - 0.5e-9, 1 + 2e-9  # relative steps: inside and outside a 1e-9 tolerance


def _load(tmp_path, *sets, extra=""):
    p = tmp_path / "rel.toml"
    p.write_text(
        f'[scenario]\nname = "rel"\nduration = 1.0\n[vehicle]\nmodel = "{REXROV}"\n'
        "[reference]\nsetpoint = [0, 0, 1, 0, 0, 0]\n"
        '[controller]\nname = "pid"\n[output]\nrerun = false\nplots = false\n' + extra
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(p, list(sets))


# -- each function at its boundary -----------------------------------------------------------------
def test_control_period_multiple_at_the_1e9_tolerance():
    f = R.control_period_multiple
    assert f(0.01, 1e-3) is None and f(0.01 * (1 + 0.9e-9), 1e-3) is None
    assert f(0.01 * (1 - 0.9e-9), 1e-3) is None
    assert "whole multiple" in f(0.01 * (1 + 1.1e-9), 1e-3)
    assert "whole multiple" in f(0.01 * (1 - 1.1e-9), 1e-3)
    assert f(1e-3, 1e-3) is None and "whole multiple" in f(0.49e-3, 1e-3)  # k ≥ 1


def test_control_period_within_duration_at_the_1e9_tolerance():
    f = R.control_period_within_duration
    assert f(1.0, 1.0) is None and f(1.0 * (1 + 0.9e-9), 1.0) is None
    assert "longer than scenario.duration" in f(1.0 * (1 + 1.1e-9), 1.0)
    assert "longer than" in f(1.2, 1.0)  # a limit moved to 1.5·duration lets this pass


def test_duration_whole_steps_at_the_1e9_tolerance():
    f = R.duration_whole_steps
    assert f(1.0, 1e-3) is None and f(1.0 * (1 + 0.9e-9), 1e-3) is None
    assert "whole number" in f(1.0 * (1 + 1.1e-9), 1e-3)
    assert "whole number" in f(1.0 * (1 - 1.1e-9), 1e-3)
    assert f(1e-3, 1e-3) is None and "whole number" in f(0.49e-3, 1e-3)  # ≥ 1 step


def test_wave_period_at_twenty_steps():
    f = R.wave_period_resolved
    assert f(2.0, 0.1) is None and f(20 * 1e-3, 1e-3) is None
    assert "too short" in f(2.0 * (1 - 1e-9), 0.1)
    assert "too short" in f(1.9, 0.1)  # 19 steps: a limit moved to 18·ts lets this pass


def test_disturbance_at_the_nyquist_frequency():
    f = R.disturbance_below_nyquist
    nyq = math.pi / 1e-3
    assert f(nyq, 1e-3) is None and f(nyq * (1 - 1e-9), 1e-3) is None
    assert "Nyquist" in f(nyq * (1 + 1e-9), 1e-3)


def test_current_bounds_at_their_limits():
    assert R.speed_in_bounds(0.5, 0.2, 0.5) is None and R.speed_in_bounds(0.2, 0.2, None) is None
    assert "speed_min <= speed" in R.speed_in_bounds(0.5 * (1 + 1e-9), 0.2, 0.5)
    assert "speed_min <= speed" in R.speed_in_bounds(0.2 * (1 - 1e-9), 0.2, 0.5)
    assert R.direction_in_bounds(30.0, None, 30.0) is None
    assert R.direction_in_bounds(-1e4, None, None) is None  # no bound: ±∞
    assert "direction_min" in R.direction_in_bounds(30.0 * (1 + 1e-9), 10.0, 30.0)
    assert "direction_min" in R.direction_in_bounds(10.0 * (1 - 1e-9), 10.0, 30.0)
    assert R.time_constant_with_std("speed", 0.0, None) is None
    assert R.time_constant_with_std("speed", 1e-9, 5.0) is None
    assert "required when speed_std > 0" in R.time_constant_with_std("speed", 1e-12, None)


def test_fault_value_at_its_limits():
    f = R.fault_value
    assert f("efficiency", 1.0) is None and f("efficiency", 0.0) is None
    assert "efficiency must be in [0, 1]" in f("efficiency", 1 + 1e-9)
    assert "efficiency must be in [0, 1]" in f("efficiency", -1e-12)
    assert f("off", None) is None and "must not be given" in f("off", 0.0)
    assert f("stuck", -5.0) is None and "required for kind = 'stuck'" in f("stuck", None)


def test_waypoint_times_strictly_increase_from_zero():
    f = R.waypoint_times
    assert f([0.0, 1.0, 1.0 * (1 + 1e-9)]) is None
    assert "strictly increase (row 2" in f([0.0, 1.0, 1.0])
    assert "first waypoint must be at t = 0" in f([1e-12, 1.0])
    assert "at least one row" in f([])


def test_deadzone_bound_at_level_dof():
    f = R.deadzone_bound
    assert (
        f("dof", [1.0] * 6) is None and f("dof", 2.0) is None and f("thruster", [1.0] * 5) is None
    )
    assert "needs 6 values" in f("dof", [1.0] * 5) and "needs 6 values" in f("dof", [1.0] * 7)
    assert "required at level 'dof'" in f("dof", None) and f("none", None) is None
    assert "empty list" in f("thruster", [])


def test_steady_window_at_its_limits():
    assert R.window_order((0.0, 1e-9)) is None and "t0 < t1" in R.window_order((1.0, 1.0))
    f = R.window_within_duration
    assert f((0.0, 10.0), 10.0) is None and f((0.0, 10.0 * (1 + 0.9e-9)), 10.0) is None
    assert "after the end of the run" in f((0.0, 10.0 * (1 + 1.1e-9)), 10.0)


def test_poses_at_the_seabed_and_the_surface(tmp_path):
    bed = "[plant.seabed]\ndepth = 10.0\n"
    scn = _load(tmp_path, f"vehicle.initial_pose=[0, 0, {10.0 * IN!r}, 0, 0, 0]", extra=bed)
    assert scn.vehicle.initial_pose[2] < 10.0
    with pytest.raises(UvdpInputError, match=r"vehicle\.initial_pose: z = 10 m is at or below"):
        _load(tmp_path, "vehicle.initial_pose=[0, 0, 10.0, 0, 0, 0]", extra=bed)
    _load(tmp_path, "plant.surface=true", "vehicle.initial_pose=[0, 0, 0.0, 0, 0, 0]")
    with pytest.raises(UvdpInputError, match=r"reference\.setpoint: z = -1e-09 m is above"):
        _load(tmp_path, "plant.surface=true", "reference.setpoint=[0, 0, -1e-9, 0, 0, 0]")


def test_a_waypoint_at_the_end_is_warned_of_one_just_before_is_not(tmp_path):
    rows = "[[0, 0, 0, 1, 0, 0, 0], [{t!r}, 1, 0, 1, 0, 0, 0]]"
    scn = _load(tmp_path, f"reference={{ waypoints = {rows.format(t=1.0 * (1 - 1e-9))} }}")
    assert not [w for w in scn.warnings if "never reached" in w]
    scn = _load(tmp_path, f"reference={{ waypoints = {rows.format(t=1.0)} }}")
    assert [w for w in scn.warnings if "reference.waypoints: row 1 (t = 1 s)" in w]


# -- the table is the checked set --------------------------------------------------------------------
#: one breaking override set per relation of the table (key, rule prefix) → (overrides, the key
#: the error names); a relation added to RELATIONS without a case here fails the test below
BREAKS = {
    ("sim.control_period", "a whole multiple"): (["sim.control_period=0.0015"], "sim.control_period"),
    ("scenario.duration", "a whole number"): (["scenario.duration=1.0005"], "scenario.duration"),
    ("sim.control_period", "≤ scenario.duration"): (["sim.control_period=1.001"],
                                                    "sim.control_period"),
    ("plant.waves.tp", "≥ 20"): (["sim.timestep=0.1", "sim.control_period=0.1",
                                  "plant.waves={ hs = 0.5, tp = 1.9 }"], "plant.waves.tp"),
    ("output.steady_state_window", "[t0, t1]"): (["output.steady_state_window=[0, 1.001]"],
                                                 "output.steady_state_window"),
    ("plant.disturbance.omega", "≤ π"): (["plant.disturbance.omega=3142"],
                                         "plant.disturbance.omega"),
    ("plant.current.speed", "speed_min"): (["plant.current={ speed = 0.5, speed_max = 0.4 }"],
                                           "plant.current.speed_max"),
    ("plant.faults[i].value", "kind 'stuck'"): (
        ['plant.faults=[{ thruster = 0, at = 0.5, kind = "efficiency", value = 1.5 }]'],
        "plant.faults[0].value"),
    ("plant.deadzone.lower", "at level 'dof'"): (['plant.deadzone={ level = "dof" }'],
                                                 "plant.deadzone.lower"),
    ("vehicle.initial_pose", "with [plant.seabed]"): (["plant.surface=true",
                                                       "vehicle.initial_pose=[0, 0, -0.5, 0, 0, 0]"],
                                                      "vehicle.initial_pose"),
    ("reference.waypoints", "the first row"): (
        ["reference={ waypoints = [[0.5, 0, 0, 1, 0, 0, 0]] }"], "reference.waypoints"),
}  # fmt: skip


def _case(rel):
    hits = [v for (k, prefix), v in BREAKS.items() if k == rel.key and rel.rule.startswith(prefix)]
    return hits[0] if len(hits) == 1 else None


def test_every_relation_of_the_table_is_checked_at_load(tmp_path):
    _load(tmp_path)  # the base scenario is valid
    for rel in R.RELATIONS:
        if rel.where == "build":  # needs the vehicle: says so in its rule
            assert rel.check is None and "checked when the run is built" in rel.rule
            continue
        assert rel.check is not None, rel
        case = _case(rel)
        assert case is not None, f"no breaking case for {rel.key}: {rel.rule}"
        sets, named = case
        with pytest.raises(UvdpInputError) as info:
            _load(tmp_path, *sets)
        assert f"rel.toml: {named}: " in str(info.value), (rel.key, str(info.value))
    assert len(BREAKS) == sum(r.where == "load" for r in R.RELATIONS)


def test_the_key_reference_prints_the_checked_table():
    page = keyref.render()
    section = page.split("## Relations between keys\n", 1)[1].strip().splitlines()
    listed = [line for line in section if line.startswith("- `")]
    assert listed == [f"- `{r.key}`: {r.rule}" for r in R.RELATIONS]
    assert len(R.RELATIONS) == 12 and {r.where for r in R.RELATIONS} == {"load", "build"}


def test_a_scenario_made_past_the_validators_is_still_refused(tmp_path):
    scn = _load(tmp_path)
    assert R.check_relations(scn, "f") == []
    bad = scn.model_copy(update={"sim": scn.sim.model_copy(update={"control_period": 1.5e-3})})
    with pytest.raises(UvdpInputError, match=r"^f: sim\.control_period: must be a whole multiple"):
        R.check_relations(bad, "f")
    dz = scn.plant.deadzone.model_copy(update={"level": "dof"})
    bad = scn.model_copy(update={"plant": scn.plant.model_copy(update={"deadzone": dz})})
    with pytest.raises(UvdpInputError, match=r"^f: plant\.deadzone\.lower: required at level"):
        R.check_relations(bad, "f")
