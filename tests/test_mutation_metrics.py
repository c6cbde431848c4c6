"""uvdp_mj.simulation.metrics against independent computations (mutation-testing gaps, issue 15).

Every expected value here is computed another way (brute force, closed form, or by hand from the
definitions in the module docstring), never by calling the function under test twice.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import Analytic, make_result

from uvdp_mj.simulation import metrics as M

DEG = 180.0 / math.pi


# -- helpers: clean, angles ------------------------------------------------------------------------
def test_clean_makes_plain_json_types():
    src = {
        1: (np.float64(1.5), np.int64(3), np.bool_(True), True, np.inf, -np.inf, np.nan),
        "a": np.array([[1.0, np.nan], [2.0, 3.0]]),
        "s": "text",
        "n": None,
        "f": np.float32(0.25),
    }
    out = M.clean(src)
    assert list(out) == ["1", "a", "s", "n", "f"]  # keys become strings
    v = out["1"]
    assert v == [1.5, 3, True, True, None, None, None]
    assert [type(x) for x in v[:4]] == [float, int, bool, bool]  # a bool stays a bool
    assert out["a"] == [[1.0, None], [2.0, 3.0]]
    assert out["s"] == "text" and out["n"] is None and out["f"] == 0.25
    assert type(out["f"]) is float
    assert M.clean(np.bool_(False)) is False and M.clean(7) == 7 and type(M.clean(7)) is int


@pytest.mark.parametrize(
    ("a", "expected"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),  # the interval is (−π, π]
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (-3 * math.pi + 0.1, -math.pi + 0.1),
        (math.radians(190), math.radians(-170)),
        (math.radians(-190), math.radians(170)),
        (math.radians(725), math.radians(5)),
    ],
)
def test_wrap_rad(a, expected):
    assert float(M.wrap_rad(np.float64(a))) == pytest.approx(expected, abs=1e-12)


def test_wrap_rad_range_and_whole_turns():
    a = np.random.default_rng(1).uniform(-50, 50, 1000)
    w = M.wrap_rad(a)
    assert np.all(w > -math.pi) and np.all(w <= math.pi)
    turns = (a - w) / (2 * math.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)


def test_to_deg_converts_only_the_angle_columns_of_a_copy():
    a = np.arange(12.0).reshape(2, 6)
    out = M.to_deg(a)
    np.testing.assert_array_equal(out[:, :3], a[:, :3])
    np.testing.assert_allclose(out[:, 3:], a[:, 3:] * DEG)
    np.testing.assert_array_equal(a, np.arange(12.0).reshape(2, 6))  # input untouched
    np.testing.assert_allclose(M.to_deg(np.ones(6)), [1, 1, 1, DEG, DEG, DEG])


def test_pose_diff_wraps_angles_then_converts():
    a = np.array([1.0, 2.0, 3.0, math.radians(179), math.radians(-179), math.radians(10)])
    b = np.array([0.5, -2.0, 3.5, math.radians(-179), math.radians(179), math.radians(350)])
    np.testing.assert_allclose(M.pose_diff(a, b), [0.5, 4.0, -0.5, -2.0, 2.0, 20.0], atol=1e-9)


def test_trapz_short_and_long():
    assert M._trapz(np.array([[1.0, 2.0]]), np.array([0.0])).tolist() == [0.0, 0.0]
    assert float(M._trapz(np.array([5.0]), np.array([0.0]))) == 0.0
    t = np.array([0.0, 1.0, 3.0])
    y = np.array([[0.0, 1.0], [2.0, 1.0], [2.0, 1.0]])
    np.testing.assert_allclose(M._trapz(y, t), [1.0 + 4.0, 3.0])


# -- settle_time vs brute force --------------------------------------------------------------------
def _settle_brute(t, err, band, dwell):
    out = []
    for j in range(err.shape[1]):
        res = None
        for i in range(len(t)):
            if all(abs(err[k, j]) <= band[j] for k in range(i, len(t))):  # NaN compares False
                res = float(t[i])
                break
        if res is not None and (res != t[0] and t[-1] - res < dwell):
            res = None
        out.append(res)
    return out


@pytest.mark.parametrize("seed", range(6))
def test_settle_time_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = 60
    t = np.cumsum(rng.uniform(0.05, 0.2, n))
    err = rng.normal(0.0, 1.0, (n, 6)) * np.exp(-np.linspace(0, 6, n))[:, None]
    err[rng.integers(0, n), rng.integers(0, 6)] = np.nan
    err[-1, 5] = 5.0  # outside at the last sample: never settled
    band = np.array([0.05, 0.1, 0.2, 0.5, 1.0, 0.1])
    assert M.settle_time(t, err, band, min_dwell=1.0) == _settle_brute(t, err, band, 1.0)


def test_settle_time_edges():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    band = np.full(2, 1.0)
    assert M.settle_time(t[:0], np.zeros((0, 2)), band) == [None, None]
    inside = np.zeros((4, 2))
    assert M.settle_time(t, inside, band) == [0.0, 0.0]  # never outside: t[0]
    e = np.array([[2.0, 2.0], [1.0, 2.0], [0.5, 1.0], [0.0, -1.0]])  # |e| = band is inside
    assert M.settle_time(t, e, band, min_dwell=1.0) == [1.0, 2.0]
    assert M.settle_time(t, e, band, min_dwell=1.5) == [1.0, None]  # 1 s of band < 1.5 s
    e[2, 0] = np.nan  # a non-finite error is outside
    assert M.settle_time(t, e, band, min_dwell=1.0) == [None, 2.0]  # col 0: out until t = 2 s


# -- metrics from the loop's accumulators -------------------------------------------------------------
def _with_accum(status="ok"):
    r = make_result(Analytic(duration=20.0))  # 0.01 s rows, h = 1 ms, 20 000 steps
    h, k_end = r.timestep, r.n_steps
    r.status = status
    r.accum = {
        "iae": [1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
        "ise": [4.0, 9.0, 16.0, 0.01, 0.04, 0.09],
        # last step outside the band: never, mid-run, just before the 1 s dwell, final, past it
        "settle_last_out": [-1, 4999, k_end - 1002, k_end - 1, k_end, 0],
        "z_last_out": [10, 20, 30, 40, 50, 60],
        "z_band": [0.05, 0.02, 0.05, 0.001, 0.001, 0.001],
    }
    return r, h, k_end


def test_full_rate_metrics_follow_their_definitions():
    r, h, k_end = _with_accum()
    T = k_end * h
    m = M.compute_metrics(r)
    assert m["motion_metrics"].startswith("full rate")
    np.testing.assert_allclose(m["iae"], [1, 2, 3, 0.1 * DEG, 0.2 * DEG, 0.3 * DEG], rtol=1e-12)
    rms = np.sqrt(np.array(r.accum["ise"]) / T) * np.r_[1, 1, 1, DEG, DEG, DEG]
    np.testing.assert_allclose(m["rms_error"], rms, rtol=1e-12)
    expected = [0.0, 5000 * h, (k_end - 1001) * h, None, None, 1 * h]
    for got, want in zip(m["settling_time"], expected, strict=True):
        assert (got is None) if want is None else got == pytest.approx(want, abs=1e-12)
    z = m["z_settle_time"]
    np.testing.assert_allclose(z["per_dof"], [(k + 1) * h for k in r.accum["z_last_out"]])
    assert z["max"] == pytest.approx(61 * h)
    np.testing.assert_allclose(
        z["tolerance"], [0.05, 0.02, 0.05, 0.001 * DEG, 0.001 * DEG, 0.001 * DEG]
    )


def test_settle_time_needs_a_full_second_of_band():
    r, h, k_end = _with_accum()
    r.accum["settle_last_out"] = [k_end - 1002, k_end - 1000, k_end - 999, -1, -1, -1]
    st = M.compute_metrics(r)["settling_time"]
    assert st[0] == pytest.approx((k_end - 1001) * h)  # 1.001 s in the band: settled
    assert st[1] is None and st[2] is None  # 0.999 s, 0.998 s: not
    assert st[3:] == [0.0, 0.0, 0.0]


def test_a_diverged_run_has_not_settled_and_one_unsettled_dof_clears_the_max():
    r, _, _ = _with_accum(status="diverged")
    m = M.compute_metrics(r)
    assert m["settling_time"] == [None] * 6
    assert m["z_settle_time"]["per_dof"] == [None] * 6 and m["z_settle_time"]["max"] is None
    r, _, k_end = _with_accum()
    r.accum["z_last_out"] = [1, 2, 3, 4, 5, k_end]
    z = M.compute_metrics(r)["z_settle_time"]
    assert z["per_dof"][5] is None and z["max"] is None


# -- metrics from the recorded samples ----------------------------------------------------------------
def test_recorded_band_for_a_zero_step_is_absolute():
    spec = Analytic(tau=1.0, duration=12.0, setpoint=(5.0, 0.0, 5.0, 0.1, 0.0, 0.1))
    r = make_result(spec)
    # DOF y has no step: it wobbles by 5 mm until t = 4 s, then 2 cm once at t = 6 s
    r.eta[:, 1] = np.where((r.t > 0) & (r.t < 4.0), 0.005, 0.0)  # η(0) = y_d: a zero step
    m = M.compute_metrics(r)
    assert m["settling_time"][1] == 0.0  # 5 mm < 1 cm band for a zero step
    r.eta[600, 1] = 0.02
    m = M.compute_metrics(r)
    assert m["settling_time"][1] == pytest.approx(r.t[601])
    r.eta[:, 4] = np.where(r.t < 2.0, 0.0, math.radians(0.2))
    assert M.compute_metrics(r)["settling_time"][4] is None  # 0.2° > 0.1° band, to the end
    # z band for a zero step: z_tolerance·1 (m or deg)
    np.testing.assert_allclose(
        M.compute_metrics(r, z_tolerance=0.05)["z_settle_time"]["tolerance"],
        0.05 * np.array([5.0, 1.0, 5.0, math.degrees(0.1), 1.0, math.degrees(0.1)]),
    )


def test_single_sample_result():
    r = make_result(Analytic(duration=0.0))
    assert len(r.t) == 1
    m = M.compute_metrics(r)
    e_deg = M.to_deg(r.e)[0]
    np.testing.assert_allclose(m["rms_error"], np.abs(e_deg))  # T = 0: RMS of the one sample
    np.testing.assert_allclose(m["iae"], 0.0)
    assert m["thrust_tv"] == 0.0 and m["tau_tv"] == 0.0 and m["thrust_energy"] == 0.0
    assert m["sim_time"] == 0.0 and m["n_samples"] == 1


def test_empty_result():
    r = make_result(Analytic(duration=1.0))
    r.truncate(0)
    r.n_steps, r.wall_time = 0, 0.0
    m = M.compute_metrics(r)
    assert m["final_pose_error"] == [None] * 6 and m["z_settle_time"]["max"] is None
    assert m["n_samples"] == 0 and m["sim_time"] == 0.0 and m["steps_per_second"] is None


def test_thrust_metrics_without_accumulators_skip_non_finite_and_compute_tau_tv():
    r = make_result(Analytic(duration=2.0))
    r.thrust[5, 2] = np.nan
    r.thrust[7, 1] = 1e5
    r.accum = {"max_abs_thrust": 9.0}  # incomplete: the recorded samples are used
    m = M.compute_metrics(r)
    assert m["thrust_source"] == "recorded" and m["max_abs_thrust"] == 1e5
    assert m["tau_tv"] == pytest.approx(np.abs(np.diff(r.tau_cmd, axis=0)).sum())
    r.thrust[:] = np.nan
    assert M.compute_metrics(r)["max_abs_thrust"] is None


def test_run_counters():
    r = make_result(Analytic(duration=2.0))
    r.wall_time, r.jit_time = 0.5, 1.25
    m = M.compute_metrics(r)
    assert m["n_steps"] == 2000 and m["n_samples"] == 201
    assert m["sim_time"] == pytest.approx(2.0) and m["wall_time"] == 0.5 and m["jit_time"] == 1.25
    assert m["steps_per_second"] == pytest.approx(4000.0)
    np.testing.assert_allclose(m["step"], np.abs(M.pose_diff(r.setpoint[-1], r.eta[0])))


def test_steps_per_cpu_second_and_none_without_cpu_time():
    r = make_result(Analytic(duration=2.0))  # 2000 physics steps
    r.wall_time, r.cpu_time = 0.5, 0.8
    m = M.compute_metrics(r)
    assert m["cpu_time"] == 0.8 and m["steps_per_cpu_second"] == pytest.approx(2500.0, rel=1e-12)
    r.cpu_time = 0.0  # not measured (a Result built by hand): no rate, no division by zero
    m = M.compute_metrics(r)
    assert m["cpu_time"] == 0.0 and m["steps_per_cpu_second"] is None


# -- expectations ------------------------------------------------------------------------------------
def _expect(**kw):
    base = dict(final_pose_error_max=None, iae_max=None, z_settle_time_max=None,
                max_abs_thrust_max=None, status="ok")  # fmt: skip
    base.update(kw)
    return SimpleNamespace(**base)


def _summary(**kw):
    s = {"status": "ok", "final_pose_error": [0.1, -0.2, 0.3, -1.0, 2.0, None],
         "iae": [1.0, 2.0, 3.0, 4.0, 5.0, float("nan")],
         "z_settle_time": {"max": 12.0}, "max_abs_thrust": 800.0}  # fmt: skip
    s.update(kw)
    return s


def test_limits_compare_absolute_values_inclusively_and_none_fails():
    exp = _expect(final_pose_error_max=[0.1, 0.2, 0.29, 1.0, 1.9, 10.0])
    by = {e["name"]: e for e in M.check_expectations(_summary(), exp)}
    assert by["status"]["passed"] is True
    passed = [
        by[f"final_pose_error.{d}"]["passed"] for d in ("x", "y", "z", "roll", "pitch", "yaw")
    ]
    assert passed == [True, True, False, True, False, False]  # |−0.2| ≤ 0.2; None fails
    assert by["final_pose_error.y"]["value"] == -0.2 and by["final_pose_error.y"]["limit"] == 0.2


def test_each_kind_of_limit():
    exp = _expect(iae_max=[1.0, 1.0, 5.0, 5.0, 5.0, 5.0], z_settle_time_max=12.0,
                  max_abs_thrust_max=799.0)  # fmt: skip
    out = M.check_expectations(_summary(), exp)
    by = {e["name"]: e["passed"] for e in out}
    assert [e["name"] for e in out][0] == "status"
    assert by["iae.x"] and not by["iae.y"] and by["iae.pitch"] and not by["iae.yaw"]  # NaN fails
    assert by["z_settle_time"] is True  # 12 ≤ 12
    assert by["max_abs_thrust"] is False
    s = _summary(z_settle_time={"max": None}, max_abs_thrust=None)
    by = {e["name"]: e["passed"] for e in M.check_expectations(s, exp)}
    assert by["z_settle_time"] is False and by["max_abs_thrust"] is False


def test_status_is_checked_and_expected_divergence_checks_nothing_else():
    exp = _expect(final_pose_error_max=[1e9] * 6)
    out = M.check_expectations(_summary(status="diverged"), exp)
    assert out[0] == {"name": "status", "value": "diverged", "limit": "ok", "passed": False}
    out = M.check_expectations(_summary(run_status="diverged", status="expectation_failed"),
                               _expect(status="diverged", iae_max=[0.0] * 6))  # fmt: skip
    assert out == [{"name": "status", "value": "diverged", "limit": "diverged", "passed": True}]


def test_failed_checks_lines():
    s = {"expectations": [
        {"name": "status", "value": "ok", "limit": "ok", "passed": True},
        {"name": "iae.x", "value": 123.456789, "limit": 100.0, "passed": False},
        {"name": "z_settle_time", "value": None, "limit": 5.0, "passed": False},
    ]}  # fmt: skip
    assert M.failed_checks(s) == ["FAILED iae.x: 123.5 (limit 100.0)",
                                  "FAILED z_settle_time: None (limit 5.0)"]  # fmt: skip
    assert M.failed_checks({}) == []


def test_summarize_status_and_table(scenario_file):
    from uvdp_mj.config.scenario import load_scenario

    scn = load_scenario(scenario_file())  # final_pose_error_max = 0.01 m / 0.1°
    r = make_result(Analytic(tau=2.0, duration=6.0))
    s = M.summarize(r, scn)
    assert s["run_status"] == "ok" and s["status"] == "expectation_failed" and s["passed"] is False
    assert s["dofs"] == ["x", "y", "z", "roll", "pitch", "yaw"] and s["units"] == M.UNITS
    table = M.format_table(s)
    lines = table.splitlines()
    assert lines[-1] == "status: expectation_failed  [FAIL]"
    x = lines[1].split()
    assert x[0] == "x" and float(x[1]) == pytest.approx(s["final_pose_error"][0], rel=1e-3)
    assert "FAILED final_pose_error.x" in table
    r.status, r.status_reason = "diverged", "state exploded"
    s = M.summarize(r, scn)
    assert s["status"] == "diverged" and s["passed"] is False
    assert M.format_table(s).splitlines()[-1] == "status: diverged (state exploded)  [FAIL]"
    r = make_result(Analytic(tau=2.0, duration=60.0))
    s = M.summarize(r, scn)
    assert s["status"] == "ok" and s["passed"] is True
    assert M.format_table(s).splitlines()[-1] == "status: ok"


def test_table_shows_dashes_for_missing_values():
    s = {"final_pose_error": [None] * 6, "settling_time": [None] * 6, "iae": [None] * 6,
         "rms_error": [None] * 6, "z_settle_time": {"per_dof": [None] * 6, "max": None},
         "status": "ok", "n_steps": 0}  # fmt: skip
    lines = M.format_table(s).splitlines()
    assert lines[1].split() == ["x", "—", "m", "—", "—", "—", "m·s", "—", "m", "—", "m", "—", "m"]
    assert lines[4].split() == ["roll", "—", "deg", "—", "—", "—", "deg·s", "—", "deg", "—",
                                "deg", "—", "deg"]  # fmt: skip
    assert "max |u| — N" in lines[8] and "(— steps/s)" in lines[8]


# -- edges found by the mutation run -------------------------------------------------------------------
def _rms_trapz(e_deg, t):
    """sqrt(∫ e² dt / T) by the trapezoid rule, written out (T = t[-1] − t[0])."""
    dt = np.diff(t)
    integral = np.sum(0.5 * (e_deg[1:] ** 2 + e_deg[:-1] ** 2) * dt[:, None], axis=0)
    return np.sqrt(integral / (t[-1] - t[0]))


@pytest.mark.parametrize("n_rows", [2, 3, 40])
def test_recorded_rms_is_the_trapezoid_over_the_recorded_span(n_rows):
    r = make_result(Analytic(duration=30.0))
    r.truncate(n_rows)
    r.t[:] = 5.0 + np.cumsum(np.r_[0.0, np.linspace(0.2, 0.01, n_rows - 1)])  # uneven, from 5 s
    m = M.compute_metrics(r)
    np.testing.assert_allclose(m["rms_error"], _rms_trapz(M.to_deg(r.e), r.t), rtol=1e-12)
    tv_u = np.abs(np.diff(r.thrust, axis=0)).sum()
    tv_tau = np.abs(np.diff(r.tau_cmd, axis=0)).sum()
    assert tv_u > 0 and tv_tau > 0
    assert m["thrust_tv"] == pytest.approx(tv_u, rel=1e-12)
    assert m["tau_tv"] == pytest.approx(tv_tau, rel=1e-12)
    energy = np.sum(
        0.5 * (np.sum(r.thrust[1:] ** 2, 1) + np.sum(r.thrust[:-1] ** 2, 1)) * np.diff(r.t)
    )
    assert m["thrust_energy"] == pytest.approx(energy, rel=1e-12)


def test_recorded_rms_of_a_short_run():
    r = make_result(Analytic(duration=0.5))  # T < 1 s still integrates
    m = M.compute_metrics(r)
    np.testing.assert_allclose(m["rms_error"], _rms_trapz(M.to_deg(r.e), r.t), rtol=1e-12)


def test_full_rate_rms_of_a_short_run_and_of_no_step():
    r, h, _ = _with_accum()
    r.n_steps = 500  # T = 0.5 s
    m = M.compute_metrics(r)
    np.testing.assert_allclose(
        m["rms_error"][:3], np.sqrt(np.array([4.0, 9.0, 16.0]) / 0.5), rtol=1e-12
    )
    r.n_steps = 0  # no step taken: T = 0
    m = M.compute_metrics(r)
    assert np.asarray(m["rms_error"]).shape == (6,)
    np.testing.assert_array_equal(m["rms_error"], np.zeros(6))


def test_settled_with_exactly_one_second_of_band():
    """h = 0.5 s (exact in binary): the band held from t = 4 s to T = 5 s is exactly 1 s: settled."""
    r, _, _ = _with_accum()
    r.timestep, r.n_steps = 0.5, 10
    r.accum["settle_last_out"] = [7, 8, -1, -1, -1, -1]
    st = M.compute_metrics(r)["settling_time"]
    assert st[0] == 4.0 and st[1] is None


def test_zero_step_bands_of_every_dof():
    spec = Analytic(tau=1.0, duration=12.0, setpoint=(0.0,) * 6)
    band = np.array([0.01, 0.01, 0.01, math.radians(0.1), math.radians(0.1), math.radians(0.1)])
    r = make_result(spec)
    r.eta[:] = 0.0
    r.eta[1:] = 0.6 * band  # inside every band (1 cm, 0.1°) after t = 0
    assert M.compute_metrics(r)["settling_time"] == [0.0] * 6
    r.eta[1:] = 1.5 * band  # outside every band to the end
    assert M.compute_metrics(r)["settling_time"] == [None] * 6


def test_small_nonzero_steps_use_their_own_band_and_z_scale():
    spec = Analytic(tau=1.0, duration=12.0, setpoint=(0.2, 0.5, 0.0, 0.0, 0.0, 0.0))
    r = make_result(spec)
    r.eta[:, 2:] = 0.0
    r.eta[:, 0] = np.where(r.t < 0.05, 0.0, 0.2 - 0.006)  # 6 mm off a 0.2 m step: > 2 % = 4 mm
    r.eta[:, 1] = np.where(r.t < 0.05, 0.0, 0.5 - 0.006)  # 6 mm off a 0.5 m step: < 2 % = 1 cm
    m = M.compute_metrics(r)
    assert m["settling_time"][0] is None and m["settling_time"][1] == pytest.approx(0.05)
    # default z_tolerance 0.01 of each step (1 m or 1° for a zero step)
    np.testing.assert_allclose(
        m["z_settle_time"]["tolerance"], [0.002, 0.005, 0.01, 0.01, 0.01, 0.01]
    )


def test_final_error_and_step_use_the_final_setpoint():
    r = make_result(Analytic(duration=10.0))
    half = len(r.t) // 2
    r.setpoint[half:, 0] = 8.0  # a new set-point for x at t = 5 s
    m = M.compute_metrics(r)
    assert m["final_pose_error"][0] == pytest.approx(8.0 - r.eta[-1, 0])
    assert m["step"][0] == pytest.approx(8.0 - r.eta[0, 0])


def test_empty_result_has_zero_thrust_figures():
    r = make_result(Analytic(duration=1.0))
    r.truncate(0)
    m = M.compute_metrics(r)
    assert m["thrust_energy"] == 0.0 and m["thrust_tv"] == 0.0 and m["tau_tv"] == 0.0


def test_summary_names_come_from_the_result_or_the_scenario(scenario_file):
    from uvdp_mj.config.scenario import load_scenario

    scn = load_scenario(scenario_file())
    r = make_result(Analytic(duration=2.0))
    r.scenario, r.controller = "renamed", "other_controller"
    s = M.summarize(r, scn)
    assert (s["scenario"], s["controller"]) == ("renamed", "other_controller")
    r.scenario, r.controller = "", ""
    s = M.summarize(r, scn)
    assert (s["scenario"], s["controller"]) == ("unit_case", "dummy")


def test_table_without_a_passed_key_is_not_a_failure():
    s = {"final_pose_error": [0.0] * 6, "settling_time": [1.0] * 6, "iae": [0.0] * 6,
         "rms_error": [0.0] * 6, "z_settle_time": {"per_dof": [1.0] * 6, "max": 1.0},
         "status": "ok"}  # fmt: skip
    assert M.format_table(s).splitlines()[-1] == "status: ok"
