"""The ROS 2 bridge (controller.name = "ros2") and the bags (output.rosbag), against real nodes
in their own processes (marked ``ros2``: ``make test-ros2`` installs the extra and runs them).

Each test has its own ROS domain and namespace, discovery confined to this machine, so
parallel tests never cross.
"""

import itertools
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

import uvdp_mj  # noqa: E402
from uvdp_mj.interfaces import ros_frames as rf  # noqa: E402
from uvdp_mj.interfaces.cli import main  # noqa: E402
from uvdp_mj.simulation import sim  # noqa: E402
from uvdp_mj.simulation.store import load_measurements  # noqa: E402

pytestmark = pytest.mark.ros2

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ros2"
SCEN = EXAMPLE / "station_keeping.toml"
NODES = Path(__file__).with_name("ros2_nodes.py")
NET_BUOYANCY = 263.51  # N: rov6dof's buoyancy − weight (uvdp model rov6dof)
_COUNTER = itertools.count()


@pytest.fixture
def ros(monkeypatch):
    """(domain id, namespace, env) of this test alone; started nodes are stopped after it."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    w = int(worker[2:]) if worker[2:].isdigit() else 0
    # 10…89: above 101 a domain's ports fall in Linux's ephemeral range (ROS 2's domain id docs)
    domain = 10 + 40 * (w % 2) + next(_COUNTER) % 40
    ns = f"/t{os.getpid()}_{next(_COUNTER)}"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    procs = []

    def start(script, *args, params=()):
        cmd = [sys.executable, str(script), *args, "--ros-args", "-r", f"__ns:={ns}"]
        for p in params:
            cmd += ["-p", p]
        procs.append(subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True))
        # its first line once its topics exist: a loaded machine takes seconds to import rclpy
        assert procs[-1].stdout.readline().strip(), f"{script} did not start"
        return procs[-1]

    sets = [f'controller.params.namespace="{ns}"', f"controller.params.domain_id={domain}"]
    yield {"domain": domain, "ns": ns, "env": env, "start": start, "sets": sets}
    for p in procs:
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()


def _pd_node(ros):
    return ros["start"](
        EXAMPLE / "pd_node.py", params=["use_sim_time:=true", f"net_buoyancy:={NET_BUOYANCY}"]
    )


def test_node_closes_the_loop_like_the_same_law_in_process(ros):
    """The example node (its own process, ENU/FLU messages) and the same PD law as a plug-in
    (NED/FRD, in-process) give the same trajectory: lockstep makes both deterministic, only the
    float rounding of the frame conversions differs."""
    _pd_node(ros)
    short = ["scenario.duration=4.0"]
    a = sim.run(uvdp_mj.load_scenario(SCEN, short + ros["sets"]))
    plug = f"{EXAMPLE / 'pd_plugin.py'}:PDStationKeeping"
    b = sim.run(
        uvdp_mj.load_scenario(
            SCEN, short + [f'controller.name="{plug}"',
                           f"controller.params={{net_buoyancy = {NET_BUOYANCY}}}"],
        )
    )  # fmt: skip
    assert a.status == b.status == "ok"
    assert a.eta.shape == b.eta.shape and len(a.t) == 401
    # it moved: from the 1 m / 5° offset towards the set-point, not a frozen vehicle
    assert abs(a.eta[-1, 0]) < 0.9 and abs(a.eta[0, 0] - 1.0) < 1e-12
    np.testing.assert_allclose(a.eta[:, :3], b.eta[:, :3], rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.eta[:, 3:], b.eta[:, 3:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.tau_cmd, b.tau_cmd, rtol=1e-6, atol=1e-6)


def test_compare_pid_and_the_node(ros, tmp_path, capsys):
    """uvdp compare --controllers pid:default,ros2: one table, two rows, each its own verdict."""
    _pd_node(ros)
    out = tmp_path / "cmp"
    rc = main(["compare", str(SCEN), "--controllers", "pid:default,ros2", "--out", str(out),
               "--set", "scenario.duration=3.0", "--no-plots", "--no-rerun",
               *sum((["--set", s] for s in ros["sets"]), [])])  # fmt: skip
    text = capsys.readouterr().out
    cmp = json.loads((out / "compare.json").read_text())
    assert [r["controller"] for r in cmp["rows"]] == ["pid:default", "ros2 (scenario)"]
    assert all(r["status"] in ("ok", "finished") for r in cmp["rows"])
    assert all(r["passed"] for r in cmp["rows"]) and rc == 0
    assert "pid:default" in text and "ros2" in text


def test_node_missing_is_an_input_error_and_nothing_is_written(ros, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["run", str(SCEN), "--out", str(out), *sum((["--set", s] for s in ros["sets"]), []),
               "--set", "controller.params.timeout=0.5"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2
    assert f"{ros['ns']}/cmd_wrench" in err and f"namespace {ros['ns']}" in err
    assert f"domain {ros['domain']}" in err and "Traceback" not in err
    assert not out.exists() and not list(tmp_path.iterdir())


@pytest.mark.parametrize("mode", ["stop", "exit"])
def test_node_lost_mid_run_keeps_the_outputs_up_to_that_step(ros, tmp_path, capsys, mode):
    """A node that answers 150 control steps (1.5 s) and then hangs or dies: the run ends with
    status controller_lost, its summary and series written up to that step, finite."""
    ros["start"](NODES, mode, "150")
    out = tmp_path / "run"
    rc = main(["run", str(SCEN), "--out", str(out), *sum((["--set", s] for s in ros["sets"]), []),
               "--set", "controller.params.timeout=1.0"])  # fmt: skip
    assert rc == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == s["run_status"] == "controller_lost" and not s["passed"]
    assert "no command on" in s["status_reason"] and "t = 1.5 s" in s["status_reason"]
    ts = uvdp_mj.load_timeseries(out)
    # control step 150 is at t = 1.5 s: its physics step did not run; the rows before it did
    assert ts["t"][-1] == pytest.approx(1.49, abs=1e-9)
    assert np.all(np.isfinite(ts["eta"])) and np.all(np.isfinite(ts["tau_cmd"]))
    assert ts["meta"]["status"] == "controller_lost"
    assert s["n_steps"] == 1500


def test_thrusts_in_the_model_order(ros, tmp_path):
    """command = "thrusts": 8 values (rov6dof's thrusters) are applied as given (zero here)."""
    ros["start"](NODES, "size", "0", "8")
    out = tmp_path / "run"
    rc = main(["run", str(SCEN), "--out", str(out), *sum((["--set", s] for s in ros["sets"]), []),
               "--set", 'controller.params.command="thrusts"', "--set", "scenario.duration=0.5"])  # fmt: skip
    s = json.loads((out / "summary.json").read_text())
    ts = uvdp_mj.load_timeseries(out, ["thrust_cmd", "t"])
    assert rc == 0 and s["run_status"] == "ok" and ts["t"][-1] == pytest.approx(0.5)
    assert np.all(ts["thrust_cmd"] == 0.0)


def test_realtime_paces_the_run_by_the_wall_clock(ros):
    """realtime = true: the run takes at least its simulated time (lockstep does not)."""
    _pd_node(ros)
    scn = uvdp_mj.load_scenario(
        SCEN, ["scenario.duration=1.0", "controller.params.realtime=true", *ros["sets"]]
    )
    t0 = time.monotonic()
    res = sim.run(scn)
    assert res.status == "ok" and time.monotonic() - t0 >= 1.0 - 0.011  # the last step: t = 1


def test_command_of_the_wrong_size(ros, tmp_path):
    ros["start"](NODES, "size", "0", "3")
    out = tmp_path / "run"
    rc = main(["run", str(SCEN), "--out", str(out), *sum((["--set", s] for s in ros["sets"]), []),
               "--set", 'controller.params.command="thrusts"'])  # fmt: skip
    s = json.loads((out / "summary.json").read_text())
    assert rc == 1 and s["run_status"] == "controller_lost"
    assert "has 3 values, expected 8" in s["status_reason"] and "t = 0 s" in s["status_reason"]


def test_command_not_finite(ros, tmp_path):
    ros["start"](NODES, "nan", "20")
    out = tmp_path / "run"
    rc = main(["run", str(SCEN), "--out", str(out), *sum((["--set", s] for s in ros["sets"]), [])])
    s = json.loads((out / "summary.json").read_text())
    assert rc == 1 and s["run_status"] == "controller_lost"
    assert "not finite" in s["status_reason"] and "t = 0.2 s" in s["status_reason"]
    assert uvdp_mj.load_timeseries(out)["t"][-1] == pytest.approx(0.19)


# -- bags -------------------------------------------------------------------------------------------
NAV = ROOT / "scenarios" / "navigation" / "bluerov2_tank_ekf.toml"
USBL = """
[[navigation.sensors]]
kind = "usbl"
rate = 2.0
noise = 0.01
transceiver = [0.0, 0.0, 0.0]
"""


def _bag_messages(folder):
    """{topic: [(log time s, decoded message)]} read with mcap_ros2 (schemas from the file: the
    reader Foxglove uses), independent of rclpy and rosbags which wrote it."""
    from mcap_ros2.reader import read_ros2_messages

    (mcap,) = Path(folder).glob("*.mcap")
    out = {}
    for m in read_ros2_messages(str(mcap)):
        out.setdefault(m.channel.topic, []).append((m.log_time_ns * 1e-9, m.ros_msg))
    return out


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _odom_arrays(items, fr):
    eta = np.array([rf.eta_from_pose(
        (m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z),
        (m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
         m.pose.pose.orientation.w), fr) for _, m in items])  # fmt: skip
    tw = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z,
                    m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z]
                   for _, m in items])  # fmt: skip
    return eta, tw


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def test_bag_of_a_navigation_run_reads_back_equal_to_the_series(tmp_path):
    """output.rosbag: every topic read back with an independent reader equals the run's
    timeseries.parquet and measurement tables (values, stamps, frames, covariances)."""
    text = NAV.read_text().replace("[reference]", USBL + "\n[reference]", 1)
    scen = tmp_path / "nav.toml"
    scen.write_text(text)
    out = tmp_path / "run"
    rc = main(["run", str(scen), "--out", str(out), "--set", "scenario.duration=2.0",
               "--set", "output.rosbag=true", "--set", "expect={}"])  # fmt: skip
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["files"]["rosbag"] == "rosbag" and (out / "rosbag" / "metadata.yaml").is_file()
    ts = uvdp_mj.load_timeseries(out)
    meas = load_measurements(out)
    bag = _bag_messages(out / "rosbag")
    fr = rf.frames("ros")
    n = len(ts["t"])
    series = ["/clock", "/uvdp/odom", "/uvdp/odom/truth", "/uvdp/reference", "/uvdp/cmd_wrench",
              "/uvdp/thrusts"]  # fmt: skip
    assert set(bag) == set(series) | {f"/uvdp/{k}" for k in meas}
    for topic in series:
        assert len(bag[topic]) == n, topic
        np.testing.assert_allclose([t for t, _ in bag[topic]], ts["t"], atol=1e-9)
    np.testing.assert_allclose([m.clock.sec + m.clock.nanosec * 1e-9 for _, m in bag["/clock"]],
                               ts["t"], atol=1e-9)  # fmt: skip
    # odom = the estimate with its 1σ; odom/truth = the truth; frames map / base_link (ENU/FLU)
    for topic, eta, nu in (("/uvdp/odom", ts["eta_hat"], ts["nu_hat"]),
                           ("/uvdp/odom/truth", ts["eta"], ts["nu"])):  # fmt: skip
        e, tw = _odom_arrays(bag[topic], fr)
        np.testing.assert_allclose(e[:, :3], eta[:, :3], atol=1e-9)
        np.testing.assert_allclose(_wrap(e[:, 3:] - eta[:, 3:]), 0.0, atol=1e-9)
        np.testing.assert_allclose(tw, nu * [1, -1, -1, 1, -1, -1], atol=1e-12)
        assert {(m.header.frame_id, m.child_frame_id) for _, m in bag[topic]} == {
            ("map", "base_link")
        }
    cov = np.array([m.pose.covariance for _, m in bag["/uvdp/odom"]])
    sd = ts["estimate_std"]
    np.testing.assert_allclose(cov[:, 0], sd[:, 1] ** 2, rtol=1e-12)  # ENU x = NED y
    np.testing.assert_allclose(cov[:, 7], sd[:, 0] ** 2, rtol=1e-12)
    np.testing.assert_allclose(cov[:, 35], sd[:, 5] ** 2, rtol=1e-12)
    e, tw = _odom_arrays(bag["/uvdp/reference"], fr)
    np.testing.assert_allclose(e[:, :3], ts["eta_ref"][:, :3], atol=1e-9)
    np.testing.assert_allclose(tw[:, :3], ts["eta_ref_dot"][:, [1, 0, 2]] * [1, 1, -1], atol=1e-12)
    w = np.array(
        [
            [
                m.wrench.force.x,
                m.wrench.force.y,
                m.wrench.force.z,
                m.wrench.torque.x,
                m.wrench.torque.y,
                m.wrench.torque.z,
            ]
            for _, m in bag["/uvdp/cmd_wrench"]
        ]
    )
    np.testing.assert_allclose(w, ts["tau_cmd"] * [1, -1, -1, 1, -1, -1], atol=1e-12)
    th = np.array([list(m.data) for _, m in bag["/uvdp/thrusts"]])
    np.testing.assert_allclose(th, ts["thrust"], atol=0)
    # sensors: every valid sample, logged at its time of availability, stamped at its validity
    spec = {t["kind"]: t for t in s["config"]["navigation"]["sensors"]}
    for name, tab in meas.items():
        items = bag[f"/uvdp/{name}"]
        ok = tab.valid[:, : {"dvl": 3}.get(tab.kind, tab.valid.shape[1])].all(axis=1)
        assert len(items) == ok.sum() > 0, name
        np.testing.assert_allclose([t for t, _ in items], tab.t_avail[ok], atol=1e-9)
        np.testing.assert_allclose([_stamp(m) for _, m in items], tab.t_valid[ok], atol=1e-9)
        v = tab.value[ok]
        if tab.kind == "imu":
            got = np.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                             m.linear_acceleration.z, m.angular_velocity.x, m.angular_velocity.y,
                             m.angular_velocity.z] for _, m in items])  # fmt: skip
            np.testing.assert_allclose(got, v * [1, -1, -1, 1, -1, -1], atol=1e-12)
            sf, sw = spec["imu"]["noise"][0], math.radians(spec["imu"]["noise"][1])
            assert items[0][1].linear_acceleration_covariance[0] == pytest.approx(sf**2)
            assert items[0][1].angular_velocity_covariance[4] == pytest.approx(sw**2)
            assert items[0][1].orientation_covariance[0] == -1
        elif tab.kind == "ahrs":
            got = np.array([rf.eta_from_pose((0, 0, 0), (m.orientation.x, m.orientation.y,
                            m.orientation.z, m.orientation.w), fr)[3:] for _, m in items])  # fmt: skip
            np.testing.assert_allclose(_wrap(got - v), 0.0, atol=1e-9)
            assert items[0][1].orientation_covariance[8] == pytest.approx(
                math.radians(spec["ahrs"]["noise"][2]) ** 2
            )
        elif tab.kind == "depth":
            p = np.array([m.fluid_pressure for _, m in items])
            np.testing.assert_allclose(p, 101325.0 + 1025.0 * 9.81 * v[:, 0], rtol=1e-12)
            assert items[0][1].variance == pytest.approx(
                (1025 * 9.81 * spec["depth"]["noise"]) ** 2
            )
        elif tab.kind == "dvl":
            got = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y,
                             m.twist.twist.linear.z] for _, m in items])  # fmt: skip
            np.testing.assert_allclose(got, v[:, :3] * [1, -1, -1], atol=1e-12)
            # four beams at 22.5°: σ_b² diag(1/(2 sin²a), 1/(2 sin²a), 1/(4 cos²a)), σ_b = f|v| + c
            a = math.radians(22.5)
            f, c = spec["dvl"]["noise"]
            sb = f * np.linalg.norm(v[0, :3]) + c
            cv = np.asarray(items[0][1].twist.covariance).reshape(6, 6)
            np.testing.assert_allclose(np.diag(cv)[:3], sb**2 * np.array(
                [1 / (2 * math.sin(a) ** 2), 1 / (2 * math.sin(a) ** 2), 1 / (4 * math.cos(a) ** 2)]),
                rtol=1e-9)  # fmt: skip
        elif tab.kind == "usbl":
            got = np.array([[m.pose.pose.position.x, m.pose.pose.position.y,
                             m.pose.pose.position.z] for _, m in items])  # fmt: skip
            np.testing.assert_allclose(got, v[:, [1, 0, 2]] * [1, 1, -1], atol=1e-12)
            r = np.linalg.norm(v[0])
            assert items[0][1].pose.covariance[0] == pytest.approx((0.01 * r) ** 2)
            assert items[0][1].header.frame_id == "map"
    # uvdp export --rosbag writes the same bag from the run directory
    rc = main(["export", str(out), "--rosbag"])
    again = _bag_messages(out / "rosbag")
    assert rc == 0 and {k: len(v) for k, v in again.items()} == {k: len(v) for k, v in bag.items()}
    # rosbags reads it too (rosbag2's metadata.yaml: what `ros2 bag info` prints)
    from rosbags.rosbag2 import Reader

    with Reader(out / "rosbag") as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts == {k: len(v) for k, v in bag.items()}
        assert r.duration > 0


