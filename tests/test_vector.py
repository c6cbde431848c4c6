"""The vectorised environment (uvdp_mj.envs.vector, issue 14 item 4): N environments on the compiled
loop give the single Gymnasium environment's trajectories, observations and rewards; Gymnasium ≥ 1.0
vector semantics (spaces, batched info, autoreset modes, seeds); threads change nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import REPO

gym = pytest.importorskip("gymnasium")
from gymnasium.vector import AutoresetMode  # noqa: E402
from uvdp_mj.controllers.action_hold import ActionHold  # noqa: E402

import uvdp_mj.envs.gym as ugym  # noqa: E402
from uvdp_mj.envs import env as dpenv  # noqa: E402
from uvdp_mj.envs.vector import StationKeepingVectorEnv  # noqa: E402

ID = "uvdp/StationKeeping-v0"
NOISY = REPO / "scenarios" / "suite" / "noise_lag.toml"  # noise, thruster lag, DOF dead-zone
CALM = REPO / "scenarios" / "suite" / "calm_station_keeping.toml"
N = 3


def _actions(n_steps: int, n: int, seed: int = 1) -> np.ndarray:
    # beyond ±1 on purpose: both environments clip
    return np.random.default_rng(seed).uniform(-1.2, 1.2, (n_steps, N, n))


def _roll_vector(venv, actions, seed):
    obs, info = venv.reset(seed=seed)
    out = {"obs": [obs], "eta": [], "nu": [], "r": [], "done": [], "t": []}
    for a in actions:
        obs, r, term, trunc, info = venv.step(a)
        out["obs"].append(obs)
        out["eta"].append(info["true"]["eta"])
        out["nu"].append(info["true"]["nu"])
        out["t"].append(info["t"])
        out["r"].append(r)
        out["done"].append(term | trunc)
    return {k: np.array(v) for k, v in out.items()}


def _roll_single(env, actions, seed):
    """Environment ``i`` of the vector, by hand: Gymnasium's next-step autoreset."""
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "eta": [], "nu": [], "r": [], "t": []}
    done = False
    for a in actions:
        if done:
            obs, info = env.reset()
            r, done = 0.0, False
        else:
            obs, r, term, trunc, info = env.step(a)
            done = term or trunc
        out["obs"].append(obs)
        out["eta"].append(info["true"]["eta"])
        out["nu"].append(info["true"]["nu"])
        out["t"].append(info["t"])
        out["r"].append(r)
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def noisy_rollout():
    """N = 3 on the noisy scenario, episodes of 10 actions, 25 steps (two autoresets each)."""
    venv = StationKeepingVectorEnv(NOISY, N, flatten=True, episode_steps=10, threads=2)
    acts = _actions(25, 6)
    roll = _roll_vector(venv, acts, seed=7)
    venv.close()
    return acts, roll


def test_make_vec_uses_the_vector_entry_point_and_the_single_spaces():
    venv = gym.make_vec(ID, num_envs=N, episode_steps=4)
    single = ugym.StationKeepingEnv(episode_steps=4)
    assert isinstance(venv.unwrapped, StationKeepingVectorEnv)
    assert venv.num_envs == N and venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.single_action_space == single.action_space
    assert venv.single_observation_space == single.observation_space
    assert venv.action_space.shape == (N, 6)
    np.testing.assert_array_equal(venv.unwrapped.action_scale, single.action_scale)
    obs, info = venv.reset(seed=0)
    assert obs in venv.observation_space
    assert set(info) == {"true", "_true", "t", "_t", "diverged", "_diverged", "command", "_command",
                         "termination", "_termination"}  # fmt: skip
    obs, r, term, trunc, info = venv.step(venv.action_space.sample())
    assert obs in venv.observation_space and set(obs) == set(dpenv.OBSERVATION)
    assert r.shape == (N,) and r.dtype == np.float64
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_ and term.shape == trunc.shape == (N,)
    assert info["true"]["eta"].shape == (N, 6) and info["_true"].all()
    np.testing.assert_allclose(info["t"], 0.1)
    venv.close()
    # the other modes still build N single environments
    sync = gym.make_vec(ID, num_envs=2, vectorization_mode="sync", episode_steps=4)
    assert sync.single_observation_space == single.observation_space
    sync.close()


