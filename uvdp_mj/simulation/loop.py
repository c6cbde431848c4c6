"""The closed loop, one physics step at a time, in a fixed order (DESIGN.md §4).

Per physics step k (t_k = k·h):

1. ``mj_step1``: MuJoCo's position/velocity stage for the current state;
2. ``pre_control``: body state (η, ν, η̇), faults that become active, the active set-point,
   and — on a control step — the observation for the controller: the measured state (η, η̇ with
   seeded noise), or with a [navigation] observer its estimate after the sensors' pending samples
   are delivered (``navigation.loopkernels.nav_deliver``);
3. the controller (compiled kernel — a built-in's, or a plug-in's through its C function
   pointer ``I[I_KADDR]`` —, or the plug-in's Python ``step``) on control steps;
4. ``post_control``: DOF-level dead-zone, allocation (TAM⁺ with limits), thrusters (linear:
   dead-zone, saturation, lag, faults; t200: thrust → command u → curve → rotor dynamics, faults;
   ``t200_thrusters``) → ``ctrl``, disturbance, Fossen hydrodynamics → ``qfrc_applied``,
   with the ocean first (``ocean_step``: current + wave kinematics at the vehicle origin),
   the navigation sensors' samples of (η, ν, ν̇) (``nav_sample``), recording and full-rate
   accumulators, a finiteness check of everything about to be applied;
5. ``mj_step2``: MuJoCo's actuation, acceleration and integration to t_{k+1};
6. ``after_step``: advance the reference pre-filter.

Before each step ``state_ok`` checks the state (finite, within bounds): MuJoCo would otherwise
reset a non-finite state to the model's reference pose with only a warning.

The commands computed on a control step are held (zero-order hold) until the next one.
All state lives in a few flat arrays (``LoopData``) so the same step functions serve both the
compiled loop (``run_compiled``: one numba call per chunk, MuJoCo called through its C API) and the
Python loop (``run_python``: any plug-in controller).
"""

# ruff: noqa: F405 (the slots come from state.py, the one declaration of the loop state)
from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import njit, types

from uvdp_mj.control.reference import activate_setpoint, prefilter_accel, prefilter_step
from uvdp_mj.controllers.kernels import controller_step
from uvdp_mj.navigation.loopkernels import (
    H_FQ,
    H_ISEN,
    H_NS,
    H_OBS,
    OBS_EKF,
    OBS_TRUTH,
    QR_SIZE,
    QR_TA,
    SI_QCNT,
    SI_QHEAD,
    SI_QOFF,
    SI_SIZE,
    nav_deliver,
    nav_nees,
    nav_sample,
)  # fmt: skip
from uvdp_mj.physics.allocation import allocate, refresh_effective_tam
from uvdp_mj.physics.kinematics import jacobian, wrap_angle
from uvdp_mj.physics.ocean import current_update, current_velocity, wave_kinematics
from uvdp_mj.physics.plant import (
    FAULT_EFFICIENCY,
    FAULT_OFF,
    FAULT_STUCK,
    body_state,
    deadzone,
    hull_extent,
    hydro_qfrc_fluid,
    seabed_clearance,
    submerged_buoyancy,
    thruster_update,
    wrench_of,
)
from uvdp_mj.physics.tether import (
    P_SIZE,
    anchor_state,
    attach_point,
    body_wrench,
    fluid_at_nodes,
    tether_step,
)
from uvdp_mj.physics.thruster_models import MODEL_T200, t200_command, t200_thrust
from uvdp_mj.simulation.state import *  # noqa: F403 (every slot; loop.I_K, … stay valid)

# -- MuJoCo's C API for the compiled loop -----------------------------------------------------------
# Registered by name so the numba cache stays valid across processes (addresses differ per process).
_lib = ctypes.CDLL(
    os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
)
for _name in ("mj_step1", "mj_step2"):
    llvm.add_symbol(_name, ctypes.cast(getattr(_lib, _name), ctypes.c_void_p).value)
_sig = types.void(types.intp, types.intp)
_mj_step1 = types.ExternalFunction("mj_step1", _sig)
_mj_step2 = types.ExternalFunction("mj_step2", _sig)


@njit(cache=True)
def hist_quantile(hist, n, p, lo, logr, vmax):
    """The p-quantile of the n samples binned in ``hist`` (the inverted CDF: the smallest value
    with a share ≥ p of the samples at or below it) as its bin's upper edge, at most vmax (the
    exact largest sample): never below the exact quantile, at most a factor HIST_RATIO (or
    HIST_LO) above it. NaN without samples."""
    if n <= 0:
        return math.nan
    target = math.ceil(p * n - 1e-9)
    if target < 1:
        target = 1
    c = 0.0
    for b in range(hist.shape[0]):
        c += hist[b]
        if c >= target:
            edge = lo if b == 0 else lo * math.exp(b * logr)
            if b == hist.shape[0] - 1:
                edge = vmax
            return min(edge, vmax)
    return vmax


@njit(cache=True)
def _hist_bin(v, lo, logr, nb):
    if not v >= lo:
        return 0
    b = 1 + int(math.log(v / lo) / logr)
    return b if b < nb else nb - 1


@njit(cache=True)
def station_accumulate(k, I, F, V6):
    """The station-keeping accumulators of step k (every physics step k = 0 … N, never decimated;
    uvdp_mj.simulation.metrics.steady_state and fault_recovery): the error from the set-point
    e = y_d − η (attitude wrapped; V6[V_ED], motion_metrics computed it this step), its
    horizontal distance d = √(e_x² + e_y²) and |e_ψ|.

    Each fault from its onset step on: at the onset the p95 of d over the steady-state window's
    samples so far (the watch circle before the fault), then the peak d, the last step with d
    outside that p95, and Σe² per DOF. Inside the window [k0, k1]: Σe², max |e| per DOF, max d,
    max |e_ψ|, and the histograms of d (m) and |e_ψ| (deg)."""
    o = I[I_STATION]
    nb = int(F[o + SB_NB])
    lo = F[o + SB_LO]
    logr = F[o + SB_LOGR]
    hd = o + SB_FAULTS + int(F[o + SB_NF]) * FR_SIZE
    hp = hd + nb
    ed = V6[V_ED]
    d = math.sqrt(ed[0] * ed[0] + ed[1] * ed[1])
    for f in range(int(F[o + SB_NF])):
        r = o + SB_FAULTS + f * FR_SIZE
        if k < F[r + FR_K]:
            continue
        if k == F[r + FR_K]:
            F[r + FR_R95] = hist_quantile(F[hd : hd + nb], F[o + SB_N], 0.95, lo, logr,
                                          F[o + SB_DMAX])  # fmt: skip
        if d > F[r + FR_PEAK]:
            F[r + FR_PEAK] = d
        if not d <= F[r + FR_R95]:
            F[r + FR_LAST] = k
        F[r + FR_N] += 1.0
        for i in range(6):
            F[r + FR_SSE + i] += ed[i] * ed[i]
    if k < F[o + SB_K0] or k > F[o + SB_K1]:
        return
    F[o + SB_N] += 1.0
    for i in range(6):
        F[o + SB_SSE + i] += ed[i] * ed[i]
        if abs(ed[i]) > F[o + SB_MAX + i]:
            F[o + SB_MAX + i] = abs(ed[i])
    ep = abs(ed[5]) * (180.0 / math.pi)
    if d > F[o + SB_DMAX]:
        F[o + SB_DMAX] = d
    if ep > F[o + SB_PMAX]:
        F[o + SB_PMAX] = ep
    F[hd + _hist_bin(d, lo, logr, nb)] += 1.0
    F[hp + _hist_bin(ep, lo, logr, nb)] += 1.0


