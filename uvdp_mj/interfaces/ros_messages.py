"""The ROS 2 messages of a run: one builder for the live bridge (``ros2_bridge``) and the bag
(``rosbag``), so both carry the same topics, types, frames and covariances.

Topics (relative to the namespace, DESIGN.md §10): ``odom`` and ``odom/truth``
(``nav_msgs/Odometry``: pose in the world frame, twist in the body frame), ``reference``
(``nav_msgs/Odometry`` whose child_frame_id is the world frame: the pre-filtered set-point's
pose, its linear velocity and angular velocity in the world frame), one topic per
``[[navigation.sensors]]`` named after the sensor (``SENSOR_TYPES``), ``cmd_wrench``
(``geometry_msgs/WrenchStamped``, body frame) or ``cmd_thrusts`` (``std_msgs/Float64MultiArray``,
N, the model's thruster order); the bag adds ``thrusts`` (``std_msgs/Float64MultiArray``: the
applied thrust, N) and ``tether_tension`` (``geometry_msgs/Vector3Stamped``, world frame, N).
``/clock`` (``rosgraph_msgs/Clock``) is global.

Covariances from the declared noise (SI, 1σ of ``[[navigation.sensors]]`` ``noise``):

- imu (``sensor_msgs/Imu``): linear_acceleration σ_f² I, angular_velocity σ_ω² I,
  orientation_covariance[0] = −1 (no orientation: REP 145);
- ahrs (``sensor_msgs/Imu``): orientation diag(σ_φ², σ_θ², σ_ψ²) of the sensor frame in the
  world frame, the other two blocks −1;
- depth (``sensor_msgs/FluidPressure``): p = p_atm + ρ g z (Pa; ``P_ATM``, ``RHO``, g = 9.81, the
  sensor's own inversion), variance (ρ g σ_z)²;
- dvl (``geometry_msgs/TwistWithCovarianceStamped``, sensor frame): σ_b² (AᵀA)⁻¹ over the locked
  beams, σ_b = f |v| + c (the sensor model's per-beam error), the angular block −1 (not measured);
- usbl (``geometry_msgs/PoseWithCovarianceStamped``, world frame): (σ_f R)² I with R the measured
  slant range from the transceiver, identity orientation with −1 variances;
- gps (``sensor_msgs/NavSatFix``): latitude/longitude of the NED (x, y) on a flat Earth about
  ``DATUM`` (WGS-84 radii at the datum), ``COVARIANCE_TYPE_DIAGONAL_KNOWN`` σ² east/north, the
  altitude (the datum's; not measured) 1e6 m².

A sample is published only when every channel its message carries is valid (a dropped sample
is not received, as on a real bus). Message headers carry the time of validity; a live bridge
sends a sample at its time of availability (its latency), the bag logs it then.
"""

from __future__ import annotations

import math

import numpy as np

from uvdp_mj.interfaces import ros_frames as rf
from uvdp_mj.navigation.kinds import SENSOR_KINDS, dvl_covariance, usbl_covariance
from uvdp_mj.navigation.spec import janus_directions

P_ATM = 101325.0  # Pa
RHO = 1025.0  # kg/m³ (sea water)
G = 9.81  # m/s²
DATUM = (0.0, 0.0, 0.0)  #: (latitude deg, longitude deg, altitude m) of the NED origin
_A_WGS84, _E2_WGS84 = 6378137.0, 6.69437999014e-3

#: kind → ROS message type of a sensor's topic (its ``navigation.kinds.SensorKind`` record)
SENSOR_TYPES = {k.name: k.ros_type for k in SENSOR_KINDS if k.ros_type}
TOPIC_TYPES = {
    "odom": "nav_msgs/msg/Odometry",
    "odom/truth": "nav_msgs/msg/Odometry",
    "reference": "nav_msgs/msg/Odometry",
    "cmd_wrench": "geometry_msgs/msg/WrenchStamped",
    "cmd_thrusts": "std_msgs/msg/Float64MultiArray",
    "thrusts": "std_msgs/msg/Float64MultiArray",
    "tether_tension": "geometry_msgs/msg/Vector3Stamped",
}
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"


