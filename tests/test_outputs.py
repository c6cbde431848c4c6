"""Metrics vs analytic values, summary.json hygiene, the rerun recording, figures, atomic writes."""

from __future__ import annotations

import json
import math
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from conftest import THRUSTERS, Analytic, make_result

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import output
from uvdp_mj.simulation.metrics import check_expectations, compute_metrics, format_table, summarize
from uvdp_mj.simulation.store import load_timeseries

S = np.array(Analytic().setpoint)
S_HUMAN = np.r_[S[:3], np.rad2deg(S[3:])]  # m, deg


@pytest.fixture
def scenario(scenario_file):
    return load_scenario(scenario_file())


def _strict_json(path: Path):
    def bad(c):
        raise AssertionError(f"non-finite constant {c} in {path}")

    return json.loads(path.read_text(), parse_constant=bad)


# -- metrics ---------------------------------------------------------------------------------------
def test_final_error_iae_rms_match_analytic():
    spec = Analytic(tau=2.0, duration=20.0)
    m = compute_metrics(make_result(spec))
    T, tau = spec.duration, spec.tau
    np.testing.assert_allclose(m["final_pose_error"], S_HUMAN * math.exp(-T / tau), rtol=1e-9)
    iae = S_HUMAN * tau * (1 - math.exp(-T / tau))
    np.testing.assert_allclose(m["iae"], iae, rtol=0.01)
    rms = S_HUMAN * np.sqrt(tau / 2 * (1 - math.exp(-2 * T / tau)) / T)
    np.testing.assert_allclose(m["rms_error"], rms, rtol=0.01)


@pytest.mark.parametrize("tau", [0.5, 2.0, 3.0])
def test_settling_time_of_exponential(tau):
    spec = Analytic(tau=tau, duration=30.0)
    h = spec.dt * spec.record_every
    m = compute_metrics(make_result(spec))
    expected = -tau * math.log(0.02)
    for v in m["settling_time"]:
        assert v is not None and abs(v - expected) <= h + 1e-12


def test_z_settle_time_of_exponential():
    spec = Analytic(tau=2.0, lam=0.7, duration=30.0)
    h = spec.dt * spec.record_every
    tol = 0.01
    m = compute_metrics(make_result(spec), z_tolerance=tol)
    expected = spec.tau * math.log(abs(spec.lam - 1 / spec.tau) / tol)
    for v in m["z_settle_time"]["per_dof"]:
        assert abs(v - expected) <= h + 1e-12
    assert m["z_settle_time"]["max"] == max(m["z_settle_time"]["per_dof"])


def test_never_settles_is_none():
    spec = Analytic(tau=50.0, duration=10.0)
    m = compute_metrics(make_result(spec))
    assert m["settling_time"] == [None] * 6
    assert m["z_settle_time"]["max"] is None


def test_thrust_metrics_recorded_and_accumulated():
    r = make_result()
    m = compute_metrics(r)
    assert m["thrust_source"] == "recorded"
    assert m["max_abs_thrust"] == pytest.approx(np.max(np.abs(r.thrust)))
    energy = np.trapezoid(np.sum(r.thrust**2, axis=1), r.t)
    assert m["thrust_energy"] == pytest.approx(energy)
    assert m["thrust_tv"] == pytest.approx(np.sum(np.abs(np.diff(r.thrust, axis=0))))
    r.accum = {"max_abs_thrust": 1.0, "thrust_energy": 2.0, "thrust_tv": 3.0, "tau_tv": 4.0}
    m = compute_metrics(r)
    assert (m["max_abs_thrust"], m["thrust_energy"], m["thrust_tv"], m["tau_tv"]) == (1, 2, 3, 4)
    assert m["thrust_source"] == "accumulated"


def test_expectations_and_status(scenario):
    r = make_result(Analytic(tau=2.0, duration=60.0))  # final error ~ s·e^-30: passes
    s = summarize(r, scenario)
    assert s["status"] == "ok" and s["passed"]
    names = [e["name"] for e in s["expectations"]]
    assert names[0] == "status" and "final_pose_error.yaw" in names
    short = make_result(Analytic(tau=2.0, duration=5.0))  # still ~0.4 m away
    s = summarize(short, scenario)
    assert s["status"] == "expectation_failed" and not s["passed"]
    failed = {e["name"] for e in s["expectations"] if not e["passed"]}
    assert "final_pose_error.x" in failed and "status" not in failed
    assert "FAILED final_pose_error.x" in format_table(s)


