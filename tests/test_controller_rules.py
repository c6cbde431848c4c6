"""controllers.common and the pid preset rule, checked by hand (rules the round-4b hand mutants
found unchecked, tools/mutate/results/round4b.md):

- the sampled-loop rate bound keeps the thrusters' lag: b_max = 1/(h/0.25 + τ_rotor) (BlueROV2's
  T200: ≈ 12.5 1/s at h = 1 ms, not the 250 1/s of linear thrusters);
- the pid default rule's integral times: T_i = 5 s in translation, 3.3 s in rotation (Ki = Kp/T_i
  where the rate bound does not slow the loop); zero gains on a DOF the thrusters do not act on
  (the standard BlueROV2's pitch).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from uvdp_mj.controllers.common import max_rate_gain, rotor_time_constant

from uvdp_mj.control.controller import ControllerContext, get_controller_class
from uvdp_mj.physics.vehicle import describe, load_model

MODELS = Path(__file__).resolve().parents[1] / "models"


def _vehicle(name):
    return describe(load_model(MODELS / name), str(MODELS / name))


def test_rate_bound_keeps_the_rotor_lag():
    v = _vehicle("bluerov2.xml")
    tau = rotor_time_constant(v)
    assert 0.05 < tau < 0.1  # the T200's ≈ 0.076 s
    assert max_rate_gain(v, 0.001) == pytest.approx(1.0 / (0.001 / 0.25 + tau), rel=1e-12)
    assert max_rate_gain(v, 0.001) < 15.0
    assert max_rate_gain(_vehicle("rov6dof.xml"), 0.05) == pytest.approx(5.0, rel=1e-12)


def test_pid_default_integral_times_and_passive_dofs():
    pid = get_controller_class("pid")
    rule = pid.get_preset("default").rule
    g = rule(ControllerContext(_vehicle("rov6dof.xml"), 0.001))
    np.testing.assert_allclose(np.divide(g["Ki"], g["Kp"]), [1 / 5.0] * 3 + [1 / 3.3] * 3,
                               rtol=1e-12)  # fmt: skip
    s = rule(ControllerContext(_vehicle("bluerov2.xml"), 0.001))
    assert s["Kp"][4] == s["Ki"][4] == s["Kd"][4] == 0.0  # pitch: passive on the standard BlueROV2
    assert all(s["Kp"][j] > 0 for j in (0, 1, 2, 3, 5))