def message_class(type_name: str):
    """The rclpy message class of ``"pkg/msg/Name"`` (imports the package)."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def geodetic(x: float, y: float, datum=DATUM) -> tuple[float, float]:
    """(latitude, longitude) deg of a NED (x north, y east) m offset on a flat Earth about the
    datum (Fossen 2021 §2.5.1 eq. 2.100, the meridian and prime-vertical radii at the datum)."""
    lat0 = math.radians(datum[0])
    s = math.sin(lat0)
    r_n = _A_WGS84 / math.sqrt(1.0 - _E2_WGS84 * s * s)
    r_m = r_n * (1.0 - _E2_WGS84) / (1.0 - _E2_WGS84 * s * s)
    return datum[0] + math.degrees(x / r_m), datum[1] + math.degrees(y / (r_n * math.cos(lat0)))


def ned_from_geodetic(lat: float, lon: float, datum=DATUM) -> tuple[float, float]:
    """The inverse of ``geodetic``: (x, y) m."""
    lat0 = math.radians(datum[0])
    s = math.sin(lat0)
    r_n = _A_WGS84 / math.sqrt(1.0 - _E2_WGS84 * s * s)
    r_m = r_n * (1.0 - _E2_WGS84) / (1.0 - _E2_WGS84 * s * s)
    return math.radians(lat - datum[0]) * r_m, math.radians(lon - datum[1]) * r_n * math.cos(lat0)


def _neg(n: int) -> np.ndarray:
    """A covariance "not measured": −1 on the diagonal (REP 145's convention for Imu)."""
    return -np.eye(n).ravel()


class Messages:
    """Builds the messages of one convention (``ros_frames.frames``); rclpy message classes."""

    def __init__(self, frames: str = "ros"):
        self.fr = rf.frames(frames)
        from builtin_interfaces.msg import Time
        from geometry_msgs.msg import Vector3Stamped, WrenchStamped
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import NavSatFix, NavSatStatus
        from std_msgs.msg import Float64MultiArray

        self.Time, self.Clock, self.Odometry = Time, Clock, Odometry
        self.WrenchStamped, self.Vector3Stamped = WrenchStamped, Vector3Stamped
        self.Float64MultiArray = Float64MultiArray
        # kind → message class, by the type its record names
        self.kinds = {k: message_class(t) for k, t in SENSOR_TYPES.items()}
        self.NavSatFix, self.NavSatStatus = NavSatFix, NavSatStatus

    # -- small pieces ---------------------------------------------------------------------------
    def time(self, t: float):
        sec, ns = rf.stamp(t)
        return self.Time(sec=sec, nanosec=ns)

    def _header(self, msg, t: float, frame: str):
        sec, ns = rf.stamp(t)
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = ns
        msg.header.frame_id = frame
        return msg

    @staticmethod
    def _vec(dst, v) -> None:
        dst.x, dst.y, dst.z = float(v[0]), float(v[1]), float(v[2])

    @staticmethod
    def _quat(dst, q) -> None:
        dst.x, dst.y, dst.z, dst.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])

    # -- topics ---------------------------------------------------------------------------------
    def clock(self, t: float):
        return self.Clock(clock=self.time(t))

    def odometry(self, t: float, eta, nu, std12=None, msg=None):
        """Odometry of η (NED, rad) and ν (FRD): pose in the world frame, twist in the body
        frame; covariances from the 1σ of (η, ν) (``std12``, None: zeros)."""
        m = self._header(msg if msg is not None else self.Odometry(), t, self.fr.world)
        m.child_frame_id = self.fr.body
        p, q = rf.pose(eta, self.fr)
        self._vec(m.pose.pose.position, p)
        self._quat(m.pose.pose.orientation, q)
        lin, ang = rf.body_twist(nu, self.fr)
        self._vec(m.twist.twist.linear, lin)
        self._vec(m.twist.twist.angular, ang)
        if std12 is not None:
            s = np.nan_to_num(np.asarray(std12, float), nan=-1.0)  # passive: no σ
            m.pose.covariance = rf.pose_covariance(s[:6], self.fr)
            m.twist.covariance = rf.twist_covariance(s[6:])
        return m

    def reference(self, t: float, y_ref, y_ref_dot, msg=None):
        """The reference as Odometry: pose of y_ref, twist in the world frame (child_frame_id)."""
        m = self._header(msg if msg is not None else self.Odometry(), t, self.fr.world)
        m.child_frame_id = self.fr.world
        p, q = rf.pose(y_ref, self.fr)
        self._vec(m.pose.pose.position, p)
        self._quat(m.pose.pose.orientation, q)
        lin, ang = rf.reference_twist(y_ref, y_ref_dot, self.fr)
        self._vec(m.twist.twist.linear, lin)
        self._vec(m.twist.twist.angular, ang)
        return m

    def wrench(self, t: float, tau):
        """τ (FRD, N, N·m) as a WrenchStamped in the body frame of this convention."""
        m = self._header(self.WrenchStamped(), t, self.fr.body)
        tau = np.asarray(tau, float)
        self._vec(m.wrench.force, rf.body_vector(tau[:3], self.fr))
        self._vec(m.wrench.torque, rf.body_vector(tau[3:], self.fr))
        return m

    def tau_of(self, msg) -> np.ndarray:
        """A WrenchStamped (body frame of this convention) → τ (FRD)."""
        f, n = msg.wrench.force, msg.wrench.torque
        return rf.wrench_to_frd((f.x, f.y, f.z), (n.x, n.y, n.z), self.fr)

    def thrusts(self, values):
        m = self.Float64MultiArray()
        m.data = [float(v) for v in values]
        return m

    def tension(self, t: float, f):
        """The tether's force at the attach point (world NED, N) in the world frame."""
        m = self._header(self.Vector3Stamped(), t, self.fr.world)
        self._vec(m.vector, rf.world_vector(f, self.fr))
        return m

    def sensor(self, spec, t_valid: float, value, valid):
        """The message of one sample of ``spec`` (a ``navigation.sensors`` spec: kind, name,
        noise in SI, …) or None when a channel it carries is not valid."""
        build = _SENSOR_BUILDERS.get(spec.kind)
        if build is None or spec.kind not in self.kinds:
            raise ValueError(f"no ROS message for a sensor of kind {spec.kind!r}")
        value = np.asarray(value, float)
        valid = np.asarray(valid, bool)
        noise = np.atleast_1d(np.asarray(spec.noise, float))
        return build(self, self.kinds[spec.kind], spec, t_valid, value, valid, noise)

    def _imu(self, cls, spec, t_valid, value, valid, noise):
        if not valid[:6].all():
            return None
        fr = self.fr
        m = self._header(cls(), t_valid, fr.sensor(spec.name))
        self._vec(m.linear_acceleration, rf.body_vector(value[:3], fr))
        self._vec(m.angular_velocity, rf.body_vector(value[3:6], fr))
        m.orientation_covariance = _neg(3)
        m.linear_acceleration_covariance = (noise[0] ** 2 * np.eye(3)).ravel()
        m.angular_velocity_covariance = (noise[1] ** 2 * np.eye(3)).ravel()
        return m

    def _ahrs(self, cls, spec, t_valid, value, valid, noise):
        if not valid[:3].all():
            return None
        fr = self.fr
        m = self._header(cls(), t_valid, fr.sensor(spec.name))
        _, q = rf.pose(np.r_[0.0, 0.0, 0.0, value[:3]], fr)
        self._quat(m.orientation, q)
        m.orientation_covariance = np.diag(noise[:3] ** 2).ravel()
        m.angular_velocity_covariance = _neg(3)
        m.linear_acceleration_covariance = _neg(3)
        return m

    def _depth(self, cls, spec, t_valid, value, valid, noise):
        if not valid[0]:
            return None
        m = self._header(cls(), t_valid, self.fr.sensor(spec.name))
        m.fluid_pressure = float(P_ATM + RHO * G * value[0])
        m.variance = float((RHO * G * noise[0]) ** 2)
        return m

    def _dvl(self, cls, spec, t_valid, value, valid, noise):
        if not valid[:3].all():
            return None
        fr = self.fr
        m = self._header(cls(), t_valid, fr.sensor(spec.name))
        self._vec(m.twist.twist.linear, rf.body_vector(value[:3], fr))
        beams = valid[4:8]
        if len(janus_directions(spec.beam_angle)[beams]) < 3:
            beams = None  # the table's velocity needs three beams; a lock of its own
        cov = np.full((6, 6), 0.0)
        Bm = fr.Bm
        cov[:3, :3] = Bm @ dvl_covariance(spec, float(np.linalg.norm(value[:3])), beams) @ Bm
        cov[3:, 3:] = -np.eye(3)
        m.twist.covariance = cov.ravel()
        return m

    def _usbl(self, cls, spec, t_valid, value, valid, noise):
        if not valid[:3].all():
            return None
        fr = self.fr
        m = self._header(cls(), t_valid, fr.world)
        self._vec(m.pose.pose.position, rf.world_vector(value[:3], fr))
        m.pose.pose.orientation.w = 1.0
        cov = np.zeros((6, 6))
        cov[:3, :3] = usbl_covariance(spec, value[:3])
        cov[3:, 3:] = -np.eye(3)
        m.pose.covariance = cov.ravel()
        return m

    def _gps(self, cls, spec, t_valid, value, valid, noise):
        if not valid[:2].all():
            return None
        m = self._header(cls(), t_valid, self.fr.sensor(spec.name))
        m.status.status = self.NavSatStatus.STATUS_FIX
        m.status.service = self.NavSatStatus.SERVICE_GPS
        m.latitude, m.longitude = geodetic(value[0], value[1])
        m.altitude = float(DATUM[2])
        m.position_covariance = np.diag([noise[0] ** 2, noise[0] ** 2, 1e6]).ravel()
        m.position_covariance_type = self.NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        return m


#: kind → the Messages method building its message (a kind without one has no topic)
_SENSOR_BUILDERS = {
    "imu": Messages._imu, "ahrs": Messages._ahrs, "depth": Messages._depth,
    "dvl": Messages._dvl, "usbl": Messages._usbl, "gps": Messages._gps,
}  # fmt: skip
