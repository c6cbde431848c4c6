"""``uvdp keys``: the scenario key reference (docs/SCENARIO.md), or the keys under a prefix."""

from __future__ import annotations

import sys

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "keys"


def register(sub) -> None:
    k = sub.add_parser(
        NAME,
        help="the scenario key reference (docs/SCENARIO.md): type, unit, default, range, meaning",
    )
    k.add_argument("prefix", nargs="?", help="a dotted key or table, e.g. plant.waves")
    k.set_defaults(func=cmd)


def cmd(args) -> int:
    """The key reference (docs/SCENARIO.md), or the keys under a dotted prefix."""
    from uvdp_mj.config import keyref

    prefix = args.prefix
    if prefix and not keyref.select(prefix):
        near = keyref.suggest(prefix)
        hint = f" (did you mean {near}?)" if near else " (`uvdp keys` lists every key)"
        raise UvdpInputError(f"keys: no scenario key or table '{prefix}'{hint}")
    sys.stdout.write(keyref.render(prefix))
    return common.EXIT_OK