@dataclass
class LoopData:
    """Everything the step functions read and write (flat arrays, built by ``uvdp_mj.simulation.sim``)."""

    I: np.ndarray  # int64 (I_SIZE)
    F: np.ndarray  # float64 (F_SIZE)
    V6: np.ndarray  # (V_SIZE, 6)
    VN: np.ndarray  # (N_SIZE, n)
    M_RB: np.ndarray
    M_A: np.ndarray
    M_inv: np.ndarray
    tam: np.ndarray  # 6×n, as derived from the model
    B_eff: np.ndarray  # 6×n, with faults applied (what the allocator uses)
    B_pinv: np.ndarray  # n×6
    r_b: np.ndarray
    v_current: np.ndarray
    Phi: np.ndarray  # 6×2×2 pre-filter transitions
    waypoints: np.ndarray  # (nw, 7): t, y_d (rad)
    faults: np.ndarray  # (nf, FT_SIZE): one fault a row (state.FT_*), sorted by onset
    noise: np.ndarray  # (n_control_steps, 12) measurement noise on η and η̇
    act_ids: np.ndarray  # int64 (n): actuator index of each thruster
    R: np.ndarray  # 3×3 scratch
    J: np.ndarray  # 6×6 scratch
    obs: np.ndarray  # (36) observation for the controller
    cmd: np.ndarray  # (n_cmd) controller output
    internals: np.ndarray  # (n_int) controller internals
    cparams: np.ndarray
    cstate: np.ndarray
    rec: np.ndarray  # (rows, cols) record matrix, NaN-filled
    # the tether (tether_physics; size-1 placeholders without one, so the compiled types never
    # change): TN (6, N+1, 3) node positions, velocities, fluid velocities and 3 work slabs; TF
    # (flat) the kernels' parameters and scratch (T_* offsets); TT (rows, 4) the anchor [t, x, y, z]
    TN: np.ndarray = None
    TF: np.ndarray = None
    TT: np.ndarray = None
    # navigation (uvdp_mj.navigation.loopstate.NavBlock; NavBlock.empty without [navigation]):
    # its float and int arrays, and the 12 1σ of the last estimate (η̂, ν̂)
    nf: np.ndarray = None
    ni: np.ndarray = None
    nstd: np.ndarray = None


def ocean_block(sea=None, current=None) -> np.ndarray:
    """The ocean block of F (see F_SIZE): the sea's components, then the current's params and state.

    ``sea``: an ``ocean.Sea`` or None; ``current``: an ``ocean.Current`` or None (then zeros).
    """
    parts = []
    if sea is not None:
        a = sea.args
        parts += [np.asarray(x, float) for x in a[:6]]
    if current is not None:
        parts += [current.params.ravel(), current.initial_state()]
    else:
        parts += [np.zeros(12), np.zeros(2)]
    return np.concatenate(parts)


@njit(cache=True)
def ocean_step(k, t, I, F, V6, v_current):
    """The fluid at the vehicle origin at t_k (before hydro_qfrc_fluid): V6[V_FLUID] ← v_c + v_w,
    V6[V_AFLUID] ← ∂v_w/∂t, F[F_WAVE_ETA] ← η_w at (x, y); then the current's state advances to k+1.

    The Gauss–Markov current is stepped at every physics step with the exact OU update
    (``ocean.current_update``: its normals depend on (key, k) only, so both engines and any
    chunking see the same sequence).
    """
    off = I[I_OCEAN]
    n = I[I_WAVES]
    vf = V6[V_FLUID]
    af = V6[V_AFLUID]
    if I[I_CUR_GM] == 1:
        c0 = off + 6 * n
        params = F[c0 : c0 + 12].reshape((2, 6))
        state = F[c0 + 12 : c0 + 14]
        current_velocity(state, vf)
        key = np.uint64(I[I_CUR_KEY])
        current_update(state, params, key, k, F[F_DT], af)  # af: scratch, overwritten below
    else:
        for i in range(3):
            vf[i] = v_current[i]
    for i in range(3):
        af[i] = 0.0
    if n > 0:
        wv = V6[V_WVEL]
        F[F_WAVE_ETA] = wave_kinematics(
            t, V6[V_ETA, 0], V6[V_ETA, 1], V6[V_ETA, 2],
            F[off : off + n], F[off + n : off + 2 * n], F[off + 2 * n : off + 3 * n],
            F[off + 3 * n : off + 4 * n], F[off + 4 * n : off + 5 * n],
            F[off + 5 * n : off + 6 * n], F[F_WAVE_DEPTH], F[F_WAVE_RAMP], wv, af,
        )  # fmt: skip
        for i in range(3):
            vf[i] += wv[i]


@njit(cache=True)
def _apply_faults(t, I, VN, faults, tam, B_eff, B_pinv):
    """The faults whose onset has come hit their thruster (thruster_update, t200_thrusters); those
    whose detection time (onset + detect_after) has come re-allocate: the allocator's bounds and
    effective TAM learn of them only then (faults[:, FT_DETECTED] ← the step time, once)."""
    nf = faults.shape[0]
    while I[I_FAULT] < nf and faults[I[I_FAULT], FT_ONSET] <= t + 1e-12:
        f = faults[I[I_FAULT]]
        j = int(f[FT_THRUSTER])
        VN[N_FKIND, j] = int(f[FT_KIND])
        VN[N_FVAL, j] = f[FT_VALUE]
        I[I_FAULT] += 1
    if I[I_FAULT_DET] == nf:
        return
    changed = False
    for r in range(I[I_FAULT]):  # a fault is detected after its onset, in any order
        f = faults[r]
        if not math.isnan(f[FT_DETECTED]) or not f[FT_DETECT] <= t + 1e-12:
            continue
        f[FT_DETECTED] = t
        I[I_FAULT_DET] += 1
        changed = True
        if I[I_REALLOC] == 1:
            j = int(f[FT_THRUSTER])
            kind = int(f[FT_KIND])
            if kind == 0:  # off
                VN[N_LO, j] = 0.0
                VN[N_HI, j] = 0.0
            elif kind == 1:  # stuck: the allocator knows the stuck value, so it compensates
                VN[N_LO, j] = f[FT_VALUE]
                VN[N_HI, j] = f[FT_VALUE]
            else:
                VN[N_EFF, j] = f[FT_VALUE]
    if changed and I[I_REALLOC] == 1:
        # in the same actuated subspace: an under-actuated vehicle's passive rows stay zero
        refresh_effective_tam(tam, VN[N_EFF], B_eff, B_pinv)


