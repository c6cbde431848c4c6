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
    report, text = run_bench(args.scenario, sets=args.set, repeats=args.repeats, cold=args.cold)
    if args.json:
        from uvdp_mj.simulation.metrics import clean

        print(json.dumps(clean(report), indent=2, allow_nan=False))
    else:
        print(text(report))
    return common.EXIT_OK


def run_bench(scenario=None, *, sets=(), repeats: int = 5, cold: bool = False):
    """The benchmark of ``scenario`` (default the paper case): (report, its formatter). A ros2
    scenario (its file's or a ``--set controller.name``) times the external node's round trip
    and real-time factor (``interfaces.ros2_bridge.bench``, ``sets`` applied); any other the
    closed loop against a bare mj_step (``studies.bench``; ``sets`` refused)."""
    sets = list(sets or [])
    if scenario is not None and not Path(scenario).is_file():
        raise UvdpInputError(f"{scenario}: file not found")
    if repeats < 1:
        raise UvdpInputError("--repeats: must be >= 1")
    if scenario is not None:
        from uvdp_mj.config.scenario import read_toml

        from_file = (read_toml(scenario).get("controller") or {}).get("name")
        names = [s.split("=", 1)[1].strip().strip("'\"") for s in sets
                 if s.startswith("controller.name=")]  # fmt: skip
        if (names[-1] if names else from_file) == "ros2":  # an external node: its round trip
            from uvdp_mj.interfaces import ros2_bridge

            return ros2_bridge.bench(scenario, sets, repeats=repeats), ros2_bridge.format_bench
    if sets:
        raise UvdpInputError("--set: only with a scenario whose controller is ros2")
    from uvdp_mj.studies import bench

    try:
        return bench.bench(scenario, repeats=repeats, cold=cold), bench.format_bench
    except UvdpInputError as exc:
        raise UvdpInputError(with_file(exc, scenario)) from None
