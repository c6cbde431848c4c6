"""Where the shipped vehicles and example scenarios are, in a checkout and in an installed wheel.

The repository keeps ``models/`` and ``scenarios/`` at its top level; the wheel ships them as
``uvdp_mj/models`` and ``uvdp_mj/scenarios`` (pyproject.toml, package-dir). Both layouts are
found here, so ``vehicle.model = "bluerov2_heavy"`` works from any directory.
"""

from __future__ import annotations

from pathlib import Path

_PKG = Path(__file__).resolve().parents[1]  # uvdp_mj/ (this file is uvdp_mj/core/)


def _locate(name: str) -> Path:
    for cand in (_PKG / name, _PKG.parent / name):  # wheel, then checkout / editable install
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f"the shipped {name}/ folder is missing beside {_PKG}")


def models_dir() -> Path:
    """The folder of the shipped vehicle models (``rov6dof.xml``, ``bluerov2_heavy.xml``, …)."""
    return _locate("models")


def scenarios_dir() -> Path:
    """The folder of the shipped example scenarios."""
    return _locate("scenarios")


def shipped_models() -> dict[str, Path]:
    """Shipped models by name (the file stem): {"rov6dof": Path, "bluerov2_heavy": Path, …}."""
    return {p.stem: p for p in sorted(models_dir().glob("*.xml"))}


def resolve_model_name(name: str) -> Path | None:
    """The shipped model called ``name`` (a bare stem, no folder and no suffix), else None."""
    if "/" in name or "\\" in name or name.endswith(".xml"):
        return None
    return shipped_models().get(name)


def resolve_scenario(arg: str) -> str:
    """A scenario argument as given, or — when no such file exists — the shipped example of that
    name (``paper_case``, ``suite/current_beam``, with or without ``.toml``), so a wheel's
    examples run from any directory. The argument is returned unchanged when neither exists
    (the loader then reports the missing file)."""
    p = Path(arg)
    if p.exists() or p.is_absolute():
        return arg
    rel = p if p.suffix == ".toml" else p.with_suffix(".toml")
    try:
        cand = scenarios_dir() / rel
    except FileNotFoundError:
        return arg
    return str(cand) if cand.is_file() else arg


def copy_examples(dest: Path) -> list[Path]:
    """Copy the shipped scenarios into ``dest`` (which must not exist or be empty); the files
    name their vehicles by model name, so they run from there unchanged. Returns the files."""
    import shutil

    dest = Path(dest)
    if dest.exists() and (not dest.is_dir() or any(dest.iterdir())):
        raise FileExistsError(f"{dest} exists and is not an empty folder")
    src = scenarios_dir()
    files = sorted(f for f in src.rglob("*") if f.is_file() and f.suffix in (".toml", ".md"))
    for f in files:
        out = dest / f.relative_to(src)
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(f, out)
    return [dest / f.relative_to(src) for f in files]
