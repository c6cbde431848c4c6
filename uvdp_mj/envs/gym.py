"""Gymnasium environments on the project's plant (``pip install 'uvdp-mj[rl]'``).

``import uvdp_mj.envs.gym`` registers

* ``uvdp/StationKeeping-v0``: any scenario file (``scenario=``, default
  ``scenarios/suite/calm_station_keeping.toml``) with the agent in place of its controller.

::

    import gymnasium as gym
    import uvdp_mj.envs.gym  # noqa: F401  (registers the ids)

    env = gym.make("uvdp/StationKeeping-v0")                       # or scenario="my.toml", …
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

It runs the same machinery as the dm_env environment (``uvdp_mj.envs.env``: the project's split step
with exact hydrodynamics, allocation, thrusters and dead-zones, the scenario's disturbance, current,
faults and sensor noise) — ``StationKeepingEnv`` is a thin layer over its ``DPPhysics``/``DPTask``.

**Action** (``action="wrench"``, default): a body wrench normalised to [−1, 1] per DOF, τ_i = a_i ·
c_i with c_i the vehicle's capacity on DOF i (``uvdp_mj.envs.agent.wrench_capacity``: the largest |τ_i|
the minimum-norm allocation delivers on that DOF alone within the thrust limits, the smaller sign;
RexROV 5.3–7.7 kN and 3.3–7.4 kN·m, BlueROV2 Heavy 114–161 N and 19–35 N·m — the bounds of the
dm_env action spec too); the loop allocates it to the thrusters (limits, dead-zones, lag, faults
apply).
``action="thrusts"``: one value per thruster, −1 ↦ its min_thrust, +1 ↦ its max_thrust (N; a T200's
reverse limit is smaller than its forward one: a ≥ 0 ↦ a·max_thrust, a < 0 ↦ −a·min_thrust), applied
without allocation. Actions outside [−1, 1] are clipped. ``env.unwrapped.action_bounds`` holds the
physical (low, high) bounds (``uvdp_mj.envs.agent.action_bounds``; ``action_scale`` the magnitudes
(−low, high)). The mapping, the observation, its noise and the reward are ``uvdp_mj.envs.agent``'s, the
one implementation the dm_env and vector environments call too.

**Control period and episode length**: an action is held for ``action_period`` = 0.1 s (the
scenario's ``sim.control_period`` is replaced by it; a whole number of physics steps) and an
episode is ``episode_steps`` = 600 actions = 60 s of simulated time (the scenario's duration is
replaced by it); ``truncated`` is True at the last step, ``terminated`` when the run diverges
(the state left |position| ≤ 1e4 m, |velocity| ≤ 1e3, or became non-finite) or, with
``terminate_on`` = any of ``("surface", "seabed")`` (default none), when during the action the
hull broke the still-water level z = 0 (NED; whether or not ``plant.surface`` models it) or
touched the ``[plant.seabed]``; ``info["termination"]`` says why ("diverged", "surface",
"seabed"; None while the episode runs).

**Observation** (``flatten=False``, default): a ``Dict`` of six float64 6-vectors, the names, units
and bounds of ``uvdp_mj.envs.env.OBSERVATION`` (eta, eta_dot, nu — m, m/s, rad, rad/s, ψ wrapped —,
y_ref, y_ref_dot, error = y_ref − η), *measured*: the scenario's ``[plant.sensors]`` noise,
drawn from the environment's seeded ``np_random``. ``flatten=True``: one Box(36) with the six in
that order. ``info`` holds the true state under the same names (``info["true"]``), the simulated
time ``t`` (s), ``diverged`` and the physical command ``command`` (N, N·m).

**Reward** (``reward=``, default ``uvdp_mj.envs.env.Reward()``): from the true state,
tol(|e_pos|; 5 cm band, 1 m margin) · tol(|e_att|; 1° band, 0.2 rad margin) − action_cost ·
mean(a²) with dm_control's gaussian ``tolerance`` (1 inside the band, 0.1 at the margin beyond it)
and action_cost = 0: r ∈ [0, 1] per step, 600 at most per episode. Pass ``Reward(pos_band=…,
action_cost=…)`` or any callable (true state dict, normalised action) → float.

**Navigation** (``observe=``): on a scenario with ``[navigation]`` the loop runs its sensors and
observer as ``uvdp run`` does, paused at each control step after the observer's delivery
(``uvdp_mj.envs.agent.NavStepper``), and with ``observe="estimate"`` (the default there) the
observation is the estimate: eta = η̂, eta_dot = J(η̂)ν̂, nu = ν̂, error = y_ref − η̂ (no
``[plant.sensors]`` noise added); ``observe="truth"`` (the default without ``[navigation]``)
observes the measured true state. ``info["estimate"]``: ``eta_hat``, ``nu_hat``, ``std`` (12, the
1σ of η̂ and ν̂), ``nees`` (the EKF's; NaN otherwise); ``reset(seed=s)`` draws the sensors' errors
of ``uvdp run`` at ``scenario.seed = s`` (no seed: a fresh one from ``np_random``);
``measurements()`` the episode's samples. The reward stays on the truth.

**Seeding**: ``reset(seed=s)`` seeds ``np_random`` (the sensor noise); the plant itself is
deterministic (the scenario's own random draws — its noise table — are not used), so the same seed
and actions give the same episode bit for bit. ``options`` are accepted and ignored.

**Rendering**: ``render_mode="rgb_array"`` returns an H×W×3 uint8 frame (``width``, ``height``)
from MuJoCo's renderer with a camera tracking the vehicle; it needs a display-less OpenGL (EGL,
else OSMesa: ``MUJOCO_GL``); without one ``render`` raises ``gymnasium.error.DependencyNotInstalled``.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path
from typing import Any

import numpy as np

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the extra is missing
    raise ImportError("uvdp_mj.envs.gym needs Gymnasium: pip install 'uvdp-mj[rl]'") from exc

from uvdp_mj.core.data import scenarios_dir as _scenarios_dir  # noqa: E402
from uvdp_mj.envs import agent
from uvdp_mj.envs import env as dpenv

DEFAULT_SCENARIO = _scenarios_dir() / "suite" / "calm_station_keeping.toml"
ACTION_PERIOD = 0.1  # s per action
EPISODE_STEPS = 600  # actions per episode (60 s)
OBS_KEYS = agent.OBS_KEYS


class StationKeepingEnv(gym.Env):
    """The agent replaces the scenario's controller (module docstring: spaces, units, reward)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1 / ACTION_PERIOD)}

    def __init__(
        self,
        scenario: str | Path | None = None,
        *,
        action: str = "wrench",
        action_period: float = ACTION_PERIOD,
        episode_steps: int = EPISODE_STEPS,
        reward: dpenv.RewardFn | None = None,
        flatten: bool = False,
        overrides: list[str] | dict[str, Any] | None = None,
        observe: str | None = None,
        terminate_on=(),
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        if episode_steps < 1:
            raise ValueError("episode_steps must be >= 1")
        # a path or a shipped example's name, as `uvdp run` takes it
        self.scenario_path = (
            dpenv.scenario_file(scenario) if scenario is not None else DEFAULT_SCENARIO
        )
        self.action_period = float(action_period)
        self.episode_steps = int(episode_steps)
        sets = dpenv.with_overrides(
            overrides,
            {
                "sim.control_period": self.action_period,
                "scenario.duration": self.action_period * self.episode_steps,
                "output.compare": {},
            },
        )
        self._physics, self._task = dpenv.make_parts(
            self.scenario_path, action, sets, reward, observe, terminate_on
        )
        self.scenario = self._task.scenario
        #: "estimate" or "truth" (module docstring, **Navigation**)
        self.observe = self._task.observe
        self.navigation = agent.has_navigation(self.scenario)
        sim = self._physics._sim
        self._repeat = sim.ctrl_every  # physics steps per action
        self.action_bounds = self._task.action_bounds
        n = 6 if action == "wrench" else sim.vehicle.n_thrusters
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float64)
        bounds = dpenv.observation_bounds()
        self.flatten = flatten
        if flatten:
            lo = np.concatenate([bounds[k][0] for k in OBS_KEYS])
            hi = np.concatenate([bounds[k][1] for k in OBS_KEYS])
            self.observation_space = spaces.Box(lo, hi, dtype=np.float64)
        else:
            self.observation_space = spaces.Dict(
                {k: spaces.Box(lo, hi, dtype=np.float64) for k, (lo, hi) in bounds.items()}
            )
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self._renderer = None
        self._steps = 0

    # -- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._task.noise_rng = self.np_random
        nav_seed = None
        if self.navigation:  # seed s: uvdp run's navigation draws at scenario.seed = s
            nav_seed = seed if seed is not None else int(self.np_random.integers(2**63))
        self._physics.restart(nav_seed)
        self._task.termination_reason = None
        self._steps = 0
        true = self._task.true_state(self._physics)
        return self._observe(true), self._info(true)

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(self.action_space.shape), -1, 1)
        self._task.before_step(agent.to_command(a, self.action_bounds), self._physics)
        self._physics.step(self._repeat)
        self._steps += 1
        true = self._task.true_state(self._physics)
        clipped = agent.clip_rows(agent.as_row(true))
        reward = float(agent.rewards(self._task.reward, clipped[None], a[None])[0])
        terminated = self._task.check_termination(self._physics) is not None
        truncated = (not terminated) and self._steps >= self.episode_steps
        return self._observe(true), reward, terminated, truncated, self._info(true)

    @property
    def action_scale(self) -> tuple[np.ndarray, np.ndarray]:
        """(negative-side, positive-side) magnitudes that −1 and +1 map to: (−low, high)."""
        lo, hi = self.action_bounds
        return -lo, hi.copy()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = _renderer(self._physics.model.ptr, self.height, self.width)
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = _vehicle_body(self._physics.model.ptr)
            cam.distance = 1.6 * float(self._physics.model.ptr.stat.extent)
            cam.azimuth, cam.elevation = 135.0, 25.0  # NED: +elevation looks down from above
            self._camera = cam
        self._renderer.update_scene(self._physics.data.ptr, camera=self._camera)
        # the world is NED (z down): turn the frame so that up is up
        return np.ascontiguousarray(self._renderer.render()[::-1, ::-1])

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- helpers -----------------------------------------------------------------------------------
    def measurements(self):
        """The navigation sensors' samples of the episode so far, one
        ``uvdp_mj.navigation.sensors.Measurements`` per sensor (as ``Result.measurements``);
        None without [navigation]."""
        nav = self._physics._nav
        return nav.tables() if nav is not None else None

    def _observe(self, true: dict[str, np.ndarray]):
        if self.observe == "estimate":
            obs = self._task.estimate(self._physics)
        else:
            obs = self._task.measure(true)
        if self.flatten:
            return np.concatenate([obs[k] for k in OBS_KEYS])
        return {k: obs[k] for k in OBS_KEYS}

    def _info(self, true: dict[str, np.ndarray]) -> dict[str, Any]:
        info = {
            "true": {k: np.array(v) for k, v in dpenv._clip(true).items()},
            "t": float(self._physics.time_now),
            "diverged": bool(self._physics.diverged),
            "command": np.array(self._physics._holder.action, dtype=np.float64),
            # why the episode ended: "diverged", "surface", "seabed" (terminate_on) or None
            "termination": self._task.termination_reason,
        }
        if self.navigation:
            info["estimate"] = agent.estimate_info(self._physics._sim.loop)
        return info