def test_bag_of_a_tethered_run_carries_the_tension(tmp_path):
    """uvdp export RUN_DIR --rosbag on a run without a bag: tether_tension in the world frame
    (ENU) equal to the series, frames "ned" on request (no conversion)."""
    out = tmp_path / "run"
    rc = main(["run", str(ROOT / "scenarios" / "tether" / "bluerov2_tether_pid.toml"), "--out",
               str(out), "--set", "scenario.duration=0.3", "--set", "expect={}",
               "--set", "output.decimation=20"])  # fmt: skip
    assert rc == 0 and not (out / "rosbag").exists()
    ts = uvdp_mj.load_timeseries(out)
    for frames, conv in (("ros", lambda f: f[:, [1, 0, 2]] * [1, 1, -1]), ("ned", lambda f: f)):
        assert main(["export", str(out), "--rosbag", "--frames", frames]) == 0
        bag = _bag_messages(out / "rosbag")
        got = np.array(
            [[m.vector.x, m.vector.y, m.vector.z] for _, m in bag["/uvdp/tether_tension"]]
        )
        assert np.abs(ts["tether_tension"]).max() > 0
        np.testing.assert_allclose(got, conv(ts["tether_tension"]), atol=1e-12)
        frame = {m.header.frame_id for _, m in bag["/uvdp/tether_tension"]}
        assert frame == {"map" if frames == "ros" else "map_ned"}


