"""The dm_env environment (``uvdp_mj.envs.env.load``): protocol, specs, episodes, and — the strong
test — step-by-step equivalence with the closed loop (``uvdp_mj.simulation.sim.run`` + ``open_loop``)."""

from __future__ import annotations

from pathlib import Path

import dm_env
import numpy as np
import pytest
from dm_env import specs

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.envs import env as uenv
from uvdp_mj.physics.vehicle import describe, load_model
from uvdp_mj.simulation import sim as simmod

MODEL = Path(__file__).parents[1] / "models" / "rov6dof.xml"
OBS_KEYS = ("eta", "eta_dot", "nu", "y_ref", "y_ref_dot", "error")
#: a body wrench (N, N·m) well inside what the thrusters can make
WRENCH = (200.0, -100.0, 50.0, 10.0, -20.0, 30.0)


@pytest.fixture(scope="module")
def n_thrusters() -> int:
    return describe(load_model(MODEL.resolve()), str(MODEL)).n_thrusters


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else str(value)


def write_scenario(
    tmp_path: Path,
    name: str = "env_case",
    *,
    duration: float = 0.5,
    timestep: float = 0.001,
    control_period: float = 0.01,
    wrench=None,
    thrust=None,
    plant: str = "",
    vehicle: str = "",
    setpoint=(0.5, -0.3, 0.2, 0.0, 0.0, 10.0),
) -> Path:
    """A scenario file driven by ``open_loop`` (a constant wrench or thrust row from t = 0)."""
    if thrust is not None:
        params = f"thrust = [[0.0, {', '.join(map(str, thrust))}]]"
    else:
        params = f"wrench = [[0.0, {', '.join(map(str, wrench or (0.0,) * 6))}]]"
    text = f"""\
[scenario]
name = "{name}"
duration = {duration!r}
seed = 7

[sim]
timestep = {timestep!r}
control_period = {control_period!r}

[vehicle]
model = "{MODEL.resolve()}"
{vehicle}

{plant}

[reference]
setpoint = {_toml(list(setpoint))}

[controller]
name = "open_loop"
[controller.params]
{params}

[output]
decimation = 1
rerun = false
plots = false
"""
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


#: a plant with everything the split step models: disturbance, current, scaled dynamics
RICH_PLANT = """\
[plant.disturbance]
amplitude = [80, 60, 40, 10, 10, 20]
omega = 3.0
phase = 0.4

[plant.current]
velocity = [0.2, -0.1, 0.05]
"""
RICH_VEHICLE = """\
[vehicle.overrides]
mass_scale = 1.15
damping_scale = 0.9
added_mass_scale = 1.1
"""


def run_episode(env, action, n_steps=None):
    """reset + n steps (all if None) with a constant or per-step action; returns the TimeSteps."""
    out = [env.reset()]
    k = 0
    while not out[-1].last() and (n_steps is None or k < n_steps):
        a = action(k) if callable(action) else action
        out.append(env.step(np.asarray(a, float)))
        k += 1
    return out


def closed_loop(path: Path):
    """The reference: the same scenario through ``uvdp_mj.simulation.sim.run`` (the open_loop controller)."""
    scn = load_scenario(path)
    res = simmod.run(scn)
    assert res.status == "ok", res.status_reason
    every = scn.sim.steps_per_control
    assert res.record_every == 1
    return res, every


