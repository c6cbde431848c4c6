"""Reliability of ``uvdp run`` under a real Ctrl-C (SIGINT): an interrupted run into a directory
that holds an earlier complete run leaves that run as it was, and no temporary or complete-looking
run directory behind; the exit code is the documented 130 (``uvdp_mj.interfaces.cli``: "130 interrupted")."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "models" / "rov6dof.xml"
EXIT_INTERRUPTED = 130

SCENARIO = f"""\
[scenario]
name = "sigint_run"
duration = 0.5
seed = 0

[vehicle]
model = "{MODEL}"

[plant.disturbance]
amplitude = [50, 50, 20, 10, 10, 20]
omega = 0.1

[reference]
setpoint = [0.5, 0.2, 0.3, 0, 0, 5]

[controller]
name = "pid"

[output]
rerun = false
plots = false
decimation = 100
"""


def _default_sigint():  # a backgrounded CI shell ignores SIGINT, and children inherit that
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("earlier", [True, False], ids=["over-an-earlier-run", "fresh"])
def test_sigint_during_run_keeps_the_earlier_run_and_leaves_nothing_behind(tmp_path, earlier):
    scn = tmp_path / "scn.toml"
    scn.write_text(SCENARIO)
    out = tmp_path / "runs" / "out"
    cmd = [sys.executable, "-m", "uvdp_mj.interfaces.cli", "run", str(scn), "--out", str(out)]
    before = None
    if earlier:
        first = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)
        assert first.returncode == 0, first.stderr
        before = _snapshot(out)
        assert "summary.json" in before
    out.parent.mkdir(exist_ok=True)
    # the same run, long enough that it is still running when the signal comes (3e6 steps)
    proc = subprocess.Popen(
        [*cmd, "--set", "scenario.duration=3000"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
        preexec_fn=_default_sigint,
    )  # fmt: skip
    try:
        # wait until the run is under way: its staging directory (a hidden sibling of out)
        # exists, i.e. the model is built and rows are being written; give up waiting after 60 s
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            if any(p.name.startswith(".") for p in out.parent.iterdir()):
                break
            time.sleep(0.05)
        time.sleep(0.5)  # well inside the loop (≈ 15 s of it at the least)
        assert proc.poll() is None, "the long run ended before the signal"
        os.kill(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == EXIT_INTERRUPTED, (proc.returncode, stdout, stderr)
    assert "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines()[-1] == "uvdp: interrupted", stderr
    # the earlier complete run is intact, byte for byte; nothing else is there
    if earlier:
        assert _snapshot(out) == before
    assert sorted(p.name for p in out.parent.iterdir()) == (["out"] if earlier else [])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
