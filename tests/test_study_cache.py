"""The anchor cells' cache key and what it keeps (studies.study: code_version, cell_key,
keep_anchor, run_anchor_cells).

A cached anchor row is reused only while the code that made it is the same: ``code_version``
hashes every source of ``uvdp_mj`` *and* of the controllers' folder (mapped to
``uvdp_mj.controllers`` from the top-level ``controllers/``), by path relative to its root (a
copied checkout keeps the key), and the versions of MuJoCo, NumPy and numba. A diverged anchor is
never kept: it runs again on the next call.
"""

from __future__ import annotations

import importlib.metadata as md
import shutil
from pathlib import Path

import pytest
import uvdp_mj.controllers as ctl

from uvdp_mj.studies import cells, study

_REPO4B = Path(__file__).resolve().parents[1]

SUITE = Path(__file__).resolve().parents[1] / "scenarios" / "suite"


def _fresh(monkeypatch) -> str:
    monkeypatch.setattr(cells, "_CODE_VERSION", None)
    return study.code_version()


def test_code_version_follows_the_controllers_folder(tmp_path, monkeypatch):
    v0 = _fresh(monkeypatch)
    copy = tmp_path / "controllers"
    shutil.copytree(Path(ctl.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(ctl, "__file__", str(copy / "__init__.py"))
    assert _fresh(monkeypatch) == v0  # the same sources elsewhere: the same key
    pid = copy / "pid.py"
    pid.write_text(pid.read_text() + "\n# an edit of a controller\n")
    assert _fresh(monkeypatch) != v0
    (copy / "pid.py").unlink()  # a controller removed
    v_gone = _fresh(monkeypatch)
    assert v_gone != v0
    (copy / "mine.py").write_text("X = 1\n")  # a controller added
    assert _fresh(monkeypatch) not in (v0, v_gone)


def test_a_controllers_code_version_leaves_the_other_controllers_out(tmp_path, monkeypatch):
    """code_version("pid") (the preset grid's cache) follows pid.py and the shared modules, not
    drfnn.py; code_version() follows every file."""
    copy = tmp_path / "controllers"
    shutil.copytree(Path(ctl.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(ctl, "__file__", str(copy / "__init__.py"))

    def versions():
        monkeypatch.setattr(cells, "_CODE_VERSIONS", {})
        return cells.code_version("pid"), cells.code_version("drfnn"), _fresh(monkeypatch)

    pid0, drfnn0, all0 = versions()
    assert len({pid0, drfnn0, all0}) == 3
    (copy / "drfnn.py").write_text((copy / "drfnn.py").read_text() + "\n# an edit of drfnn\n")
    pid1, drfnn1, all1 = versions()
    assert pid1 == pid0 and drfnn1 != drfnn0 and all1 != all0
    (copy / "common.py").write_text((copy / "common.py").read_text() + "\n# shared\n")
    pid2, drfnn2, _ = versions()
    assert pid2 != pid1 and drfnn2 != drfnn1


@pytest.mark.parametrize("dist", ["mujoco", "numpy", "numba"])
def test_code_version_follows_the_library_versions(monkeypatch, dist):
    v0 = _fresh(monkeypatch)
    real = md.version
    monkeypatch.setattr(md, "version", lambda d: "0.0.0-other" if d == dist else real(d))
    assert _fresh(monkeypatch) != v0
    monkeypatch.setattr(md, "version", real)
    assert _fresh(monkeypatch) == v0


def test_cell_key_changes_with_the_code_version(monkeypatch):
    scn = study.derive(SUITE / "calm_station_keeping.toml", *study.ANCHOR)
    k0 = study.cell_key(scn)
    monkeypatch.setattr(cells, "_CODE_VERSION", "another")
    assert study.cell_key(scn) != k0


def test_a_diverged_anchor_is_not_reused(tmp_path, monkeypatch):
    monkeypatch.setenv(study.CACHE_ENV, str(tmp_path / "cache"))
    f = str(SUITE / "calm_station_keeping.toml")
    ran = []
    status = {"now": "diverged"}

    def fake_run_cell(path, name, preset, sets=None, scale=None, observer=None):
        ran.append((name, status["now"]))
        return {"file": str(path), "controller": name, "preset": preset, "observer": None,
                "run_status": status["now"], "iae": [1.0] * 6, "thrust_tv": 1.0}  # fmt: skip

    monkeypatch.setattr(cells, "run_cell", fake_run_cell)
    rows = study.run_anchor_cells([f], [])
    assert rows[f]["run_status"] == "diverged" and "cached" not in rows[f]
    rows = study.run_anchor_cells([f], [])  # run again, not taken from the cache
    assert ran == [("ctpid", "diverged")] * 2 and "cached" not in rows[f]
    assert not list((tmp_path / "cache").rglob("*.json"))
    status["now"] = "ok"
    study.run_anchor_cells([f], [])
    rows = study.run_anchor_cells([f], [])  # a finished anchor is kept and reused
    assert ran[2:] == [("ctpid", "ok")] and rows[f]["cached"] is True
    # only the anchor's cells are kept: another controller's row on the same key is not stored
    (cached,) = (tmp_path / "cache").rglob("*.json")
    cached.unlink()
    _, _, keys = study.anchor_lookup([f], [])
    row = {k: v for k, v in rows[f].items() if k != "cached"}
    study.keep_anchor({**row, "controller": "pid"}, keys)
    assert not list((tmp_path / "cache").rglob("*.json"))
    study.keep_anchor(row, keys)
    assert len(list((tmp_path / "cache").rglob("*.json"))) == 1


# the anchor cache key (studies.cells.cell_key) of a suite file copied elsewhere with its model
# copied too is the same (the file's path and the model's path are not in it, the model's content
# is), and the multipliers are in it (a round-4b hand mutant, tools/mutate/results/round4b.md)
def test_cell_key_of_a_copied_suite_file_and_model(tmp_path):
    src = _REPO4B / "scenarios" / "suite" / "calm_station_keeping.toml"
    scn = study.derive(src, *study.ANCHOR)
    model = Path(scn.vehicle.model)
    (tmp_path / "m").mkdir()
    shutil.copytree(model.parent, tmp_path / "m", dirs_exist_ok=True)
    copy = tmp_path / src.name
    text = src.read_text()
    copy.write_text(text)
    other = study.derive(copy, *study.ANCHOR)
    moved = other.model_copy(update={"vehicle": other.vehicle.model_copy(
        update={"model": str(tmp_path / "m" / model.name)})})  # fmt: skip
    assert str(moved.vehicle.model) != str(scn.vehicle.model)
    assert study.cell_key(moved) == study.cell_key(scn)
    assert study.cell_key(scn, {"Kp": 2.0}) != study.cell_key(scn)