@njit(cache=True)
def pre_control(
    qpos, qvel, I, F, V6, VN, faults, waypoints, noise, tam, B_eff, B_pinv, R, J, obs, nf, ni, nstd
):
    """Stage 2. Returns True when the controller must run at this step.

    On a control step the navigation block delivers its pending measurements to the observer
    (``nav_deliver``); with the ``truth`` observer the observation is the true state (plus the
    [plant.sensors] noise), otherwise the estimate (η̂, J(η̂)ν̂, ν̂). A non-finite estimate sets
    I[I_STATUS] = ST_OBSERVER (the caller stops)."""
    k = I[I_K]
    t = k * F[F_DT]
    body_state(
        qpos, qvel, I[I_QPOS], I[I_QVEL], F[F_PSI_PREV], R, V6[V_ETA], V6[V_NU], V6[V_ETA_DOT]
    )
    F[F_PSI_PREV] = V6[V_ETA, 5]
    _apply_faults(t, I, VN, faults, tam, B_eff, B_pinv)
    # a waypoint that becomes active: set y_d (attitudes on the circle) and refresh ÿ_ref
    switched = False
    while I[I_WP] + 1 < waypoints.shape[0] and waypoints[I[I_WP] + 1, 0] <= t + 1e-12:
        I[I_WP] += 1
        switched = True
    if switched or k == 0:
        activate_setpoint(waypoints[I[I_WP], 1:], V6[V_REF], V6[V_YD])
        prefilter_accel(V6[V_ZETA], V6[V_OMEGA], V6[V_YD], V6[V_REF], V6[V_REF_DOT], V6[V_REF_DDOT])
    if k % I[I_CTRL_EVERY] != 0:
        return False
    if ni is None:  # no [navigation] (optional_args): the estimate is the truth, as nav_deliver's
        for i in range(6):
            V6[V_ETA_HAT, i] = V6[V_ETA, i]
            V6[V_NU_HAT, i] = V6[V_NU, i]
    else:
        # the EKF's estimate changes only with a delivered sample: without one it is held (the
        # same values nav_deliver would return, without recomputing the 12 σ from P)
        if ni[H_OBS] != OBS_EKF or k == 0 or _nav_pending(t, nf, ni):
            if not nav_deliver(t, V6[V_ETA], V6[V_NU], V6[V_TAU_APP], nf, ni, V6[V_ETA_HAT],
                               V6[V_NU_HAT], nstd):  # fmt: skip
                I[I_STATUS] = ST_OBSERVER
                return False
        if ni[H_OBS] != OBS_TRUTH:
            _estimate_observation(V6, J, obs)
            return True
    c = k // I[I_CTRL_EVERY] - I[I_NOISE_BASE]
    for i in range(6):
        V6[V_ETA_MEAS, i] = V6[V_ETA, i] + noise[c, i]
        V6[V_ETA_DOT_MEAS, i] = V6[V_ETA_DOT, i] + noise[c, 6 + i]
    Jm = jacobian(V6[V_ETA_MEAS])
    for i in range(6):
        for j in range(6):
            J[i, j] = Jm[i, j]
    # ν consistent with the measured η̇: ν = J⁻¹ η̇ (exact ν when there is no noise)
    if noise[c, 6:].any() or noise[c, 3:6].any():
        nm = np.linalg.solve(Jm, V6[V_ETA_DOT_MEAS])
        for i in range(6):
            V6[V_NU_MEAS, i] = nm[i]
    else:
        for i in range(6):
            V6[V_NU_MEAS, i] = V6[V_NU, i]
    _fill_observation(V6, obs)
    return True


@njit(cache=True)
def _fill_observation(V6, obs):
    """The controller's observation vector from the measured (or estimated) η, η̇, ν and the
    reference: [η, η̇, ν, y_ref, ẏ_ref, ÿ_ref], each 6 (the measurement and estimate paths)."""
    for i in range(6):
        obs[i] = V6[V_ETA_MEAS, i]
        obs[6 + i] = V6[V_ETA_DOT_MEAS, i]
        obs[12 + i] = V6[V_NU_MEAS, i]
        obs[18 + i] = V6[V_REF, i]
        obs[24 + i] = V6[V_REF_DOT, i]
        obs[30 + i] = V6[V_REF_DDOT, i]


@njit(cache=True)
def _nav_pending(t, nf, ni):
    """Whether a sensor's queue holds a sample the observer may use at t (nav_deliver's test)."""
    for s in range(ni[H_NS]):
        b = ni[H_ISEN] + s * SI_SIZE
        if ni[b + SI_QCNT] > 0:
            q0 = ni[H_FQ] + (ni[b + SI_QOFF] + ni[b + SI_QHEAD]) * QR_SIZE
            if nf[q0 + QR_TA] <= t + 1e-9:
                return True
    return False


@njit(cache=True)
def _estimate_observation(V6, J, obs):
    """The controller's observation from the observer's estimate: η̂, J(η̂)ν̂, ν̂."""
    Jm = jacobian(V6[V_ETA_HAT])
    for i in range(6):
        V6[V_ETA_MEAS, i] = V6[V_ETA_HAT, i]
        V6[V_NU_MEAS, i] = V6[V_NU_HAT, i]
        s = 0.0
        for j in range(6):
            J[i, j] = Jm[i, j]
            s += Jm[i, j] * V6[V_NU_HAT, j]
        V6[V_ETA_DOT_MEAS, i] = s
    _fill_observation(V6, obs)


@njit(cache=True)
def _finite6(v):
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


@njit(cache=True)
def _ventilate(R, V6, VN):
    """A thruster whose site is above the free surface delivers no thrust (all or nothing)."""
    for j in range(VN.shape[1]):
        zj = V6[V_ETA, 2]
        for i in range(3):
            zj += R[2, i] * VN[N_TPOS + i, j]
        if zj < 0.0:
            VN[N_OUT, j] = 0.0


