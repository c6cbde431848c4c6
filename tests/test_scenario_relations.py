"""The relations between keys at their boundaries (config.relations.RELATIONS, checked at load).

Each rule is tried at its limit and at 1 ± ε of it, so a rule moved by a few per cent is caught:
``sim.control_period ≤ scenario.duration`` (ε = 1e-5: one 10 µs step past a 1 s run) and
``plant.waves.tp ≥ 20·sim.timestep`` (ε = 1e-6 below and 5 % below). The key reference resolves
list indices of any width (``plant.faults[12]`` is ``plant.faults[i]``).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from _factory import make_scenario

from uvdp_mj.config import keyref
from uvdp_mj.core.errors import UvdpInputError

REXROV = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"


def _load(tmp_path, *sets):
    """The factory's minimal RexROV case (1 s) with the ``--set`` strings applied."""
    return make_scenario(sets=sets)


def test_control_period_equal_to_the_duration_is_accepted(tmp_path):
    scn = _load(tmp_path, "sim.timestep=1e-5", "sim.control_period=1.0")
    assert scn.sim.control_period == 1.0


def test_control_period_one_step_past_the_duration_is_refused(tmp_path):
    with pytest.raises(UvdpInputError, match=r"sim\.control_period: 1\.00001 s is longer than"):
        _load(tmp_path, "sim.timestep=1e-5", "sim.control_period=1.00001")


@pytest.mark.parametrize("tp", [2.0, 2.0 * (1 + 1e-6)])
def test_wave_period_at_twenty_steps_is_accepted(tmp_path, tp):
    scn = _load(tmp_path, "sim.timestep=0.1", "sim.control_period=0.1",
                f"plant.waves={{ hs = 0.5, tp = {tp!r} }}")  # fmt: skip
    assert scn.plant.waves.tp == tp


@pytest.mark.parametrize("tp", [2.0 * (1 - 1e-6), 1.9])
def test_wave_period_below_twenty_steps_is_refused(tmp_path, tp):
    with pytest.raises(UvdpInputError, match=r"plant\.waves\.tp: .* too short for sim\.timestep"):
        _load(tmp_path, "sim.timestep=0.1", "sim.control_period=0.1",
              f"plant.waves={{ hs = 0.5, tp = {tp!r} }}")  # fmt: skip


@pytest.mark.parametrize("index", ["0", "7", "12", "123"])
def test_key_reference_resolves_indices_of_any_width(index):
    rows = keyref.select(f"plant.faults[{index}]")
    assert rows and [r.key for r in rows] == [r.key for r in keyref.select("plant.faults[i]")]
    assert keyref.select(f"plant.faults[{index}].at")[0].key == "plant.faults[i].at"
    assert keyref.suggest(f"plant.faults[{index}].thrustr") == "plant.faults[i].thruster"
    assert keyref.select(f"plant.faults.{index}.at")[0].key == "plant.faults[i].at"  # --set form
