"""Issue 30 items 1–4: station-keeping verdicts a DP engineer signs.

The loop's full-rate station-keeping accumulators (``loop.station_accumulate``) against an
independent computation on a full-rate record (decimation 1): the steady state's per-DOF RMS and
max, the watch circle's and heading band's percentiles (numpy, inverted CDF; the histogram's
upper edge lies within its 0.5 % resolution above), each fault's recovery (peak, time back inside
the pre-fault p95, RMS after); the estimate's health per sensor against the measurement table and
the sensors' own outlier flags; passive DOFs out of every verdict; the estimate's 3σ in the
tolerance; ``[expect]`` held to every controller of a compare (exit code 1 when only the second
misses it).
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import cli
from uvdp_mj.simulation import loop, metrics
from uvdp_mj.simulation.sim import run

ROOT = Path(__file__).resolve().parents[1]
HARBOUR = ROOT / "scenarios" / "bluerov2_standard" / "harbour_ekf.toml"


def _load(*sets):
    return make_scenario(
        HARBOUR, keep_expect=True, sets=["output.rerun=false", "output.plots=false", *sets]
    )


def _run(*sets):
    scn = _load(*sets)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = run(scn)
    return scn, res, metrics.summarize(res, scn)


def _errors(res):
    """e = y_d − η per recorded row (m, rad; attitude wrapped), the horizontal distance (m) and
    |e_ψ| (deg)."""
    e = np.asarray(res.setpoint, float) - np.asarray(res.eta, float)
    e[:, 3:] = metrics.wrap_rad(e[:, 3:])
    return e, np.hypot(e[:, 0], e[:, 1]), np.degrees(np.abs(e[:, 5]))


def _quantile(x, p):
    return float(np.quantile(x, p, method="inverted_cdf"))


def _within_resolution(got, exact):
    """The histogram's percentile: never below the exact one, at most one bin (0.5 %) above."""
    assert exact - 1e-12 <= got <= max(exact * loop.HIST_RATIO, loop.HIST_LO) + 1e-12, (got, exact)


@pytest.fixture(scope="module")
def station():
    """The harbour case on the truth, 6 s at 0.5 ms, every physics step recorded, the steady
    state over [1, 6] s, a thruster stuck at 8 N from 3 s."""
    return _run(
        "scenario.duration=6", "expect.duration=6", "navigation.observer=truth",
        "output.decimation=1", "output.steady_state_window=[1.0, 6.0]",
        'plant.faults=[{at = 3.0, thruster = "thruster_1", kind = "stuck", value = 8.0}]',
    )  # fmt: skip


def test_steady_state_equals_the_full_rate_record(station):
    """RMS, max, watch circle and heading band of summary.json equal numpy's on the full-rate
    record's rows inside the window (percentiles within the histogram's documented resolution)."""
    scn, res, s = station
    ss = s["steady_state"]
    t = np.asarray(res.t)
    inside = (t >= 1.0 - 1e-9) & (t <= 6.0 + 1e-9)
    e, d, hd = _errors(res)
    e, d, hd = e[inside], d[inside], hd[inside]
    assert ss["window"] == [1.0, 6.0] and ss["samples"] == int(inside.sum()) == 10001
    deg = np.r_[np.ones(3), np.full(3, 180 / math.pi)]
    np.testing.assert_allclose(ss["rms"], np.sqrt(np.mean(e**2, axis=0)) * deg, rtol=1e-9)
    np.testing.assert_allclose(ss["max"], np.max(np.abs(e), axis=0) * deg, rtol=1e-12)
    wc, hb = ss["watch_circle"], ss["heading_band"]
    assert wc["max"] == pytest.approx(d.max(), rel=1e-12)
    assert hb["max"] == pytest.approx(hd.max(), rel=1e-12)
    _within_resolution(wc["p50"], _quantile(d, 0.50))
    _within_resolution(wc["p95"], _quantile(d, 0.95))
    _within_resolution(hb["p95"], _quantile(hd, 0.95))
    assert 0 < wc["p50"] < wc["p95"] <= wc["max"]
    assert ss["passive_dofs"] == ["pitch"]  # the standard BlueROV2: rank-5 TAM


def test_the_histogram_quantile_against_numpy():
    """hist_quantile on random samples binned as the loop bins them (log bins of 0.5 %)."""
    rng = np.random.default_rng(3)
    x = np.abs(rng.standard_normal(20000)) * 0.05 + rng.uniform(0, 1e-4, 20000)
    nb = loop.HIST_BINS
    hist = np.zeros(nb)
    for v in x:
        hist[loop._hist_bin(v, loop.HIST_LO, math.log(loop.HIST_RATIO), nb)] += 1
    for p in (0.05, 0.5, 0.95, 0.999):
        got = loop.hist_quantile(hist, len(x), p, loop.HIST_LO, math.log(loop.HIST_RATIO), x.max())
        _within_resolution(got, _quantile(x, p))
    assert math.isnan(loop.hist_quantile(hist, 0, 0.5, loop.HIST_LO, 0.005, 1.0))