@njit(cache=True)
def _with_contact(R, qv, qfrc_constraint, tau_ext, V6):
    """τ_ext + the seabed's contact wrench of the last step (body frame, Pᵀ qfrc_constraint) in
    V6[V_TAU_SUM]: Fossen's ν̇ then includes the contact (so the added-mass force −M_A ν̇ is not
    that of a free fall the floor stops), and the loop takes it out of qfrc_applied again —
    MuJoCo's constraint solver applies this step's contact itself (DESIGN.md, Round 4)."""
    tc = V6[V_TAU_C]
    for i in range(3):
        tc[i] = (
            R[0, i] * qfrc_constraint[qv]
            + R[1, i] * qfrc_constraint[qv + 1]
            + R[2, i] * qfrc_constraint[qv + 2]
        )
        tc[3 + i] = qfrc_constraint[qv + 3 + i]
    out = V6[V_TAU_SUM]
    for i in range(6):
        out[i] = tau_ext[i] + tc[i]
    return out


@njit(cache=True)
def post_control(
    ran_controller,
    qfrc_bias,
    qfrc_applied,
    qfrc_constraint,
    ctrl,
    I,
    F,
    V6,
    VN,
    M_RB,
    M_A,
    M_inv,
    tam,
    B_eff,
    B_pinv,
    r_b,
    v_current,
    act_ids,
    R,
    cmd,
    internals,
    rec,
    TN,
    TF,
    TT,
    nf,
    ni,
    nstd,
):
    """Stage 4 (see the module docstring). Returns False if something non-finite would be applied.

    The navigation sensors sample (η, ν, ν̇) once ν̇ is known (``nav_sample``, k = 0 … N)."""
    k = I[I_K]
    t = k * F[F_DT]
    n = tam.shape[1]
    if ran_controller:
        if I[I_THRUST_CMD] == 1:
            for j in range(n):
                VN[N_THRUST_CMD, j] = cmd[j]
            wrench_of(tam, cmd, V6[V_TAU_CMD])
            for i in range(6):
                V6[V_TAU_DZ, i] = V6[V_TAU_CMD, i]
        else:
            for i in range(6):
                V6[V_TAU_CMD, i] = cmd[i]
                v = cmd[i]
                if I[I_DOF_DZ] == 1:
                    v = deadzone(v, V6[V_DOF_LO, i], V6[V_DOF_HI, i])
                V6[V_TAU_DZ, i] = v
            I[I_SATURATED] = allocate(
                V6[V_TAU_DZ], B_eff, B_pinv, VN[N_LO], VN[N_HI], VN[N_THRUST_CMD]
            )
    thruster_update(
        VN[N_THRUST_CMD], VN[N_DZ_LO], VN[N_DZ_HI], VN[N_UMIN], VN[N_UMAX], VN[N_LAG],
        VN[N_FKIND], VN[N_FVAL], VN[N_MOTOR], VN[N_OUT],
    )  # fmt: skip
    if I[I_T200] == 1:  # t200 thrusters replace what thruster_update gave them
        t200_thrusters(VN)
    # the free surface: only a hull through it (its top above z = 0) changes anything, so a
    # vehicle below it sees exactly the model's forces; the hull is counted through it (bounds,
    # the environments' terminate_on) even when plant.surface does not model it
    z_top, _ = hull_extent(R, V6[V_ETA, 2], V6[V_HULL])
    surfaced = z_top < 0.0
    if surfaced and I[I_SURFACE] == 1:
        _ventilate(R, V6, VN)
    wrench_of(tam, VN[N_OUT], V6[V_TAU_APP])
    s = math.sin(F[F_DIST_OMEGA] * t + F[F_DIST_PHASE])
    for i in range(6):
        V6[V_TAU_DIST, i] = V6[V_DIST, i] * s
    if I[I_WAVES] > 0 or I[I_CUR_GM] == 1:
        ocean_step(k, t, I, F, V6, v_current)
    # without waves and a varying current V6[V_FLUID] is v_current and V6[V_AFLUID] = 0 (sim.build)
    tau_ext = V6[V_TAU_DIST]
    if TN is not None:  # a tethered run (optional_args)
        if I[I_TETHER] == 1:  # the tether's wrench: an explicit external force in the Fossen solve
            tether_physics(k, t, I, F, V6, R, TN, TF, TT)
            tau_ext = V6[V_TAU_EXT]
    if I[I_SEABED] == 1:  # the seabed's last contact wrench enters the acceleration (below)
        tau_ext = _with_contact(R, I[I_QVEL], qfrc_constraint, tau_ext, V6)
    rb, buoy, fk = r_b, F[F_BUOY], F[F_FK_MASS]
    if surfaced and I[I_SURFACE] == 1:  # the submerged part's buoyancy, at its centre (and its
        # Froude–Krylov mass)
        share = submerged_buoyancy(R, V6[V_ETA, 2], V6[V_HULL], r_b, V6[V_RB_EFF])
        rb, buoy, fk = V6[V_RB_EFF], share * buoy, share * fk
    hydro_qfrc_fluid(
        R, V6[V_NU], qfrc_bias, I[I_QVEL], V6[V_TAU_APP], tau_ext, M_RB, M_A, M_inv,
        V6[V_DL], V6[V_DQ], rb, buoy, V6[V_FLUID], V6[V_AFLUID], fk, qfrc_applied, V6[V_NU_DOT],
    )  # fmt: skip
    if I[I_SEABED] == 1:  # MuJoCo applies the contact itself: not twice
        for i in range(6):
            qfrc_applied[I[I_QVEL] + i] -= qfrc_constraint[I[I_QVEL] + i]
    if ni is not None:
        nav_sample(k, t, V6[V_ETA], V6[V_NU], V6[V_NU_DOT], nf, ni)
    for j in range(n):
        ctrl[act_ids[j]] = VN[N_OUT, j]
    ok = (
        _finite6(VN[N_OUT])
        and _finite6(qfrc_applied)
        and _finite6(V6[V_TAU_CMD])
        and _finite6(internals)
    )
    ok = ok and (I[I_TETHER] == 0 or (_finite6(V6[V_TETHER_F]) and _finite6(V6[V_TAU_TETHER])))
    # full-rate accumulators over the applied steps k = 0 … N−1 (not decimated): energy ∫Σu²dt,
    # total variations (from rest: the previous u and τ start at 0), max |u|
    if k < I[I_NSTEPS]:
        for j in range(n):
            u = VN[N_OUT, j]
            F[F_ENERGY] += u * u * F[F_DT]
            F[F_TV] += abs(u - VN[N_PREV_U, j])
            if abs(u) > F[F_MAXU]:
                F[F_MAXU] = abs(u)
        for i in range(6):
            F[F_TAU_TV] += abs(V6[V_TAU_CMD, i] - V6[V_PREV_TAU, i])
        health_accumulate(k, I, F, VN)
        if surfaced:
            F[F_SURF_STEPS] += 1.0
        if I[I_SEABED] == 1:
            c = seabed_clearance(R, V6[V_ETA], V6[V_HULL], V6[V_SEABED])
            F[F_MIN_CLEAR] = min(F[F_MIN_CLEAR], c)
            if c <= 0.0:
                F[F_CONTACT_STEPS] += 1.0
        if ni is not None:  # the whole run: a filter's consistency is not the transient's
            if I[I_NAV] == 1:
                estimate_accumulate(k, I, F, V6, nf, ni)
    for j in range(n):
        VN[N_PREV_U, j] = VN[N_OUT, j]
    for i in range(6):
        V6[V_PREV_TAU, i] = V6[V_TAU_CMD, i]
    if ok:
        motion_metrics(k, F[F_DT], F[F_LAM], V6)
        station_accumulate(k, I, F, V6)
        if F[F_WAVE_RAMP] > 0.0 and (k + 1e-9) * F[F_DT] >= F[F_WAVE_RAMP]:
            # the RMS after the sea's start-up ramp (rectangle rule from the ramp's end on)
            for i in range(6):
                V6[V_ISE_RAMP, i] += F[F_DT] * V6[V_E, i] * V6[V_E, i]
    # every record_every-th step and the final state; a non-finite step is never recorded
    if ok and (k % I[I_REC_EVERY] == 0 or k == I[I_NSTEPS]):
        if ni is not None:
            if I[I_NAV] == 1 and ni[H_OBS] != OBS_TRUTH:  # the filter's state against the truth
                step_nees(k, F, V6, nf, ni)
        _record(I, F, V6, VN, internals, rec, t, n, TN, nstd)
    return ok


