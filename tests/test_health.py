"""Issue 20 item 3: runs that say when they are unhealthy (``summary["health"]``).

The loop's full-rate health accumulators against independent computations: the chatter index of
a synthetic thrust (a sine plus a ±A square wave at the control rate) filtered by hand, the
saturation share of a hand-made thrust schedule (exact step counts, faults and a T200's asymmetric
limits), the pre-filter's settling time against a root of its closed-form step response, the
within-tolerance rule, and real runs: smooth runs are not flagged, the paper case's crisp
compensator is. Both engines match the hand computations; compare, suite and run show the health.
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
from scipy.optimize import brentq

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.interfaces import cli
from uvdp_mj.simulation import metrics
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.studies import study

ROOT = Path(__file__).resolve().parents[1]
REXROV = ROOT / "models" / "rov6dof.xml"
BLUEROV = ROOT / "models" / "bluerov2_heavy.xml"
H = 0.001


def _scenario(tmp_path, body: str, name="h", model=REXROV, sets=()):
    text = f'[scenario]\nname = "{name}"\n{body}\n[vehicle]\nmodel = "{model}"\n'
    return make_scenario(text, keep_expect=True, sets=sets)


def _thrust_table(u: np.ndarray, h: float = H) -> str:
    """open_loop thrust rows [t, u_1 … u_n], one per step (each held for one step)."""
    rows = ", ".join(
        "[" + ", ".join([f"{k * h:.6f}", *(repr(float(v)) for v in row)]) + "]"
        for k, row in enumerate(u)
    )
    return f"thrust = [{rows}]"


def _open_loop(tmp_path, u, *, prefilter="{ zeta = 3.0, omega = 2.0 }", extra="", model=REXROV,
               name="h", h=H):  # fmt: skip
    n_steps = u.shape[0]
    body = (
        f"duration = {n_steps * h:.6f}\n[sim]\ntimestep = {h}\ncontrol_period = {h}\n"
        f"[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\nprefilter = {prefilter}\n{extra}\n"
        f'[controller]\nname = "open_loop"\n[controller.params]\n{_thrust_table(u, h)}\n'
        "[output]\nrerun = false\nplots = false\ndecimation = 1\n"
    )
    return _scenario(tmp_path, body, name=name, model=model)


# -- chatter -------------------------------------------------------------------------------------
def _chatter_by_hand(u: np.ndarray, h: float, tc: float) -> tuple[float, float]:
    """TV of u and of its first-order low-pass x_k = x_{k−1} + a(u_k − x_{k−1}), from rest."""
    a = 1.0 - math.exp(-h / tc)
    prev = np.zeros(u.shape[1])
    x = np.zeros(u.shape[1])
    tv = tv_lp = 0.0
    for row in u:
        tv += np.abs(row - prev).sum()
        prev = row
        dx = a * (row - x)
        x = x + dx
        tv_lp += np.abs(dx).sum()
    return tv, tv_lp


def _synthetic(n_steps: int, chatter_amp: float) -> np.ndarray:
    """8 thrusters: a 0.2 Hz sine of 300 N on thruster 0 plus a ±A square wave at the control
    rate, a slower sine on thruster 3; the rest idle."""
    t = np.arange(n_steps) * H
    u = np.zeros((n_steps, 8))
    u[:, 0] = 300.0 * np.sin(2 * math.pi * 0.2 * t) + chatter_amp * (-1.0) ** np.arange(n_steps)
    u[:, 3] = 150.0 * np.sin(2 * math.pi * 0.05 * t)
    return u


@pytest.mark.parametrize("amp", [0.0, 20.0], ids=["smooth", "square_wave"])
def test_chatter_index_equals_a_hand_filtered_synthetic_thrust(tmp_path, amp):
    u = _synthetic(3000, amp)
    scn = _open_loop(tmp_path, u)
    res = simmod.run(scn)
    np.testing.assert_allclose(res.thrust[:-1], u, rtol=0, atol=1e-12)  # the schedule, applied
    tc = res.health_inputs["chatter_time_constant"]
    assert tc == metrics.CHATTER_TIME_CONSTANT
    tv, tv_lp = _chatter_by_hand(u, H, tc)
    assert res.accum["thrust_tv"] == pytest.approx(tv, rel=1e-12)
    assert res.accum["thrust_tv_lowpass"] == pytest.approx(tv_lp, rel=1e-10)
    h = metrics.health(res, np.zeros(6), np.zeros(6))
    assert h["chatter_index"] == pytest.approx(tv / tv_lp, rel=1e-10)
    assert h["thrust_tv_per_second"] == pytest.approx(tv / 3.0, rel=1e-12)
    if amp == 0.0:
        # a thrust below 1/T_c passes the filter (gain 0.62 at 0.2 Hz; in a 3 s window the
        # filtered copy also lags T_c behind at the end): a small index, not chatter
        assert 1.0 <= h["chatter_index"] < 3.0 and not h["chatter"]
    else:
        # the square wave: TV ≈ 2A per step against ≈ a·A per step for the filtered copy
        assert h["chatter_index"] > 5 * metrics.CHATTER_THRESHOLD and h["chatter"]  # 268
    # the Python engine against the same hand filter
    py = simmod.run(scn, engine="python")
    assert py.accum["thrust_tv"] == pytest.approx(tv, rel=1e-12)
    assert py.accum["thrust_tv_lowpass"] == pytest.approx(tv_lp, rel=1e-10)


def test_chatter_time_constant_rule():
    assert metrics.chatter_time_constant(0.001) == metrics.CHATTER_TIME_CONSTANT == 1.0
    # a slow control rate: at least CHATTER_MIN_PERIODS control periods
    assert metrics.chatter_time_constant(0.5) == pytest.approx(5.0)


# -- saturation ----------------------------------------------------------------------------------
def _settle_by_root(zeta: float, omega: float) -> float:
    """The 2 % settling time of an overdamped/critical eq. 6 step response (monotone): a root."""
    if zeta == 1.0:
        err = lambda t: (1 + omega * t) * math.exp(-omega * t) - 0.02  # noqa: E731
    else:
        r = omega * math.sqrt(zeta * zeta - 1.0)
        s1, s2 = -zeta * omega + r, -zeta * omega - r
        err = lambda t: (s2 * math.exp(s1 * t) - s1 * math.exp(s2 * t)) / (s2 - s1) - 0.02  # noqa: E731
    return brentq(err, 1e-9, 100.0 / omega, xtol=1e-12)


@pytest.mark.parametrize("zeta, omega", [(3.0, 2.0), (1.0, 20.0), (1.5, 0.5)])
def test_prefilter_settle_time_equals_the_closed_form_root(zeta, omega):
    got = metrics.prefilter_settle_time(zeta, omega)
    assert got == pytest.approx(_settle_by_root(zeta, omega), rel=1e-3)


def test_prefilter_settle_time_underdamped_last_exit():
    """ξ = 0.3: the error's last exit from the 2 % band, checked on a fine grid independently."""
    z, w = 0.3, 1.0
    wd = w * math.sqrt(1 - z * z)
    t = np.linspace(0, 60, 600001)
    e = np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    expected = t[np.flatnonzero(np.abs(e) > 0.02)[-1]]
    assert metrics.prefilter_settle_time(z, w) == pytest.approx(expected, abs=2e-3)


