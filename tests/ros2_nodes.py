"""Test nodes for tests/test_ros2.py (plain rclpy, run in their own process):

    python tests/ros2_nodes.py MODE K [N]

MODE: ``stop`` — answer K odom messages with a zero wrench, then stay silent (a node that hangs);
``exit`` — the same, then exit (a node that dies); ``size`` — answer on cmd_thrusts with N values
(a wrong size when N is not the model's thruster count) from the first message; ``nan`` — a
zero wrench K times, then one with a NaN force; ``record`` — a zero wrench to every odom, and
every sensor message received (topics ``imu``, ``ahrs``, ``depth``, ``dvl``, ``usbl``) appended
as a JSON line to the file named by the environment variable UVDP_TEST_RECORD.
"""

import json
import math
import os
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
    if mode == "record":
        from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
        from sensor_msgs.msg import FluidPressure, Imu

        log = open(os.environ["UVDP_TEST_RECORD"], "a")  # noqa: SIM115

        def v3(v):
            return [v.x, v.y, v.z]

        def values(topic, m):
            if topic == "imu":
                return v3(m.linear_acceleration) + v3(m.angular_velocity)
            if topic == "ahrs":
                o = m.orientation
                return [o.x, o.y, o.z, o.w]
            if topic == "depth":
                return [m.fluid_pressure]
            if topic == "dvl":
                return v3(m.twist.twist.linear)
            return v3(m.pose.pose.position)

        def recorder(topic):
            def cb(m):
                st = m.header.stamp
                log.write(json.dumps([topic, st.sec, st.nanosec, values(topic, m)]) + "\n")
                log.flush()

            return cb

        for topic, cls in (("imu", Imu), ("ahrs", Imu), ("depth", FluidPressure),
                           ("dvl", TwistWithCovarianceStamped),
                           ("usbl", PoseWithCovarianceStamped)):  # fmt: skip
            node.create_subscription(cls, topic, recorder(topic), QoSProfile(depth=100))
    print("ready", flush=True)  # the test waits for it before it runs
    try:
        rclpy.spin(node)
    except (SystemExit, KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
