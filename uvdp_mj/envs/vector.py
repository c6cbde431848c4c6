"""N station-keeping environments stepped together in one process (``gymnasium.vector``).

``StationKeepingVectorEnv(scenario, num_envs, …)`` — or, with ``import uvdp_mj.envs.gym``,
``gym.make_vec("uvdp/StationKeeping-v0", num_envs=N)`` (the id's ``vector_entry_point``) — is
``num_envs`` copies of ``uvdp_mj.envs.gym.StationKeepingEnv`` whose ``step`` runs each copy's action
through the **compiled closed loop** (``uvdp_mj.simulation.loop.run_compiled``: one numba call of
``steps_per_action`` physics steps per environment, MuJoCo through its C API), not through the
single environment's Python split step. The chunks of the N environments run in a thread pool
(``threads``): the compiled chunk releases the GIL, so they overlap on several cores.

Same spaces, units, reward and noise as the single environment — the same code: the true state,
the measurement, the reward and the action mapping are ``uvdp_mj.envs.agent``'s, called on the batch
(docs/VECTOR.md; a policy trained on one runs on the other): ``single_action_space`` Box(−1, 1, (6,)) for ``action="wrench"`` (each DOF
scaled by the vehicle's capacity, ``uvdp_mj.envs.agent.action_bounds``) or (n,) for ``"thrusts"``;
``single_observation_space`` the Dict of ``uvdp_mj.envs.env.OBSERVATION`` (or Box(36) with
``flatten=True``), measured with the scenario's ``[plant.sensors]`` noise drawn from each
environment's own seeded generator; ``info["true"]`` the true state; reward ``uvdp_mj.envs.env.Reward``
or any callable (true state, normalised action) → float. Environment i reset with ``seed=s`` is the
single environment reset with ``seed=s + i`` (Gymnasium's ``SyncVectorEnv`` rule): same noise, same
trajectory (to rounding, tests/test_vector.py).

A scenario with ``[navigation]``: the sensors and the observer run in each environment's loop,
the agent observes the estimate (``observe="estimate"``, the default there) or the measured truth
(``observe="truth"``), ``info["estimate"]`` batches η̂, ν̂, σ and NEES, environment i reset with
seed s draws the sensor errors of ``uvdp run`` at ``scenario.seed = s + i`` — as the single
environment (``uvdp_mj.envs.gym``: **Navigation**); each action is then the compiled chunk between two
control steps plus the two half steps around the pause in Python (``uvdp_mj.envs.agent.NavStepper``).

How an action is held on the compiled loop: each environment's Simulation is built with
``uvdp_mj.controllers.action_hold.ActionHold``, whose plug-in kernel copies its ``params`` (the physical
command, written by ``step``) into the loop's command on each control step. Recording is off
(``sim.build(..., record="none")``: no record rows): memory per environment is flat in the episode
length. Autoreset: Gymnasium ≥ 1.0 ``AutoresetMode`` (NEXT_STEP by default, SAME_STEP, DISABLED).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.controllers.action_hold import ActionHold, action_hold_kernel
from uvdp_mj.controllers.kernels import plugin_cfunc
from uvdp_mj.envs import agent
from uvdp_mj.envs import env as dpenv
from uvdp_mj.envs.gym import ACTION_PERIOD, DEFAULT_SCENARIO, EPISODE_STEPS, OBS_KEYS
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation.state import ST_NUMERICAL, LoopView, set_kernel_address, set_status

_NUMERICAL = (np.linalg.LinAlgError, ZeroDivisionError, FloatingPointError)


class _Unit:
    """One environment of the vector: its Simulation on the compiled loop and its generator
    (the sensor noise), with ``DPPhysics``' ``pose``, ``diverged`` and ``time_now``."""

    def __init__(self, scn, action: str):
        holder = ActionHold(action)
        # no record (sim.build record="none"): memory flat in the episode length
        sim = simmod.build(scn, controller=holder, record="none")
        sim.kernel_cfunc = plugin_cfunc(action_hold_kernel)
        set_kernel_address(sim.loop, sim.kernel_cfunc.address)
        self._sim = sim
        self.model, self.data, self.loop = sim.model, sim.data, sim.loop
        self.n_steps = sim.n_steps
        self.repeat = sim.ctrl_every
        # the loop's arrays are reset in place (the compiled call keeps the same arrays); the
        # read-only ones (numba types them read-only: the loop never writes them) need no reset
        self._pristine = {
            k: np.array(v, copy=True) for k, v in vars(sim.loop).items() if v.flags.writeable
        }
        self._qpos0 = sim.data.qpos.copy()
        self._qvel0 = sim.data.qvel.copy()
        self.np_random: np.random.Generator | None = None
        self.np_random_seed: int | None = None
        self.steps = 0
        self.numerical_error = ""
        self.scratch = np.zeros((3, 3))  # R for agent.true_state_row
        L.prepare_compiled(self.model, self.data, self.loop)
        #: with [navigation]: the compiled chunks between control steps, paused after each
        #: one's delivery (``uvdp_mj.envs.agent.NavStepper``); None without
        self.nav: agent.NavStepper | None = None
        if LoopView(self.loop).navigation:
            self.nav = agent.NavStepper(
                sim, self.model, self.data,
                lambda k_end: L.run_compiled(self.model, self.data, self.loop, k_end),
            )  # fmt: skip

    # -- as uvdp_mj.envs.env.DPPhysics ---------------------------------------------------------------
    def pose(self):
        return LoopView(self.loop).pose(self.data.qpos, self.data.qvel)

    @property
    def diverged(self) -> bool:
        return not LoopView(self.loop).ok

    @property
    def time_now(self) -> float:
        return LoopView(self.loop).k * self._sim.scenario.sim.timestep

    # -- episode ---------------------------------------------------------------------------------
    def reset(self, seed: int | None) -> None:
        if seed is not None or self.np_random is None:
            self.np_random, self.np_random_seed = seeding.np_random(seed)
        for name, value in self._pristine.items():
            getattr(self.loop, name)[...] = value
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = self._qpos0
        self.data.qvel[:] = self._qvel0
        mujoco.mj_forward(self.model, self.data)
        self.steps = 0
        self.numerical_error = ""
        if self.nav is not None:  # seed s: uvdp run's navigation draws at scenario.seed = s
            self.nav.restart(seed if seed is not None else int(self.np_random.integers(2**63)))

    def advance(self) -> None:
        """One action: ``repeat`` physics steps of the compiled loop (GIL released inside)."""
        Ld = self.loop
        if self.nav is not None:
            self.nav.advance(Ld.cparams, self.repeat)
            self.numerical_error = self.nav.numerical_error
            self.steps += 1
            return
        k_end = min(LoopView(Ld).k + self.repeat, self.n_steps)
        try:
            L.run_compiled(self.model, self.data, Ld, k_end)
        except _NUMERICAL as exc:  # as sim.execute: a numerical breakdown is a divergence
            set_status(Ld, ST_NUMERICAL)
            self.numerical_error = f"{type(exc).__name__}: {exc}"
        self.steps += 1


