"""``uvdp export``: a finished run in another format (a ROS 2 bag)."""

from __future__ import annotations

from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "export"


def register(sub) -> None:
    ex = sub.add_parser(NAME, help="write a finished run in another format (--rosbag)")
    ex.add_argument("run_dir", help="a run directory (uvdp run --out)")
    ex.add_argument(
        "--rosbag", action="store_true",
        help="write RUN_DIR/rosbag (rosbag2, MCAP): the run's series as ROS 2 messages",
    )  # fmt: skip
    ex.add_argument(
        "--frames",
        choices=("ros", "ned"),
        default=None,
        help="frame convention (default: the run's ros2 controller's, else ros)",
    )
    ex.add_argument(
        "--namespace",
        default=None,
        help="topics' namespace (default: the run's ros2 controller's, else /uvdp)",
    )
    ex.set_defaults(func=cmd)


def cmd(args) -> int:
    run_dir = Path(args.run_dir)
    if not (run_dir / "summary.json").is_file():
        raise UvdpInputError(f"{run_dir}: not a run directory (no summary.json)")
    if not args.rosbag:
        raise UvdpInputError("uvdp export: give a format: --rosbag")
    from uvdp_mj.interfaces.ros2_bridge import require_ros2

    require_ros2("uvdp export --rosbag")
    if args.namespace is not None and not args.namespace.startswith("/"):
        raise UvdpInputError(f"--namespace: {args.namespace!r} is not an absolute ROS name")
    from uvdp_mj.interfaces.rosbag import write_rosbag

    dest = write_rosbag(run_dir, namespace=args.namespace, frames=args.frames)
    print(f"rosbag:    {dest}   (ros2 bag info {dest}; opens in Foxglove)")
    return common.EXIT_OK
