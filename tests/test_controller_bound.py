"""``Controller.bound`` is applied again after tuned multipliers (control.controller.resolve).

PID on the RexROV at a 50 ms control period: the sampled-loop bound caps every DOF's rate
bandwidth K_d/m at b_max = 1/(h/0.25 + τ_rotor) = 5 1/s (linear thrusters: τ_rotor = 0;
controllers.common.max_rate_gain). The default preset keeps it; multiplying K_d by 5 (a point of
``uvdp tune``'s search space) would put the translations at 8.5 1/s: ``resolve(scale=…)`` slows
those loops back to the bound, by hand f = b_max·m/K_d and (K_p, K_i, K_d) → (f²K_p, f³K_i, f K_d).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uvdp_mj.control.controller import ControllerContext, get_controller_class
from uvdp_mj.physics.vehicle import describe, load_model

REXROV = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"
H = 0.05
B_MAX = 1.0 / (H / 0.25)  # 5 1/s


@pytest.fixture(scope="module")
def context():
    return ControllerContext(describe(load_model(REXROV)), H)


def test_multipliers_past_the_bound_are_bounded_again(context):
    pid = get_controller_class("pid")
    v = context.vehicle
    per = np.r_[np.ones(3), np.full(3, math.pi / 180.0)]  # gains per degree on the attitudes
    m = np.diag(np.asarray(v.M_RB) + np.asarray(v.M_A)) * per
    base = pid.resolve("default", {}, context)
    assert np.all(np.asarray(base["Kd"]) / m <= B_MAX * (1 + 1e-12))
    got = pid.resolve("default", {}, context, scale={"Kd_pos": 5.0})
    kd5 = np.asarray(base["Kd"]) * np.r_[np.full(3, 5.0), np.ones(3)]
    f = np.minimum(1.0, B_MAX * m / kd5)
    assert np.all(f[:3] < 0.7)  # the multiplier did push the translations past the bound
    np.testing.assert_allclose(got["Kd"], f * kd5, rtol=1e-12)
    np.testing.assert_allclose(got["Kp"], f**2 * np.asarray(base["Kp"]), rtol=1e-12)
    np.testing.assert_allclose(got["Ki"], f**3 * np.asarray(base["Ki"]), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(got["Kd"])[:3] / m[:3], B_MAX, rtol=1e-12)
