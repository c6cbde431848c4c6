"""The environments on a scenario with [navigation] (issue 21 item 4): they run the sensors and the
observer inside the loop as ``uvdp run`` does, the agent observes the estimate (or the truth with
``observe="truth"``), ``info`` carries the truth and the estimate's σ and NEES.

The reference is the batch loop (``sim.execute``) with a controller that replays the same physical
commands: the environment pauses each control step after the observer's delivery, so the agent's
command is applied from the same step as the controller's — the truth, the estimate, the σ, the
NEES, the observation and every sensor sample must agree to 1e-9 (they are the same operations in
the same order, so in practice bit for bit)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import REPO

gym = pytest.importorskip("gymnasium")

from uvdp_mj.config.scenario import load_scenario  # noqa: E402
from uvdp_mj.control.controller import Controller  # noqa: E402
from uvdp_mj.envs import agent  # noqa: E402
from uvdp_mj.envs.gym import StationKeepingEnv  # noqa: E402
from uvdp_mj.simulation import sim as simmod  # noqa: E402

NAV = REPO / "scenarios" / "navigation" / "bluerov2_tank_ekf.toml"
CALM = REPO / "scenarios" / "suite" / "calm_station_keeping.toml"
TOL = 1e-9
PERIOD = 0.1  # s per action: 200 physics steps of 0.5 ms
STEPS = 12  # actions: 1.2 s


class _Replay(Controller):
    """The batch loop's 'controller': the j-th command at its j-th call; keeps what it saw."""

    name = "replay"
    Params = object

    def __init__(self, commands: np.ndarray):
        self.params = None
        self.commands = np.asarray(commands, float)
        self.seen: list[np.ndarray] = []

    def reset(self, vehicle, rng, control_period):
        self.seen = []

    def step(self, obs):
        self.seen.append(np.concatenate([obs.eta, obs.eta_dot, obs.nu, obs.y_ref, obs.y_ref_dot]))
        return self.commands[min(len(self.seen) - 1, len(self.commands) - 1)].copy()


def _sets(period=PERIOD, steps=STEPS, seed=None) -> dict:
    out = {"sim.control_period": period, "scenario.duration": period * steps, "output.compare": {}}
    if seed is not None:
        out["scenario.seed"] = seed
    return out


def _batch(commands, seed, *, period=PERIOD, steps=STEPS, decimation=None):
    """The batch loop at scenario.seed = seed replaying the commands (Python engine)."""
    sets = _sets(period, steps, seed) | {"output.rerun": False, "output.plots": False}
    sets["output.decimation"] = decimation or int(round(period / 0.0005))
    scn = load_scenario(NAV, sets)
    ctrl = _Replay(commands)
    sim = simmod.build(scn, controller=ctrl)
    res = simmod.execute(sim, engine="python")
    return res, ctrl, sim


def _actions(steps=STEPS, seed=1) -> np.ndarray:
    # small wrenches (≤ 5 % of capacity): the vehicle moves, the EKF keeps up
    return np.random.default_rng(seed).uniform(-0.05, 0.05, (steps, 6))


def _roll(env, actions, seed):
    obs, info = env.reset(seed=seed)
    out = {"obs": [obs], "info": [info]}
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out["obs"].append(obs)
        out["info"].append(info)
    return out


def _wrapped(x):
    x = np.array(x, float)
    x[..., 3:6] = (x[..., 3:6] + math.pi) % (2 * math.pi) - math.pi
    return x


@pytest.fixture(scope="module")
def gym_run():
    env = StationKeepingEnv(NAV, action_period=PERIOD, episode_steps=STEPS, flatten=True)
    actions = _actions()
    run = _roll(env, actions, seed=3)
    run["tables"] = env.measurements()
    run["actions"] = actions
    run["env"] = env
    return run


@pytest.fixture(scope="module")
def batch_run(gym_run):
    env = gym_run["env"]
    commands = agent.to_command(gym_run["actions"], env.action_bounds)
    return _batch(np.vstack([commands, commands[-1:]]), seed=3)


def test_default_observes_the_estimate(gym_run):
    env = gym_run["env"]
    assert env.observe == "estimate"
    info = gym_run["info"][-1]
    assert set(info["estimate"]) == {"eta_hat", "nu_hat", "std", "nees"}
    # the observation is the estimate, not the truth (the DVL dead-reckons: they differ)
    obs = gym_run["obs"][-1]
    np.testing.assert_allclose(obs[0:6], _wrapped(info["estimate"]["eta_hat"]), atol=1e-12)
    assert np.abs(obs[0:3] - info["true"]["eta"][0:3]).max() > 1e-6


