"""config.scenario.check_passive: the passive observer's load-time check, explicit (it used to build
the gains on a stand-in vehicle inside ``except Exception: pass``, so a malformed parameter went
through to the run).

The check's pose-measurement rule equals the gain rule itself (``navigation.observers.passive_gains``
on the real RexROV) for every combination of sensor kinds; a malformed ``[navigation.params]``
entry is one line naming its key at load, exit 2.
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import pytest

from uvdp_mj.config.scenario import check_passive, load_scenario, passive_pose_dofs
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.navigation.observers import passive_gains
from uvdp_mj.navigation.sensors import parse_sensors

REPO = Path(__file__).resolve().parents[1]
KINDS = {
    "usbl": {"kind": "usbl", "rate": 1.0},
    "gps": {"kind": "gps", "rate": 1.0},
    "depth": {"kind": "depth", "rate": 5.0},
    "ahrs": {"kind": "ahrs", "rate": 10.0},
    "dvl": {"kind": "dvl", "rate": 5.0},
    "imu": {"kind": "imu", "rate": 100.0},
}


@pytest.fixture(scope="module")
def rexrov():
    from uvdp_mj.physics.vehicle import describe, load_model

    return describe(load_model(REPO / "models" / "rov6dof.xml"))


def test_the_pose_rule_equals_the_gain_rule_for_every_set_of_kinds(rexrov):
    from uvdp_mj.navigation.sensors import Seabed

    seabed = Seabed(depth=50.0, slope=(0.0, 0.0))
    assert set(passive_pose_dofs()) < set(KINDS)
    for n in range(len(KINDS) + 1):
        for kinds in itertools.combinations(KINDS, n):
            specs = parse_sensors([KINDS[k] for k in kinds], duration=10.0, seabed=seabed)
            try:
                passive_gains(rexrov, specs, {})
                gains_ok = True
            except ValueError as exc:
                assert "passive needs a pose measurement" in str(exc)
                gains_ok = False
            try:
                check_passive(specs, {})
                check_ok = True
            except UvdpInputError as exc:
                assert "navigation.observer: passive needs a pose measurement of DOF" in str(exc)
                check_ok = False
            assert check_ok == gains_ok, kinds


def _load(tmp_path, params: str):
    p = tmp_path / "nav.toml"
    p.write_text(
        '[scenario]\nname = "nav"\nduration = 2.0\n'
        f'[vehicle]\nmodel = "{REPO / "models" / "rov6dof.xml"}"\n'
        "[reference]\nsetpoint = [0, 0, 1, 0, 0, 0]\n"
        '[controller]\nname = "pid"\n[output]\nrerun = false\nplots = false\n'
        '[navigation]\nobserver = "passive"\n'
        '[[navigation.sensors]]\nkind = "usbl"\nrate = 1.0\n'
        '[[navigation.sensors]]\nkind = "ahrs"\nrate = 10.0\n'
        f"[navigation.params]\n{params}"
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(p)


@pytest.mark.parametrize(
    ("params", "line"),
    [
        ("bandwidth_max = [0.1, 0.2]\n",
         "navigation.params.bandwidth_max: expected a number > 0 or 6 of them, one per DOF "
         "(got [0.1, 0.2])"),
        ("omega = [1, 1, 1, 1, 1, 0]\n",
         "navigation.params.omega: expected a number > 0 or 6 of them"),
        ('omega_velocity = "fast"\n', "navigation.params.omega_velocity: expected a number ≥ 0"),
        ("bias_time_constant = 0\n", "navigation.params.bias_time_constant: expected a number > 0"),
        ("max_step = -0.01\n", "navigation.params.max_step: expected a number > 0 (got -0.01)"),
    ],
)  # fmt: skip
def test_a_malformed_passive_parameter_is_one_line_naming_the_key(tmp_path, params, line):
    with pytest.raises(UvdpInputError) as info:
        _load(tmp_path, params)
    assert str(info.value).startswith(f"{tmp_path / 'nav.toml'}: {line}")
    assert "\n" not in str(info.value)


def test_well_formed_passive_parameters_load(tmp_path):
    scn = _load(tmp_path, "bandwidth_max = 0.5\nomega = [0.1, 0.1, 0.5, 1, 1, 1]\n"
                          "omega_velocity = 0\nmax_step = 0.005\n")  # fmt: skip
    assert scn.navigation.params["omega"] == [0.1, 0.1, 0.5, 1, 1, 1]
