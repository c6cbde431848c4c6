"""tools/preset_grid.py (issue 29 item 4): the target checks against hand-built rows, the per-cell
cache (resumable, keyed on the code version), and a tiny subset of the grid. The whole grid is
``make grid``."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("preset_grid", ROOT / "tools" / "preset_grid.py")
grid = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(grid)


def _row(**kw):
    r = dict(vehicle="bluerov2", disturbance="gauss_markov", period=0.01, observer="truth",
             preset="pid:default", seed=0, status="ok", hrms=0.05, final=[0.0] * 6, final_h=0.0,
             saturation=0.0, chatter=3.0, thrust_tv=100.0, iae=[1.0] * 6, estimate_hrms=None,
             passive=[])  # fmt: skip
    r.update(kw)
    return r


def test_targets_by_hand():
    rows = grid.check(
        [
            _row(),
            _row(preset="drfnn:robust", hrms=0.11, chatter=31.0, saturation=0.01),
            _row(preset="smc:default", hrms=0.09),
            _row(disturbance="constant", final=[0.03, 0, 0, 0, 0, 0.4]),
            _row(disturbance="constant", preset="smc:default", final=[0.0, 0, 0, 0, 0, 0.6]),
            _row(observer="ekf", hrms=0.2, estimate_hrms=0.1, thrust_tv=1001.0),
        ]
    )
    m = [r["misses"] for r in rows]
    assert m[0] == [] and m[2] == []  # 0.09 ≤ 2 × 0.05
    assert m[1] == ["chatter 31 > 30", "hrms 0.11 > 2× best 0.05", "saturation 1.0 %"]
    assert len(m[3]) == 1 and m[3][0].startswith("final") and len(m[4]) == 1
    assert m[5] == ["hrms 0.2 > 1.5× estimate 0.1", "thrust TV 10.0× truth's"]


def test_passive_dofs_and_the_reference():
    """A passive DOF's final error is not judged; the reference (pid tuned) is neither judged nor
    the cell's best; drfnn robust's IAE ratio is the geometric mean over the actuated DOFs."""
    iae_d = [2.0, 8.0, 1.0, 1.0, 100.0, 1.0]  # pitch (4) passive: its 100 is left out
    iae_r = [1.0] * 6
    rows = grid.check(
        [
            _row(disturbance="constant", final=[0, 0, 0, 0, 9.0, 0], passive=[4]),
            _row(preset=grid.REFERENCE, hrms=0.001, iae=iae_r, passive=[4], duration=100.0),
            _row(preset="drfnn:robust", hrms=0.09, iae=iae_d, passive=[4], duration=100.0),
        ]
    )
    assert rows[0]["misses"] == [] and rows[1]["misses"] == []
    want = math.exp((math.log(2.0) + math.log(8.0)) / 5)  # (2·8·1·1·1)^(1/5) = 1.741
    assert rows[2]["iae_ratio"] == pytest.approx(want, rel=1e-12)
    # 0.09 ≤ 2 × 0.05 (pid default's, not the reference's 0.001); 1.74 > 1.5
    assert rows[2]["misses"] == [f"IAE {want:.2f}× pid tuned's"]


def test_iae_ratio_floor():
    """Below IAE_FLOOR × duration (1 mm / 0.01° × 100 s = 0.1 m·s / 1 deg·s) an IAE counts as the
    floor: 1e-9 against 0.05 m·s is 1, 0.4 m·s against 1e-9 is 4 (not 4e8)."""
    ref = _row(iae=[1e-9, 1e-9, 0.2, 1e-9, 1e-9, 1e-9], duration=100.0)
    r = _row(iae=[0.05, 0.4, 0.2, 0.5, 2.0, 1e-12], duration=100.0)
    want = (1.0 * 4.0 * 1.0 * 1.0 * 2.0 * 1.0) ** (1 / 6)
    assert grid.iae_ratio(r, ref) == pytest.approx(want, rel=1e-12)


def test_cells_in_priority_order():
    a = grid.argparse.Namespace(vehicles="bluerov2,rexrov", disturbances="waves", periods="0.01,0.001",
                                observers="truth,ekf", presets="pid:default", seeds="0,1",
                                reference=True)  # fmt: skip
    c = grid.cells(a)
    assert len(c) == 2 * 2 * 2 * 2 * 2
    assert c[0] == ("bluerov2", "waves", 0.01, "truth", "pid:default", 0)
    assert c[1] == ("bluerov2", "waves", 0.01, "truth", grid.REFERENCE, 0)
    assert all(x[5] == 0 for x in c[:16]) and all(x[2] == 0.01 for x in c[:8])


def test_the_cache_resumes_and_follows_the_code(tmp_path, monkeypatch):
    """A second call reads every cell from the cache (no run); a changed code version misses."""
    import uvdp_mj.studies.study as study

    monkeypatch.setenv(study.CACHE_ENV, str(tmp_path / "cache"))
    calls = []

    def fake(*c):
        calls.append(c)
        return _row(vehicle=c[0], disturbance=c[1], period=c[2], observer=c[3], preset=c[4],
                    seed=c[5], hrms=0.01 * len(calls))  # fmt: skip

    monkeypatch.setattr(grid, "run_cell", fake)
    args = ["--vehicles", "bluerov2", "--disturbances", "constant", "--periods", "0.01",
            "--observers", "truth", "--presets", "pid:default", "--seeds", "0,1",
            "--duration", "5", "--out", str(tmp_path / "g")]  # fmt: skip
    assert grid.main(args) == 0 and len(calls) == 4  # 2 seeds × (pid default + the reference)
    first = json.loads((tmp_path / "g.json").read_text())
    assert grid.main(args) == 0 and len(calls) == 4  # all cached
    assert json.loads((tmp_path / "g.json").read_text()) == first
    import uvdp_mj.studies.cells as cells

    monkeypatch.setattr(cells, "_CODE_VERSIONS", {"drfnn": "another version of drfnn"})
    assert grid.main(args + ["--no-run"]) == 0 and len(calls) == 4  # pid's cells: still cached
    monkeypatch.setattr(cells, "_CODE_VERSIONS", {"pid": "another version of pid"})
    assert grid.main(args + ["--no-run"]) == 0 and len(calls) == 4
    assert "**4 of the 4 selected cells are not run yet**" in (tmp_path / "g.md").read_text()
    assert grid.main(args) == 0 and len(calls) == 8


def test_unknown_value_exits_2(capsys):
    with pytest.raises(SystemExit) as e:
        grid.main(["--vehicles", "bluerov3", "--no-run"])
    assert e.value.code == 2 and "bluerov3" in capsys.readouterr().err


@pytest.mark.parametrize("preset", ["drfnn:robust", "pid:default"])
def test_a_tiny_cell_runs(preset):
    """The harbour-like cell (standard BlueROV2, Gauss–Markov current, 10 ms, truth), 30 s."""
    r = grid.run_cell("bluerov2", "gauss_markov", 0.01, "truth", preset, 0, 30.0)
    assert r["status"] == "finished"  # no [expect] in a grid cell
    assert 0.0 < r["hrms"] < 0.15 and r["saturation"] == 0.0 and r["chatter"] < 30.0
    assert np.isfinite(r["thrust_tv"]) and r["thrust_tv"] > 0
    assert r["passive"] == [4]  # the standard BlueROV2: pitch is passive


@pytest.mark.slow
def test_ci_subset(tmp_path, monkeypatch):
    """The grid's CI subset (make test-slow): the harbour-like slice, every preset, truth and EKF,
    30 s — the command runs end to end and writes its table (a benchmark: targets are reported,
    not asserted)."""
    import uvdp_mj.studies.study as study

    monkeypatch.setenv(study.CACHE_ENV, str(tmp_path / "cache"))
    out = tmp_path / "grid"
    args = ["--vehicles", "bluerov2", "--disturbances", "gauss_markov", "--periods", "0.01",
            "--seeds", "0", "--duration", "30", "--out", str(out)]  # fmt: skip
    assert grid.main(args) == 0
    rows = json.loads(out.with_suffix(".json").read_text())
    assert len(rows) == 2 * 5
    for r in rows:
        assert r["status"] == "finished" and 0.0 < r["hrms"] < 1.0, r
    ekf = [r for r in rows if r["observer"] == "ekf"]
    assert all(r["estimate_hrms"] and r["estimate_hrms"] > 0 for r in ekf)
    assert (
        "| bluerov2 | gauss_markov | 10 | ekf | drfnn:robust |"
        in out.with_suffix(".md").read_text()
    )
