"""uvdp_mj.config.scenario: the documented limits, at and around their boundaries (issue 15, mutation gaps).

Each documented constraint of the module docstring's table (and of the validators' messages) is
tried at the boundary value, which must pass, and just beyond it, which must fail naming the key;
the helpers (unit conversion, overrides, error lines, sweep distributions) are checked against
values computed by hand.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import pytest
from pydantic import Field

from uvdp_mj.config import scenario as S
from uvdp_mj.core.errors import UvdpInputError

MODEL = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"
BASE = {
    "scenario": {"name": "m", "duration": 1.0},
    "vehicle": {"model": str(MODEL)},
    "reference": {"setpoint": [0, 0, 0, 0, 0, 0]},
    "controller": {"name": "open_loop"},
}


def _with(**dotted):
    d = copy.deepcopy(BASE)
    return S.apply_overrides(d, dotted)


def ok(**dotted):
    return S.validate_scenario(_with(**dotted))


def bad(match, **dotted):
    with pytest.raises(UvdpInputError, match=match) as ei:
        S.validate_scenario(_with(**dotted))
    return str(ei.value)


# -- numeric limits of the table, at the boundary and beyond ------------------------------------------
@pytest.mark.parametrize(
    ("key", "good", "wrong", "match"),
    [
        ("scenario.seed", 0, -1, "scenario.seed: .*greater than or equal to 0"),
        ("output.decimation", 1, 0, "output.decimation: .*greater than or equal to 1"),
        ("plant.waves", {"hs": 0.0, "tp": 5.0}, {"hs": -0.1, "tp": 5.0}, "plant.waves.hs"),
        ("plant.waves", {"hs": 1.0, "tp": 5.0, "gamma": 1.0}, {"hs": 1.0, "tp": 5.0, "gamma": 0.99},
         "plant.waves.gamma: .*greater than or equal to 1"),
        ("plant.waves", {"hs": 1.0, "tp": 5.0, "components": 1}, {"hs": 1.0, "tp": 5.0, "components": 0},
         "plant.waves.components: .*greater than or equal to 1"),
        ("plant.waves", {"hs": 1.0, "tp": 5.0, "components": 10000},
         {"hs": 1.0, "tp": 5.0, "components": 10001}, "less than or equal to 1e4"),
        ("plant.faults", [{"thruster": 0, "at": 0.0, "kind": "off"}],
         [{"thruster": 0, "at": -0.5, "kind": "off"}], r"plant.faults\[0\].at"),
        ("plant.current.speed_min", 0.0, -0.1, "plant.current.speed_min"),
        ("expect.z_settle_time_max", 0.0, -1.0, "expect.z_settle_time_max"),
        ("expect.max_abs_thrust_max", 0.0, -1.0, "expect.max_abs_thrust_max"),
        ("expect.iae_max", [0.0] * 6, [0.0] * 5 + [-1.0], r"expect.iae_max\[5\]"),
        ("plant.sensors.attitude_std", 0.0, -0.1, "plant.sensors.attitude_std"),
    ],
)  # fmt: skip
def test_documented_bounds(key, good, wrong, match):
    ok(**{key: good})
    bad(match, **{key: wrong})


def test_name_pattern_and_length():
    assert ok(**{"scenario.name": "a" * 100}).name == "a" * 100
    ok(**{"scenario.name": "A-z_0.9"})
    bad("scenario.name", **{"scenario.name": "a" * 101})
    bad("scenario.name", **{"scenario.name": "has space"})


@pytest.mark.parametrize(
    ("ts", "cp", "good"),
    [(0.001, 0.001, True), (0.001, 0.003, True), (0.002, 0.001, False), (0.001, 0.0015, False),
     (0.0005, 0.002, True)],
)  # fmt: skip
def test_control_period_is_a_whole_multiple(ts, cp, good):
    kw = {"sim.timestep": ts, "sim.control_period": cp, "scenario.duration": 1.0}
    if good:
        scn = ok(**kw)
        assert scn.sim.steps_per_control == round(cp / ts)
    else:
        bad("sim.control_period: must be a whole multiple", **kw)


def test_duration_is_a_whole_number_of_steps():
    ok(**{"scenario.duration": 0.001})  # one step
    ok(**{"scenario.duration": 12.345})
    bad("scenario.duration: must be a whole number", **{"scenario.duration": 0.0015})
    bad(r"\(≥ 1\)", **{"scenario.duration": 0.0004, "sim.timestep": 0.001})


@pytest.mark.parametrize(("theta", "good"), [(89.999, True), (-89.999, True), (90.0, False),
                                             (-90.0, False), (0.0, True)])  # fmt: skip
def test_pitch_strictly_within_90(theta, good):
    for key in ("vehicle.initial_pose", "reference.setpoint"):
        pose = [0, 0, 0, 0, theta, 0]
        if good:
            ok(**{key: pose})
        else:
            bad(f"{key}: pitch", **{key: pose})


def test_si_conversions():
    scn = ok(**{"vehicle.initial_pose": [1, 2, 3, 10, 20, 30],
                "vehicle.initial_velocity": [0.1, 0.2, 0.3, 90, -45, 180],
                "reference.setpoint": [4, 5, 6, 7, 8, 9]})  # fmt: skip
    np.testing.assert_allclose(scn.vehicle.initial_pose_si(), [1, 2, 3, *np.radians([10, 20, 30])])
    np.testing.assert_allclose(
        scn.vehicle.initial_velocity_si(), [0.1, 0.2, 0.3, math.pi / 2, -math.pi / 4, math.pi]
    )
    np.testing.assert_allclose(scn.reference.setpoint_si(), [4, 5, 6, *np.radians([7, 8, 9])])
    t, poses = scn.reference.waypoints_si()
    np.testing.assert_array_equal(t, [0.0])
    np.testing.assert_allclose(poses, [[4, 5, 6, *np.radians([7, 8, 9])]])
    rows = np.array([[1, 2, 3, 180, 90, -90.0], [0, 0, 0, 0, 0, 0]])
    np.testing.assert_allclose(S.pose_to_si(rows)[0], [1, 2, 3, math.pi, math.pi / 2, -math.pi / 2])


def test_waypoints_si_and_validation():
    d = _with()
    d["reference"] = {"waypoints": [[0, 1, 2, 3, 0, 0, 90], [2.5, 0, 0, 0, 10, -10, 0]]}
    scn = S.validate_scenario(d)
    t, poses = scn.reference.waypoints_si()
    np.testing.assert_array_equal(t, [0.0, 2.5])
    np.testing.assert_allclose(poses[0], [1, 2, 3, 0, 0, math.pi / 2])
    np.testing.assert_allclose(poses[1, 3:], np.radians([10, -10, 0]))
    assert scn.reference.setpoint_si() is None
    d["reference"] = {"waypoints": []}
    with pytest.raises(UvdpInputError, match="reference.waypoints: needs at least one row"):
        S.validate_scenario(d)
    d["reference"] = {
        "waypoints": [[0, 0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0, 0, 0]]
    }
    with pytest.raises(UvdpInputError, match=r"strictly increase \(row 2: t = 0.5\)"):
        S.validate_scenario(d)


def test_prefilter_vectors():
    scn = ok(**{"reference.prefilter": {"zeta": 1.5, "omega": [1, 2, 3, 4, 5, 6]}})
    np.testing.assert_array_equal(scn.reference.prefilter.zeta_vec(), np.full(6, 1.5))
    np.testing.assert_array_equal(scn.reference.prefilter.omega_vec(), [1, 2, 3, 4, 5, 6])


# -- dead-zone, current, faults -------------------------------------------------------------------------
def test_deadzone_bounds_and_levels():
    dz = ok(**{"plant.deadzone": {"level": "dof", "lower": -3.0, "upper": [1, 2, 3, 4, 5, 6]}})
    lo, hi = dz.plant.deadzone.bounds(6)
    np.testing.assert_array_equal(lo, np.full(6, -3.0))
    np.testing.assert_array_equal(hi, [1, 2, 3, 4, 5, 6])
    lo[0] = 99.0  # a copy
    assert dz.plant.deadzone.bounds(6)[0][0] == -3.0
    th = ok(**{"plant.deadzone": {"level": "thruster", "lower": [-1.0] * 8}})
    assert th.plant.deadzone.bounds(8) is None  # upper from the model
    lo, hi = ok(
        **{"plant.deadzone": {"level": "thruster", "lower": -1.0, "upper": 2.0}}
    ).plant.deadzone.bounds(3)
    np.testing.assert_array_equal(lo, [-1.0] * 3)
    np.testing.assert_array_equal(hi, [2.0] * 3)
    bad(
        "plant.deadzone.lower: .*must not be an empty list",
        **{"plant.deadzone": {"level": "thruster", "lower": []}},
    )
    bad("plant.deadzone.upper: .*needs 6 values .* got 7",
        **{"plant.deadzone": {"level": "dof", "lower": -1.0, "upper": [1.0] * 7}})  # fmt: skip
    bad(
        "plant.deadzone.lower: .*required at level 'dof'",
        **{"plant.deadzone": {"level": "dof", "upper": 1.0}},
    )
    ok(**{"plant.deadzone": {"level": "none"}})


def test_current_constant_or_gauss_markov():
    c = ok(**{"plant.current.velocity": [0.1, 0.2, 0.0]}).plant.current
    assert not c.gauss_markov
    c = ok(**{"plant.current": {"speed": 0.5, "speed_std": 0.1, "speed_time_constant": 10.0,
                                "speed_min": 0.5, "speed_max": 0.5, "direction": 30.0,
                                "direction_min": 30.0, "direction_max": 30.0}}).plant.current  # fmt: skip
    assert c.gauss_markov  # the mean may sit on its bounds
    bad("speed_time_constant: required when speed_std > 0",
        **{"plant.current": {"speed": 0.5, "speed_std": 0.1}})  # fmt: skip
    bad("direction_time_constant: required when direction_std > 0",
        **{"plant.current": {"speed": 0.5, "direction_std": 1.0}})  # fmt: skip
    ok(**{"plant.current": {"speed": 0.5, "speed_std": 0.0}})
    bad(
        "need speed_min <= speed <= speed_max",
        **{"plant.current": {"speed": 0.5, "speed_max": 0.4}},
    )
    bad(
        "need speed_min <= speed <= speed_max",
        **{"plant.current": {"speed": 0.5, "speed_min": 0.6}},
    )
    bad("need direction_min <= direction <= direction_max",
        **{"plant.current": {"speed": 0.5, "direction": 10.0, "direction_max": 5.0}})  # fmt: skip
    bad("need direction_min <= direction <= direction_max",
        **{"plant.current": {"speed": 0.5, "direction": 10.0, "direction_min": 15.0}})  # fmt: skip
    msg = bad("speed: required with direction", **{"plant.current": {"direction": 10.0}})
    assert "speed_std" not in msg  # only the keys that were given
    bad(
        "either a constant velocity or",
        **{"plant.current": {"speed": 0.5, "velocity": [0, 0, 0.1]}},
    )
    ok(**{"plant.current": {"speed": 0.5, "velocity": [0, 0, 0]}})


@pytest.mark.parametrize(
    ("value", "good"), [(0.0, True), (1.0, True), (-0.01, False), (1.01, False)]
)
def test_efficiency_in_closed_unit_interval(value, good):
    f = {"plant.faults": [{"thruster": "thr1", "at": 1.0, "kind": "efficiency", "value": value}]}
    if good:
        assert ok(**f).plant.faults[0].value == value
    else:
        bad(r"plant.faults\[0\].value: efficiency must be in \[0, 1\]", **f)


def test_fault_values_by_kind():
    ok(**{"plant.faults": [{"thruster": 0, "at": 0.0, "kind": "stuck", "value": -50.0}]})
    bad(r"required for kind = 'stuck' \(the stuck thrust, N\)",
        **{"plant.faults": [{"thruster": 0, "at": 0.0, "kind": "stuck"}]})  # fmt: skip
    bad(r"required for kind = 'efficiency' \(the efficiency, 0..1\)",
        **{"plant.faults": [{"thruster": 0, "at": 0.0, "kind": "efficiency"}]})  # fmt: skip


# -- overrides -----------------------------------------------------------------------------------------
def test_parse_value_and_split_override():
    assert S._parse_value("30") == 30 and S._parse_value("[1, 2.5]") == [1, 2.5]
    assert S._parse_value('"x y"') == "x y" and S._parse_value("true") is True
    assert S._parse_value("bare word") == "bare word"
    assert S._parse_value("{ zeta = 2 }") == {"zeta": 2}
    assert S._split_override(" a.b = 3 ") == ("a.b", 3)
    assert S._split_override("a=b=c") == ("a", "b=c")
    for item in ("novalue", "=3", "  =3"):
        with pytest.raises(UvdpInputError, match="expected KEY=VALUE"):
            S._split_override(item)


def test_apply_overrides_paths():
    d = {"a": {"b": 1}, "l": [{"x": 1}, {"x": 2}]}
    assert S.apply_overrides(d, None) is d and S.apply_overrides(d, []) is d
    S.apply_overrides(d, ["a.c.d=5", "l.1.x=7", " a . b =2", "l.0=9"])
    assert d == {"a": {"b": 2, "c": {"d": 5}}, "l": [9, {"x": 7}]}
    S.apply_overrides(d, {"a.e": [1, 2]})
    assert d["a"]["e"] == [1, 2]
    with pytest.raises(UvdpInputError, match=r"l.2: index out of range \(list has 2 items\)"):
        S.apply_overrides(d, ["l.2.x=1"])
    with pytest.raises(UvdpInputError, match="index out of range"):
        S.apply_overrides(d, ["l.x=1"])
    with pytest.raises(UvdpInputError, match=r"a.b is a value \(2\), not a table"):
        S.apply_overrides(d, ["a.b.c=1"])
    with pytest.raises(UvdpInputError, match="empty key segment"):
        S.apply_overrides(d, ["a..b=1"])
    S.apply_overrides(d, ["l.1=3"])
    assert d["l"] == [9, 3]


# -- error lines ---------------------------------------------------------------------------------------
def test_error_lines_count_and_describe():
    d = _with(**{"scenario.seed": -1, "output.decimation": 0, "sim.timestep": -1.0})
    with pytest.raises(UvdpInputError) as ei:
        S.validate_scenario(d, source="f.toml")
    line = str(ei.value)
    assert line.startswith("f.toml: ") and line.endswith("(and 2 more errors)")
    assert "\n" not in line
    d = _with(**{"scenario.seed": -1, "output.decimation": 0})
    with pytest.raises(UvdpInputError, match=r"\(and 1 more error\)$"):
        S.validate_scenario(d)
    with pytest.raises(UvdpInputError) as ei:
        S.validate_scenario(_with(**{"vehicle.initial_pose": [0] * 7}))
    assert str(ei.value) == (
        "<scenario>: vehicle.initial_pose: needs at most 6 values, has 7 (got [0, 0, 0, 0, 0, 0, 0])"
    )
    with pytest.raises(UvdpInputError) as ei:
        S.validate_scenario(_with(**{"vehicle.initial_pose": [0] * 5}))
    assert (
        str(ei.value)
        == "<scenario>: vehicle.initial_pose: needs 6 values, has 5 (got [0, 0, 0, 0, 0])"
    )
    long = "x" * 80
    msg = bad("scenario.duration", **{"scenario.duration": long})
    assert "(got '" + "x" * 56 + "...)" in msg  # inputs longer than 60 characters are cut
    msg = bad("scenario.duration", **{"scenario.duration": "y" * 50})
    assert "(got '" + "y" * 50 + "')" in msg
    msg = bad("unknown key", **{"plant.bogus": 1})
    assert msg == "<scenario>: plant.bogus: unknown key"


def test_error_path_quotes_dotted_keys_and_indexes_lists():
    assert S._error_path(("a", "b.c", 0, "d"), {"a": {"b.c": [{"d": 1}]}})[0] == 'a."b.c"[0].d'
    path, group = S._error_path(("x", "constrained-float"), {"x": 3})
    assert path == "x" and group == ("x",)


def test_read_toml_errors(tmp_path):
    with pytest.raises(UvdpInputError, match="file not found"):
        S.read_toml(tmp_path / "none.toml")
    with pytest.raises(UvdpInputError, match="is a directory"):
        S.read_toml(tmp_path)
    (tmp_path / "bin.toml").write_bytes(b"a = '\xff'")
    with pytest.raises(UvdpInputError, match="not UTF-8"):
        S.read_toml(tmp_path / "bin.toml")
    (tmp_path / "syn.toml").write_text("a = [")
    with pytest.raises(UvdpInputError, match="TOML syntax error"):
        S.read_toml(tmp_path / "syn.toml")


def test_scenario_to_dict_has_the_source(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(f'[scenario]\nname = "s"\nduration = 1.0\n[vehicle]\nmodel = "{MODEL}"\n'
                 '[reference]\nsetpoint = [0,0,0,0,0,0]\n[controller]\nname = "open_loop"\n')  # fmt: skip
    scn = S.load_scenario(p)
    assert scn.source == p.resolve()
    d = S.scenario_to_dict(scn)
    assert d["source"] == str(p.resolve()) and d["sim"]["timestep"] == 0.001
    assert S.scenario_to_dict(ok())["source"] is None


# -- sweep distributions ---------------------------------------------------------------------------------
def test_distributions_sample_their_support():
    rng = np.random.default_rng(0)
    u = S.Uniform(uniform=(2.0, 3.0)).sample(rng, 2000)
    assert min(u) >= 2.0 and max(u) < 3.0 and abs(np.mean(u) - 2.5) < 0.03
    lu = S.LogUniform(loguniform=(1.0, 100.0)).sample(rng, 4000)
    assert min(lu) >= 1.0 and max(lu) <= 100.0 and abs(np.mean(np.log10(lu)) - 1.0) < 0.04
    n = S.Normal(normal=(5.0, 2.0)).sample(rng, 4000)
    assert abs(np.mean(n) - 5.0) < 0.1 and abs(np.std(n) - 2.0) < 0.1
    assert S.Normal(normal=(1.0, 0.0)).sample(rng, 3) == [1.0, 1.0, 1.0]
    c = S.Choice(choice=["a", "b", "c"]).sample(rng, 3000)
    assert {v: c.count(v) for v in "abc"}.keys() == {"a", "b", "c"}
    assert all(abs(c.count(v) - 1000) < 120 for v in "abc")
    for cls, key, v in [(S.Uniform, "uniform", (1.0, 1.0)), (S.LogUniform, "loguniform", (0.0, 1.0)),
                        (S.LogUniform, "loguniform", (2.0, 1.0)), (S.Normal, "normal", (0.0, -0.1))]:  # fmt: skip
        with pytest.raises(ValueError):
            cls(**{key: v})
    with pytest.raises(ValueError):
        S.Choice(choice=[])


def test_distribution_kind():
    assert S._distribution_kind({"uniform": [0, 1]}) == "uniform"
    assert S._distribution_kind({"choice": [1]}) == "choice"
    assert S._distribution_kind({"uniform": [0, 1], "normal": [0, 1]}) is None
    assert S._distribution_kind({}) is None


# -- edges found by the mutation run -------------------------------------------------------------------
def _doc_defaults():
    """(dotted key, default text) of the key reference (docs/SCENARIO.md, uvdp_mj.config.keyref)."""
    from uvdp_mj.config.keyref import keys

    return [(k.key, k.default) for k in keys()]


def _parse_default(text):
    if text in ("[0.0, 0.0, 0.0]", "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"):
        return "zeros"
    if text.startswith("none"):
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False, "{}": {}}.get(
        text, text.strip('"') if text.startswith('"') else ...
    )


def test_defaults_are_the_documented_ones():
    d = S.scenario_to_dict(ok())
    checked = 0
    for key, text in _doc_defaults():
        want = _parse_default(text)
        given = ("reference.setpoint", "reference.waypoints")  # BASE gives a set-point
        if want is ... or "[i]" in key or key.startswith("plant.waves.") or key in given:
            continue  # required, "the controller's λ", per-fault keys, an optional table
        v, parts = d, key.split(".")
        for part in parts[:-1]:
            v = v[part]
            if v is None:  # a key of an optional table that is absent (plant.tether)
                break
        if v is None:
            continue
        v = v[parts[-1]]
        if want == "zeros":
            assert v == [0.0] * len(v) and len(v) in (3, 6), key
        else:
            assert v == want and type(v) is type(want), (key, v, want)
        checked += 1
    assert checked >= 40


def test_sweep_defaults_and_seed_bound(tmp_path):
    p = tmp_path / "base.toml"
    p.write_text("x = 1\n")
    ctx = {"base_dir": tmp_path}
    sw = S.SweepConfig.model_validate({"base": "base.toml", "samples": 2}, context=ctx)
    assert sw.seed == 0 and sw.parameters == {}
    assert (
        S.SweepConfig.model_validate(
            {"base": "base.toml", "samples": 1, "seed": 0}, context=ctx
        ).seed
        == 0
    )
    with pytest.raises(ValueError, match="greater than or equal to 0"):
        S.SweepConfig.model_validate({"base": "base.toml", "samples": 1, "seed": -1}, context=ctx)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("plant.current.velocity", [0.1, 0.2], "plant.current.velocity: needs 3 values, has 2"),
        ("plant.current.velocity", [0.1, 0.2, 0.0, 0.0], "needs at most 3 values, has 4"),
        ("reference.prefilter", {"zeta": [1.0] * 5}, "reference.prefilter.zeta"),
        ("expect.final_pose_error_max", [1.0] * 7, "expect.final_pose_error_max: needs at most 6"),
        ("plant.disturbance.phase", float("nan"), "plant.disturbance.phase: .*finite"),
        (
            "plant.deadzone",
            {"level": "dof", "lower": -math.inf, "upper": 1.0},
            "plant.deadzone.lower",
        ),
        ("plant.waves", {"hs": 1.0, "tp": 5.0, "gamma": math.inf}, "plant.waves.gamma: .*finite"),
    ],
)
def test_lengths_and_finiteness(key, value, match):
    bad(match, **{key: value})


def test_value_errors_are_quoted_without_the_input():
    line = bad("required", **{"plant.deadzone": {"level": "dof", "lower": -1.0}})
    assert (
        line
        == "<scenario>: plant.deadzone.upper: required at level 'dof' (a scalar or 6 values, N and N·m)"
    )


def test_got_is_cut_after_60_characters():
    assert f"(got '{'x' * 58}')" in bad("duration", **{"scenario.duration": "x" * 58})  # repr: 60
    assert f"(got '{'y' * 56}...)" in bad("duration", **{"scenario.duration": "y" * 59})  # repr: 61


def test_error_path_does_not_skip_a_key_named_like_its_parent():
    assert S._error_path(("a", "b", "c"), {"a": {"b": {"c": 1}, "a": 5}})[0] == "a.b.c"


def test_loguniform_needs_low_below_high():
    with pytest.raises(ValueError, match="0 < low < high"):
        S.LogUniform(loguniform=(2.0, 2.0))
    with pytest.raises(ValueError, match="needs 2 values|at most 2"):
        S.Uniform(uniform=(0.0, 1.0, 2.0))


def test_direction_without_bounds_may_be_negative():
    assert (
        ok(**{"plant.current": {"speed": 0.5, "direction": -120.0}}).plant.current.direction
        == -120.0
    )


def test_first_waypoint_message_and_the_first_pair_of_times():
    d = _with()
    d["reference"] = {"waypoints": [[1.5, 0, 0, 0, 0, 0, 90]]}
    with pytest.raises(UvdpInputError, match=r"must be at t = 0 \(got 1.5\)"):
        S.validate_scenario(d)
    d["reference"] = {"waypoints": [[0, 0, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0, 0]]}
    with pytest.raises(UvdpInputError, match=r"row 1: t = 0"):
        S.validate_scenario(d)


def test_whole_step_durations_with_binary_rounding():
    # d/h is not an exact integer in binary here (error 1e-13 … 7e-9): still a whole number of steps
    for duration, ts in [(0.3, 0.0001), (0.7, 0.001), (33.3, 0.0001), (4321.9, 0.0001)]:
        ok(**{"scenario.duration": duration, "sim.timestep": ts, "sim.control_period": ts})


def test_controller_errors_are_prefixed_once():
    d = _with(**{"controller.params": {"bogus": 1}})
    with pytest.raises(UvdpInputError) as ei:
        S.validate_scenario(d)
    assert str(ei.value).startswith("<scenario>: controller.params")
    assert "controller.params: controller." not in str(ei.value)
    d = _with(**{"controller.params": {"wrench": "nonsense"}})
    with pytest.raises(UvdpInputError) as ei:
        S.validate_scenario(d)
    assert str(ei.value).startswith("<scenario>: controller.params")
    assert str(ei.value).count("controller.params") == 1, str(ei.value)


def test_relative_model_path_without_a_base_directory(monkeypatch):
    monkeypatch.chdir(MODEL.parents[1])
    v = S.VehicleConfig.model_validate({"model": "models/rov6dof.xml"})
    assert v.model == MODEL.resolve()


def test_the_first_of_equally_good_union_errors_is_reported():
    line = bad("zeta", **{"reference.prefilter": {"zeta": [0, 0, 1, 1, 1, 1]}})
    assert line.startswith("<scenario>: reference.prefilter.zeta[0]: "), line
    assert "more error" not in line  # one location group


# -- sweep files: vectors, same_as, [set] and --set (the sweep code of scenario.py) --------------------
SWEEP_TEXT = """\
base = "base.toml"
samples = 3
seed = 7
"""


def _sweep(tmp_path, extra="", overrides=None):
    (tmp_path / "base.toml").write_text("x = 1\n")  # load_sweep only checks that the base exists
    p = tmp_path / "sweep.toml"
    p.write_text(SWEEP_TEXT + extra)
    return S.load_sweep(p, overrides)


def _stream(seed, *key):
    """SweepConfig.draw's documented streams: SeedSequence(seed, spawn_key=(sample, crc32(key)[,
    component]))."""
    import zlib

    i, name, *j = key
    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(i, zlib.crc32(name.encode()), *j))
    )


def test_vector_components_fixed_and_sampled_in_order(tmp_path):
    key = "plant.current.velocity"
    cfg = _sweep(tmp_path, f'[parameters]\n"{key}" = [0.5, {{ uniform = [-1, 1] }}, 2, '
                           "{ choice = [3, 4] }]\n")  # fmt: skip
    for i, ov in enumerate(cfg.draw()):
        want = [0.5, _stream(7, i, key, 1).uniform(-1, 1), 2.0,
                [3, 4][int(_stream(7, i, key, 3).integers(0, 2, 1)[0])]]  # fmt: skip
        assert ov[key] == want
        assert type(ov[key][2]) is float  # a fixed int component is a float
    one = _sweep(tmp_path, f'[parameters]\n"{key}" = [{{ normal = [0, 1] }}]\n')  # one component
    assert len(one.draw()[0][key]) == 1
    # an empty list, a boolean component: no distribution
    for text in ("[]", "[true, 0.0]"):
        with pytest.raises(UvdpInputError) as ei:
            _sweep(tmp_path, f'[parameters]\n"{key}" = {text}\n')
        line = str(ei.value)
        assert f'parameters."{key}"' in line and "\n" not in line, line
        if text == "[]":
            assert "needs 1 values, has 0" in line, line
        else:
            assert f'parameters."{key}"[0]: expected one of' in line, line


def test_same_as_copies_after_every_sampled_key(tmp_path):
    a, b, c = "vehicle.overrides.buoyancy_scale", "vehicle.overrides.mass_scale", "sim.timestep"
    # the same_as key comes first: the keys after it are still drawn
    cfg = _sweep(tmp_path, f'[parameters]\n"{a}" = {{ same_as = "{b}" }}\n'
                           f'"{b}" = {{ uniform = [0.8, 1.2] }}\n"{c}" = {{ uniform = [1, 2] }}\n')  # fmt: skip
    for i, ov in enumerate(cfg.draw()):
        assert ov[b] == _stream(7, i, b).uniform(0.8, 1.2)
        assert ov[c] == _stream(7, i, c).uniform(1, 2)
        assert ov[a] == ov[b]
    with pytest.raises(UvdpInputError, match=f'parameters."{a}": same_as: "{c}x" is not a sampled'):
        _sweep(tmp_path, f'[parameters]\n"{a}" = {{ same_as = "{c}x" }}\n')


def test_set_table_is_flattened_and_keeps_empty_tables(tmp_path):
    cfg = _sweep(tmp_path, "[set]\nscenario.duration = 5.0\nexpect = {}\n"
                           '"controller.params" = { lam = 0.5 }\nname = "s"\n')  # fmt: skip
    assert cfg.set == {"scenario.duration": 5.0, "expect": {}, "controller.params.lam": 0.5,
                       "name": "s"}  # fmt: skip
    assert S._flatten_set({"a": {"b": {}, "c": 1}, "d": 2}) == {"a.b": {}, "a.c": 1, "d": 2}
    # every sample starts from scenario.seed and the [set] values
    for ov in cfg.draw():
        assert list(ov) == ["scenario.seed", "scenario.duration", "expect",
                            "controller.params.lam", "name"]  # fmt: skip


def test_set_overrides_are_routed_by_their_first_part(tmp_path):
    m = "vehicle.overrides.mass_scale"
    cfg = _sweep(
        tmp_path,
        overrides=["set.scenario.duration=2.5", f'parameters."{m}"={{ normal = [1.0, 0.1] }}',
                   "samples=5", 'set."plant.current.velocity"=[0.1, 0, 0]'],
    )  # fmt: skip
    assert cfg.samples == 5  # the override after a set. one is applied too
    assert cfg.set == {"scenario.duration": 2.5, "plant.current.velocity": [0.1, 0, 0]}
    assert list(cfg.parameters) == [m] and cfg.parameters[m] == S.Normal(normal=(1.0, 0.1))
    # the whole table at once, and a key whose last part is "set" (not the [set] table)
    cfg = _sweep(tmp_path, overrides={"set": {"scenario.duration": 3.0},
                                      "parameters.set": {"uniform": [0, 1]}})  # fmt: skip
    assert cfg.set == {"scenario.duration": 3.0}
    assert list(cfg.parameters) == ["set"]
    # into an existing [set] table
    cfg = _sweep(tmp_path, "[set]\nexpect = {}\n", ["set.scenario.duration=4.0"])
    assert cfg.set == {"expect": {}, "scenario.duration": 4.0}


def test_set_override_errors_name_the_key_and_the_value_in_the_way(tmp_path):
    p = tmp_path / "sweep.toml"
    with pytest.raises(UvdpInputError) as ei:
        _sweep(tmp_path, "set = 3\n", ["set.scenario.duration=1"])
    assert str(ei.value) == f"{p}: --set set.scenario.duration: set is a value (3), not a table"
    with pytest.raises(UvdpInputError) as ei:
        _sweep(tmp_path, overrides=["seed.a.b=1"])
    assert str(ei.value) == f"{p}: --set seed.a.b: seed is a value (7), not a table"
    with pytest.raises(UvdpInputError) as ei:
        _sweep(tmp_path, '[parameters]\n"sim.timestep" = { uniform = [1, 2] }\n',
               ['parameters."sim.timestep".uniform.x=1'])  # fmt: skip
    assert str(ei.value) == (
        f'{p}: --set parameters."sim.timestep".uniform.x: parameters."sim.timestep".uniform.x: '
        "index out of range (list has 2 items)"
    )


def test_a_key_both_set_and_sampled_is_named_once(tmp_path):
    a, b = "sim.timestep", "scenario.duration"
    p = tmp_path / "sweep.toml"
    for keys in ([a], [a, b]):
        text = "[set]\n" + "".join(f'"{k}" = 1.0\n' for k in keys) + "[parameters]\n"
        text += "".join(f'"{k}" = {{ uniform = [1, 2] }}\n' for k in keys)
        with pytest.raises(UvdpInputError) as ei:
            _sweep(tmp_path, text)
        assert str(ei.value) == f'{p}: set."{a}": is sampled too (parameters."{a}")'


def test_waves_defaults_are_the_documented_ones():
    """The optional [plant.waves] table (left out of test_defaults_are_the_documented_ones)."""
    w = S.scenario_to_dict(ok(**{"plant.waves": {"hs": 1.0, "tp": 6.0}}))["plant"]["waves"]
    doc = {k.removeprefix("plant.waves."): _parse_default(t) for k, t in _doc_defaults()
           if k.startswith("plant.waves.")}  # fmt: skip
    assert set(doc) == set(w)
    for k, want in doc.items():
        if want is ...:  # required
            continue
        assert w[k] == want and type(w[k]) is type(want), (k, w[k], want)


def test_a_bad_current_direction_is_one_error():
    """direction fails: the bounds check of direction_max then has no direction (its fallback
    must not add an error when the bounds hold 0)."""
    cur = {"speed": 0.5, "direction": "x", "direction_min": -10.0, "direction_max": 0.5}
    line = bad("plant.current.direction", **{"plant.current": cur})
    assert "more error" not in line and "direction_max" not in line, line


# -- error lines in TOML's words: the helpers, against hand-written expectations -----------------------
@pytest.mark.parametrize(
    ("ann", "words"),
    [
        (list[float], "a list of numbers"),
        (Annotated[list[float], Field(min_length=2)], "a list of at least 2 numbers"),
        (S.PosVec6, "a list of 6 numbers > 0"),
        (Literal["a"], 'one of "a"'),
        (Literal["a", "b", "c"], 'one of "a", "b" or "c"'),
        (Literal[1, 2], "one of 1 or 2"),
        (list[Literal["a", "b"]], 'a list of each one of "a" or "b"'),
        (list[int], "a list of integers"),
        (list[str], "a list of strings"),
        (list[Path], "a list of paths (strings)"),
        (list[S.FaultConfig], "a list of tables"),
        (list[Any], "a list of values"),
        (Any, "a value"),
        (complex, "a value"),
        (Path, "a path (a string)"),
        (S.Scenario, "a table"),
        (S.PosFloat | None, "a number > 0"),
        (S.NonPosFloat | list[S.NonPosFloat] | None, "a number ≤ 0 or a list of numbers ≤ 0"),
        (int | str | float, "an integer, a string or a number"),
        (Annotated[float, Field(gt=0, le=1.5)], "a number > 0 and ≤ 1.5"),
        (Annotated[int, Field(ge=1, lt=10)], "an integer ≥ 1 and < 10"),
    ],
)  # fmt: skip
def test_describe_says_what_a_key_takes(ann, words):
    assert S._describe(ann) == words


def test_annotation_at_walks_the_schema_to_the_first_union_tag():
    at = S._annotation_at
    assert S._describe(at(S.Scenario, ("scenario", "duration"))) == "a number > 0 and ≤ 1e7"
    assert S._describe(at(S.Scenario, ("plant", "faults", 0, "at"))) == "a number ≥ 0 and ≤ 1e7"
    assert S._describe(at(S.Scenario, ("plant", "faults"))) == "a list of tables"
    assert at(S.Scenario, ("controller", "params", "k")) is Any  # dict[str, Any]
    # an untagged union's member tag: the union as a whole
    lower = at(S.Scenario, ("plant", "deadzone", "lower", "constrained-float"))
    assert S._describe(lower) == ("a number ≥ -1e6 and ≤ 0 or a list of numbers ≥ -1e6 and ≤ 0")
    # a tagged union (the sweep's distributions) is walked into the tagged member
    assert S._describe(at(S.SweepConfig, ("parameters", "a.b", "uniform", "uniform"))) == (
        "a list of 2 numbers"
    )
    fixed = at(S.SweepConfig, ("parameters", "a.b", "vector", "vector", 0, "fixed"))
    assert S._describe(fixed) == "a number"
    # off the schema
    assert at(S.Scenario, ("plant", "nope")) is None
    assert at(S.Scenario, ("plant", "faults", "x")) is None
    assert at(S.Scenario, ("plant", 0)) is None


def _err(kind, ctx=None, msg="m", loc=("scenario", "duration")):
    return {"type": kind, "msg": msg, "loc": loc, **({"ctx": ctx} if ctx is not None else {})}


@pytest.mark.parametrize(
    ("err", "model", "words"),
    [
        (_err("float_type"), S.Scenario, "expected a number > 0 and ≤ 1e7"),
        (_err("float_type"), None, "has the wrong type"),
        (_err("int_type", loc=("plant", "zzz")), S.Scenario, "has the wrong type"),
        (_err("finite_number"), None, "must be a finite number (not nan or ±inf)"),
        (_err("greater_than", {"gt": 0.5}), None, "must be greater than 0.5"),
        (_err("greater_than_equal", {"ge": 2.0}), None, "must be greater than or equal to 2"),
        (_err("less_than", {"lt": 3}), None, "must be less than 3"),
        (_err("less_than_equal", {"le": 1e-7}), None, "must be less than or equal to 1e-7"),
        (_err("literal_error", {"expected": "'x'"}), None, 'must be "x"'),
        (_err("literal_error", {"expected": "'x' or 'y'"}), None, 'must be one of "x" or "y"'),
        (_err("missing", loc=("reference",)), S.Scenario, "required table (not given)"),
        (_err("missing", loc=("reference",)), None, "required key (not given)"),
        (_err("missing"), S.Scenario, "required key (not given)"),
        (_err("extra_forbidden"), None, "unknown key"),
        (_err("too_short", {"min_length": 3, "actual_length": 1}), None, "needs 3 values, has 1"),
        (_err("too_long", {"max_length": 3, "actual_length": 4}), None,
         "needs at most 3 values, has 4"),
        (_err("string_pattern_mismatch", {"pattern": S._NAME_PATTERN}), None,
         "may contain only letters, digits, '_', '.' and '-'"),
        (_err("string_pattern_mismatch", {"pattern": "^a$"}), None, "must match the pattern ^a$"),
        (_err("string_too_long", {"max_length": 5}), None, "must have at most 5 characters"),
        (_err("value_error", msg="Value error, needs low < high"), None, "needs low < high"),
        (_err("assertion_error", msg="Assertion failed, x > 0"), None, "x > 0"),
        (_err("something_else", msg="Input should be odd"), None, "must be odd"),
    ],
)  # fmt: skip
def test_toml_message_of_each_error_kind(err, model, words):
    assert S._toml_message(err, model) == words


def test_toml_repr_basic_strings_are_double_quoted_for_a_shell_command():
    import datetime

    r = S.toml_repr
    assert r("x", True) == '"x"' and r('q"', True) == '"q\\""'
    assert r(["a", 1, [True]], True) == '["a", 1, [true]]' and r(("t", 2), True) == '["t", 2]'
    assert r({"a-b": "x", "c.d": 1, "e f": [2]}, True) == '{ a-b = "x", "c.d" = 1, "e f" = [2] }'
    assert r({}, True) == "{}" and r(1.5, True) == "1.5" and r(False, True) == "false"
    # the literal (non-basic) forms
    assert r("x") == "'x'" and r("a\nb") == '"a\\nb"' and r("é'") == '"é\'"'
    assert r(math.inf) == "inf" and r(-math.inf) == "-inf" and r(3) == "3"
    assert r(datetime.time(7, 32)) == "07:32:00" and r((1, 2)) == "[1, 2]"
    assert r({"k.x": None, "ok": "v"}) == "{ \"k.x\" = nothing, ok = 'v' }"
    assert r(object) == "<class 'object'>"


@pytest.mark.parametrize(
    ("msg", "words"),
    [
        ("Input should be a valid number, unable to parse string as a number", "expected a number"),
        ("Input should be a valid number", "expected a number"),
        ("Input should be a valid integer, got a number with a fractional part", "expected an integer"),
        ("Input should be a valid string", "expected a string"),
        ("Input should be a valid boolean, unable to interpret input", "expected true or false"),
        ("Input should be a valid tuple", "expected an array [...]"),
        ("Input should be a valid list", "expected an array [...]"),
        ("Input should be an array", "expected an array"),
        ("Input should be a valid dictionary or instance of Foo", "expected a table"),
        ("Input should be a valid dictionary", "expected a table"),
        ("Input should be a finite number", "must be a finite number (not nan or ±inf)"),
        ("Tuple should have at least 6 items after validation, not 2", "needs 6 values, has 2"),
        ("List should have at least 1 item after validation, not 0", "needs 1 values, has 0"),
        ("List should have at most 1 item after validation, not 3", "needs at most 1 values, has 3"),
        ("gain: Field required", "gain: required key (not given)"),
        ("Extra inputs are not permitted", "unknown key"),
        ("Input should be 'a' or 'b'", "must be 'a' or 'b'"),
    ],
)  # fmt: skip
def test_toml_words_replace_each_pydantic_phrase(msg, words):
    assert S.toml_words(msg) == words


def test_override_keys_are_the_keys_before_the_equals_sign():
    assert S._override_keys(None) == [] and S._override_keys([]) == []
    assert S._override_keys({" a.b ": 1, 3: 2}) == ["a.b", "3"]
    assert S._override_keys([" x.y = 3", "z"]) == ["x.y", "z"]


# -- warnings: the texts, which bound is named, the duration tolerance and which keys count ----------
def _quiet(**dotted):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ok(**dotted)


DZ_TAIL = ' bound(s) are ignored; set level = "dof" (per DOF) or "thruster" (per thruster)'


def test_deadzone_warning_names_the_bounds_given():
    head = 'f: plant.deadzone.level: not given, so it is "none" and the '
    for dz, given in [({"lower": -1.0}, "lower"), ({"upper": [1.0] * 6}, "upper"),
                      ({"lower": -1.0, "upper": 2.0}, "lower and upper")]:  # fmt: skip
        assert S.scenario_warnings(_quiet(**{"plant.deadzone": dz}), "f") == [
            head + given + DZ_TAIL
        ]
    chosen = _quiet(**{"plant.deadzone": {"level": "none", "lower": -1.0}})  # an explicit "none"
    assert S.scenario_warnings(chosen, "f") == []
    assert S.scenario_warnings(ok(), "f") == []


@pytest.mark.parametrize(
    "limit",
    [{"final_pose_error_max": [1] * 6}, {"z_settle_time_max": 1.0}, {"iae_max": [1] * 6},
     {"max_abs_thrust_max": 1.0}],
)  # fmt: skip
def test_each_numeric_limit_is_measured_for_its_duration(limit):
    scn = _quiet(expect={**limit, "duration": 2.0})  # scenario.duration = 1
    assert scn.expect.has_limits()
    assert S.scenario_warnings(scn, "f") == [
        "f: expect.duration: the [expect] limits were measured for 2 s but scenario.duration = "
        "1 s: they may not apply"
    ]
    assert list(scn.warnings) == S.scenario_warnings(scn, "<scenario>")


def test_duration_warning_tolerance_and_the_keys_that_count():
    status_only = _quiet(expect={"status": "ok", "duration": 2.0})
    assert not status_only.expect.has_limits() and S.scenario_warnings(status_only, "f") == []
    # the same duration up to a relative 1e-9 (binary rounding of a computed duration)
    near = ok(expect={"z_settle_time_max": 1.0, "duration": 1.0 + 1e-10})
    assert S.scenario_warnings(near, "f") == []
    off = _quiet(expect={"z_settle_time_max": 1.0, "duration": 1.0 + 1e-8})
    assert len(S.scenario_warnings(off, "f")) == 1
    scn = ok(expect={"z_settle_time_max": 1.0})
    warned = (
        "f: expect.duration: scenario.duration is overridden (1 s) but the [expect] limits were "
        "written for the file's duration: they may not apply (say expect.duration in the file, "
        "or set the limits alongside)"
    )
    for keys, warns in [
        (["scenario.duration"], True), (["scenario"], True), (["scenario.duration", "expected"], True),
        (["scenario.seed"], False), (["scenario.durations"], False),
        (["scenario.duration", "expect"], False), (["scenario.duration", "expect.iae_max"], False),
    ]:  # fmt: skip
        assert S.scenario_warnings(scn, "f", keys) == ([warned] if warns else []), keys


def test_a_table_given_where_a_value_goes_is_named_once():
    dz = {"level": "dof", "lower": {"a": 1}, "upper": 1.0}
    assert bad("lower", **{"plant.deadzone": dz}) == (
        "<scenario>: plant.deadzone.lower: expected a number ≥ -1e6 and ≤ 0 or a list of numbers "
        "≥ -1e6 and ≤ 0 (got a table)"
    )
    assert bad("seed", **{"scenario.seed": {"a": 1}}) == (
        "<scenario>: scenario.seed: expected an integer ≥ 0 and ≤ 2**63 - 1 (got a table)"
    )
    assert bad("iae", **{"expect.iae_max": [0, 0, 0, 0, 0, {"a": 1}]}) == (
        "<scenario>: expect.iae_max[5]: expected a number ≥ 0 and ≤ 1e12 (got a table)"
    )
    # not a type error: the table is not shown
    fault = [{"thruster": 0, "at": 0.0, "kind": {"x": 1}}]
    assert bad("kind", **{"plant.faults": fault}) == (
        '<scenario>: plant.faults[0].kind: must be one of "off", "stuck" or "efficiency"'
    )
    # a union member's tag in the location of a table input is dropped, and groups the union
    data = {"plant": {"deadzone": {"lower": {"a": 1}}}}
    for tag in ("DeadzoneConfig", "list[constrained-float]", "float"):
        loc = ("plant", "deadzone", "lower", tag)
        assert S._error_path(loc, data) == ("plant.deadzone.lower", ("plant", "deadzone", "lower"))
    assert S._error_path(("a", "b", "x"), {"a": {"b": {"x": 1}}}) == ("a.b.x", ("a", "b", "x", "#"))


def test_file_errors_and_whole_steps_are_one_line(tmp_path):
    assert bad("model", **{"vehicle.model": "x" * 5000}) == (
        "<scenario>: vehicle.model: model file cannot be read: File name too long"
    )
    assert bad("model", **{"vehicle.model": str(tmp_path / "nope.xml")}) == (
        f"<scenario>: vehicle.model: model file not found: {tmp_path / 'nope.xml'}"
    )
    assert bad("whole", **{"scenario.duration": 1.0005}) == (
        "<scenario>: scenario.duration: must be a whole number (≥ 1) of sim.timestep = 0.001 s "
        "(got 1.0005 s = 1000.5 steps)"
    )


def test_a_plugin_that_cannot_be_imported_is_an_input_error(monkeypatch):
    import uvdp_mj.control.controller as C

    def unloadable(name):
        raise ImportError("no module x")

    monkeypatch.setattr(C, "get_controller_class", unloadable)
    assert bad("cannot load") == (
        "<scenario>: controller.name: cannot load controller 'open_loop' "
        "(uvdp_mj.controllers.open_loop:OpenLoopController): ImportError: no module x"
    )


def test_a_list_element_error_beats_the_scalar_member_of_the_same_union():
    """upper = [1, 2, 'x'] fails both members of `number | list of numbers`: the list member's
    error is one level deeper (upper[2]) and is the one reported, with the element shown."""
    line = bad("upper", **{"plant.deadzone": {"level": "thruster", "upper": [1.0, 2.0, "x"]}})
    assert line.startswith("<scenario>: plant.deadzone.upper[2]: expected a number ≥ 0"), line
    assert line.endswith("(got 'x')"), line


def test_load_time_warnings_point_at_the_caller_of_load_scenario():
    """A load-time warning is attributed to the line that called load_scenario (a user's script,
    here this test), not to scenario.py."""
    repo = Path(__file__).resolve().parents[1]
    with pytest.warns(UserWarning, match="expect.duration") as rec:
        S.load_scenario(repo / "scenarios" / "paper_case.toml", ["scenario.duration=1"])
    assert [w.filename for w in rec] == [__file__]