def test_expected_divergence_passes(scenario_file):
    scn = load_scenario(scenario_file(), ['expect.status="diverged"'])
    r = make_result(Analytic(duration=5.0))
    r.status, r.status_reason, r.diverged_at = "diverged", "state exploded", 4.0
    s = summarize(r, scn)
    assert s["status"] == "diverged" and s["passed"]
    assert [e["name"] for e in s["expectations"]] == ["status"]
    r.status = "ok"
    s = summarize(r, scn)
    assert s["status"] == "expectation_failed" and not s["passed"]


def test_check_expectations_limits(scenario_file):
    scn = load_scenario(
        scenario_file(),
        [
            "expect.z_settle_time_max=1.0",
            "expect.max_abs_thrust_max=1e6",
            "expect.iae_max=[100, 100, 100, 100, 100, 100]",
        ],
    )
    r = make_result()
    s = summarize(r, scn)
    by = {e["name"]: e for e in check_expectations(s, scn.expect)}
    assert by["z_settle_time"]["passed"] is False  # ≈ 6 s > 1 s
    assert by["max_abs_thrust"]["passed"] is True
    assert by["iae.x"]["passed"] is True and by["iae.x"]["limit"] == 100


def test_nan_metric_becomes_null(scenario, tmp_path):
    r = make_result(Analytic(duration=5.0))
    r.eta[-1, 0] = np.nan  # the final pose is unknown
    r.e[3, 2] = np.inf
    r.wall_time = 0.0  # steps_per_second undefined
    r.thrust[:] = np.nan
    out = output.write_run(r, scenario, tmp_path / "run", rerun=False, plots=False)
    s = _strict_json(out / "summary.json")
    assert s["final_pose_error"][0] is None
    assert s["iae"][2] is None and s["rms_error"][2] is None
    assert s["steps_per_second"] is None
    assert s["max_abs_thrust"] is None
    assert s["status"] == "expectation_failed"  # a None value never passes a limit
    assert "NaN" not in (out / "summary.json").read_text()


# -- run directory ---------------------------------------------------------------------------------
def test_write_run_contents(scenario, tmp_path, geometry):
    r = make_result(Analytic(duration=10.0))
    out = output.write_run(r, scenario, tmp_path / "runs" / "case", geometry=geometry)
    assert sorted(p.name for p in out.iterdir()) == [
        "figures", "recording.rrd", "summary.json", "timeseries.parquet"
    ]  # fmt: skip
    s = _strict_json(out / "summary.json")
    for key in (
        "scenario",
        "controller",
        "status",
        "final_pose_error",
        "rms_error",
        "iae",
        "settling_time",
        "z_settle_time",
        "max_abs_thrust",
        "thrust_energy",
        "thrust_tv",
        "n_steps",
        "wall_time",
        "steps_per_second",
        "expectations",
        "config",
        "versions",
    ):
        assert key in s, key
    assert s["config"]["scenario"]["name"] == "unit_case"
    assert s["versions"]["numpy"] == np.__version__
    assert s["files"]["figures"] == [
        f"figures/{p.name}" for p in sorted((out / "figures").iterdir())
    ]
    z = load_timeseries(out)
    for key in (
        "t",
        "eta",
        "nu",
        "eta_ref",
        "z",
        "tau_cmd",
        "tau_applied",
        "thrust",
        "ctrl_d_hat_plus",
        "thruster_names",
        "units",
        "meta",
    ):
        assert key in z, key
    np.testing.assert_array_equal(z["eta"], r.eta)
    assert z["thrust"].shape == (len(r.t), 8)
    assert tuple(z["thruster_names"]) == THRUSTERS
    units = z["units"]
    assert units["eta"] == "m, rad" and units["ctrl_delta"] == "controller-defined"
    assert z["meta"]["record_every"] == r.record_every
    leftovers = [p.name for p in out.parent.iterdir() if p.name.startswith(".")]
    assert leftovers == []


@pytest.mark.parametrize("exc", [RuntimeError("sink failed"), KeyboardInterrupt()])
def test_failed_write_leaves_nothing(scenario, tmp_path, monkeypatch, exc):
    import uvdp_mj.interfaces.figures

    def boom(*a, **k):
        raise exc

    monkeypatch.setattr(uvdp_mj.interfaces.figures, "write_figures", boom)
    r = make_result(Analytic(duration=2.0))
    runs = tmp_path / "runs"
    runs.mkdir()
    target = runs / "new_run"
    with pytest.raises(type(exc)):
        output.write_run(r, scenario, target, rerun=True, plots=True, geometry={})
    assert list(runs.iterdir()) == []  # neither out_dir nor a temp dir

    existing = runs / "old_run"
    existing.mkdir()
    (existing / "summary.json").write_text('{"old": true}')
    before = sorted(p.name for p in existing.iterdir())
    with pytest.raises(type(exc)):
        output.write_run(r, scenario, existing, rerun=False, plots=True, geometry={})
    assert sorted(p.name for p in existing.iterdir()) == before
    assert (existing / "summary.json").read_text() == '{"old": true}'
    assert [p.name for p in runs.iterdir()] == ["old_run"]


