"""Pydantic's validation errors in TOML's words: one line naming the file and the dotted key.

``format_validation_error`` turns a ``ValidationError`` of the scenario or sweep schema into
``<file>: <dotted.key.path>: <message>`` (``paper_case.toml: plant.deadzone.lower: must be less
than or equal to 0 (got 5)``), with `` (and N more errors)`` when there are more; the CLI prints
that line and exits 2. ``toml_words`` does the same for a message that did not come through it
(a controller's parameter check).
"""

from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, Tag, ValidationError

from uvdp_mj.config.fields import _length, _union_members, _unwrap, bounds_of, num_text
from uvdp_mj.config.tomlio import toml_repr

__all__ = ["format_validation_error", "toml_words"]


def _is_union_tag(item: Any, cur: Any) -> bool:
    return isinstance(item, str) and not isinstance(cur, dict)


#: a union member's name that pydantic puts into an error location ('constrained-float',
#: 'list[constrained-float]', 'function-after[...]', 'float', 'DeadzoneConfig'); a key of the
#: schema is snake_case, so it never looks like one
_GENERATED_TAG = re.compile(r"[\[\-]|^(float|int|str|bool|none|list|tuple|dict)$|^[A-Z]")


def _error_path(loc: tuple, data: Any) -> tuple[str, tuple]:
    """Dotted path of a pydantic error location, walking the input (drops union-member tags).

    Returns (path, group): errors of one (untagged) union share a group (the path up to the tag).
    Keys that contain a dot are quoted (``parameters."plant.deadzone.upper"``).
    """
    parts: list[str] = []
    cur: Any = data
    group: tuple | None = None
    for k, item in enumerate(loc):
        nxt = loc[k + 1] if k + 1 < len(loc) else None
        if isinstance(item, int):
            parts.append(f"[{item}]")
            cur = cur[item] if isinstance(cur, list | tuple) and item < len(cur) else None
        elif isinstance(cur, dict) and item not in cur and _GENERATED_TAG.search(item):
            # a member tag of a union whose input is a table (e.g. lower = { a = 1 })
            if group is None:
                group = tuple(parts)
        elif isinstance(cur, dict):
            child = cur.get(item)
            if (
                isinstance(nxt, str)
                and nxt in cur
                and not (isinstance(child, dict) and nxt in child)
            ):
                continue  # a tagged-union tag that happens to equal a key of this table
            parts.append(f'"{item}"' if "." in item else item)
            cur = child
        elif group is None:  # a union member tag like 'constrained-float'
            group = tuple(parts)
    path = ".".join(parts).replace(".[", "[")
    return path, (group if group is not None else tuple(parts) + ("#",))


# -- error messages in TOML's words ----------------------------------------------------------------
# Every pydantic error type the scenario and sweep schemas can produce (found by the adversarial
# test, tests/test_adversarial.py), and what the one error line says instead of pydantic's words:
#
#   type errors (float_type, int_type, string_type, bool_type, list_type, tuple_type, dict_type,
#   model_type, path_type)      "expected <what the key takes> (got <value as TOML>)", e.g.
#                               "expected a list of 6 numbers", "a number > 0", "a table",
#                               "true or false", "a number ≤ 0 or a list of numbers ≤ 0"
#   finite_number               "must be a finite number (not nan or ±inf)"
#   greater_than[_equal], less_than[_equal]   "must be greater than (or equal to) N" …
#   literal_error               'must be one of "a", "b" or "c"' (TOML strings)
#   missing                     "required key (not given)"
#   extra_forbidden             "unknown key"
#   too_short / too_long        "needs N values, has M" / "needs at most N values, has M"
#   string_pattern_mismatch     "may contain only letters, digits, '_', '.' and '-'"
#   string_too_long             "must have at most N characters"
#   value_error                 the validator's own message ("Value error, " dropped)
#   distribution (sweeps)       the discriminator's own message (the distributions it takes)
# Anything else keeps pydantic's message with its "Input should be" turned into "must be".
_TYPE_ERRORS = frozenset(
    {"float_type", "int_type", "string_type", "bool_type", "list_type", "tuple_type", "dict_type",
     "model_type", "model_attributes_type", "path_type", "union_tag_invalid"}
)  # fmt: skip
_NAME_PATTERN = r"^[A-Za-z0-9_.\-]+$"


def _member_by_tag(members: list, tag: str) -> Any:
    for m in members:
        _, meta = _unwrap(m)
        if any(isinstance(x, Tag) and x.tag == tag for x in meta):
            return m
    return None


