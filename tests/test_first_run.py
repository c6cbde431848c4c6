"""The first run after pip install (issue 30 items 7–8): the loop compiles only what a run uses,
no compiler warning reaches the terminal, the environments take the names ``uvdp run`` takes, and
file keys are in the units the reference names (a disturbance phase in degrees, the EKF's
initial attitude σ in degrees, every [navigation.params] key documented)."""

from __future__ import annotations

import json
import math
import os
import pickle
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import uvdp_mj
from uvdp_mj.core.data import scenarios_dir
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import sim

STANDARD = "bluerov2_standard/station_keeping_pid.toml"
SHORT = ["scenario.duration=0.01", "output.rerun=false", "output.plots=false"]


# -- what a run compiles ---------------------------------------------------------------------------
def test_a_run_without_navigation_or_tether_passes_none_for_their_arrays():
    plain = sim.build(uvdp_mj.load_scenario(scenarios_dir() / "paper_case.toml", SHORT))
    assert L.optional_args(plain.loop) == (None,) * 5
    nav = sim.build(
        uvdp_mj.load_scenario(scenarios_dir() / "navigation" / "bluerov2_tank_ekf.toml", SHORT)
    )
    TN, TF, TT, nf, ni = L.optional_args(nav.loop)
    assert TN is None and nf is nav.loop.nf and ni is nav.loop.ni
    teth = sim.build(
        uvdp_mj.load_scenario(scenarios_dir() / "tether" / "bluerov2_tether_pid.toml", SHORT)
    )
    TN, TF, TT, nf, ni = L.optional_args(teth.loop)
    assert TN is teth.loop.TN and TT is teth.loop.TT and nf is None


def _signatures(index: Path) -> list:
    with open(index, "rb") as f:
        pickle.load(f)
        _, overloads = pickle.loads(f.read())
    return [key[0] for key in overloads]


_FIRST_RUN = """
import json, sys, time, warnings
warnings.simplefilter("always")
import uvdp_mj
from uvdp_mj.core.data import resolve_scenario
from uvdp_mj.simulation import sim
caught = []
with warnings.catch_warnings(record=True) as w:
    warnings.simplefilter("always")
    for name in sys.argv[1:]:
        s = uvdp_mj.load_scenario(resolve_scenario(name), ["scenario.duration=0.05",
                                  "output.rerun=false", "output.plots=false"])
        r = sim.run(s)
        caught += [str(x.category.__name__) + ": " + str(x.message) for x in w]
print(json.dumps({"status": r.status, "warnings": caught}))
"""


@pytest.mark.slow
def test_the_first_run_compiles_only_its_features_and_warns_of_nothing(tmp_path):
    """A fresh cache: a run without [navigation] and tether compiles no observer and no tether
    kernel; then a [navigation] run compiles its own specialisation, each EKF kernel once (the
    literal −1 of nav_deliver compiled them twice), without a NumbaPerformanceWarning."""
    env = dict(os.environ, UVDP_CACHE_DIR=str(tmp_path / "cache"))
    run = [sys.executable, "-c", _FIRST_RUN]
    p = subprocess.run([*run, "paper_case"], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.splitlines()[-1])["status"] == "ok"
    files = {f.name for f in (tmp_path / "cache").rglob("*.nbi")}
    assert any(n.startswith("loop._compiled_chunk") for n in files), files
    assert not any(n.startswith(("loopkernels.", "kernels.ekf", "tether.")) for n in files), files
    p = subprocess.run([*run, "navigation/bluerov2_tank_ekf"], env=env, capture_output=True,
                       text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.splitlines()[-1])
    assert not [w for w in out["warnings"] if "Performance" in w], out["warnings"]
    for kernel in ("kernels.ekf_measure", "kernels.ekf_fuse", "loopkernels._log_innovation"):
        (index,) = (tmp_path / "cache").rglob(f"{kernel}-*.nbi")
        assert len(_signatures(index)) == 1, (kernel, _signatures(index))
    (chunk,) = (tmp_path / "cache").rglob("loop._compiled_chunk-*.nbi")
    assert len(_signatures(chunk)) == 2  # without and with [navigation]


# -- warnings --------------------------------------------------------------------------------------
def test_a_warning_reaches_the_terminal_without_escapes(capsys):
    from uvdp_mj.interfaces import cli

    msg = "\x1b[1m\x1b[1m'@' is faster on contiguous arrays\x1b[0m\x1b[0m"
    cli._show_warning(msg, UserWarning, "x.py", 1)
    err = capsys.readouterr().err
    assert err == "uvdp: warning: '@' is faster on contiguous arrays\n", repr(err)


def test_the_compile_notice_does_not_promise_20_to_30_s(monkeypatch, capsys):
    from uvdp_mj.interfaces import cli

    monkeypatch.setattr(L, "compiled_loop_cached", lambda *a: False)
    s = uvdp_mj.load_scenario(scenarios_dir() / "paper_case.toml", SHORT)
    cli._simulate(s, "paper_case.toml")
    err = capsys.readouterr().err
    assert "compiling the closed loop" in err and "20–30 s" not in err and "CPU" in err


