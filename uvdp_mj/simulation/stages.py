"""Each stage of one closed-loop step repeated on a loop's state (``uvdp bench``'s ``stages_us``).

The stages are ``loop._compiled_chunk``'s own calls, with its arguments (``loop._compiled_args``),
so that the benchmark times what the loop runs (``uvdp_mj.studies.bench.stages``).
"""

from __future__ import annotations

from numba import njit

from uvdp_mj.controllers.kernels import controller_step
from uvdp_mj.physics.allocation import allocate
from uvdp_mj.physics.plant import hydro_qfrc, thruster_update, wrench_of
from uvdp_mj.simulation.loop import _mj_step1, _mj_step2, pre_control
from uvdp_mj.simulation.state import (
    F_BUOY,
    F_DT,
    I_K,
    I_KADDR,
    I_KIND,
    I_QVEL,
    N_DZ_HI,
    N_DZ_LO,
    N_FKIND,
    N_FVAL,
    N_LAG,
    N_MOTOR,
    N_OUT,
    N_THRUST_CMD,
    N_UMAX,
    N_UMIN,
    V_DL,
    V_DQ,
    V_NU,
    V_NU_DOT,
    V_TAU_APP,
    V_TAU_DIST,
)  # fmt: skip

STAGES = ("mujoco", "pre_control", "controller", "allocation", "thrusters", "hydrodynamics")


@njit(cache=True)
def stage_repeat(stage, reps, mp, dp, k_end, qpos, qvel, qfrc_bias, qfrc_applied, qfrc_constraint, ctrl,
           I, F, V6, VN,
           M_RB, M_A, M_inv, tam, B_eff, B_pinv, r_b, v_current, Phi, waypoints, faults, noise,
           act_ids, R, J, obs, cmd, internals, cparams, cstate, rec, TN, TF, TT, nf, ni,
           nstd):  # fmt: skip
    """Repeat one stage of ``loop._compiled_chunk`` ``reps`` times (arguments as there)."""
    t = I[I_K] * F[F_DT]
    for _ in range(reps):
        if stage == 0:
            _mj_step1(mp, dp)
            _mj_step2(mp, dp)
        elif stage == 1:
            pre_control(
                qpos, qvel, I, F, V6, VN, faults, waypoints, noise, tam, B_eff, B_pinv, R, J, obs,
                nf, ni, nstd,
            )  # fmt: skip
        elif stage == 2:
            controller_step(I[I_KIND], I[I_KADDR], t, obs, J, cparams, cstate, cmd, internals)
        elif stage == 4:
            thruster_update(
                VN[N_THRUST_CMD], VN[N_DZ_LO], VN[N_DZ_HI], VN[N_UMIN], VN[N_UMAX],
                VN[N_LAG], VN[N_FKIND], VN[N_FVAL], VN[N_MOTOR], VN[N_OUT],
            )  # fmt: skip
            wrench_of(tam, VN[N_OUT], V6[V_TAU_APP])
        elif stage == 5:
            hydro_qfrc(
                R, V6[V_NU], qfrc_bias, I[I_QVEL], V6[V_TAU_APP], V6[V_TAU_DIST], M_RB,
                M_A, M_inv, V6[V_DL], V6[V_DQ], r_b, F[F_BUOY], v_current, qfrc_applied,
                V6[V_NU_DOT],
            )  # fmt: skip


@njit(cache=True)
def allocation_repeat(taus, reps, B_eff, B_pinv, lo, hi, out):
    """Allocate each row of ``taus`` (cycling) ``reps`` times; returns how many saturated."""
    sat = 0
    for r in range(reps):
        sat += allocate(taus[r % taus.shape[0]], B_eff, B_pinv, lo, hi, out)
    return sat
