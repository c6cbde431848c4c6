"""Scenario files: typed validation, one-line errors naming file and key, --set overrides."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from conftest import BASE_TOML, REPO

from uvdp_mj.config.scenario import (
    Scenario,
    apply_overrides,
    load_scenario,
    scenario_to_dict,
    validate_scenario,
)
from uvdp_mj.core.errors import UvdpInputError


def edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def expect_error(path: Path, key: str, overrides=None, match: str | None = None) -> str:
    with pytest.raises(UvdpInputError) as info:
        load_scenario(path, overrides)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: "), msg
    assert f": {key}: " in msg or msg.endswith(f": {key}"), msg
    if match:
        assert re.search(match, msg), msg
    return msg


# -- a valid scenario ------------------------------------------------------------------------------
def test_valid_scenario_loads_with_types_and_defaults(scenario_file, tmp_path):
    scn = load_scenario(scenario_file())
    assert isinstance(scn, Scenario)
    assert scn.scenario.name == "unit_case" and scn.scenario.seed == 3
    assert isinstance(scn.scenario.duration, float) and scn.scenario.duration == 10.0
    assert scn.sim.steps_per_control == 2
    assert scn.sim.integrator == "Euler"
    assert scn.vehicle.model == (tmp_path / "dummy_model.xml").resolve()
    assert scn.vehicle.model.is_absolute()
    assert scn.vehicle.initial_pose == (0, 0, 0, 0, 0, 10.0)
    assert scn.vehicle.initial_pose_si()[5] == pytest.approx(0.17453292519943295)
    assert scn.vehicle.overrides.mass_scale == 1.1
    assert scn.vehicle.overrides.damping_scale == 1.0
    assert scn.plant.deadzone.level == "dof"
    assert scn.plant.deadzone.lower == -300.0
    assert scn.plant.disturbance.amplitude == (200, 200, 100, 100, 100, 200)
    assert [f.kind for f in scn.plant.faults] == ["off", "efficiency"]
    assert scn.plant.faults[1].thruster == "thr5" and scn.plant.faults[1].value == 0.5
    assert scn.plant.current.velocity == (0.0, 0.0, 0.0)
    assert scn.reference.setpoint == (5, 2, 5, 5, 5, 5)
    assert scn.reference.prefilter.zeta_vec().tolist() == [3.0] * 6
    assert scn.controller.name == "dummy" and scn.controller.params == {"gain": 2.0}
    assert scn.expect.final_pose_error_max[3] == 0.1
    assert scn.expect.status == "ok"
    assert scn.output.decimation == 5 and scn.output.rerun is True
    assert scn.source == scenario_file().resolve()


def test_scenario_is_frozen(scenario_file):
    scn = load_scenario(scenario_file())
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="frozen"):
        scn.scenario.name = "other"


def test_round_trip_through_dict(scenario_file):
    scn = load_scenario(scenario_file())
    d = scenario_to_dict(scn)
    json.dumps(d)  # JSON-ready
    assert d["source"] == str(scn.source)
    d.pop("source")
    again = validate_scenario(d, source=scn.source)
    assert again == scn
    assert scenario_to_dict(again) == scenario_to_dict(scn)


def test_waypoints_instead_of_setpoint(scenario_file):
    text = edit(
        BASE_TOML,
        "setpoint = [5, 2, 5, 5, 5, 5]",
        "waypoints = [[0, 0, 0, 5, 0, 0, 0], [40, 10, 0, 5, 0, 0, 90]]",
    )
    scn = load_scenario(scenario_file(text))
    times, poses = scn.reference.waypoints_si()
    assert times.tolist() == [0.0, 40.0]
    assert poses[1, 5] == pytest.approx(3.141592653589793 / 2)


def test_minimal_scenario_gets_defaults(scenario_file):
    text = """\
    [scenario]
    name = "mini"
    duration = 1
    [vehicle]
    model = "dummy_model.xml"
    [reference]
    setpoint = [0, 0, 0, 0, 0, 0]
    [controller]
    name = "dummy"
    """
    scn = load_scenario(scenario_file(text))
    assert scn.sim.timestep == 0.001 and scn.plant.deadzone.level == "none"
    assert scn.plant.faults == [] and scn.output.z_tolerance == 0.01
    assert scn.reference.prefilter.omega == 2.0


def test_repository_scenarios_load():
    files = sorted((REPO / "scenarios").glob("*.toml"))
    files = [f for f in files if "[scenario]" in f.read_text()]
    assert len(files) >= 10
    for f in files:
        load_scenario(f)


# -- bad input: one line naming file and key ------------------------------------------------------
@pytest.mark.parametrize(
    "old, new, key, match",
    [
        ("seed = 3", "seed = 3\nbogus = 1", "scenario.bogus", "unknown key"),
        ("[output]", "[bogus_table]\nx = 1\n[output]", "bogus_table", "unknown key"),
        (
            "mass_scale = 1.1",
            "mass_scale = 1.1\nmas_scale = 2",
            "vehicle.overrides.mas_scale",
            "unknown key",
        ),
        (
            "duration = 10.0",
            'duration = "ten"',
            "scenario.duration",
            "expected a number > 0 and ≤ 1e7 .got 'ten'",
        ),
        ("seed = 3", "seed = 3.5", "scenario.seed", "expected an integer ≥ 0 and ≤ 2..63 - 1"),
        ("seed = 3", "seed = -1", "scenario.seed", "greater than or equal to 0"),
        (
            "decimation = 5",
            "decimation = true",
            "output.decimation",
            "expected an integer ≥ 1 and ≤ 1e9 .got true",
        ),
        ("mass_scale = 1.1", "mass_scale = -1.0", "vehicle.overrides.mass_scale", "greater than 0"),
        ("lower = -300.0", "lower = 50.0", "plant.deadzone.lower", "less than or equal to 0"),
        ("lower = -300.0", "lower = [-1, -2, -3]", "plant.deadzone.lower", "6 values"),
        (
            "upper = 400.0",
            "upper = [1, 2, 3, 4, 5, -6]",
            "plant.deadzone.upper[5]",
            "greater than or equal to 0",
        ),
        (
            'level = "dof"',
            'level = "dofs"',
            "plant.deadzone.level",
            'must be one of "dof", "thruster" or "none"',
        ),
        ("timestep = 0.001", "timestep = 0.0", "sim.timestep", "greater than or equal to 1e-5"),
        ("timestep = 0.001", "timestep = -0.001", "sim.timestep", "greater than or equal to 1e-5"),
        (
            "control_period = 0.002",
            "control_period = 0.0025",
            "sim.control_period",
            "whole multiple",
        ),
        (
            "control_period = 0.002",
            "control_period = 0.0004",
            "sim.control_period",
            "whole multiple",
        ),
        ('model = "dummy_model.xml"', 'model = "missing.xml"', "vehicle.model", "not found"),
        ('model = "dummy_model.xml"', "model = 5", "vehicle.model", "path"),
        (
            "initial_pose = [0, 0, 0, 0, 0, 10]",
            "initial_pose = [0, 0, 10]",
            "vehicle.initial_pose",
            "needs 6 values, has 3",
        ),
        (
            "setpoint = [5, 2, 5, 5, 5, 5]",
            "setpoint = [5, 2, 5, 5, 5, 5]\nwaypoints = [[0, 0, 0, 0, 0, 0, 0]]",
            "reference",
            "exactly one",
        ),
        ("setpoint = [5, 2, 5, 5, 5, 5]", "", "reference", "exactly one"),
        (
            "setpoint = [5, 2, 5, 5, 5, 5]",
            "waypoints = [[1, 0, 0, 0, 0, 0, 0]]",
            "reference.waypoints",
            "t = 0",
        ),
        (
            "setpoint = [5, 2, 5, 5, 5, 5]",
            "waypoints = [[0, 0, 0, 0, 0, 0, 0], [5, 1, 0, 0, 0, 0, 0], [5, 2, 0, 0, 0, 0, 0]]",
            "reference.waypoints",
            "strictly increase",
        ),
        (
            "setpoint = [5, 2, 5, 5, 5, 5]",
            "waypoints = [[0, 0, 0, 0, 0, 0]]",
            "reference.waypoints[0]",
            "needs 7 values, has 6",
        ),
        (
            "setpoint = [5, 2, 5, 5, 5, 5]",
            "setpoint = [5, 2, 5, 5, 95, 5]",
            "reference.setpoint",
            "(−90°, 90°)",
        ),  # ZYX Euler singular at θ = ±90°
        (
            "setpoint = [5, 2, 5, 5, 5, 5]",
            "waypoints = [[0, 0, 0, 0, 0, 0, 0], [5, 0, 0, 0, 0, -90, 0]]",
            "reference.waypoints",
            "row 1: pitch",
        ),
        (
            "initial_pose = [0, 0, 0, 0, 0, 10]",
            "initial_pose = [0, 0, 0, 0, 90, 10]",
            "vehicle.initial_pose",
            "(−90°, 90°)",
        ),
        ('name = "dummy"', 'name = "nonexistent"', "controller.name", "unknown controller"),
        ("gain = 2.0", "gian = 2.0", "controller.params.gian", "unknown parameter"),
        ("gain = 2.0", "gain = -2.0", "controller.params", "gain must be > 0"),
        ('kind = "off"', 'kind = "off"\nvalue = 3.0', "plant.faults[0].value", "must not"),
        (
            'kind = "efficiency"\nvalue = 0.5',
            'kind = "efficiency"',
            "plant.faults[1].value",
            "required",
        ),
        ("value = 0.5", "value = 1.5", "plant.faults[1].value", r"\[0, 1\]"),
        ('kind = "off"', 'kind = "broken"', "plant.faults[0].kind", '"off", "stuck"'),
        ("thruster = 2", "thruster = -2", "plant.faults[0].thruster", "greater than"),
        ("omega = 0.05", "omega = -0.05", "plant.disturbance.omega", "greater than or equal"),
        ("omega = 0.05", "omega = nan", "plant.disturbance.omega", "finite"),
        (
            "prefilter = { zeta = 3.0, omega = 2.0 }",
            "prefilter = { zeta = 0, omega = 2.0 }",
            "reference.prefilter.zeta",
            "greater than 0",
        ),
        ('name = "unit_case"', 'name = "a/b"', "scenario.name", "only letters, digits"),
        ("[expect]", '[expect]\nstatus = "maybe"', "expect.status", '"ok" or "diverged"'),
    ],
)
def test_bad_values_name_file_and_key(scenario_file, old, new, key, match):
    path = scenario_file(edit(BASE_TOML, old, new))
    expect_error(path, key, match=match)


def test_missing_required_table(scenario_file):
    text = BASE_TOML.replace('[controller]\nname = "dummy"\n[controller.params]\ngain = 2.0\n', "")
    expect_error(scenario_file(text), "controller", match=r"required table \(not given\)")


def test_several_errors_are_counted(scenario_file):
    text = edit(BASE_TOML, "seed = 3", "seed = -1\nbogus = 2")
    text = edit(text, "mass_scale = 1.1", "mass_scale = 0")
    msg = expect_error(scenario_file(text), "scenario.seed")
    assert "and 2 more errors" in msg


def test_toml_syntax_error_names_file_and_line(scenario_file):
    path = scenario_file(edit(BASE_TOML, "seed = 3", "seed = = 3"))
    with pytest.raises(UvdpInputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: TOML syntax error") and "line 4" in msg


def test_missing_scenario_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(UvdpInputError, match=rf"^{re.escape(str(path))}: file not found"):
        load_scenario(path)


# -- --set overrides -------------------------------------------------------------------------------
# (the duration warning of --set scenario.duration is tested below)
@pytest.mark.filterwarnings("ignore:.*expect.duration:UserWarning")
def test_overrides_numbers_lists_strings_tables(scenario_file):
    scn = load_scenario(
        scenario_file(),
        [
            "scenario.duration=30",
            "plant.deadzone.upper=[1, 2, 3, 4, 5, 6]",
            "scenario.description=just some words",  # not TOML → bare string
            'scenario.name="renamed"',
            "plant.current.velocity=[0.1, 0, 0]",  # a new nested table
            "plant.sensors.position_std=0.01",
            "controller.params.lam=0.5",
            "reference.prefilter={ zeta = 2.0, omega = [1, 1, 1, 2, 2, 2] }",
            "plant.faults.0.at=5.5",
            "output.rerun=false",
        ],
    )
    assert scn.scenario.duration == 30.0
    assert scn.plant.deadzone.upper == [1, 2, 3, 4, 5, 6]
    assert scn.scenario.description == "just some words"
    assert scn.scenario.name == "renamed"
    assert scn.plant.current.velocity == (0.1, 0, 0)
    assert scn.plant.sensors.position_std == 0.01
    assert scn.controller.params == {"gain": 2.0, "lam": 0.5}
    assert scn.reference.prefilter.zeta == 2.0 and scn.reference.prefilter.omega[5] == 2.0
    assert scn.plant.faults[0].at == 5.5
    assert scn.output.rerun is False


def test_override_dict_form_and_new_keys_are_validated(scenario_file):
    path = scenario_file()
    scn = load_scenario(path, {"controller.params": {}, "sim.integrator": "implicitfast"})
    assert scn.controller.params == {} and scn.sim.integrator == "implicitfast"
    expect_error(path, "plant.deadzone.bogus", ["plant.deadzone.bogus=1"], "unknown key")
    expect_error(path, "sim.timestep", ["sim.timestep=-1"], "greater than or equal to 1e-5")


def test_override_values_are_never_evaluated(scenario_file, tmp_path):
    marker = tmp_path / "pwned"
    payload = f"__import__('pathlib').Path({str(marker)!r}).touch()"
    scn = load_scenario(scenario_file(), [f"scenario.description={payload}"])
    assert scn.scenario.description == payload  # stayed a string
    expect_error(
        scenario_file(), "scenario.name", [f"scenario.name={payload}"], "only letters|at most"
    )
    expect_error(
        scenario_file(), "scenario.duration", [f"scenario.duration={payload}"], "expected a number"
    )
    assert not marker.exists()


def test_bad_override_syntax(scenario_file):
    path = scenario_file()
    with pytest.raises(UvdpInputError, match="expected KEY=VALUE"):
        load_scenario(path, ["scenario.duration"])
    with pytest.raises(UvdpInputError, match=r"scenario.name is a value"):
        load_scenario(path, ["scenario.name.sub=1"])
    with pytest.raises(UvdpInputError, match=r"index out of range"):
        load_scenario(path, ["plant.faults.7.at=1"])


def test_apply_overrides_creates_tables():
    d: dict = {}
    apply_overrides(d, ["a.b.c=1", "a.b.d='x'", "a.e=[1, 2]"])
    assert d == {"a": {"b": {"c": 1, "d": "x"}, "e": [1, 2]}}


# -- sweep files ----------------------------------------------------------------------------------
SWEEP = """\
base = "scn.toml"
samples = 50
seed = 7
[parameters]
"plant.deadzone.upper" = { uniform = [200, 600] }
"plant.disturbance.omega" = { loguniform = [0.01, 0.5] }
"vehicle.overrides.mass_scale" = { normal = [1.0, 0.1] }
"controller.name" = { choice = ["drfnn", "pid"] }
"""


def test_sweep_file_draws_reproducibly(scenario_file, tmp_path):
    from uvdp_mj.config.scenario import load_sweep

    scenario_file()
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP)
    cfg = load_sweep(p)
    assert cfg.name == "sweep" and cfg.base == (tmp_path / "scn.toml").resolve()
    a, b = cfg.draw(), load_sweep(p).draw()
    assert a == b and len(a) == 50
    up = [s["plant.deadzone.upper"] for s in a]
    om = [s["plant.disturbance.omega"] for s in a]
    assert 200 <= min(up) and max(up) <= 600 and 0.01 <= min(om) and max(om) <= 0.5
    assert {s["controller.name"] for s in a} == {"drfnn", "pid"}
    assert len({s["scenario.seed"] for s in a}) == 50
    assert len(load_sweep(p, ["samples=3"]).draw()) == 3


@pytest.mark.parametrize(
    "old, new, key, match",
    [
        ("samples = 50", "samples = 0", "samples", "greater than or equal to 1"),
        (
            "samples = 50",
            "samples = 1180591620717411303424",
            "samples",
            "less than or equal to 1e6",
        ),
        (
            "uniform = [200, 600]",
            "uniform = [-1e308, 1e308]",
            'parameters."plant.deadzone.upper".uniform',
            "finite width",
        ),  # numpy: OverflowError (high − low range exceeds valid bounds)
        ("samples = 50", "samples = 50\nbogus = 1", "bogus", "unknown key"),
        ('base = "scn.toml"', 'base = "nope.toml"', "base", "not found"),
        (
            "uniform = [200, 600]",
            "uniform = [600, 200]",
            'parameters."plant.deadzone.upper".uniform',
            "low < high",
        ),
        (
            "loguniform = [0.01, 0.5]",
            "loguniform = [0, 0.5]",
            'parameters."plant.disturbance.omega".loguniform',
            "0 < low",
        ),
        (
            "{ normal = [1.0, 0.1] }",
            "{ gauss = [1.0, 0.1] }",
            'parameters."vehicle.overrides.mass_scale"',
            "expected one of",
        ),
        (
            'choice = ["drfnn", "pid"]',
            "choice = []",
            'parameters."controller.name".choice',
            "needs 1 values",
        ),
    ],
)
def test_bad_sweep_files(scenario_file, tmp_path, old, new, key, match):
    from uvdp_mj.config.scenario import load_sweep

    scenario_file()
    p = tmp_path / "sweep.toml"
    p.write_text(edit(SWEEP, old, new))
    with pytest.raises(UvdpInputError) as info:
        load_sweep(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: {key}: "), msg
    assert re.search(match, msg), msg


# -- error lines in TOML's words: one representative of every pydantic error type --------------
#: (pydantic error type, --set override, the exact message after "<file>: ")
TOML_WORDED = [
    ("float_type", "scenario.duration='ten'", "scenario.duration: expected a number > 0 and ≤ 1e7 (got 'ten')"),
    ("int_type", "scenario.seed=1.5", "scenario.seed: expected an integer ≥ 0 and ≤ 2**63 - 1 (got 1.5)"),
    ("int_type", "scenario.seed=1979-05-27", "scenario.seed: expected an integer ≥ 0 and ≤ 2**63 - 1 (got 1979-05-27)"),
    ("string_type", "scenario.description=5", "scenario.description: expected a string (got 5)"),
    ("bool_type", "output.rerun=1", "output.rerun: expected true or false (got 1)"),
    ("tuple_type", "vehicle.initial_pose='abc'",
     "vehicle.initial_pose: expected a list of 6 numbers ≥ -1e4 and ≤ 1e4 (got 'abc')"),
    ("list_type", "plant.faults={ at = 1 }", "plant.faults: expected a list of tables (got a table)"),
    ("dict_type", "controller.params=[1]", "controller.params: expected a table (got [1])"),
    ("model_type", "plant.deadzone=5", "plant.deadzone: expected a table (got 5)"),
    ("union of types", "plant.deadzone.lower=true",
     "plant.deadzone.lower: expected a number ≥ -1e6 and ≤ 0 or a list of numbers ≥ -1e6 "
     "and ≤ 0 (got true)"),
    ("union of types", "reference.prefilter.zeta='x'",
     "reference.prefilter.zeta: expected a number > 0 and ≤ 100 or a list of 6 numbers > 0 "
     "and ≤ 100 (got 'x')"),
    ("finite_number", "plant.disturbance.omega=nan",
     "plant.disturbance.omega: must be a finite number (not nan or ±inf) (got nan)"),
    ("finite_number", "vehicle.initial_pose=[0, 0, 0, 0, 0, -inf]",
     "vehicle.initial_pose[5]: must be a finite number (not nan or ±inf) (got -inf)"),
    ("greater_than", "vehicle.overrides.mass_scale=0",
     "vehicle.overrides.mass_scale: must be greater than 0 (got 0)"),
    ("greater_than_equal", "sim.timestep=0",
     "sim.timestep: must be greater than or equal to 1e-5 (got 0)"),
    ("less_than_equal", "plant.waves={ hs = 1e308, tp = 5.0 }",
     "plant.waves.hs: must be less than or equal to 30 (got 1e+308)"),
    ("greater_than_equal", "scenario.seed=-1",
     "scenario.seed: must be greater than or equal to 0 (got -1)"),
    ("less_than_equal", "plant.waves={ hs = 1.0, tp = 5.0, components = 10001 }",
     "plant.waves.components: must be less than or equal to 1e4 (got 10001)"),
    ("literal_error", "sim.integrator='RK4'",
     "sim.integrator: must be one of \"Euler\" or \"implicitfast\" (got 'RK4')"),
    ("extra_forbidden", "plant.bogus=1", "plant.bogus: unknown key"),
    ("too_short", "vehicle.initial_pose=[0, 0]",
     "vehicle.initial_pose: needs 6 values, has 2 (got [0, 0])"),
    ("too_long", "plant.current.velocity=[0, 0, 0, 0]",
     "plant.current.velocity: needs at most 3 values, has 4 (got [0, 0, 0, 0])"),
    ("string_pattern_mismatch", "scenario.name='a b'",
     "scenario.name: may contain only letters, digits, '_', '.' and '-' (got 'a b')"),
    ("string_too_long", f"scenario.name='{'n' * 101}'",
     "scenario.name: must have at most 100 characters (got '" + "n" * 56 + "...)"),
    ("value_error", "sim.control_period=0.0015",
     "sim.control_period: must be a whole multiple of sim.timestep = 0.001 s (got 0.0015 s)"),
    ("controller params", "controller.params.gain='x'",
     "controller.params.gain: expected a number (got 'x')"),
]  # fmt: skip
PYDANTIC_WORDS = re.compile(
    r"Input should|valid tuple|valid dictionary|valid list|Field required|instance of|"
    r"[A-Z][a-z]+Config|Extra inputs|after validation|True|False|datetime\."
)


@pytest.mark.parametrize(
    ("kind", "override", "expected"), TOML_WORDED, ids=[t[0] for t in TOML_WORDED]
)
def test_error_messages_are_in_toml_words(scenario_file, kind, override, expected):
    path = scenario_file()
    with pytest.raises(UvdpInputError) as info:
        load_scenario(path, [override])
    msg = str(info.value)
    assert msg == f"{path}: {expected}"
    assert not PYDANTIC_WORDS.search(msg), msg


def test_a_missing_key_and_table_are_named_in_toml_words(scenario_file):
    path = scenario_file(BASE_TOML.replace("duration = 10.0\n", ""))
    assert str(pytest.raises(UvdpInputError, load_scenario, path).value) == (
        f"{path}: scenario.duration: required key (not given)"
    )
    path = scenario_file(BASE_TOML.replace("[reference]", "[ref]"), name="noref.toml")
    msg = str(pytest.raises(UvdpInputError, load_scenario, path).value)
    assert msg.startswith(f"{path}: reference: required table (not given)"), msg


def test_sweep_errors_are_in_toml_words(tmp_path):
    from uvdp_mj.config.scenario import load_sweep

    (tmp_path / "base.toml").write_text("")
    cases = {
        "base = 5\nsamples = 1\n": "base: expected a path (a string) (got 5)",
        'base = "base.toml"\nsamples = "many"\n': "samples: expected an integer ≥ 1 and ≤ 1e6 (got 'many')",
        'base = "base.toml"\nsamples = 1\n[parameters]\n"a.b" = { uniform = "x" }\n':
            'parameters."a.b".uniform: expected a list of 2 numbers (got \'x\')',
        'base = "base.toml"\nsamples = 1\n[parameters]\n"a.b" = [{ uniform = [1, true] }]\n':
            'parameters."a.b"[0].uniform[1]: expected a number (got true)',
    }  # fmt: skip
    for text, expected in cases.items():
        p = tmp_path / "s.toml"
        p.write_text(text)
        msg = str(pytest.raises(UvdpInputError, load_sweep, p).value)
        assert msg == f"{p}: {expected}"
        assert not PYDANTIC_WORDS.search(msg), msg


def test_toml_repr_writes_values_as_toml():
    import datetime

    from uvdp_mj.config.scenario import toml_repr

    assert toml_repr(True) == "true" and toml_repr(False) == "false"
    assert toml_repr(float("nan")) == "nan" and toml_repr(float("-inf")) == "-inf"
    assert toml_repr("it's") == '"it\'s"' and toml_repr("x") == "'x'"
    assert toml_repr([1, 2.5, "a"]) == "[1, 2.5, 'a']"
    assert toml_repr({"a": 1, "b": [True]}) == "{ a = 1, b = [true] }" and toml_repr({}) == "{}"
    assert toml_repr(datetime.date(1979, 5, 27)) == "1979-05-27"


# -- warnings: valid input that is probably not what was meant -----------------------------------
def _warned(path, overrides=None) -> tuple[Scenario, list[str]]:
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scn = load_scenario(path, overrides)
    return scn, [str(w.message) for w in caught if issubclass(w.category, UserWarning)]


def test_deadzone_bounds_without_level_are_warned_of(scenario_file):
    text = BASE_TOML.replace('level = "dof"\n', "")
    path = scenario_file(text)
    scn, warned = _warned(path)
    assert scn.plant.deadzone.level == "none"  # the default: the bounds do nothing
    assert warned == list(scn.warnings) and len(warned) == 1
    assert warned[0].startswith(f'{path}: plant.deadzone.level: not given, so it is "none"')
    assert "lower and upper bound(s) are ignored" in warned[0]
    # an explicit level (even "none", e.g. a sweep switching the dead-zone off) is a choice
    for level in ("none", "dof"):
        assert _warned(path, [f"plant.deadzone.level='{level}'"])[1] == []
    assert _warned(scenario_file())[1] == []  # the base names its level


def test_expect_limits_for_another_duration_are_warned_of(scenario_file):
    path = scenario_file()  # [expect] final_pose_error_max, no expect.duration; 10 s
    assert _warned(path)[1] == []
    # the duration overridden on the command line, the limits not: they were meant for 10 s
    scn, warned = _warned(path, ["scenario.duration=2"])
    assert warned == list(scn.warnings) and len(warned) == 1
    assert warned[0].startswith(f"{path}: expect.duration: scenario.duration is overridden (2 s)")
    # … unless limits are set alongside (a sweep's [set] usually does) or none are checked
    assert (
        _warned(path, ["scenario.duration=2", "expect.final_pose_error_max=[1,1,1,1,1,1]"])[1] == []
    )
    assert _warned(path, ["scenario.duration=2", "expect={}"])[1] == []
    assert _warned(path, {"scenario.duration": 2.0, "expect": {}})[1] == []
    # the file says what its limits were measured for
    said = scenario_file(
        BASE_TOML.replace("[expect]\n", "[expect]\nduration = 10.0\n"), "said.toml"
    )
    assert _warned(said)[1] == []
    assert _warned(said, ["scenario.duration=10.0"])[1] == []  # the same duration: fine
    scn, warned = _warned(said, ["scenario.duration=4"])
    assert warned == [
        f"{said}: expect.duration: the [expect] limits were measured for 10 s but "
        "scenario.duration = 4 s: they may not apply"
    ]
    # status only (no numeric limit) holds at any duration
    plain = scenario_file(BASE_TOML.replace("final_pose_error_max", "#"), "plain.toml")
    assert _warned(plain, ["scenario.duration=2"])[1] == []
    with pytest.raises(UvdpInputError, match=r"expect.duration: must be greater than 0"):
        load_scenario(said, ["expect.duration=0"])


def test_a_warning_is_one_stderr_line_naming_file_and_key(tmp_path, capsys):
    from uvdp_mj.interfaces.cli import main

    model = REPO / "models" / "rov6dof.xml"
    p = tmp_path / "calm.toml"
    p.write_text(
        '[scenario]\nname = "calm"\nduration = 0.5\n[vehicle]\n'
        f'model = "{model}"\n[reference]\nsetpoint = [0, 0, 0.1, 0, 0, 0]\n'
        '[controller]\nname = "pid"\n[expect]\nfinal_pose_error_max = [1, 1, 1, 10, 10, 10]\n'
        "[output]\nrerun = false\nplots = false\n"
    )
    rc = main(["run", str(p), "--out", str(tmp_path / "run"), "--set", "scenario.duration=0.2"])
    err = capsys.readouterr().err
    assert rc == 0, err
    lines = [ln for ln in err.splitlines() if ln.startswith("uvdp: warning: ")]
    assert lines == [
        f"uvdp: warning: {p}: expect.duration: scenario.duration is overridden (0.2 s) but the "
        "[expect] limits were written for the file's duration: they may not apply (say "
        "expect.duration in the file, or set the limits alongside)"
    ]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    # summary.json keeps them (uvdp_mj.interfaces.output.build_summary): a summary read later still says so
    assert summary["warnings"] == [lines[0].removeprefix("uvdp: warning: ")]


def test_a_normal_of_negative_zero_std_draws(tmp_path):
    """std = -0.0 is ≥ 0 (valid) but numpy's normal refuses it: found by tests/test_adversarial.py."""
    from uvdp_mj.config.scenario import load_sweep

    (tmp_path / "base.toml").write_text("")
    p = tmp_path / "s.toml"
    p.write_text(
        'base = "base.toml"\nsamples = 2\n[parameters]\n"a.b" = { normal = [1.5, -0.0] }\n'
    )
    assert [ov["a.b"] for ov in load_sweep(p).draw()] == [1.5, 1.5]