# -- dm_env protocol -------------------------------------------------------------------------------
def test_reset_gives_first_timestep_with_documented_observation(tmp_path):
    env = uenv.load(write_scenario(tmp_path, wrench=WRENCH))
    assert isinstance(env, dm_env.Environment)
    ts = env.reset()
    assert ts.step_type == dm_env.StepType.FIRST and ts.first()
    assert ts.reward is None and ts.discount is None
    assert set(ts.observation) == set(OBS_KEYS)
    for key in OBS_KEYS:
        v = np.asarray(ts.observation[key])
        assert v.shape == (6,), (key, v.shape)
        assert v.dtype == np.float64 and np.all(np.isfinite(v)), key
    spec = env.observation_spec()
    assert set(spec) == set(OBS_KEYS)
    for key in OBS_KEYS:
        spec[key].validate(ts.observation[key])
    # at rest at the origin, the pre-filtered reference starts at η₀: no error yet
    obs = ts.observation
    np.testing.assert_allclose(obs["eta"], 0.0, atol=1e-12)
    np.testing.assert_allclose(obs["nu"], 0.0, atol=1e-12)
    np.testing.assert_allclose(obs["error"], obs["y_ref"] - obs["eta"], atol=1e-12)
    # a step: MID, reward in [0, 1], the reference moves towards the setpoint, error = y_ref − η
    ts1 = env.step(np.zeros(6))
    assert ts1.step_type == dm_env.StepType.MID
    assert ts1.discount == 1.0 and 0.0 <= ts1.reward <= 1.0
    o1 = ts1.observation
    assert o1["y_ref_dot"][0] > 0 and o1["y_ref_dot"][1] < 0
    np.testing.assert_allclose(o1["error"][:3], o1["y_ref"][:3] - o1["eta"][:3], atol=1e-12)
    # the FIRST observation is not aliased to the live state
    np.testing.assert_array_equal(obs["eta"], np.zeros(6))


def test_action_spec_wrench(tmp_path):
    env = uenv.load(write_scenario(tmp_path, wrench=WRENCH), action="wrench")
    spec = env.action_spec()
    assert isinstance(spec, specs.BoundedArray)
    assert spec.shape == (6,)
    assert np.all(spec.minimum < 0) and np.all(spec.maximum > 0)
    np.testing.assert_allclose(spec.minimum, -spec.maximum)
    spec.validate(np.asarray(WRENCH))
    with pytest.raises(ValueError):
        spec.validate(spec.maximum * 2.0)


def test_action_spec_thrusts(tmp_path, n_thrusters):
    env = uenv.load(write_scenario(tmp_path, wrench=WRENCH), action="thrusts")
    spec = env.action_spec()
    assert isinstance(spec, specs.BoundedArray)
    assert spec.shape == (n_thrusters,)
    veh = describe(load_model(MODEL.resolve()), str(MODEL))
    np.testing.assert_allclose(spec.minimum, [t.min_thrust for t in veh.thrusters])
    np.testing.assert_allclose(spec.maximum, [t.max_thrust for t in veh.thrusters])
    spec.validate(np.zeros(n_thrusters))


def test_unknown_action_kind_rejected(tmp_path):
    with pytest.raises(ValueError, match="wrench"):
        uenv.load(write_scenario(tmp_path), action="torques")


@pytest.mark.parametrize(
    "timestep,control_period,duration",
    [(0.001, 0.01, 0.2), (0.001, 0.001, 0.05), (0.002, 0.01, 0.1)],
)
def test_episode_ends_at_duration(tmp_path, timestep, control_period, duration):
    p = write_scenario(
        tmp_path, timestep=timestep, control_period=control_period, duration=duration
    )
    env = uenv.load(p)
    expected = round(duration / control_period)
    steps = run_episode(env, np.zeros(6))
    assert len(steps) == expected + 1  # FIRST + N steps
    assert [s.step_type for s in steps[1:-1]] == [dm_env.StepType.MID] * (expected - 1)
    assert steps[-1].step_type == dm_env.StepType.LAST and steps[-1].discount == 1.0
    # each env step is one control period of physics
    assert env.physics.time() == pytest.approx(duration, abs=1e-9)
    # dm_env: stepping after LAST starts a new episode
    assert env.step(np.zeros(6)).step_type == dm_env.StepType.FIRST
    assert env.physics.time() == pytest.approx(0.0, abs=1e-12)


def test_physics_time_advances_one_control_period_per_step(tmp_path):
    env = uenv.load(write_scenario(tmp_path, timestep=0.001, control_period=0.01, duration=0.1))
    env.reset()
    for k in range(1, 6):
        env.step(np.zeros(6))
        assert env.physics.time() == pytest.approx(k * 0.01, abs=1e-9)


