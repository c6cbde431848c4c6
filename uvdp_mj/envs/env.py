"""A dm_env environment over the same plant: ``uvdp_mj.envs.env.load(scenario_path, action=...)``.

dm_control style: a thin ``DPPhysics`` (dm_control ``mujoco.Physics`` whose ``step`` runs the
project's split step — exact added mass, damping, buoyancy, current, thrusters, dead-zones — instead
of a bare ``mj_step``) and a ``DPTask`` holding the scenario, its sensor noise and the reward. The
agent's action replaces the controller: a body wrench τ (6, N and N·m) with ``action="wrench"``, or
thrusts (n, N) with ``action="thrusts"``, held for one environment step. The action spec's bounds
are ``uvdp_mj.envs.agent.action_bounds``: ±the vehicle's capacity per DOF (the largest |τ_i| the
minimum-norm allocation delivers on DOF i alone within the thrust limits, the smaller sign; the
rule Gymnasium's normalisation and the vehicle-aware presets use too) or each thruster's
[min_thrust, max_thrust]. One environment step is one
control period: the scenario's ``sim.control_period`` unless ``control_period`` is given (a whole
number of physics steps; at the scenario's 1 ms an episode has duration/1 ms steps, so give e.g.
``control_period=0.1``). ``uvdp_mj.envs.gym`` is the Gymnasium interface on the same machinery.

Observation (``OBSERVATION``; each a float64 6-vector, bounds in ``observation_bounds()``, values
clipped to them), what a controller sees — *measured*, with the scenario's ``[plant.sensors]``
white noise (seeded; none when the scenario declares none):

* ``eta`` (m, rad): η = [x, y, z, φ, θ, ψ], NED position and ZYX Euler angles, ψ wrapped to
  (−π, π]; bounds ±1e4 m (the loop's divergence limit), ±π, ±π/2, ±π;
* ``eta_dot`` (m/s, rad/s): η̇ = J(η)ν; ±1e3 (the loop's velocity limit);
* ``nu`` (m/s, rad/s): ν = [u, v, w, p, q, r], body (FRD) velocity; ±1e3;
* ``y_ref`` (m, rad): the pre-filtered reference (eq. 6), angles wrapped; bounds as ``eta``;
* ``y_ref_dot`` (m/s, rad/s): its rate; ±1e3;
* ``error`` (m, rad): y_ref − η, angles wrapped; ±2e4 m, ±π.

Noise as in the loop: η and η̇ get independent Gaussian noise of ``position_std`` (m),
``attitude_std`` (deg → rad), ``velocity_std`` (m/s, and deg/s → rad/s on the Euler rates); ν is
the one consistent with the measured η̇, ν = J(η_meas)⁻¹ η̇_meas; ``error`` uses the measured η.
The true state is ``DPTask.true_state(physics)`` (same names; Gymnasium: ``info``).

Observation, noise, true state, reward and action bounds are ``uvdp_mj.envs.agent``'s, the one
implementation that the Gymnasium and vector environments call too.

Navigation: on a scenario with ``[navigation]`` the loop runs its sensors and observer as ``uvdp
run`` does (``uvdp_mj.envs.agent.NavStepper``: paused at each control step after the observer's
delivery), and with ``observe="estimate"`` (the default there) the observation is built from the
estimate — η̂, J(η̂)ν̂, ν̂ and y_ref − η̂, the controllers' observation — instead of the measured
truth (``observe="truth"``, the default without ``[navigation]``). Every dm_env episode draws the
scenario seed's sensor errors (the Gymnasium environment reseeds them with ``reset(seed)``).

Reward (``Reward``, computed from the *true* state): dm_control's ``rewards.tolerance`` on the
position-error norm (1 inside ``pos_band`` = 5 cm, smooth outside, 0.1 at ``pos_margin`` = 1 m
beyond) times the same on the attitude-error norm (1 inside 1°, 0.1 at 0.2 rad beyond), minus
``action_cost`` × the mean square of the normalised action (0 by default): r ∈ [−action_cost, 1].
An episode ends at the scenario's duration, or on a divergence (discount 0).
"""

from __future__ import annotations

import collections
import copy
import os
from pathlib import Path

import mujoco
import numpy as np

# headless by default: dm_control otherwise probes GLFW/X11 on import and warns without a display
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_env import specs  # noqa: E402

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.control.controller import Controller
from uvdp_mj.envs import agent
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation.state import LoopView