# -- the key reference (docs/SCENARIO.md, `uvdp keys`): one source, the schema ---------------------
def test_the_key_reference_page_is_the_schema():
    """docs/SCENARIO.md is what ``python -m uvdp_mj.config.keyref`` writes from the schema today."""
    from uvdp_mj.config import keyref

    page = (REPO / keyref.PAGE).read_text(encoding="utf-8")
    assert page == keyref.render(), (
        "docs/SCENARIO.md differs from the schema: regenerate it with "
        "`.venv/bin/python -m uvdp_mj.config.keyref > docs/SCENARIO.md`"
    )


def test_every_key_has_a_meaning_a_unit_and_every_number_a_finite_range():
    import math
    import typing

    from uvdp_mj.config import keyref
    from uvdp_mj.config import scenario as S

    rows = keyref.keys()
    assert len(rows) >= 65
    for k in rows:
        assert k.meaning and k.unit and k.default and k.range, k
    # every numeric leaf type of the schema is bounded on both sides, by finite bounds
    numeric = 0

    def check(ann, where):
        nonlocal numeric
        bare, meta = S._unwrap(ann)
        members = S._union_members(bare)
        if members is not None:
            for m in members:
                check(m, where)
            return
        if bare in (int, float):
            (lo, _), (hi, _) = S.bounds_of(meta)  # both present
            assert math.isfinite(lo) and math.isfinite(hi) and lo < hi, where
            numeric += 1
        elif typing.get_origin(bare) in (list, tuple):
            check(typing.get_args(bare)[0], where)
        elif isinstance(bare, type) and issubclass(bare, S.BaseModel):
            for name, f in bare.model_fields.items():
                check(keyref._ann(f), f"{where}.{name}")

    check(S.Scenario, "")
    assert numeric >= 50