@njit(cache=True)
def step_nees(k, F, V6, nf, ni):
    """The observer's NEES of step k's truth (nav_nees) in F[F_NEES], computed once per step:
    the health accumulator of a control step and the record of the same step share it."""
    if F[F_NEES_K] != k:
        F[F_NEES] = nav_nees(V6[V_ETA], V6[V_NU], nf, ni)
        F[F_NEES_K] = k
    return F[F_NEES]


@njit(cache=True)
def estimate_accumulate(k, I, F, V6, nf, ni):
    """The estimate's health accumulators of applied step k (a [navigation] run, every control
    step of the run; uvdp_mj.simulation.metrics.estimate_health): Σ(η̂ − η)² per DOF, the
    estimate the controller is given at this step against this step's truth (attitude wrapped),
    and the EKF's 9-state NEES of the truth (nav_nees), whose mean is ≈ 9 for a consistent
    filter. On control steps only: there the estimate is of this very step (between them the
    controller holds it, and the hold's lag is not the observer's error)."""
    if k % I[I_CTRL_EVERY] != 0:
        return
    F[F_EST_STEPS] += 1.0
    for i in range(6):
        e = V6[V_ETA_HAT, i] - V6[V_ETA, i]
        if i >= 3:
            e = wrap_angle(e)
        V6[V_EST_SSE, i] += e * e
    if ni[H_OBS] == OBS_EKF:
        q = step_nees(k, F, V6, nf, ni)
        if math.isfinite(q):
            F[F_NEES_SUM] += q
            F[F_NEES_STEPS] += 1.0
        else:
            F[F_NEES_BAD] += 1.0


@njit(cache=True)
def health_accumulate(k, I, F, VN):
    """The health accumulators of applied step k (uvdp_mj.simulation.metrics.health; never decimated).

    Chatter: each applied thrust u_j is low-passed, x_j ← x_j + a·(u_j − x_j) (first order,
    a = 1 − exp(−h/T_c), from rest like the raw total variation), and Σ_j |Δx_j| is added to
    F_TV_LP (the raw Σ_j |Δu_j| is F_TV). Saturation: from step I_TRANSIENT_K on, thruster j is
    at a limit when its motor force (before an efficiency fault; N_MOTOR) is at least
    F_SAT_FRACTION of a non-zero limit (u ≥ f·u_max > 0 or u ≤ f·u_min < 0; asymmetric limits
    as they are); a thruster that is off or stuck is never "at a limit" (it is not the
    controller's). F_SAT_STEPS counts the steps with any thruster at a limit.
    """
    a = F[F_LP_ALPHA]
    post = k >= I[I_TRANSIENT_K]
    f = F[F_SAT_FRACTION]
    any_sat = False
    for j in range(VN.shape[1]):
        d = a * (VN[N_OUT, j] - VN[N_LP, j])
        VN[N_LP, j] += d
        F[F_TV_LP] += abs(d)
        if post:
            kind = VN[N_FKIND, j]
            if kind == FAULT_OFF or kind == FAULT_STUCK:
                continue
            u = VN[N_MOTOR, j]
            hi = VN[N_UMAX, j]
            lo = VN[N_UMIN, j]
            if (hi > 0.0 and u >= f * hi) or (lo < 0.0 and u <= f * lo):
                VN[N_SAT, j] += 1.0
                any_sat = True
    if post:
        F[F_POST_STEPS] += 1.0
        if any_sat:
            F[F_SAT_STEPS] += 1.0


@njit(cache=True)
def t200_thrusters(VN):
    """One physics step of every t200 thruster (VN[N_MODEL] == MODEL_T200); others untouched.

    The desired thrust F* (N_THRUST_CMD: the allocation's, within the asymmetric limits, or the
    controller's own) → the command u ∈ [−1, 1] (N_UCMD) → the static thrust F(u) of the curve with
    its hard dead-band (N_FSTATIC) → the rotor dynamics (N_AD…N_X) → the delivered thrust, kept
    within the limits (N_MOTOR) → the fault (N_OUT), as in plant.thruster_update. The map F* → u:

    * N_MAP = 0: the inverse curve, u = t200_command(clip(F*)): the dead-band is compensated by the
      model, F(u) = F* (a thrust command meets no dead-zone);
    * N_MAP = 1 (plant.deadzone.level = "thruster"): the loop inverts the curve's shape but not its
      dead-band: u = t200_command(clip(DZ(F*))) with DZ eq. 26 of edges D± = d·F_max± (the
      linear-equivalent dead-band, ThrusterSpec.deadzone_lower/upper), and u = d·F*/D± inside
      them; so F(u) = clip(DZ(F*)): a thrust command meets exactly eq. 26 with the t200's
      dead-band thrust, the same order as a linear thruster's (dead-zone, then the limits).
    """
    for j in range(VN.shape[1]):
        if VN[N_MODEL, j] != MODEL_T200:
            continue
        lo = VN[N_UMIN, j]
        hi = VN[N_UMAX, j]
        fc = VN[N_THRUST_CMD, j]
        d = VN[N_TD, j]
        kp = VN[N_TKP, j]
        kn = VN[N_TKN, j]
        if VN[N_MAP, j] == 0.0:
            u = t200_command(min(max(fc, lo), hi), d, kp, kn)
        else:  # eq. 26 with the dead-band thrust D± = d·F_max± (the loop does not invert it)
            dlo = d * lo
            dhi = d * hi
            f = min(max(deadzone(fc, dlo, dhi), lo), hi)
            if f != 0.0:
                u = t200_command(f, d, kp, kn)
            elif fc >= 0.0:
                u = d * fc / dhi if dhi > 0.0 else 0.0
            else:
                u = -d * fc / dlo if dlo < 0.0 else 0.0
        VN[N_UCMD, j] = u
        fs = t200_thrust(u, d, kp, kn)
        VN[N_FSTATIC, j] = fs
        x0 = VN[N_X, j]
        x1 = VN[N_X + 1, j]
        x2 = VN[N_X + 2, j]
        y = VN[N_DD, j] * fs
        for a in range(3):
            s = VN[N_BD + a, j] * fs
            s += VN[N_AD + 3 * a, j] * x0
            s += VN[N_AD + 3 * a + 1, j] * x1
            s += VN[N_AD + 3 * a + 2, j] * x2
            VN[N_X + a, j] = s
            y += VN[N_CD + a, j] * s
        y = min(max(y, lo), hi)
        kind = VN[N_FKIND, j]
        if kind == FAULT_OFF:
            for a in range(3):
                VN[N_X + a, j] = 0.0
            VN[N_MOTOR, j] = 0.0
            VN[N_OUT, j] = 0.0
        elif kind == FAULT_STUCK:
            VN[N_MOTOR, j] = VN[N_FVAL, j]
            VN[N_OUT, j] = VN[N_FVAL, j]
        elif kind == FAULT_EFFICIENCY:
            VN[N_MOTOR, j] = y
            VN[N_OUT, j] = VN[N_FVAL, j] * y
        else:
            VN[N_MOTOR, j] = y
            VN[N_OUT, j] = y