def test_fault_recovery_equals_the_full_rate_record(station):
    """faults[0].recovery: the pre-fault p95 from the window's steps before the fault, the peak
    horizontal error and the RMS after it, and the time back inside that p95 for good — each from
    the full-rate record."""
    scn, res, s = station
    (entry,) = s["faults"]
    # index: the thruster's in the model (FaultConfig.resolved)
    assert (entry["index"], entry["thruster"], entry["kind"], entry["at"]) == (
        0, "thruster_1", "stuck", 3.0
    )  # fmt: skip
    rec = entry["recovery"]
    t = np.asarray(res.t)
    e, d, _ = _errors(res)
    before = (t >= 1.0 - 1e-9) & (t < 3.0 - 1e-9)
    _within_resolution(rec["pre_fault_p95"], _quantile(d[before], 0.95))
    after = t >= 3.0 - 1e-9
    assert rec["peak_error"] == pytest.approx(d[after].max(), rel=1e-12)
    deg = np.r_[np.ones(3), np.full(3, 180 / math.pi)]
    np.testing.assert_allclose(rec["rms_after"], np.sqrt(np.mean(e[after] ** 2, 0)) * deg,
                               rtol=1e-9)  # fmt: skip
    out = np.flatnonzero(after & ~(d <= rec["pre_fault_p95"]))
    h = scn.sim.timestep
    if out.size == 0:
        assert rec["recovery_time"] == 0.0
    elif out[-1] == len(t) - 1 or t[-1] - t[out[-1] + 1] < metrics.MIN_DWELL:
        assert rec["recovery_time"] is None
    else:
        assert rec["recovery_time"] == pytest.approx(t[out[-1]] + h - 3.0, abs=1e-9)
    assert rec["peak_error"] > rec["pre_fault_p95"]  # the stuck thruster pushes it out
    from uvdp_mj.interfaces.output import build_summary

    assert build_summary(res, scn)["faults"][0]["recovery"] == rec  # summary.json carries it


def test_recovery_time_rule():
    """recovery_time from the last step outside the pre-fault p95: 0 if never out, (k + 1)·h − t_f
    after it, None when outside at the end, inside for less than 1 s, or on a diverged run."""
    res = SimpleNamespace(timestep=0.01, n_steps=1000, status="ok")  # T = 10 s

    def rec(last, status="ok", r95=0.1):
        f = {"onset_step": 300, "r95": r95, "peak": 0.5, "last_out": last, "steps": 701,
             "sse": [0.0] * 6}  # fmt: skip
        res.status = status
        return metrics.fault_recovery(res, {"faults": [f]}, 0)["recovery_time"]

    assert rec(-1) == 0.0
    assert rec(449) == pytest.approx(4.5 - 3.0)
    assert rec(1000) is None  # outside at the final step
    assert rec(905) is None  # back inside for 0.94 s < MIN_DWELL
    assert rec(449, status="diverged") is None
    assert rec(449, r95=math.nan) is None  # no steady-state step before the fault


def test_recovery_is_none_for_a_fault_in_the_transient_and_never_recovering():
    """A fault before the steady state starts has no watch circle of before: recovery_time None
    (the peak and RMS after are still measured)."""
    scn, res, s = _run(
        "scenario.duration=2", "expect.duration=2", "navigation.observer=truth",
        'plant.faults=[{at = 0.5, thruster = "thruster_2", kind = "stuck", value = 5.0}]',
    )  # fmt: skip
    rec = s["faults"][0]["recovery"]
    assert rec["pre_fault_p95"] is None and rec["recovery_time"] is None
    assert rec["peak_error"] > 0 and len(rec["rms_after"]) == 6


def test_window_key_is_checked():
    with pytest.raises(UvdpInputError, match="output.steady_state_window"):
        _load("output.steady_state_window=[5.0, 1.0]")
    with pytest.raises(UvdpInputError, match="output.steady_state_window: t1 = 500"):
        _load("output.steady_state_window=[5.0, 500.0]")