class StationKeepingVectorEnv(VectorEnv):
    """``num_envs`` station-keeping environments on the compiled loop (module docstring).

    scenario, action, action_period, episode_steps, reward, flatten, overrides: as
    ``uvdp_mj.envs.gym.StationKeepingEnv`` (the same scenario for every environment); threads: worker
    threads that step the environments' compiled chunks (default ``min(num_envs, CPUs)``; 1: in the
    calling thread, no pool — the results are bit-identical either way); autoreset_mode: a
    ``gymnasium.vector.AutoresetMode``, its value or name ("NextStep" or "next_step", …).
    """

    def __init__(
        self,
        scenario: str | Path | None = None,
        num_envs: int = 1,
        *,
        action: str = "wrench",
        action_period: float = ACTION_PERIOD,
        episode_steps: int = EPISODE_STEPS,
        reward: agent.RewardFn | None = None,
        flatten: bool = False,
        overrides: list[str] | dict[str, Any] | None = None,
        observe: str | None = None,
        terminate_on=(),
        threads: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
    ):
        if num_envs < 1:
            raise ValueError("num_envs must be >= 1")
        if episode_steps < 1:
            raise ValueError("episode_steps must be >= 1")
        if action not in ("wrench", "thrusts"):
            raise ValueError("action must be 'wrench' or 'thrusts'")
        self.num_envs = int(num_envs)
        # a path or a shipped example's name, as `uvdp run` takes it
        self.scenario_path = (
            dpenv.scenario_file(scenario) if scenario is not None else DEFAULT_SCENARIO
        )
        self.action_kind = action
        self.action_period = float(action_period)
        self.episode_steps = int(episode_steps)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {"autoreset_mode": self.autoreset_mode, "render_modes": []}
        self.render_mode = None
        sets = dpenv.with_overrides(
            overrides,
            {
                "sim.control_period": self.action_period,
                "scenario.duration": self.action_period * self.episode_steps,
                "output.compare": {},
                "output.rerun": False,
                "output.plots": False,
                **dpenv.NO_EXPECT,
            },
        )
        scn = load_scenario(self.scenario_path, sets)
        self.scenario = scn
        #: "estimate" or "truth" (as ``uvdp_mj.envs.gym.StationKeepingEnv``)
        self.observe = agent.observe_mode(scn, observe)
        self.navigation = agent.has_navigation(scn)
        #: the bounds an episode ends on (as ``uvdp_mj.envs.gym.StationKeepingEnv``)
        self.terminate_on = agent.terminate_on(scn, terminate_on)
        self._reasons = np.full(self.num_envs, None, dtype=object)
        self.units = [_Unit(scn, action) for _ in range(self.num_envs)]
        u0 = self.units[0]
        self.steps_per_action = u0.repeat
        self.action_bounds = agent.action_bounds(u0._sim.vehicle, action)
        self.reward_fn = reward if reward is not None else agent.Reward()
        n = 6 if action == "wrench" else u0._sim.vehicle.n_thrusters
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float64)
        bounds = dpenv.observation_bounds()
        self.flatten = flatten
        if flatten:
            lo = np.concatenate([bounds[k][0] for k in OBS_KEYS])
            hi = np.concatenate([bounds[k][1] for k in OBS_KEYS])
            self.single_observation_space = spaces.Box(lo, hi, dtype=np.float64)
        else:
            self.single_observation_space = spaces.Dict(
                {k: spaces.Box(lo, hi, dtype=np.float64) for k, (lo, hi) in bounds.items()}
            )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        if threads is None:
            threads = min(self.num_envs, len(os.sched_getaffinity(0)))
        self.threads = max(1, min(int(threads), self.num_envs))
        # contiguous groups of environments, one task per thread per step
        self._groups = [list(g) for g in np.array_split(np.arange(self.num_envs), self.threads)]
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        self._commands = np.zeros((self.num_envs, n))
        self._autoreset = np.zeros(self.num_envs, bool)
        # the true state and the measured observation of every environment, (N, 36) in the order
        # of OBS_KEYS (the flat observation), with a (N, 6) view per name
        self._T = np.zeros((self.num_envs, 36))
        self._O = np.zeros((self.num_envs, 36))
        self._true = {k: self._T[:, 6 * j : 6 * j + 6] for j, k in enumerate(OBS_KEYS)}
        self._obs = {k: self._O[:, 6 * j : 6 * j + 6] for j, k in enumerate(OBS_KEYS)}
        self._noise_std = agent.noise_std(scn.plant.sensors)

    # -- Gymnasium vector API ----------------------------------------------------------------------
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        """Reset every environment (or those of ``options["reset_mask"]``); ``seed``: None, an int
        s (environment i gets s + i) or one seed per environment. Other options are ignored."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            super().reset(seed=int(seed))  # the vector's own np_random (action_space sampling)
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: one per environment ({self.num_envs}), got {len(seeds)}")
        mask = np.ones(self.num_envs, bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError("options['reset_mask']: a bool array of num_envs, one True")
        idx = np.flatnonzero(mask)
        for i in idx:
            self.units[i].reset(seeds[i])
            self._commands[i] = 0.0
            self._reasons[i] = None
        self._autoreset[mask] = False
        self._update_true(idx)
        self._measure(idx)  # the others keep their last observation
        return self._observation(), self._infos(self._clipped_true(), mask)

    def step(self, actions):
        a = np.clip(np.asarray(actions, dtype=np.float64).reshape(self.action_space.shape), -1, 1)
        command = agent.to_command(a, self.action_bounds)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._autoreset.any():
            raise RuntimeError(
                "autoreset_mode DISABLED: reset the finished environments first "
                "(reset(options={'reset_mask': …}))"
            )
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            resetting = self._autoreset.copy()
        else:
            resetting = np.zeros(self.num_envs, bool)
        stepping = ~resetting
        for i in np.flatnonzero(stepping):
            self.units[i].loop.cparams[:] = command[i]
            self._commands[i] = command[i]
        for i in np.flatnonzero(resetting):
            self.units[i].reset(None)
            self._commands[i] = 0.0
            self._reasons[i] = None
        counts = [agent.bound_counts(u.loop) for u in self.units]
        self._run(stepping)

        every = np.arange(self.num_envs)
        self._update_true(every)
        true = self._clipped_true()
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, bool)
        truncated = np.zeros(self.num_envs, bool)
        idx = np.flatnonzero(stepping)
        if idx.size:  # the single environment's reward (uvdp_mj.envs.agent.rewards), on the batch
            rewards[idx] = agent.rewards(self.reward_fn, agent.clip_rows(self._T[idx]), a[idx])
        for i in idx:
            u = self.units[i]
            reason = "diverged" if u.diverged else None
            if reason is None:
                reason = agent.bound_reached(u.loop, self.terminate_on, counts[i])
            self._reasons[i] = reason
            terminated[i] = reason is not None
            truncated[i] = (not terminated[i]) and u.steps >= self.episode_steps
        self._measure(every)
        done = terminated | truncated
        final = {}
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            idx = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info: dict[str, Any] = {}
            for i in idx:
                final_obs[i] = self._observation_of(i)
                final_info = self._add_info(final_info, self._info_of(i, true), i)
                self.units[i].reset(None)
                self._commands[i] = 0.0
                self._reasons[i] = None
            self._update_true(idx)
            self._measure(idx)
            true = self._clipped_true()
            final = {"final_obs": final_obs, "_final_obs": done.copy(),
                     "final_info": final_info, "_final_info": done.copy()}  # fmt: skip
        self._autoreset = done.copy()
        infos = self._infos(true, np.ones(self.num_envs, bool))
        infos.update(final)
        return self._observation(), rewards, terminated, truncated, infos

    @property
    def action_scale(self) -> tuple[np.ndarray, np.ndarray]:
        """(negative-side, positive-side) magnitudes that −1 and +1 map to: (−low, high)."""
        lo, hi = self.action_bounds
        return -lo, hi.copy()

    def measurements(self, i: int = 0):
        """Environment i's navigation samples of its episode so far (one
        ``uvdp_mj.navigation.sensors.Measurements`` per sensor); None without [navigation]."""
        nav = self.units[i].nav
        return nav.tables() if nav is not None else None

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # -- helpers -----------------------------------------------------------------------------------
    def _run(self, stepping: np.ndarray) -> None:
        """Advance the environments of ``stepping`` by one action (in the pool if any)."""
        units = self.units

        def work(group):
            for i in group:
                if stepping[i]:
                    units[i].advance()

        if self._pool is None:
            work(range(self.num_envs))
            return
        for f in [self._pool.submit(work, g) for g in self._groups]:
            f.result()

    def _update_true(self, idx) -> None:
        """The true state of the environments ``idx`` into ``self._T`` (unclipped):
        ``uvdp_mj.envs.agent.true_state_row``, as the single environment."""
        for i in idx:
            u = self.units[i]
            Ld = u.loop
            agent.true_state_row(u.data.qpos, u.data.qvel, Ld.I, Ld.F, Ld.V6, u.scratch, self._T[i])

    def _measure(self, idx) -> None:
        """The measured observation of the environments ``idx`` into ``self._O``:
        ``uvdp_mj.envs.agent.measure_rows``, each environment's noise drawn from its own generator
        (``agent.draw_noise``: nothing drawn when the scenario has no noise)."""
        idx = np.asarray(idx, dtype=np.intp)
        if idx.size == 0:
            return
        if self.observe == "estimate":  # the observer's estimate of the paused control step
            for i in idx:
                self._O[i] = agent.estimate_row(self.units[i].loop.V6)
            return
        noise = [agent.draw_noise(self._noise_std, self.units[i].np_random) for i in idx]
        self._O[idx] = agent.measure_rows(self._T[idx], noise)

    def _clipped_true(self) -> dict[str, np.ndarray]:
        return agent.as_dict(agent.clip_rows(self._T))

    def _observation(self):
        if self.flatten:
            return self._O.copy()
        return {k: v.copy() for k, v in self._obs.items()}

    def _observation_of(self, i: int):
        if self.flatten:
            return self._O[i].copy()
        return {k: v[i].copy() for k, v in self._obs.items()}

    def _info_of(self, i: int, true: dict[str, np.ndarray]) -> dict[str, Any]:
        u = self.units[i]
        info = {
            "true": {k: true[k][i].copy() for k in OBS_KEYS},
            "t": float(u.time_now),
            "diverged": bool(u.diverged),
            "command": self._commands[i].copy(),
            "termination": self._reasons[i],
        }
        if self.navigation:
            info["estimate"] = agent.estimate_info(u.loop)
        return info

    def _infos(self, true: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, Any]:
        """Batched info (Gymnasium's layout: each key with its ``_key`` mask)."""
        m = np.asarray(mask, bool)
        info_true: dict[str, Any] = {k: true[k].copy() for k in OBS_KEYS}
        info_true.update({f"_{k}": m.copy() for k in OBS_KEYS})
        extra: dict[str, Any] = {}
        if self.navigation:
            each = [agent.estimate_info(u.loop) for u in self.units]
            est: dict[str, Any] = {k: np.array([e[k] for e in each]) for k in each[0]}
            est.update({f"_{k}": m.copy() for k in each[0]})
            extra = {"estimate": est, "_estimate": m.copy()}
        return {
            "true": info_true,
            "_true": m.copy(),
            "t": np.array([u.time_now for u in self.units]),
            "_t": m.copy(),
            "diverged": np.array([u.diverged for u in self.units]),
            "_diverged": m.copy(),
            "command": self._commands.copy(),
            "_command": m.copy(),
            # why each episode ended ("diverged", "surface", "seabed"; None: it runs)
            "termination": self._reasons.copy(),
            "_termination": m.copy(),
        } | extra


def _autoreset_mode(mode) -> AutoresetMode:
    """An ``AutoresetMode``, its value ("NextStep") or its name in any case ("next_step")."""
    if isinstance(mode, AutoresetMode):
        return mode
    key = str(mode).replace("_", "").replace("-", "").lower()
    for m in AutoresetMode:
        if key in (m.value.lower(), m.name.replace("_", "").lower()):
            return m
    raise ValueError(
        f"autoreset_mode: one of {', '.join(m.value for m in AutoresetMode)} (got {mode!r})"
    )


def make_vec(num_envs: int = 1, **kwargs) -> StationKeepingVectorEnv:
    """``gym.make_vec("uvdp/StationKeeping-v0", num_envs, vectorization_mode="vector_entry_point",
    **kwargs)``'s creator (the id's ``vector_entry_point``)."""
    return StationKeepingVectorEnv(num_envs=num_envs, **kwargs)


__all__ = ["StationKeepingVectorEnv", "make_vec"]