def test_sensor_messages_by_hand():
    """GPS (flat Earth about the datum), frames 'ned', the covariances' 'not measured' −1."""
    from uvdp_mj.interfaces import ros_messages as rm
    from uvdp_mj.navigation.sensors import parse_sensors

    gps, imu = parse_sensors([{"kind": "gps", "rate": 1.0, "noise": 2.0},
                              {"kind": "imu", "rate": 10.0, "noise": [0.1, 1.0]}])  # fmt: skip
    m = rm.Messages("ros").sensor(gps, 1.5, [111.0, -55.0], [True, True])
    # WGS-84 at the equator: 1° of latitude = 110 574 m, of longitude 111 319 m
    assert m.latitude == pytest.approx(111.0 / 110574.3, rel=1e-5)
    assert m.longitude == pytest.approx(-55.0 / 111319.5, rel=1e-5)
    assert list(m.position_covariance)[:5] == [4.0, 0.0, 0.0, 0.0, 4.0]
    assert rm.ned_from_geodetic(m.latitude, m.longitude) == pytest.approx((111.0, -55.0))
    assert rm.Messages("ros").sensor(gps, 1.5, [1.0, 2.0], [False, False]) is None
    m = rm.Messages("ned").sensor(imu, 0.1, [0.0, 0.0, -9.81, 0.1, 0.2, 0.3], [True] * 6)
    assert m.header.frame_id == "imu_frd" and m.linear_acceleration.z == -9.81
    m = rm.Messages("ros").sensor(imu, 0.1, [0.0, 0.0, -9.81, 0.1, 0.2, 0.3], [True] * 6)
    assert m.header.frame_id == "imu_link" and m.linear_acceleration.z == 9.81  # REP 145: +g up
    assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == (0.1, -0.2, -0.3)