# -- environments: the names uvdp run takes --------------------------------------------------------
def test_gymnasium_and_dm_env_take_a_shipped_scenario_name_without_a_duration_warning():
    pytest.importorskip("gymnasium")
    from uvdp_mj.envs import env as dm
    from uvdp_mj.envs.gym import StationKeepingEnv
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "scenario.duration is overridden (60 s)" was one
        g = StationKeepingEnv(STANDARD, episode_steps=3)
        assert g.scenario.scenario.name == "bluerov2_standard_station_keeping_pid"
        assert g.scenario_path == scenarios_dir() / STANDARD
        e = dm.load("bluerov2_standard/station_keeping_pid")
        assert str(e.task.scenario.vehicle.model).endswith("bluerov2.xml")
        v = StationKeepingVectorEnv(STANDARD, num_envs=1, episode_steps=3)
        assert v.scenario.scenario.name == g.scenario.scenario.name
        v.close()


# -- units of file keys ----------------------------------------------------------------------------
def test_the_disturbance_phase_is_in_degrees():
    s = uvdp_mj.load_scenario(
        scenarios_dir() / "paper_case.toml", [*SHORT, "plant.disturbance.phase=90"]
    )
    b = sim.build(s)
    assert b.loop.F[L.F_DIST_PHASE] == pytest.approx(math.pi / 2, abs=1e-15)
    r = sim.run(s)  # τ_dist(0) = amplitude · sin(0·ω + 90°) = amplitude
    np.testing.assert_allclose(r.tau_dist[0], s.plant.disturbance.amplitude, rtol=1e-12)


def test_ekf_initial_attitude_std_is_in_degrees_and_unknown_params_are_refused():
    f = scenarios_dir() / "navigation" / "bluerov2_tank_ekf.toml"
    s = uvdp_mj.load_scenario(
        f, [*SHORT, "navigation.params.initial_std=[1,1,1,0.1,0.1,0.1,2,3,4]"]
    )
    sd = s.navigation.params_si()["initial_std"]
    np.testing.assert_allclose(sd, [1, 1, 1, 0.1, 0.1, 0.1, *np.deg2rad([2, 3, 4])], rtol=1e-15)
    # the shipped file's 0.5729577951308232° is the 0.01 rad it held before
    shipped = uvdp_mj.load_scenario(f, SHORT).navigation.params_si()["initial_std"]
    assert shipped[6:] == [0.01, 0.01, 0.01]
    with pytest.raises(
        UvdpInputError, match=r"navigation.*params.gate_probabilty.*gate_probability"
    ):
        uvdp_mj.load_scenario(f, [*SHORT, "navigation.params.gate_probabilty=0.99"])


def test_the_key_reference_documents_every_observer_parameter_and_each_table_once():
    from uvdp_mj.config import keyref
    from uvdp_mj.config.scenario import OBSERVER_PARAMS

    page = keyref.render()
    for observer, params in OBSERVER_PARAMS.items():
        for name, (_, unit, _default, meaning) in params.items():
            row = next(
                (
                    ln
                    for ln in page.splitlines()
                    if ln.startswith(f"| `navigation.params.{name}` |")
                ),
                None,
            )
            assert row is not None and unit in row and meaning[:30] in row, (observer, name)
    assert "see observer" not in page
    headings = [ln for ln in page.splitlines() if ln.startswith("## ")]
    assert len(headings) == len(set(headings)), [h for h in headings if headings.count(h) > 1]
    assert "turbulence" in page  # the Gauss–Markov current, named
    # the EKF's documented defaults are the code's
    from uvdp_mj.navigation.observers import G0

    assert OBSERVER_PARAMS["ekf"]["g"][2] == f"{G0:g}"


def test_bench_reports_cpu_time_and_load():
    from uvdp_mj.studies.bench import format_bench

    e = {"wall_s": 70.0, "cpu_s": 26.0, "load_1min": 3.5, "import_s": 1.0, "jit_s": 24.0,
         "loop_s": 1.0, "other_s": 2.0, "peak_rss_mb": 400.0, "exit_code": 0}  # fmt: skip
    b = {"scenario": "x", "controller": "pid", "n_steps": 1, "timestep": 0.001,
         "control_period": 0.001, "repeats": 1, "ratio_vs_bare_python": 1.0, "ratio_vs_bare_c": 1.0,
         "end_to_end_cold": e,
         **{k: {"us_per_step_median": 1.0, "us_per_step_min": 1.0, "us_per_step_max": 1.0,
                "steps_per_second": 1.0} for k in ("bare_c", "bare_python", "closed_loop")}}  # fmt: skip
    text = format_bench(b)
    assert "70.00 s wall, 26.00 s CPU (load 3.5)" in text
