"""The ``uvdp`` command line: exit codes, one-line errors, run/compare/list/model."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import BASE_TOML, REPO, THRUSTERS, Analytic, assert_input_error, make_result, uvdp

import uvdp_mj
from uvdp_mj.interfaces import cli
from uvdp_mj.interfaces.commands import common
from uvdp_mj.simulation import store


def _scenario(tmp_path: Path, text: str = BASE_TOML, controller: str | None = "pid") -> Path:
    """A scenario file; ``controller`` replaces the dummy controller (None: keep it, params too)."""
    (tmp_path / "dummy_model.xml").write_text("<mujoco/>\n")
    if controller is not None:
        block = 'name = "dummy"\n[controller.params]\ngain = 2.0'
        text = text.replace(block, f'name = "{controller}"')
    p = tmp_path / "scn.toml"
    p.write_text(text)
    return p


# -- bad input → exit 2, one line, no traceback ------------------------------------------------
def test_unknown_key(tmp_path):
    p = _scenario(tmp_path, BASE_TOML.replace("seed = 3", "seed = 3\nsede = 4"))
    assert_input_error(uvdp("run", p), str(p), "scenario.sede", "unknown key")


def test_out_of_range_nested(tmp_path):
    p = _scenario(tmp_path, BASE_TOML.replace("mass_scale = 1.1", "mass_scale = -1.1"))
    assert_input_error(uvdp("run", p, "--no-plots"), str(p), "vehicle.overrides.mass_scale")


def test_bad_set_value_and_syntax(tmp_path):
    p = _scenario(tmp_path)
    assert_input_error(uvdp("run", p, "--set", "sim.timestep=-1"), "sim.timestep")
    assert_input_error(uvdp("run", p, "--set", "sim.timestep"), "expected KEY=VALUE")
    err = assert_input_error(
        uvdp("run", p, "--set", "scenario.duration=__import__('os').system('echo pwned')"),
        "scenario.duration",
    )
    assert "pwned" not in err.replace("echo pwned", "")


@pytest.mark.parametrize(
    "name, value, where, needle",
    [
        ("Ki", '"400"', "Ki", "an array"),  # a string is neither a number nor coerced into one
        ("Ki", '[1, 2, "x", 4, 5, 6]', "Ki[2]", "expected a number"),
        ("Kp", "[1, 2, true, 4, 5, 6]", "Kp[2]", "expected a number"),  # no bool → 1.0
        ("frame", "abc", "frame:", "must be"),  # --set: not TOML, so the string "abc"; then Params
        ("frame", "3", "frame", "expected a string"),
    ],
)  # fmt: skip
def test_controller_params_are_typed_strictly(tmp_path, name, value, where, needle):
    p = _scenario(tmp_path)  # the PID
    proc = uvdp("run", p, "--out", tmp_path / "run", "--set", f"controller.params.{name}={value}")
    assert_input_error(proc, str(p), f"controller.params.{where}", needle)


def test_fault_after_the_end_is_a_one_line_warning(tmp_path):
    model = REPO / "models" / "rov6dof.xml"
    text = BASE_TOML.replace('"dummy_model.xml"', f'"{model}"').replace('"thr5"', '"thruster_5"')
    p = _scenario(tmp_path, text)  # faults at 3 s and 4 s
    proc = uvdp("run", p, "--out", tmp_path / "run", "--no-plots", "--no-rerun",
                "--set", "scenario.duration=3.5")  # fmt: skip
    # 1: the run finishes (status ok) but misses the 1 cm [expect] limit 3.5 s into a 5 m step
    assert proc.returncode == 1, proc.stderr
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "expectation_failed"
    warn = [ln for ln in proc.stderr.splitlines() if ln.startswith("uvdp: warning:")]
    # the fault that never happens, and the [expect] limits written for the file's 5 s
    fault = [w for w in warn if "plant.faults[1].at = 4 s" in w and "never happens" in w]
    expect = [w for w in warn if ": expect.duration: scenario.duration is overridden (3.5 s)" in w]
    assert len(warn) == 2 and len(fault) == 1 and len(expect) == 1, warn
    # summary.json keeps the scenario's load-time warnings (the fault's is the build's)
    assert s["warnings"] == [expect[0].removeprefix("uvdp: warning: ")]


def test_unknown_controller(tmp_path):
    p = _scenario(tmp_path, controller="nonexistent")
    assert_input_error(uvdp("run", p), "controller.name", "unknown controller")
    q = _scenario(tmp_path)
    assert_input_error(uvdp("compare", q, "--controllers", "pid,bogus"), "bogus")


def test_toml_syntax_error(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[scenario\nname = 1\n")
    assert_input_error(uvdp("run", p), str(p), "TOML syntax error", "line 1")


def test_missing_files(tmp_path):
    assert_input_error(uvdp("run", tmp_path / "nope.toml"), "nope.toml", "not found")
    assert_input_error(uvdp("model", tmp_path / "nope.xml"), "nope.xml", "not found")
    assert_input_error(uvdp("bench", tmp_path / "nope.toml"), "nope.toml", "not found")


def test_bad_usage():
    assert_input_error(uvdp("frobnicate"), "invalid choice")
    assert_input_error(uvdp("run"), "required")
    assert_input_error(uvdp("compare", "x.toml"), "--controllers")


def test_bad_model_file(tmp_path):
    from test_model import BOX_MOTORS, _write

    bad = tmp_path / "bad.xml"  # MuJoCo's own compile error, passed on in one line
    bad.write_text("<mujoco><worldbody><body><freejoint/></body></worldbody></mujoco>")
    assert_input_error(uvdp("model", bad), str(bad), "MJCF error")
    bare = _write(tmp_path, "no_actuators.xml")
    assert_input_error(uvdp("model", bare), str(bare), "no thrusters")
    sites = "".join(  # six parallel thrusters: the TAM has rank 3
        f'\n      <site name="t{j}" pos="0 {0.1 * j} {0.05 * j * j}" zaxis="1 0 0"/>'
        for j in range(6)
    )
    parallel = _write(tmp_path, "parallel.xml", sites, BOX_MOTORS)
    assert_input_error(uvdp("model", parallel), str(parallel), "rank 3")


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("seed = 3", 'seed = "three"', "scenario.seed"),  # wrong type
        ("lower = -300.0", "lower = 10.0", "plant.deadzone.lower"),  # lower dead-zone > 0
        ("timestep = 0.001", "timestep = 0.0", "sim.timestep"),  # non-positive timestep
        ("control_period = 0.002", "control_period = 0.0015", "sim.control_period"),
        ('model = "dummy_model.xml"', 'model = "nowhere.xml"', "vehicle.model"),  # missing file
    ],
    ids=["wrong_type", "lower_deadzone_positive", "zero_timestep", "period_not_multiple",
         "missing_model"],
)  # fmt: skip
def test_bad_scenario_values_exit_2_naming_the_key(tmp_path, old, new, key):
    assert old in BASE_TOML
    p = _scenario(tmp_path, BASE_TOML.replace(old, new))
    out = tmp_path / "run"
    assert_input_error(uvdp("run", p, "--out", out), str(p), key)
    assert not out.exists()


# -- list / model ---------------------------------------------------------------------------------
def test_list_shows_controllers_and_scenarios():
    proc = uvdp("list")
    assert proc.returncode == 0, proc.stderr
    for name in ("drfnn", "pid", "smc", "open_loop"):
        assert name in proc.stdout
    assert "controllers:" in proc.stdout and "scenarios" in proc.stdout


def test_list_scenario_folder(tmp_path):
    (tmp_path / "a.toml").write_text(
        '[scenario]\nname = "a"\nduration = 5\ndescription = "first"\n[controller]\nname = "pid"\n'
    )
    (tmp_path / "s.toml").write_text('base = "a.toml"\nsamples = 10\n')
    (tmp_path / "bad.toml").write_text("[x\n")
    items = {it["file"]: it for it in cli.list_scenarios(tmp_path)}
    assert items["a.toml"]["name"] == "a" and items["a.toml"]["controller"] == "pid"
    assert items["s.toml"]["kind"] == "sweep"
    assert "error" in items["bad.toml"]


def test_list_shows_every_scenario_folder(capsys):
    """Every folder of scenarios/ that holds a TOML file, with its count and file names."""
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    folders = cli.scenario_folders(cli.SCENARIO_DIR)
    for name in ("suite", "robustness", "bluerov2", "waves", "sweeps", "long"):
        assert name in folders, name
    for rel, items in folders.items():
        if rel:
            assert f"  {rel}/ (" in out, rel
        for it in items:
            assert it["file"] in out, it
    n_robust = len(list((cli.SCENARIO_DIR / "robustness").glob("*.toml")))
    assert n_robust >= 15 and f"robustness/ ({n_robust} scenarios)" in out
    assert "sweeps/ (2 sweeps)" in out


def test_list_counts_a_nested_folder(tmp_path, capsys):
    (tmp_path / "deep" / "er").mkdir(parents=True)
    (tmp_path / "deep" / "er" / "a.toml").write_text(
        '[scenario]\nname = "a"\nduration = 5\n[controller]\nname = "pid"\n'
    )
    (tmp_path / "deep" / "er" / "s.toml").write_text('base = "a.toml"\nsamples = 3\n')
    (tmp_path / "empty").mkdir()
    assert list(cli.scenario_folders(tmp_path)) == ["", "deep/er"]
    assert cli.main(["list", "--dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "  (none)" in out and "deep/er/ (1 scenario, 1 sweep)" in out and "empty" not in out


def test_keys_prints_the_key_reference(capsys):
    from uvdp_mj.config import keyref

    assert cli.main(["keys"]) == 0
    assert capsys.readouterr().out == (REPO / "docs" / "SCENARIO.md").read_text(encoding="utf-8")
    assert cli.main(["keys", "plant.waves"]) == 0
    out = capsys.readouterr().out
    assert out == keyref.render("plant.waves")
    assert "| `plant.waves.hs` | float | m | required | [0, 30] |" in out
    assert "plant.current" not in out and "## [plant.waves]" in out
    assert cli.main(["keys", "plant.faults.0.thruster"]) == 0
    assert "`plant.faults[i].thruster`" in capsys.readouterr().out


def test_keys_of_an_unknown_prefix_is_exit_2_with_a_guess(capsys):
    assert cli.main(["keys", "plant.wave"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err
        == "uvdp: error: keys: no scenario key or table 'plant.wave' (did you mean plant.waves?)"
    )


def test_run_takes_plots_and_rerun_both_ways():
    parse = cli.build_parser().parse_args
    a = parse(["run", "x.toml"])
    assert (a.plots, a.rerun) == (None, None)  # the file's output.plots / output.rerun
    a = parse(["run", "x.toml", "--plots", "--no-rerun"])
    assert (a.plots, a.rerun) == (True, False)
    a = parse(["run", "x.toml", "--no-plots", "--rerun"])
    assert (a.plots, a.rerun) == (False, True)


def test_run_plots_overrides_the_file(tmp_path, fake_sim, dummy_controller):
    p = _scenario(tmp_path, controller="dummy")
    out = tmp_path / "out"
    args = ["run", str(p), "--out", str(out), "--no-rerun", "--set", "output.plots=false"]
    cli.main([*args, "--plots"])
    assert len(list((out / "figures").glob("*.png"))) == 5
    cli.main([*args])
    assert not (out / "figures").exists()


def test_model_json():
    proc = uvdp("model", REPO / "models" / "rov6dof.xml", "--json")
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(proc.stdout)
    assert rep["mass"] > 0 and len(rep["thrusters"]) == len(rep["tam"][0])


# -- run / compare in-process with a synthetic result (no physics needed) -----------------------
@pytest.fixture
def fake_sim(monkeypatch):
    calls = []

    def result(scn):
        tau = 1.0 if scn.controller.name == "pid" else 3.0
        r = make_result(Analytic(duration=scn.scenario.duration, tau=tau))
        r.controller = scn.controller.name
        return r

    def fake(scn, source, prepared=None, sink=None, max_rows=None):
        calls.append(scn)
        r = result(scn)
        if sink is not None:  # a streamed `uvdp run`: the rows go to timeseries.parquet
            sink.append_arrays(r.arrays())
        return r

    def build(scn, source, record="memory"):  # nothing to build: no physics
        layout, sizes = store.layout_of(result(scn))
        thrusters = [SimpleNamespace(name=n) for n in THRUSTERS]
        return SimpleNamespace(
            layout=layout, internal_sizes=sizes, vehicle=SimpleNamespace(thrusters=thrusters),
            n_steps=round(scn.scenario.duration / scn.sim.timestep),
            rec_every=scn.output.decimation,
        )  # fmt: skip

    monkeypatch.setattr(common, "simulate", fake)
    monkeypatch.setattr(common, "build", build)
    return calls


def test_run_writes_directory_and_exit_code(tmp_path, fake_sim, capsys, dummy_controller):
    p = _scenario(tmp_path, controller="dummy")  # 10 s: τ = 3 s leaves ≈ 0.18 m / 0.18°
    out = tmp_path / "out"
    assert cli.main(["run", str(p), "--out", str(out), "--no-rerun", "--no-plots"]) == 1
    text = capsys.readouterr().out
    assert "status: expectation_failed" in text and "summary.json" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "expectation_failed"
    rc = cli.main(
        [
            "run",
            str(p),
            "--out",
            str(out),
            "--no-rerun",
            "--no-plots",
            "--set",
            "expect.final_pose_error_max=[1, 1, 1, 1, 1, 1]",
        ]
    )
    assert rc == 0
    assert json.loads((out / "summary.json").read_text())["passed"] is True


def test_summary_names_each_faults_thruster(tmp_path, fake_sim, dummy_controller):
    """A fault by index (BASE_TOML: thruster = 2) is recorded with the thruster it disabled."""
    p = _scenario(tmp_path, controller="dummy")
    out = tmp_path / "out"
    cli.main(["run", str(p), "--out", str(out), "--no-rerun", "--no-plots"])
    faults = json.loads((out / "summary.json").read_text())["faults"]
    assert [(f["thruster"], f["index"], f["given"]) for f in faults] == [
        (THRUSTERS[2], 2, 2), ("thr5", 5, "thr5"),
    ]  # fmt: skip
    assert [(f["at"], f["kind"], f["value"]) for f in faults] == [(3.0, "off", None),
                                                                  (4.0, "efficiency", 0.5)]  # fmt: skip


def test_run_default_out_dir(tmp_path, fake_sim, monkeypatch, dummy_controller):
    p = _scenario(tmp_path, controller="dummy")
    monkeypatch.chdir(tmp_path)
    assert cli.main(["run", str(p), "--no-rerun", "--no-plots"]) == 1  # as above: τ = 3 s
    assert (tmp_path / "runs" / "unit_case" / "summary.json").is_file()


def test_compare(tmp_path, fake_sim, capsys, dummy_controller):
    p = _scenario(tmp_path, BASE_TOML.replace("gain = 2.0", "gain = 3.0"), controller=None)
    out = tmp_path / "cmp"
    rc = cli.main(
        ["compare", str(p), "--controllers", "dummy,pid", "--out", str(out), "--no-rerun"]
    )
    # 1: the scenario's own controller (τ = 3 s) misses its [expect]
    assert rc == 1
    assert [s.controller.name for s in fake_sim] == ["dummy", "pid"]
    assert fake_sim[0].controller.params == {"gain": 3.0}  # the scenario's own controller
    assert fake_sim[1].controller.params == {}  # the others start from their defaults
    # ... and are held to the scenario's [expect] as well: the limits are the task's (issue 30)
    assert fake_sim[0].expect.final_pose_error_max is not None
    assert fake_sim[1].expect == fake_sim[0].expect
    # every controller's run has its own figures (Fig. 8: its inputs); the scenario's own table
    # is labelled as such ("dummy (scenario)", run directory dummy_scenario)
    for c in ("dummy_scenario", "pid"):
        assert len(list((out / c / "figures").glob("*.png"))) == 5
    data = json.loads((out / "compare.json").read_text())
    assert [r["controller"] for r in data["rows"]] == ["dummy (scenario)", "pid"]
    assert [(r["status"], r["passed"]) for r in data["rows"]] == [
        ("expectation_failed", False),
        ("ok", True),  # held to the same [expect], and meets it
    ]
    assert (out / "dummy_scenario" / "summary.json").is_file()
    assert (out / "pid" / "summary.json").is_file()
    assert len(list((out / "figures").glob("*.png"))) == 5
    assert "pid" in capsys.readouterr().out


def test_compare_label_means_what_ran(tmp_path, fake_sim, capsys):
    """``pid:default`` runs the preset ``default`` — not the scenario's own [controller.params]
    under that label (issue 24 item 4); ``pid`` alone is the scenario's own table, its own row
    ``pid (scenario)`` held to the scenario's [expect]."""
    block = 'name = "dummy"\n[controller.params]\ngain = 2.0'
    own = 'name = "pid"\npreset = "default"\n[controller.params]\nKp = [1, 2, 3, 4, 5, 6]'
    p = _scenario(tmp_path, BASE_TOML.replace(block, own), controller=None)
    out = tmp_path / "cmp"
    argv = ["compare", str(p), "--controllers", "pid:default,pid", "--out", str(out), "--no-rerun",
            "--no-plots"]  # fmt: skip
    cli.main(argv)
    preset_run, own_run = fake_sim
    assert preset_run.controller.preset == "default" and dict(preset_run.controller.params) == {}
    assert preset_run.expect == own_run.expect  # every row is held to the [expect]
    assert own_run.controller.preset == "default"
    assert dict(own_run.controller.params) == {"Kp": [1, 2, 3, 4, 5, 6]}
    assert own_run.expect.final_pose_error_max is not None
    data = json.loads((out / "compare.json").read_text())
    assert [r["controller"] for r in data["rows"]] == ["pid:default", "pid (scenario)"]
    assert all(isinstance(r["passed"], bool) for r in data["rows"])  # each its own verdict
    assert sorted(data["runs"]) == ["pid (scenario)", "pid:default"]
    assert (out / "pid_default" / "summary.json").is_file()
    assert (out / "pid_scenario" / "summary.json").is_file()
    text = capsys.readouterr().out
    assert "pid (scenario)" in text and "pid:default" in text
    # a scenario whose own table is exactly the preset: pid:default is that table, [expect] kept
    fake_sim.clear()
    q = _scenario(tmp_path, BASE_TOML.replace(block, 'name = "pid"\npreset = "default"'), None)
    cli.main(["compare", str(q), "--controllers", "pid:default", "--out", str(tmp_path / "c2"),
              "--no-rerun", "--no-plots"])  # fmt: skip
    assert fake_sim[0].expect.final_pose_error_max is not None
    rows = json.loads((tmp_path / "c2" / "compare.json").read_text())["rows"]
    assert rows[0]["controller"] == "pid:default" and "passed" in rows[0]


