"""The scenario key reference, generated from the schema (``uvdp_mj.config.scenario``).

One source for three things: ``docs/SCENARIO.md`` (``python -m uvdp_mj.config.keyref > docs/SCENARIO.md``;
``tests/test_scenario.py`` fails when the page and the schema differ), ``uvdp keys [PREFIX]`` (the
same reference, filtered by a dotted prefix such as ``plant.waves``) and the "did you mean …" of an
unknown key (``suggest``). Every key's type and range come from its annotation (pydantic
constraints), its unit, default and one-line meaning from its ``Field`` (``fields.key``:
``description`` and ``json_schema_extra``), the relations between keys from
``relations.RELATIONS`` (the table the loader checks). Nothing here is written by hand about a key.
"""

from __future__ import annotations

import difflib
import re
import sys
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from uvdp_mj.config import scenario as S

__all__ = ["KeyDoc", "keys", "tables", "render", "suggest", "select", "main"]

#: the page this module writes (relative to the repository)
PAGE = Path("docs") / "SCENARIO.md"


@dataclass(frozen=True)
class KeyDoc:
    """One row of the reference: a leaf key of the scenario file."""

    key: str  # dotted path; a list of tables is written name[i] (plant.faults[i].at)
    table: str  # the table it belongs to ("" at the top level)
    type: str
    unit: str
    default: str
    range: str
    meaning: str


# -- reading the schema ----------------------------------------------------------------------------
def _ann(field) -> Any:
    return (
        typing.Annotated[(field.annotation, *field.metadata)]
        if field.metadata
        else field.annotation
    )


def _members(ann: Any) -> list:
    bare, _ = S._unwrap(ann)
    members = S._union_members(bare)
    return [m for m in members if m is not type(None)] if members is not None else [ann]


def _model_of(ann: Any) -> tuple[type[BaseModel] | None, bool]:
    """(the table's model, whether it is a list of tables) of a field, or (None, False)."""
    for m in _members(ann):
        bare, _ = S._unwrap(m)
        if isinstance(bare, type) and issubclass(bare, BaseModel):
            return bare, False
        if typing.get_origin(bare) is list:
            item, _ = S._unwrap(typing.get_args(bare)[0])
            if isinstance(item, type) and issubclass(item, BaseModel):
                return item, True
    return None, False


def _type_text(ann: Any) -> str:
    parts = []
    for m in _members(ann):
        bare, meta = S._unwrap(m)
        origin = typing.get_origin(bare)
        if bare is bool:
            text = "bool"
        elif bare is float:
            text = "float"
        elif bare is int:
            text = "int"
        elif bare is str:
            text = "str"
        elif bare is Path:
            text = "str (path or name)"
        elif origin is Literal:
            text = " / ".join(f'"{a}"' for a in typing.get_args(bare))
        elif origin in (list, tuple):
            lo, hi = S._length(meta)
            item = _type_text(typing.get_args(bare)[0])
            if lo is not None and lo == hi:
                text = f"{lo} {item}s"
            else:
                text = f"list of {item}" if " " not in item else f"list of ({item})"
        elif origin is dict:
            text = "table"
        else:
            text = "value"
        parts.append(text)
    return " or ".join(dict.fromkeys(parts))


def _range_text(ann: Any) -> str:
    parts = []
    for m in _members(ann):
        bare, meta = S._unwrap(m)
        origin = typing.get_origin(bare)
        if bare in (float, int):
            words = S.range_words(meta)
        elif origin in (list, tuple):
            words = _range_text(typing.get_args(bare)[0])
            words = "" if words == "—" else words
            if words[:1] in "[(≤≥<>" and words:
                words = f"each {words}"
            lo, hi = S._length(meta)
            if hi is not None and lo != hi:
                items = f"≤ {S.num_text(hi)} items"
                words = f"{words}; {items}" if words else items
        elif bare is str:
            pattern = next((x.pattern for x in meta if hasattr(x, "pattern")), None)
            longest = S._length(meta)[1]
            words = ", ".join(
                w for w in (pattern and pattern.strip("^$"),
                            longest and f"≤ {longest} characters") if w
            )  # fmt: skip
        elif origin is dict:
            longest = S._length(meta)[1]
            words = f"≤ {longest} entries" if longest else ""
        else:
            words = ""
        if words:
            parts.append(words)
    # a scalar or a list of the same numbers: one range (the list's, with its length)
    parts = list(dict.fromkeys(parts))
    parts = [
        p
        for p in parts
        if not any(q != p and (q == f"each {p}" or q.startswith((f"{p}; ", f"each {p}; ")))
                   for q in parts)
    ]  # fmt: skip
    return " or ".join(parts) or "—"


