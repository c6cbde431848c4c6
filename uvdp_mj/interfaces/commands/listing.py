"""``uvdp list``: the scenarios of every folder and the registered controllers with presets."""

from __future__ import annotations

import argparse
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "list"


def register(sub) -> None:
    li = sub.add_parser(NAME, help="scenarios (every folder) and registered controllers")
    li.add_argument("--dir", help=argparse.SUPPRESS)
    li.set_defaults(func=cmd)


def list_scenarios(folder: Path = common.SCENARIO_DIR) -> list[dict]:
    """The scenario files of a folder (name, duration, controller, description), read as TOML."""
    from uvdp_mj.config.scenario import read_toml

    out = []
    for p in sorted(folder.glob("*.toml")):
        try:
            d = read_toml(p)
        except UvdpInputError as exc:
            out.append({"file": p.name, "error": str(exc)})
            continue
        if "scenario" not in d:  # e.g. a sweep file
            kind = "sweep" if "base" in d else "other"
            out.append(
                {"file": p.name, "kind": kind, "base": d.get("base"), "samples": d.get("samples")}
            )
            continue
        sc = d.get("scenario", {})
        out.append({
            "file": p.name,
            "kind": "scenario",
            "name": sc.get("name", "?"),
            "duration": sc.get("duration"),
            "controller": d.get("controller", {}).get("name", "?"),
            "description": sc.get("description", ""),
        })  # fmt: skip
    return out


def scenario_folders(root: Path = common.SCENARIO_DIR) -> dict[str, list[dict]]:
    """{folder relative to ``root`` ("" for root itself): its ``list_scenarios``}, for every
    folder under ``root`` that holds a TOML file (suite, robustness, bluerov2, waves, sweeps, …)."""
    root = Path(root)
    folders = [root] + sorted(
        d for d in root.rglob("*") if d.is_dir() and any(d.glob("*.toml"))
    )  # fmt: skip
    return {
        ("" if d == root else d.relative_to(root).as_posix()): list_scenarios(d) for d in folders
    }


def _count(items: list[dict]) -> str:
    kinds = [it.get("kind", "invalid") for it in items]
    parts = [(kinds.count(k), k) for k in ("scenario", "sweep", "other", "invalid") if k in kinds]
    return ", ".join(f"{n} {k}{'s' if n != 1 and k != 'other' else ''}" for n, k in parts)


def cmd(args) -> int:
    from uvdp_mj.control.controller import get_controller_class, registry

    root = Path(args.dir) if args.dir else common.SCENARIO_DIR
    folders = scenario_folders(root)
    print(f"scenarios ({root}; `uvdp keys` lists every key of a scenario file):")
    for rel, items in folders.items():
        if rel:
            print(f"  {rel}/ ({_count(items)})")
        elif not items:
            print("  (none)")
        pad = "    " if rel else "  "
        w = max([28, *(len(it["file"]) for it in items)])  # the file: what `uvdp run` takes
        for it in items:
            if "error" in it:
                print(f"{pad}{it['file']:<{w}} INVALID: {it['error']}")
            elif it["kind"] == "sweep":
                print(f"{pad}{it['file']:<{w}} sweep over {it['base']} ({it['samples']} samples)")
            elif it["kind"] == "scenario":
                dur = f"{it['duration']:g} s" if isinstance(it["duration"], int | float) else "?"
                print(f"{pad}{it['file']:<{w}} {dur:>8}  {it['controller']:<6} {it['description']}")
    print(
        'controllers:  (presets: [controller] preset = "NAME"; unregistered ones by '
        '"pkg.mod:Class" or "path/to/file.py:Class", docs/WRITING_A_CONTROLLER.md)'
    )
    for name, target in sorted(registry().items()):
        print(f"  {name:<12} {target}")
        try:
            presets = get_controller_class(name).presets
        except Exception as exc:  # a registered plug-in that cannot be imported
            print(f"    (cannot load: {type(exc).__name__}: {exc})")
            continue
        for pname, preset in sorted(presets.items()):
            print(f"    preset {pname:<10} {preset.doc}")
    return common.EXIT_OK