def test_existing_run_replaced_only_on_success(scenario, tmp_path):
    existing = tmp_path / "runs" / "run"
    existing.mkdir(parents=True)
    (existing / "summary.json").write_text('{"old": true}')  # an earlier run
    (existing / "stale.txt").write_text("old")
    out = output.write_run(
        make_result(Analytic(duration=2.0)), scenario, existing, rerun=False, plots=False
    )
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "timeseries.parquet"]
    assert [p.name for p in existing.parent.iterdir()] == ["run"]


def test_a_directory_that_is_not_a_run_is_never_replaced(scenario, tmp_path):
    mine = tmp_path / "mine"
    (mine / "sub").mkdir(parents=True)
    (mine / "notes.txt").write_text("precious")
    with pytest.raises(UvdpInputError, match="not an earlier uvdp output"):
        output.write_run(make_result(Analytic(duration=2.0)), scenario, mine, rerun=False,
                         plots=False)  # fmt: skip
    assert (mine / "notes.txt").read_text() == "precious" and (mine / "sub").is_dir()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".mine")]  # no temporary left


# -- rerun recording -------------------------------------------------------------------------------
def test_recording_reads_back(tmp_path, geometry):
    from rerun.chunk import RrdReader

    from uvdp_mj.interfaces.rerun_sink import write_recording

    r = make_result(Analytic(duration=9.99))
    n = len(r.t)
    path = write_recording(r, tmp_path / "rec.rrd", vehicle_geometry=geometry)
    reader = RrdReader(path)
    assert reader.blueprints(), "a default blueprint is stored"
    rows: dict[str, int] = defaultdict(int)
    static: set[str] = set()
    timelines: dict[str, set] = defaultdict(set)
    for c in reader.stream().to_chunks():
        if c.is_static:
            static.add(c.entity_path)
        else:
            rows[c.entity_path] += c.num_rows
            timelines[c.entity_path].update(c.timeline_names)
    for p in (
        "/world",
        "/world/setpoint",
        "/world/trajectory",
        "/world/reference",
        "/world/rov/hull",
    ):
        assert p in static, p
    assert rows["/world/rov"] == n
    assert rows["/world/rov/thrusters"] == n
    for group in ("eta", "eta_ref", "z", "tau_cmd", "tau_applied", "tau_dist"):
        for dof in ("x", "y", "z", "roll", "pitch", "yaw"):
            assert rows[f"/plots/{group}/{dof}"] == n, (group, dof)
    for name in THRUSTERS:
        assert rows[f"/plots/thrust/{name}"] == n
    for i in range(6):
        assert rows[f"/plots/internals/d_hat_plus/{i}"] == n
    assert rows["/plots/internals/delta/0"] == n
    assert all(timelines[p] == {"sim_time"} for p in rows)


def test_recording_values_in_degrees(tmp_path):
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from uvdp_mj.interfaces.rerun_sink import write_recording

    r = make_result(Analytic(duration=1.0))
    path = write_recording(r, tmp_path / "rec.rrd")
    vals = None
    for c in RrdReader(path).stream().to_chunks():
        if c.entity_path == "/plots/eta/yaw" and not c.is_static:
            batch = c.to_record_batch()
            col = [n for n in batch.schema.names if n.endswith("scalars")][0]
            vals = pa.array(batch.column(col)).flatten().to_numpy()
    assert vals is not None
    np.testing.assert_allclose(vals, np.rad2deg(r.eta[:, 5]))


