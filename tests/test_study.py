"""Issue 10: the computed-torque anchor, the derive rule, suite cells, Dask, tuning, search spaces.

Compared against theory (the designed linear error dynamics of a feedback-linearised vehicle) or an
independent path (a single ``uvdp run`` of the same cell, the in-process pool vs a Dask cluster).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import uvdp_mj
from uvdp_mj.control.controller import Search, apply_scale, get_controller_class, registry
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import cli
from uvdp_mj.studies import cells, study

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "scenarios" / "suite"
CALM = SUITE / "calm_station_keeping.toml"
SHORT = ["scenario.duration=4.0"]

ROV_HOLD = """
[scenario]
name = "ct_release"
duration = 6.0
[sim]
timestep = 0.001
control_period = 0.001
[vehicle]
model = "{model}"
initial_pose = [0, 0, 5, 0, 0, 0]
initial_velocity = [0.1, 0, 0, 0, 0, 2.0]   # m/s, deg/s (body)
[reference]
setpoint = [0, 0, 5, 0, 0, 0]
[controller]
name = "ctpid"
[controller.params]
Ti = [0, 0, 0, 0, 0, 0]                       # no integral: a pure PD on the linearised plant
[output]
rerun = false
plots = false
decimation = 1
"""


def _released(controller=None, h=0.001):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "s.toml"
        p.write_text(ROV_HOLD.format(model=ROOT / "models" / "rov6dof.xml"))
        scn = uvdp_mj.load_scenario(p, [f"sim.timestep={h}", f"sim.control_period={h}"])
        r = uvdp_mj.run(scn, controller=controller)
    assert r.status == "ok"
    return r


def test_ctpid_linearises_the_fossen_plant():
    """With the exact nominal model the tracking error obeys ë + 2ωė + ω²e = 0 from e(0) = ė(0) = 0
    (the pre-filter starts at the released vehicle's η and η̇), i.e. e ≡ 0: what remains is the
    first-order mismatch between the reference's and MuJoCo's integrators, so e(h) ∝ h and the
    Richardson extrapolation 2e(h/2) − e(h) vanishes. A model without its damping term does not."""
    base = get_controller_class("ctpid")

    class NoDamping(base):
        def reset(self, vehicle, rng, control_period):
            super().reset(vehicle, rng, control_period)
            self.D_l = np.zeros(6)
            self.D_q = np.zeros(6)

    def extrapolated(make):
        r1, r2 = _released(make(), 0.001), _released(make(), 0.0005)
        motion = np.abs(r1.eta - r1.eta[0]).max(axis=0)
        e1, e2 = r1.e, r2.e[::2]
        return np.abs(2.0 * e2 - e1).max(axis=0), np.abs(e1).max(axis=0), motion

    params = base.Params(Ti=(0.0,) * 6)
    e0, e1, motion = extrapolated(lambda: base(params))
    for i in (0, 5):  # surge (released at 0.1 m/s) and yaw (2 deg/s)
        assert e1[i] < 0.05 * motion[i]  # 4 % at 1 ms: the integrators' mismatch
        assert e0[i] < 1e-3 * motion[i], (i, e0[i], motion[i])  # → 0 with h
    d0, _, _ = extrapolated(lambda: NoDamping(params))
    for i in (0, 5):
        assert d0[i] > 5e-3 * motion[i], (i, d0[i], motion[i])  # ≥ 5× the exact model


def test_derive_rule():
    own = uvdp_mj.load_scenario(CALM)
    same = study.derive(CALM, own.controller.name, own.controller.preset)
    assert same.controller == own.controller and same.expect == own.expect
    other = study.derive(ROOT / "scenarios" / "paper_case.toml", "pid", "default")
    assert other.controller.name == "pid" and other.controller.preset == "default"
    assert dict(other.controller.params) == {}
    base = uvdp_mj.load_scenario(ROOT / "scenarios" / "paper_case.toml")
    assert base.expect.final_pose_error_max is not None
    # the [expect] limits are the task's: another controller is held to them too (issue 30)
    assert other.expect == base.expect
    assert study.parse_specs("pid, drfnn:robust") == [("pid", None), ("drfnn", "robust")]
    # a named preset runs that preset, never the scenario's own parameters under its label
    doc = {"controller": {"name": "pid", "preset": "default", "params": {"Kp": [1.0] * 6}},
           "expect": {"status": "ok"}}  # fmt: skip
    assert study.derive_data(json.loads(json.dumps(doc)), "pid", "default")["controller"] == {
        "name": "pid", "preset": "default"
    }  # fmt: skip
    assert "expect" in study.derive_data(json.loads(json.dumps(doc)), "pid", "default")
    kept = study.derive_data(json.loads(json.dumps(doc)), "pid", None)  # NAME alone: its own table
    assert kept["controller"]["params"] == {"Kp": [1.0] * 6} and "expect" in kept
    assert study.own_label("pid") == "pid (scenario)"
    exact = {"controller": {"name": "pid", "preset": "default"}, "expect": {"status": "ok"}}
    assert study.is_own(exact, "pid", "default") and "expect" in study.derive_data(
        exact, "pid", "default"
    )
    with pytest.raises(UvdpInputError, match="--controllers: .*no preset 'nope'"):
        study.parse_spec("drfnn:nope")


def test_a_suite_cell_equals_the_single_run(tmp_path):
    row = study.run_cell(str(CALM), "pid", "default", SHORT)
    out = tmp_path / "run"
    sets = SHORT + ['controller.name="pid"', 'controller.preset="default"', "controller.params={}"]
    argv = ["run", str(CALM), "--out", str(out), "--no-rerun", "--no-plots"]
    for s in sets:
        argv += ["--set", s]
    assert cli.main(argv) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("final_pose_error", "iae", "rms_error", "thrust_tv", "max_abs_thrust"):
        assert row[key] == s[key], key
    assert row["split"] == "train"


def test_suite_on_dask_equals_the_local_pool(tmp_path):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    files = [CALM, SUITE / "turn_180.toml"]
    specs = [("pid", "default")]
    local = study.run_suite(files, specs, sets=SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False)
        try:
            with Client(cluster):
                dask = study.run_suite(
                    files, specs, sets=SHORT, scheduler=cluster.scheduler_address
                )
        finally:
            cluster.close()
    key = lambda r: (r["file"], r["controller"])  # noqa: E731
    for a, b in zip(sorted(local["rows"], key=key), sorted(dask["rows"], key=key), strict=True):
        assert a["iae"] == b["iae"] and a["final_pose_error"] == b["final_pose_error"]
        assert a["score"] == b["score"]
    assert local["ranking"] == dask["ranking"]
    # the anchor scores exactly 1 on its own scenarios, and the board is sorted by the rule
    anchors = [r for r in local["rows"] if r["controller"] == "ctpid"]
    assert all(r["score"] == 1.0 for r in anchors)


def test_cell_score_definition():
    a = {"run_status": "ok", "iae": [1, 1, 1, 1, 1, 1], "thrust_tv": 100.0}
    r = {"run_status": "ok", "iae": [2, 2, 2, 0.5, 0.5, 0.5], "thrust_tv": 100.0}
    assert study.cell_score(r, a) == pytest.approx(1.0)  # geometric mean of 2³·0.5³
    r2 = dict(r, iae=[2] * 6, thrust_tv=3000.0)  # TV 30× the anchor: × 3
    assert study.cell_score(r2, a) == pytest.approx(6.0)
    assert study.cell_score(dict(r, run_status="diverged"), a) == math.inf
    assert study.aggregate_score([4.0, 1.0]) == pytest.approx(2.0)
    assert study.aggregate_score([4.0, math.inf]) == math.inf


def test_tune_is_deterministic_and_improves_on_its_first_trial(tmp_path):
    pytest.importorskip("optuna")
    outs = []
    for k in range(2):
        out = tmp_path / f"t{k}"
        argv = ["tune", str(CALM), "--controller", "drfnn", "--preset", "robust", "--trials", "6",
                "--seed", "3", "--out", str(out)]  # fmt: skip
        for s in SHORT:
            argv += ["--set", s]
        assert cli.main(argv) == 0
        outs.append(out)
    a, b = ((o / "best.toml").read_text() for o in outs)
    assert a == b  # same seed, one worker: the same best.toml
    meta = json.loads((outs[0] / "tune.json").read_text())
    assert meta["best_objective"] < meta["start_objective"]
    import pyarrow.parquet as pq

    trials = pq.read_table(outs[0] / "trials.parquet").to_pylist()
    assert len(trials) == 6
    assert all(trials[0][f"scale_{k}"] == 1.0 for k in get_controller_class("drfnn").search_space)
    # best.toml holds the multipliers of the preset's rule (a vehicle rule), not absolute gains
    import tomllib

    table = tomllib.loads(a)["tuned"]
    assert table["controller"] == "drfnn" and table["base_preset"] == "robust"
    assert set(table["scale"]) == set(get_controller_class("drfnn").search_space)
    assert table["scale"] == pytest.approx(meta["scale"])


def test_tune_without_preset_and_its_best_toml_runs_on_another_vehicle(tmp_path, capsys):
    """``uvdp tune`` without ``--preset`` starts from the controller's ``default`` preset (it failed
    with "Kp is not numeric"); its best.toml, run as ``preset = "tuned:PATH"`` on the BlueROV2,
    resolves the default rule *of the BlueROV2* × the multipliers — not the RexROV's gains that
    saturated its 51.5 N thrusters."""
    pytest.importorskip("optuna")
    import tomllib

    from uvdp_mj.control.controller import ControllerContext
    from uvdp_mj.physics.vehicle import describe, load_model

    out = tmp_path / "tune"
    argv = ["tune", str(CALM), "--controller", "pid", "--trials", "2", "--seed", "0",
            "--out", str(out), "--set", "scenario.duration=2.0"]  # fmt: skip
    assert cli.main(argv) == 0
    assert "starting from preset 'default'" in capsys.readouterr().err
    best = tomllib.loads((out / "best.toml").read_text())["tuned"]
    assert best["controller"] == "pid" and best["base_preset"] == "default"
    scale = best["scale"]
    # a BlueROV2 scenario running it, the path relative to the scenario file
    (tmp_path / "blue").mkdir()
    text = (SUITE / "bluerov2_station_keeping.toml").read_text()
    text = text.replace(
        'name = "drfnn"\npreset = "robust"', 'name = "pid"\npreset = "tuned:../tune/best.toml"'
    )
    text = text.replace("duration = 60.0", "duration = 2.0")
    text = text.replace('"../../models/bluerov2_heavy.xml"', '"bluerov2_heavy"')
    scn_path = tmp_path / "blue" / "pid_tuned.toml"
    scn_path.write_text(text)
    scn = uvdp_mj.load_scenario(scn_path)
    assert scn.controller.preset == f"tuned:{(out / 'best.toml').resolve()}"
    r = uvdp_mj.run(scn)
    pid = get_controller_class("pid")
    blue = describe(load_model(ROOT / "models" / "bluerov2_heavy.xml"), "bluerov2_heavy")
    rov = describe(load_model(ROOT / "models" / "rov6dof.xml"), "rov6dof")
    ctx = lambda v: ControllerContext(v, 0.001, "none")  # noqa: E731
    want = apply_scale(pid, pid.presets["default"].rule(ctx(blue)), scale)
    for k in ("Kp", "Ki", "Kd"):
        np.testing.assert_allclose(r.controller_params[k], want[k], rtol=1e-12)
    rex = apply_scale(pid, pid.presets["default"].rule(ctx(rov)), scale)
    assert r.controller_params["Kp"][0] < rex["Kp"][0] / 10  # not the RexROV's gains
    assert r.status == "ok" and r.accum["max_abs_thrust"] < 51.5  # below the T200's limit
    # the CLI spec NAME:tuned:PATH (relative to the working directory) names the same preset
    name, preset = study.parse_spec(f"pid:tuned:{out / 'best.toml'}")
    assert (name, preset) == ("pid", scn.controller.preset)
    assert study.spec_label(name, preset) == "pid:tuned:tune"
    # a wrong file is one input error naming the key
    bad = tmp_path / "bad.toml"
    bad.write_text('[tuned]\ncontroller = "smc"\n[tuned.scale]\nKp_pos = 2.0\n')
    with pytest.raises(UvdpInputError, match="controller.preset: .*multipliers of 'smc'"):
        pid.get_preset(f"tuned:{bad}")


@pytest.mark.parametrize("name", ["drfnn", "pid", "smc", "ctpid"])
def test_every_tunable_builtin_declares_a_search_space(name):
    assert name in registry()
    cls = get_controller_class(name)
    assert cls.search_space, f"{name}: no search_space"
    fields = {f.name for f in dataclasses.fields(cls.Params)}
    for label, sp in cls.search_space.items():
        assert isinstance(sp, Search) and sp.param in fields, label
        assert 0 < sp.low < 1.0 < sp.high, label  # the start (multiplier 1) is inside


def test_apply_scale_multiplies_the_declared_elements():
    cls = get_controller_class("drfnn")
    v = {"K": (1.0, 2.0, 3.0, 4.0, 5.0, 6.0), "lam": 0.7, "gamma_b": 0.0}
    out = apply_scale(cls, v, {"K_att": 2.0, "lam": 0.5, "gamma_b_att": 3.0})
    assert out["K"] == (1.0, 2.0, 3.0, 8.0, 10.0, 12.0)
    assert out["lam"] == pytest.approx(0.35)
    assert out["gamma_b"] == (0.0,) * 6
    with pytest.raises(UvdpInputError, match="scale.bogus"):
        apply_scale(cls, v, {"bogus": 1.0})


@pytest.mark.parametrize("name,base", [("pid", "default"), ("smc", "default"), ("drfnn", "robust")])
def test_tuned_presets_share_one_budget_and_follow_the_vehicle(name, base):
    """Every ``tuned`` preset states the same budget and is its base rule × multipliers of its
    search space, so it scales with the vehicle like the base preset."""
    from uvdp_mj.control.controller import ControllerContext
    from uvdp_mj.physics.vehicle import describe, load_model

    cls = get_controller_class(name)
    tuned = cls.presets["tuned"]
    assert "40 trials" in tuned.rule.__doc__ and "train split" in tuned.rule.__doc__
    module = __import__(cls.__module__, fromlist=["TUNED"])
    assert set(module.TUNED) <= set(cls.search_space)
    for model in ("rov6dof.xml", "bluerov2_heavy.xml"):
        v = describe(load_model(ROOT / "models" / model), model)
        ctx = ControllerContext(v, 0.001, "dof")
        expected = apply_scale(cls, cls.presets[base].rule(ctx), module.TUNED)
        if cls.bound is not None:  # pid, smc: the sampled-loop bound holds after multipliers
            expected = cls.bound(ctx, expected)
        assert tuned.rule(ctx) == expected


def test_sweep_samples_follow_the_same_derive_rule():
    own = {"name": "drfnn", "preset": "robust"}
    assert study.derive_overrides(own, {"plant.current.velocity": [0.1, 0, 0]}) == {
        "plant.current.velocity": [0.1, 0, 0]
    }
    other = study.derive_overrides(own, {"controller.name": "pid"})
    assert other == {"controller.params": {}, "expect": {}, "controller.name": "pid"}
    # another preset of the same controller: its own parameters too; sampled params still apply
    p = study.derive_overrides(own, {"controller.preset": "paper", "controller.params.K": [1] * 6})
    assert p["controller.params"] == {} and p["controller.params.K"] == [1] * 6
    kept = study.derive_overrides(own, {"controller.name": "pid", "controller.params": {"Kp": 1}})
    assert kept == {"controller.name": "pid", "controller.params": {"Kp": 1}}


def test_uvdp_suite_writes_the_board_and_refuses_bad_input(tmp_path, capsys):
    import shutil

    folder = tmp_path / "suite"
    folder.mkdir()
    text = CALM.read_text().replace('"../../models/', f'"{ROOT}/models/')
    (folder / "calm.toml").write_text(text)
    out = tmp_path / "board"
    argv = ["suite", str(folder), "--controllers", "pid:default", "--out", str(out)]
    assert cli.main([*argv, "--set", "scenario.duration=2.0"]) == 0
    board = json.loads((out / "leaderboard.json").read_text())
    assert {(r["controller"], r["preset"]) for r in board["rows"]} == {
        ("pid", "default"),
        ("ctpid", "default"),
    }
    assert board["ranking"]["train"][0]["controller"] == "ctpid:default"  # pid default: > 1 here
    assert (out / "leaderboard.md").read_text().startswith("Score: score per cell")
    assert (out / "leaderboard.png").is_file()
    # bad input: exit 2, one line, nothing written
    capsys.readouterr()
    shutil.copy(ROOT / "scenarios" / "paper_case.toml", folder / "nosplit.toml")
    out2 = tmp_path / "board2"
    assert cli.main(["suite", str(folder), "--controllers", "pid", "--out", str(out2)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenario.split" in err[0] and not out2.exists()


def test_suite_subset_copied_folder_and_the_anchors_cache(tmp_path, monkeypatch, capsys):
    """A copied suite folder runs as it is (models by name); ``--scenarios``/``--split`` pick a
    subset; the anchor's cells are reused while the resolved scenario and the code are unchanged
    (a cache keyed by their hash) and run again when either changes."""
    import shutil

    folder = tmp_path / "copied"
    folder.mkdir()
    for name in ("calm_station_keeping", "current_beam", "bluerov2_station_keeping"):
        shutil.copy(SUITE / f"{name}.toml", folder)  # unchanged: `model = "rov6dof"` by name
    monkeypatch.setenv(study.CACHE_ENV, str(tmp_path / "cache"))
    ran = []
    real = study.run_cell

    def counting(path, name, preset, sets=None, scale=None):
        ran.append((Path(path).stem, name))
        return real(path, name, preset, sets, scale)

    monkeypatch.setattr(cells, "run_cell", counting)

    def suite(out, *extra):
        argv = ["suite", str(folder), "--controllers", "pid:default", "--out", str(tmp_path / out),
                "--set", "scenario.duration=1.0", *extra]  # fmt: skip
        code = cli.main(argv)
        return code, json.loads((tmp_path / out / "leaderboard.json").read_text())

    code, first = suite("b1", "--scenarios", "calm_station_keeping")
    assert code == 0
    assert sorted(ran) == [("calm_station_keeping", "ctpid"), ("calm_station_keeping", "pid")]
    assert {r["scenario"] for r in first["rows"]} == {"suite_calm_station_keeping"}
    ran.clear()
    _, again = suite("b2", "--scenarios", "suite_calm_station_keeping")  # by scenario.name too
    assert ran == [("calm_station_keeping", "pid")]  # the anchor's cell came from the cache
    key = lambda b: {r["controller"]: r for r in b["rows"]}  # noqa: E731
    a0, a1 = key(first)["ctpid"], key(again)["ctpid"]
    assert a1["cached"] is True and "cached" not in a0
    for k in ("iae", "final_pose_error", "thrust_tv", "file"):
        assert a1[k] == a0[k], k
    assert key(again)["pid"]["score"] == key(first)["pid"]["score"]
    # the split: only the test scenarios (here current_beam and the BlueROV2)
    ran.clear()
    _, test = suite("b3", "--split", "test")
    assert {r["split"] for r in test["rows"]} == {"test"}
    assert sorted({s for s, _ in ran}) == ["bluerov2_station_keeping", "current_beam"]
    # another resolved scenario (a longer run), another code version, --no-cache: run again
    ran.clear()
    argv = ["--scenarios", "calm_station_keeping", "--set", "scenario.duration=1.5"]
    suite("b4", *argv)
    assert ("calm_station_keeping", "ctpid") in ran
    ran.clear()
    monkeypatch.setattr(cells, "_CODE_VERSION", "another version of the code")
    suite("b5", "--scenarios", "calm_station_keeping")
    assert ("calm_station_keeping", "ctpid") in ran
    ran.clear()
    suite("b6", "--scenarios", "calm_station_keeping", "--no-cache")
    assert ("calm_station_keeping", "ctpid") in ran
    # bad subsets are input errors naming the option
    capsys.readouterr()
    assert cli.main(["suite", str(folder), "--controllers", "pid", "--scenarios", "nope",
                     "--out", str(tmp_path / "b7")]) == 2  # fmt: skip
    assert "--scenarios: no scenario 'nope'" in capsys.readouterr().err


def test_cell_key_ignores_the_folder_and_follows_the_model_file(tmp_path):
    import shutil

    a = uvdp_mj.load_scenario(CALM)
    shutil.copy(CALM, tmp_path / "calm.toml")
    b = uvdp_mj.load_scenario(tmp_path / "calm.toml")
    assert study.cell_key(a) == study.cell_key(b)  # a copied folder finds the same cells
    model = tmp_path / "rov.xml"
    model.write_text((ROOT / "models" / "rov6dof.xml").read_text())
    c = uvdp_mj.load_scenario(tmp_path / "calm.toml", [f'vehicle.model="{model}"'])
    assert study.cell_key(c) == study.cell_key(a)  # the same model file's content
    model.write_text(model.read_text().replace("1862.87", "1900.0"))
    d = uvdp_mj.load_scenario(tmp_path / "calm.toml", [f'vehicle.model="{model}"'])
    assert study.cell_key(d) != study.cell_key(a)  # an edited model is another plant
    assert study.cell_key(a, {"Kp_pos": 2.0}) != study.cell_key(a)


@pytest.mark.parametrize("n_scen,n_ctrl", [(1, 2), (3, 4), (14, 6)])
def test_leaderboard_figure_is_readable_at_any_size(tmp_path, monkeypatch, n_scen, n_ctrl):
    """leaderboard.png is sized by its rows and columns: a 1 × 2 board was 605 × 191 px with its
    title cut and labels overlapping. Every text lies inside the image and no two tick labels
    overlap."""
    import matplotlib.figure
    import matplotlib.image as mpimg

    captured = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **k):
        captured.append(fig)
        return real(fig, *a, **k)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    rows = [
        {"split": "train" if i % 2 else "test", "scenario": f"suite_scenario_number_{i}",
         "controller": ["ctpid", "pid", "drfnn", "smc", "examples_pd.py:PD", "pid"][j],
         "preset": ["default", "default", "robust", "tuned", "default", "tuned"][j],
         "score": math.inf if (i, j) == (0, 1) else 0.5 + 0.1 * i + 0.2 * j}
        for i in range(n_scen) for j in range(n_ctrl)
    ]  # fmt: skip
    path = study.leaderboard_figure({"rows": rows}, tmp_path / "leaderboard.png")
    h, w = mpimg.imread(path).shape[:2]
    assert w >= 700 and h >= 300, (w, h)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = captured[-1]
    canvas = FigureCanvasAgg(fig)  # the saved figure, drawn again at its size
    canvas.draw()
    renderer = canvas.get_renderer()
    box = fig.bbox
    ax = fig.axes[0]
    texts = [ax.title, *ax.get_xticklabels(), *ax.get_yticklabels()]
    for t in texts:
        e = t.get_window_extent(renderer)
        assert box.x0 - 1 <= e.x0 and e.x1 <= box.x1 + 1, t.get_text()
        assert box.y0 - 1 <= e.y0 and e.y1 <= box.y1 + 1, t.get_text()
    for labels in (ax.get_xticklabels(), ax.get_yticklabels()):
        ext = [t.get_window_extent(renderer) for t in labels]
        for a, b in zip(ext, ext[1:], strict=False):
            assert not a.overlaps(b), (a, b)
