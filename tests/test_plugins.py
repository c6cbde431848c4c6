"""Controller plug-ins without packaging (issue 14 item 1): ``controller.name`` as a registered name,
``"package.module:Class"`` or ``"path/to/file.py:Class"`` (relative to the scenario file), through
``uvdp run``, ``uvdp compare``, ``uvdp suite`` and a spawn process pool; every unusable name is exit 2
with one line naming ``controller.name``."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import pytest
from conftest import REPO

from uvdp_mj.control.controller import canonical_name, get_controller_class
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import cli
from uvdp_mj.studies import study

EXAMPLE = REPO / "examples" / "pd_controller"
SHORT = [
    "--set",
    "scenario.duration=1.0",
    "--set",
    "expect.final_pose_error_max=[2, 2, 2, 10, 10, 10]",
]


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def assert_one_line_error(capsys, argv, *needles) -> str:
    code, _, err = run_cli(capsys, *argv)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uvdp: error: "), err
    assert "Traceback" not in err
    for n in ("controller.name", *needles):
        assert n in lines[0], (n, lines[0])
    return lines[0]


def plugin_scenario(folder: Path, name: str, duration: float = 1.0) -> Path:
    """The example scenario in ``folder`` naming controller ``name`` (model path made absolute)."""
    text = (EXAMPLE / "station_keeping.toml").read_text()
    text = text.replace('name = "pd.py:PD"', f'name = "{name}"')
    text = text.replace('"../../models/rov6dof.xml"', f'"{REPO / "models" / "rov6dof.xml"}"')
    text = text.replace("duration = 60.0", f"duration = {duration}")
    text = text.replace("final_pose_error_max = [0.005, 0.005, 0.005, 0.05, 0.05, 0.05]",
                        "final_pose_error_max = [2, 2, 2, 10, 10, 10]")  # fmt: skip
    p = folder / "scn.toml"
    p.write_text(text)
    return p


# -- the example: a file plug-in by a path relative to the scenario ----------------------------------
def test_example_file_plugin_runs_from_any_working_directory(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the path in the scenario is relative to the scenario file
    scn = EXAMPLE / "station_keeping.toml"
    code, out, err = run_cli(capsys, "run", scn, "--out", tmp_path / "run", *SHORT)
    assert code == 0, err
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["controller"] == "pd" and s["controller_preset"] == "default"
    assert s["status"] == "ok"
    assert str(EXAMPLE / "pd.py") in out  # the canonical (absolute) reference is printed
    # the preset's gains follow the vehicle: Kp = m ω², as the rule says
    assert s["controller_params"]["Kp"][0] == pytest.approx(
        s["controller_params"]["Kd"][0] * 0.85 / 2
    )


def test_file_plugin_compare_and_suite(tmp_path, monkeypatch, capsys):
    """``compare`` keeps the scenario's own table and [expect] for the same plug-in (the derive rule
    compares canonical names) and names its run directory without a path; ``suite`` ranks it."""
    monkeypatch.chdir(REPO)
    scn = EXAMPLE / "station_keeping.toml"
    out = tmp_path / "cmp"
    specs = "examples/pd_controller/pd.py:PD:default,pid:default"
    code, text, err = run_cli(capsys, "compare", scn, "--controllers", specs, "--out", out, *SHORT)
    assert code == 0, err
    rows = {r["controller"]: r for r in json.loads((out / "compare.json").read_text())["rows"]}
    assert set(rows) == {"pd.py:PD:default", "pid:default"}
    # the [expect] applies to every row (issue 30): each has its own verdict
    assert rows["pd.py:PD:default"]["passed"] is True and rows["pid:default"]["passed"] is True
    assert (out / "pd.py_PD_default" / "summary.json").is_file()
    # one scenario of a suite, the plug-in against pid and the anchor
    suite = tmp_path / "suite"
    suite.mkdir()
    text = (REPO / "scenarios" / "suite" / "calm_station_keeping.toml").read_text()
    (suite / "calm.toml").write_text(
        text.replace("duration = 60.0", "duration = 1.0").replace(
            '"../../models/rov6dof.xml"', f'"{REPO / "models" / "rov6dof.xml"}"'
        )
    )
    code, text, err = run_cli(
        capsys, "suite", suite, "--controllers", specs, "--out", tmp_path / "board"
    )
    assert code == 0, err
    board = json.loads((tmp_path / "board" / "leaderboard.json").read_text())
    labels = {t["controller"] for t in board["ranking"]["train"]}
    assert labels == {"pd.py:PD:default", "pid:default", "ctpid:default"}
    pd_row = next(r for r in board["rows"] if r["controller"].endswith("pd.py:PD"))
    assert pd_row["controller"] == str(EXAMPLE / "pd.py") + ":PD"  # absolute: any worker finds it
    assert "pd.py:PD:default" in text


def test_module_plugin_run_and_compare(tmp_path, monkeypatch, capsys):
    """``package.module:Class``: imported from sys.path (here a package made for the test)."""
    pkg = tmp_path / "lib" / "uvdp_test_thirdparty"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    shutil.copy(EXAMPLE / "pd.py", pkg / "ctl.py")
    monkeypatch.syspath_prepend(str(tmp_path / "lib"))
    name = "uvdp_test_thirdparty.ctl:PD"
    assert canonical_name(name) == name  # a module reference is kept as written
    scn = plugin_scenario(tmp_path, name)
    code, _, err = run_cli(capsys, "run", scn, "--out", tmp_path / "run")
    assert code == 0, err
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["status"] == "ok"
    out = tmp_path / "cmp"
    code, _, err = run_cli(
        capsys, "compare", scn, "--controllers", f"{name}:default,pid", "--out", out
    )
    assert code == 0, err
    rows = json.loads((out / "compare.json").read_text())["rows"]
    assert [r["controller"] for r in rows] == [f"{name}:default", "pid"]
    assert rows[0]["passed"] is True and rows[0]["status"] == "ok"


def test_spawn_pool_reimports_the_file(tmp_path):
    """A suite cell in a spawn worker loads the plug-in again from its absolute path."""
    shutil.copy(EXAMPLE / "pd.py", tmp_path / "mypd.py")
    scn = plugin_scenario(tmp_path, "mypd.py:PD", duration=0.5)
    name, preset = study.parse_spec(f"{tmp_path / 'mypd.py'}:PD:default")
    assert name == f"{tmp_path / 'mypd.py'}:PD" and preset == "default"
    jobs = [(str(scn), name, preset, None), (str(scn), name, None, None)]
    rows = dict(study.map_jobs(study._run_cell_job, jobs, workers=2))
    assert rows[0]["status"] == "ok" and rows[1]["status"] == "ok"
    # the scenario names the same file relatively: its own controller, its table (preset) is kept
    assert rows[0]["controller_params"] == rows[1]["controller_params"]
    assert rows[0]["controller_params"]["Kp"][0] != 1000.0  # the preset's, not the defaults


# -- spec syntax ------------------------------------------------------------------------------------
def test_parse_spec_forms(tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)
    pd = str(EXAMPLE / "pd.py")
    assert study.parse_spec("pid") == ("pid", None)
    assert study.parse_spec("pid:default") == ("pid", "default")
    assert study.parse_spec("examples/pd_controller/pd.py:PD") == (f"{pd}:PD", None)
    assert study.parse_spec("examples/pd_controller/pd.py:PD:default") == (f"{pd}:PD", "default")
    assert study.spec_label(f"{pd}:PD", "default") == "pd.py:PD:default"
    assert study.spec_label("pkg.mod:PD", None) == "pkg.mod:PD"
    with pytest.raises(UvdpInputError, match="--controllers: .*no preset 'nope'"):
        study.parse_spec("examples/pd_controller/pd.py:PD:nope")
    with pytest.raises(UvdpInputError, match="NAME or NAME:PRESET"):
        study.parse_spec("pid:default:x")
    with pytest.raises(UvdpInputError, match="TARGET:Class:PRESET"):
        study.parse_spec("a.py:B:c:d")
    # the same class object for the same file, whatever the spelling of its path
    a = get_controller_class(f"{pd}:PD")
    b = get_controller_class("pd.py:PD", base_dir=EXAMPLE)
    assert a is b and a.name == "pd"


# -- every unusable name: exit 2, one line naming controller.name ------------------------------------
BAD_FILES = {
    "notctl.py": "class NotCtl:\n    pass\n",
    "boom.py": "raise RuntimeError('boom at import')\n",
    "deps.py": "import uvdp_no_such_dependency_xyz\n",
}


@pytest.mark.parametrize(
    ("name", "needles"),
    [
        ("uvdp_no_such_module_xyz:PD", ("no module named 'uvdp_no_such_module_xyz'",)),
        ("uvdp_no_such_pkg.sub:PD", ("no module named 'uvdp_no_such_pkg'",)),
        ("missing.py:PD", ("file not found", "/missing.py")),
        ("pd.py:Nope", ("has no class 'Nope'", "PD")),
        ("notctl.py:NotCtl", ("not a subclass of uvdp_mj.control.controller.Controller",)),
        ("boom.py:PD", ("RuntimeError: boom at import",)),
        ("deps.py:PD", ("ModuleNotFoundError", "uvdp_no_such_dependency_xyz")),
        ("pd.py:", ("not a registered name",)),
        ("no such:Thing", ("not a registered name",)),
        ("nonexistent", ("unknown controller 'nonexistent'",)),
    ],
)
def test_bad_names_exit_2_with_one_line(tmp_path, monkeypatch, capsys, name, needles):
    monkeypatch.chdir(REPO)  # a relative path is the scenario's, not the working directory's
    shutil.copy(EXAMPLE / "pd.py", tmp_path / "pd.py")
    for fname, text in BAD_FILES.items():
        (tmp_path / fname).write_text(textwrap.dedent(text))
    scn = plugin_scenario(tmp_path, name)
    line = assert_one_line_error(
        capsys, ["run", scn, "--out", tmp_path / "run"], str(scn), *needles
    )
    if name == "missing.py:PD":
        assert str(tmp_path / "missing.py") in line  # the resolved path
    assert not (tmp_path / "run").exists()
    # the same reference given on the command line (relative to the working directory)
    if ":" in name and not name.startswith("uvdp_no_such"):
        monkeypatch.chdir(tmp_path)
    good = plugin_scenario(tmp_path, "pd.py:PD")
    assert_one_line_error(
        capsys, ["compare", good, "--controllers", f"pid,{name}", "--out", tmp_path / "c"],
        "--controllers", *[n for n in needles if n != "/missing.py"],
    )  # fmt: skip