def test_interrupt_exits_130_without_run_dir(tmp_path, monkeypatch, fake_sim, dummy_controller):
    import uvdp_mj.interfaces.figures

    p = _scenario(tmp_path, controller="dummy")
    out = tmp_path / "runs" / "x"

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    simulate = common.simulate  # the fixture's fake (it streams its rows)
    monkeypatch.setattr(common, "simulate", interrupted)
    assert cli.main(["run", str(p), "--out", str(out)]) == 130
    assert not out.exists()
    monkeypatch.setattr(common, "simulate", simulate)
    monkeypatch.setattr(uvdp_mj.interfaces.figures, "write_figures", interrupted)
    import uvdp_mj.interfaces.render  # a streamed run draws in a child process: interrupt it there too

    monkeypatch.setattr(uvdp_mj.interfaces.render, "draw_in_child", interrupted)
    assert cli.main(["run", str(p), "--out", str(out), "--no-rerun"]) == 130
    assert not out.exists() and list(out.parent.iterdir()) == []


# -- the real thing (needs the simulation) ---------------------------------------------------------
def test_run_paper_case_short(tmp_path):
    scn = REPO / "scenarios" / "paper_case.toml"
    out = tmp_path / "run"
    proc = uvdp(
        "run", scn, "--out", out, "--set", "scenario.duration=0.5", "--no-plots", timeout=600
    )
    # 1: the run is fine but 0.5 s into a 5 m step it misses the paper case's 1 cm [expect]
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "expectation_failed"
    assert s["n_steps"] == 500 and s["scenario"] == "paper_case"
    assert (out / "recording.rrd").stat().st_size > 0
    assert s["controller_params"]["sigma"] == 6.2 and s["controller_params"]["mu"] == 1.0
    # the DRFNN's internals are exported every recorded step, and eq. 36 rebuilds the command
    # from them: τ = λ K e + û_r + u_s + τ_F (+ b̂, zero here), e in m and deg
    z = uvdp_mj.load_timeseries(out)
    names = ("u_r", "u_s", "tau_F", "d_hat_plus", "d_hat_minus", "Delta_hat", "delta", "W_norm",
             "WR_norm", "b_hat")  # fmt: skip
    for name in names:
        assert z[f"ctrl_{name}"].shape == (51, 6), name
    assert np.all(z["ctrl_delta"] > 0) and np.all(z["ctrl_b_hat"] == 0)
    e = z["e"].copy()
    e[:, 3:] = np.degrees(e[:, 3:])
    K = np.array(s["controller_params"]["K"])
    rebuilt = 0.7 * K * e + sum(z[f"ctrl_{n}"] for n in ("u_r", "u_s", "tau_F", "b_hat"))
    np.testing.assert_allclose(rebuilt, z["tau_cmd"], rtol=1e-12, atol=1e-9)


