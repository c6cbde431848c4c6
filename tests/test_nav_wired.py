"""Navigation wired into the closed loop (issue 21): [navigation] and [plant.seabed] in a scenario,
the truth observer bit for bit today's loop, the EKF in the loop on the RexROV case (its position
error against the raw USBL noise; pid on the estimate against pid on the truth), the measurement
tables and the recorded estimate in the run store, bad input (exit 2, nothing written) and a
diverging observer (exit 1). The compiled and the Python driver are compared once, every block at
once, in tests/test_loop.py."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from scipy.stats import chi2

from tests.conftest import REPO, assert_input_error, uvdp
from uvdp_mj.config.scenario import load_scenario, read_toml, validate_scenario
from uvdp_mj.simulation import sim
from uvdp_mj.simulation.result import ARRAYS

NAV = REPO / "scenarios" / "navigation"
REXROV = NAV / "rexrov_usbl_ekf.toml"
T_SETTLED = 10.0  # s: the statistics below are taken after the first 10 s


def _run(path, overrides=(), engine="auto", data=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = (
            validate_scenario(data, source=path)
            if data is not None
            else load_scenario(path, list(overrides))
        )
        return sim.execute(sim.build(scn), engine=engine)


def _same(a, b):
    return np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


#: the accumulators of loop.estimate_accumulate, present only with [navigation]
ESTIMATE_ACCUM = ("estimate_steps", "estimate_sse", "nees_sum", "nees_steps", "nees_not_finite")


def test_truth_observer_is_todays_loop_bit_for_bit():
    """[navigation] observer = "truth" with sensors (their tables recorded) leaves every array and
    accumulator of the run as without [navigation], [plant.sensors] noise included."""
    path = REPO / "scenarios" / "pid_station_keeping.toml"
    base = read_toml(path)
    base["scenario"]["duration"] = 3.0
    base["plant"]["sensors"] = {"position_std": 0.01, "attitude_std": 0.1, "velocity_std": 0.01}
    nav = json.loads(json.dumps(base))
    nav["plant"]["seabed"] = {"depth": 30.0}
    nav["navigation"] = {
        "observer": "truth",
        "sensors": [
            {"kind": "usbl", "rate": 1.0, "latency": 0.1},
            {"kind": "dvl", "rate": 5.0},
            {"kind": "imu", "rate": 100.0},
        ],
    }
    r0 = _run(path, data=base)
    r1 = _run(path, data=nav)
    assert r0.status == r1.status == "ok"
    for name in ARRAYS:
        assert _same(getattr(r0, name), getattr(r1, name)), name
    est = {k: r1.accum.pop(k) for k in ESTIMATE_ACCUM}  # the estimate's health: [navigation] only
    # the DVL's [plant.seabed] is also a contact plane: its clearance is measured (inf without)
    assert r0.accum.pop("min_seabed_clearance") == np.inf
    assert 0 < r1.accum.pop("min_seabed_clearance") < 30.0
    assert r0.accum == r1.accum
    assert est["estimate_sse"] == [0.0] * 6 and est["estimate_steps"] == 3000  # 3 s at 1 ms control
    assert est["nees_steps"] == 0  # truth has no NEES
    assert r0.eta_hat is None and r1.eta_hat is not None
    assert _same(r1.eta_hat, r1.eta) and _same(r1.nu_hat, r1.nu)  # truth: the true state
    assert np.all(r1.estimate_std == 0.0)
    assert [m.name for m in r1.measurements] == ["usbl", "dvl", "imu"]
    assert len(r1.measurements[0].t_valid) == 4  # t = 0, 1, 2, 3 s


@pytest.fixture(scope="module")
def rexrov():
    """The RexROV case on the EKF and the same run on the truth."""
    return _run(REXROV), _run(REXROV, ['navigation.observer="truth"'])


def _stats(r):
    m = r.t >= T_SETTLED
    e = r.e[m, :3]
    return {
        "rms": np.sqrt(np.mean(e**2, axis=0)),
        "iae": np.array(r.accum["iae"][:3]),
        "thrust_tv": r.accum["thrust_tv"],
    }


def test_ekf_position_error_is_at_most_half_the_raw_usbl_noise(rexrov):
    """RexROV at 100 m, USBL 0.5 % of slant range at 1 Hz (+ DVL 5 Hz, IMU, depth, AHRS): the
    EKF's position error RMS (after 10 s) ≤ ½ the raw USBL error RMS, per horizontal axis."""
    r, _ = rexrov
    assert r.status == "ok", r.status_reason
    usbl = next(m for m in r.measurements if m.kind == "usbl")
    rows = np.searchsorted(r.t, usbl.t_valid)
    assert np.allclose(r.t[rows], usbl.t_valid)
    raw = usbl.value - r.eta[rows, :3]  # the transponder is at the body origin
    raw_rms = np.sqrt(np.mean(raw**2, axis=0))
    # each fix's 1σ is 0.5 % of its slant range to the transceiver: Σ (raw/σ)² ~ χ²(3N), 99.9 %
    spec = next(s for s in read_toml(REXROV)["navigation"]["sensors"] if s["kind"] == "usbl")
    tx = np.asarray(spec.get("transceiver", [0.0, 0.0, 0.0]), float)
    sig = spec["noise"] * np.linalg.norm(r.eta[rows, :3] - tx, axis=1)
    q = float(np.sum((raw / sig[:, None]) ** 2))
    assert chi2.ppf(0.0005, raw.size) < q < chi2.ppf(0.9995, raw.size), (q, raw.size)
    m = r.t >= T_SETTLED
    est = np.sqrt(np.mean((r.eta_hat[m, :3] - r.eta[m, :3]) ** 2, axis=0))
    print(f"\nraw USBL RMS {raw_rms} m, EKF position error RMS {est} m")
    assert np.all(est[:2] <= 0.5 * raw_rms[:2]), (est, raw_rms)
    # measured (seed 0): raw 0.53, 0.47, 0.47 m; EKF 0.085, 0.046, 0.0016 m (bounds: 2×)
    assert np.all(est <= 2.0 * np.array([0.085, 0.046, 0.0016])), est
    assert np.all(np.isfinite(r.estimate_std[m])) and np.all(r.estimate_std[m] > 0)


