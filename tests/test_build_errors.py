"""Bad input found only while the simulation is built (after the schema: the model file, the plant,
the faults, the controller's reset) is still bad input: ``uvdp run``, ``uvdp compare`` and
``uvdp sweep`` exit 2 with one line naming the file and the key, no traceback, and leave no output
directory (DESIGN.md §6). None of these tests replaces the build: every scenario here reaches the
real ``sim.build`` (issue 15).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from uvdp_mj.interfaces import cli
from uvdp_mj.simulation import loop

REPO = Path(__file__).resolve().parents[1]
ROV = REPO / "models" / "rov6dof.xml"

PID = 'name = "pid"'
DRFNN_THRUSTER = 'name = "drfnn"\n[controller.params]\ncompensator_at = "thruster"'


def _base(model: str, controller: str = PID, extra: str = "") -> str:
    return f"""\
[scenario]
name = "build_errors"
duration = 0.05

[sim]
timestep = 0.001
control_period = 0.001

[vehicle]
model = "{model}"

[reference]
setpoint = [0.1, 0, 0, 0, 0, 0]

[output]
rerun = false
plots = false
{extra}
[controller]
{controller}
"""


def _fault(i_thruster, kind: str = "off", value: str = "", at: float = 0.0) -> str:
    thr = f'"{i_thruster}"' if isinstance(i_thruster, str) else i_thruster
    return f'\n[[plant.faults]]\nthruster = {thr}\nat = {at}\nkind = "{kind}"\n{value}\n'


# -- model variants of rov6dof.xml, each valid enough to pass the schema (the file exists) -------
def _rov() -> str:
    return ROV.read_text()


MODELS = {
    "no_time_constant": lambda t: t.replace('user="-60 80 0.05"', 'user="-60 80 0"'),
    "no_thrusters": lambda t: re.sub(r"<actuator>.*?</actuator>", "", t, flags=re.S),
    "mjcf_error": lambda t: t.replace("</mujoco>", ""),
    "rank_4": lambda t: re.sub(r'\s*<motor name="thruster_[4-7]".*?/>', "", t),
    "no_free_body": lambda t: re.sub(
        r"<keyframe>.*?</keyframe>", "", t.replace('<freejoint name="root"/>', ""), flags=re.S
    ),
    "no_damping_numeric": lambda t: re.sub(r'<numeric name="damping_linear".*?/>', "", t),
    "bad_deadzone": lambda t: t.replace('user="-60 80 0.05"', 'user="5 80 0.05"'),
    "no_added_mass": lambda t: re.sub(r'<numeric name="added_mass".*?/>', "", t, flags=re.S),
}

# id: (model variant or None for rov6dof.xml, [controller] body, extra TOML, needles, compare list)
# every needle must appear in the one error line (with the scenario file's path)
CASES = {
    "fault_stuck_beyond_limits": (
        None, PID, _fault(0, "stuck", "value = 1e5"),
        ("plant.faults[0].value", "outside its limits"), "pid,smc",
    ),
    "fault_unknown_thruster_name": (
        None, PID, _fault("thruster_9"), ("plant.faults[0].thruster", "thruster_9"), "pid,smc",
    ),
    "fault_index_out_of_range": (
        None, PID, _fault(1) + _fault(8),
        ("plant.faults[1].thruster", "out of range", "give a name: 0 = 'thruster_0', ",
         "7 = 'thruster_7'"), "pid,smc",
    ),
    "thruster_deadzone_lower_count": (
        None, PID, '\n[plant.deadzone]\nlevel = "thruster"\nlower = [-1, -1, -1]\nupper = 1\n',
        ("plant.deadzone.lower", "1 or 8 values"), "pid,smc",
    ),
    "thruster_deadzone_upper_count": (
        None, PID, '\n[plant.deadzone]\nlevel = "thruster"\nlower = -1\nupper = [1, 1, 1, 1, 1]\n',
        ("plant.deadzone.upper", "1 or 8 values"), "pid,smc",
    ),
    "lag_without_time_constant": (
        "no_time_constant", PID, "\n[plant.thrusters]\nlag = true\n",
        ("plant.thrusters.lag", "time constant"), "pid,smc",
    ),
    "dof_deadzone_drfnn_at_thruster": (
        None, DRFNN_THRUSTER, '\n[plant.deadzone]\nlevel = "dof"\nlower = -10\nupper = 10\n',
        ("plant.deadzone.level", "'drfnn' commands thrusts"), "drfnn,pid",
    ),
    "dof_deadzone_open_loop_thrust": (
        None, 'name = "open_loop"\n[controller.params]\nthrust = [[0, 0, 0, 0, 0, 0, 0, 0, 0]]',
        '\n[plant.deadzone]\nlevel = "dof"\nlower = -10\nupper = 10\n',
        ("plant.deadzone.level", "'open_loop' commands thrusts"), "open_loop,pid",
    ),
    "drfnn_tau_width_count_dof": (
        None, 'name = "drfnn"\n[controller.params]\ntau_width = [1.0, 2.0, 3.0]', "",
        ("controller.params", "tau_width", "6 numbers"), "drfnn,pid",
    ),
    "drfnn_tau_width_count_thruster": (
        None, DRFNN_THRUSTER + "\ntau_width = [1, 2, 3, 4, 5, 6]",
        '\n[plant.deadzone]\nlevel = "thruster"\n',
        ("controller.params", "tau_width", "8 numbers"), "drfnn,pid",
    ),
    "open_loop_thrust_row_width": (
        None, 'name = "open_loop"\n[controller.params]\nthrust = [[0, 1, 2]]', "",
        ("controller.params", "thrust rows", "9 numbers"), "open_loop,pid",
    ),
    "model_mjcf_error": ("mjcf_error", PID, "", ("mjcf_error.xml", "MJCF error"), "pid,smc"),
    "model_without_thrusters": (
        "no_thrusters", PID, "", ("no_thrusters.xml", "no thrusters"), "pid,smc",
    ),
    "model_rank_deficient_tam": ("rank_4", PID, "", ("rank_4.xml", "rank 4"), "pid,smc"),
    "model_without_free_body": (
        "no_free_body", PID, "", ("no_free_body.xml", "free joint"), "pid,smc",
    ),
    "model_missing_numeric": (
        "no_damping_numeric", PID, "", ("no_damping_numeric.xml", "damping_linear"), "pid,smc",
    ),
    "model_bad_thruster_deadzone": (
        "bad_deadzone", PID, "", ("bad_deadzone.xml", "dead-zone"), "pid,smc",
    ),
}  # fmt: skip

#: found by these tests as a bug (a KeyError traceback), fixed: describe() checks the model first
CASES.update(
    {
        "model_missing_numeric_with_override": (
            "no_added_mass",
            PID,
            "\n[vehicle.overrides]\nadded_mass_scale = 1.1\n",
            ("no_added_mass.xml", "added_mass"),
            "pid,smc",
        ),
    }
)


def _params():
    return [pytest.param(k, id=k) for k in CASES]


def _case(key: str) -> tuple:
    return CASES[key]


def write_case(folder: Path, key: str) -> tuple[Path, tuple[str, ...], str]:
    """The scenario file of a case in ``folder``: (path, needles, compare controllers)."""
    variant, controller, extra, needles, controllers = _case(key)
    folder.mkdir(parents=True, exist_ok=True)
    model = ROV
    if variant is not None:
        model = folder / f"{variant}.xml"
        model.write_text(MODELS[variant](_rov()))
    p = folder / "scn.toml"
    p.write_text(_base(str(model), controller, extra))
    return p, needles, controllers


def write_sweep(folder: Path, base: str = "scn.toml", samples: int = 2, params: str = "") -> Path:
    params = params or '"plant.disturbance.omega" = { uniform = [0.01, 0.1] }'
    p = folder / "sweep.toml"
    p.write_text(f'base = "{base}"\nsamples = {samples}\nseed = 0\n[parameters]\n{params}\n')
    return p


def one_error_line(err: str, *needles: str, allowed=()) -> str:
    """The single ``uvdp: error:`` line of ``err``; any other line must match ``allowed``."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    errors = [ln for ln in lines if ln.startswith("uvdp: error: ")]
    assert len(errors) == 1, err
    others = [ln for ln in lines if ln not in errors]
    assert all(any(re.fullmatch(a, ln) for a in allowed) for ln in others), err
    assert lines[-1] == errors[0], err
    for n in needles:
        assert n in errors[0], (n, errors[0])
    return errors[0]


