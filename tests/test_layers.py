"""The folders follow the imports: no module imports from a layer above (or beside) its own.

Independent of the code under test: every import statement of every source file (module level
and inside functions, absolute and relative) is parsed with ``ast`` and resolved to the module it
names; the rank of the importer's sub-package and the imported one come from
``uvdp_mj/_layers.py``'s table, which is also what the documentation draws.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import uvdp_mj
from uvdp_mj._layers import LAYERS

ROOT = Path(__file__).resolve().parents[1]


def _sources():
    for p in sorted((ROOT / "uvdp_mj").rglob("*.py")):
        rel = p.relative_to(ROOT / "uvdp_mj").with_suffix("")
        yield p, ("uvdp_mj", *rel.parts)
    for p in sorted((ROOT / "controllers").rglob("*.py")):
        rel = p.relative_to(ROOT / "controllers").with_suffix("")
        yield p, ("uvdp_mj", "controllers", *rel.parts)


def _imports(path: Path, parts: tuple[str, ...]):
    """(line, dotted name) of every uvdp_mj import in the file, relative ones resolved."""
    pkg = list(parts[:-1]) if parts[-1] != "__init__" else list(parts[:-1])
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "uvdp_mj":
                    yield node.lineno, a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != "uvdp_mj":
                continue
            if mod == "uvdp_mj" or mod.count(".") == 1 and mod.split(".")[1] in LAYERS:
                for a in node.names:  # `from uvdp_mj.physics import plant` names plant
                    yield node.lineno, f"{mod}.{a.name}"
            else:
                yield node.lineno, mod


def _layer(dotted: str) -> str | None:
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_every_module_sits_in_a_layer():
    loose = [
        "/".join(parts)
        for _, parts in _sources()
        if len(parts) == 2 and parts[1] not in ("__init__", "_layers")
    ]
    assert not loose, f"modules outside the layers' sub-packages: {loose}"
    assert set(LAYERS) >= {p.name for p in (ROOT / "uvdp_mj").iterdir() if p.is_dir()} - {
        "__pycache__"
    }


def test_no_import_points_up_or_sideways():
    bad = []
    for path, parts in _sources():
        own = parts[1] if parts[1] in LAYERS else None
        for line, name in _imports(path, parts):
            where = f"{path.relative_to(ROOT)}:{line} imports {name}"
            if own is None:  # uvdp_mj/__init__.py, the facade over everything
                continue
            target = _layer(name)
            if target is None:  # `import uvdp_mj` or a name of the facade: above every layer
                if name != "uvdp_mj._layers":
                    bad.append(f"{where} (the package facade sits above every layer)")
                continue
            if target != own and LAYERS[target] >= LAYERS[own]:
                bad.append(f"{where} ({own} rank {LAYERS[own]} → {target} rank {LAYERS[target]})")
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_the_checker_sees_an_upward_import(tmp_path):
    """The parser is not vacuous: an upward and a relative upward import are both found."""
    f = tmp_path / "plant.py"
    f.write_text("from uvdp_mj.simulation import loop\nfrom ..interfaces.cli import main\n")
    names = [n for _, n in _imports(f, ("uvdp_mj", "physics", "plant"))]
    assert names == ["uvdp_mj.simulation.loop", "uvdp_mj.interfaces.cli"]
    assert all(LAYERS[_layer(n)] > LAYERS["physics"] for n in names)


@pytest.mark.parametrize("name", ["env", "gym"])
def test_the_contracts_module_names_are_attributes_of_the_package(name):
    """DESIGN.md §6/§8 write ``uvdp_mj.env.load(...)`` and ``uvdp_mj.gym``: the modules of envs/."""
    assert getattr(uvdp_mj, name) is importlib.import_module(f"uvdp_mj.envs.{name}")


@pytest.mark.parametrize("old", ["sim", "controller", "scenario", "cli"])
def test_the_flat_layouts_paths_are_gone(old):
    """Nothing was released with the flat layout's paths (0.1.0 shipped the layers): no alias."""
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(f"uvdp_mj.{old}")
    with pytest.raises(AttributeError):
        getattr(uvdp_mj, old)
