"""Controller and observer specs, and the one derive rule of every study.

**Deriving a scenario for a controller** (``derive``, the one rule of ``uvdp compare``, ``uvdp suite``
and ``uvdp tune``): a controller spec is ``NAME`` or ``NAME:PRESET``, and a label means what ran.
``NAME`` alone, when it is the scenario's own controller, runs the scenario's own ``[controller]``
table (preset and ``[controller.params]``) — ``uvdp compare`` labels that row ``NAME (scenario)``
(``own_label``). ``NAME:PRESET`` runs that preset and nothing else: the scenario is unchanged only
when its own table is exactly that preset (same name and preset, no parameters); otherwise — and
for any other controller — its ``[controller]`` table is replaced by ``{name, preset}`` (the
scenario's parameters belong to its own controller). The ``[expect]`` limits are the task's, not a
controller's: every controller (and every observer) of a compare or a suite is held to them, and
each row has its own ``status`` and ``passed`` (issue 30). ``output.compare`` variants are never
run by a study.


**Observers** (``--observers``, issue 21): ``uvdp suite``/``uvdp compare`` run every controller
spec × every observer name (``truth``, ``passive``, ``ekf``; ``parse_observers``). An observer
override sets ``navigation.observer`` and, as for a controller, drops ``[navigation.params]`` when
the observer is not the scenario's own (they belong to its own observer); the sensors and the
``[expect]`` limits are the scenario's. A scenario without ``[[navigation.sensors]]`` has nothing to estimate from:
``uvdp compare`` refuses it (exit 2, naming the file and ``navigation.sensors``), ``uvdp suite``
skips it for every pair with a printed reason (so that every pair's aggregate is over the same
scenarios) and refuses a selection where none is left. The anchor runs each scenario as written (its
own observer), so every pair of a scenario is scored against the same anchor cell; a board row's key
is ``NAME[:PRESET] @ OBSERVER`` (``pair_label``). The cells' metrics stay on the truth; the estimate's
health (the run's ``health.estimate``) is a per-cell record beside them.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError


def parse_spec(spec: str) -> tuple[str, str | None]:
    """A ``--controllers`` item → (name, preset), checked against the registry or the named class
    and its presets (input errors name ``--controllers``).

    ``"pid"`` → ("pid", None); ``"drfnn:robust"`` → ("drfnn", "robust") — a registered name is
    ``NAME[:PRESET]``. Anything else with a ``:`` is a reference ``TARGET:Class[:PRESET]``
    (``uvdp_mj.control.controller``): ``"pkg.mod:PD"``, ``"pkg.mod:PD:default"``, ``"dir/pd.py:PD"``,
    ``"dir/pd.py:PD:default"``; a file is relative to the working directory and returned absolute
    (the canonical form a scenario stores), so every scenario of a study loads the same file.
    """
    from uvdp_mj.control import tuned
    from uvdp_mj.control.controller import canonical_name, get_controller_class, registry

    text = spec.strip()
    parts = text.split(":")
    if not parts[0]:
        raise UvdpInputError(f"--controllers: empty controller name in '{spec}'")
    # NAME:tuned:PATH (a best.toml of uvdp tune, relative to the working directory)
    if len(parts) >= 3 and parts[0] in registry() and parts[1] == "tuned":
        parts = [parts[0], "tuned:" + ":".join(parts[2:])]
    if len(parts) == 1 or parts[0] in registry():
        if len(parts) > 2:
            raise UvdpInputError(
                f"--controllers: '{text}': a registered controller is NAME or NAME:PRESET"
            )
        name, preset = parts[0], (parts[1] if len(parts) == 2 else "")
    else:
        if len(parts) > 3:
            raise UvdpInputError(
                f"--controllers: '{text}': a reference is TARGET:Class or TARGET:Class:PRESET"
            )
        name, preset = ":".join(parts[:2]), (parts[2] if len(parts) == 3 else "")
    try:
        name = canonical_name(name)
        cls = get_controller_class(name)
        if preset:
            preset = tuned.canonical_preset(preset)
            cls.get_preset(preset)
    except ValueError as exc:
        raise UvdpInputError(f"--controllers: controller.name: {exc}") from None
    except UvdpInputError as exc:
        raise UvdpInputError(f"--controllers: {exc}") from None
    return name, (preset or None)


def parse_specs(text: str) -> list[tuple[str, str | None]]:
    specs = [parse_spec(s) for s in text.split(",") if s.strip()]
    if not specs:
        raise UvdpInputError("--controllers: give at least one controller (NAME or NAME:PRESET)")
    return specs


def parse_observers(text: str | None) -> list[str] | None:
    """An ``--observers`` list → observer names (None: the option was not given), each checked
    against the observers the compiled loop runs (``uvdp_mj.config.scenario.OBSERVERS``)."""
    from uvdp_mj.config.scenario import OBSERVERS

    if text is None:
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise UvdpInputError(f"--observers: give at least one observer ({', '.join(OBSERVERS)})")
    for n in names:
        if n not in OBSERVERS:
            why = "a plug-in observer is not supported yet; " if ":" in n else ""
            raise UvdpInputError(
                f"--observers: unknown observer '{n}' ({why}one of {', '.join(OBSERVERS)})"
            )
    if len(set(names)) != len(names):
        raise UvdpInputError("--observers: an observer is given twice")
    return names


def pair_label(name: str, preset: str | None, observer: str | None = None) -> str:
    """A board row's key: ``NAME[:PRESET]``, with `` @ OBSERVER`` when an observer was given."""
    label = spec_label(name, preset)
    return label if observer is None else f"{label} @ {observer}"