def _value_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and abs(v) < 1e4:
        return repr(v)  # a float key's default as TOML writes it: 1.0, 0.001
    if isinstance(v, int | float):
        return S.num_text(v)
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{}" if not v else S.toml_repr(v, basic=True)
    return str(v)


def _default_text(field) -> str:
    extra = field.json_schema_extra or {}
    if field.default is PydanticUndefined and field.default_factory is None:
        return "required"
    default = field.default
    if default is None:
        return f"none ({extra['default_text']})" if "default_text" in extra else "none"
    text = _value_text(default)
    return f"{text} ({extra['default_text']})" if "default_text" in extra else text


def _walk(model: type[BaseModel], prefix: str, table: str) -> list[KeyDoc]:
    out = []
    for name, field in model.model_fields.items():
        dotted = f"{prefix}{name}"
        ann = _ann(field)
        sub, is_list = _model_of(ann)
        if sub is not None:
            where = f"{dotted}[i]" if is_list else dotted
            out += _walk(sub, f"{where}.", where)
            continue
        extra = field.json_schema_extra or {}
        out.append(
            KeyDoc(
                key=dotted,
                table=table,
                type=_type_text(ann),
                unit=extra.get("unit", "—"),
                default=_default_text(field),
                range=extra.get("range_text") or _range_text(ann),
                meaning=field.description or "",
            )
        )
    return out


def keys(model: type[BaseModel] = S.Scenario) -> list[KeyDoc]:
    """Every leaf key of the schema, in the order of the file (tables depth first)."""
    return _walk(model, "", "")


def tables(model: type[BaseModel] = S.Scenario) -> dict[str, type[BaseModel]]:
    """{dotted table: its model} (``plant.faults[i]`` for the list of fault tables)."""
    out: dict[str, type[BaseModel]] = {}

    def walk(m, prefix):
        for name, field in m.model_fields.items():
            sub, is_list = _model_of(_ann(field))
            if sub is not None:
                where = f"{prefix}{name}[i]" if is_list else f"{prefix}{name}"
                out[where] = sub
                walk(sub, f"{where}.")

    walk(model, "")
    return out


# -- did you mean ----------------------------------------------------------------------------------
def _generic(path: str) -> str:
    """A concrete path (``plant.faults[0].at``, ``plant.faults.0.at``) as the reference writes it."""
    path = re.sub(r"\[\d+\]", "[i]", path)
    return re.sub(r"\.(\d+)(?=\.|$)", "[i]", path)


def known(model: type[BaseModel] = S.Scenario) -> list[str]:
    """Every dotted key and table of the schema."""
    return [*tables(model), *(k.key for k in keys(model))]


def suggest(path: str, model: type[BaseModel] = S.Scenario) -> str | None:
    """The known key (or table) nearest to an unknown dotted ``path``, or None.

    First among the keys of the same table (difflib, case-insensitive), then a key of the same
    name in another table (``sim.duration`` → ``scenario.duration``), then any key."""
    generic = _generic(path.replace('"', ""))
    parent, _, leaf = generic.rpartition(".")
    names = known(model)
    siblings = {n.rpartition(".")[2]: n for n in names if n.rpartition(".")[0] == parent}
    lower = {k.lower(): k for k in siblings}
    hit = difflib.get_close_matches(leaf.lower().strip(), list(lower), n=1, cutoff=0.6)
    if hit:
        return siblings[lower[hit[0]]]
    same_name = [n for n in names if n.rpartition(".")[2].lower() == leaf.lower().strip()]
    if same_name:
        return same_name[0]
    hit = difflib.get_close_matches(generic, names, n=1, cutoff=0.8)
    return hit[0] if hit else None


# -- the page --------------------------------------------------------------------------------------
def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _heading(table: str) -> str:
    if not table:
        return "top level"
    if table.endswith("[i]"):
        return f"[[{table[:-3]}]]"
    return f"[{table}]"