# -- sweep -----------------------------------------------------------------------------------------
def test_sweep_in_process(tmp_path, monkeypatch, dummy_controller, capsys):
    import pyarrow.parquet as pq

    from uvdp_mj.simulation import sim

    def fake_run(scn, progress=None):
        r = make_result(
            Analytic(duration=scn.scenario.duration, tau=scn.vehicle.overrides.mass_scale)
        )
        r.controller = scn.controller.name
        return r

    monkeypatch.setattr(sim, "run", fake_run)
    monkeypatch.setattr(sim, "build", lambda scn: None)  # the up-front build check: no physics
    _scenario(tmp_path, controller=None)
    sweep = tmp_path / "sw.toml"
    sweep.write_text(
        'base = "scn.toml"\nsamples = 6\nseed = 2\n[parameters]\n'
        '"vehicle.overrides.mass_scale" = { uniform = [0.5, 2.0] }\n'
        '"plant.disturbance.omega" = { choice = [0.05, 1] }\n'
        '"controller.params.gain" = { normal = [1.0, 2.0] }\n'  # some draws are invalid (≤ 0)
    )
    out = tmp_path / "sweep_out"
    rc = cli.main(["sweep", str(sweep), "--out", str(out)])
    # 1: not every sample passed (the normal draws of gain include invalid ones, checked below)
    assert rc == 1
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [r["index"] for r in table] == list(range(6))
    assert all(r["plant.disturbance.omega"] in (0.05, 1.0) for r in table)
    statuses = {r["status"] for r in table}
    assert statuses <= {"ok", "expectation_failed", "invalid"} and "invalid" in statuses
    for r in table:
        if r["status"] == "invalid":
            assert "controller.params" in r["error"] and r["final_pose_error_x"] is None
        else:
            assert r["final_pose_error_x"] is not None
    agg = json.loads((out / "aggregate.json").read_text())
    assert agg["samples"] == 6 and sum(agg["status_counts"].values()) == 6
    assert "final_pose_error_x" in agg["metrics"]
    assert "results.parquet" in capsys.readouterr().out
    # same file, same campaign
    out2 = tmp_path / "again"
    assert cli.main(["sweep", str(sweep), "--out", str(out2)]) == 1
    assert pq.read_table(out2 / "results.parquet").to_pylist() == table


