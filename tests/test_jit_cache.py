"""The numba cache folder changes with every source a kernel can reach, and only with those."""

import shutil
from pathlib import Path

from uvdp_mj.core import _jit_cache

PKG = Path(_jit_cache.__file__).resolve().parents[1]


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "tree"
    shutil.copytree(PKG, root / "uvdp_mj", ignore=shutil.ignore_patterns("__pycache__"))
    ctrl = PKG / "controllers"
    src = ctrl if ctrl.is_dir() else PKG.parent / "controllers"
    if not (root / "uvdp_mj" / "controllers").is_dir():
        shutil.copytree(src, root / "controllers", ignore=shutil.ignore_patterns("__pycache__"))
    return root / "uvdp_mj"


def _touch(f: Path, text: str = "\n# edited\n") -> None:
    f.write_text(f.read_text() + text)


def test_the_copy_hashes_like_the_package(tmp_path):
    assert _jit_cache.source_hash(_copy(tmp_path)) == _jit_cache.source_hash()


def test_an_edit_below_or_at_the_simulation_layer_changes_the_folder(tmp_path):
    pkg = _copy(tmp_path)
    before = _jit_cache.source_hash(pkg)
    for rel in ("simulation/slots.py", "physics/plant.py", "config/limits.py"):
        _touch(pkg / rel)
        after = _jit_cache.source_hash(pkg)
        assert after != before, rel
        before = after


def test_a_controller_edit_changes_the_folder(tmp_path):
    pkg = _copy(tmp_path)
    before = _jit_cache.source_hash(pkg)
    ctrl = pkg / "controllers" if (pkg / "controllers").is_dir() else pkg.parent / "controllers"
    _touch(ctrl / "pid.py")
    assert _jit_cache.source_hash(pkg) != before


def test_an_edit_above_the_kernels_leaves_the_folder(tmp_path):
    pkg = _copy(tmp_path)
    before = _jit_cache.source_hash(pkg)
    for rel in ("interfaces/cli.py", "interfaces/figures.py", "studies/study.py", "envs/gym.py"):
        _touch(pkg / rel)
        assert _jit_cache.source_hash(pkg) == before, rel


def test_a_module_above_that_compiles_its_own_kernels_still_counts(tmp_path):
    pkg = _copy(tmp_path)
    before = _jit_cache.source_hash(pkg)
    _touch(pkg / "envs" / "agent.py")  # it imports numba
    assert _jit_cache.source_hash(pkg) != before
    before = _jit_cache.source_hash(pkg)
    _touch(pkg / "interfaces" / "figures.py", "\nfrom numba import njit  # noqa\n")
    assert _jit_cache.source_hash(pkg) != before