def _annotation_at(model: type, loc: tuple) -> Any:
    """The annotation of the schema at an error location, up to the first union-member tag
    (whose error belongs to the union as a whole), or None when the path leaves the schema."""
    ann: Any = model
    for item in loc:
        bare, _ = _unwrap(ann)
        members = _union_members(bare)
        if members is not None:
            members = [m for m in members if m is not type(None)]  # optional: no tag in loc
            if len(members) == 1:
                bare, _ = _unwrap(members[0])
                members = _union_members(bare)
        if members is not None:
            member = _member_by_tag(members, item) if isinstance(item, str) else None
            if member is None:
                return ann  # an untagged union's member tag: describe the union
            ann = member
            continue
        origin = typing.get_origin(bare)
        if isinstance(bare, type) and issubclass(bare, BaseModel):
            if not isinstance(item, str) or item not in bare.model_fields:
                return None
            f = bare.model_fields[item]
            ann = Annotated[(f.annotation, *f.metadata)] if f.metadata else f.annotation
        elif origin in (list, tuple) and isinstance(item, int):
            ann = typing.get_args(bare)[0]
        elif origin is dict:
            ann = typing.get_args(bare)[1]
        else:
            return None
    return ann


def _bound_words(meta: list) -> str:
    """A type's bounds in an error line: `` > 0 and ≤ 1e7``."""
    lo, hi = bounds_of(meta)
    words = []
    if lo is not None:
        words.append(f"{'≥' if lo[1] else '>'} {num_text(lo[0])}")
    if hi is not None:
        words.append(f"{'≤' if hi[1] else '<'} {num_text(hi[0])}")
    return (" " + " and ".join(words)) if words else ""


def _describe(ann: Any, plural: bool = False) -> str:
    """What a key of the schema takes, in TOML's words ("a list of 6 numbers ≥ 0")."""
    bare, meta = _unwrap(ann)
    members = _union_members(bare)
    if members is not None:
        words = [_describe(m, plural) for m in members if m is not type(None)]
        words = list(dict.fromkeys(words))
        return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]
    origin = typing.get_origin(bare)
    if bare is bool:
        return "true or false"
    if bare is float:
        return ("numbers" if plural else "a number") + _bound_words(meta)
    if bare is int:
        return ("integers" if plural else "an integer") + _bound_words(meta)
    if bare is str:
        return "strings" if plural else "a string"
    if bare is Path:
        return "paths (strings)" if plural else "a path (a string)"
    if origin is Literal:
        opts = [f'"{a}"' if isinstance(a, str) else repr(a) for a in typing.get_args(bare)]
        text = opts[0] if len(opts) == 1 else ", ".join(opts[:-1]) + " or " + opts[-1]
        return ("each " if plural else "") + f"one of {text}"
    if origin in (list, tuple):
        lo, hi = _length(meta)
        item = _describe(typing.get_args(bare)[0], plural=True)
        if lo is not None and lo == hi:
            what = f"list{'s' if plural else ''} of {lo} {item}"
        elif lo:
            what = f"list{'s' if plural else ''} of at least {lo} {item}"
        else:
            what = f"list{'s' if plural else ''} of {item}"
        return what if plural else f"a {what}"
    if origin is dict or (isinstance(bare, type) and issubclass(bare, BaseModel)):
        return "tables" if plural else "a table"
    if bare is Any:
        return "values" if plural else "a value"
    return "values" if plural else "a value"


def _toml_message(err: dict, model: type | None) -> str:
    """One pydantic error in TOML's words (the table above)."""
    kind, ctx = err["type"], err.get("ctx") or {}
    msg = err["msg"].removeprefix("Value error, ").removeprefix("Assertion failed, ")
    if kind in _TYPE_ERRORS:
        ann = _annotation_at(model, err["loc"]) if model is not None else None
        return f"expected {_describe(ann)}" if ann is not None else "has the wrong type"
    if kind == "finite_number":
        return "must be a finite number (not nan or ±inf)"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        bound = next(iter(ctx.values()), "")
        bound = num_text(bound) if isinstance(bound, float | int) else bound
        words = {"greater_than": "greater than", "greater_than_equal": "greater than or equal to",
                 "less_than": "less than", "less_than_equal": "less than or equal to"}  # fmt: skip
        return f"must be {words[kind]} {bound}"
    if kind == "literal_error":
        expected = str(ctx.get("expected", "")).replace("'", '"')
        return f"must be one of {expected}" if " or " in expected else f"must be {expected}"
    if kind == "missing":
        ann = _annotation_at(model, err["loc"]) if model is not None else None
        what = "table" if ann is not None and _describe(ann) == "a table" else "key"
        return f"required {what} (not given)"
    if kind == "extra_forbidden":
        return "unknown key" + _did_you_mean(err["loc"], model)
    if kind == "too_short":
        return f"needs {ctx.get('min_length')} values, has {ctx.get('actual_length')}"
    if kind == "too_long":
        return f"needs at most {ctx.get('max_length')} values, has {ctx.get('actual_length')}"
    if kind == "string_pattern_mismatch":
        if ctx.get("pattern") == _NAME_PATTERN:
            return "may contain only letters, digits, '_', '.' and '-'"
        return f"must match the pattern {ctx.get('pattern')}"
    if kind == "string_too_long":
        return f"must have at most {ctx.get('max_length')} characters"
    return msg.replace("Input should be", "must be")