def test_sweep_bad_input(tmp_path, dummy_controller):
    _scenario(tmp_path, controller="pid")
    sweep = tmp_path / "sw.toml"
    sweep.write_text(
        'base = "scn.toml"\nsamples = 2\n[parameters]\n"plant.bogus" = { uniform = [0, 1] }\n'
    )
    assert_input_error(uvdp("sweep", sweep), "no valid sample", "plant.bogus", "unknown key")
    assert_input_error(uvdp("sweep", sweep, "--set", "samples=0"), "samples")


def _short_paper_case(tmp_path):
    text = (REPO / "scenarios" / "paper_case.toml").read_text()
    text = text.replace('model = "../models/rov6dof.xml"', f'model = "{REPO}/models/rov6dof.xml"')
    text = text.replace("duration = 100.0", "duration = 0.2")
    p = tmp_path / "short.toml"
    p.write_text(text)
    return p


def test_bench_report_is_complete_and_consistent(tmp_path):
    """The benchmark's structure, not its speed: every figure present and consistent with the
    others (no wall-clock or memory bound: those are ``uvdp bench``'s to measure, and the slow
    test below)."""
    from uvdp_mj.studies import bench

    p = _short_paper_case(tmp_path)
    b = bench.bench(p, repeats=2)
    assert b["n_steps"] == 200 and b["status"] == "ok"
    for k in ("bare_c", "bare_python", "closed_loop"):
        s = b[k]
        assert 0 < s["us_per_step_min"] <= s["us_per_step_median"] <= s["us_per_step_max"]
        assert s["steps_per_second"] == pytest.approx(1e6 / s["us_per_step_median"])
    closed = b["closed_loop"]["us_per_step_median"]
    assert b["ratio_vs_bare_c"] == pytest.approx(closed / b["bare_c"]["us_per_step_median"])
    st = b["stages_us"]
    assert all(st[k] > 0 for k in bench.STAGES)  # each stage was measured
    assert 0.0 <= st["allocation_saturated_share"] <= 1.0
    e = b["end_to_end"]
    assert e["exit_code"] == 1  # ran (status ok), but a 0.2 s run misses the [expect] limits
    # the parts of the end-to-end time are parts of it (a relation, not a bound)
    assert 0 < e["import_s"] < e["wall_s"] and 0 < e["loop_s"] < e["wall_s"]
    assert 0 <= e["jit_s"] < e["wall_s"]
    assert e["peak_rss_mb"] > 0
    assert "ratio closed loop / bare" in bench.format_bench(b)


