"""``controller.name = "ros2"``: an external ROS 2 node closes the loop, in lockstep on simulated
time (DESIGN.md §10; docs/tutorials/ros2.md).

Each control step at simulated time t the bridge publishes, under ``namespace``:

1. ``/clock`` (t; a node with ``use_sim_time`` follows it);
2. each ``[[navigation.sensors]]`` sample that became available since the last step (time of
   availability ≤ t: its rate and latency), on the topic named after the sensor, header stamp =
   its time of validity (``ros_messages``: messages and covariances);
3. ``odom/truth`` (the true state) and ``reference`` (the pre-filtered set-point);
4. ``odom`` last: what the controller sees (the estimate, or the truth with ``observer =
   "truth"``), stamped t — the trigger of the node's answer;

then waits up to ``timeout`` wall-clock seconds for the command of this step: a
``geometry_msgs/WrenchStamped`` on ``cmd_wrench`` whose stamp equals t (older stamps are
dropped), or the next ``std_msgs/Float64MultiArray`` on ``cmd_thrusts`` (one per thruster in
the model's order, N; no stamp: one answer per ``odom``). The run is deterministic and as fast as
the node answers. ``realtime = true`` paces it by the wall clock (t of the run = wall time since
its start) for a node on wall time or hardware in the loop.

Failures: no node on the command topic (or none subscribed to ``odom``) within ``timeout`` (at
least ``DISCOVERY_WAIT``, 5 s: discovery on a loaded machine) when the run is built → ``UvdpInputError`` naming the topic, the namespace and the domain (exit 2,
nothing written); no command within ``timeout`` mid-run, a command of the wrong size or with a
non-finite value → ``ControllerLost`` (the run ends with status ``controller_lost``, its outputs
up to that step written).

Isolation: discovery stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless
the environment sets it) in ``domain_id`` (default: ``ROS_DOMAIN_ID``, else 0). One run per
namespace at a time: the bridge holds a lock file per (domain, namespace) from its build to the
end of its run, so the ``ros2`` cells of a parallel suite or sweep wait for each other; a
namespace holding ``{worker}`` takes the first free slot 0, 1, … (run one node per slot:
``/uvdp/w0``, ``/uvdp/w1``, …), so parallel cells run side by side.

rclpy is imported only when a bridge is built; without the extra, ``controller.name = "ros2"``
is a one-line input error saying how to install it.
"""

from __future__ import annotations

import atexit
import dataclasses
import fcntl
import math
import os
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uvdp_mj.control.controller import Controller, ControllerLost
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import ros_frames as rf

INSTALL_HINT = "pip install 'uvdp-mj[ros2]'"
#: the environment variable of the namespace's default (ROS2Params)
NAMESPACE_ENV = "UVDP_ROS2_NAMESPACE"
#: s between the first step's resends of odom while no command has come (``_wait_command``)
RESEND = 0.25
#: s at least to wait for the node to appear (DDS discovery on a loaded machine takes seconds)
DISCOVERY_WAIT = 5.0
#: the most ``{worker}`` slots tried for a free namespace
MAX_WORKER_SLOTS = 64
_NAME = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+|/")


def require_ros2(what: str) -> None:
    """A one-line input error when ROS 2's Python packages (the ``ros2`` extra) are missing."""
    import importlib.util

    missing = [m for m in ("rclpy", "nav_msgs", "rosbags") if importlib.util.find_spec(m) is None]
    if missing:
        raise UvdpInputError(
            f"{what} needs ROS 2's Python packages ({', '.join(missing)} not installed): "
            f"{INSTALL_HINT}"
        )


