#!/usr/bin/env python3
"""A PD station-keeping node in plain rclpy, for ``controller.name = "ros2"`` (uvdp-mj).

    python examples/ros2/pd_node.py --ros-args -p use_sim_time:=true            # namespace /uvdp
    python examples/ros2/pd_node.py --ros-args -r __ns:=/uvdp/w1 -p use_sim_time:=true

It subscribes to ``odom`` (nav_msgs/Odometry: what the controller sees; pose in ``map``, ENU,
twist in ``base_link``, FLU — REP 103/105) and ``reference`` (nav_msgs/Odometry: the set-point's
pose and its velocity in the world frame), pairs the two by stamp and answers each pair with a
``cmd_wrench`` (geometry_msgs/WrenchStamped, base_link, the same stamp). The law, in the world
frame for the position and on SO(3) for the attitude:

    f_w = −Kp_p (p − p_r) − Kd_p (v_w − v_r) + [0, 0, −net_buoyancy]      (v_w = R v_b)
    f_b = Rᵀ f_w
    m_b = −Kp_a log(R_rᵀ R) − Kd_a (ω_b − Rᵀ ω_r)

Kp_p = kp[0:3], Kp_a = kp[3:6] (N/m, N·m/rad), Kd likewise (N·s/m, N·m·s/rad); the x and y
gains should be equal (ENU swaps them with NED's). ``net_buoyancy`` (N, buoyancy − weight) is
the restoring force's feed-forward. Nothing here imports uvdp_mj: it is any ROS 2 node. The
same law as an in-process plug-in is ``pd_plugin.py`` beside this file.
"""

import math

import numpy as np
import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile


def quat_matrix(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def rotation_log(R):
    """The rotation vector (axis · angle, rad) of R through its quaternion (w ≥ 0; < 180°)."""
    w = 0.5 * math.sqrt(max(1e-18, 1.0 + R[0, 0] + R[1, 1] + R[2, 2]))
    u = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (4.0 * w)
    s = float(np.linalg.norm(u))  # sin(angle / 2)
    if s < 1e-12:
        return 2.0 * u  # small angle: angle ≈ 2 sin(angle / 2)
    return u * (2.0 * math.atan2(s, w) / s)


class PDNode(Node):
    def __init__(self):
        super().__init__("pd_station_keeping", namespace="/uvdp")  # -r __ns:=… overrides it
        self.declare_parameter("kp", [2000.0, 2000.0, 2000.0, 8000.0, 8000.0, 8000.0])
        self.declare_parameter("kd", [4000.0, 4000.0, 4000.0, 6000.0, 6000.0, 6000.0])
        self.declare_parameter("net_buoyancy", 0.0)
        self.kp = np.array(self.get_parameter("kp").value, float)
        self.kd = np.array(self.get_parameter("kd").value, float)
        self.nb = float(self.get_parameter("net_buoyancy").value)
        q = QoSProfile(depth=10)
        self.pub = self.create_publisher(WrenchStamped, "cmd_wrench", q)
        self.create_subscription(Odometry, "odom", self.on_odom, q)
        self.create_subscription(Odometry, "reference", self.on_reference, q)
        self.odom, self.ref = {}, {}  # stamp → message: pair odom and reference by stamp

    @staticmethod
    def key(msg):
        return msg.header.stamp.sec, msg.header.stamp.nanosec

    def on_odom(self, msg):
        self.odom[self.key(msg)] = msg
        self.answer(self.key(msg))

    def on_reference(self, msg):
        self.ref[self.key(msg)] = msg
        self.answer(self.key(msg))

    def answer(self, k):
        if k not in self.odom or k not in self.ref:
            return
        o, r = self.odom.pop(k), self.ref.pop(k)
        for d in (self.odom, self.ref):  # anything older will never be paired
            for old in [s for s in d if s < k]:
                del d[old]
        P = o.pose.pose.position
        R = quat_matrix(o.pose.pose.orientation)
        v_b = np.array([o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z])
        w_b = np.array([o.twist.twist.angular.x, o.twist.twist.angular.y, o.twist.twist.angular.z])
        Pr = r.pose.pose.position
        Rr = quat_matrix(r.pose.pose.orientation)
        v_r = np.array([r.twist.twist.linear.x, r.twist.twist.linear.y, r.twist.twist.linear.z])
        w_r = np.array([r.twist.twist.angular.x, r.twist.twist.angular.y, r.twist.twist.angular.z])
        e_p = np.array([P.x - Pr.x, P.y - Pr.y, P.z - Pr.z])
        f_w = -self.kp[:3] * e_p - self.kd[:3] * (R @ v_b - v_r)
        f_w[2] -= self.nb  # ENU: z up, a positive net buoyancy is pushed down
        f_b = R.T @ f_w
        m_b = -self.kp[3:] * rotation_log(Rr.T @ R) - self.kd[3:] * (w_b - R.T @ w_r)
        cmd = WrenchStamped()
        cmd.header.stamp = o.header.stamp
        cmd.header.frame_id = o.child_frame_id
        cmd.wrench.force.x, cmd.wrench.force.y, cmd.wrench.force.z = map(float, f_b)
        cmd.wrench.torque.x, cmd.wrench.torque.y, cmd.wrench.torque.z = map(float, m_b)
        self.pub.publish(cmd)


def main():
    rclpy.init()
    node = PDNode()
    print(f"pd_station_keeping: answering {node.resolve_topic_name('odom')} on "
          f"{node.resolve_topic_name('cmd_wrench')}", flush=True)  # fmt: skip
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
