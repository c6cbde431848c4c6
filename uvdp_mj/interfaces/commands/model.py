"""``uvdp model``: a vehicle's Fossen parameters, TAM, actuated/passive DOFs and largest step."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "model"


def register(sub) -> None:
    m = sub.add_parser(
        NAME, help="the vehicle's Fossen parameters, TAM, actuated/passive DOFs and largest step"
    )
    m.add_argument("model", help="an MJCF file or a shipped model's name (rov6dof, bluerov2, ...)")
    m.add_argument("--json", action="store_true")
    m.add_argument(
        "--check",
        action="store_true",
        help="validate the file as a vehicle: one-line OK (exit 0) or error (exit 2)",
    )
    m.set_defaults(func=cmd)


def cmd(args) -> int:
    from uvdp_mj.core.data import resolve_model_name
    from uvdp_mj.physics import vehicle

    path = Path(args.model)
    if not path.is_file():
        shipped = resolve_model_name(args.model)  # a shipped model by name ("bluerov2")
        if shipped is None:
            raise UvdpInputError(f"{path}: file not found")
        path = shipped
    if args.check:
        desc, summary = vehicle.check(path)
        if args.json:
            print(json.dumps(desc.report(), indent=2, allow_nan=False))
        print(summary, file=sys.stderr if args.json else sys.stdout)
        return common.EXIT_OK
    desc = vehicle.describe(vehicle.load_model(path), path)
    if args.json:
        print(json.dumps(desc.report(), indent=2, allow_nan=False))
    else:
        print(vehicle.format_report(desc))
    return common.EXIT_OK