def discovery_defaults() -> None:
    """Confine discovery to this machine unless the user chose otherwise (before rclpy.init)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


@dataclass(frozen=True)
class ROS2Params:
    """namespace: the topics' prefix (``{worker}``: one per parallel run); command: ``"wrench"``
    (``cmd_wrench``, body frame) | ``"thrusts"`` (``cmd_thrusts``, N); timeout: s of wall clock to
    wait for each command (and for the node to appear); frames: ``"ros"`` (REP 103/105: map ENU,
    base_link FLU) | ``"ned"`` (map_ned, base_link_frd); realtime: pace the run by the wall
    clock; domain_id: the ROS domain (None: ``ROS_DOMAIN_ID``, else 0). The namespace's default
    is ``$UVDP_ROS2_NAMESPACE`` or ``/uvdp``: a ``ros2`` row of ``compare``/``suite``/``sweep`` on
    another controller's scenario starts from the defaults (the derive rule), so that is where
    its namespace is set."""

    namespace: str = field(default_factory=lambda: os.environ.get(NAMESPACE_ENV) or "/uvdp")
    command: str = "wrench"
    timeout: float = 5.0
    frames: str = "ros"
    realtime: bool = False
    domain_id: int | None = None

    def __post_init__(self):
        ns = self.namespace.replace("{worker}", "w0")
        if not _NAME.fullmatch(ns) or (ns != "/" and ns.endswith("/")):
            raise ValueError(
                f"namespace: {self.namespace!r} is not an absolute ROS name ('/uvdp', "
                "'/uvdp/{worker}': letters, digits, '_', segments not starting with a digit)"
            )
        if self.command not in ("wrench", "thrusts"):
            raise ValueError(f"command: {self.command!r} is not 'wrench' or 'thrusts'")
        if not (self.timeout > 0 and math.isfinite(self.timeout)):
            raise ValueError(f"timeout: must be > 0 s, got {self.timeout}")
        if self.frames not in rf.FRAMES:
            raise ValueError(f"frames: {self.frames!r} is not one of {', '.join(rf.FRAMES)}")
        if self.domain_id is not None and not 0 <= self.domain_id <= 232:
            raise ValueError(f"domain_id: must be in 0…232, got {self.domain_id}")


# -- one run per namespace (lock files; shared by the controllers of one process) -------------------
_HELD: dict[str, list] = {}  # path → [file object, count]


def _lock_path(domain: int, namespace: str) -> Path:
    key = re.sub(r"[^A-Za-z0-9_]", "_", namespace.strip("/")) or "root"
    return Path(tempfile.gettempdir()) / f"uvdp-ros2-d{domain}-{key}.lock"


def _acquire(domain: int, namespace: str, block: bool) -> bool:
    path = str(_lock_path(domain, namespace))
    if path in _HELD:  # this process holds it already (compare builds every row before running)
        _HELD[path][1] += 1
        return True
    f = open(path, "a")  # noqa: SIM115 (held until the run ends)
    try:
        fcntl.flock(f, fcntl.LOCK_EX | (0 if block else fcntl.LOCK_NB))
    except BlockingIOError:
        f.close()
        return False
    _HELD[path] = [f, 1]
    return True


def _release(domain: int, namespace: str) -> None:
    path = str(_lock_path(domain, namespace))
    held = _HELD.get(path)
    if held is None:
        return
    held[1] -= 1
    if held[1] <= 0:
        fcntl.flock(held[0], fcntl.LOCK_UN)
        held[0].close()
        del _HELD[path]


class ROS2Controller(Controller):
    """The bridge to an external ROS 2 node (module docstring)."""

    name = "ros2"
    Params = ROS2Params

    @classmethod
    def check_keys(cls, config):
        require_ros2("controller.name: 'ros2'")
        super().check_keys(config)

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self.command = self.params.command
        self._node = None
        self._sim = None
        self.namespace = self.params.namespace

    # -- connection ----------------------------------------------------------------------------
    def _domain(self) -> int:
        if self.params.domain_id is not None:
            return int(self.params.domain_id)
        return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)

    def _claim_namespace(self) -> None:
        ns, d = self.params.namespace, self._domain()
        if "{worker}" not in ns:
            _acquire(d, ns, block=True)
            self.namespace = ns
            return
        while True:
            for i in range(MAX_WORKER_SLOTS):
                cand = ns.replace("{worker}", f"w{i}")
                if _acquire(d, cand, block=False):
                    self.namespace = cand
                    return
            time.sleep(0.05)

    def topic(self, suffix: str) -> str:
        return ("" if self.namespace == "/" else self.namespace) + "/" + suffix

    def reset(self, vehicle, rng, control_period):
        require_ros2("controller.name: 'ros2'")
        self.n_thrusters = int(vehicle.n_thrusters)
        self.control_period = float(control_period)
        if self._node is not None:  # built again (a second build of the same instance)
            return
        discovery_defaults()
        import rclpy
        from rclpy.context import Context
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.qos import QoSProfile

        from uvdp_mj.interfaces.ros_messages import Messages, message_class

        self._claim_namespace()
        if self.namespace != self.params.namespace:  # the {worker} slot taken: summary.json says it
            self.params = dataclasses.replace(self.params, namespace=self.namespace)
        self.msgs = Messages(self.params.frames)
        self._ctx = Context()
        rclpy.init(context=self._ctx, domain_id=self._domain())
        atexit.register(self.close)
        self._node = rclpy.create_node(
            "uvdp_bridge", namespace=self.namespace, context=self._ctx,
            start_parameter_services=False, enable_rosout=False,
        )  # fmt: skip
        q = QoSProfile(depth=10)
        n = self._node
        self._pub_clock = n.create_publisher(message_class("rosgraph_msgs/msg/Clock"), "/clock", q)
        Odom = message_class("nav_msgs/msg/Odometry")
        self._pub_odom = n.create_publisher(Odom, self.topic("odom"), q)
        self._pub_truth = n.create_publisher(Odom, self.topic("odom/truth"), q)
        self._pub_ref = n.create_publisher(Odom, self.topic("reference"), q)
        self._odom, self._truth, self._ref = Odom(), Odom(), Odom()  # reused each step
        suffix = "cmd_wrench" if self.command == "wrench" else "cmd_thrusts"
        self.cmd_topic = self.topic(suffix)
        self._cmd_type = message_class(
            "geometry_msgs/msg/WrenchStamped"
            if self.command == "wrench"
            else "std_msgs/msg/Float64MultiArray"
        )
        self._sub = n.create_subscription(self._cmd_type, self.cmd_topic, lambda m: None, q)
        self._ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self._ctx.handle)
        self._sensor_pubs = {}
        self._wait_for_node()

    def _wait_for_node(self) -> None:
        """Block until a node publishes the command topic and subscribes to ``odom`` (both
        matched), or raise the input error of a missing node."""
        wait = max(self.params.timeout, DISCOVERY_WAIT)
        deadline = time.monotonic() + wait
        n, odom = self._node, self.topic("odom")
        while time.monotonic() < deadline:
            if self._sub.get_publisher_count() > 0 and self._pub_odom.get_subscription_count() > 0:
                time.sleep(0.2)  # let the node's side of the match settle before the first step
                return
            time.sleep(0.01)
        have_pub = n.count_publishers(self.cmd_topic) > 0
        what = (
            f"nothing subscribes to {odom}"
            if have_pub
            else f"no ROS 2 node publishes {self.cmd_topic}"
        )
        self.close()
        raise UvdpInputError(
            f"controller.params: {what} (namespace {self.namespace}, domain {self._domain()}, "
            f"waited {wait:g} s: controller.params.timeout, at least {DISCOVERY_WAIT:g} s); start "
            "the node first (docs/tutorials/ros2.md)"
        )

    def close(self) -> None:
        """Leave the ROS graph and free the namespace (after the run; idempotent)."""
        if self._node is None:
            return
        try:
            self._node.destroy_node()
            self._ctx.try_shutdown()
        finally:
            self._node = None
            _release(self._domain(), self.namespace)

    # -- the run -------------------------------------------------------------------------------
    def attach(self, sim) -> None:
        """The prepared Simulation (``sim.execute``): the truth, the estimate's σ and the sensor
        logs the bridge publishes besides the Observation."""
        from uvdp_mj.simulation.state import LoopView

        self._sim = sim
        self._view = LoopView(sim.loop)
        self._wall0 = time.monotonic()
        nav = sim.nav
        self._specs = list(nav.specs)
        self._cursor = [[0, 0] for _ in self._specs]  # (flushed arrays consumed, rows of the next)
        self._pending: list[tuple[float, float, int, np.ndarray]] = []
        from rclpy.qos import QoSProfile

        from uvdp_mj.interfaces.ros_messages import SENSOR_TYPES, message_class

        Q = QoSProfile(depth=100)  # a slow sensor's burst never drops

        for s in self._specs:
            if s.name not in self._sensor_pubs:
                self._sensor_pubs[s.name] = self._node.create_publisher(
                    message_class(SENSOR_TYPES[s.kind]), self.topic(s.name), Q
                )
        # a sensor topic the node subscribes to (in the graph) must be matched before the first
        # sample, or the first samples would be lost (volatile topics)
        deadline = time.monotonic() + self.params.timeout
        for name, pub in self._sensor_pubs.items():
            want = self._node.count_subscribers(self.topic(name))
            while pub.get_subscription_count() < want and time.monotonic() < deadline:
                time.sleep(0.005)
        self._nav_on = self._view.navigation
        self._answered = False  # until the first command: resend (see _wait_command)
        #: per control step (s of wall clock): (publishing, odom sent → command taken)
        self.timing: list[tuple[float, float]] = []

    def detach(self) -> None:
        self._sim = None
        self.close()

    def _new_samples(self, t: float) -> list:
        """The sensor samples with t_avail ≤ t not published yet, in t_avail order."""
        from uvdp_mj.navigation import loopkernels as lk

        blk = self._sim.nav
        ni, nf = blk.ni, blk.nf
        flog = int(ni[lk.H_FLOG])
        for i in range(len(self._specs)):
            cur = self._cursor[i]
            rows = []
            while cur[0] < len(blk.logs[i]):  # arrays flushed since (the first: the live rows seen)
                rows.append(blk.logs[i][cur[0]][cur[1] :])
                cur[0] += 1
                cur[1] = 0
            b = blk._sen(i)
            n = int(ni[b + lk.SI_LOGCNT])
            if n > cur[1]:
                r0 = flog + int(ni[b + lk.SI_EWOFF]) * lk.LR_SIZE
                live = nf[r0 : r0 + n * lk.LR_SIZE].reshape(n, lk.LR_SIZE)
                rows.append(live[cur[1] :].copy())
                cur[1] = n
            for block in rows:
                for r in block:
                    self._pending.append((float(r[lk.LR_TA]), float(r[lk.LR_TV]), i, r))
        if not self._pending:
            return []
        self._pending.sort(key=lambda p: (p[0], p[1], p[2]))
        k = 0
        while k < len(self._pending) and self._pending[k][0] <= t + 1e-12:
            k += 1
        due, self._pending = self._pending[:k], self._pending[k:]
        return due

    def _take(self):
        with self._sub.handle:
            got = self._sub.handle.take_message(self._cmd_type, False)
        return None if got is None else got[0]

    def step(self, obs):
        Ld, view = self._sim.loop, self._view
        t = float(obs.t)
        if self.params.realtime:
            lag = self._wall0 + t - time.monotonic()
            if lag > 0:
                time.sleep(lag)
        t_start = time.perf_counter()
        m = self.msgs
        from uvdp_mj.navigation import loopkernels as lk

        self._pub_clock.publish(m.clock(t))
        for _, tv, i, r in self._new_samples(t):
            s = self._specs[i]
            d = s.DIM
            msg = m.sensor(s, tv, r[lk.LR_VAL : lk.LR_VAL + d], r[lk.LR_VLD : lk.LR_VLD + d] != 0)
            if msg is not None:
                self._sensor_pubs[s.name].publish(msg)
        self._pub_truth.publish(m.odometry(t, view.v6("ETA"), view.v6("NU"), None, self._truth))
        self._pub_ref.publish(m.reference(t, obs.y_ref, obs.y_ref_dot, self._ref))
        std = Ld.nstd if self._nav_on else None
        while self._take() is not None:  # nothing stale may answer this step
            pass
        self._pub_odom.publish(m.odometry(t, obs.eta, obs.nu, std, self._odom))
        t_pub = time.perf_counter()
        cmd = self._wait_command(t, resend=self._odom if not self._answered else None)
        self._answered = True
        t_end = time.perf_counter()
        self.timing.append((t_pub - t_start, t_end - t_pub))
        return cmd

    def _wait_command(self, t: float, resend=None) -> np.ndarray:
        """The command of the step at t, or ControllerLost after ``timeout``. ``resend``: the
        first step's odom, sent again every RESEND s until a command comes (wrench only: its
        stamp makes a second answer harmless) — the node's publisher may not have matched this
        subscription yet when it answers the very first message, and that answer is lost."""
        want = rf.stamp(t)
        now = time.monotonic()
        deadline = now + self.params.timeout
        again = now + RESEND if resend is not None and self.command == "wrench" else math.inf
        ws, sub = self._ws, self._sub
        while True:
            msg = self._take()
            if msg is not None:
                if self.command == "thrusts":
                    return self._check(np.asarray(msg.data, float), t)
                st = msg.header.stamp
                if (st.sec, st.nanosec) == want:
                    return self._check(self.msgs.tau_of(msg), t)
                continue  # an answer to an earlier step
            left = deadline - time.monotonic()
            if left <= 0:
                raise ControllerLost(
                    f"no command on {self.cmd_topic} within {self.params.timeout:g} s "
                    f"(controller.params.timeout) at t = {t:.6g} s (namespace {self.namespace}, "
                    f"domain {self._domain()})"
                )
            if time.monotonic() >= again:
                self._pub_odom.publish(resend)
                again = time.monotonic() + RESEND
            ws.clear_entities()
            ws.add_subscription(sub.handle)
            ws.wait(int(min(left, 0.05) * 1e9))

    def _check(self, cmd: np.ndarray, t: float) -> np.ndarray:
        n = 6 if self.command == "wrench" else self.n_thrusters
        if cmd.shape != (n,):
            raise ControllerLost(
                f"the command on {self.cmd_topic} at t = {t:.6g} s has {cmd.size} values, "
                f"expected {n} ({'one per thruster, model order' if n != 6 else 'a wrench'})"
            )
        if not np.all(np.isfinite(cmd)):
            bad = [i for i, v in enumerate(cmd) if not math.isfinite(v)]
            raise ControllerLost(
                f"the command on {self.cmd_topic} at t = {t:.6g} s is not finite "
                f"(entries {bad}: {[float(cmd[i]) for i in bad]})"
            )
        return cmd


# -- uvdp bench on a ros2 scenario ------------------------------------------------------------------
def bench(path, sets=(), repeats: int = 3) -> dict:
    """Run a ``ros2`` scenario ``repeats`` times against the node that serves it (start it
    first) and report, per control step, the bridge's publishing time and the round trip (odom
    sent → command taken: the middleware both ways and the node's callback), and the real-time
    factor of the whole run (simulated / wall time; the physics steps between control steps
    included). Nothing is written. Speed is reported, never asserted."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation import sim as simmod

    scn = load_scenario(path, overrides=list(sets) + ["expect={}"])
    if scn.controller.name != "ros2":
        raise UvdpInputError(f"{path}: controller.name: uvdp bench --set … needs 'ros2'")
    runs = []
    for _ in range(repeats):
        s = simmod.build(scn, record="none")
        ctrl = s.controller
        t0 = time.perf_counter()
        res = simmod.execute(s)
        wall = time.perf_counter() - t0
        tm = np.asarray(ctrl.timing, float).reshape(-1, 2)
        sim_time = res.n_steps * scn.sim.timestep
        runs.append({
            "status": res.status, "status_reason": res.status_reason,
            "sim_time": sim_time, "wall_time": wall, "realtime_factor": sim_time / wall,
            "control_steps": int(len(tm)),
            "publish_us": _pct(tm[:, 0]), "roundtrip_us": _pct(tm[:, 1]),
            "step_us": _pct(tm.sum(axis=1)),
            "bridge_share": float(tm.sum() / wall) if wall > 0 else None,
            # this process's CPU time (physics + bridge; not the node's): on a loaded machine the
            # steadier figure
            "cpu_time": res.cpu_time, "cpu_per_control_step_us": 1e6 * res.cpu_time / max(len(tm), 1),
        })  # fmt: skip
    best = sorted(runs, key=lambda r: r["realtime_factor"])[len(runs) // 2]
    return {
        "scenario": scn.scenario.name, "file": str(path), "sets": list(sets),
        "timestep": scn.sim.timestep, "control_period": scn.sim.control_period,
        "control_rate_hz": 1.0 / scn.sim.control_period, "namespace": ctrl.namespace,
        "command": ctrl.command, "repeats": repeats, "median_run": best, "runs": runs,
    }  # fmt: skip


def _pct(x) -> dict:
    if len(x) == 0:
        return {"median": None, "p95": None, "max": None}
    x = np.asarray(x) * 1e6
    return {
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "max": float(x.max()),
    }


def format_bench(b: dict) -> str:
    r = b["median_run"]

    def us(d):
        return f"median {d['median']:.0f} µs, p95 {d['p95']:.0f} µs, max {d['max']:.0f} µs"

    return "\n".join([
        f"{b['scenario']} — ros2 bridge, {b['control_rate_hz']:g} Hz control, "
        f"{b['timestep'] * 1e3:g} ms physics, {b['command']} on {b['namespace']} "
        f"(median of {b['repeats']} runs)",
        f"  status            {r['status']}" + (f" ({r['status_reason']})" if r["status_reason"] else ""),
        f"  real-time factor  {r['realtime_factor']:.1f}x  ({r['sim_time']:g} s simulated in "
        f"{r['wall_time']:.2f} s wall, {r['control_steps']} control steps)",
        f"  round trip        {us(r['roundtrip_us'])}  (odom sent → command taken)",
        f"  publishing        {us(r['publish_us'])}  (clock, sensors, truth, reference, odom)",
        f"  bridge share      {100 * r['bridge_share']:.0f} % of the wall time (the rest: physics)",
        f"  CPU, this process {r['cpu_per_control_step_us']:.0f} µs per control step "
        f"({r['sim_time'] / r['cpu_time']:.1f}x real time on its CPU alone; the node's not counted)",
    ])  # fmt: skip