def select(prefix: str | None) -> list[KeyDoc]:
    """The rows whose key is ``prefix`` or lies under it (all rows for None or "")."""
    rows = keys()
    if not prefix:
        return rows
    p = _generic(prefix.strip().strip("."))
    return [k for k in rows if k.key == p or k.key.startswith((f"{p}.", f"{p}["))]


HEADER = """\
# Scenario file: key reference

<!-- generated by `python -m uvdp_mj.config.keyref > docs/SCENARIO.md` from the schema in
uvdp_mj/config/ (sections, relations); tests/test_scenario.py fails when the two differ. Do not edit
by hand. -->

Every key of a scenario file (TOML), its type, unit, default, allowed range and meaning, as the
schema (`uvdp_mj/config/sections.py`) validates it. `uvdp keys [PREFIX]` prints this reference (e.g.
`uvdp keys plant.waves`). A value outside its range, a wrong type, an unknown key (with the nearest
known one: "did you mean …") or a broken relation between keys is bad input: one line naming the
file and the key, exit 2, nothing written. Angles in files are degrees; everything else is SI.
Ranges are closed `[a, b]` or open `(a, b)` intervals; "each" applies to every item of a list.
A fault's `thruster` is best given by **name** (`thruster = "thruster_2"`; `uvdp model MODEL`
lists them): an index is 0-based and means another thruster on another vehicle.
"""


def observer_params() -> list[str]:
    """The section of ``[navigation.params]``: one table per observer (S.OBSERVER_PARAMS)."""
    lines = ["", "## [navigation.params]", "",
             "The observer's parameters; each observer takes its own keys (another is an error "
             "naming the key). Angles in degrees, like every angle in a file.", ""]  # fmt: skip
    for observer, params in S.OBSERVER_PARAMS.items():
        if not params:
            lines += [f"`{observer}` takes none.", ""]
            continue
        lines += [f"`navigation.observer = \"{observer}\"`:", "",
                  "| key | type | unit | default | meaning |", "|---|---|---|---|---|"]  # fmt: skip
        for name, (typ, unit, default, meaning) in params.items():
            cells = (f"`navigation.params.{name}`", typ, unit, default, meaning)
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    return lines[:-1]


def render(prefix: str | None = None) -> str:
    """The reference as Markdown: one table per scenario table, then the relations between keys
    (only the rows under ``prefix`` when given, without the page's header)."""
    rows = select(prefix)
    # one section per table: a table's keys after its sub-tables ([[navigation.sensors]]'s
    # outages after its bias) join the rows before them instead of opening a second section
    first = {k.table: i for i, k in reversed(list(enumerate(rows)))}
    rows = sorted(rows, key=lambda k: first[k.table])
    docs = {"": S.Scenario, **tables()}
    lines = [HEADER] if not prefix else []
    current = None
    for k in rows:
        if k.table != current:
            current = k.table
            doc = (docs[current].__doc__ or "").strip().split("\n\n")[0]
            doc = " ".join(doc.split())
            doc = re.sub(r"^\[*[\w.]+\]*:\s*", "", doc)
            doc = doc[:1].upper() + doc[1:] if doc[:1].isascii() else doc
            lines += ["", f"## {_heading(current)}", "", doc, ""]
            lines += [
                "| key | type | unit | default | range | meaning |",
                "|---|---|---|---|---|---|",
            ]
        cells = (f"`{k.key}`", k.type, k.unit, k.default, k.range, k.meaning)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    p = _generic(prefix.strip().strip(".")) if prefix else ""
    if not p or "navigation.params".startswith(p) or p.startswith("navigation.params"):
        lines += observer_params()
    selected = {r.key for r in rows}
    relations = [
        (r.key, r.rule)
        for r in S.RELATIONS
        if not p or r.key in selected or r.key == p or r.key.startswith((f"{p}.", f"{p}["))
    ]
    if relations:
        lines += ["", "## Relations between keys", ""]
        lines += [
            "Checked when the file is loaded (bad input, exit 2, naming the key) unless said "
            "otherwise:",
            "",
        ]
        lines += [f"- `{key}`: {rule}" for key, rule in relations]
    return "\n".join(lines).lstrip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    """``python -m uvdp_mj.config.keyref [PREFIX]``: print the reference (the page without a prefix)."""
    argv = sys.argv[1:] if argv is None else argv
    sys.stdout.write(render(argv[0] if argv else None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
