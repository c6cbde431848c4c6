"""uvdp_mj.config.overrides: one parser for ``--set`` and for a sweep's axes.

The same key and value given as ``uvdp run --set KEY=VALUE`` and as a sweep axis
(``parameters."KEY"``, whose drawn value ``load_scenario`` applies to the base, as a sweep's
worker does) give the same scenario, including list indices of two digits or more
(``plant.faults.10.at``); a bad key gives the same error line both ways.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from uvdp_mj.config.overrides import apply_overrides, dotted, key_parts
from uvdp_mj.config.scenario import load_scenario, load_sweep, scenario_to_dict
from uvdp_mj.core.errors import UvdpInputError

REXROV = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"
N_FAULTS = 12


def _base(tmp_path) -> Path:
    faults = "".join(
        f'[[plant.faults]]\nthruster = 0\nat = {i + 1}.0\nkind = "efficiency"\nvalue = 0.9\n'
        for i in range(N_FAULTS)
    )
    p = tmp_path / "base.toml"
    p.write_text(
        f'[scenario]\nname = "ov"\nduration = 20.0\n[vehicle]\nmodel = "{REXROV}"\n'
        "[reference]\nsetpoint = [0, 0, 1, 0, 0, 0]\n"
        '[controller]\nname = "pid"\n[output]\nrerun = false\nplots = false\n' + faults
    )
    return p


def _quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def _sweep(tmp_path, axes: dict[str, str], sets=None) -> dict:
    """The overrides of sample 0 of a sweep whose axes each choose one value."""
    _base(tmp_path)
    lines = "".join(f'"{k}" = {{ choice = [{v}] }}\n' for k, v in axes.items())
    p = tmp_path / "sweep.toml"
    p.write_text(f'base = "base.toml"\nsamples = 1\nseed = 3\n[parameters]\n{lines}')
    return load_sweep(p, sets).draw()[0]


CASES = {
    "two-digit index": {"plant.faults.10.at": "7.5"},
    "last of twelve": {"plant.faults.11.value": "0.25", "plant.faults.0.at": "0.5"},
    "table value": {"plant.current": "{ velocity = [0.1, 0, 0] }"},
}


@pytest.mark.parametrize("case", list(CASES))
def test_set_and_a_sweep_axis_give_the_same_scenario(tmp_path, case):
    axes = CASES[case]
    sample = _sweep(tmp_path, axes)
    sets = [f"{k}={v}" for k, v in axes.items()] + [f"scenario.seed={sample['scenario.seed']}"]
    base = tmp_path / "base.toml"
    by_set = _quiet(load_scenario, base, sets)
    by_axis = _quiet(load_scenario, base, sample)
    assert scenario_to_dict(by_set) == scenario_to_dict(by_axis)
    assert scenario_to_dict(by_set) != scenario_to_dict(_quiet(load_scenario, base))
    if case == "two-digit index":
        assert by_set.plant.faults[10].at == 7.5 and by_set.plant.faults[1].at == 2.0
    if case == "last of twelve":
        assert by_set.plant.faults[11].value == 0.25 and by_set.plant.faults[10].value == 0.9


def test_an_index_past_the_end_is_the_same_error_both_ways(tmp_path):
    base = _base(tmp_path)
    want = (
        f"{base}: --set plant.faults.12.at: plant.faults.12: index out of range (list has 12 items)"
    )
    with pytest.raises(UvdpInputError) as by_set:
        _quiet(load_scenario, base, ["plant.faults.12.at=1"])
    sample = _sweep(tmp_path, {"plant.faults.12.at": "1.0"})
    with pytest.raises(UvdpInputError) as by_axis:
        _quiet(load_scenario, base, sample)
    assert str(by_set.value) == str(by_axis.value) == want


def test_a_sweep_set_override_reaches_a_two_digit_index(tmp_path):
    sample = _sweep(tmp_path, {"plant.faults.10.at": "7.5"}, ["set.plant.faults.11.at=9.5"])
    assert sample["plant.faults.11.at"] == 9.5
    scn = _quiet(load_scenario, tmp_path / "base.toml", sample)
    assert (scn.plant.faults[10].at, scn.plant.faults[11].at) == (7.5, 9.5)


def test_key_parts_reads_quoted_segments():
    assert key_parts("a.b.c") == ["a", "b", "c"] and key_parts(" a . b ") == ["a", "b"]
    assert key_parts('parameters."vehicle.overrides.mass_scale"') == [
        "parameters", "vehicle.overrides.mass_scale"]  # fmt: skip
    assert key_parts("x.'lit.eral'.y") == ["x", "lit.eral", "y"]
    assert key_parts('a."q\\"uote"') == ["a", 'q"uote']
    assert key_parts("plant.faults.123.at") == ["plant", "faults", "123", "at"]
    for bad, words in (("a..b", "empty key segment"), ("a.", "empty key segment"),
                       (".a", "empty key segment"), ('a."b', "not a TOML key"),
                       ('a."b"c', "not a TOML key")):  # fmt: skip
        with pytest.raises(UvdpInputError, match=words):
            key_parts(bad)
    assert dotted(["parameters", "sim.timestep", "uniform"]) == 'parameters."sim.timestep".uniform'


def test_list_and_mapping_forms_are_one_parser():
    as_list = apply_overrides({"l": [0] * 11}, ["l.10=5", 'q."a.b"=1'])
    as_map = apply_overrides({"l": [0] * 11}, {"l.10": 5, 'q."a.b"': 1})
    assert as_list == as_map == {"l": [0] * 10 + [5], "q": {"a.b": 1}}
    flat = apply_overrides({}, ["set.scenario.duration=2", 'set."plant.x"=1'], flat=("set",))
    assert flat == {"set": {"scenario.duration": 2, "plant.x": 1}}