def test_keys_prefix_filters_and_tables_are_known():
    from uvdp_mj.config import keyref

    waves = keyref.render("plant.waves")
    assert "`plant.waves.hs`" in waves and "[0, 30]" in waves and "`plant.current" not in waves
    assert waves in keyref.render() or "## [plant.waves]" in keyref.render()
    assert [k.key for k in keyref.select("plant.faults.0")] == [
        "plant.faults[i].thruster", "plant.faults[i].at", "plant.faults[i].kind",
        "plant.faults[i].value", "plant.faults[i].detect_after",
    ]  # fmt: skip
    assert keyref.select("plant.wave") == []
    assert "plant.waves" in keyref.tables() and "plant.faults[i]" in keyref.tables()


@pytest.mark.parametrize(
    ("unknown", "near"),
    [
        ("plant.wave", "plant.waves"),
        ("plant.waves.Hs", "plant.waves.hs"),
        ("sim.duration", "scenario.duration"),
        ("scenario.Duration", "scenario.duration"),
        ("vehicle.overrides.mas_scale", "vehicle.overrides.mass_scale"),
        ("plant.faults[3].thruser", "plant.faults[i].thruster"),
        ("controller.param", "controller.params"),
        ("output.plot", "output.plots"),
        ("bogus_table", None),
    ],
)
def test_did_you_mean_a_known_key(unknown, near):
    from uvdp_mj.config.keyref import suggest

    assert suggest(unknown) == near


