"""Input that cannot be honoured is bad input (uvdp_mj.config.limits, uvdp_mj.simulation.output_size): a step count that overflows or
exceeds 2**40, and a recorded time series larger than the cap or the free disk space, exit 2 with
one line naming the file and the key, no traceback, nothing written."""

from __future__ import annotations

import shutil
from collections import namedtuple
from pathlib import Path

import pytest
from conftest import assert_input_error, uvdp

from uvdp_mj.config import limits
from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import cli
from uvdp_mj.simulation import output_size

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper_case.toml"
QUIET = ["--set", "output.rerun=false", "--set", "output.plots=false"]


# -- the step cap (scenario validation) ------------------------------------------------------------
# The keys' ranges (docs/SCENARIO.md: duration ≤ 1e7 s, timestep ≥ 1e-5 s) already bound a run to
# 1e12 steps, under the cap: a step count beyond it is refused by the range of the key that makes it.
@pytest.mark.parametrize(
    "sets, key, words",
    [
        (["scenario.duration=1e12"], "scenario.duration", "less than or equal to 1e7"),
        (["sim.timestep=1e-300"], "sim.timestep", "greater than or equal to 1e-5"),
        (["sim.timestep=1e-320"], "sim.timestep", "greater than or equal to 1e-5"),
        (["scenario.duration=1e300", "sim.timestep=1e-300"], "scenario.duration",
         "less than or equal to 1e7"),
    ],
)  # fmt: skip
def test_unhonourable_step_counts_exit_2_naming_the_key_and_write_nothing(
    tmp_path, sets, key, words
):
    out = tmp_path / "run"
    args = [a for s in sets for a in ("--set", s)]
    proc = uvdp("run", PAPER, "--out", out, *QUIET, *args, cwd=tmp_path)
    assert_input_error(proc, f"{PAPER}: {key}:", words)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_the_step_cap_is_exactly_2_to_the_40():
    assert limits.MAX_STEPS == 1_099_511_627_776
    # timestep 0.5 s: duration / timestep is exact in binary, so the cap's edge is exact
    limits.check_steps(2.0**39, 0.5, "f.toml")  # 2**40 steps: allowed
    with pytest.raises(UvdpInputError, match=r"scenario\.duration: .*1\.1e\+12 physics steps"):
        limits.check_steps(2.0**39 + 0.5, 0.5, "f.toml")  # 2**40 + 1 steps
    with pytest.raises(UvdpInputError, match=r"f.toml: sim\.timestep: .*inf physics steps"):
        limits.check_steps(1.0, 1e-320, "f.toml")
    # the ranges keep every valid scenario under it: the longest run at the finest step
    scn = load_scenario(
        PAPER,
        overrides={"sim.timestep": 1e-5, "sim.control_period": 1e-5, "scenario.duration": 1e7},
    )
    assert scn.scenario.duration / scn.sim.timestep <= limits.MAX_STEPS


def test_sweep_samples_meet_the_step_cap_too(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text(
        f'base = "{PAPER}"\nsamples = 2\n[parameters]\n'
        '"scenario.duration" = { uniform = [1e13, 1e14] }\n'
    )
    out = tmp_path / "out"
    proc = uvdp("sweep", sweep, "--out", out, cwd=tmp_path)
    assert_input_error(
        proc, str(sweep), "no valid sample", "scenario.duration", "less than or equal to 1e7"
    )
    assert not out.exists()


# -- the size estimate -------------------------------------------------------------------------------
@pytest.mark.parametrize("n_steps", [1, 6, 7, 50, 51, 100])
@pytest.mark.parametrize("decimation", [1, 3, 7, 10])
def test_record_rows_count_the_recorded_steps(n_steps, decimation):
    # the loop records step k when k % decimation == 0 or k is the last step (uvdp_mj.simulation.loop)
    expected = sum(1 for k in range(n_steps + 1) if k % decimation == 0 or k == n_steps)
    assert limits.record_rows(n_steps, decimation) == expected


def test_the_estimate_is_the_size_of_the_record_a_build_allocates():
    from uvdp_mj.simulation import sim

    scn = load_scenario(
        PAPER, overrides={"scenario.duration": 0.05, "output.decimation": 7, "output.rerun": False}
    )
    built = sim.build(scn)
    rec = built.loop.rec
    assert built.vehicle.n_thrusters == 8
    n_thr = 8  # models/rov6dof.xml
    n_int = rec.shape[1] - (1 + 13 * 6 + 3 * n_thr + 4)
    assert rec.shape[0] == 50 // 7 + 2  # steps 0, 7, …, 49 and the final step 50
    assert output_size.output_bytes(scn, n_thr, n_int) == rec.nbytes == rec.size * 8
    # the check uses the model's thrusters and no internals: a lower bound
    assert output_size.check_output_fits(scn, REPO, str(PAPER)) == output_size.output_bytes(
        scn, n_thr
    )


def test_an_output_over_the_cap_exits_2_naming_output_decimation(tmp_path):
    # 1e7 s (the longest run) at 1 ms (1e10 steps), every step recorded: ≈ 9 TB
    out = tmp_path / "run"
    proc = uvdp(
        "run", PAPER, "--out", out, *QUIET, "--set", "scenario.duration=1e7",
        "--set", "output.decimation=1", cwd=tmp_path,
    )  # fmt: skip
    rows, cols = 10**10 + 1, 1 + 78 + 24 + 4
    err = assert_input_error(proc, f"{PAPER}: scenario.duration:", "output.decimation = 1", "cap")
    assert f"{rows} rows × {cols} columns × 8 bytes" in err
    assert f"{rows * cols * 8 / 1e9:.3g} GB" in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


DiskUsage = namedtuple("DiskUsage", "total used free")


def test_an_output_larger_than_the_free_disk_exits_2_and_writes_nothing(
    tmp_path, monkeypatch, capsys
):
    scn = load_scenario(PAPER)
    size = 100_000 // 10 + 1  # rows: 100 s at 1 ms, every 10th step (100000 % 10 == 0)
    size *= (1 + 78 + 24 + 4) * 8
    seen = []

    def fake_usage(path):
        seen.append(Path(path))
        return DiskUsage(10**12, 10**12 - (size - 1), size - 1)  # one byte short

    monkeypatch.setattr(shutil, "disk_usage", fake_usage)
    out = tmp_path / "a" / "b" / "run"
    code = cli.main(["run", str(PAPER), "--out", str(out), *QUIET])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"uvdp: error: {PAPER}: scenario.duration: ")
    assert f"{(size - 1) / 1e9:.3g} GB free" in err and "output.decimation = 10" in err
    assert seen == [tmp_path.resolve()]  # the nearest existing ancestor of the run directory
    assert not (tmp_path / "a").exists()
    # one byte more and it fits: the estimate is exactly rows × columns × 8
    monkeypatch.setattr(shutil, "disk_usage", lambda p: DiskUsage(10**12, 0, size))
    assert output_size.check_output_fits(scn, out, str(PAPER)) == size