def test_live_sensor_messages_are_the_measurement_tables(ros, tmp_path):
    """A navigation run with the bridge: the node receives every valid sample that became
    available before the last control step, once, with its time of validity as stamp and the
    table's value in ROS frames — across a chunk boundary (the logs are flushed between chunks)."""
    from uvdp_mj.simulation import assembly

    text = NAV.read_text().replace("[reference]", USBL + "\n[reference]", 1)
    own = '[controller]\nname = "pid"\npreset = "default"'
    assert own in text
    scen = tmp_path / "nav.toml"
    scen.write_text(text.replace(own, '[controller]\nname = "ros2"'))
    rec = tmp_path / "received.jsonl"
    ros["env"]["UVDP_TEST_RECORD"] = str(rec)
    ros["start"](NODES, "record", "0")
    sets = ["scenario.duration=3.0", "expect={}", *ros["sets"]]
    scn = uvdp_mj.load_scenario(scen, sets)
    assert 3.0 / scn.sim.timestep > assembly.CHUNK  # the run spans more than one chunk
    res = sim.run(scn)
    assert res.status == "ok"
    time.sleep(0.5)  # the last messages reach the recorder
    got = {}
    for line in rec.read_text().splitlines():
        topic, sec, ns, val = json.loads(line)
        got.setdefault(topic, []).append((sec + ns * 1e-9, val))
    t_last = (res.n_steps // round(scn.sim.control_period / scn.sim.timestep)) * (
        scn.sim.control_period
    )  # the last control step
    tables = {m.name: m for m in res.measurements}
    assert set(got) == set(tables) == {"dvl", "depth", "ahrs", "imu", "usbl"}
    fr = rf.frames("ros")
    for name, tab in tables.items():
        d = {"dvl": 3}.get(tab.kind, tab.valid.shape[1])
        # the observer's rule: a sample reaches the first control step after the physics step it
        # was taken at whose t ≥ t_avail (one taken at the last control step, after it, never)
        due = tab.valid[:, :d].all(axis=1) & (tab.t_avail <= t_last + 1e-9)
        due &= tab.t_valid < t_last - 1e-9
        stamps = np.array([t for t, _ in got[name]])
        np.testing.assert_allclose(np.sort(stamps), tab.t_valid[due], atol=1e-9, err_msg=name)
        vals = np.array([v for _, v in sorted(got[name], key=lambda x: x[0])])
        ref = tab.value[due]
        if tab.kind in ("imu", "dvl"):
            np.testing.assert_allclose(vals, ref[:, :d] * [1, -1, -1, 1, -1, -1][:d], atol=1e-12)
        elif tab.kind == "depth":
            np.testing.assert_allclose(vals[:, 0], 101325 + 1025 * 9.81 * ref[:, 0], rtol=1e-12)
        elif tab.kind == "usbl":
            np.testing.assert_allclose(vals, ref[:, [1, 0, 2]] * [1, 1, -1], atol=1e-12)
        else:
            ang = np.array([rf.eta_from_pose((0, 0, 0), q, fr)[3:] for q in vals])
            np.testing.assert_allclose(_wrap(ang - ref), 0.0, atol=1e-9)


def test_bench_reports_the_round_trip(ros, capsys):
    """uvdp bench on a ros2 scenario: per control step round trip and publishing, the
    real-time factor (reported, not asserted on its value)."""
    _pd_node(ros)
    rc = main(["bench", str(SCEN), "--repeats", "1", "--json", "--set", "scenario.duration=0.5",
               *sum((["--set", s] for s in ros["sets"]), [])])  # fmt: skip
    b = json.loads(capsys.readouterr().out)
    r = b["median_run"]
    assert rc == 0 and r["status"] == "ok" and b["control_rate_hz"] == 100
    assert r["control_steps"] == 51  # t = 0, 0.01, …, 0.5
    assert r["realtime_factor"] == pytest.approx(r["sim_time"] / r["wall_time"])
    assert 0 < r["roundtrip_us"]["median"] <= r["roundtrip_us"]["max"]
    assert 0 < r["bridge_share"] <= 1 and b["namespace"] == ros["ns"]
