"""The ROS 2 bridge without ROS (these run in ``make test``, the extra installed or not): the
frame conventions (uvdp_mj.interfaces.ros_frames) against hand-computed poses, twists and
wrenches; the one-line error of a ros2 scenario or a bag without the extra; one run per
namespace; the parameters' checks."""

import math

import numpy as np
import pytest

from uvdp_mj.interfaces import ros_frames as rf

ROS, NED = rf.frames("ros"), rf.frames("ned")
D = math.radians
s45, c45 = math.sin(D(45)), math.cos(D(45))


@pytest.mark.parametrize(
    ("eta", "position", "quat"),
    [
        # heading east (ψ = 90°) at 3 m depth: ENU (y, x, −z), body x along ENU x: no rotation
        ([1, 2, 3, 0, 0, 90], (2, 1, -3), (0, 0, 0, 1)),
        # heading north: ENU yaw 90° about z (up)
        ([0, 0, 0, 0, 0, 0], (0, 0, 0), (0, 0, s45, c45)),
        # heading east, roll 30° (starboard down): the same roll about the forward axis
        ([0, 0, 0, 30, 0, 90], (0, 0, 0), (math.sin(D(15)), 0, 0, math.cos(D(15)))),
        # heading east, pitch 10° nose up: −10° about the left axis (FLU y)
        ([0, 0, 0, 0, 10, 90], (0, 0, 0), (0, -math.sin(D(5)), 0, math.cos(D(5)))),
        # heading west: ENU yaw 180°
        ([0, 0, 0, 0, 0, -90], (0, 0, 0), (0, 0, 1, 0)),
    ],
)
def test_pose_enu_flu_by_hand(eta, position, quat):
    eta = np.r_[eta[:3], np.radians(eta[3:])]
    p, q = rf.pose(eta, ROS)
    np.testing.assert_allclose(p, position, atol=1e-15)
    q, quat = np.asarray(q), np.asarray(quat, float)
    assert np.allclose(q, quat, atol=1e-12) or np.allclose(q, -quat, atol=1e-12)
    back = rf.eta_from_pose(p, q, ROS)
    np.testing.assert_allclose(back[:3], eta[:3], atol=1e-15)
    np.testing.assert_allclose((back[3:] - eta[3:] + np.pi) % (2 * np.pi) - np.pi, 0, atol=1e-12)


def test_ned_frames_are_the_identity():
    eta = np.array([1.0, 2.0, 3.0, 0.0, 0.0, D(90)])
    p, q = rf.pose(eta, NED)
    np.testing.assert_allclose(p, [1, 2, 3])
    np.testing.assert_allclose(q, (0, 0, s45, c45), atol=1e-15)  # 90° about z (down)
    assert (NED.world, NED.body, ROS.world, ROS.body) == ("map_ned", "base_link_frd", "map",
                                                          "base_link")  # fmt: skip
    lin, ang = rf.body_twist([1, 0.5, 0.2, 0.1, 0.2, 0.3], NED)
    np.testing.assert_allclose(np.r_[lin, ang], [1, 0.5, 0.2, 0.1, 0.2, 0.3])


def test_twist_and_wrench_by_hand():
    lin, ang = rf.body_twist([1.0, 0.5, 0.2, 0.1, 0.2, 0.3], ROS)  # FRD → FLU: y, z flip
    np.testing.assert_allclose(lin, [1.0, -0.5, -0.2])
    np.testing.assert_allclose(ang, [0.1, -0.2, -0.3])
    tau = rf.wrench_to_frd([10.0, 5.0, 2.0], [1.0, 0.5, 0.25], ROS)  # FLU → FRD
    np.testing.assert_allclose(tau, [10, -5, -2, 1, -0.5, -0.25])
    np.testing.assert_allclose(rf.wrench_to_frd([10, 5, 2], [1, 0.5, 0.25], NED),
                               [10, 5, 2, 1, 0.5, 0.25])  # fmt: skip


def test_reference_twist_world_frame():
    # level, heading 30°: ω_world = ψ̇ about NED z (down) = −ψ̇ about ENU z (up)
    lin, ang = rf.reference_twist([0, 0, 5, 0, 0, D(30)], [1.0, 2.0, 3.0, 0, 0, 0.5], ROS)
    np.testing.assert_allclose(lin, [2.0, 1.0, -3.0])
    np.testing.assert_allclose(ang, [0, 0, -0.5], atol=1e-15)
    # rolled 90°, pitch rate θ̇ = 1: ω_body = T⁻¹ Θ̇ = (0, cos φ, −sin φ) θ̇ = (0, 0, −1), and
    # in the world (heading 0): R ω_body = R_x(90°)(0, 0, −1) = (0, 1, 0) NED → ENU (1, 0, 0)
    lin, ang = rf.reference_twist([0, 0, 0, D(90), 0, 0], [0, 0, 0, 0, 1.0, 0], ROS)
    np.testing.assert_allclose(ang, [1.0, 0, 0], atol=1e-15)


