"""The distribution (issue 24, item 1): a wheel that holds its vehicles and examples, no top-level
name but ``uvdp_mj``, installed into a fresh virtual environment outside the checkout, runs a
shipped scenario by name and a copied example folder.

The offline test gives the fresh environment the dependencies of the project's own .venv through a
``.pth`` line (its ``site-packages``; the editable install's finder there is *not* activated: a
path added by a .pth file has its own .pth files ignored), so it proves what the wheel contains
without downloading anything (``slow``: numba compiles the kernels anew there). The other
``slow`` test installs the wheel with its declared dependencies from the package index, as
``pip install uvdp-mj`` would.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _run(cmd, cwd, timeout=900, env=None) -> subprocess.CompletedProcess:
    env = {**os.environ, **(env or {})}
    env.pop("PYTHONPATH", None)
    return subprocess.run(
        [str(c) for c in cmd], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = _run(
        [sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", "-q", "-w", out], out
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    (whl,) = out.glob("uvdp_mj-*.whl")
    return whl


def test_wheel_holds_models_scenarios_and_controllers_under_uvdp_mj(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"uvdp_mj", f"{wheel.name.split('-py3')[0]}.dist-info"}, tops
    # every model, every scenario folder and every controller module of the checkout is shipped
    for f in (REPO / "models").glob("*.xml"):
        assert f"uvdp_mj/models/{f.name}" in names
    for f in (REPO / "scenarios").rglob("*.toml"):
        assert f"uvdp_mj/scenarios/{f.relative_to(REPO / 'scenarios').as_posix()}" in names
    for f in (REPO / "controllers").glob("*.py"):
        assert f"uvdp_mj/controllers/{f.name}" in names
    for f in (REPO / "uvdp_mj").rglob("*.py"):  # sub-packages too (a new one must be listed)
        assert f"uvdp_mj/{f.relative_to(REPO / 'uvdp_mj').as_posix()}" in names, f
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("METADATA"))).decode()
    assert "License-Expression: Apache-2.0" in meta  # PEP 639, not the deprecated table
    eps = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt")))
    assert b"drfnn = uvdp_mj.controllers.drfnn:DRFNNController" in eps


def _fresh_env(root: Path, wheel: Path, *, borrow_deps: bool) -> Path:
    venv.EnvBuilder(with_pip=True, clear=True).create(root / "venv")
    py = root / "venv" / "bin" / "python"
    if borrow_deps:  # the project's dependencies, not the project (see the module docstring)
        ours = Path(sysconfig.get_paths()["purelib"])
        theirs = _run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], root)
        (Path(theirs.stdout.strip()) / "uvdp_deps.pth").write_text(f"{ours}\n")
        args = ["--no-deps"]
    else:
        args = []
    proc = _run([py, "-m", "pip", "install", "-q", *args, wheel], root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return py


def _check_installed(py: Path, work: Path) -> None:
    where = _run(
        [py, "-c", "import uvdp_mj, uvdp_mj.controllers.drfnn as d; print(d.__file__)"], work
    )
    assert where.returncode == 0, where.stderr
    assert str(work) in where.stdout and str(REPO) not in where.stdout, where.stdout
    bad = _run([py, "-c", "import controllers"], work)
    assert bad.returncode != 0  # no top-level 'controllers' package any more
    uvdp = py.parent / "uvdp"
    short = ["--set", "scenario.duration=1.0", "--set", "expect={}", "--no-rerun", "--no-plots"]
    # a shipped scenario by name, from a directory that has no scenarios/ and no models/
    proc = _run([uvdp, "run", "paper_case", "--out", work / "r1", *short], work)
    assert proc.returncode == 0, (proc.stdout, proc.stderr[-3000:])
    summary = json.loads((work / "r1" / "summary.json").read_text())
    assert summary["scenario"] == "paper_case" and summary["n_steps"] == 1000
    # uvdp init copies the examples out; they name their models, so they run from there
    proc = _run([uvdp, "init", work / "examples"], work)
    assert proc.returncode == 0, proc.stderr
    copied = work / "examples" / "suite" / "current_beam.toml"
    assert copied.is_file()
    proc = _run([uvdp, "run", copied, "--out", work / "r2", *short], work)
    assert proc.returncode == 0, (proc.stdout, proc.stderr[-3000:])
    # init refuses a folder with something in it: one line, exit 2
    proc = _run([uvdp, "init", work / "examples"], work)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("uvdp: error: ") and len(proc.stderr.strip().splitlines()) == 1


# slow: the fresh install is a new path, so numba compiles the closed loop again there (its cache
# is keyed on the file path): minutes of one core, the longest case of the default run
@pytest.mark.slow
def test_wheel_runs_a_shipped_scenario_outside_the_checkout(wheel, tmp_path):
    py = _fresh_env(tmp_path, wheel, borrow_deps=True)
    _check_installed(py, tmp_path)


@pytest.mark.slow
def test_wheel_installs_with_its_declared_dependencies(wheel, tmp_path):
    """``pip install uvdp_mj-….whl`` into an empty environment, dependencies from the index: the
    declared dependencies are enough to run a scenario (no test extras)."""
    py = _fresh_env(tmp_path, wheel, borrow_deps=False)
    _check_installed(py, tmp_path)


def test_model_by_name_from_any_directory(tmp_path):
    from uvdp_mj.config.scenario import load_scenario

    text = (REPO / "scenarios" / "paper_case.toml").read_text()
    assert 'model = "rov6dof"' in text
    (tmp_path / "s.toml").write_text(text)
    scn = load_scenario(tmp_path / "s.toml")
    assert scn.vehicle.model == (REPO / "models" / "rov6dof.xml").resolve()
    bad = text.replace('model = "rov6dof"', 'model = "rov7dof"')
    (tmp_path / "b.toml").write_text(bad)
    with pytest.raises(Exception, match=r"no shipped model named 'rov7dof' \(shipped: .*rov6dof"):
        load_scenario(tmp_path / "b.toml")