def test_an_unknown_key_error_says_the_nearest_known_key(scenario_file):
    path = scenario_file()
    msg = expect_error(path, "plant.waves.Hs", ["plant.waves={ Hs = 1.0, tp = 5.0 }"])
    assert "unknown key (did you mean plant.waves.hs?)" in msg, msg
    msg = expect_error(path, "sim.duration", ["sim.duration=10"], "unknown key")
    assert msg.endswith("(did you mean scenario.duration?)"), msg
    msg = expect_error(path, "scenario.bogus", ["scenario.bogus=1"])
    assert msg.endswith("scenario.bogus: unknown key"), msg  # nothing near: no guess


# -- ranges and relations: nothing downstream meets a number it cannot represent ----------------
@pytest.mark.parametrize(
    ("override", "key", "match"),
    [
        # the held-out fuzzing crashes of issue 24 (OverflowError in sim.build, ocean.jonswap)
        ("sim.control_period=1180591620717411303424", "sim.control_period", "less than or equal"),
        ("plant.waves={ hs = 1e308, tp = 5.0 }", "plant.waves.hs", "less than or equal to 30"),
        ("scenario.duration=1e8", "scenario.duration", "less than or equal to 1e7"),
        ("sim.timestep=1e-320", "sim.timestep", "greater than or equal to 1e-5"),
        ("scenario.seed=18446744073709551616", "scenario.seed", r"less than or equal to 2\*\*63"),
        ("plant.current.velocity=[11, 0, 0]", "plant.current.velocity[0]", "less than or equal to 10"),
        ("vehicle.initial_velocity=[20, 0, 0, 0, 0, 0]", "vehicle.initial_velocity", "±10 m/s"),
        ("vehicle.overrides.mass_scale=101", "vehicle.overrides.mass_scale", "less than or equal"),
        ("output.decimation=10000000000", "output.decimation", "less than or equal to 1e9"),
        ("reference.waypoints=[[0, 0, 0, 0, 0, 0, 0], [5, 2e4, 0, 0, 0, 0, 0]]",
         "reference.waypoints", r"row 1: 20000 is outside ±1e4"),
        # relations between keys
        ("sim.control_period=20.0", "sim.control_period", "longer than scenario.duration = 10 s"),
        ("plant.waves={ hs = 1.0, tp = 1.0 }", None, None),  # 1 s ≥ 20 × 1 ms: fine
        ("plant.disturbance.omega=999", None, None),  # below π / 1 ms
    ],
)  # fmt: skip
def test_every_number_has_a_physical_range(scenario_file, override, key, match):
    path = scenario_file()
    if key is None:
        load_scenario(path, [override])
        return
    expect_error(path, key, [override], match)