def test_truth_and_estimate_equal_the_batch_loop(gym_run, batch_run):
    """Every control step j: the truth (η, ν), η̂, ν̂, σ and NEES of the environment equal the
    batch loop's record at t_j (decimation = one row per control step)."""
    res, _, _ = batch_run
    infos = gym_run["info"]
    assert res.eta.shape[0] == STEPS + 1
    for j, info in enumerate(infos):
        assert math.isclose(info["t"], res.t[j], abs_tol=1e-12)
        np.testing.assert_allclose(info["true"]["eta"], _wrapped(res.eta[j]), rtol=0, atol=TOL)
        np.testing.assert_allclose(info["true"]["nu"], res.nu[j], rtol=0, atol=TOL)
        e = info["estimate"]
        np.testing.assert_allclose(e["eta_hat"], res.eta_hat[j], rtol=0, atol=TOL)
        np.testing.assert_allclose(e["nu_hat"], res.nu_hat[j], rtol=0, atol=TOL)
        np.testing.assert_allclose(e["std"], res.estimate_std[j], rtol=0, atol=TOL)
        assert math.isclose(e["nees"], res.nees[j], rel_tol=1e-9, abs_tol=TOL)
    # the run moved and the estimate is not the truth (else this test could not fail)
    assert np.abs(res.eta[-1, :3] - res.eta[0, :3]).max() > 1e-3
    assert np.abs(res.eta_hat[:, :3] - res.eta[:, :3]).max() > 1e-6


def test_the_agent_sees_what_a_controller_sees(gym_run, batch_run):
    """The observation at control step j is the batch controller's at j: η̂, J(η̂)ν̂, ν̂, y_ref,
    ẏ_ref (angles wrapped; error = y_ref − η̂)."""
    _, ctrl, _ = batch_run
    for j, obs in enumerate(gym_run["obs"]):
        seen = ctrl.seen[j]
        np.testing.assert_allclose(obs[0:6], _wrapped(seen[0:6]), rtol=0, atol=TOL)
        np.testing.assert_allclose(obs[6:18], seen[6:18], rtol=0, atol=TOL)
        np.testing.assert_allclose(obs[18:30], seen[18:30], rtol=0, atol=TOL)
        err = _wrapped(seen[18:24] - seen[0:6])
        np.testing.assert_allclose(obs[30:36], err, rtol=0, atol=TOL)


def test_measurements_are_the_batch_loops_across_chunk_boundaries(gym_run, batch_run):
    """Every sensor's samples over the episode are the batch loop's (same t_valid, same values:
    none lost or drawn twice at the chunk boundaries), less the one the batch loop takes at the
    final evaluation t = duration; counts duration·rate ± 1."""
    _, _, sim = batch_run
    duration = PERIOD * STEPS
    for env_m, ref in zip(gym_run["tables"], sim.nav_tables, strict=True):
        spec_rate = next(s.rate for s in sim.nav.specs if s.name == ref.name)
        n = len(env_m.t_valid)
        assert abs(n - duration * spec_rate) <= 1, (ref.name, n)
        assert len(ref.t_valid) == n + 1 and math.isclose(ref.t_valid[-1], duration)
        np.testing.assert_array_equal(env_m.t_valid, ref.t_valid[:n])
        np.testing.assert_allclose(env_m.value, ref.value[:n], rtol=0, atol=1e-12)
        assert np.all(np.diff(env_m.t_valid) > 0)


def test_measurements_with_unaligned_and_long_chunks():
    """Actions of 63 physics steps (31.5 ms: not a multiple of any sensor's period) and one
    action of 6000 steps (3 s, longer than the loop's chunk of 5000: refilled in sub-chunks)
    give the batch loop's samples."""
    for period, steps in ((0.0315, 24), (3.0, 1)):
        env = StationKeepingEnv(NAV, action_period=period, episode_steps=steps, flatten=True)
        a = np.full(6, 0.02)
        env.reset(seed=0)
        for _ in range(steps):
            env.step(a)
        tables = env.measurements()
        cmd = agent.to_command(np.tile(a, (steps + 1, 1)), env.action_bounds)
        _, _, sim = _batch(cmd, seed=0, period=period, steps=steps, decimation=1000)
        for m, ref in zip(tables, sim.nav_tables, strict=True):
            n = len(m.t_valid)
            rate = next(s.rate for s in sim.nav.specs if s.name == ref.name)
            assert abs(n - period * steps * rate) <= 1, (period, ref.name, n)
            np.testing.assert_array_equal(m.t_valid, ref.t_valid[:n])
            np.testing.assert_allclose(m.value, ref.value[:n], rtol=0, atol=1e-12)
            # only the final evaluation's sample (t = duration, when it falls on a period) is not
            assert len(ref.t_valid) - n in (0, 1)
            assert np.all(ref.t_valid[n:] > period * steps - 1e-9)


def test_observe_truth_observes_the_true_state():
    env = StationKeepingEnv(NAV, action_period=PERIOD, episode_steps=4, observe="truth")
    assert env.observe == "truth"
    obs, info = env.reset(seed=0)
    acts = _actions(4)
    for a in acts:
        # the scenario declares no [plant.sensors] noise: the observation is the truth
        for k in agent.OBS_KEYS:
            np.testing.assert_array_equal(obs[k], info["true"][k])
        assert "estimate" in info  # the observer still runs
        obs, _, _, _, info = env.step(a)
    assert np.abs(obs["eta"][:3] - info["estimate"]["eta_hat"][:3]).max() > 1e-6