@pytest.mark.slow
def test_bench_stage_timings_and_peak_rss_are_the_runs_own(tmp_path):
    """Timings and memory (``-m slow`` only: RSS bounds flake on a loaded machine): the stage
    timings are reported, not bounded (no test fails on wall-clock time: the ratios are printed,
    ``uvdp bench`` is where speed is judged), and the peak RSS is the run's own, not inherited
    from this process."""
    import resource

    from uvdp_mj.studies import bench

    p = _short_paper_case(tmp_path)
    b = bench.bench(p, repeats=2)
    closed = b["closed_loop"]["us_per_step_median"]
    st = b["stages_us"]
    assert all(st[k] > 0 for k in bench.STAGES)  # each stage was measured
    print(
        "bench stages / closed loop:",
        {k: round(st[k] / closed, 3) for k in bench.STAGES},
        f"mj_step1+mj_step2 / mj_step: {st['mujoco'] / b['bare_c']['us_per_step_median']:.2f}",
    )
    e = b["end_to_end"]
    assert 50 < e["peak_rss_mb"] < 2000
    # the run's own peak, not ours: with 320 MB more in this process the child's peak stays put
    # (Linux carries a parent's peak RSS into a forked child; the bench's launcher avoids that)
    ballast = np.ones(40_000_000)  # 320 MB, touched
    own_peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    again = bench._end_to_end(p)
    del ballast
    assert again["peak_rss_mb"] < own_peak_mb - 250.0
    assert again["peak_rss_mb"] == pytest.approx(e["peak_rss_mb"], rel=0.25)


