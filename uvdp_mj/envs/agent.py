"""What an agent sees, does and earns — one implementation for every environment.

The dm_env environment (``uvdp_mj.envs.env``), the Gymnasium environment (``uvdp_mj.envs.gym``) and the
vector environment (``uvdp_mj.envs.vector``) all call these functions; none keeps its own copy (the
three copies of before were held equal only by comparison tests — which is how a swapped action
mapping on asymmetric thrust limits passed them all).

* **Observation** (``OBSERVATION``, ``observation_bounds``): six named float64 6-vectors, in the
  order of the flat observation (``OBS_KEYS``); a batch is an (N, 36) array.
* **True state** (``true_state_row``): η, η̇, ν, y_ref, ẏ_ref and error = y_ref − η of a loop's
  MuJoCo state (compiled: the same ``body_state`` and ``wrap_angle`` as the loop).
* **Measurement** (``noise_std``, ``draw_noise``, ``measure_rows``): the scenario's
  ``[plant.sensors]`` white noise on η and η̇ (one 12-row draw per observation from the
  environment's generator, none when the scenario declares none), ν = J(η_meas)⁻¹ η̇_meas, the
  error from the measured η, angles wrapped, every value clipped to its bounds.
* **Estimate** (``observe_mode``, ``estimate_row``, ``estimate_info``, ``NavStepper``): on a
  scenario with ``[navigation]`` the loop runs its sensors and observer (the ``NavBlock`` of
  ``uvdp_mj.navigation.loopstate``) as ``uvdp run`` does, and the observation is the observer's
  estimate η̂, J(η̂)ν̂, ν̂ (``loop._estimate_observation``, the path the controllers' observation
  takes) with y_ref − η̂ as the error; ``observe="truth"`` keeps the measured true state.
* **Reward** (``Reward``): on the true, clipped state; one compiled kernel for one environment
  and for N.
* **Action** (``action_bounds``, ``to_command``, ``normalise``): the physical bounds of an action
  — *the* capacity rule, the same for dm_env's action spec and Gymnasium's normalisation — and
  the mapping of a normalised action a ∈ [−1, 1] onto them: a ≥ 0 ↦ a·high, a < 0 ↦ −a·low
  (low < 0), so −1 is the lower bound and +1 the upper one even when they differ (a T200's
  reverse thrust is smaller than its forward thrust).

**The capacity rule** (``wrench_capacity``): per DOF i, the largest |τ_i| (N, N·m) that the
minimum-norm allocation TAM⁺ delivers for a wrench on DOF i alone within every thruster's limits,
the smaller of the two signs (so ±capacity is reachable either way) —
``uvdp_mj.controllers.common.vehicle_scales``, the same number the vehicle-aware presets scale
their gains with. RexROV: 5.3–7.7 kN and 3.3–7.4 kN·m; BlueROV2 Heavy: X 113.7 N, Y 113.7 N,
Z 160.8 N, K 35.05 N·m, M 19.30 N·m, N 30.36 N·m. (The dm_env spec used to bound each DOF by
|TAM|·max_thrust, the sum of every thruster's share at its forward limit: X 145.7 N, Z 206 N,
K 57.3 N·m on the BlueROV2 — wrenches no allocation can deliver.) ``action="thrusts"``: each
thruster's own limits [min_thrust, max_thrust] (N).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from uvdp_mj.physics.kinematics import jacobian, wrap_angle
from uvdp_mj.simulation import assembly
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation.observe import true_state_row
from uvdp_mj.simulation.state import ST_NAV, ST_NUMERICAL, LoopView, set_status

#: observation names → (unit, description), in the order of a flattened observation
OBSERVATION = {
    "eta": ("m, rad", "η = [x, y, z, φ, θ, ψ] (NED, ZYX Euler; ψ wrapped to (−π, π])"),
    "eta_dot": ("m/s, rad/s", "η̇ = J(η)ν"),
    "nu": ("m/s, rad/s", "ν = [u, v, w, p, q, r] (body, FRD)"),
    "y_ref": ("m, rad", "pre-filtered reference (eq. 6), angles wrapped"),
    "y_ref_dot": ("m/s, rad/s", "rate of the reference"),
    "error": ("m, rad", "y_ref − η, angles wrapped"),
}
OBS_KEYS = tuple(OBSERVATION)
#: column offset of each observation in a flat (…, 36) row
OFFSET = {k: 6 * j for j, k in enumerate(OBS_KEYS)}
ACTIONS = ("wrench", "thrusts")


def observation_bounds() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """name → (low, high) of each observation (6 each): ±1e4 m (the loop's divergence limit),
    ±π, ±π/2, ±π for the pose and the reference; ±1e3 (the loop's velocity limit) for the rates;
    ±2e4 m and ±π for the error."""
    P, V, pi = assembly.POSITION_LIMIT, assembly.VELOCITY_LIMIT, math.pi
    pose = np.array([P, P, P, pi, pi / 2, pi])
    vel = np.full(6, V)
    err = np.array([2 * P, 2 * P, 2 * P, pi, pi, pi])
    return {
        "eta": (-pose, pose.copy()),
        "eta_dot": (-vel, vel.copy()),
        "nu": (-vel, vel.copy()),
        "y_ref": (-pose, pose.copy()),
        "y_ref_dot": (-vel, vel.copy()),
        "error": (-err, err.copy()),
    }


_BOUNDS = observation_bounds()
#: the bounds of a flat (36) row
FLAT_LOW = np.concatenate([_BOUNDS[k][0] for k in OBS_KEYS])
FLAT_HIGH = np.concatenate([_BOUNDS[k][1] for k in OBS_KEYS])


def as_dict(row: np.ndarray) -> dict[str, np.ndarray]:
    """Named (…, 6) views of a flat (…, 36) observation row (or batch), in OBS_KEYS order."""
    return {k: row[..., o : o + 6] for k, o in OFFSET.items()}


def as_row(obs: dict[str, np.ndarray]) -> np.ndarray:
    """A flat (36) row of a dict of six 6-vectors."""
    return np.concatenate([np.asarray(obs[k], float) for k in OBS_KEYS])


def clip_rows(rows: np.ndarray) -> np.ndarray:
    """Every value clipped to its observation bounds (a new array)."""
    return np.minimum(np.maximum(rows, FLAT_LOW), FLAT_HIGH)


# -- the true state ----------------------------------------------------------------------------------
# true_state_row (compiled: the loop's body_state and wrap_angle) reads the loop's arrays, so it
# lives with them (uvdp_mj.simulation.observe)


# -- measurement -------------------------------------------------------------------------------------
def noise_std(sensors) -> np.ndarray:
    """The 12 standard deviations of ``[plant.sensors]`` on η and η̇ (SI, rad; the loop's)."""
    return assembly.sensor_noise_std(sensors)


def draw_noise(std: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    """One observation's noise on [η, η̇] (12) from ``rng``, or None (nothing drawn) when the
    scenario declares no noise."""
    if not std.any():
        return None
    return rng.standard_normal(12) * std


def measure_rows(true: np.ndarray, noise: list[np.ndarray | None]) -> np.ndarray:
    """Measured observations (N, 36) of true states (N, 36, unclipped) and each row's noise
    (12, or None): η += n[:6], η̇ += n[6:], ν = J(η_meas)⁻¹ η̇_meas, error = y_ref − η_meas,
    angles wrapped; clipped to the bounds. y_ref and ẏ_ref are not measured."""
    out = np.array(true, dtype=float, copy=True)
    for i, n in enumerate(noise):
        if n is None or not n.any():
            continue
        eta = true[i, 0:6] + n[:6]
        eta_dot = true[i, 6:12] + n[6:]
        out[i, 12:18] = np.linalg.solve(jacobian(eta), eta_dot)
        err = true[i, 18:24] - eta
        for j in range(3, 6):
            eta[j] = wrap_angle(eta[j])
            err[j] = wrap_angle(err[j])
        out[i, 0:6] = eta
        out[i, 6:12] = eta_dot
        out[i, 30:36] = err
    return clip_rows(out)


# -- reward ------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _tolerance(x, upper, margin):
    """dm_control's ``rewards.tolerance(x, bounds=(0, upper), margin)`` with its defaults
    (gaussian, 0.1 at the margin), for x ≥ 0 (a norm): 1 inside, 0.1^(((x − upper)/margin)²)."""
    if x <= upper:
        return 1.0
    if margin == 0.0:
        return 0.0
    d = (x - upper) / margin
    scale = math.sqrt(-2.0 * math.log(0.1))
    return math.exp(-0.5 * (d * scale) ** 2)


@njit(cache=True, nogil=True)
def _reward_kernel(error, a, pos_band, pos_margin, att_band, att_margin, action_cost, out):
    for k in range(error.shape[0]):
        p = math.sqrt(error[k, 0] ** 2 + error[k, 1] ** 2 + error[k, 2] ** 2)
        q = math.sqrt(error[k, 3] ** 2 + error[k, 4] ** 2 + error[k, 5] ** 2)
        r = _tolerance(p, pos_band, pos_margin) * _tolerance(q, att_band, att_margin)
        if action_cost != 0.0 and a.shape[1] > 0:
            m = 0.0
            for j in range(a.shape[1]):
                m += a[k, j] * a[k, j]
            r -= action_cost * (m / a.shape[1])
        out[k] = r


@dataclass(frozen=True)
class Reward:
    """r = tol(|e_pos|; pos_band, pos_margin) · tol(|e_att|; att_band, att_margin) − action_cost ·
    mean(a²), on the true error; tol is dm_control's ``rewards.tolerance`` (gaussian: 1 inside the
    band, 0.1^(d²) at d margins beyond it, so 0.1 at one margin); a is the action normalised to
    [−1, 1]. Defaults: 5 cm band and 1 m margin on the position-error norm, 1° and 0.2 rad on the
    attitude-error norm, no action cost: r ∈ [0, 1]."""

    pos_band: float = 0.05  # m: full reward inside
    pos_margin: float = 1.0  # m: beyond the band, where the factor has fallen to 0.1
    att_band: float = math.radians(1.0)  # rad
    att_margin: float = 0.2  # rad
    action_cost: float = 0.0  # per unit mean square normalised action

    def batch(self, error: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The reward of N environments: error (N, 6), normalised actions a (N, n) → (N,)."""
        error = np.ascontiguousarray(error, dtype=float).reshape(-1, 6)
        a = np.ascontiguousarray(a, dtype=float).reshape(error.shape[0], -1)
        out = np.empty(error.shape[0])
        _reward_kernel(error, a, self.pos_band, self.pos_margin, self.att_band, self.att_margin,
                       self.action_cost, out)  # fmt: skip
        return out

    def __call__(self, true: dict[str, np.ndarray], action: np.ndarray) -> float:
        return float(self.batch(np.asarray(true["error"])[None], np.asarray(action)[None])[0])


#: a reward: a ``Reward``, or any callable (true state, normalised action) → float
RewardFn = Callable[[dict[str, np.ndarray], np.ndarray], float]


def rewards(fn: RewardFn, true: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The reward of each row of clipped true states (N, 36) and normalised actions (N, n):
    a ``Reward`` in one compiled call, any other callable row by row on named 6-vectors."""
    if isinstance(fn, Reward):
        return fn.batch(true[:, OFFSET["error"] : OFFSET["error"] + 6], a)
    return np.array([float(fn(as_dict(true[i]), a[i])) for i in range(true.shape[0])])


# -- action ------------------------------------------------------------------------------------------
def wrench_capacity(vehicle) -> np.ndarray:
    """The capacity rule of the module docstring (6; N, N·m)."""
    from uvdp_mj.controllers.common import vehicle_scales

    return np.asarray(vehicle_scales(vehicle)[1], float).copy()


def action_bounds(vehicle, action: str) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) physical bounds of an action (N, N·m): ``"wrench"`` ±``wrench_capacity``,
    ``"thrusts"`` each thruster's [min_thrust, max_thrust]. dm_env's action spec and
    Gymnasium's normalisation (−1 ↦ low, +1 ↦ high) are these bounds."""
    if action not in ACTIONS:
        raise ValueError("action must be 'wrench' or 'thrusts'")
    if action == "thrusts":
        lo = np.array([t.min_thrust for t in vehicle.thrusters], float)
        hi = np.array([t.max_thrust for t in vehicle.thrusters], float)
        return lo, hi
    cap = wrench_capacity(vehicle)
    return -cap, cap.copy()


def to_command(a: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The physical command of normalised actions (…, n), clipped to [−1, 1] first:
    a ≥ 0 ↦ a·high, a < 0 ↦ −a·low (−1 is low, +1 is high)."""
    lo, hi = bounds
    a = np.clip(np.asarray(a, dtype=float), -1.0, 1.0)
    return np.where(a >= 0, a * hi, -a * lo)


def normalise(command: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The inverse of ``to_command``: a physical command (N, N·m) as a fraction of its bound on
    its own side (1 at high, −1 at low; beyond them beyond ±1)."""
    lo, hi = bounds
    u = np.asarray(command, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(
            u >= 0, u / np.where(hi != 0, hi, np.inf), -u / np.where(lo != 0, lo, -np.inf)
        )
    return out


__all__ = [
    "OBSERVATION",
    "OBSERVE",
    "NavStepper",
    "estimate_info",
    "estimate_row",
    "observe_mode",
    "OBS_KEYS",
    "Reward",
    "RewardFn",
    "action_bounds",
    "measure_rows",
    "normalise",
    "observation_bounds",
    "to_command",
    "true_state_row",
    "wrench_capacity",
]


# -- navigation: the observer's estimate as the observation -----------------------------------------
#: what the agent observes: the observer's estimate (a scenario with [navigation]) or the true state
#: with the scenario's [plant.sensors] noise
OBSERVE = ("estimate", "truth")
#: a numerical breakdown inside a step (e.g. a singular J(η)): a divergence, as in sim.execute
NUMERICAL = (np.linalg.LinAlgError, ZeroDivisionError, FloatingPointError)


def has_navigation(scn) -> bool:
    """Whether the scenario declares a ``[navigation]`` block (sensors and an observer)."""
    return getattr(scn, "navigation", None) is not None


def observe_mode(scn, observe: str | None) -> str:
    """The environment's ``observe`` keyword resolved: None → ``"estimate"`` when the scenario
    has ``[navigation]``, else ``"truth"``; ``"estimate"`` without ``[navigation]`` is an error
    (there is no observer)."""
    if observe is None:
        return "estimate" if has_navigation(scn) else "truth"
    if observe not in OBSERVE:
        raise ValueError(f"observe: one of {', '.join(OBSERVE)} (got {observe!r})")
    if observe == "estimate" and not has_navigation(scn):
        raise ValueError(
            "observe: 'estimate' needs a [navigation] block (an observer) in the scenario"
        )
    return observe


#: what an episode may end on besides a divergence (``terminate_on``; default none): "surface"
#: — the hull's top broke the still-water level z = 0 (NED; with or without plant.surface's
#: physics); "seabed" — the hull touched the [plant.seabed] (the contact plane)
TERMINATE_ON = ("surface", "seabed")


def terminate_on(scn, terms) -> tuple[str, ...]:
    """The ``terminate_on`` keyword checked against the scenario (ValueError naming it)."""
    terms = tuple(terms or ())
    bad = [t for t in terms if t not in TERMINATE_ON]
    if bad:
        raise ValueError(f"terminate_on: unknown {bad[0]!r} (one of {', '.join(TERMINATE_ON)})")
    if "seabed" in terms and scn.plant.seabed is None:
        raise ValueError("terminate_on: 'seabed' needs a [plant.seabed] in the scenario")
    return terms


def bound_counts(Ld) -> tuple[float, float]:
    """(steps with the hull through the surface, steps in contact with the seabed) so far: the
    loop's full-rate counters (loop.post_control)."""
    return LoopView(Ld).bound_counts()


def bound_reached(Ld, terms: tuple[str, ...], before: tuple[float, float]) -> str | None:
    """The first of ``terms`` whose counter grew since ``before`` (bound_counts at the start of
    the action: any physics step of it counts), or None."""
    now = bound_counts(Ld)
    for name, b, n in zip(TERMINATE_ON, before, now, strict=True):
        if name in terms and n > b:
            return name
    return None


def navigation_rng(seed: int) -> np.random.Generator:
    """The navigation Generator ``sim.build`` makes for ``scenario.seed = seed``: the 4th child
    of ``default_rng(seed)`` (build spawns 3, then 1), so that an environment reset with seed s
    draws the sensor errors (and the observer's) of ``uvdp run`` at seed s."""
    return np.random.default_rng(int(seed)).spawn(4)[3]


def estimate_row(V6: np.ndarray) -> np.ndarray:
    """The observation (36, OBS_KEYS order, clipped) built from the estimate of the loop's last
    control step: η̂, J(η̂)ν̂, ν̂ from ``loop._estimate_observation`` (the controllers' path, on
    a copy of V6 so that the loop's measured rows are untouched), y_ref and ẏ_ref, error =
    y_ref − η̂; angles wrapped."""
    obs = np.zeros(36)
    L._estimate_observation(V6.copy(), np.zeros((6, 6)), obs)
    out = obs.copy()
    out[30:36] = obs[18:24] - obs[0:6]
    for j in range(3, 6):
        out[j] = wrap_angle(out[j])
        out[18 + j] = wrap_angle(out[18 + j])
        out[30 + j] = wrap_angle(out[30 + j])
    return clip_rows(out)


def estimate_info(Ld) -> dict[str, np.ndarray | float]:
    """The estimate of the last control step for ``info["estimate"]``: ``eta_hat`` (m, rad; ψ̂
    continuous), ``nu_hat`` (m/s, rad/s), ``std`` (12: the 1σ of η̂ then ν̂; zeros for the truth
    observer, NaN for the passive one) and ``nees`` (the EKF's 9-state NEES of the truth at that
    step, as the record's ``nees``; NaN for the other observers)."""
    from uvdp_mj.navigation.loopkernels import nav_nees

    view = LoopView(Ld)
    return {
        "eta_hat": view.v6("ETA_HAT"),
        "nu_hat": view.v6("NU_HAT"),
        "std": np.array(Ld.nstd, dtype=float),
        "nees": float(nav_nees(view.v6("ETA"), view.v6("NU"), Ld.nf, Ld.ni)),
    }


def begin_step(model, data, Ld) -> bool:
    """The first half of physics step k = I[I_K] (``loop.step_begin``): True when the command
    is due (a control step, nothing failed)."""
    return bool(L.step_begin(model, data, Ld))


def finish_step(model, data, Ld, run: bool, command: np.ndarray | None) -> None:
    """The second half of a begun step with the agent's command when ``run``
    (``loop.step_finish``; nothing after the final evaluation, k = n_steps)."""
    if run:
        Ld.cmd[:] = command
    L.step_finish(model, data, Ld, run)


class NavStepper:
    """One action at a time on a Simulation's loop with its navigation block, paused at each
    control step *after* its ``pre_control`` — so that the agent decides on the estimate a
    controller would see at that step (the samples available then delivered), and the command
    it returns is applied from that step on, as ``uvdp run`` applies a controller's.

    An action (``advance``): the paused step's second half with the command, then ``run_chunk``
    (the engine's chunk: the compiled loop or the Python one) to the next control step, then
    that step's first half. Before each chunk of physics steps k0 … k_end the block's error
    windows are refilled (``NavBlock.refill``, as ``sim.execute`` does between its chunks): each
    sample is drawn once, in order, whatever the chunking, and the logs are flushed into the
    block's measurement tables (``tables``). The final evaluation at k = n_steps is begun (its
    estimate observed) but not finished: the sample the batch loop takes there is not taken."""

    def __init__(self, sim, model, data, run_chunk: Callable[[int], None]):
        self.sim, self.model, self.data = sim, model, data
        self.run_chunk = run_chunk
        self.nav = sim.nav
        self.view = LoopView(sim.loop)
        if self.nav.nf is not sim.loop.nf or self.nav.ni is not sim.loop.ni:
            raise RuntimeError("the navigation block's arrays must be the loop's own")
        self._streams0 = copy.deepcopy(self.nav.streams)  # the scenario seed's, undrawn
        self.run = False  # the paused step's command is due
        self.paused = False
        self.numerical_error = ""

    def restart(self, seed: int | None) -> None:
        """After the caller restored the loop's arrays and the MuJoCo state in place: the
        navigation draws of ``seed`` (``navigation_rng``; None: the scenario's own), empty
        logs, then the first half of step 0 (the observer's first estimate)."""
        nav, Ld = self.nav, self.sim.loop
        if seed is None:
            nav.streams = copy.deepcopy(self._streams0)
        elif len(nav.specs) or nav.observer != "truth":
            fresh = nav.rebuild(navigation_rng(seed))
            np.copyto(Ld.nf, fresh.nf)
            np.copyto(Ld.ni, fresh.ni)
            nav.streams = fresh.streams
        nav.logs = [[] for _ in nav.specs]
        self.numerical_error = ""
        self.paused = False
        self._begin()

    def _begin(self) -> None:
        Ld = self.sim.loop
        if not self.view.ok:
            return
        try:
            self.run = begin_step(self.model, self.data, Ld)
        except NUMERICAL as exc:
            self._numerical(exc)
            return
        self.paused = self.view.ok

    def _numerical(self, exc) -> None:
        set_status(self.sim.loop, ST_NUMERICAL)
        self.numerical_error = f"{type(exc).__name__}: {exc}"
        self.paused = False

    def advance(self, command: np.ndarray, repeat: int) -> None:
        """One action: ``command`` (physical) from the paused control step for ``repeat``
        physics steps, then paused at the next one. Nothing once ended or diverged."""
        from uvdp_mj.simulation.assembly import CHUNK

        Ld, nav, view = self.sim.loop, self.nav, self.view
        n_steps = view.n_steps
        k = view.k
        if not self.paused or k >= n_steps:
            return
        self.paused = False
        target = min(k + int(repeat), n_steps)
        try:
            covered = min(target, k + CHUNK)  # the windows hold the samples of steps k … covered
            nav.refill(k, covered)
            finish_step(self.model, self.data, Ld, self.run, command)
            while view.ok and view.k < target:
                k0 = view.k
                k_end = min(target, k0 + CHUNK)
                if k_end > covered:
                    nav.refill(k0, k_end)
                    covered = k_end
                if k_end < n_steps:
                    self.run_chunk(k_end)
                    continue
                # the loop's chunk to n_steps would also run the final evaluation: stop one
                # step short and take the last (not a control) step here
                if k_end - 1 > k0:
                    self.run_chunk(k_end - 1)
                if view.ok and view.k == n_steps - 1:
                    run = begin_step(self.model, self.data, Ld)
                    if view.ok:
                        finish_step(self.model, self.data, Ld, run, command)
        except NUMERICAL as exc:
            self._numerical(exc)
            return
        if nav.status != 0 and view.ok:  # a full queue, a missed window
            set_status(Ld, ST_NAV)
        self._begin()

    def tables(self):
        """The measurement tables of the episode so far (one ``Measurements`` per sensor)."""
        self.nav.flush()
        return self.nav.tables()
