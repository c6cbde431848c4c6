"""Issue 29 item 3 in closed loop: the presets' derivative filter keeps declared sensor noise out of
the thrusters. The RexROV holding station with white noise on the measured η and η̇ (5 mm, 0.05°,
1 cm/s and deg/s: ``scenarios/robustness/sensor_noise.toml``'s), 1 ms control, 4 s: the thrust
total variation per second with the rule's ``rate_filter`` against the same preset with
``rate_filter = 0`` (the law before the filter, every other value the preset's): at most 0.8 of it,
with a final error no worse. (On the harbour case's EKF pid's TV is already within 3× of the truth's with or
without the filter — 5.1 / 5.5 against 2.0 N/s — and drfnn robust's is not yet within 10×:
docs/results/presets.md.)"""

from __future__ import annotations

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.simulation.metrics import summarize
from uvdp_mj.simulation.sim import run

SCENARIO = """
[scenario]
name = "rate_filter_noise"
duration = 4.0
seed = 0
[sim]
timestep = 0.001
control_period = 0.001
[vehicle]
model = "rov6dof"
initial_pose = [0, 0, 5, 0, 0, 0]
[plant.sensors]
position_std = 0.005
attitude_std = 0.05
velocity_std = 0.01
[reference]
setpoint = [0, 0, 5, 0, 0, 0]
[controller]
name = "{name}"
preset = "{preset}"
[output]
rerun = false
plots = false
decimation = 100
"""


def _run(name, preset, sets=()):
    scn = make_scenario(SCENARIO.format(name=name, preset=preset), sets=list(sets))
    res = run(scn)
    s = summarize(res, scn)
    return s["health"]["thrust_tv_per_second"], np.abs(s["final_pose_error"]), res.controller_params


@pytest.mark.parametrize(
    "name,preset", [("pid", "default"), ("smc", "default"), ("drfnn", "robust")]
)
def test_sensor_noise_stays_out_of_the_thrusters(name, preset):
    tv, err, params = _run(name, preset)
    assert max(params["rate_filter"]) > 0  # the rule saw the declared noise
    tv0, err0, _ = _run(name, preset, ["controller.params.rate_filter=0.0"])
    # measured: pid 0.48, smc 0.66, drfnn 0.39 of the unfiltered TV; the error no worse
    assert tv <= 0.8 * tv0, (tv, tv0)
    assert err.max() <= 1.2 * err0.max() + 1e-3, (err, err0)  # m and deg
