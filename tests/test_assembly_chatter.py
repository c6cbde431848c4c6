"""The chatter filter's time constant follows the control period (assembly._health_inputs).

T_c = max(CHATTER_TIME_CONSTANT, CHATTER_MIN_PERIODS · control_period) (metrics.health): with a
control period of 0.25 s on a 10 ms physics step T_c is 2.5 s, not the 1 s the physics step would
give. Checked on the built loop (its coefficient a = 1 − e^{−h/T_c}) and on a run: the low-passed
thrust's total variation equals a hand filter of the applied thrust at that T_c.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import metrics
from uvdp_mj.simulation import sim as simmod

H, CP = 0.01, 0.25


def _thrust_table(duration):
    """The open-loop thrust rows: a sine plus a sign flip per control period, and a slow cosine."""
    n = int(round(duration / CP))
    t = np.arange(n) * CP
    u = np.zeros((n, 8))
    u[:, 0] = 200.0 * np.sin(2 * math.pi * 0.3 * t) + 60.0 * (-1.0) ** np.arange(n)
    u[:, 5] = 120.0 * np.cos(2 * math.pi * 0.1 * t)
    return [[float(f"{ti:.6f}"), *r.tolist()] for ti, r in zip(t, u, strict=True)]


#: the RexROV on that table for 5 s (10 ms physics, 0.25 s control): make_scenario(**CHATTER)
CHATTER = {
    "scenario.name": "chatter_cp",
    "scenario.duration": 5.0,
    "scenario.seed": None,
    "sim.timestep": H,
    "sim.control_period": CP,
    "vehicle.initial_pose": None,
    "reference.setpoint": [0, 0, 0, 0, 0, 0],
    "controller": {"name": "open_loop", "params": {"thrust": _thrust_table(5.0)}},
    "output.decimation": 1,
}


def test_the_built_loop_filters_at_ten_control_periods():
    sim = simmod.build(make_scenario(**CHATTER))
    assert sim.health["chatter_time_constant"] == pytest.approx(10 * CP) == 2.5
    assert sim.loop.F[L.F_LP_ALPHA] == pytest.approx(1.0 - math.exp(-H / 2.5), rel=1e-12)


def test_chatter_index_of_a_slow_control_rate_equals_a_hand_filter():
    res = simmod.run(make_scenario(**CHATTER))
    u = np.asarray(res.thrust)[:-1]  # the applied thrust of each physics step (the last: final)
    assert u.shape[0] == res.n_steps == 500
    assert np.ptp(u[:25, 0]) == 0.0 and u[24, 0] != u[25, 0]  # held over a control period
    a = 1.0 - math.exp(-H / 2.5)
    x = np.zeros(u.shape[1])
    tv_lp = 0.0
    for row in u:
        d = a * (row - x)
        x = x + d
        tv_lp += np.abs(d).sum()
    assert res.health_inputs["chatter_time_constant"] == 2.5
    assert res.accum["thrust_tv_lowpass"] == pytest.approx(tv_lp, rel=1e-10)
    h = metrics.health(res, np.zeros(6), np.zeros(6))
    assert h["chatter_index"] == pytest.approx(res.accum["thrust_tv"] / tv_lp, rel=1e-10)