def test_relations_need_the_timestep(scenario_file):
    path = scenario_file()
    coarse = ["sim.timestep=0.1", "sim.control_period=0.1"]
    expect_error(path, "plant.waves.tp", [*coarse, "plant.waves={ hs = 1.0, tp = 1.5 }"],
                 r"tp ≥ 20·timestep = 2 s")  # fmt: skip
    expect_error(path, "plant.disturbance.omega", [*coarse, "plant.disturbance.omega=40"],
                 "Nyquist")  # fmt: skip
    load_scenario(
        path, [*coarse, "plant.waves={ hs = 1.0, tp = 2.0 }", "plant.disturbance.omega=31"]
    )


def test_a_waypoint_after_the_end_is_warned_of(scenario_file):
    wp = "waypoints = [[0, 0, 0, 0, 0, 0, 0], [5, 1, 0, 0, 0, 0, 0], [12, 2, 0, 0, 0, 0, 0]]"
    path = scenario_file(edit(BASE_TOML, "setpoint = [5, 2, 5, 5, 5, 5]", wp))
    with pytest.warns(UserWarning, match=r"reference.waypoints: row 2 \(t = 12 s\) .* never"):
        scn = load_scenario(path)
    assert len(scn.warnings) == 1


def test_a_fault_is_summarised_with_the_thruster_name():
    from uvdp_mj.config.scenario import FaultConfig

    names = ("thruster_1", "thruster_2", "thruster_3")
    by_index = FaultConfig(thruster=1, at=3.0, kind="off").resolved(names)
    assert by_index == {"thruster": "thruster_2", "index": 1, "given": 1, "at": 3.0,
                        "kind": "off", "value": None}  # fmt: skip
    by_name = FaultConfig(thruster="thruster_3", at=0.0, kind="stuck", value=5.0).resolved(names)
    assert (by_name["thruster"], by_name["index"], by_name["value"]) == ("thruster_3", 2, 5.0)
    assert FaultConfig(thruster=7, at=0.0, kind="off").resolved(names)["thruster"] is None