def test_pid_on_the_ekf_estimate_against_pid_on_the_truth(rexrov):
    """Station keeping of pid default on the estimate vs on the truth (RMS, IAE, thrust TV):
    metrics on the truth in both; the estimate costs position accuracy and thruster activity."""
    r_ekf, r_truth = rexrov
    assert r_truth.status == "ok" and r_ekf.status == "ok"
    a, b = _stats(r_ekf), _stats(r_truth)
    print(f"\non the EKF: RMS {a['rms']} m, IAE {a['iae']} m·s, thrust TV {a['thrust_tv']:.4g} N")
    print(f"on truth:   RMS {b['rms']} m, IAE {b['iae']} m·s, thrust TV {b['thrust_tv']:.4g} N")
    # measured (seed 0): EKF RMS 0.10, 0.069, 0.0046 m, IAE 6.7, 3.9, 0.45, TV 6.96e4 N;
    # truth RMS 0.016, 0.014, 0.0042 m, IAE 0.85, 0.72, 0.47, TV 1.51e3 N
    assert np.all(a["rms"][:2] <= 0.2)
    assert np.all(b["rms"] <= 0.03)
    assert a["thrust_tv"] > b["thrust_tv"]  # the estimate's noise reaches the thrusters
    assert np.all(r_truth.nees == 0.0)


def test_the_run_store_keeps_the_estimate_and_the_measurement_tables(tmp_path):
    from uvdp_mj.simulation.store import load_measurements, load_timeseries

    out = tmp_path / "run"
    p = uvdp("run", REXROV, "--out", out, "--set", "scenario.duration=3.0", "--set", "expect={}")
    assert p.returncode == 0, p.stderr
    ts = load_timeseries(out)
    assert ts["eta_hat"].shape[1] == 6 and ts["nu_hat"].shape[1] == 6
    assert ts["estimate_std"].shape[1] == 12 and ts["nees"].ndim == 1
    meas = load_measurements(out)
    assert sorted(meas) == ["ahrs", "depth", "dvl", "imu", "usbl"]
    assert meas["imu"].value.shape == (301, 6) and meas["imu"].valid.all()
    u = meas["usbl"]
    assert np.allclose(u.t_avail - u.t_valid, 2 * 100.0 / 1500.0 + 0.1, atol=1e-3)
    summary = json.loads((out / "summary.json").read_text())
    assert "measurements/usbl.parquet" in summary["files"]["measurements"]
    assert load_measurements(tmp_path) == {}  # no [navigation]: no tables