def _did_you_mean(loc: tuple, model: type | None) -> str:
    """`` (did you mean plant.waves.hs?)`` for an unknown key of the scenario schema: the nearest
    known key (``uvdp_mj.config.keyref.suggest``, difflib), or ``""``."""
    if getattr(model, "__name__", None) != "Scenario" or not loc:
        return ""
    from uvdp_mj.config.keyref import suggest

    path = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[")
    near = suggest(path)
    return f" (did you mean {near}?)" if near else ""


def format_validation_error(
    exc: ValidationError, data: dict, file: str, model: type[BaseModel] | None = None
) -> str:
    """The one line ``<file>: <dotted.key>: <message>[ (and N more errors)]`` of a pydantic
    ``ValidationError`` raised by ``model`` (``Scenario``, ``SweepConfig``) on ``data``."""
    errors = exc.errors(include_url=False)
    # a list with a bad item is also reported "too short after validation" (the bad item does not
    # count): that length error is pydantic's artefact, the item's error is the one to show
    items = [e["loc"] for e in errors]
    errors = [
        e
        for e in errors
        if e["type"] not in ("too_short", "too_long")
        or not any(len(o) > len(e["loc"]) and o[: len(e["loc"])] == e["loc"] for o in items)
    ]
    # one representative per location; within a union prefer a value error over a type mismatch
    best: dict[tuple, tuple[tuple, str]] = {}
    order: list[tuple] = []
    for err in errors:
        path, group = _error_path(err["loc"], data)
        msg = _toml_message(err, model)
        if err["type"] not in ("missing", "extra_forbidden", "value_error") and "input" in err:
            inp = err["input"]
            if isinstance(inp, dict) and "(got " not in msg and err["type"] in _TYPE_ERRORS:
                msg = f"{msg} (got a table)"
            elif not isinstance(inp, dict) and "(got " not in msg:
                text = toml_repr(inp)
                msg = f"{msg} (got {text if len(text) <= 60 else text[:57] + '...'})"
        score = (err["type"] not in _TYPE_ERRORS, path.count(".") + path.count("["))
        if group not in best:
            order.append(group)
            best[group] = (score, f"{path or '<top level>'}: {msg}")
        elif score > best[group][0]:
            best[group] = (score, f"{path or '<top level>'}: {msg}")
    # a misspelt key first: its "did you mean" also explains the "required key" of the real one
    first = next((g for g in order if "(did you mean " in best[g][1]), order[0])
    line = f"{file}: {best[first][1]}"
    if len(order) > 1:
        more = len(order) - 1
        line += f" (and {more} more error{'s' if more > 1 else ''})"
    return line


#: pydantic's phrases in a message that did not come through ``_format_validation_error`` (the
#: controller's parameter check, ``uvdp_mj.control.controller._checked``) → TOML's words
_PYDANTIC_PHRASES = (
    (r"Input should be a valid number(, unable to parse string as a number)?", "expected a number"),
    (r"Input should be a valid integer(, [^(]*)?", "expected an integer"),
    (r"Input should be a valid string", "expected a string"),
    (r"Input should be a valid boolean(, [^(]*)?", "expected true or false"),
    (r"Input should be a valid (tuple|list)", "expected an array [...]"),
    (r"Input should be an array", "expected an array"),
    (r"Input should be a valid dictionary( or instance of \w+)?", "expected a table"),
    (r"Input should be a finite number", "must be a finite number (not nan or ±inf)"),
    (r"(Tuple|List) should have at least (\d+) items? after validation, not (\d+)",
     r"needs \2 values, has \3"),
    (r"(Tuple|List) should have at most (\d+) items? after validation, not (\d+)",
     r"needs at most \2 values, has \3"),
    (r"Field required", "required key (not given)"),
    (r"Extra inputs are not permitted", "unknown key"),
    (r"Input should be", "must be"),
)  # fmt: skip


def toml_words(msg: str) -> str:
    """A message with pydantic's phrases replaced by TOML's words (``_PYDANTIC_PHRASES``)."""

    for pattern, words in _PYDANTIC_PHRASES:
        msg = re.sub(pattern, words, msg)
    return msg