@pytest.fixture
def quiet_compile(monkeypatch):
    """No "compiling the closed loop" note (it depends on the JIT cache; tested on its own below)."""
    monkeypatch.setattr(loop, "compiled_loop_cached", lambda *a: True)


def _assert_nothing_written(runs: Path) -> None:
    # no output directory, no hidden temporary directory next to it
    assert runs.is_dir() and sorted(p.name for p in runs.iterdir()) == []


# -- uvdp run / compare / sweep, in-process ----------------------------------------------------------
@pytest.mark.parametrize("key", _params())
def test_run_exits_2(tmp_path, capsys, quiet_compile, key):
    p, needles, _ = write_case(tmp_path, key)
    runs = tmp_path / "runs"
    runs.mkdir()
    rc = cli.main(["run", str(p), "--out", str(runs / "out"), "--no-plots", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == 2, (rc, cap.out, cap.err)
    assert cap.out == ""
    assert len(cap.err.strip().splitlines()) == 1, cap.err
    one_error_line(cap.err, str(p), *needles)
    _assert_nothing_written(runs)


@pytest.mark.parametrize("key", _params())
def test_compare_exits_2(tmp_path, capsys, quiet_compile, key):
    p, needles, controllers = write_case(tmp_path, key)
    runs = tmp_path / "runs"
    runs.mkdir()
    argv = ["compare", str(p), "--controllers", controllers, "--out", str(runs / "out")]
    rc = cli.main([*argv, "--no-plots", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == 2, (rc, cap.out, cap.err)
    assert cap.out == ""
    one_error_line(cap.err, str(p), *needles)
    _assert_nothing_written(runs)


@pytest.mark.parametrize("key", _params())
def test_sweep_exits_2(tmp_path, capsys, quiet_compile, key):
    p, needles, _ = write_case(tmp_path, key)
    sweep = write_sweep(tmp_path)
    runs = tmp_path / "runs"
    runs.mkdir()
    rc = cli.main(["sweep", str(sweep), "--out", str(runs / "out")])
    cap = capsys.readouterr()
    assert rc == 2, (rc, cap.out, cap.err)
    assert len(cap.err.strip().splitlines()) == 1, cap.err
    one_error_line(cap.err, str(sweep), p.name, *needles)
    _assert_nothing_written(runs)


def test_sweep_build_error_in_some_samples_gives_invalid_rows(tmp_path, capsys, quiet_compile):
    """A sampled value that only the build rejects makes that sample's row "invalid" (its message
    naming the key); the others run; the sweep exits 1 (not every sample passed)."""
    from uvdp_mj.config.scenario import load_sweep

    (tmp_path / "scn.toml").write_text(_base(str(ROV), PID, _fault(1, at=0.04)))
    sweep = write_sweep(
        tmp_path, samples=4, params='"plant.faults.0.thruster" = { choice = [1, 99] }'
    )
    drawn = [ov["plant.faults.0.thruster"] for ov in load_sweep(sweep).draw()]
    assert set(drawn) == {1, 99}, drawn  # the campaign has both kinds of sample
    out = tmp_path / "out"
    rc = cli.main(["sweep", str(sweep), "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 1, (rc, cap.out, cap.err)
    assert "Traceback" not in cap.err
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["plant.faults.0.thruster"] for r in rows] == drawn
    for r in rows:
        if r["plant.faults.0.thruster"] == 99:
            assert r["status"] == "invalid" and r["passed"] is False, r
            assert "plant.faults[0].thruster" in r["error"] and "out of range" in r["error"], r
            assert r["final_pose_error_x"] is None
        else:
            # the base has no [expect]: a sample that ran says "finished" (metrics.summarize)
            assert r["status"] == "finished" and r["passed"] is True and r["error"] == "", r
    agg = json.loads((out / "aggregate.json").read_text())
    assert agg["status_counts"] == {"finished": drawn.count(1), "invalid": drawn.count(99)}


def test_sweep_invalid_row_names_the_base_file(tmp_path):
    from uvdp_mj.studies.sweep import sweep_sample

    p = tmp_path / "scn.toml"
    p.write_text(_base(str(ROV), PID, _fault(1, at=0.04)))
    row = sweep_sample(str(p), {"plant.faults.0.thruster": 99}, 0)
    assert row["status"] == "invalid" and "plant.faults[0].thruster" in row["error"]
    assert str(p) in row["error"], row["error"]


# -- found by these tests as bugs, fixed: every simulation is built before anything runs ------------
def test_compare_error_in_a_later_controller_writes_nothing(tmp_path, capsys, quiet_compile):
    p, needles, _ = write_case(tmp_path, "drfnn_tau_width_count_dof")
    runs = tmp_path / "runs"
    runs.mkdir()
    argv = ["compare", str(p), "--controllers", "pid,drfnn", "--out", str(runs / "out")]
    rc = cli.main([*argv, "--no-plots", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == 2, (rc, cap.out, cap.err)
    one_error_line(cap.err, str(p), *needles)
    _assert_nothing_written(runs)


@pytest.mark.parametrize(
    "key, flags",
    [("fault_unknown_thruster_name", ["--no-plots", "--no-rerun"]), ("model_mjcf_error", [])],
)
def test_compare_stderr_is_one_line(tmp_path, capsys, quiet_compile, key, flags):
    p, needles, controllers = write_case(tmp_path, key)
    if not flags:  # figures and a recording asked for
        p.write_text(p.read_text().replace("rerun = false\nplots = false\n", ""))
    (tmp_path / "runs").mkdir()
    argv = ["compare", str(p), "--controllers", controllers, "--out", str(tmp_path / "runs/o")]
    assert cli.main([*argv, *flags]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    one_error_line(err, str(p), *needles)


def test_run_stderr_is_one_line_with_a_cold_jit_cache(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(loop, "compiled_loop_cached", lambda *a: False)
    p, needles, _ = write_case(tmp_path, "fault_unknown_thruster_name")
    assert cli.main(["run", str(p), "--out", str(tmp_path / "o"), "--no-plots"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err


def test_bench_build_error_names_the_file(tmp_path, capsys, quiet_compile):
    p, needles, _ = write_case(tmp_path, "fault_unknown_thruster_name")
    assert cli.main(["bench", str(p), "--repeats", "1"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    one_error_line(err, str(p), *needles)


def test_run_without_flags_and_a_compare_variant(tmp_path, capsys, quiet_compile):
    """Figures and recording requested: the build error still comes first, alone. And an
    ``[output.compare]`` variant whose overrides only the build rejects is bad input too."""
    p, needles, _ = write_case(tmp_path, "model_without_thrusters")
    text = p.read_text().replace("rerun = false\nplots = false\n", "")
    p.write_text(text)
    runs = tmp_path / "runs"
    runs.mkdir()
    assert cli.main(["run", str(p), "--out", str(runs / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    one_error_line(err, str(p), *needles)
    # the main run is valid; its variant's thruster dead-zone has 2 values for 8 thrusters
    variant = (
        "compare = { bad = ['plant.deadzone.level=\"thruster\"', 'plant.deadzone.lower=[-1, -1]'] }"
    )
    q = tmp_path / "variant.toml"
    q.write_text(_base(str(ROV), PID, variant + "\n"))
    rc = cli.main(["run", str(q), "--out", str(runs / "out"), "--no-plots", "--no-rerun"])
    cap = capsys.readouterr()
    assert rc == 2, (rc, cap.out, cap.err)
    assert len(cap.err.strip().splitlines()) == 1, cap.err
    one_error_line(cap.err, str(q), "plant.deadzone.lower", "1 or 8 values")
    _assert_nothing_written(runs)


# -- end to end, in a subprocess ---------------------------------------------------------------------
#: the JIT note depends on the cache state (the in-process test above holds it to one line)
COMPILE_NOTE = r"uvdp: compiling the closed loop .*"


@pytest.mark.parametrize(
    "command, key",
    [("run", "fault_stuck_beyond_limits"), ("compare", "dof_deadzone_drfnn_at_thruster")],
)
def test_end_to_end_exits_2(tmp_path, command, key):
    p, needles, controllers = write_case(tmp_path, key)
    runs = tmp_path / "runs"
    runs.mkdir()
    extra = ["--controllers", controllers] if command == "compare" else []
    proc = subprocess.run(
        [sys.executable, "-m", "uvdp_mj.interfaces.cli", command, str(p), *extra, "--out", str(runs / "out")],
        capture_output=True, text=True, cwd=tmp_path, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stdout == ""
    one_error_line(proc.stderr, str(p), *needles, allowed=(COMPILE_NOTE,))
    _assert_nothing_written(runs)