@pytest.mark.parametrize(
    "old, new, needle",
    [
        ('kind = "usbl"', 'kind = "sonar"', "navigation.sensors[0].kind"),
        ("rate = 1.0 ", "rate = -1.0 ", "navigation.sensors[0].rate"),
        ("latency = 0.1 ", "latency = 60.0 ", "navigation.sensors[0].latency"),
        ("[plant.seabed]\ndepth = 130.0", "", "navigation.sensors[1].kind"),
        ('observer = "ekf"', 'observer = "mypkg.obs:Observer"', "navigation.observer"),
        ('observer = "ekf"', 'observer = "kalman"', "navigation.observer"),
    ],
    ids=["unknown-kind", "negative-rate", "latency-longer-than-run", "dvl-without-seabed",
         "plugin-observer", "unknown-observer"],
)  # fmt: skip
def test_bad_navigation_input_is_one_line_naming_the_key(tmp_path, old, new, needle):
    text = REXROV.read_text()
    if "seabed" in old:
        i = text.index("[plant.seabed]")
        text = text[:i] + text[text.index("[navigation]") :]
    else:
        assert old in text
        text = text.replace(old, new, 1)
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "run"
    err = assert_input_error(uvdp("run", f, "--out", out), needle)
    if "seabed" in old:
        assert "seabed" in err
    assert not out.exists()


def test_an_observer_that_returns_nan_is_a_divergence(tmp_path):
    """An EKF with g = NaN produces a non-finite estimate at its first IMU sample: exit 1, the
    status reason names the observer."""
    out = tmp_path / "run"
    p = uvdp("run", REXROV, "--out", out, "--set", "navigation.params.g=nan",
             "--set", "scenario.duration=2.0")  # fmt: skip
    assert p.returncode == 1, (p.stdout, p.stderr)
    assert "Traceback" not in p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged"
    assert "ekf observer" in json.dumps(summary)


@pytest.mark.parametrize("path", sorted(NAV.glob("*.toml")), ids=lambda p: p.stem)
def test_navigation_scenarios_meet_their_expectations(path):
    from uvdp_mj.simulation.metrics import summarize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(path)
        s = sim.build(scn)
        r = sim.execute(s)
    summary = summarize(r, scn)
    failed = [e for e in summary["expectations"] if not e["passed"]]
    assert not failed, failed
    tables = {m.name: m for m in r.measurements}
    if "dvl_lost" in path.stem:  # bottom lock at 50 m altitude, lost at 65 m
        dvl = tables["dvl"]
        assert dvl.valid[dvl.t_valid < 20.0, 0].all()
        assert not dvl.valid[dvl.t_valid > 35.0, 0].any()
    if "outliers" in path.stem:  # the χ² gate rejects every outlier, and only them
        u = tables["usbl"]
        rows = np.searchsorted(r.t, u.t_valid)
        err = np.linalg.norm(u.value - r.eta[rows, :3], axis=1)
        n_out = int(np.sum(err > 3.0))
        assert n_out >= 2 and (~u.valid[:, 0]).sum() >= 5  # outliers and an outage in this draw
        assert int(s.nav.diag()[0, 3]) == n_out
    if "outage" in path.stem:  # 30–35 s: no USBL fix delivered; every other one, at 1 Hz
        u = tables["usbl"]
        np.testing.assert_allclose(np.diff(u.t_valid), 1.0, atol=1e-9)
        inside = (u.t_valid >= 30.0 - 1e-9) & (u.t_valid < 35.0 - 1e-9)
        assert inside.sum() == 5 and not u.valid[inside].any()
        assert u.valid[~inside].all()
        assert int(s.nav.diag()[0, 3]) == 0  # nothing gated


def test_plant_sensors_noise_with_an_estimator_is_warned_of():
    with pytest.warns(UserWarning, match=r"plant\.sensors\.position_std: ignored with navigation"):
        load_scenario(REXROV, ["plant.sensors.position_std=0.1"])
