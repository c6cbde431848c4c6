"""A dm_env environment over the same plant: ``uvdp_mj.env.load(scenario_path, action=...)``.

dm_control style: a thin ``DPPhysics`` (dm_control ``mujoco.Physics`` whose ``step`` runs the
project's split step — exact added mass, damping, buoyancy, current, thrusters, dead-zones — instead
of a bare ``mj_step``) and a ``DPTask`` holding the scenario and its RNG. The agent's action replaces
the controller: a body wrench τ (6, N and N·m) with ``action="wrench"``, or thrusts (n, N) with
``action="thrusts"``. One environment step is one control period of the scenario
(``sim.control_period``, a whole number of physics steps).

Observation: eta, eta_dot, nu (true state), y_ref, y_ref_dot, error (y_ref − η, angles wrapped).
Reward: dm_control ``rewards.tolerance`` on the position error (1 inside 5 cm, smooth outside) times
the same on the attitude error (inside 1°).
"""

from __future__ import annotations

import collections
import copy
import os

import mujoco
import numpy as np

# headless by default: dm_control otherwise probes GLFW/X11 on import and warns without a display
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_control.utils import rewards  # noqa: E402
from dm_env import specs  # noqa: E402

from uvdp_mj import loop as L
from uvdp_mj import sim as simmod
from uvdp_mj.controller import Controller
from uvdp_mj.kinematics import wrap_angle
from uvdp_mj.plant import body_state
from uvdp_mj.scenario import load_scenario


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
    """dm_control Physics whose ``step`` is the project's split step (see uvdp_mj.loop)."""

    _sim: simmod.Simulation
    _pristine: L.LoopData
    _holder: _ActionHolder

    def attach(self, sim: simmod.Simulation, holder: _ActionHolder) -> None:
        self._sim = sim
        self._holder = holder
        self._pristine = copy.deepcopy(sim.loop)
        self._qpos0 = sim.data.qpos.copy()
        self._qvel0 = sim.data.qvel.copy()

    def restart(self) -> None:
        """Back to the scenario's initial state (loop arrays, MuJoCo state)."""
        fresh = copy.deepcopy(self._pristine)
        for name in vars(fresh):
            setattr(self._sim.loop, name, getattr(fresh, name))
        with self.reset_context():
            self.data.qpos[:] = self._qpos0
            self.data.qvel[:] = self._qvel0

    def step(self, nstep: int = 1) -> None:
        Ld = self._sim.loop
        k_end = min(int(Ld.I[L.I_K]) + nstep, self._sim.n_steps)
        L.run_python(self.model.ptr, self.data.ptr, Ld, k_end, self._holder, [])

    def pose(self):
        """(η, ν, η̇) of the current MuJoCo state."""
        Ld = self._sim.loop
        eta, nu, eta_dot, R = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros((3, 3))
        body_state(self.data.qpos, self.data.qvel, Ld.I[L.I_QPOS], Ld.I[L.I_QVEL],
                   Ld.F[L.F_PSI_PREV], R, eta, nu, eta_dot)  # fmt: skip
        return eta, nu, eta_dot

    @property
    def diverged(self) -> bool:
        return int(self._sim.loop.I[L.I_STATUS]) != L.ST_OK


class DPTask(base.Task):
    """Station keeping / tracking of the scenario's reference with the agent's command."""

    def __init__(self, scenario, action: str, n_thrusters: int, random=None):
        super().__init__(random=random)
        self.scenario = scenario
        self.action_kind = action
        self.n_thrusters = n_thrusters

    def initialize_episode(self, physics: DPPhysics) -> None:
        physics.restart()

    def before_step(self, action, physics: DPPhysics) -> None:
        physics._holder.action[:] = action

    def action_spec(self, physics: DPPhysics):
        veh = physics._sim.vehicle
        if self.action_kind == "thrusts":
            lo = np.array([t.min_thrust for t in veh.thrusters])
            hi = np.array([t.max_thrust for t in veh.thrusters])
            return specs.BoundedArray((veh.n_thrusters,), float, lo, hi, name="thrusts")
        # the largest wrench the thrusters can make along each axis alone
        reach = np.abs(veh.tam) @ np.array([t.max_thrust for t in veh.thrusters])
        return specs.BoundedArray((6,), float, -reach, reach, name="wrench")

    def get_observation(self, physics: DPPhysics):
        eta, nu, eta_dot = physics.pose()
        Ld = physics._sim.loop
        ref = Ld.V6[L.V_REF].copy()
        err = ref - eta
        for i in range(3, 6):
            err[i] = wrap_angle(err[i])
        obs = collections.OrderedDict()
        obs["eta"] = eta
        obs["eta_dot"] = eta_dot
        obs["nu"] = nu
        obs["y_ref"] = ref
        obs["y_ref_dot"] = Ld.V6[L.V_REF_DOT].copy()
        obs["error"] = err
        return obs

    def get_reward(self, physics: DPPhysics) -> float:
        err = self.get_observation(physics)["error"]
        pos = rewards.tolerance(np.linalg.norm(err[:3]), bounds=(0, 0.05), margin=1.0)
        att = rewards.tolerance(np.linalg.norm(err[3:]), bounds=(0, np.radians(1)), margin=0.2)
        return float(pos * att)

    def get_termination(self, physics: DPPhysics):
        if physics.diverged:
            return 0.0
        return None


def load(scenario_path, action: str = "wrench", overrides=None) -> control.Environment:
    """A dm_env environment for the scenario; ``action`` is "wrench" (6) or "thrusts" (n)."""
    if action not in ("wrench", "thrusts"):
        raise ValueError("action must be 'wrench' or 'thrusts'")
    scn = load_scenario(scenario_path, overrides)
    probe = simmod.build(scn, controller=_ActionHolder("wrench", 6))
    n = probe.vehicle.n_thrusters
    holder = _ActionHolder(action, 6 if action == "wrench" else n)
    sim = simmod.build(scn, controller=holder)
    physics = DPPhysics.from_model(dm_mujoco.wrapper.MjModel(sim.model))
    # the Physics must step the Simulation's own model/data, from the scenario's initial state
    physics.data.qpos[:] = sim.data.qpos
    physics.data.qvel[:] = sim.data.qvel
    mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
    sim.model, sim.data = physics.model.ptr, physics.data.ptr
    physics.attach(sim, holder)
    task = DPTask(scn, action, n, random=scn.scenario.seed)
    return control.Environment(
        physics,
        task,
        time_limit=scn.scenario.duration,
        control_timestep=scn.sim.control_period,  # dm_control checks it is a whole multiple
    )