# -- the estimate's health per sensor -------------------------------------------------------------
def test_sensor_counts_equal_the_measurement_table_and_its_outliers():
    """health.estimate.sensors: rejected = the measurement table's gate == 0, and every USBL
    outlier (50 m, flagged by the sensor model itself) is among them; lost = the samples with no
    valid channel; a share above 10 % is warned of, in the observer's name."""
    scn, res, s = _run(
        "scenario.duration=20", "expect.duration=20",
        "navigation.sensors.4.outliers={probability = 0.3, magnitude = 50.0}",
        "navigation.sensors.4.rate=10.0",
        "navigation.sensors.0.dropout={probability = 0.2, burst = 2.0}",
    )  # fmt: skip
    sens = s["health"]["estimate"]["sensors"]
    tables = {m.name: m for m in res.measurements}
    assert set(sens) == set(tables) == {"dvl", "depth", "ahrs", "imu", "usbl"}
    for name, m in tables.items():
        gate = m.extra["gate"]
        v = sens[name]
        assert v["received"] == len(m.t_valid)
        assert v["rejected"] == int(np.count_nonzero(gate == 0))
        assert v["lost"] == int(np.count_nonzero(~np.asarray(m.valid).any(axis=1)))
        if name != "imu":
            assert v["used"] == int(np.count_nonzero(gate == 1))
    # the rejections are the outliers: a share ≈ their probability 0.3 (200 fixes: ± 3σ = 0.1),
    # each with an innovation of tens of metres, the fused fixes' below 1 m
    usbl = tables["usbl"]
    y = np.linalg.norm(usbl.extra["innovation"], axis=1)
    assert sens["usbl"]["received"] == 201
    assert 0.2 < sens["usbl"]["rejected_share"] < 0.4
    assert np.all(y[usbl.extra["gate"] == 0] > 10.0) and np.all(y[usbl.extra["gate"] == 1] < 1.0)
    assert sens["dvl"]["lost"] > 0  # the dropout
    warns = " ".join(metrics.health_warnings(s["health"]))
    assert "ekf observer" in warns and "usbl" in warns
    assert "usbl" in metrics.format_health(s["health"])


# -- verdicts --------------------------------------------------------------------------------------
def _fake(fe, passive=(), est=None, std=None):
    acc = {}
    if est is not None:
        acc = {"estimate_steps": 10, "estimate_sse": list(10 * np.asarray(est) ** 2),
               "nees_sum": 0.0, "nees_steps": 0, "nees_not_finite": 0}  # fmt: skip
    return SimpleNamespace(
        accum=acc, n_steps=1000, timestep=0.001, status="ok", measurements=None,
        estimate_std=None if std is None else np.asarray([std]),
        health_inputs={"vehicle_length": 1.0, "passive_dofs": list(passive), "observer": "ekf"},
    )  # fmt: skip


def test_passive_dof_and_the_estimates_three_sigma_in_the_tolerance():
    """within_tolerance leaves a passive DOF out and adds 3σ of the estimate (the larger of its
    error's RMS and the filter's own final σ); the DOFs outside are named with their numbers."""
    step = np.zeros(6)  # tolerance [0.01, 0.01, 0.01, 0.5, 0.5, 0.5]
    fe = np.array([0.0, 0.0, 0.0, 0.0, 5.0, 0.0])  # 5° of pitch
    assert metrics.health(_fake(fe), fe, step)["within_tolerance"] is False
    h = metrics.health(_fake(fe, passive=("pitch",)), fe, step)
    assert h["within_tolerance"] is True and h["passive_dofs"] == ["pitch"]
    # 3 cm of x on an estimate whose x error RMS is 1 cm: 0.01 + 3·0.01 = 0.04 m holds
    fe = np.array([0.03, 0, 0, 0, 0, 0])
    rms = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert metrics.health(_fake(fe), fe, step)["within_tolerance"] is False
    h = metrics.health(_fake(fe, est=rms), fe, step)
    assert h["within_tolerance"] is True
    assert h["tolerance"][0] == pytest.approx(0.04)
    # the filter's own σ (2 cm) when larger than the error's RMS: 0.01 + 0.06
    h = metrics.health(_fake(fe, est=rms, std=[0.02] + [0.0] * 11), fe, step)
    assert h["tolerance"][0] == pytest.approx(0.07)
    h = metrics.health(_fake(np.array([0.05, 0, 0, 0, 0, 0]), est=rms), np.array([0.05, 0, 0,
                       0, 0, 0]), step)  # fmt: skip
    assert h["within_tolerance"] is False and h["outside_tolerance"] == ["x 0.05 > 0.04 m"]


def test_a_passive_dofs_limit_is_reported_never_judged():
    expect = SimpleNamespace(status="ok", final_pose_error_max=[1.0] * 6, iae_max=None,
                             z_settle_time_max=None, max_abs_thrust_max=None)  # fmt: skip
    summary = {"run_status": "ok", "final_pose_error": [0, 0, 0, 0, 7.0, 0],
               "health": {"passive_dofs": ["pitch"]}}  # fmt: skip
    checks = metrics.check_expectations(summary, expect)
    pitch = next(c for c in checks if c["name"] == "final_pose_error.pitch")
    assert pitch["passed"] is False and pitch["passive"] is True
    assert metrics.failed_checks({"expectations": checks}) == []


