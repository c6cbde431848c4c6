"""The recording and figures of a streamed run are drawn by a child process that never loads numba
(issue 24 item 10: the run's peak RSS is the larger process's, not the sum), with the same files as
drawing in-process, and a fallback to in-process drawing when the child cannot run."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import REPO

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.interfaces import output, render
from uvdp_mj.interfaces.rerun_sink import DOF_NAMES as SINK_DOF_NAMES
from uvdp_mj.physics.kinematics import DOF_NAMES
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation import store

PROJECTED = REPO / "scenarios" / "paper_case_projected.toml"
FILES = ["figures", "recording.rrd", "summary.json", "timeseries.parquet"]


def test_the_drawing_modules_import_neither_numba_nor_the_schema():
    code = (
        "import sys, uvdp_mj.interfaces.render, uvdp_mj.interfaces.rerun_sink, uvdp_mj.interfaces.figures, uvdp_mj.simulation.store;"
        "print(sorted(m for m in ('numba', 'llvmlite', 'scipy', 'mujoco', 'uvdp_mj.config.scenario')"
        " if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[]", proc.stdout
    assert SINK_DOF_NAMES == DOF_NAMES


def _stream_run(tmp_path, **kw):
    scn = load_scenario(
        PROJECTED,
        overrides={"scenario.duration": 3.0, "output.compare": {}, "output.decimation": 7},
    )
    s = simmod.build(scn, record="stream")
    out, res = output.stream_run(
        s, scn, tmp_path / "run", lambda sim, sink: simmod.execute(sim, sink=sink), **kw
    )
    return out, json.loads((out / "summary.json").read_text())


def test_streamed_run_is_drawn_by_a_child_with_both_peaks_recorded(tmp_path):
    out, s = _stream_run(tmp_path)
    assert sorted(p.name for p in out.iterdir()) == FILES  # no job files left behind
    peaks = s["peak_rss_bytes_by_process"]
    assert peaks["drawing"] is not None and peaks["run"] is not None
    assert s["peak_rss_bytes"] == max(peaks["run"], peaks["drawing"])
    assert s["files"]["recording"] == "recording.rrd" and len(s["files"]["figures"]) == 5
    assert all((out / f).is_file() for f in s["files"]["figures"])


def test_a_failing_child_falls_back_to_drawing_in_process(tmp_path, monkeypatch):
    def broken(*a, **k):
        raise RuntimeError("no child today")

    monkeypatch.setattr(render, "draw_in_child", broken)
    with pytest.warns(UserWarning, match="drawn in-process .no child today"):
        out, s = _stream_run(tmp_path)
    assert sorted(p.name for p in out.iterdir()) == FILES
    assert s["peak_rss_bytes_by_process"]["drawing"] is None
    assert len(s["files"]["figures"]) == 5
    # the view drawn in-process is the strided store, as the child's
    assert store.read_result(out).t[-1] == pytest.approx(3.0)


def test_compare_variants_are_drawn_by_the_child_too(tmp_path):
    scn = load_scenario(
        PROJECTED, overrides={"scenario.duration": 2.0, "output.compare": {}, "output.rerun": False}
    )
    other = load_scenario(
        PROJECTED,
        overrides={
            "scenario.duration": 2.0,
            "output.compare": {},
            "controller.params.use_compensator": False,
        },
    )
    variant = simmod.execute_strided(simmod.build(other, record="stream"), store.MAX_VIEW_ROWS)
    s = simmod.build(scn, record="stream")
    out, _ = output.stream_run(
        s, scn, tmp_path / "run", lambda sim, sink: simmod.execute(sim, sink=sink),
        rerun=False, compare={"without compensator": variant},
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["peak_rss_bytes_by_process"]["drawing"] is not None
    assert "without compensator" in summary["variants"]
    assert "recording" not in summary["files"] and len(summary["files"]["figures"]) == 5