def _renderer(model, height: int, width: int):
    """``mujoco.Renderer`` on a display-less GL context when there is no display.

    MuJoCo picks its GL backend from ``MUJOCO_GL`` when it is first imported (GLFW by default, which
    needs a display); ``uvdp_mj.envs.env`` sets ``MUJOCO_GL=egl`` without a display, but mujoco may have
    been imported before. Without a display the backends tried are ``MUJOCO_GL``'s, EGL, OSMesa."""
    import mujoco
    from mujoco.rendering.classic import gl_context

    chosen = getattr(gl_context, "_MUJOCO_GL", "")
    if "DISPLAY" in os.environ or chosen in ("egl", "osmesa"):
        candidates = [None]  # the backend mujoco chose
    else:
        candidates = [b for b in (os.environ.get("MUJOCO_GL", "").lower(), "egl", "osmesa")
                      if b in ("egl", "osmesa")]  # fmt: skip
        candidates = list(dict.fromkeys(candidates))
    errors = []
    for backend in candidates:
        saved = getattr(gl_context, "GLContext", None)
        try:
            if backend is not None:
                module = importlib.import_module(f"mujoco.{backend}")
                gl_context.GLContext = module.GLContext
            return mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:
            errors.append(f"{backend or chosen or 'glfw'}: {type(exc).__name__}: {exc}")
        finally:
            gl_context.GLContext = saved
    raise gym.error.DependencyNotInstalled(
        "render_mode='rgb_array' needs a display-less OpenGL (EGL or OSMesa; MUJOCO_GL): "
        + "; ".join(errors)
    )


def _vehicle_body(model) -> int:
    import mujoco

    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return int(model.jnt_bodyid[j])
    return 1


def register() -> None:
    """Register the environment ids (done on import; safe to call again)."""
    if "uvdp/StationKeeping-v0" not in gym.registry:
        gym.register(
            id="uvdp/StationKeeping-v0",
            entry_point="uvdp_mj.envs.gym:StationKeepingEnv",
            # gym.make_vec(id, num_envs=N): N environments on the compiled loop (uvdp_mj.envs.vector)
            vector_entry_point="uvdp_mj.envs.vector:StationKeepingVectorEnv",
            # the environment truncates its own episodes (episode_steps): no TimeLimit wrapper
            max_episode_steps=None,
        )


register()