def row_label(row: dict) -> str:
    return pair_label(row["controller"], row["preset"], row.get("observer"))


def spec_label(name: str, preset: str | None) -> str:
    """``NAME[:PRESET]``; a file reference shows its file name only (``pd.py:PD:default``), so a
    label never holds a path separator (``uvdp compare`` names a run directory after it)."""
    from uvdp_mj.control.controller import is_reference
    from uvdp_mj.control.tuned import PREFIX, is_file_preset

    if is_reference(name):
        target, _, attr = name.rpartition(":")
        if target.endswith(".py") or "/" in target:
            name = f"{Path(target).name}:{attr}"
    if is_file_preset(preset):  # tuned:PATH → tuned:<its folder> (a best.toml) or <its file name>
        f = Path(preset[len(PREFIX) :])
        preset = PREFIX + (f.parent.name if f.name == "best.toml" and f.parent.name else f.name)
    return name if preset is None else f"{name}:{preset}"


#: the label suffix of the scenario's own [controller] table (``own_label``)
OWN_SUFFIX = " (scenario)"


def own_label(name: str) -> str:
    """The label of a row that ran the scenario's own ``[controller]`` table: ``NAME (scenario)``
    (its preset, if any, and its parameters are the scenario file's, not a named preset's)."""
    return spec_label(name, None) + OWN_SUFFIX


def is_own(data: dict, name: str, preset: str | None) -> bool:
    """Whether spec ``name[:preset]`` runs a scenario's own ``[controller]`` table unchanged (the
    derive rule of the module docstring): ``NAME`` alone naming its controller, or ``NAME:PRESET``
    when the table is exactly that preset (no parameters)."""
    own = data.get("controller", {})
    if not isinstance(own, dict) or own.get("name") != name:
        return False
    if preset is None:
        return True
    return own.get("preset") == preset and not own.get("params")


def derive_data(data: dict, name: str, preset: str | None) -> dict:
    """The derive rule (module docstring) on a TOML document (mutated and returned)."""
    same = is_own(data, name, preset)
    if not same:  # [expect] stays: the task's limits hold for every controller
        data["controller"] = {"name": name} | ({"preset": preset} if preset else {})
    data.setdefault("output", {})["compare"] = {}
    return data


def derive_overrides(own: dict, overrides: dict) -> dict:
    """The derive rule for a sweep sample's overrides (``uvdp sweep``): a sample that switches to
    another controller (``controller.name`` or ``controller.preset``) starts from that controller's
    own parameters and is held only to not diverging; sampled ``controller.params.*`` keys still
    apply (they come after). ``own``: the base file's ``[controller]`` table."""
    name = overrides.get("controller.name", own.get("name"))
    preset = overrides.get("controller.preset", own.get("preset"))
    same = name == own.get("name") and preset == own.get("preset")
    if same or "controller.params" in overrides:
        return overrides
    return {"controller.params": {}, "expect": {}, **overrides}


def has_nav_sensors(data: dict) -> bool:
    """Whether a TOML document declares ``[[navigation.sensors]]`` (an observer has inputs)."""
    nav = data.get("navigation")
    return isinstance(nav, dict) and bool(nav.get("sensors"))


def observe_data(data: dict, observer: str, source) -> dict:
    """The observer override (module docstring) on a TOML document (mutated and returned)."""
    if not has_nav_sensors(data):
        raise UvdpInputError(
            f"{source}: navigation.sensors: none, so --observers {observer} has nothing to "
            "estimate from (give the scenario [[navigation.sensors]] tables)"
        )
    nav = data["navigation"]
    if nav.get("observer", "truth") != observer:
        # the scenario's parameters belong to its own observer (as for a controller); its
        # [expect] limits are the task's and stay
        nav.pop("params", None)
    nav["observer"] = observer
    return data


def derive(
    path: str | Path, name: str, preset: str | None = None, sets=None, observer: str | None = None
):
    """The scenario at ``path`` (with ``--set`` overrides) for controller ``name[:preset]`` (and,
    if given, ``observer``: ``observe_data``)."""
    from uvdp_mj.config.scenario import apply_overrides, read_toml, validate_scenario
    from uvdp_mj.control.controller import canonical_name
    from uvdp_mj.control.tuned import canonical_preset

    data = read_toml(path)
    try:
        apply_overrides(data, sets)
    except UvdpInputError as exc:
        raise UvdpInputError(f"{path}: {exc}") from None
    own = data.get("controller")
    if isinstance(own, dict) and isinstance(own.get("name"), str):
        # the file's own plug-in reference (and tuned:PATH preset) in the canonical form a spec
        # has (parse_spec)
        with contextlib.suppress(ValueError):
            own["name"] = canonical_name(own["name"], Path(path).resolve().parent)
        if isinstance(own.get("preset"), str):
            with contextlib.suppress(ValueError):
                own["preset"] = canonical_preset(own["preset"], Path(path).resolve().parent)
    if observer is not None:
        observe_data(data, observer, path)
    return validate_scenario(derive_data(data, name, preset), source=path)
