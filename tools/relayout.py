"""Move uvdp_mj's modules into their layers (uvdp_mj/_layers.py) and rewrite every reference.

    python tools/relayout.py            # rewrite imports and dotted names (idempotent)
    python tools/relayout.py --move     # first: git mv the flat modules into the sub-packages

Rewriting: relative imports become absolute (resolved where the file used to live), a
``from uvdp_mj import <module>`` names the module's layer, and every dotted ``uvdp_mj.<old>``
or path ``uvdp_mj/<old>.py`` in Python, Markdown, TOML, YAML and the Makefile gets its new place.
Kept for merging branches written against the flat layout: re-running it is harmless.
"""

from __future__ import annotations

import argparse
import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "uvdp_mj"))
from _layers import MOVED  # noqa: E402

NEW_TO_OLD = {v: k for k, v in MOVED.items()}
#: files that name the former paths on purpose (the alias map, its documentation and its test)
KEEP = {
    "tools/relayout.py",
    "uvdp_mj/_layers.py",
    "uvdp_mj/__init__.py",
    "tests/test_layers.py",
    "docs/DESIGN.md",
    "docs/explanation/layout.md",
}
TEXT_SUFFIXES = {".py", ".md", ".toml", ".yml", ".yaml", ".cfg", ".txt", ".json"}
TEXT_NAMES = {"Makefile", "run"}
DOTTED = re.compile(r"\buvdp_mj\.(" + "|".join(sorted(MOVED, key=len, reverse=True)) + r")\b")
PATHS = re.compile(r"\buvdp_mj/(" + "|".join(sorted(MOVED, key=len, reverse=True)) + r")\.py\b")


def module_of(path: Path) -> str | None:
    """The dotted module a source file is today (repository controllers/ → uvdp_mj.controllers)."""
    rel = path.relative_to(ROOT)
    if rel.parts[0] == "controllers":
        parts = ("uvdp_mj", "controllers", *rel.parts[1:])
    elif rel.parts[0] == "uvdp_mj":
        parts = rel.parts
    else:
        return None
    name = ".".join(parts)[: -len(".py")]
    return name


def old_package(path: Path) -> str | None:
    """The package the file's relative imports were written against (its pre-move location)."""
    mod = module_of(path)
    if mod is None:
        return None
    short = mod[len("uvdp_mj.") :] if mod.startswith("uvdp_mj.") else ""
    if short in NEW_TO_OLD:
        mod = "uvdp_mj." + NEW_TO_OLD[short]
    if path.name == "__init__.py":
        return mod[: -len(".__init__")]
    return mod.rsplit(".", 1)[0]


def rewrite_imports(src: str, pkg: str | None) -> str:
    tree = ast.parse(src)
    lines = src.splitlines(keepends=True)
    edits = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom):
            continue
        mod = node.module or ""
        if node.level:
            if pkg is None:
                continue
            base = pkg.split(".")
            base = base[: len(base) - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
        elif mod != "uvdp_mj":
            continue
        indent = " " * node.col_offset
        out = []
        if mod == "uvdp_mj":  # split moved modules out by their layer
            groups: dict[str, list[str]] = {}
            for a in node.names:
                name = a.name + (f" as {a.asname}" if a.asname else "")
                if a.name in MOVED:
                    layer, leaf = MOVED[a.name].rsplit(".", 1)
                    name = leaf + (f" as {a.asname}" if a.asname else "")
                    if leaf != a.name and not a.asname:
                        name = f"{leaf} as {a.name}"
                    groups.setdefault("uvdp_mj." + layer, []).append(name)
                else:
                    groups.setdefault("uvdp_mj", []).append(name)
            for m, names in groups.items():
                out.append(f"{indent}from {m} import {', '.join(names)}")
        else:
            names = ", ".join(a.name + (f" as {a.asname}" if a.asname else "") for a in node.names)
            out.append(f"{indent}from {mod} import {names}")
        if (
            node.level == 0
            and len(out) == 1
            and out[0].strip() == ast.get_source_segment(src, node)
        ):
            continue
        # keep a trailing comment of a one-line import
        tail = ""
        if node.lineno == node.end_lineno:
            line = lines[node.lineno - 1]
            rest = line[node.end_col_offset :].rstrip("\n")
            if rest.strip().startswith("#"):
                tail = "  " + rest.strip()
        out[-1] += tail
        edits.append((node.lineno, node.end_lineno, "\n".join(out) + "\n"))
    for start, end, text in sorted(edits, reverse=True):
        lines[start - 1 : end] = [text]
    return "".join(lines)


def rewrite_text(text: str) -> str:
    text = DOTTED.sub(lambda m: "uvdp_mj." + MOVED[m.group(1)], text)
    return PATHS.sub(lambda m: "uvdp_mj/" + MOVED[m.group(1)].replace(".", "/") + ".py", text)


def move() -> None:
    layers = sorted({v.split(".")[0] for v in MOVED.values()})
    for layer in layers:
        (ROOT / "uvdp_mj" / layer).mkdir(exist_ok=True)
    for old, new in MOVED.items():
        src = ROOT / "uvdp_mj" / f"{old}.py"
        dst = ROOT / "uvdp_mj" / (new.replace(".", "/") + ".py")
        if src.exists():
            subprocess.run(["git", "mv", str(src), str(dst)], check=True, cwd=ROOT)


def files():
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    for rel in out.stdout.splitlines():
        p = ROOT / rel
        if rel in KEEP:
            continue
        if p.is_file() and (p.suffix in TEXT_SUFFIXES or p.name in TEXT_NAMES):
            yield p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--move", action="store_true")
    args = ap.parse_args()
    if args.move:
        move()
    changed = 0
    for p in files():
        try:
            text = p.read_text()
        except UnicodeDecodeError:
            continue
        new = text
        if p.suffix == ".py":
            new = rewrite_imports(new, old_package(p))
        new = rewrite_text(new)
        if new != text:
            p.write_text(new)
            changed += 1
    print(f"rewrote {changed} files")


if __name__ == "__main__":
    main()
