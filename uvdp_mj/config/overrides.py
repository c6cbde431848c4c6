"""Dotted-key overrides of a TOML document: one parser for ``--set`` and for sweeps.

``uvdp run --set a.b.c=VALUE``, ``uvdp sweep --set …`` (the sweep file's own keys) and the values a
sweep draws for its axes (``parameters."plant.faults.0.at"``, ``[set]``) all go through
``apply_overrides``: the key is split by ``key_parts`` (TOML-style: a quoted segment may hold dots,
``parameters."vehicle.overrides.mass_scale"``), VALUE is parsed by ``parse_value`` (TOML if it
parses, else the bare string; never evaluated), intermediate tables are created and a digit
segment indexes a list (``plant.faults.12.at``).
"""

from __future__ import annotations

import copy
import re
import tomllib
from typing import Any

from uvdp_mj.config.tomlio import toml_repr
from uvdp_mj.core.errors import UvdpInputError

__all__ = ["apply_overrides", "key_parts", "parse_value", "split_override", "override_keys"]

#: a segment TOML writes without quotes
_BARE = re.compile(r"[A-Za-z0-9_-]+")


def parse_value(text: str) -> Any:
    """A --set value: TOML if it parses, else the bare string. Never evaluated."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def split_override(item: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` → (KEY stripped, VALUE parsed by ``parse_value``)."""
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise UvdpInputError(f"--set {item!r}: expected KEY=VALUE (e.g. controller.params.K=300)")
    return key, parse_value(value.strip())


def key_parts(key: str) -> list[str]:
    """A dotted key's segments: split at the dots outside quotes, each bare segment stripped, a
    quoted one (``"…"`` or ``'…'``) read as a TOML string (``a."b.c".d`` → ``a``, ``b.c``, ``d``)."""
    parts: list[str] = []
    i, n = 0, len(key)
    while True:
        while i < n and key[i] in " \t":
            i += 1
        if i < n and key[i] in "\"'":
            q = key[i]
            j = i + 1
            while j < n and key[j] != q:
                j += 2 if q == '"' and key[j] == "\\" else 1
            try:
                part = tomllib.loads(f"v = {key[i : j + 1]}")["v"] if j < n else None
            except tomllib.TOMLDecodeError:
                part = None
            rest = key[j + 1 :].lstrip(" \t")
            if part is None or (rest and rest[0] != "."):
                raise UvdpInputError(
                    f"--set {key}: not a TOML key (quote a dotted name: "
                    f'parameters."vehicle.overrides.mass_scale"=...)'
                )
            parts.append(part)
            i = n - len(rest)
        else:
            j = key.find(".", i)
            j = n if j < 0 else j
            part = key[i:j].strip()
            if not part:
                raise UvdpInputError(f"--set {key}: empty key segment")
            parts.append(part)
            i = j
        if i >= n:
            return parts
        i += 1  # the dot
        if i >= n:
            raise UvdpInputError(f"--set {key}: empty key segment")


def dotted(parts: list[str]) -> str:
    """Segments as one dotted key, quoting those that are not bare (``parameters."sim.timestep"``)."""
    return ".".join(p if _BARE.fullmatch(p) else f'"{p}"' for p in parts)


def _assign(data: dict, key: str, value: Any, flat: tuple[str, ...]) -> None:
    parts = key_parts(key)
    if parts[0] in flat and len(parts) > 1:
        # a table of dotted keys (a sweep's [set]: scenario keys, applied to the base per sample)
        parts = [parts[0], ".".join(parts[1:])]
    cur: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = dotted(parts[: i + 1])
        if isinstance(cur, list):
            if not part.isdigit() or int(part) >= len(cur):
                raise UvdpInputError(
                    f"--set {key}: {where}: index out of range (list has {len(cur)} items)"
                )
            if last:
                cur[int(part)] = copy.deepcopy(value)  # never alias the caller's tables
            else:
                cur = cur[int(part)]
        elif last:
            # a copy: a later "a.b" must not write into the caller's {} given as "a"
            cur[part] = copy.deepcopy(value)
        else:
            nxt = cur.setdefault(part, {})
            if not isinstance(nxt, dict | list):
                raise UvdpInputError(
                    f"--set {key}: {where} is a value ({toml_repr(nxt)}), not a table"
                )
            cur = nxt


def apply_overrides(
    data: dict, overrides: list[str] | dict[str, Any] | None, *, flat: tuple[str, ...] = ()
) -> dict:
    """Apply dotted-key overrides to a (nested dict) TOML document, in place; returns it.

    ``overrides`` is a list of ``"a.b.c=VALUE"`` strings (VALUE parsed as TOML) or a mapping
    ``{"a.b.c": value}`` of already-typed values (used by sweeps and ``uvdp compare``).
    ``flat``: top-level tables whose keys are dotted keys themselves (a sweep's ``set``):
    ``set.scenario.duration`` writes the key ``"scenario.duration"`` of ``[set]``.
    """
    if not overrides:
        return data
    items = overrides.items() if isinstance(overrides, dict) else map(split_override, overrides)
    for key, value in items:
        _assign(data, str(key), value, flat)
    return data


def override_keys(overrides: Any) -> list[str]:
    """The keys of ``--set`` items or of an override mapping, as given (stripped)."""
    if not overrides:
        return []
    if isinstance(overrides, dict):
        return [str(k).strip() for k in overrides]
    return [item.partition("=")[0].strip() for item in overrides]


def flatten_set(table: dict, prefix: str = "") -> dict[str, Any]:
    """[set] → {dotted key: value}: a non-empty table is merged key by key; {} stays a value."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten_set(v, f"{name}."))
        else:
            out[name] = v
    return out
