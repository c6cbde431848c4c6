"""The tests' one scenario factory: ``make_scenario(base, **dotted_keys)`` → a validated Scenario.

``base`` is a scenario file (a path, absolute or relative to the repository), a TOML document (a
dict, or its text: a string with a newline), or None for ``MINIMAL`` (the RexROV held at rest by the pid, 1 s, no figures). Each
keyword is one dotted key, spelled with ``__`` for the dots (``sim__timestep=5e-4`` is
``sim.timestep``; a full dotted string through ``**{"plant.waves.hs": 2.0}`` works too); its value
replaces the key's (tables are created on the way), ``None`` deletes it; ``sets`` takes ``--set``
strings (``"a.b=TOML"``, applied first, as ``uvdp run --set`` does). The base's ``[expect]``
is dropped unless ``keep_expect=True`` (a test changes the case the limits were measured on).
Relative paths inside the scenario resolve from the base file's folder (the repository's
``tests/`` for a dict or MINIMAL). Load-time warnings are silenced: the tests that check them
load their files with ``load_scenario``.

Also a pytest fixture of the same name (tests/conftest.py).
"""

from __future__ import annotations

import copy
import tomllib
import warnings
from pathlib import Path
from typing import Any

from uvdp_mj.config.scenario import apply_overrides, read_toml, validate_scenario

REPO = Path(__file__).resolve().parents[1]
REXROV = REPO / "models" / "rov6dof.xml"

#: the smallest full scenario: the RexROV held at its start by the pid for 1 s
MINIMAL: dict[str, Any] = {
    "scenario": {"name": "test_case", "duration": 1.0, "seed": 0},
    "sim": {"timestep": 0.001, "control_period": 0.001},
    "vehicle": {"model": str(REXROV), "initial_pose": [0, 0, 10, 0, 0, 0]},
    "reference": {"setpoint": [0, 0, 10, 0, 0, 0]},
    "controller": {"name": "pid", "preset": "default"},
    "output": {"rerun": False, "plots": False, "decimation": 10},
}


def set_key(data: dict, dotted: str, value: Any) -> None:
    """``data[a][b][c] = value`` for ``dotted`` = "a.b.c" (None: delete the key)."""
    *parents, last = dotted.split(".")
    node = data
    for p in parents:
        node = node.setdefault(p, {})
    if value is None:
        node.pop(last, None)
    else:
        node[last] = copy.deepcopy(value)


def scenario_data(base: str | Path | dict | None = None, /, *, keep_expect: bool = False,
                  sets: list[str] | tuple[str, ...] = (), **keys: Any) -> tuple[dict, Path]:  # fmt: skip
    """The TOML document of ``make_scenario`` (before validation) and its source path."""
    if base is None or isinstance(base, dict):
        data = copy.deepcopy(MINIMAL if base is None else base)
        source = REPO / "tests" / "factory_scenario.toml"
    elif isinstance(base, str) and "\n" in base:
        data = tomllib.loads(base)
        source = REPO / "tests" / "factory_scenario.toml"
    else:
        source = Path(base) if Path(base).is_absolute() else REPO / base
        data = read_toml(source)
    if not keep_expect:
        data.pop("expect", None)
    apply_overrides(data, list(sets))
    for k, v in keys.items():
        set_key(data, k.replace("__", "."), v)
    return data, source


def make_scenario(base: str | Path | dict | None = None, /, *, keep_expect: bool = False,
                  sets: list[str] | tuple[str, ...] = (), **keys: Any):  # fmt: skip
    """A validated Scenario from ``base`` with the dotted keys changed (see the module docstring)."""
    data, source = scenario_data(base, keep_expect=keep_expect, sets=sets, **keys)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return validate_scenario(data, source)