def test_saturation_share_of_a_hand_made_schedule(tmp_path):
    """Thruster 0 is asked 2500 N (its limit: 2000 N) during 1.0–1.5 s, 100 N otherwise; thruster
    1 is stuck at its +2000 N limit and thruster 2 off while asked 3000 N: neither counts (not the
    controller's saturation). After the transient (t ≥ 0.29 s, ξ = 1, Ω = 20) exactly the 500
    steps of the window are at a limit."""
    n_steps = 3000
    u = np.zeros((n_steps, 8))
    u[:, 0] = 100.0
    u[1000:1500, 0] = 2500.0
    u[:, 2] = 3000.0
    faults = (
        '[[plant.faults]]\nthruster = 1\nat = 0.0\nkind = "stuck"\nvalue = 2000.0\n'
        '[[plant.faults]]\nthruster = 2\nat = 0.0\nkind = "off"\n'
    )
    scn = _open_loop(tmp_path, u, prefilter="{ zeta = 1.0, omega = 20.0 }", extra=faults)
    res = simmod.run(scn)
    t_tr = res.health_inputs["transient_end"]
    assert t_tr == pytest.approx(_settle_by_root(1.0, 20.0), rel=1e-3)
    k_tr = math.ceil(t_tr / H - 1e-9)
    post = n_steps - k_tr
    assert res.accum["post_transient_steps"] == post
    assert res.accum["saturated_steps"] == 500
    assert res.accum["saturated_steps_per_thruster"] == [500, 0, 0, 0, 0, 0, 0, 0]
    h = metrics.health(res, np.zeros(6), np.zeros(6))
    assert h["saturation_share"] == pytest.approx(500 / post, rel=1e-12)
    assert h["saturation_share_per_thruster"][0] == pytest.approx(500 / post, rel=1e-12)
    assert any("sustained saturation" in w for w in metrics.health_warnings(h))
    py = simmod.run(scn, engine="python")  # the Python engine against the same hand count
    assert py.accum["post_transient_steps"] == post and py.accum["saturated_steps"] == 500
    assert py.accum["saturated_steps_per_thruster"] == [500, 0, 0, 0, 0, 0, 0, 0]