@njit(cache=True)
def motion_metrics(k, h, lam, V6):
    """The tracking metrics of the motion, at every physics step k = 0 … N (never decimated).

    e = y_ref − η (angles wrapped), z = ė + λe (eq. 7) of the true state; IAE = ∫|e|dt and
    ISE = ∫e²dt by the trapezoid rule over the steps; the last step outside the settling band
    (|y_d − η| vs V_SETTLE_BAND) and outside the z band (|z| vs V_Z_BAND).
    """
    for i in range(6):
        e = V6[V_REF, i] - V6[V_ETA, i]
        d = V6[V_YD, i] - V6[V_ETA, i]
        if i >= 3:
            e = wrap_angle(e)
            d = wrap_angle(d)
        z = (V6[V_REF_DOT, i] - V6[V_ETA_DOT, i]) + lam * e
        if k > 0:
            e0 = V6[V_E, i]
            V6[V_IAE, i] += 0.5 * h * (abs(e0) + abs(e))
            V6[V_ISE, i] += 0.5 * h * (e0 * e0 + e * e)
        V6[V_E, i] = e
        V6[V_Z, i] = z
        V6[V_ED, i] = d
        if not abs(d) <= V6[V_SETTLE_BAND, i]:
            V6[V_LAST_OUT, i] = k
        if not abs(z) <= V6[V_Z_BAND, i]:
            V6[V_LAST_OUT_Z, i] = k


@njit(cache=True)
def _record(I, F, V6, VN, internals, rec, t, n, TN, nstd):
    """Record row I[I_ROW]: state.RECORD's columns in order, from its constant slot tuples (the
    base ones, the tether's, the navigation's), then the controller's internals."""
    r = I[I_ROW]
    if r >= rec.shape[0]:
        return
    row = rec[r]
    c = _record_columns(REC_BASE, row, 0, t, F, V6, VN, n, nstd)
    if TN is not None:  # a tethered run (optional_args)
        if I[I_TETHER] == 1:
            c = _record_columns(REC_TETHER, row, c, t, F, V6, VN, n, nstd)
            pos = TN[0]  # the nodes (state.RECORD's tether_shape), x₀ y₀ z₀ x₁ …
            for j in range(pos.shape[0]):
                for i in range(3):
                    row[c + 3 * j + i] = pos[j, i]
            c += 3 * pos.shape[0]
    if I[I_NAV] == 1:
        c = _record_columns(REC_NAV, row, c, t, F, V6, VN, n, nstd)
    for j in range(internals.shape[0]):
        row[c + j] = internals[j]
    I[I_ROW] = r + 1


@njit(cache=True)
def _record_columns(groups, row, c, t, F, V6, VN, n, nstd):
    """Write the columns of ``groups`` (state._groups: block code, slot, width; −1 one per
    thruster) into ``row`` from column c on; returns the next column."""
    for g in groups:
        code, s, w = g[0], g[1], g[2]
        if code == K_T:
            row[c] = t
            c += 1
        elif code == K_V6:
            for i in range(w):
                row[c + i] = V6[s, i]
            c += w
        elif code == K_VN:
            for j in range(n):
                row[c + j] = VN[s, j]
            c += n
        elif code == K_F:
            row[c] = F[s]
            c += 1
        elif code == K_U:  # a t200's u (VN[s] = N_UCMD), a linear thruster's thrust command
            for j in range(n):
                row[c + j] = VN[s, j] if VN[N_MODEL, j] == MODEL_T200 else VN[N_THRUST_CMD, j]
            c += n
        else:  # K_STD: the navigation block's 1σ
            for i in range(w):
                row[c + i] = nstd[s + i]
            c += w
    return c


@njit(cache=True)
def after_step(I, V6, Phi):
    """Stage 6: advance the reference pre-filter to t_{k+1}."""
    prefilter_step(Phi, V6[V_ZETA], V6[V_OMEGA], V6[V_YD], V6[V_REF], V6[V_REF_DOT], V6[V_REF_DDOT])
    I[I_K] += 1


@njit(cache=True)
def state_ok(qpos, qvel, I, F):
    """Checked before every step (so MuJoCo never sees, and silently resets, a bad state)."""
    q0, v0 = I[I_QPOS], I[I_QVEL]
    for i in range(7):
        x = qpos[q0 + i]
        if not math.isfinite(x):
            I[I_STATUS] = ST_NONFINITE
            return False
        if i < 3 and abs(x) > F[F_POS_LIMIT]:
            I[I_STATUS] = ST_EXPLODED
            return False
    for i in range(6):
        x = qvel[v0 + i]
        if not math.isfinite(x):
            I[I_STATUS] = ST_NONFINITE
            return False
        if abs(x) > F[F_VEL_LIMIT]:
            I[I_STATUS] = ST_EXPLODED
            return False
    return True