def test_recording_of_10000_rows_holds_every_sample(tmp_path, geometry):
    """A 10 000-row run's recording (the size the timing below measures) holds every sample of a
    plotted series, in order: the columns of ``send_columns``, nothing dropped or duplicated."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    from uvdp_mj.interfaces.rerun_sink import write_recording

    r = make_result(Analytic(duration=99.99))  # 10 000 rows
    assert len(r.t) == 10_000
    path = write_recording(r, tmp_path / "rec.rrd", vehicle_geometry=geometry)
    parts = []
    for c in RrdReader(path).stream().to_chunks():
        if c.entity_path == "/plots/eta/x" and not c.is_static:
            batch = c.to_record_batch()
            col = [n for n in batch.schema.names if n.endswith("scalars")][0]
            parts.append(pa.array(batch.column(col)).flatten().to_numpy())
    np.testing.assert_allclose(np.concatenate(parts), r.eta[:, 0])


@pytest.mark.slow
def test_recording_cost_per_sample(tmp_path, geometry):
    """Columns, not per-step logs: the cost per recorded sample, to compare with the 25–65 µs of
    one rec.log per step. Reported, not bounded (``-m slow`` only; no test fails on wall-clock
    time: a loaded machine makes any such bound flaky); what is asserted is that the timed call
    wrote the same recording as the warm-up one."""
    from uvdp_mj.interfaces.rerun_sink import write_recording

    r = make_result(Analytic(duration=99.99))  # 10 000 rows
    warm = write_recording(r, tmp_path / "warm.rrd", vehicle_geometry=geometry)
    t0 = time.perf_counter()
    rec = write_recording(r, tmp_path / "rec.rrd", vehicle_geometry=geometry)
    per_sample = (time.perf_counter() - t0) / len(r.t)
    print(f"rerun: {per_sample * 1e6:.1f} µs per recorded sample (one rec.log per step: 25–65 µs)")
    assert rec.stat().st_size == pytest.approx(warm.stat().st_size, rel=0.01)


def test_recording_tolerates_truncated_nan_rows(tmp_path):
    from uvdp_mj.interfaces.rerun_sink import write_recording

    r = make_result(Analytic(duration=1.0))
    r.eta[50:] = np.nan
    r.thrust[:, 3] = np.nan
    write_recording(r, tmp_path / "rec.rrd")
    assert (tmp_path / "rec.rrd").stat().st_size > 0


# -- figures ---------------------------------------------------------------------------------------
def test_figures_are_nontrivial_pngs(tmp_path):
    import matplotlib.image as mpimg

    from uvdp_mj.interfaces.figures import write_figures

    r = make_result(Analytic(duration=20.0))
    other = make_result(Analytic(tau=5.0, duration=20.0))
    paths = write_figures(r, tmp_path / "figs", compare={"without compensator": other})
    assert [p.name for p in paths] == [
        "fig4_reference.png", "fig5_trajectory3d.png", "fig6_pose.png", "fig7_z.png",
        "fig8_inputs.png",
    ]  # fmt: skip
    for p in paths:
        assert p.stat().st_size > 10_000, p
        img = mpimg.imread(p)
        assert img.ndim == 3 and img.std() > 0, p


def test_fig8_overlays_every_compared_controller(tmp_path, monkeypatch):
    """``uvdp compare``'s fig8_inputs.png draws every controller (it was the first one's only):
    per DOF τ_cmd and τ_applied of each run, and each run's thrusts."""
    from uvdp_mj.interfaces import figures

    drawn = {}

    def keep(fig, path):
        drawn[Path(path).name] = fig
        return Path(path)

    monkeypatch.setattr(figures, "_save", keep)
    r = make_result(Analytic(duration=5.0))
    others = {"pid": make_result(Analytic(tau=5.0, duration=5.0)),
              "smc": make_result(Analytic(tau=1.0, duration=5.0))}  # fmt: skip
    others["pid"].tau_cmd[:] = 7.0  # a distinct signal to find
    figures.write_figures(r, tmp_path / "figs", compare=others)
    fig = drawn["fig8_inputs.png"]
    dof_axes, thrust_ax = fig.axes[:6], fig.axes[6]
    for ax in dof_axes:
        labels = [line.get_label() for line in ax.get_lines()]
        for run in ("dummy", "pid", "smc"):
            assert f"τ_cmd ({run})" in labels and f"τ_applied ({run})" in labels, labels
        pid_cmd = next(ln for ln in ax.get_lines() if ln.get_label() == "τ_cmd (pid)")
        assert np.all(pid_cmd.get_ydata() == 7.0)
    n = len(r.thruster_names)
    assert len([ln for ln in thrust_ax.get_lines() if len(ln.get_xdata()) > 2]) == 3 * n
    assert "dummy, pid, smc" in fig._suptitle.get_text()
    # a single run: τ_cmd, τ_applied and one line per thruster, as before
    drawn.clear()
    figures.write_figures(r, tmp_path / "one")
    single = drawn["fig8_inputs.png"]
    assert [ln.get_label() for ln in single.axes[0].get_lines()] == ["τ_cmd", "τ_applied"]


def test_missing_matplotlib_message(monkeypatch):
    import builtins

    from uvdp_mj.core.errors import UvdpInputError
    from uvdp_mj.interfaces import figures

    real = builtins.__import__

    def fake(name, *a, **k):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(UvdpInputError, match=r"uvdp-mj\[plots\]"):
        figures.require_matplotlib()