def test_saturation_before_the_transient_does_not_count(tmp_path):
    u = np.zeros((2000, 8))
    u[:200, 0] = 2500.0  # 0–0.2 s, inside the transient (0.29 s)
    scn = _open_loop(tmp_path, u, prefilter="{ zeta = 1.0, omega = 20.0 }")
    res = simmod.run(scn)
    assert res.accum["saturated_steps"] == 0
    assert metrics.health(res, np.zeros(6), np.zeros(6))["saturation_share"] == 0.0


def test_saturation_share_t200_asymmetric_limits(tmp_path):
    """BlueROV2 Heavy (T200: forward and reverse limits differ): thruster 0 asked 1.5× its reverse
    limit, thruster 1 0.99× its forward limit (never at it) and thruster 2 1.2× its forward
    one, each in its own window. The rotor dynamics make the delivered thrust approach the limit
    gradually, so the count is checked against the recorded thrust (every step) with the
    limits' 0.999 rule applied by hand, and each window counts most of its steps."""
    from uvdp_mj.physics.vehicle import describe, load_model

    v = describe(load_model(BLUEROV), str(BLUEROV))
    lo = np.array([t.min_thrust for t in v.thrusters])
    hi = np.array([t.max_thrust for t in v.thrusters])
    assert not np.allclose(-lo, hi)  # asymmetric
    h = 0.0005
    n_steps = 12000
    u = np.zeros((n_steps, v.n_thrusters))
    u[2000:5000, 0] = 1.5 * lo[0]
    u[5000:8000, 1] = 0.99 * hi[1]
    u[8000:11000, 2] = 1.2 * hi[2]
    scn = _open_loop(tmp_path, u, prefilter="{ zeta = 1.0, omega = 20.0 }", model=BLUEROV, h=h)
    res = simmod.run(scn)
    per = res.accum["saturated_steps_per_thruster"]
    k_tr = math.ceil(res.health_inputs["transient_end"] / h - 1e-9)
    thr = res.thrust[k_tr:n_steps]  # decimation 1: row k is step k
    at = (thr >= 0.999 * hi) | (thr <= 0.999 * lo)
    assert per == at.sum(axis=0).tolist()
    assert res.accum["saturated_steps"] == int(at.any(axis=1).sum())
    assert per[1] == 0 and all(p == 0 for p in per[3:])
    assert per[0] > 2000 and per[2] > 2000, per  # most of each 3000-step window


# -- within tolerance ----------------------------------------------------------------------------
def test_tolerance_rule():
    L = metrics.vehicle_length(1.83826, 1862.87, 1028.0)
    assert L == pytest.approx(1.83826 ** (1 / 3))
    assert metrics.vehicle_length(0.0, 1028.0, 1028.0) == pytest.approx(1.0)  # ∛(m/ρ) fallback
    tol = metrics.health_tolerance([5.0, 0.0, 0.2, 0.0, 5.0, 90.0], L)
    np.testing.assert_allclose(tol, [0.1, 0.01 * L, 0.01 * L, 0.5, 0.5, 1.8])