def test_covariances_permute_with_the_axes():
    cov = rf.pose_covariance([1.0, 2.0, 3.0, 0.1, 0.2, 0.3], ROS).reshape(6, 6)
    np.testing.assert_allclose(np.diag(cov), [4.0, 1.0, 9.0, 0.01, 0.04, 0.09])
    assert np.count_nonzero(cov - np.diag(np.diag(cov))) == 0
    assert rf.stamp(1.5) == (1, 500_000_000) and rf.stamp(0.01 * 3) == (0, 30_000_000)


def test_random_poses_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(200):
        eta = np.r_[rng.normal(size=3) * 10, rng.uniform(-3, 3), rng.uniform(-1.5, 1.5),
                    rng.uniform(-3.1, 3.1)]  # fmt: skip
        for fr in (ROS, NED):
            back = rf.eta_from_pose(*rf.pose(eta, fr), fr)
            np.testing.assert_allclose(back, eta, atol=1e-12)


def test_ros2_controller_without_the_extra_says_how_to_install(monkeypatch, tmp_path, capsys):
    """Without rclpy (the ros2 extra), controller.name = "ros2" and output.rosbag are one line
    naming the install command, exit 2, nothing written."""
    import importlib.util

    from uvdp_mj.interfaces.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util,
        "find_spec",
        lambda name, *a: None if name.split(".")[0] in ("rclpy", "rosbags") else real(name, *a),
    )
    out = tmp_path / "run"
    root = __import__("pathlib").Path(__file__).resolve().parents[1]
    scen = str(root / "examples" / "ros2" / "station_keeping.toml")
    assert main(["run", scen, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'uvdp-mj[ros2]'" in err[0] and "ros2" in err[0]
    assert main(["run", str(root / "scenarios" / "pid_station_keeping.toml"), "--out", str(out),
                 "--set", "output.rosbag=true"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "output.rosbag" in err[0] and "pip install 'uvdp-mj[ros2]'" in err[0]
    assert not out.exists()


def test_one_run_per_namespace_and_worker_slots(tmp_path):
    """Parallel runs never cross: a namespace held by another process is not taken (its cells
    wait), and a namespace with {worker} takes the first free slot."""
    import os
    import subprocess
    import sys

    from uvdp_mj.interfaces.ros2_bridge import ROS2Controller, ROS2Params, _acquire, _release

    ns, dom = f"/lk{os.getpid()}", 199
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from uvdp_mj.interfaces.ros2_bridge import _acquire; "
         f"_acquire({dom}, '{ns}', True); _acquire({dom}, '{ns}/w0', True); "
         "print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        assert not _acquire(dom, ns, block=False)  # another process runs on it: wait
        c = ROS2Controller(ROS2Params(namespace=ns + "/{worker}", domain_id=dom))
        c._claim_namespace()
        assert c.namespace == f"{ns}/w1" and c.topic("odom") == f"{ns}/w1/odom"
        _release(dom, c.namespace)
    finally:
        holder.kill()
        holder.wait()
    assert _acquire(dom, ns, block=False)  # free once the other run has ended
    _release(dom, ns)


@pytest.mark.parametrize(
    ("key", "value", "msg"),
    [
        ("namespace", "uvdp", "not an absolute ROS name"),
        ("namespace", "/uvdp/", "not an absolute ROS name"),
        ("namespace", "/1uvdp", "not an absolute ROS name"),
        ("command", "force", "not 'wrench' or 'thrusts'"),
        ("timeout", 0.0, "must be > 0 s"),
        ("frames", "enu", "not one of ros, ned"),
        ("domain_id", 300, "must be in 0…232"),
    ],
)
def test_bad_parameters_name_the_key(key, value, msg, monkeypatch):
    from uvdp_mj.core.errors import UvdpInputError
    from uvdp_mj.interfaces import ros2_bridge
    from uvdp_mj.interfaces.ros2_bridge import ROS2Controller

    monkeypatch.setattr(ros2_bridge, "require_ros2", lambda what: None)  # with or without rclpy
    with pytest.raises(UvdpInputError, match=f"controller.params.{key}: .*{msg}"):
        ROS2Controller.from_config({key: value})
