"""``uvdp bench``: the closed loop against a bare mj_step in one process (or a ros2 scenario's
round trip)."""

from __future__ import annotations

import json
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError, with_file
from uvdp_mj.interfaces.commands import common

NAME = "bench"


def register(sub) -> None:
    b = sub.add_parser(NAME, help="closed loop vs bare mj_step, one process")
    b.add_argument("scenario", nargs="?")
    b.add_argument("--json", action="store_true")
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--cold", action="store_true", help="also time a run with an empty JIT cache")
    b.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key (a ros2 scenario only: its round trip and real-time factor)",
    )  # fmt: skip
    b.set_defaults(func=cmd)


def cmd(args) -> int:
    if args.scenario is not None and not Path(args.scenario).is_file():
        raise UvdpInputError(f"{args.scenario}: file not found")
    if args.repeats < 1:
        raise UvdpInputError("--repeats: must be >= 1")
    if args.scenario is not None:
        from uvdp_mj.config.scenario import read_toml

        from_file = (read_toml(args.scenario).get("controller") or {}).get("name")
        names = [s.split("=", 1)[1].strip().strip("'\"") for s in args.set
                 if s.startswith("controller.name=")]  # fmt: skip
        if (names[-1] if names else from_file) == "ros2":  # an external node: its round trip
            from uvdp_mj.interfaces import ros2_bridge

            report = ros2_bridge.bench(args.scenario, args.set, repeats=args.repeats)
            if args.json:
                from uvdp_mj.simulation.metrics import clean

                print(json.dumps(clean(report), indent=2, allow_nan=False))
            else:
                print(ros2_bridge.format_bench(report))
            return common.EXIT_OK
    if args.set:
        raise UvdpInputError("--set: only with a scenario whose controller is ros2")
    from uvdp_mj.studies import bench

    try:
        report = bench.bench(args.scenario, repeats=args.repeats, cold=args.cold)
    except UvdpInputError as exc:
        raise UvdpInputError(with_file(exc, args.scenario)) from None
    if args.json:
        from uvdp_mj.simulation.metrics import clean

        print(json.dumps(clean(report), indent=2, allow_nan=False))
    else:
        print(bench.format_bench(report))
    return common.EXIT_OK