def test_reset_seed_reproduces_and_a_new_seed_redraws_the_sensors():
    env = StationKeepingEnv(NAV, action_period=PERIOD, episode_steps=6, flatten=True)
    acts = _actions(6, seed=2)
    a = _roll(env, acts, seed=5)
    b = _roll(env, acts, seed=5)
    c = _roll(env, acts, seed=6)
    for x, y in zip(a["obs"], b["obs"], strict=True):
        np.testing.assert_array_equal(x, y)
    # open loop: the truth does not depend on the sensors, the estimate does
    for x, y in zip(a["info"], c["info"], strict=True):
        np.testing.assert_array_equal(x["true"]["eta"], y["true"]["eta"])
    assert max(np.abs(x - y).max() for x, y in zip(a["obs"], c["obs"], strict=True)) > 1e-9


def test_vector_env_with_navigation_equals_the_single_environment(gym_run):
    """Environment i of the vector reset with seed s is the single environment reset with s + i;
    environment 0 (seed 3) is the fixture's run, on the compiled chunks."""
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    venv = StationKeepingVectorEnv(
        NAV, 2, action_period=PERIOD, episode_steps=STEPS, flatten=True, threads=1
    )
    assert venv.observe == "estimate"
    single = StationKeepingEnv(NAV, action_period=PERIOD, episode_steps=STEPS, flatten=True)
    acts = gym_run["actions"]
    other = _roll(single, acts, seed=4)
    obs, info = venv.reset(seed=3)
    rows = [(obs, info)]
    for a in acts:
        obs, r, term, trunc, info = venv.step(np.stack([a, a]))
        rows.append((obs, info))
    assert trunc.all() and not term.any()
    for j, (obs, info) in enumerate(rows):
        for i, ref in enumerate((gym_run, other)):
            np.testing.assert_allclose(obs[i], ref["obs"][j], rtol=0, atol=TOL)
            e = ref["info"][j]["estimate"]
            np.testing.assert_allclose(info["estimate"]["eta_hat"][i], e["eta_hat"], atol=TOL)
            np.testing.assert_allclose(info["estimate"]["std"][i], e["std"], atol=TOL)
            np.testing.assert_allclose(info["true"]["eta"][i], ref["info"][j]["true"]["eta"],
                                       rtol=0, atol=TOL)  # fmt: skip
    for m, ref in zip(venv.measurements(0), gym_run["tables"], strict=True):
        np.testing.assert_array_equal(m.t_valid, ref.t_valid)
        np.testing.assert_allclose(m.value, ref.value, rtol=0, atol=TOL)
    venv.close()


def test_dm_env_observes_the_estimate():
    import uvdp_mj.envs.env

    env = uvdp_mj.envs.env.load(NAV, control_period=PERIOD, overrides=["scenario.duration=0.5"])
    ts = env.reset()
    phys = env.physics
    Ld = phys._sim.loop
    hat = agent.L.V_ETA_HAT
    np.testing.assert_allclose(ts.observation["eta"], _wrapped(Ld.V6[hat]), rtol=0, atol=1e-12)
    for _ in range(5):
        ts = env.step(np.full(6, 2.0))
    np.testing.assert_allclose(ts.observation["eta"], _wrapped(Ld.V6[hat]), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ts.observation["nu"], Ld.V6[agent.L.V_NU_HAT])
    assert np.abs(Ld.V6[hat][:3] - Ld.V6[agent.L.V_ETA][:3]).max() > 0
    assert ts.last()


def test_observe_keyword_errors():
    with pytest.raises(ValueError, match=r"^observe: one of estimate, truth"):
        StationKeepingEnv(NAV, observe="measured")
    with pytest.raises(ValueError, match=r"^observe: 'estimate' needs a \[navigation\]"):
        StationKeepingEnv(CALM, observe="estimate")


def test_check_env_passes_on_a_navigation_scenario():
    from gymnasium.utils.env_checker import check_env

    env = StationKeepingEnv(NAV, action_period=PERIOD, episode_steps=5)
    check_env(env, skip_render_check=True)


def test_vector_threads_change_nothing_with_navigation():
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    acts = np.random.default_rng(4).uniform(-0.05, 0.05, (4, 2, 6))
    runs = []
    for threads in (1, 2):
        venv = StationKeepingVectorEnv(
            NAV, 2, action_period=PERIOD, episode_steps=4, flatten=True, threads=threads
        )
        obs, _ = venv.reset(seed=7)
        seq = [obs]
        for a in acts:
            obs, *_ = venv.step(a)
            seq.append(obs)
        venv.close()
        runs.append(np.array(seq))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[0][:, 0] - runs[0][:, 1]).max() > 0  # seeds 7 and 8 differ
