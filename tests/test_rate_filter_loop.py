"""Issue 29 item 3 in closed loop: on the EKF the presets' derivative filter keeps the estimate's
noise out of the thrusters. A standard BlueROV2 in a Gauss–Markov current (0.3 ± 0.05 m/s), 10 ms
control at 0.5 ms physics, the harbour case's sensors (DVL, depth, AHRS, IMU, USBL), 8 s: the thrust
total variation per second on the EKF must stay within 10× the same preset's on the truth (issue 29
item 4's bar); ``rate_filter = 0`` (the law before the filter, every other value the preset's) is
measured alongside and exceeds it."""

from __future__ import annotations

import pytest

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.simulation.metrics import summarize
from uvdp_mj.simulation.sim import run

SCENARIO = """
[scenario]
name = "rate_filter_harbour"
duration = 8.0
seed = 1
[sim]
timestep = 0.0005
control_period = 0.01
[vehicle]
model = "bluerov2"
initial_pose = [15, 0, 9, 0, 0, 0]
[plant.current]
speed = 0.3
speed_std = 0.05
speed_time_constant = 5.0
direction = 90.0
direction_std = 10.0
direction_time_constant = 5.0
[plant.seabed]
depth = 10.0
[navigation]
observer = "{observer}"
[[navigation.sensors]]
kind = "dvl"
rate = 10.0
noise = [0.01, 0.001]
beam_angle = 22.5
[[navigation.sensors]]
kind = "depth"
rate = 10.0
noise = 0.005
[[navigation.sensors]]
kind = "ahrs"
rate = 50.0
noise = [0.1, 0.1, 0.5]
[[navigation.sensors]]
kind = "imu"
rate = 100.0
noise = [0.02, 0.02]
[[navigation.sensors]]
kind = "usbl"
rate = 1.0
noise = 0.01
latency = 0.1
transceiver = [15.0, -15.0, 1.0]
[reference]
setpoint = [15, 0, 9, 0, 0, 0]
prefilter = {{ zeta = 3.0, omega = 2.0 }}
[controller]
name = "{name}"
preset = "{preset}"
[output]
rerun = false
plots = false
decimation = 50
"""


def _tv(tmp_path, name, preset, observer, sets=()):
    path = tmp_path / f"{name}_{observer}.toml"
    path.write_text(SCENARIO.format(name=name, preset=preset, observer=observer))
    scn = load_scenario(path, list(sets))
    s = summarize(run(scn), scn)
    return s["health"]["thrust_tv_per_second"], s["controller_params"]


@pytest.mark.parametrize("name,preset", [("pid", "default"), ("drfnn", "robust")])
def test_estimate_noise_stays_out_of_the_thrusters(tmp_path, name, preset):
    truth, _ = _tv(tmp_path, name, preset, "truth")
    ekf, params = _tv(tmp_path, name, preset, "ekf")
    assert max(params["rate_filter"]) > 0  # the rule saw the estimate's declared noise
    unfiltered, _ = _tv(tmp_path, name, preset, "ekf", ["controller.params.rate_filter=0.0"])
    assert ekf <= 10.0 * truth, (ekf, truth, unfiltered)
    assert unfiltered > 10.0 * truth, (ekf, truth, unfiltered)  # the filter is what holds it
