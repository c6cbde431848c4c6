"""A tuned result as a preset: the ``best.toml`` that ``uvdp tune`` writes, read back as
``preset = "tuned:PATH"``.

``uvdp tune`` searches *multipliers* of a preset's values (``uvdp_mj.control.controller.Search``), so its
result is a vehicle rule again: "the base preset's rule × these multipliers". ``best.toml`` says
exactly that (and no absolute gains, which belong to the vehicle they were resolved for)::

    [tuned]
    controller = "pid"             # the controller the multipliers belong to
    base_preset = "default"        # the rule they scale (absent: the Params defaults)
    [tuned.scale]                  # labels of the controller's search_space → multiplier
    Kp_pos = 1.83
    ...

Run it on any vehicle with ``[controller] name = "pid"`` and ``preset = "tuned:PATH"`` (PATH
relative to the scenario file, as every path of a scenario; ``--set
'controller.preset="tuned:/abs/best.toml"'`` works too, and ``--controllers pid:tuned:PATH`` in
compare, suite and tune, relative to the working directory). The preset resolves, per run, the
base preset's rule for that run's vehicle times the multipliers — what the shipped ``tuned``
presets do (``uvdp_mj.controllers.common.tuned_rule``); ``[controller.params]`` still override it.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from uvdp_mj.core.errors import UvdpInputError

#: the prefix of a preset read from a file
PREFIX = "tuned:"
TABLE = "tuned"


def is_file_preset(preset: str | None) -> bool:
    return isinstance(preset, str) and preset.startswith(PREFIX)


def canonical_preset(preset: str | None, base_dir: str | Path | None = None) -> str | None:
    """``tuned:PATH`` with PATH made absolute (relative to ``base_dir``, default the working
    directory); any other preset unchanged. The file need not exist yet (checked when used).
    ValueError for an empty PATH."""
    if not is_file_preset(preset):
        return preset
    target = preset[len(PREFIX) :]
    if not target:  # a ValueError: the scenario's validator names the key
        raise ValueError("'tuned:PATH' needs the path of a best.toml written by uvdp tune")
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    return PREFIX + str((base / Path(target).expanduser()).resolve())


def read(path: str | Path) -> dict[str, Any]:
    """The ``[tuned]`` table of a best.toml: {controller, base_preset, scale}; input errors name
    ``controller.preset`` and the file."""
    p = Path(path)
    where = f"controller.preset: 'tuned:{p}'"
    if not p.is_file():
        raise UvdpInputError(f"{where}: file not found")
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UvdpInputError(f"{where}: not a TOML file: {exc}") from None
    t = doc.get(TABLE)
    if not isinstance(t, dict):
        raise UvdpInputError(f"{where}: no [{TABLE}] table (a best.toml written by uvdp tune)")
    name, base, scale = t.get("controller"), t.get("base_preset"), t.get("scale", {})
    if not isinstance(name, str):
        raise UvdpInputError(f"{where}: {TABLE}.controller: the controller's name (a string)")
    if base is not None and not isinstance(base, str):
        raise UvdpInputError(f"{where}: {TABLE}.base_preset: a preset name (a string)")
    if not isinstance(scale, dict) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        for v in scale.values()
    ):
        raise UvdpInputError(f"{where}: {TABLE}.scale: labels → multipliers (finite numbers > 0)")
    return {
        "controller": name,
        "base_preset": base,
        "scale": {k: float(v) for k, v in scale.items()},
    }


def preset(cls: type, spec: str):
    """The ``Preset`` of ``tuned:PATH`` for controller class ``cls``: the file's base preset's
    rule × its multipliers (checked against ``cls``: its name, presets and search space)."""
    from uvdp_mj.control.controller import Preset, apply_scale, get_controller_class

    path = spec[len(PREFIX) :]
    t = read(path)
    try:
        same = t["controller"] == cls.name or get_controller_class(t["controller"]) is cls
    except UvdpInputError:
        same = False
    if not same:
        raise UvdpInputError(
            f"controller.preset: 'tuned:{path}' holds multipliers of '{t['controller']}', "
            f"not of '{cls.name}'"
        )
    unknown = sorted(set(t["scale"]) - set(cls.search_space))
    if unknown:
        known = ", ".join(sorted(cls.search_space)) or "none"
        raise UvdpInputError(
            f"controller.preset: 'tuned:{path}': {TABLE}.scale.{unknown[0]} is not in "
            f"{cls.name}'s search space ({known})"
        )
    base = t["base_preset"]
    if is_file_preset(base):
        raise UvdpInputError(f"controller.preset: 'tuned:{path}': the base preset is a name")
    base_rule = cls.get_preset(base).rule if base is not None else None

    def rule(context) -> dict:
        values = dict(base_rule(context)) if base_rule is not None else {}
        values = apply_scale(cls, values, t["scale"])
        return cls.bound(context, values) if cls.bound is not None else values

    rule.__doc__ = f"{base or 'the Params defaults'} × the multipliers of {path}"
    return Preset(f"{base or 'defaults'} × multipliers from {path}", rule)


def _fmt(v: float) -> str:
    return repr(float(v))


def write_text(controller: str, base_preset: str | None, scale: dict[str, float],
               header: list[str]) -> str:  # fmt: skip
    """The text of a best.toml (``header``: comment lines without the leading '# ')."""
    lines = [f"# {h}" if h else "#" for h in header]
    lines += [f"[{TABLE}]", f'controller = "{controller}"']
    if base_preset is not None:
        lines.append(f'base_preset = "{base_preset}"')
    lines += ["", f"[{TABLE}.scale]"]
    lines += [f"{k} = {_fmt(v)}" for k, v in scale.items()]
    return "\n".join(lines) + "\n"