def _fake(status="ok", length=1.0):
    return SimpleNamespace(
        accum={}, health_inputs={"vehicle_length": length}, n_steps=1000, timestep=0.001,
        status=status,
    )  # fmt: skip


def test_within_tolerance_rule():
    step = np.array([5.0, 0, 0, 0, 0, 90.0])  # tolerance [0.1, 0.01, 0.01, 0.5, 0.5, 1.8]
    ok = [0.099, -0.0099, 0.0, 0.49, -0.49, 1.79]
    assert metrics.health(_fake(), np.array(ok), step)["within_tolerance"] is True
    for j, bad in enumerate([0.101, 0.0101, -0.0101, 0.51, -0.51, 1.81]):
        fe = np.array(ok)
        fe[j] = bad
        assert metrics.health(_fake(), fe, step)["within_tolerance"] is False, j
    assert metrics.health(_fake("diverged"), np.zeros(6), step)["within_tolerance"] is False
    fe = np.array(ok)
    fe[2] = math.nan
    assert metrics.health(_fake(), fe, step)["within_tolerance"] is False
    h = metrics.health(_fake(), np.array(ok), step)
    assert h["chatter_index"] is None and h["chatter"] is False and h["saturation_share"] is None


# -- real runs -----------------------------------------------------------------------------------
def _summary(path, *sets):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(path, ["output.compare={}", *sets])
        return metrics.summarize(simmod.run(scn), scn)


def test_paper_case_crisp_compensator_is_flagged_and_the_projected_one_is_not():
    """Measured (100 s, T_c = 1 s): crisp compensator (paper_case) chatter index 1560, thrust TV
    5.3e8 N; the projected compensator 1.51 and pid on the same plant 1.76 (uvdp_mj/simulation/metrics.py docstring)."""
    crisp = _summary(ROOT / "scenarios" / "paper_case.toml")
    h = crisp["health"]
    assert h["chatter"] is True and h["chatter_index"] == pytest.approx(1560, rel=0.05)
    assert crisp["thrust_tv"] == pytest.approx(5.3e8, rel=0.05)
    assert h["within_tolerance"] is True and h["saturation_share"] == 0.0
    assert any("chatter" in w for w in metrics.health_warnings(h))
    for name in ("paper_case_projected.toml", "pid_paper_deadzone.toml"):
        s = _summary(ROOT / "scenarios" / name)
        assert s["status"] == "ok"
        hs = s["health"]
        assert not hs["chatter"] and 1.0 <= hs["chatter_index"] < 2.0, (name, hs)
        assert hs["saturation_share"] == 0.0 and hs["within_tolerance"] is True, (name, hs)
        assert metrics.health_warnings(hs) == []


def test_diverged_run_is_not_within_tolerance(tmp_path, monkeypatch):
    """pid holds the vehicle at its start (final error ≈ 0, within the tolerance) until a
    non-finite velocity is injected at 0.5 s (its net buoyancy has moved it ≈ 3 mm): the run diverges, and a diverged run is not
    within tolerance whatever its last recorded error (the same Result called "ok" would be)."""
    from uvdp_mj.simulation import assembly

    body = ("duration = 1.0\n[reference]\nsetpoint = [0, 0, 0, 0, 0, 0]\n"
            '[controller]\nname = "pid"\n[output]\nrerun = false\nplots = false\n')  # fmt: skip
    scn = _scenario(tmp_path, body, name="div")
    monkeypatch.setattr(assembly, "CHUNK", 100)
    sim = simmod.build(scn)

    def inject(frac):
        if frac >= 0.5:
            sim.data.qvel[0] = math.nan

    res = simmod.execute(sim, progress=inject)
    s = metrics.summarize(res, scn)
    assert s["run_status"] == "diverged" and res.diverged_at == pytest.approx(0.5, abs=0.01)
    assert s["health"]["within_tolerance"] is False
    tol = metrics.health_tolerance(s["step"], res.health_inputs["vehicle_length"])
    assert np.all(np.abs(s["final_pose_error"]) < tol), (s["final_pose_error"], tol)
    res.status = "ok"
    assert metrics.health(res, s["final_pose_error"], s["step"])["within_tolerance"] is True