def test_one_env_of_the_vector_is_the_single_env(noisy_rollout):
    """Same scenario (noise, lag, dead-zone), seed s + i, same actions: the compiled loop gives the
    single environment's Python split step (the same stage functions) — state, measured observation
    and reward, across autoresets. Tolerance 1e-12 (m, rad, m/s); measured: bit-identical."""
    acts, roll = noisy_rollout
    assert roll["done"][:, 0].sum() == 2  # truncated at actions 10 and 21, reset at 11 and 22
    for i in range(N):
        env = ugym.StationKeepingEnv(NOISY, flatten=True, episode_steps=10)
        ref = _roll_single(env, acts[:, i], seed=7 + i)
        for key in ("eta", "nu", "obs", "r", "t"):
            got = roll[key][:, i]
            np.testing.assert_allclose(got, ref[key], rtol=0, atol=1e-12, err_msg=key)
        env.close()


@pytest.mark.parametrize(
    "reward",
    [
        dpenv.Reward(pos_band=1.5, pos_margin=0.5, action_cost=0.3),  # the batched formula
        lambda true, a: -float(np.abs(true["error"]).sum()) - float(a[0]),  # any callable
    ],
)
def test_the_thrusts_action_and_other_rewards_match_the_single_env_too(reward):
    kw = {"action": "thrusts", "episode_steps": 5, "reward": reward}
    venv = StationKeepingVectorEnv(CALM, 1, threads=1, **kw)
    env = ugym.StationKeepingEnv(CALM, **kw)
    acts = _actions(6, venv.single_action_space.shape[0])[:, :1]
    roll = _roll_vector(venv, acts, seed=3)
    ref = _roll_single(env, acts[:, 0], seed=3)
    np.testing.assert_allclose(roll["eta"][:, 0], ref["eta"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(roll["r"][:, 0], ref["r"], rtol=0, atol=1e-12)


def test_threads_and_no_threads_are_bit_identical(noisy_rollout):
    acts, roll = noisy_rollout
    venv = StationKeepingVectorEnv(NOISY, N, flatten=True, episode_steps=10, threads=1)
    assert venv._pool is None
    serial = _roll_vector(venv, acts, seed=7)
    for key in roll:
        np.testing.assert_array_equal(serial[key], roll[key], err_msg=key)


def test_determinism_per_seed_and_noise_on_the_observation():
    venv = StationKeepingVectorEnv(NOISY, N, flatten=True, episode_steps=50, threads=2)
    acts = _actions(40, 6, seed=2)
    a = _roll_vector(venv, acts, seed=11)
    b = _roll_vector(venv, acts, seed=11)  # the same vector, reset again
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    c = _roll_vector(venv, acts, seed=12)  # other noise; the plant itself is deterministic
    np.testing.assert_array_equal(c["eta"], a["eta"])
    assert not np.array_equal(c["obs"], a["obs"])
    # the measured η minus the true η is the scenario's white noise: 5 mm, 0.05°
    err = a["obs"][1:, :, 0:6] - a["eta"]
    err[..., 3:] = (err[..., 3:] + math.pi) % (2 * math.pi) - math.pi
    std = err.reshape(-1, 6).std(axis=0)
    np.testing.assert_allclose(std[:3], 0.005, rtol=0.2)
    np.testing.assert_allclose(std[3:], math.radians(0.05), rtol=0.2)
    assert abs(err.reshape(-1, 6).mean(axis=0)[:3]).max() < 0.002
    # without sensor noise the observation is the true state
    calm = StationKeepingVectorEnv(CALM, 2, flatten=True, episode_steps=5, threads=1)
    roll = _roll_vector(calm, _actions(3, 6)[:, :2], seed=0)
    np.testing.assert_array_equal(roll["obs"][1:, :, 0:6], roll["eta"])


def test_next_step_autoreset():
    venv = StationKeepingVectorEnv(CALM, 2, episode_steps=3, threads=1)
    obs0, _ = venv.reset(seed=0)
    push = np.ones((2, 6))
    for _ in range(3):
        obs, r, term, trunc, info = venv.step(push)
    assert trunc.all() and not term.any() and math.isclose(info["t"][0], 0.3)
    assert not np.allclose(obs["eta"], obs0["eta"])
    obs, r, term, trunc, info = venv.step(push)  # the reset step: the action is ignored
    assert (r == 0).all() and not (term | trunc).any()
    np.testing.assert_array_equal(info["t"], 0.0)
    np.testing.assert_array_equal(obs["eta"], obs0["eta"])  # calm: no noise
    np.testing.assert_array_equal(info["command"], 0.0)
    obs, r, term, trunc, info = venv.step(push)  # and the next episode starts
    np.testing.assert_allclose(info["t"], 0.1)


def test_same_step_autoreset_returns_the_final_observation_in_info():
    venv = StationKeepingVectorEnv(CALM, 2, episode_steps=2, threads=1, autoreset_mode="same_step")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs0, _ = venv.reset(seed=0)
    venv.step(np.ones((2, 6)))
    obs, r, term, trunc, info = venv.step(np.ones((2, 6)))
    assert trunc.all() and info["_final_obs"].all()
    np.testing.assert_array_equal(obs["eta"], obs0["eta"])  # already the next episode's
    np.testing.assert_allclose(info["final_info"]["t"], 0.2)
    assert not np.allclose(info["final_obs"][0]["eta"], obs0["eta"][0])
    np.testing.assert_array_equal(info["t"], 0.0)


def test_disabled_autoreset_and_a_masked_reset():
    venv = StationKeepingVectorEnv(CALM, 2, episode_steps=2, threads=1, autoreset_mode="disabled")
    venv.reset(seed=0)
    venv.step(np.zeros((2, 6)))
    venv.step(np.zeros((2, 6)))
    with pytest.raises(RuntimeError, match="reset the finished"):
        venv.step(np.zeros((2, 6)))
    obs, info = venv.reset(options={"reset_mask": np.array([True, True])})
    venv.step(np.ones((2, 6)))
    obs, info = venv.reset(options={"reset_mask": np.array([False, True])})
    assert info["_t"].tolist() == [False, True]
    assert math.isclose(venv.units[0].time_now, 0.1) and venv.units[1].time_now == 0.0


def test_memory_stays_flat_and_the_hold_kernel_matches_its_step():
    venv = StationKeepingVectorEnv(CALM, 1, episode_steps=600, threads=1)
    assert venv.units[0].loop.rec.shape[0] == 0  # 60 000 physics steps, no record kept
    assert venv.steps_per_action == 100
    from uvdp_mj.simulation.testing import assert_kernel_matches_step

    class _Hold(ActionHold):  # a constant action, so that step and kernel have something to copy
        def reset(self, vehicle, rng, control_period):
            super().reset(vehicle, rng, control_period)
            self.action[:] = [100.0, -50.0, 20.0, 1.0, -2.0, 3.0]

    out = assert_kernel_matches_step(_Hold(), CALM, steps=50)
    assert out["control_steps"] == 50 and out["max_abs_cmd_diff"] == 0.0


class _OneOfVector(gym.Env):
    """Environment 0 of a one-environment vector as a gym.Env, for Gymnasium's env checker."""

    def __init__(self):
        self.v = StationKeepingVectorEnv(NOISY, 1, threads=1, autoreset_mode="disabled")
        self.action_space = self.v.single_action_space
        self.observation_space = self.v.single_observation_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, info = self.v.reset(seed=seed)
        return {k: o[0] for k, o in obs.items()}, {"t": float(info["t"][0])}

    def step(self, action):
        obs, r, term, trunc, info = self.v.step(np.asarray(action)[None])
        obs = {k: o[0] for k, o in obs.items()}
        return obs, float(r[0]), bool(term[0]), bool(trunc[0]), {"t": float(info["t"][0])}


def test_gymnasium_env_checker_on_one_environment_of_the_vector():
    """Gymnasium has no checker for vector envs: run check_env (seed determinism, spaces, data not
    reused) on one environment of the vector seen as a gym.Env."""
    import warnings

    from gymnasium.utils.env_checker import check_env

    env = _OneOfVector()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_a_divergence_terminates_as_in_the_single_env_and_autoresets():
    """With the position limit lowered to 5.6 m (the vehicle starts at z = 5.5 m), a full heave
    push makes both environments diverge at the same step; the vector resets it the step after."""
    from uvdp_mj.simulation import loop as L

    venv = StationKeepingVectorEnv(CALM, 2, threads=2, episode_steps=50)
    for u in venv.units:
        u._pristine["F"][L.F_POS_LIMIT] = 5.6
    env = ugym.StationKeepingEnv(CALM, episode_steps=50)
    env._physics._pristine.F[L.F_POS_LIMIT] = 5.6
    venv.reset(seed=0)
    env.reset(seed=0)
    push = np.zeros((2, 6))
    push[:, 2] = 1.0  # +z: down (NED)
    steps, term1 = 0, False
    while not term1 and steps < 20:
        obs, r, term, trunc, info = venv.step(push)
        o1, r1, term1, trunc1, info1 = env.step(push[0])
        steps += 1
        assert term[0] == term1 and not trunc.any()
        np.testing.assert_allclose(info["true"]["eta"][0], info1["true"]["eta"], rtol=0, atol=1e-12)
    assert term.all() and info["diverged"].all() and 1 < steps < 20
    obs, r, term, trunc, info = venv.step(push)  # next step: reset, not stepped
    assert not term.any() and (r == 0).all() and (info["t"] == 0).all()
    assert not info["diverged"].any()
