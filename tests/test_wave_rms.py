"""Wave runs report the RMS after the sea's start-up ramp as well as over the whole run (issue 24
item 7), accumulated at every physics step; checked against the RMS computed here from the
recorded error of an every-step record."""

from __future__ import annotations

import math

import numpy as np
from conftest import REPO

import uvdp_mj
from uvdp_mj.simulation.metrics import summarize

WAVES = REPO / "scenarios" / "waves" / "bluerov2_station_keeping_waves.toml"
SHORT = {
    "scenario.duration": 6.0,
    "plant.waves.ramp_time": 2.0,
    "output.decimation": 1,
    "expect": {},
}


def test_rms_after_the_ramp_is_the_rms_of_the_error_after_it():
    scn = uvdp_mj.load_scenario(WAVES, overrides=SHORT)
    res = uvdp_mj.run(scn)
    s = summarize(res, scn)
    after = np.asarray(s["rms_error_after_ramp"], float)
    whole = np.asarray(s["rms_error"], float)
    deg = np.r_[np.ones(3), np.full(3, 180.0 / math.pi)]
    e = np.asarray(res.e, float)  # every physics step (decimation 1): y_ref − η, rad
    keep = res.t >= 2.0 - 1e-12
    mine = np.sqrt(np.mean(e[keep] ** 2, axis=0)) * deg
    np.testing.assert_allclose(after, mine, rtol=1e-9, atol=1e-15)
    # the ramp holds the sea back: the two differ (a test that reads the same number twice fails)
    assert np.any(np.abs(after - whole) > 1e-3 * np.abs(whole))


def test_without_waves_there_is_no_rms_after_a_ramp():
    scn = uvdp_mj.load_scenario(
        REPO / "scenarios" / "pid_station_keeping.toml",
        overrides={"scenario.duration": 0.5, "expect": {}},
    )
    s = summarize(uvdp_mj.run(scn), scn)
    assert s["rms_error_after_ramp"] is None and s["rms_error"] is not None
