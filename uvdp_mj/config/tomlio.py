"""TOML in and out: ``read_toml`` (a file → dict, errors naming the file) and the one TOML writer.

``toml_value`` writes a Python value as a TOML value that ``tomllib`` reads back to the same value:
strings as basic strings with TOML's escapes (quotes, backslashes, control characters; any other
character as itself, so non-ASCII text stays text), floats by ``repr`` (``inf``, ``nan``), lists,
inline tables (keys quoted where they are not bare), dates and times. ``toml_repr`` is the same
writer for a value in a message ("(got …)"): a string in single quotes where TOML allows a literal
string, and ``nothing`` for None.
"""

from __future__ import annotations

import datetime
import math
import re
import tomllib
from pathlib import Path
from typing import Any

from uvdp_mj.core.errors import UvdpInputError

__all__ = ["read_toml", "toml_value", "toml_repr", "toml_key"]

#: TOML's short escapes in a basic string; any other control character is \\uXXXX
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
            "\r": "\\r"}  # fmt: skip
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
#: what a literal string ('…') may not hold: its quote and control characters other than tab
_NOT_LITERAL = re.compile(r"['\x00-\x08\x0a-\x1f\x7f]")


def _basic(s: str) -> str:
    out = (_ESCAPES.get(c) or (f"\\u{ord(c):04x}" if c < " " or c == "\x7f" else c) for c in s)
    return '"' + "".join(out) + '"'


def toml_key(k: Any) -> str:
    """A table key: bare where TOML allows it, else a basic string."""
    k = str(k)
    return k if _BARE_KEY.fullmatch(k) else _basic(k)


def _write(v: Any, message: bool, what: str) -> str:
    if hasattr(v, "dtype") and hasattr(v, "item") and getattr(v, "shape", None) == ():
        v = v.item()  # a numpy scalar: its Python value (repr(np.float64) is not TOML)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(float(v))
    if isinstance(v, int):
        return str(int(v))
    if isinstance(v, str):
        return f"'{v}'" if message and not _NOT_LITERAL.search(v) else _basic(v)
    if isinstance(v, datetime.date | datetime.time):
        return v.isoformat()
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_write(x, message, what) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{toml_key(k)} = {_write(x, message, what)}" for k, x in v.items())
        return "{ " + ", ".join(items) + " }" if v else "{}"
    if v is None:
        if message:
            return "nothing"
        raise UvdpInputError(f"{what} is None (TOML has no null)")
    if message:
        return repr(v)
    raise TypeError(f"{what}: {type(v).__name__} has no TOML form ({v!r})")


def toml_value(v: Any, what: str = "a value") -> str:
    """``v`` as a TOML value that ``tomllib`` reads back as ``v`` (tuples as lists). None is an
    ``UvdpInputError`` ``"<what> is None (TOML has no null)"``."""
    return _write(v, False, what)


def toml_repr(v: Any, basic: bool = False) -> str:
    """A value as TOML writes it (``true``, ``nan``, ``'text'``, ``[1, 2]``, ``{ a = 1 }``,
    ``2026-01-01``), for the "(got …)" of an error line; ``basic``: strings in double quotes
    (TOML basic strings, as in a ``--set`` of a shell command). None is ``nothing``."""
    if basic:
        return _write(v, True, "") if v is None else _write_basic(v)
    return _write(v, True, "")


def _write_basic(v: Any) -> str:
    # the writer's form, with None as "nothing" (a message, not a file)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_repr(x, True) for x in v) + "]"
    if isinstance(v, dict):
        items = (f"{toml_key(k)} = {toml_repr(x, True)}" for k, x in v.items())
        return "{ " + ", ".join(items) + " }" if v else "{}"
    try:
        return toml_value(v)
    except TypeError:
        return repr(v)


def read_toml(path: str | Path) -> dict:
    """A TOML file as a dict; missing file and syntax errors → UvdpInputError naming the file."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise UvdpInputError(f"{p}: file not found") from None
    except IsADirectoryError:
        raise UvdpInputError(f"{p}: is a directory, not a scenario file") from None
    except PermissionError:
        raise UvdpInputError(f"{p}: permission denied") from None
    except UnicodeDecodeError as exc:
        raise UvdpInputError(f"{p}: not UTF-8 text ({exc.reason})") from None
    except tomllib.TOMLDecodeError as exc:
        raise UvdpInputError(f"{p}: TOML syntax error: {exc}") from None