# one implementation of the observation, noise, reward and action scaling (uvdp_mj.envs.agent), shared
# with uvdp_mj.envs.gym and uvdp_mj.envs.vector; re-exported here (the dm_env interface's names)
OBSERVATION = agent.OBSERVATION
observation_bounds = agent.observation_bounds
Reward = agent.Reward
RewardFn = agent.RewardFn
action_bounds = agent.action_bounds
_BOUNDS = observation_bounds()


class _ActionHolder(Controller):
    """The 'controller' of the environment: returns the agent's last action."""

    name = "agent"
    Params = object

    def __init__(self, command: str, size: int):
        self.params = None
        self.command = command
        self.action = np.zeros(size)

    def reset(self, vehicle, rng, control_period):
        self.action[:] = 0.0

    def step(self, obs):
        return self.action


class DPPhysics(dm_mujoco.Physics):
    """dm_control Physics whose ``step`` is the project's split step (see uvdp_mj.simulation.loop)."""

    _sim: simmod.Simulation
    _pristine: L.LoopData
    _holder: _ActionHolder

    #: with [navigation]: steps one action at a time, paused at each control step after the
    #: observer's delivery (``uvdp_mj.envs.agent.NavStepper``); None without
    _nav: agent.NavStepper | None = None

    def attach(self, sim: simmod.Simulation, holder: _ActionHolder) -> None:
        self._sim = sim
        self._holder = holder
        self._pristine = copy.deepcopy(sim.loop)
        self._qpos0 = sim.data.qpos.copy()
        self._qvel0 = sim.data.qvel.copy()
        if LoopView(sim.loop).navigation:
            self._nav = agent.NavStepper(
                sim, self.model.ptr, self.data.ptr,
                lambda k_end: L.run_python(self.model.ptr, self.data.ptr, sim.loop, k_end,
                                           holder, []),
            )  # fmt: skip
            self._nav.restart(None)

    def restart(self, nav_seed: int | None = None) -> None:
        """Back to the scenario's initial state (loop arrays in place — the navigation block's
        are the loop's —, MuJoCo state). With [navigation]: the sensors' and the observer's
        draws of ``nav_seed`` (``uvdp_mj.envs.agent.navigation_rng``; None: the scenario's seed) and
        the first half of step 0 (the observer's first estimate is the first observation)."""
        Ld = self._sim.loop
        for name, value in vars(self._pristine).items():
            cur = getattr(Ld, name)
            if isinstance(cur, np.ndarray):
                if cur.flags.writeable:  # the read-only ones the loop never writes
                    np.copyto(cur, value)
            else:
                setattr(Ld, name, copy.deepcopy(value))
        self._holder.action[:] = 0.0
        with self.reset_context():
            self.data.qpos[:] = self._qpos0
            self.data.qvel[:] = self._qvel0
        if self._nav is not None:
            self._nav.restart(nav_seed)

    def step(self, nstep: int = 1) -> None:
        if self._nav is not None:
            self._nav.advance(self._holder.action, nstep)
            return
        Ld = self._sim.loop
        k_end = min(LoopView(Ld).k + nstep, self._sim.n_steps)
        L.run_python(self.model.ptr, self.data.ptr, Ld, k_end, self._holder, [])

    def pose(self):
        """(η, ν, η̇) of the current MuJoCo state (ψ continuous, as in the loop)."""
        return LoopView(self._sim.loop).pose(self.data.qpos, self.data.qvel)

    @property
    def time_now(self) -> float:
        """Simulated time of the loop (s)."""
        return LoopView(self._sim.loop).k * self._sim.scenario.sim.timestep

    @property
    def diverged(self) -> bool:
        return not LoopView(self._sim.loop).ok