# -- equivalence with the closed loop ----------------------------------------------------------------
def _compare(steps, res, every, *, sample_at=(1, 2, 7, 23)):
    env_eta = np.array([s.observation["eta"] for s in steps])
    env_nu = np.array([s.observation["nu"] for s in steps])
    env_eta_dot = np.array([s.observation["eta_dot"] for s in steps])
    n = len(steps) - 1
    ref_eta = res.eta[: n * every + 1 : every]
    assert ref_eta.shape == env_eta.shape
    np.testing.assert_allclose(
        res.t[: n * every + 1 : every], np.arange(n + 1) * every * res.timestep
    )
    # the vehicle really moved (so agreement is not the trivial 'both at rest')
    assert np.abs(ref_eta[-1] - ref_eta[0]).max() > 1e-3
    # final pose and a few intermediate samples, then everything
    np.testing.assert_allclose(env_eta[-1], ref_eta[-1], rtol=0, atol=1e-9)
    for k in sample_at:
        np.testing.assert_allclose(env_eta[k], ref_eta[k], rtol=0, atol=1e-9, err_msg=f"step {k}")
    np.testing.assert_allclose(env_eta, ref_eta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(env_nu, res.nu[: n * every + 1 : every], rtol=0, atol=1e-9)
    np.testing.assert_allclose(env_eta_dot, res.eta_dot[: n * every + 1 : every], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        [s.observation["y_ref"] for s in steps], res.eta_ref[: n * every + 1 : every], atol=1e-9
    )


@pytest.mark.parametrize(
    "timestep,control_period",
    [(0.001, 0.01), (0.001, 0.001), (0.002, 0.006)],
    ids=["10-substeps", "1-substep", "3-substeps"],
)
def test_wrench_env_matches_closed_loop(tmp_path, timestep, control_period):
    duration = 0.48 if control_period > timestep else 0.1
    p = write_scenario(
        tmp_path, duration=duration, timestep=timestep, control_period=control_period,
        wrench=WRENCH, plant=RICH_PLANT, vehicle=RICH_VEHICLE,
    )  # fmt: skip
    res, every = closed_loop(p)
    assert every == round(control_period / timestep)
    steps = run_episode(uenv.load(p, action="wrench"), WRENCH)
    assert steps[-1].last()
    assert len(steps) - 1 == round(duration / control_period)
    _compare(steps, res, every, sample_at=(1, 2, 7, len(steps) // 2))


def test_wrench_env_partial_episode_matches_closed_loop(tmp_path):
    """N control steps (not the whole episode) land on the same pose as the closed loop."""
    p = write_scenario(tmp_path, duration=1.0, wrench=WRENCH, plant=RICH_PLANT)
    res, every = closed_loop(p)
    n = 37
    steps = run_episode(uenv.load(p), WRENCH, n_steps=n)
    assert len(steps) == n + 1 and not steps[-1].last()
    np.testing.assert_allclose(steps[-1].observation["eta"], res.eta[n * every], atol=1e-9)
    _compare(steps, res, every, sample_at=(1, 5, 20))


def test_dof_deadzone_applies_to_env_wrench(tmp_path):
    """The plant's DOF-level dead-zone acts on the agent's wrench exactly as on a controller's."""
    plant = RICH_PLANT + '\n[plant.deadzone]\nlevel = "dof"\nlower = -60.0\nupper = 120.0\n'
    p = write_scenario(tmp_path, wrench=WRENCH, plant=plant)
    res, every = closed_loop(p)
    steps = run_episode(uenv.load(p), WRENCH)
    _compare(steps, res, every)


def test_thrusts_env_matches_closed_loop(tmp_path, n_thrusters):
    thrust = [round(120.0 * np.sin(1.3 * j + 0.2), 3) for j in range(n_thrusters)]
    plant = RICH_PLANT + "\n[plant.thrusters]\nlag = true\n"
    p = write_scenario(tmp_path, thrust=thrust, plant=plant, vehicle=RICH_VEHICLE)
    res, every = closed_loop(p)
    assert every == 10
    env = uenv.load(p, action="thrusts")
    assert env.action_spec().shape == (n_thrusters,)
    steps = run_episode(env, thrust)
    assert steps[-1].last()
    _compare(steps, res, every)
    # and the applied thrusts are the commanded ones (after the lag) in both
    np.testing.assert_allclose(res.thrust_cmd[-1], thrust)


def test_thrusts_env_with_thruster_deadzone_matches_closed_loop(tmp_path, n_thrusters):
    thrust = [150.0 if j % 2 else -40.0 for j in range(n_thrusters)]
    plant = RICH_PLANT + '\n[plant.deadzone]\nlevel = "thruster"\n'
    p = write_scenario(tmp_path, thrust=thrust, plant=plant)
    res, every = closed_loop(p)
    steps = run_episode(uenv.load(p, action="thrusts"), thrust)
    _compare(steps, res, every)


def test_env_starts_from_the_scenario_initial_state(tmp_path):
    vehicle = "initial_pose = [1.0, 2.0, 3.0, 5.0, -4.0, 30.0]\n"
    vehicle += "initial_velocity = [0.1, 0.0, 0.0, 0.0, 0.0, 2.0]\n"
    p = write_scenario(tmp_path, wrench=WRENCH, vehicle=vehicle, setpoint=(1, 2, 3, 5, -4, 30))
    res, every = closed_loop(p)
    ts = uenv.load(p).reset()
    np.testing.assert_allclose(ts.observation["eta"], res.eta[0], atol=1e-9)
    np.testing.assert_allclose(ts.observation["nu"], res.nu[0], atol=1e-9)
    steps = run_episode(uenv.load(p), WRENCH)
    _compare(steps, res, every)


# -- reset -----------------------------------------------------------------------------------------
def _actions(n_actions, size, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-300.0, 300.0, (n_actions, size))


def _trajectory(steps):
    return {key: np.array([s.observation[key] for s in steps]) for key in OBS_KEYS} | {
        "reward": np.array([np.nan if s.reward is None else s.reward for s in steps])
    }


@pytest.mark.parametrize("action", ["wrench", "thrusts"])
def test_reset_really_restarts(tmp_path, action, n_thrusters):
    plant = RICH_PLANT + "\n[plant.thrusters]\nlag = true\n"
    p = write_scenario(tmp_path, duration=0.3, plant=plant, vehicle=RICH_VEHICLE)
    size = 6 if action == "wrench" else n_thrusters
    acts = _actions(30, size)
    env = uenv.load(p, action=action)
    first = _trajectory(run_episode(env, lambda k: acts[k]))
    assert first["eta"].shape == (31, 6)
    assert np.abs(first["eta"][-1]).max() > 1e-4  # it moved
    # a second episode (after LAST) with the same actions: identical
    second = _trajectory(run_episode(env, lambda k: acts[k]))
    # an interrupted episode with other actions, then reset mid-episode: identical again
    run_episode(env, _actions(12, size, seed=1)[0] * 3.0, n_steps=12)
    third = _trajectory(run_episode(env, lambda k: acts[k]))
    # and a brand-new environment agrees with all of them
    fresh = _trajectory(run_episode(uenv.load(p, action=action), lambda k: acts[k]))
    for other in (second, third, fresh):
        for key, arr in first.items():
            np.testing.assert_array_equal(arr, other[key], err_msg=key)


# -- scenario validation -----------------------------------------------------------------------------
@pytest.mark.parametrize("control_period", [0.0015, 0.0105, 0.0005])
def test_control_period_not_a_multiple_of_timestep_is_rejected(tmp_path, control_period):
    p = write_scenario(tmp_path, timestep=0.001, control_period=control_period)
    with pytest.raises(UvdpInputError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert "sim.control_period" in msg and str(p) in msg, msg
    assert "\n" not in msg
    with pytest.raises(UvdpInputError, match=r"sim\.control_period"):
        uenv.load(p)
