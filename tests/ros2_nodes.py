"""Test nodes for tests/test_ros2.py (plain rclpy, run in their own process):

    python tests/ros2_nodes.py MODE K [N]

MODE: ``stop`` — answer K odom messages with a zero wrench, then stay silent (a node that hangs);
``exit`` — the same, then exit (a node that dies); ``size`` — answer on cmd_thrusts with N values
(a wrong size when N is not the model's thruster count) from the first message; ``nan`` — a
zero wrench K times, then one with a NaN force.
"""

import math
import sys

import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64MultiArray


def main():
    args = sys.argv[1 : sys.argv.index("--ros-args")] if "--ros-args" in sys.argv else sys.argv[1:]
    mode, k = args[0], int(args[1])
    n = int(args[2]) if len(args) > 2 else 0
    rclpy.init()
    node = Node("uvdp_test_node")
    q = QoSProfile(depth=10)
    if mode == "size":
        pub = node.create_publisher(Float64MultiArray, "cmd_thrusts", q)
    else:
        pub = node.create_publisher(WrenchStamped, "cmd_wrench", q)
    seen = [0]

    def on_odom(msg):
        seen[0] += 1
        if mode == "size":
            out = Float64MultiArray()
            out.data = [0.0] * n
            pub.publish(out)
            return
        if seen[0] > k and mode in ("stop", "exit"):
            if mode == "exit":
                raise SystemExit(0)
            return
        out = WrenchStamped()
        out.header.stamp = msg.header.stamp
        if mode == "nan" and seen[0] > k:
            out.wrench.force.y = math.nan
        pub.publish(out)

    node.create_subscription(Odometry, "odom", on_odom, q)
    try:
        rclpy.spin(node)
    except (SystemExit, KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
