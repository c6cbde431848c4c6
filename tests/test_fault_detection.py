"""[[plant.faults]] detect_after: the fault hits the thruster at ``at``; the allocation learns of
it (re-allocates) only at ``at + detect_after`` (inf: never). Against the recorded truth: the
horizontal error after a late-detected fault exceeds that after an instantly detected one; the
summary's ``faults`` entries and the recording's events say when each was detected."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation.metrics import summarize

ROOT = Path(__file__).resolve().parents[1]
SCN = ROOT / "scenarios" / "bluerov2" / "thruster_failure_pid.toml"
AT, STUCK = 1.0, 20.0  # s, N: thruster_1 stuck at 20 N from 1 s on


def _run(detect_after, duration=4.0):
    sets = [
        f"scenario.duration={duration}", "vehicle.initial_pose=[2, 1, 5, 0, 0, 30]",
        "output.decimation=1", "plant.current.velocity=[0, 0, 0]", f"plant.faults.0.at={AT}",
        'plant.faults.0.kind="stuck"',
        f"plant.faults.0.value={STUCK}", f"plant.faults.0.detect_after={detect_after}",
    ]  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(SCN, sets)
        sim = simmod.build(scn)
        res = simmod.execute(sim)
    return scn, sim, res


def _horizontal_error(res, t0):
    """max over t ≥ t0 of the horizontal distance from the set-point (m), from the truth."""
    keep = res.t >= t0 - 1e-9
    d = res.eta[keep, :2] - res.setpoint[keep, :2]
    return float(np.hypot(d[:, 0], d[:, 1]).max())


@pytest.fixture(scope="module")
def runs():
    return {d: _run(d) for d in (0, 2, "inf")}


def test_late_detection_costs_what_it_costs(runs):
    e = {d: _horizontal_error(r[2], AT) for d, r in runs.items()}
    # detected at once the allocation compensates the stuck 20 N at once (≈ 1 cm while the
    # healthy thrusters' rotors spin up); two seconds of allocating as if it were healthy drift
    # the vehicle by decimetres (measured 0.011, 0.70 and 0.99 m)
    assert e[0] < 0.02, e
    assert e[2] > 10 * e[0], e
    assert e["inf"] >= e[2] - 1e-9, e
    # until the detection (t < 3 s) the late run is the never-detected one, step for step
    r2, rinf = runs[2][2], runs["inf"][2]
    before = r2.t < AT + 2.0 - 1e-9
    np.testing.assert_array_equal(r2.eta[before], rinf.eta[before])
    assert not np.array_equal(r2.eta[~before], rinf.eta[~before])


def test_allocation_learns_only_at_detection(runs):
    j = 0  # thruster_1
    for d, (_, sim, _) in runs.items():
        VN = sim.loop.VN
        assert VN[L.N_FKIND, j] == 1 and VN[L.N_FVAL, j] == STUCK  # the thruster is stuck in all
        if d == "inf":  # never told: the allocator still sees the healthy limits
            assert VN[L.N_LO, j] == VN[L.N_UMIN, j] and VN[L.N_HI, j] == VN[L.N_UMAX, j]
        else:
            assert VN[L.N_LO, j] == VN[L.N_HI, j] == STUCK


def test_summary_faults_say_when_detected(runs):
    h = 0.0005
    for d, (scn, _, res) in runs.items():
        (f,) = summarize(res, scn)["faults"]
        assert (f["thruster"], f["index"], f["kind"], f["value"], f["at"]) == (
            "thruster_1", 0, "stuck", STUCK, AT,
        )  # fmt: skip
        if d == "inf":
            assert f["detect_after"] is None and f["detected_at"] is None
        else:
            assert f["detect_after"] == d
            # the first physics step at or after at + detect_after
            assert f["detected_at"] == pytest.approx(math.ceil((AT + d) / h - 1e-6) * h, abs=1e-12)


def test_detect_after_is_checked(tmp_path):
    for bad in ("-1", "nan"):
        with pytest.raises(UvdpInputError, match=r"plant\.faults\[0\]\.detect_after"):
            load_scenario(SCN, [f"plant.faults.0.detect_after={bad}"])


def test_recording_marks_onset_and_detection(tmp_path, runs):
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    from uvdp_mj.interfaces.output import write_run
    from uvdp_mj.interfaces.rerun_sink import EVENTS

    scn, _, res = runs[2]
    out = write_run(res, scn, tmp_path / "run", rerun=True, plots=False)
    texts, times = [], []
    for c in RrdReader(out / "recording.rrd").stream().to_chunks():
        if c.entity_path != f"/{EVENTS}":
            continue
        batch = c.to_record_batch()
        col = [n for n in batch.schema.names if n.endswith(":text")][0]
        tcol = [n for n in batch.schema.names if n == "sim_time"][0]
        texts += [str(v[0]) for v in batch.column(col).to_pylist()]
        times += [v.total_seconds() if hasattr(v, "total_seconds") else v * 1e-9
                  for v in batch.column(tcol).to_pylist()]  # fmt: skip
    assert len(texts) == 2, texts
    assert "onset" in texts[0] and "thruster_1" in texts[0]
    assert "detected 2 s after onset" in texts[1]
    assert times == pytest.approx([AT, AT + 2.0], abs=1e-6)


def test_the_terminal_line_of_a_fault_says_when_it_was_detected():
    from uvdp_mj.simulation.metrics import format_recovery

    rec = {"peak_error": 0.2, "recovery_time": 4.1, "pre_fault_p95": 0.03, "rms_after": [0.1] * 6}
    base = {"thruster": "thruster_1", "kind": "off", "at": 30.0, "recovery": rec}
    assert "(off at 30 s, detected at 32 s)" in format_recovery({**base, "detected_at": 32.0})
    assert "(off at 30 s, never detected)" in format_recovery({**base, "detected_at": None})
    assert "(off at 30 s)" in format_recovery(base)
    assert "back inside after 4.1 s" in format_recovery(base)
