"""The chatter filter's time constant follows the control period (assembly._health_inputs).

T_c = max(CHATTER_TIME_CONSTANT, CHATTER_MIN_PERIODS · control_period) (metrics.health): with a
control period of 0.25 s on a 10 ms physics step T_c is 2.5 s, not the 1 s the physics step would
give. Checked on the built loop (its coefficient a = 1 − e^{−h/T_c}) and on a run: the low-passed
thrust's total variation equals a hand filter of the applied thrust at that T_c.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import metrics
from uvdp_mj.simulation import sim as simmod

REXROV = Path(__file__).resolve().parents[1] / "models" / "rov6dof.xml"
H, CP = 0.01, 0.25


def _scenario(tmp_path, duration=5.0):
    n = int(round(duration / CP))
    t = np.arange(n) * CP
    u = np.zeros((n, 8))
    u[:, 0] = 200.0 * np.sin(2 * math.pi * 0.3 * t) + 60.0 * (-1.0) ** np.arange(n)
    u[:, 5] = 120.0 * np.cos(2 * math.pi * 0.1 * t)
    rows = ", ".join("[" + ", ".join([f"{ti:.6f}", *map(repr, r.tolist())]) + "]"
                     for ti, r in zip(t, u, strict=True))  # fmt: skip
    text = (
        f'[scenario]\nname = "chatter_cp"\nduration = {duration}\n'
        f"[sim]\ntimestep = {H}\ncontrol_period = {CP}\n"
        f'[vehicle]\nmodel = "{REXROV}"\n'
        "[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n"
        f'[controller]\nname = "open_loop"\n[controller.params]\nthrust = [{rows}]\n'
        "[output]\nrerun = false\nplots = false\ndecimation = 1\n"
    )
    p = tmp_path / "chatter_cp.toml"
    p.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_scenario(p)


def test_the_built_loop_filters_at_ten_control_periods(tmp_path):
    sim = simmod.build(_scenario(tmp_path))
    assert sim.health["chatter_time_constant"] == pytest.approx(10 * CP) == 2.5
    assert sim.loop.F[L.F_LP_ALPHA] == pytest.approx(1.0 - math.exp(-H / 2.5), rel=1e-12)


def test_chatter_index_of_a_slow_control_rate_equals_a_hand_filter(tmp_path):
    res = simmod.run(_scenario(tmp_path))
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