def test_progress_off_a_terminal_is_a_plain_line_every_tenth(capsys):
    """sweep/suite/tune without a terminal: no progress bar, at most PLAIN_PROGRESS_LINES plain
    lines (the suite printed one per cell, tune one per trial), the last one at the end."""
    p = cli._Progress(25, "cell", "suite")
    assert p.bar is None  # capsys: stderr is not a terminal
    for k in range(25):
        p.update(1, f"item {k}")
    p.close()
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) <= cli.PLAIN_PROGRESS_LINES
    assert lines[-1] == "suite: 25/25 cells (item 24)"
    assert lines[0] == "suite: 3/25 cells (item 2)"
    assert all("\r" not in ln and "|" not in ln for ln in lines)  # no bar drawing


def test_tune_prints_a_few_progress_lines_off_a_terminal(tmp_path, capsys):
    pytest.importorskip("optuna")
    scn = REPO / "scenarios" / "suite" / "calm_station_keeping.toml"
    argv = ["tune", str(scn), "--controller", "pid", "--trials", "12", "--out",
            str(tmp_path / "t"), "--set", "scenario.duration=0.5"]  # fmt: skip
    assert cli.main(argv) == 0
    err = capsys.readouterr().err.splitlines()
    progress = [ln for ln in err if "/12 trials" in ln]
    assert 1 <= len(progress) <= cli.PLAIN_PROGRESS_LINES and progress[-1].startswith(
        "tune pid:default: 12/12 trials"
    ), err