# -- status, terminal, compare, suite ----------------------------------------------------------
SHORT_PID = """duration = 3.0
[reference]
setpoint = [0.5, 0, 0, 0, 0, 0]
[controller]
name = "pid"
[output]
rerun = false
plots = false
"""


def test_status_finished_without_expect_and_ok_with_it(tmp_path):
    scn = _scenario(tmp_path, SHORT_PID, name="noexp")
    assert metrics.summarize(simmod.run(scn), scn)["status"] == "finished"
    scn = _scenario(tmp_path, SHORT_PID + '[expect]\nstatus = "ok"\n', name="exp")
    s = metrics.summarize(simmod.run(scn), scn)
    assert s["status"] == "ok" and s["passed"]
    scn = _scenario(tmp_path, SHORT_PID + "[expect]\nfinal_pose_error_max = [1e-9, 1, 1, 1, 1, 1]\n",
                    name="fail")  # fmt: skip
    assert metrics.summarize(simmod.run(scn), scn)["status"] == "expectation_failed"


def test_uvdp_run_prints_health_and_warns_of_chatter(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["run", str(ROOT / "scenarios" / "paper_case.toml"), "--out", str(out), "--no-rerun",
            "--no-plots", "--set", "expect={}",
            "--set", "output.compare={}"]  # fmt: skip
    assert cli.main(argv) == 0
    io = capsys.readouterr()
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "finished" and s["health"]["chatter"] is True
    assert set(s["health"]) >= {"chatter", "chatter_index", "saturation_share", "within_tolerance"}
    assert "health: chatter YES" in io.out and "status: finished" in io.out
    assert "uvdp: warning: thrust chatter" in io.err
    assert any(w.startswith("thrust chatter") for w in s["warnings"])


def test_uvdp_compare_shows_health(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", str(ROOT / "scenarios" / "paper_case.toml"), "--controllers",
            "drfnn,pid", "--out", str(out), "--no-rerun", "--no-plots",
            "--set", "output.compare={}"]  # fmt: skip
    cli.main(argv)
    io = capsys.readouterr()
    rows = json.loads((out / "compare.json").read_text())["rows"]
    by = {r["controller"].split(" ")[0]: r for r in rows}  # "drfnn (scenario)": its own table
    assert by["drfnn"]["health"]["chatter"] is True and by["pid"]["health"]["chatter"] is False
    # held to the scenario's [expect] too (issue 30): its own verdict
    assert by["pid"]["passed"] is (by["pid"]["status"] == "ok")
    head = io.out.splitlines()[0]
    assert "chatter" in head and "sat %" in head and "in tol" in head
    line = next(ln for ln in io.out.splitlines() if " drfnn (scenario) " in ln)
    assert f"{by['drfnn']['health']['chatter_index']:.3g} !" in line
    assert "drfnn (scenario): thrust chatter" in io.err


def test_uvdp_suite_shows_health(tmp_path, capsys):
    folder = tmp_path / "suite"
    folder.mkdir()
    calm = ROOT / "scenarios" / "suite" / "calm_station_keeping.toml"
    (folder / "calm.toml").write_text(
        calm.read_text().replace('"../../models/', f'"{ROOT}/models/')
    )
    out = tmp_path / "board"
    argv = ["suite", str(folder), "--controllers", "pid:default", "--out", str(out),
            "--set", "scenario.duration=2.0"]  # fmt: skip
    assert cli.main(argv) == 0
    board = json.loads((out / "leaderboard.json").read_text())
    for r in board["rows"]:
        h = r["health"]
        assert set(h) >= {"chatter", "chatter_index", "saturation_share", "within_tolerance"}
    md = (out / "leaderboard.md").read_text()
    assert "| chatter index | saturated (%) | within tolerance |" in md
    row = next(r for r in board["rows"] if r["controller"] == "pid")
    cells = study._health_md(row)
    assert cells in md
    assert f"{row['health']['chatter_index']:.3g}" in cells
