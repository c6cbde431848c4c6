"""The Gymnasium environment (uvdp_mj.envs.gym) and the dm_env observation it shares (issue 14 item 3):
Gymnasium's env checker, determinism per seed, sensor noise on the observation with the true state in
``info``, the documented episode length and action scaling."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from conftest import REPO

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import uvdp_mj.envs.gym as ugym  # noqa: E402
from uvdp_mj.envs import env as dpenv  # noqa: E402

NOISY = REPO / "scenarios" / "suite" / "noise_lag.toml"
ID = "uvdp/StationKeeping-v0"


def _gl_available() -> bool:
    try:
        e = ugym.StationKeepingEnv(render_mode="rgb_array", episode_steps=2)
        e.reset(seed=0)
        e.render()
        e.close()
        return True
    except gym.error.DependencyNotInstalled:
        return False


@pytest.fixture(scope="module")
def gl() -> bool:
    return _gl_available()


@pytest.mark.parametrize("kwargs", [{}, {"action": "thrusts", "flatten": True}])
def test_check_env_passes_without_warnings(gl, kwargs):
    """Gymnasium's checker warns of nothing. Only numba's compile-time performance notes are
    let through (they appear when the kernels compile inside this test, on a fresh cache, and say
    nothing about the environment)."""
    from numba.core.errors import NumbaPerformanceWarning

    env = gym.make(ID, **kwargs)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", category=NumbaPerformanceWarning)
        check_env(env.unwrapped, skip_render_check=not gl)
    assert [str(w.message) for w in caught] == []
    env.close()


def test_spaces_episode_length_and_scaling():
    env = gym.make(ID).unwrapped
    assert env.scenario_path == REPO / "scenarios" / "suite" / "calm_station_keeping.toml"
    assert env.action_space.shape == (6,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert set(env.observation_space.spaces) == set(dpenv.OBSERVATION)  # a Dict sorts its keys
    # 0.1 s per action, 600 actions: truncated exactly at 60 s of simulated time
    assert (env.action_period, env.episode_steps) == (0.1, 600)
    obs, info = env.reset(seed=0)
    assert info["t"] == 0.0
    a = np.zeros(6)
    a[0] = 1.0
    obs, r, term, trunc, info = env.step(a)
    assert math.isclose(info["t"], 0.1)
    from uvdp_mj.controllers.common import vehicle_scales

    cap = vehicle_scales(env._physics._sim.vehicle)[1]
    assert info["command"][0] == pytest.approx(cap[0]) and np.all(info["command"][1:] == 0)
    assert 2000 < cap[0] < 10000  # N: the RexROV's surge capacity
    steps, truncated, rewards = 1, False, [r]
    while not truncated:
        obs, r, term, truncated, info = env.step(np.zeros(6))
        assert not term
        steps += 1
        rewards.append(r)
    assert steps == 600 and math.isclose(info["t"], 60.0)
    assert all(0.0 <= x <= 1.0 for x in rewards)
    # held at rest 1 m / 5° from the set-point, the reward is that of the documented tolerance
    env.reset(seed=0)
    _, r0, *_ = env.step(np.zeros(6))
    true = env._task.true_state(env._physics)
    assert r0 == pytest.approx(dpenv.Reward()(true, np.zeros(6)))
    # thrusts: one per thruster, ±1 ↦ the thruster's limits
    thr = ugym.StationKeepingEnv(action="thrusts", episode_steps=3)
    n = thr.scenario and thr._physics._sim.vehicle.n_thrusters
    assert thr.action_space.shape == (n,)
    thr.reset(seed=0)
    *_, info = thr.step(-np.ones(n))
    lims = [t.min_thrust for t in thr._physics._sim.vehicle.thrusters]
    assert np.allclose(info["command"], lims)


def _rollout(env, seed, n=15):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(7)  # the same actions every time
    out = [obs]
    for _ in range(n):
        obs, r, *_ = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        out.append((obs, r))
    return out


def _equal(a, b) -> bool:
    if isinstance(a, dict):
        return all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return all(_equal(x, y) for x, y in zip(a, b, strict=True))
    return bool(np.array_equal(a, b))


def test_determinism_per_seed():
    env = ugym.StationKeepingEnv(NOISY, episode_steps=50)
    first, again = _rollout(env, 3), _rollout(env, 3)
    assert all(_equal(x, y) for x, y in zip(first, again, strict=True))
    other = ugym.StationKeepingEnv(NOISY, episode_steps=50)  # a fresh instance, same seed
    assert all(_equal(x, y) for x, y in zip(first, _rollout(other, 3), strict=True))
    different = _rollout(env, 4)
    assert not _equal(first[0], different[0])  # another seed: other sensor noise


def test_observation_noise_and_true_state_in_info():
    sn = dpenv.load_scenario(NOISY).plant.sensors
    env = ugym.StationKeepingEnv(NOISY, episode_steps=300, flatten=False)
    obs, info = env.reset(seed=0)
    d_eta, d_rate = [], []
    for _ in range(300):
        obs, r, term, trunc, info = env.step(np.zeros(6))
        true = info["true"]
        d_eta.append(obs["eta"] - true["eta"])
        d_rate.append(obs["eta_dot"] - true["eta_dot"])
        # the measured ν is the one consistent with the measured η̇; the error uses the measured η
        from uvdp_mj.physics.kinematics import jacobian

        assert np.allclose(jacobian(obs["eta"]) @ obs["nu"], obs["eta_dot"], atol=1e-9)
        err = obs["y_ref"] - obs["eta"]
        err[3:] = (err[3:] + np.pi) % (2 * np.pi) - np.pi
        assert np.allclose(obs["error"], err, atol=1e-12)
        assert np.array_equal(obs["y_ref"], true["y_ref"])  # the reference is not measured
    d_eta, d_rate = np.array(d_eta), np.array(d_rate)
    std = np.r_[[sn.position_std] * 3, [math.radians(sn.attitude_std)] * 3]
    rate_std = np.r_[[sn.velocity_std] * 3, [math.radians(sn.velocity_std)] * 3]
    # 300 samples: the sample standard deviation is within ±25 % of the declared one (≈ 6 σ)
    assert np.allclose(d_eta.std(axis=0) / std, 1.0, atol=0.25), d_eta.std(axis=0) / std
    assert np.allclose(d_rate.std(axis=0) / rate_std, 1.0, atol=0.25)
    assert np.all(np.abs(d_eta.mean(axis=0)) < 4 * std / math.sqrt(300))
    # a scenario that declares no noise: the observation is the true state
    calm = ugym.StationKeepingEnv(episode_steps=5, flatten=True)
    obs, info = calm.reset(seed=0)
    obs, *_, info = calm.step(np.full(6, 0.2))
    assert obs.shape == (36,) and calm.observation_space.contains(obs)
    assert np.array_equal(obs, np.concatenate([info["true"][k] for k in dpenv.OBSERVATION]))


def test_dm_env_specs_and_noise():
    e = dpenv.load(NOISY, control_period=0.1)
    spec = e.observation_spec()
    assert list(spec) == list(dpenv.OBSERVATION)
    lo, hi = dpenv.observation_bounds()["eta"]
    assert spec["eta"].name == "eta" and np.array_equal(spec["eta"].minimum, lo)
    assert spec["eta"].maximum[4] == pytest.approx(math.pi / 2)
    ts = e.reset()
    assert e.physics.timestep() == 0.001 and e._n_sub_steps == 100
    ts = e.step(np.zeros(6))
    true = e.task.true_state(e.physics)
    assert not np.array_equal(ts.observation["eta"], true["eta"])  # measured: with noise
    for k, s in spec.items():
        s.validate(ts.observation[k])


def test_render_rgb_array(gl):
    if not gl:
        pytest.skip("no display-less OpenGL (EGL/OSMesa) here")
    env = gym.make(ID, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8 and frame.max() > 50
    env.close()


# -- issue 24 item 11/8: asymmetric limits, hand-computed reward, one capacity rule -----------------
BLUEROV2 = REPO / "scenarios" / "suite" / "bluerov2_station_keeping.toml"
#: the BlueROV2 Heavy's T200 limits (models/bluerov2_heavy.xml, reference/bluerov2_heavy.md): 51.5 N
#: forward, 40.2 N reverse at 16 V
T200_FORWARD, T200_REVERSE = 51.5, 40.2


def _tol(x: float, band: float, margin: float) -> float:
    """dm_control's gaussian tolerance by hand: 1 inside the band, 0.1 at one margin beyond it,
    0.1^(d²) at d margins."""
    return 1.0 if x <= band else 0.1 ** (((x - band) / margin) ** 2)


def test_reward_default_margins_against_hand_computed_values():
    R = dpenv.Reward()
    deg = math.pi / 180
    e = np.zeros(6)
    assert R({"error": e}, np.zeros(6)) == 1.0
    e[:3] = [0.03, 0.04, 0.0]  # 5 cm: the edge of the position band
    assert R({"error": e}, np.zeros(6)) == 1.0
    e[:3] = [0.33, 0.44, 0.0]  # 0.55 m = band + half a margin: 0.1^(1/4)
    assert R({"error": e}, np.zeros(6)) == pytest.approx(0.5623413251903491, rel=1e-12)
    e[:3] = [0.63, 0.84, 0.0]  # 1.05 m = band + one margin (1 m): 0.1
    assert R({"error": e}, np.zeros(6)) == pytest.approx(0.1, rel=1e-12)
    e[:3] = 0.0
    e[5] = 1 * deg  # 1°: the edge of the attitude band
    assert R({"error": e}, np.zeros(6)) == 1.0
    e[5] = 1 * deg + 0.2  # band + one margin (0.2 rad): 0.1
    assert R({"error": e}, np.zeros(6)) == pytest.approx(0.1, rel=1e-12)
    e[3:] = [0.0, 0.06, 0.08]  # 0.1 rad: (0.1 − 1°)/0.2 margins beyond
    d = (0.1 - deg) / 0.2
    assert R({"error": e}, np.zeros(6)) == pytest.approx(10 ** (-(d**2)), rel=1e-12)
    e[:3] = [0.33, 0.44, 0.0]  # both: the product
    assert R({"error": e}, np.zeros(6)) == pytest.approx(0.5623413251903491 * 10 ** (-(d**2)))
    # the action cost: mean square of the normalised action (default 0: no cost)
    assert R({"error": np.zeros(6)}, np.ones(6)) == 1.0
    costly = dpenv.Reward(action_cost=0.5)
    assert costly({"error": np.zeros(6)}, np.array([1.0, 0, 0, 0, 0, -1.0])) == pytest.approx(
        1 - 0.5 * 2 / 6
    )


def test_the_environments_reward_is_the_hand_computed_tolerance_of_the_true_error():
    """Drifting in the current with no command, the BlueROV2 leaves its 5 cm / 1° bands: each
    step's reward is the hand formula on ``info["true"]["error"]`` with the documented defaults
    (0.05 m, 1 m, 1°, 0.2 rad), in the single and the vector environment."""
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    def hand(err):
        return _tol(np.linalg.norm(err[:3]), 0.05, 1.0) * _tol(
            np.linalg.norm(err[3:]), math.radians(1.0), 0.2
        )

    env = ugym.StationKeepingEnv(BLUEROV2, episode_steps=40)
    env.reset(seed=0)
    seen = []
    for _ in range(40):
        _, r, _, _, info = env.step(np.zeros(6))
        seen.append(r)
        assert r == pytest.approx(hand(info["true"]["error"]), rel=1e-12, abs=1e-15)
    assert min(seen) < 0.9 and max(seen) > min(seen)  # outside the bands: the margins matter
    venv = StationKeepingVectorEnv(BLUEROV2, 2, episode_steps=40, threads=1)
    venv.reset(seed=0)
    for _ in range(10):
        _, r, _, _, info = venv.step(np.zeros((2, 6)))
        for i in range(2):
            assert r[i] == pytest.approx(hand(info["true"]["error"][i]), rel=1e-12, abs=1e-15)
    venv.close()


def test_thrusts_map_each_side_to_its_own_limit_on_asymmetric_t200s():
    """−1 is a T200's reverse limit and +1 its forward one (they differ: 40.2 and 51.5 N); a
    swapped mapping would command −51.5 N and +40.2 N. Single, vector and dm_env."""
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    env = ugym.StationKeepingEnv(BLUEROV2, action="thrusts", episode_steps=5)
    n = env.action_space.shape[0]
    assert n == 8
    env.reset(seed=0)
    a = np.array([1.0, -1.0, 0.5, -0.5, 0.25, -0.25, 0.0, 2.0])  # the last clipped to +1
    want = np.array([51.5, -40.2, 25.75, -20.1, 12.875, -10.05, 0.0, 51.5])
    *_, info = env.step(a)
    np.testing.assert_allclose(info["command"], want, rtol=1e-12)
    np.testing.assert_allclose(env._physics._holder.action, want, rtol=1e-12)
    lo, hi = env.action_bounds
    np.testing.assert_array_equal(lo, np.full(n, -T200_REVERSE))
    np.testing.assert_array_equal(hi, np.full(n, T200_FORWARD))
    # the dm_env task normalises the physical command back onto the same sides
    np.testing.assert_allclose(env._task.normalised(want), np.clip(a, -1, 1), rtol=1e-12)
    venv = StationKeepingVectorEnv(BLUEROV2, 2, action="thrusts", episode_steps=5, threads=1)
    venv.reset(seed=0)
    *_, vinfo = venv.step(np.stack([a, -a]))
    np.testing.assert_allclose(vinfo["command"][0], want, rtol=1e-12)
    np.testing.assert_allclose(
        vinfo["command"][1], [-40.2, 51.5, -20.1, 25.75, -10.05, 12.875, 0.0, -40.2], rtol=1e-12
    )
    np.testing.assert_allclose(venv.units[0].loop.cparams, want, rtol=1e-12)  # what the loop holds
    venv.close()
    spec = dpenv.load(BLUEROV2, action="thrusts", control_period=0.1).action_spec()
    np.testing.assert_array_equal(spec.minimum, np.full(n, -T200_REVERSE))
    np.testing.assert_array_equal(spec.maximum, np.full(n, T200_FORWARD))


def test_dm_env_bounds_and_gymnasium_scaling_are_one_capacity_rule():
    """On the BlueROV2 Heavy dm_env's wrench bounds were |TAM|·max_thrust (X 145.7 N, Z 206 N,
    K 57.3 N·m) and Gymnasium's scale the minimum-norm capacity (113.7 N, 160.8 N, 35.05 N·m): now
    both are ``uvdp_mj.envs.agent.action_bounds``, the capacity — reachable: TAM⁺ of ±capacity on one
    DOF keeps every thruster within its limits, with one of them at a limit."""
    from uvdp_mj.envs.vector import StationKeepingVectorEnv
    from uvdp_mj.physics.vehicle import describe, load_model

    gym_env = ugym.StationKeepingEnv(BLUEROV2, episode_steps=5)
    lo_g, hi_g = gym_env.action_bounds
    spec = dpenv.load(BLUEROV2, control_period=0.1).action_spec()
    venv = StationKeepingVectorEnv(BLUEROV2, 1, episode_steps=5, threads=1)
    np.testing.assert_array_equal(spec.maximum, hi_g)
    np.testing.assert_array_equal(spec.minimum, lo_g)
    np.testing.assert_array_equal(venv.action_bounds[1], hi_g)
    venv.close()
    np.testing.assert_allclose(hi_g[[0, 2, 3]], [113.7, 160.8, 35.05], rtol=1e-3)
    np.testing.assert_array_equal(lo_g, -hi_g)
    veh = describe(load_model(REPO / "models" / "bluerov2_heavy.xml"), "bluerov2_heavy")
    pinv = np.linalg.pinv(veh.tam)
    tmin = np.array([t.min_thrust for t in veh.thrusters])
    tmax = np.array([t.max_thrust for t in veh.thrusters])
    for i in range(6):
        for sign in (1.0, -1.0):
            tau = np.zeros(6)
            tau[i] = sign * hi_g[i]
            u = pinv @ tau
            assert np.all(u >= tmin - 1e-9) and np.all(u <= tmax + 1e-9), (i, sign)
        # tight: 0.1 % more on the limiting side leaves the limits
        tight = []
        for sign in (1.0, -1.0):
            tau = np.zeros(6)
            tau[i] = sign * hi_g[i] * 1.001
            u = pinv @ tau
            tight.append(np.any(u < tmin) or np.any(u > tmax))
        assert any(tight), i
    # a wrench within the dm_env spec: the old spec's X bound is outside it
    with pytest.raises(ValueError):
        spec.validate(np.array([145.0, 0, 0, 0, 0, 0]))