# nogil: N environments can step their own (model, data) in threads (uvdp_mj.envs.vector)
@njit(cache=True, nogil=True)
def _compiled_chunk(
    mp,
    dp,
    k_end,
    qpos,
    qvel,
    qfrc_bias,
    qfrc_applied,
    qfrc_constraint,
    ctrl,
    I,
    F,
    V6,
    VN,
    M_RB,
    M_A,
    M_inv,
    tam,
    B_eff,
    B_pinv,
    r_b,
    v_current,
    Phi,
    waypoints,
    faults,
    noise,
    act_ids,
    R,
    J,
    obs,
    cmd,
    internals,
    cparams,
    cstate,
    rec,
    TN,
    TF,
    TT,
    nf,
    ni,
    nstd,
):
    """Steps I[I_K] .. k_end−1; when k_end = n_steps also the final evaluation (no step) at n_steps."""
    n_steps = I[I_NSTEPS]
    while I[I_K] <= k_end:
        k = I[I_K]
        if not state_ok(qpos, qvel, I, F):
            return
        _mj_step1(mp, dp)
        run = pre_control(
            qpos, qvel, I, F, V6, VN, faults, waypoints, noise, tam, B_eff, B_pinv, R, J, obs, nf,
            ni, nstd,
        )  # fmt: skip
        if I[I_STATUS] != ST_OK:
            return
        if run:
            controller_step(
                I[I_KIND], I[I_KADDR], k * F[F_DT], obs, J, cparams, cstate, cmd, internals
            )
        ok = post_control(
            run, qfrc_bias, qfrc_applied, qfrc_constraint, ctrl, I, F, V6, VN, M_RB, M_A, M_inv, tam, B_eff,
            B_pinv, r_b, v_current, act_ids, R, cmd, internals, rec, TN, TF, TT, nf, ni, nstd,
        )  # fmt: skip
        if not ok:
            I[I_STATUS] = ST_NONFINITE
            return
        if k == n_steps:
            return
        _mj_step2(mp, dp)
        after_step(I, V6, Phi)
        if I[I_K] == k_end and k_end < n_steps:
            return


def optional_args(L: LoopData) -> tuple:
    """(TN, TF, TT, nf, ni) for pre_control/post_control: the tether's arrays, or None without a
    [plant.tether] (I_TETHER = 0), and the navigation block's, or None without a [navigation]
    (I_NAV = 0). numba prunes every branch on ``TN is None`` / ``ni is None``, so the loop of a
    run compiles only the parts it uses: without navigation and tether it leaves out the
    observers' and the tether's kernels, 40 % of the compile time of the loop with both. A run
    with them compiles its own specialisation (once: the cache keeps each)."""
    tether = (L.TN, L.TF, L.TT) if L.I[I_TETHER] == 1 else (None, None, None)
    return (*tether, *((L.nf, L.ni) if L.I[I_NAV] == 1 else (None, None)))


def _compiled_args(model, data, L: LoopData, k_end: int) -> tuple:
    TN, TF, TT, nf, ni = optional_args(L)
    # fmt: off
    return (
        model._address, data._address, k_end, data.qpos, data.qvel, data.qfrc_bias,
        data.qfrc_applied, data.qfrc_constraint, data.ctrl, L.I, L.F, L.V6, L.VN, L.M_RB, L.M_A, L.M_inv, L.tam,
        L.B_eff, L.B_pinv, L.r_b, L.v_current, L.Phi, L.waypoints, L.faults, L.noise, L.act_ids,
        L.R, L.J, L.obs, L.cmd, L.internals, L.cparams, L.cstate, L.rec, TN, TF, TT,
        nf, ni, L.nstd,
    )
    # fmt: on


def compiled_loop_cached(L: LoopData | None = None) -> bool:
    """Whether the on-disk cache (``_jit_cache``) already holds a compiled closed loop for this
    version of the sources — with ``L``, the specialisation its run needs (with or without
    [navigation] and a tether, ``optional_args``) — else the next compiled run first compiles it (``uvdp bench
    --cold`` measures how long)."""
    import pickle

    from uvdp_mj.core._jit_cache import CACHE_DIR

    found = False
    for index in CACHE_DIR.glob("*/loop._compiled_chunk-*.nbi"):
        found = True
        if L is None:
            return True
        try:  # numba's index: a pickled version, then the pickled (stamp, {(signature, …): …})
            with open(index, "rb") as f:
                pickle.load(f)
                _, overloads = pickle.loads(f.read())
            nav, tether = L.I[I_NAV] == 1, L.I[I_TETHER] == 1
            for key in overloads:  # (…, TN, TF, TT, nf, ni, nstd): None where the run has none
                sig = key[0]
                if (str(sig[-2]) != "none") == nav and (str(sig[-6]) != "none") == tether:
                    return True
        except Exception:  # an index numba may read differently: say it is there
            return True
    return found and L is None


def prepare_compiled(model, data, L: LoopData) -> None:
    """Compile (or load from the on-disk cache) the loop for these argument types, without
    running it, so that the run's wall time measures the loop only."""
    from numba import typeof

    _compiled_chunk.compile(tuple(typeof(a) for a in _compiled_args(model, data, L, 0)))


def run_compiled(model, data, L: LoopData, k_end: int) -> None:
    """Advance the compiled loop to step k_end (one numba call; MuJoCo through its C API)."""
    _compiled_chunk(*_compiled_args(model, data, L, k_end))


def step_begin(model, data, L: LoopData) -> bool | None:
    """The first half of physics step k = I[I_K] called from Python (the compiled chunk's
    order): the state check, ``mj_step1``, ``pre_control`` — on a control step the navigation
    block delivers its pending samples and the observation is filled. None when the run stops
    here (a bad state, a non-finite estimate), else whether the controller is due."""
    if not state_ok(data.qpos, data.qvel, L.I, L.F):
        return None
    mujoco.mj_step1(model, data)
    nf, ni = optional_args(L)[3:]
    run = pre_control(
        data.qpos, data.qvel, L.I, L.F, L.V6, L.VN, L.faults, L.waypoints, L.noise, L.tam,
        L.B_eff, L.B_pinv, L.R, L.J, L.obs, nf, ni, L.nstd,
    )  # fmt: skip
    if L.I[I_STATUS] != ST_OK:
        return None
    return bool(run)


def step_finish(model, data, L: LoopData, run: bool) -> bool:
    """The second half of a begun step with the command in ``L.cmd``: ``post_control``
    (thrusters, hydrodynamics, the sensors' samples, recording), then ``mj_step2`` and the
    reference's step — except after the final evaluation (k = n_steps). False when the run
    stops here (something non-finite, or the final evaluation)."""
    k = int(L.I[I_K])
    TN, TF, TT, nf, ni = optional_args(L)
    ok = post_control(
        run, data.qfrc_bias, data.qfrc_applied, data.qfrc_constraint, data.ctrl, L.I, L.F, L.V6, L.VN, L.M_RB,
        L.M_A, L.M_inv, L.tam, L.B_eff, L.B_pinv, L.r_b, L.v_current, L.act_ids, L.R, L.cmd,
        L.internals, L.rec, TN, TF, TT, nf, ni, L.nstd,
    )  # fmt: skip
    if not ok:
        L.I[I_STATUS] = ST_NONFINITE
        return False
    if k == int(L.I[I_NSTEPS]):
        return False
    mujoco.mj_step2(model, data)
    after_step(L.I, L.V6, L.Phi)
    return True


