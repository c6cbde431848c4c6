"""uvdp_mj.config.tomlio: the one TOML writer reads back (tomllib) as what it wrote.

Strings with quotes, backslashes, newlines, control characters, DEL and non-ASCII text (including
characters outside the BMP) round-trip through ``toml_value``, through ``toml_repr(basic=True)``
(the ``--set`` arguments a sweep prints to reproduce a sample) and through ``uvdp tune``'s
best.toml writer (``studies.study._toml_value``, which calls it; it used to write ``"{v}"``
without escaping anything).
"""

from __future__ import annotations

import datetime
import math
import tomllib

import numpy as np
import pytest

from uvdp_mj.config.overrides import parse_value
from uvdp_mj.config.tomlio import toml_repr, toml_value
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.studies.study import _toml_value as study_toml_value

STRINGS = [
    "plain",
    'say "hi"',
    "it's",
    "back\\slash and \\n literally",
    'C:\\path\\"quoted"',
    "two\nlines\r\nand a\ttab",
    "bell \x07, escape \x1b, nul \x00, del \x7f",
    "Fossen ν̇ = M⁻¹(τ − Cν − Dν − g)",
    "ümlaut, 日本語, emoji 🚤 (outside the BMP)",
    "",
    "'",
    '"""',
]


def _read(text: str):
    return tomllib.loads(f"v = {text}")["v"]


@pytest.mark.parametrize("writer", [toml_value, study_toml_value], ids=["tomlio", "study"])
@pytest.mark.parametrize("s", STRINGS)
def test_strings_round_trip(writer, s):
    assert _read(writer(s)) == s


@pytest.mark.parametrize("s", STRINGS)
def test_set_arguments_round_trip(s):
    # what `uvdp sweep` prints to rerun a sample: --set KEY=<toml_repr(value, basic=True)>
    assert parse_value(toml_repr(s, basic=True)) == s
    assert _read(toml_repr(s, basic=True)) == s


def test_values_round_trip():
    cases = [True, False, 0, -7, 2**63 - 1, 1.5, -0.0, 1e-300, 1e308, [1, 2.5, "a"], [],
             [[1, 2], ["x", [True]]], {"a": 1, "b.c": "d", "e f": [1.0], "ü": {"k": "v"}},
             datetime.date(2026, 12, 24), datetime.time(7, 32, 5)]  # fmt: skip
    for v in cases:
        assert _read(toml_value(v)) == v, v
    assert _read(toml_value((1, "t"))) == [1, "t"]  # a tuple is an array
    assert math.isnan(_read(toml_value(float("nan"))))
    assert _read(toml_value(-math.inf)) == -math.inf
    # numpy scalars as their values (repr(np.float64(1.5)) is "np.float64(1.5)")
    assert _read(toml_value([np.float64(1.5), np.int64(3), np.bool_(True)])) == [1.5, 3, True]


def test_none_has_no_toml_form():
    with pytest.raises(
        UvdpInputError, match=r"^best.toml: a parameter is None \(TOML has no null\)$"
    ):
        study_toml_value([1, None])
    with pytest.raises(TypeError, match="object has no TOML form"):
        toml_value(object())
    assert toml_repr(None) == "nothing" and toml_repr([None], basic=True) == "[nothing]"


def test_messages_keep_literal_strings_where_toml_allows_them():
    assert toml_repr("x") == "'x'" and toml_repr("back\\slash") == "'back\\slash'"
    # a literal string cannot hold its quote or a control character: a basic one then
    for s in ("it's", "a\nb", "del \x7f", "cr \r"):
        assert _read(toml_repr(s)) == s
