"""A run's series as a ROS 2 bag: ``rosbag/`` (rosbag2, MCAP storage) in the run directory.

``output.rosbag = true`` writes it with the run; ``uvdp export RUN_DIR --rosbag`` writes it from a
finished run directory. The topics and messages are those of the live bridge
(``ros_messages``; DESIGN.md §10), under the namespace and in the frames of the run's ``ros2``
controller (else ``/uvdp`` and ``"ros"``):

==========================  ==========================================  ==========================
topic                       message                                     from (timeseries.parquet)
==========================  ==========================================  ==========================
``/clock``                  rosgraph_msgs/Clock                         t
``NS/odom``                 nav_msgs/Odometry (+ covariance)            eta_hat, nu_hat,
                                                                        estimate_std ([navigation]);
                                                                        else eta_meas, nu
``NS/odom/truth``           nav_msgs/Odometry                           eta, nu
``NS/reference``            nav_msgs/Odometry (twist in the world)      eta_ref, eta_ref_dot
``NS/cmd_wrench``           geometry_msgs/WrenchStamped (body)          tau_cmd
``NS/thrusts``              std_msgs/Float64MultiArray (N, model order) thrust
``NS/tether_tension``       geometry_msgs/Vector3Stamped (world)        tether_tension
``NS/<sensor name>``        per kind (``ros_messages.SENSOR_TYPES``)    measurements/<name>.parquet
==========================  ==========================================  ==========================

Every recorded row is one message per series topic, logged at its t; a sensor sample is logged
at its time of availability, its header stamped with its time of validity (the bridge's
timing), and only when its channels are valid. ``rosbag/metadata.yaml`` is rosbag2's (what
``ros2 bag info`` prints); the ``.mcap`` opens in Foxglove. The messages are built with rclpy's
classes and CDR-serialised by rclpy; the file is written by ``rosbags`` (its Kilted type store
gives the schemas), so a reader needs neither.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np

ROSBAG = "rosbag"  #: the bag's folder in a run directory


def _sensor_specs(config: dict) -> dict:
    """name → parsed sensor spec from a summary's resolved ``config`` (the declared noise)."""
    from uvdp_mj.navigation.sensors import Seabed, parse_sensors

    nav = config.get("navigation") or {}
    tables = [{k: v for k, v in t.items() if v is not None} for t in nav.get("sensors") or []]
    if not tables:
        return {}
    sb = (config.get("plant") or {}).get("seabed")
    seabed = None
    if sb:
        seabed = Seabed(float(sb["depth"]), tuple(sb.get("slope") or (0.0, 0.0)))
    specs = parse_sensors(tables, duration=config["scenario"]["duration"], seabed=seabed)
    return {s.name: s for s in specs}


def bag_options(config: dict) -> tuple[str, str]:
    """(namespace, frames) of a run: its ros2 controller's, else ("/uvdp", "ros")."""
    ctrl = config.get("controller") or {}
    params = ctrl.get("params") or {} if ctrl.get("name") == "ros2" else {}
    ns = str(params.get("namespace", "/uvdp")).replace("{worker}", "w0")
    return ns, str(params.get("frames", "ros"))


def write_rosbag(run_dir, *, namespace: str | None = None, frames: str | None = None,
                 config: dict | None = None, out: str | Path | None = None) -> Path:  # fmt: skip
    """Write ``run_dir/rosbag`` (or ``out``) from the run directory's series and measurement
    tables; returns the bag's folder. ``config``: the resolved scenario (default: the
    summary's ``config``); namespace/frames: default ``bag_options(config)``. Written beside
    and renamed into place, so the folder is either the whole bag or absent."""
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from uvdp_mj.interfaces import ros_messages as rm
    from uvdp_mj.simulation.store import load_timeseries, read_measurement_tables

    run_dir = Path(run_dir)
    if config is None:
        config = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))["config"]
    ns0, fr0 = bag_options(config)
    ns = (namespace or ns0).rstrip("/")
    fr = frames or fr0
    msgs = rm.Messages(fr)
    ts = load_timeseries(run_dir)
    meas = read_measurement_tables(run_dir)
    specs = _sensor_specs(config) if meas else {}
    dest = Path(out) if out is not None else run_dir / ROSBAG
    tmp = dest.parent / f".{dest.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    store = get_typestore(Stores.ROS2_KILTED)
    t = np.asarray(ts["t"], float)
    nav = "eta_hat" in ts
    with Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns: dict[str, object] = {}

        def put(topic: str, type_name: str, stamp_s: float, msg) -> None:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, type_name, typestore=store)
            w.write(conns[topic], int(round(stamp_s * 1e9)), serialize_message(msg))

        odom_eta = ts["eta_hat"] if nav else ts["eta_meas"]
        odom_nu = ts["nu_hat"] if nav else ts["nu"]
        std = ts.get("estimate_std") if nav else None
        tension = ts.get("tether_tension")
        T = rm.TOPIC_TYPES
        for k, tk in enumerate(t):
            put("/clock", rm.CLOCK_TYPE, tk, msgs.clock(tk))
            s = None if std is None else std[k]
            put(f"{ns}/odom", T["odom"], tk, msgs.odometry(tk, odom_eta[k], odom_nu[k], s))
            put(f"{ns}/odom/truth", T["odom/truth"], tk,
                msgs.odometry(tk, ts["eta"][k], ts["nu"][k]))  # fmt: skip
            put(f"{ns}/reference", T["reference"], tk,
                msgs.reference(tk, ts["eta_ref"][k], ts["eta_ref_dot"][k]))  # fmt: skip
            put(f"{ns}/cmd_wrench", T["cmd_wrench"], tk, msgs.wrench(tk, ts["tau_cmd"][k]))
            put(f"{ns}/thrusts", T["thrusts"], tk, msgs.thrusts(ts["thrust"][k]))
            if tension is not None:
                put(f"{ns}/tether_tension", T["tether_tension"], tk, msgs.tension(tk, tension[k]))
        for name, tab in meas.items():
            spec = specs.get(name)
            if spec is None:
                continue
            d = tab["value"].shape[1]
            for j in range(len(tab["t_valid"])):
                m = msgs.sensor(spec, float(tab["t_valid"][j]), tab["value"][j, :d],
                                tab["valid"][j, :d])  # fmt: skip
                if m is not None:
                    put(f"{ns}/{name}", rm.SENSOR_TYPES[spec.kind], float(tab["t_avail"][j]), m)
    if dest.exists():
        shutil.rmtree(dest)
    tmp.rename(dest)
    return dest
