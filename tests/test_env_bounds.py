"""terminate_on in the Gymnasium and dm_env environments: an episode driven up ends when the hull
breaks the surface, one driven down when it touches the seabed, with the reason in info
(Gymnasium) or on the task (dm_env); without terminate_on nothing ends early."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import REPO

gym = pytest.importorskip("gymnasium")

import uvdp_mj.envs.gym as ugym  # noqa: E402
from uvdp_mj.envs import env as dpenv  # noqa: E402

SCN = REPO / "scenarios" / "bluerov2_standard" / "station_keeping_pid.toml"
SETS = ["vehicle.initial_pose=[0, 0, 1.5, 0, 0, 0]", "reference.setpoint=[0, 0, 1.5, 0, 0, 0]",
        "plant.surface=true", "plant.seabed.depth=3"]  # fmt: skip
UP = np.array([0, 0, -1.0, 0, 0, 0])  # −Z: up (NED)


def _episode(env, action, steps=100):
    env.reset(seed=0)
    for k in range(steps):
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            return k + 1, terminated, info
    return steps, False, info


def _env(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ugym.StationKeepingEnv(SCN, overrides=SETS, episode_steps=100, **kw)


def test_driven_up_ends_on_the_surface():
    env = _env(terminate_on=["surface"])
    n, terminated, info = _episode(env, UP)
    assert terminated and info["termination"] == "surface" and n < 100
    # the hull's top (0.107 m above the origin on the standard BlueROV2) is at the surface
    eta = info["true"]["eta"]
    assert -0.3 < eta[2] < 0.107 + 0.05, eta[2]
    # off by default: the same actions run to the end (the vehicle floats there)
    n, terminated, info = _episode(_env(), UP)
    assert n == 100 and not terminated and info["termination"] is None
    assert info["true"]["eta"][2] > -0.1  # it floats (plant.surface): it did not fly


def test_driven_down_ends_on_the_seabed():
    env = _env(terminate_on=("surface", "seabed"))
    n, terminated, info = _episode(env, -UP)
    assert terminated and info["termination"] == "seabed"
    assert info["true"]["eta"][2] == pytest.approx(3.0 - 0.147, abs=0.01)
    env.reset(seed=1)
    _, _, terminated, _, info = env.step(np.zeros(6))
    assert not terminated and info["termination"] is None  # a new episode starts afresh


def test_dm_env_terminates_with_its_reason():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = dpenv.load(SCN, overrides=SETS, control_period=0.1, terminate_on=["surface"])
    ts = env.reset()
    cap = env.action_spec().maximum
    for _ in range(100):
        ts = env.step(UP * cap)
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0
    assert env.task.termination_reason == "surface"


def test_bad_terminate_on():
    with pytest.raises(ValueError, match="terminate_on: unknown 'air'"):
        _env(terminate_on=["air"])
    with (
        pytest.raises(ValueError, match=r"'seabed' needs a \[plant.seabed\]"),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore")
        ugym.StationKeepingEnv(SCN, terminate_on=["seabed"], episode_steps=2)


def test_vector_env_terminates_each_on_its_own():
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = StationKeepingVectorEnv(SCN, 2, overrides=SETS, episode_steps=100, threads=1,
                                      terminate_on=["surface"])  # fmt: skip
    env.reset(seed=0)
    actions = np.stack([UP, np.zeros(6)])  # the first goes up, the second holds still
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(actions)
        if terminated[0]:
            break
    assert terminated[0] and not terminated[1] and not truncated[1]
    assert list(info["termination"]) == ["surface", None]
    env.close()