def _clip(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each observation clipped to its bounds (``uvdp_mj.envs.agent.clip_rows``)."""
    return _named(agent.clip_rows(agent.as_row(obs)))


def _named(row: np.ndarray) -> dict[str, np.ndarray]:
    return collections.OrderedDict((k, v.copy()) for k, v in agent.as_dict(row).items())


class DPTask(base.Task):
    """Station keeping / tracking of the scenario's reference with the agent's command."""

    def __init__(
        self,
        scenario,
        action: str,
        n_thrusters: int,
        random=None,
        reward: RewardFn | None = None,
        observe: str | None = None,
        terminate_on=(),
    ):
        super().__init__(random=random)
        self.scenario = scenario
        #: the bounds an episode ends on (``uvdp_mj.envs.agent.TERMINATE_ON``) and why the last
        #: one ended: "diverged", "surface", "seabed" or None (not terminated)
        self.terminate_on = agent.terminate_on(scenario, terminate_on)
        self.termination_reason: str | None = None
        self._counts = (0.0, 0.0)
        #: "estimate" (the [navigation] observer's η̂, ν̂) or "truth" (the measured true state)
        self.observe = agent.observe_mode(scenario, observe)
        self.action_kind = action
        self.n_thrusters = n_thrusters
        self.reward = reward if reward is not None else Reward()
        #: the sensor noise's generator (uvdp_mj.envs.gym replaces it with its seeded ``np_random``)
        self.noise_rng = np.random.default_rng(scenario.scenario.seed)
        self.noise_std = agent.noise_std(scenario.plant.sensors)
        #: (low, high) of the physical action (``uvdp_mj.envs.agent.action_bounds``; set by make_parts)
        self.action_bounds: tuple[np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0))

    def initialize_episode(self, physics: DPPhysics) -> None:
        physics.restart()
        self.termination_reason = None

    def before_step(self, action, physics: DPPhysics) -> None:
        physics._holder.action[:] = action
        self._counts = agent.bound_counts(physics._sim.loop)

    def check_termination(self, physics: DPPhysics) -> str | None:
        """After an action: "diverged", the bound of ``terminate_on`` the hull reached during
        it (``uvdp_mj.envs.agent.bound_reached``), or None; kept in ``termination_reason``."""
        if physics.diverged:
            self.termination_reason = "diverged"
        else:
            self.termination_reason = agent.bound_reached(
                physics._sim.loop, self.terminate_on, self._counts
            )
        return self.termination_reason

    def action_spec(self, physics: DPPhysics):
        """The physical action's bounds: ``uvdp_mj.envs.agent.action_bounds`` (the capacity rule that
        Gymnasium's normalisation uses too)."""
        lo, hi = self.action_bounds
        name = "thrusts" if self.action_kind == "thrusts" else "wrench"
        return specs.BoundedArray(lo.shape, float, lo, hi, name=name)

    def observation_spec(self, physics: DPPhysics):
        """Named, bounded 6-vectors (units in ``OBSERVATION`` and the module docstring)."""
        return collections.OrderedDict(
            (k, specs.BoundedArray((6,), np.float64, lo, hi, name=k))
            for k, (lo, hi) in _BOUNDS.items()
        )

    def true_row(self, physics: DPPhysics) -> np.ndarray:
        """The true state as a flat (36) row, unclipped (``uvdp_mj.envs.agent.true_state_row``)."""
        Ld = physics._sim.loop
        out = np.zeros(36)
        agent.true_state_row(physics.data.qpos, physics.data.qvel, Ld.I, Ld.F, Ld.V6,
                             np.zeros((3, 3)), out)  # fmt: skip
        return out

    def true_state(self, physics: DPPhysics) -> dict[str, np.ndarray]:
        """The observation's quantities without sensor noise."""
        return _named(self.true_row(physics))

    def measure(self, true: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The measured observation: the scenario's sensor noise on η and η̇ (module docstring)."""
        noise = agent.draw_noise(self.noise_std, self.noise_rng)
        return _named(agent.measure_rows(agent.as_row(true)[None], [noise])[0])

    def normalised(self, action: np.ndarray) -> np.ndarray:
        """A physical action (N, N·m) as a fraction of its bound (``uvdp_mj.envs.agent.normalise``)."""
        return agent.normalise(action, self.action_bounds)

    def estimate(self, physics: DPPhysics) -> dict[str, np.ndarray]:
        """The observation from the observer's estimate of the last control step
        (``uvdp_mj.envs.agent.estimate_row``; a scenario with [navigation])."""
        return _named(agent.estimate_row(physics._sim.loop.V6))

    def get_observation(self, physics: DPPhysics):
        if self.observe == "estimate":
            return self.estimate(physics)
        return self.measure(self.true_state(physics))

    def get_reward(self, physics: DPPhysics) -> float:
        true = agent.clip_rows(self.true_row(physics))
        a = self.normalised(physics._holder.action)
        return float(agent.rewards(self.reward, true[None], a[None])[0])

    def get_termination(self, physics: DPPhysics):
        if self.check_termination(physics) is not None:
            return 0.0
        return None


def action_scale(vehicle, action: str) -> tuple[np.ndarray, np.ndarray]:
    """(negative-side, positive-side) magnitudes that a normalised action ±1 maps to: the
    bounds of ``uvdp_mj.envs.agent.action_bounds`` as magnitudes (−low, high)."""
    lo, hi = agent.action_bounds(vehicle, action)
    return -lo, hi


def scenario_file(scenario) -> Path:
    """A scenario argument as ``uvdp run`` takes it: a path, or — when no such file exists — the
    name of a shipped example (``bluerov2_standard/station_keeping_pid.toml``, ``paper_case``;
    ``uvdp_mj.core.data.resolve_scenario``)."""
    from uvdp_mj.core.data import resolve_scenario

    return Path(resolve_scenario(str(scenario)))


#: overrides every environment adds: the environments never check ``[expect]`` (an agent is not
#: the scenario's controller), so an episode length that replaces scenario.duration must not warn
#: that the file's [expect] limits were written for another duration
NO_EXPECT = {"expect": {}}


def with_overrides(overrides, extra: dict) -> dict:
    """``overrides`` (a ``--set`` list or a dict, as ``load_scenario`` takes) with ``extra`` added."""
    from uvdp_mj.config.scenario import _split_override

    out: dict = {}
    if isinstance(overrides, dict):
        out.update(overrides)
    else:
        for item in overrides or []:
            key, value = _split_override(item)
            out[key] = value
    out.update(extra)
    return out


def make_parts(
    scenario_path,
    action: str = "wrench",
    overrides=None,
    reward: RewardFn | None = None,
    observe: str | None = None,
    terminate_on=(),
) -> tuple[DPPhysics, DPTask]:
    """The Physics and Task of an environment (``load`` and ``uvdp_mj.envs.gym`` wrap them)."""
    if action not in ("wrench", "thrusts"):
        raise ValueError("action must be 'wrench' or 'thrusts'")
    scn = load_scenario(scenario_file(scenario_path), with_overrides(overrides, NO_EXPECT))
    agent.observe_mode(scn, observe)  # a bad keyword before the build
    agent.terminate_on(scn, terminate_on)
    holder = _ActionHolder(action, 6)
    sim = simmod.build(scn, controller=holder)
    n = sim.vehicle.n_thrusters
    if action == "thrusts":
        holder.action = np.zeros(n)
    physics = DPPhysics.from_model(dm_mujoco.wrapper.MjModel(sim.model))
    # the Physics must step the Simulation's own model/data, from the scenario's initial state
    physics.data.qpos[:] = sim.data.qpos
    physics.data.qvel[:] = sim.data.qvel
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    sim.model, sim.data = physics.model.ptr, physics.data.ptr
    physics.attach(sim, holder)
    task = DPTask(scn, action, n, random=scn.scenario.seed, reward=reward, observe=observe,
                  terminate_on=terminate_on)  # fmt: skip
    task.action_bounds = agent.action_bounds(sim.vehicle, action)
    return physics, task


def load(
    scenario_path,
    action: str = "wrench",
    overrides=None,
    *,
    control_period: float | None = None,
    reward: RewardFn | None = None,
    observe: str | None = None,
    terminate_on=(),
) -> control.Environment:
    """A dm_env environment for the scenario; ``action`` is "wrench" (6) or "thrusts" (n).

    control_period (s): one environment step (default the scenario's ``sim.control_period``);
    reward: a ``Reward`` (default ``Reward()``) or a callable (true state, normalised action);
    observe: ``"estimate"`` (the [navigation] observer's estimate; the default with a
    [navigation] block) or ``"truth"`` (the measured true state; the default without);
    terminate_on: any of ``("surface", "seabed")`` (default none): the episode also ends (discount
    0) when the hull breaks the surface z = 0 or touches the seabed during a step, and
    ``env.task.termination_reason`` says which ("diverged", "surface", "seabed"; None).
    """
    sets = overrides
    if control_period is not None:
        sets = with_overrides(overrides, {"sim.control_period": float(control_period)})
    physics, task = make_parts(scenario_path, action, sets, reward, observe, terminate_on)
    scn = task.scenario
    return control.Environment(
        physics,
        task,
        time_limit=scn.scenario.duration,
        control_timestep=scn.sim.control_period,  # dm_control checks it is a whole multiple
    )