def run_python(model, data, L: LoopData, k_end: int, controller, internal_names) -> None:
    """The same steps with a Python plug-in controller (``controller.step(Observation)``)."""
    from uvdp_mj.control.controller import Observation

    n_steps = int(L.I[I_NSTEPS])
    while L.I[I_K] <= k_end:
        k = int(L.I[I_K])
        run = step_begin(model, data, L)
        if run is None:
            return
        if run:
            o = L.obs
            obs = Observation(
                t=k * L.F[F_DT], eta=o[0:6].copy(), eta_dot=o[6:12].copy(), nu=o[12:18].copy(),
                y_ref=o[18:24].copy(), y_ref_dot=o[24:30].copy(), y_ref_ddot=o[30:36].copy(),
                J=L.J.copy(),
            )  # fmt: skip
            L.cmd[:] = controller.step(obs)
            if internal_names:
                vals = controller.internals()
                L.internals[:] = np.concatenate([np.ravel(vals[nm]) for nm in internal_names])
        if not step_finish(model, data, L, run):
            return
        if L.I[I_K] == k_end and k_end < n_steps:
            return


def tether_arrays(n_segments: int = 0, n_profile: int = 0):
    """(TN, TF, TT) zero-filled for a tether of n_segments (0: the placeholders of no tether) and
    a current depth profile of n_profile rows."""
    n1 = n_segments + 1 if n_segments else 2
    TF = np.zeros(T_TENSION + max(n_segments, 1) + 2 * n_profile)
    TF[T_CUR0] = 1.0
    return np.zeros((6, n1, 3)), TF, np.zeros((1, 4))


@njit(cache=True)
def tether_physics(k, t, I, F, V6, R, TN, TF, TT):
    """One physics step of the tether at t_k (post_control, after ocean_step, before the Fossen
    solve): the fluid at the nodes, the lumped-mass step from t_k to t_k+1 with the attach point
    driven by the vehicle's state at t_k (R from qpos, η, ν), and V6[V_TETHER_F] (the force at the
    attach point, NED), V6[V_TAU_TETHER] (its body-frame wrench), V6[V_TAU_EXT] = τ_dist + wrench.

    The fluid at the nodes: the current (the one the vehicle sees at this step: constant or
    Gauss–Markov; with a [plant.current] depth profile, velocity × factor at each node's depth,
    the vehicle seeing the factor of its initial depth, TF[T_CUR0]) set at every node each step;
    with waves, current + the Airy
    particle velocity at each node (tether.fluid_at_nodes), re-evaluated every
    I[I_TETHER_FLUID_EVERY] steps and held in between (its cost is that of the wave kinematics
    per node: ≈ 120 µs for 100 components × 21 nodes).
    """
    pos = TN[0]
    vel = TN[1]
    fluid = TN[2]
    n1 = pos.shape[0]
    nw = I[I_WAVES]
    npr = I[I_TETHER_PROFILE]
    prof = TF[T_TENSION + n1 - 1 : T_TENSION + n1 - 1 + 2 * npr]
    cur = TF[T_CUR : T_CUR + 3]
    for i in range(3):
        cur[i] = V6[V_FLUID, i] - (V6[V_WVEL, i] if nw > 0 else 0.0)
    if (
        npr > 0
    ):  # the vehicle's current is velocity × factor(z₀): the nodes see velocity × factor(z)
        f0 = TF[T_CUR0]
        for i in range(3):
            cur[i] = cur[i] / f0 if f0 != 0.0 else 0.0
    if nw == 0:
        for j in range(n1):
            s = _profile_factor(prof, npr, pos[j, 2])
            for i in range(3):
                fluid[j, i] = cur[i] * s
    elif k % I[I_TETHER_FLUID_EVERY] == 0:
        off = I[I_OCEAN]
        fluid_at_nodes(
            pos, t, cur, F[off : off + nw], F[off + nw : off + 2 * nw],
            F[off + 2 * nw : off + 3 * nw], F[off + 3 * nw : off + 4 * nw],
            F[off + 4 * nw : off + 5 * nw], F[off + 5 * nw : off + 6 * nw], F[F_WAVE_DEPTH],
            F[F_WAVE_RAMP], fluid, TN[3],
        )  # fmt: skip
        for j in range(n1):
            s = _profile_factor(prof, npr, pos[j, 2]) - 1.0
            for i in range(3):
                fluid[j, i] += cur[i] * s
    vw = TF[T_VW : T_VW + 3]
    for i in range(3):  # the vehicle's world velocity R ν[:3] (= qvel[:3])
        vw[i] = R[i, 0] * V6[V_NU, 0] + R[i, 1] * V6[V_NU, 1] + R[i, 2] * V6[V_NU, 2]
    r_a = TF[T_RA : T_RA + 3]
    ap = TF[T_ANCHOR_P : T_ANCHOR_P + 3]
    av = TF[T_ANCHOR_V : T_ANCHOR_V + 3]
    bp = TF[T_ATTACH_P : T_ATTACH_P + 3]
    bv = TF[T_ATTACH_V : T_ATTACH_V + 3]
    anchor_state(TT, t, ap, av)
    attach_point(R, V6[V_ETA, :3], vw, V6[V_NU, 3:], r_a, bp, bv)
    f = V6[V_TETHER_F]
    tether_step(
        pos, vel, fluid, TF[T_P : T_P + P_SIZE], ap, av, bp, bv, F[F_DT], f, TN[3:6],
        TF[T_TENSION : T_TENSION + n1 - 1],
    )  # fmt: skip
    body_wrench(R, r_a, f, V6[V_TAU_TETHER])
    for i in range(6):
        V6[V_TAU_EXT, i] = V6[V_TAU_DIST, i] + V6[V_TAU_TETHER, i]
    if k < I[I_NSTEPS]:
        fn = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        ta = V6[V_TAU_APP]
        TF[T_FMAX] = max(TF[T_FMAX], fn)
        TF[T_FINT] += fn * F[F_DT]
        TF[T_UINT] += math.sqrt(ta[0] * ta[0] + ta[1] * ta[1] + ta[2] * ta[2]) * F[F_DT]


@njit(cache=True)
def _profile_factor(prof, n, z):
    """The depth profile's factor at z: prof = [z₀, f₀, z₁, f₁, …] (n rows), piecewise linear,
    held beyond the ends; 1 without a profile (n = 0)."""
    if n == 0:
        return 1.0
    if z <= prof[0]:
        return prof[1]
    for r in range(1, n):
        z1 = prof[2 * r]
        if z <= z1:
            z0 = prof[2 * r - 2]
            a = (z - z0) / (z1 - z0)
            return prof[2 * r - 1] + a * (prof[2 * r + 1] - prof[2 * r - 1])
    return prof[2 * n - 1]