def test_compare_holds_every_controller_to_the_expect(tmp_path, capsys):
    """An [expect] that only the second controller misses (its largest thrust, between pid's and
    smc's on the EKF): that row fails, compare.json says passed false for it (and overall), the
    exit code is 1; each row has its steady state and the estimate's health per sensor."""
    scn = HARBOUR.read_text().replace("max_abs_thrust_max = 51.5", "max_abs_thrust_max = 6.0")
    scn = scn.replace("duration = 120.0", "duration = 15.0")
    p = tmp_path / "harbour.toml"
    p.write_text(scn)
    out = tmp_path / "cmp"
    code = cli.main(["compare", str(p), "--controllers", "pid:default,smc:default", "--out",
                     str(out), "--no-rerun", "--no-plots"])  # fmt: skip
    text = capsys.readouterr().out
    data = json.loads((out / "compare.json").read_text())
    rows = {r["controller"]: r for r in data["rows"]}
    thrust = {c: r["max_abs_thrust"] for c, r in rows.items()}
    assert thrust["pid:default"] < 6.0 < thrust["smc:default"], thrust
    assert rows["pid:default"]["passed"] is True and rows["pid:default"]["status"] == "ok"
    assert rows["smc:default"]["passed"] is False
    assert rows["smc:default"]["status"] == "expectation_failed"
    assert rows["smc:default"]["failed"] == ["max_abs_thrust"]
    assert data["passed"] is False and code == 1
    assert data["ranked_on"] == "watch_circle.p95"
    for r in rows.values():
        assert r["steady_state"]["watch_circle"]["p95"] > 0
        assert set(r["estimate"]["sensors"]) == {"dvl", "depth", "ahrs", "imu", "usbl"}
    line = next(ln for ln in text.splitlines() if "smc:default" in ln and "FAIL" in ln)
    assert "expectation_failed" in line
    assert "WC p95 m" in text and "dvl used/rej/lost" in text


def test_holds_station_is_a_set_point_the_vehicle_starts_at():
    """Ranked on the watch circle: one set-point within 1.5 m and 15° of the start (the harbour,
    the suite's calm case 1.4 m off); a step (the paper case, 5.4 m) or waypoints on the IAE."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, holds in (("bluerov2_standard/harbour_ekf", True), ("paper_case", False),
                            ("suite/calm_station_keeping", True), ("suite/turn_180", False),
                            ("yaw_waypoints", False)):  # fmt: skip
            scn = load_scenario(ROOT / "scenarios" / f"{name}.toml")
            assert metrics.holds_station(scn) is holds, name


def test_a_station_keeping_cell_is_scored_on_its_watch_circle():
    """The leaderboard's cell score of a station-keeping cell: the geometric mean of its watch
    circle and heading band p95 over the anchor's (× the TV penalty); the IAE otherwise."""
    from uvdp_mj.studies import study

    def row(p95, hp95, iae, station=True):
        ss = {"samples": 10, "watch_circle": {"p95": p95}, "heading_band": {"p95": hp95}}
        return {"run_status": "ok", "holds_station": station, "steady_state": ss,
                "iae": [iae] * 6, "thrust_tv": 1.0}  # fmt: skip

    anchor = row(0.10, 2.0, 1.0)
    assert study.cell_score(row(0.05, 8.0, 100.0), anchor) == pytest.approx(math.sqrt(0.5 * 4))
    assert study.cell_score(row(0.05, 8.0, 3.0, station=False), anchor) == pytest.approx(3.0)
    tv = row(0.10, 2.0, 1.0) | {"thrust_tv": 20.0}  # 20× the anchor's TV: × 2
    assert study.cell_score(tv, anchor) == pytest.approx(2.0)


def test_sensor_health_of_a_sensor_without_a_sample():
    """A run that ends before a sensor's first sample (duration 0, or a slow sensor) has an empty
    measurement table: every count is 0 and the share is undefined (None), no exception."""
    from types import SimpleNamespace

    from uvdp_mj.simulation.metrics import sensor_health

    empty = SimpleNamespace(
        name="depth", kind="depth", t_valid=np.zeros(0), t_avail=np.zeros(0),
        valid=np.zeros(0, bool), extra={"gate": np.zeros(0, np.int8)},
    )  # fmt: skip
    for observer in ("truth", "ekf", "passive"):
        h = sensor_health([empty], observer, 0.0)["depth"]
        assert (h["received"], h["used"], h["rejected"], h["lost"]) == (0, 0, 0, 0)
        assert h["rejected_share"] is None
