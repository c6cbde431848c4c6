"""The loop state's schema: every slot of every block, what the record holds, what a run accumulates.

The compiled loop keeps its state in flat arrays (``loop.LoopData``): ``I`` (int64 scalars), ``F``
(float64 scalars, then the ocean and station-keeping blocks), ``V6`` (rows of 6), ``VN`` (rows of
n, one entry per thruster), the tether's ``TF`` and the (nf, 7) fault table. Every slot of every
one is declared here, once, through ``slots.Slots`` (one integer per name, folded by numba into
the compiled code), in one fixed order (the on-disk kernel cache depends on it).

From the slots two tables say what leaves the loop, and everything else is derived from them:

* ``RECORD`` — the record's columns, in order (name, block, slot, width, unit, meaning, when):
  ``record_layout``, ``record_columns``, the Result's arrays and their columns
  (``result.ARRAYS``/``COLUMNS``/``TETHER_ARRAYS``/``NAV_ARRAYS``), the output estimate
  (``record_size.output_bytes``), the time-series reference page, and the constant slot tuples
  ``_record`` writes from (``REC_BASE``, ``REC_TETHER``, ``REC_NAV``).
* ``ACCUM`` — the full-rate accumulators a Result carries (``Result.accum``), with
  ``STATION``/``STATION_FAULT`` for the station-keeping block (``station_accum`` flattens it,
  ``metrics.station_from_accum`` folds it back).

A new recorded vector is one ``RECORD`` line plus its write in the kernel (a new block code only
if it reads an array the kernel does not yet pass); a new accumulator is its slot here, its
update in the kernel and one ``ACCUM`` line. ``LoopView`` reads a run's state by name for the
layers above (environments, the benchmark, the bridge): nothing outside ``simulation/`` indexes
the arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uvdp_mj.physics.tether_layout import P_SIZE
from uvdp_mj.simulation.slots import Slots

_I, _F, _V, _N = Slots("I"), Slots("F"), Slots("V6"), Slots("VN")

_I, _F, _V, _N = Slots("I"), Slots("F"), Slots("V6"), Slots("VN")

# the run (assembly.run): MuJoCo's qpos/qvel addresses of the free body, the control and record
# periods in steps, the run's length, its status (ST_*), the step k, the record's next row, the
# control step of row 0 of the noise window (refilled between chunks, so memory does not grow
# with the duration)
I_QPOS, I_QVEL, I_CTRL_EVERY, I_REC_EVERY, I_NSTEPS, I_STATUS, I_K, I_ROW, I_NOISE_BASE = _I.take(
    "run", "QPOS QVEL CTRL_EVERY REC_EVERY NSTEPS STATUS K ROW NOISE_BASE"
)
F_DT, F_POS_LIMIT, F_VEL_LIMIT, F_PSI_PREV = _F.take("run", "DT POS_LIMIT VEL_LIMIT PSI_PREV")
# the controller (assembly.controller): its kernel's kind (−1: Python step), command size, 1 if it
# commands thrusts, its internals' size; a plug-in's kernel (I_KIND = KIND_PLUGIN) through the
# address of its C wrapper (kernels.plugin_cfunc), data rather than code, so the compiled loop's
# cache does not depend on the plug-in (0: none); its command and the previous one
I_KIND, I_NCMD, I_THRUST_CMD, I_NINT, I_KADDR = _I.take(
    "controller", "KIND NCMD THRUST_CMD NINT KADDR"
)
V_TAU_CMD, V_PREV_TAU = _V.take("controller", "TAU_CMD PREV_TAU")
# the reference (assembly.reference): the pre-filter's ζ, ω (eq. 6), its state y_d, ẏ_d, ÿ_d, the
# active set-point and waypoint
V_ZETA, V_OMEGA, V_REF, V_REF_DOT, V_REF_DDOT, V_YD = _V.take(
    "reference", "ZETA OMEGA REF REF_DOT REF_DDOT YD"
)
I_WP = _I.take("reference", "WP")
# the plant (assembly.plant): Fossen's D_l, D_q, the sinusoidal disturbance, the buoyancy B, the
# body state η, ν, η̇ = J(η)ν, ν̇, the applied and disturbance wrenches, and the fluid at the vehicle
# origin this step (NED, first 3 entries): velocity (current + waves), the waves' local
# acceleration, and the waves' velocity alone (scratch)
F_DIST_OMEGA, F_DIST_PHASE, F_BUOY = _F.take("plant", "DIST_OMEGA DIST_PHASE BUOY")
V_DL, V_DQ, V_DIST, V_TAU_APP, V_TAU_DIST = _V.take("plant", "DL DQ DIST TAU_APP TAU_DIST")
V_ETA, V_NU, V_ETA_DOT, V_NU_DOT = _V.take("plant", "ETA NU ETA_DOT NU_DOT")
V_FLUID, V_AFLUID, V_WVEL = _V.take("plant", "FLUID AFLUID WVEL")
# the sensors' shorthand ([plant.sensors]; assembly.sensors): the measured η, η̇, ν
V_ETA_MEAS, V_ETA_DOT_MEAS, V_NU_MEAS = _V.take("sensors", "ETA_MEAS ETA_DOT_MEAS NU_MEAS")
# the thrusters and allocation (assembly.thrusters): 1 for the DOF-level dead-zone of eq. 26 (its
# bounds and the wrench after it), 1 to re-allocate after a fault, the next fault's row, 1 if any
# thruster saturated, 1 if any thruster is a t200 (t200_thrusters runs after thruster_update)
I_DOF_DZ, I_REALLOC, I_FAULT, I_SATURATED, I_T200 = _I.take(
    "thrusters", "DOF_DZ REALLOC FAULT SATURATED T200"
)
F_T_FAIL = _F.take("thrusters", "T_FAIL")
# the faults detected so far (_apply_faults: a fault hits the thrusters at its onset, the
# allocation learns of it detect_after later)
I_FAULT_DET = _I.take("thrusters", "FAULT_DET")
V_DOF_LO, V_DOF_HI, V_TAU_DZ = _V.take("thrusters", "DOF_LO DOF_HI TAU_DZ")
N_UMIN, N_UMAX, N_DZ_LO, N_DZ_HI, N_LAG, N_THRUST_CMD, N_MOTOR, N_OUT = _N.take(
    "thrusters", "UMIN UMAX DZ_LO DZ_HI LAG THRUST_CMD MOTOR OUT"
)
N_FKIND, N_FVAL, N_LO, N_HI, N_EFF, N_PREV_U = _N.take("thrusters", "FKIND FVAL LO HI EFF PREV_U")
# t200 thrusters (uvdp_mj.physics.thruster_models; rows unused by linear thrusters): the model
# code, the thrust → command map (0: the inverse curve, 1: u = F/F_max, the dead-band left to the
# controller), the curve's d, k₊, k₋, the command u and the static thrust F(u) of this step, and
# the exactly discretised rotor dynamics x ← Ad x + Bd F(u), y = C x + D F(u) (Ad row-major,
# NSTATE = 3 states)
N_MODEL, N_MAP, N_TD, N_TKP, N_TKN, N_UCMD, N_FSTATIC, N_DD = _N.take(
    "thrusters", "MODEL MAP TD TKP TKN UCMD FSTATIC DD"
)
N_AD, N_BD, N_CD, N_X = _N.take("thrusters", "AD:9 BD:3 CD:3 X:3")
# each thruster's site (body frame, m): above the free surface it delivers no thrust
N_TPOS = _N.take("thrusters", "TPOS:3")
# the ocean (assembly.ocean; uvdp_mj.physics.ocean, ocean_step): number of wave components (0: no
# waves), 1 if the current is a Gauss–Markov process, its counter-based RNG key (the uint64's
# bits), and the offset in F of the ocean block (below); water depth (m, inf = deep), start-up
# ramp (s), the displaced mass ρ∇ = B/g of the Froude–Krylov force (kg), the elevation at the
# vehicle's horizontal position this step (m)
I_WAVES, I_CUR_GM, I_CUR_KEY, I_OCEAN = _I.take("ocean", "WAVES CUR_GM CUR_KEY OCEAN")
F_WAVE_DEPTH, F_WAVE_RAMP, F_FK_MASS, F_WAVE_ETA = _F.take(
    "ocean", "WAVE_DEPTH WAVE_RAMP FK_MASS WAVE_ETA"
)
# the sea's bounds (assembly.bounds; uvdp_mj.physics.plant hull_extent, submerged_buoyancy,
# seabed_clearance): 1 with the free surface at z = 0 (plant.surface), 1 with the seabed's contact
# plane ([plant.seabed]); the hull's box in the body frame (centre, half sizes: m), the seabed
# plane (its unit normal into the water, NED, and its z under the world origin), the centre of
# buoyancy of this step's submerged part (scratch), the last step's contact wrench (body frame)
# and τ_ext + it (scratch); full-rate accumulators over the applied steps: steps with the hull
# through the surface, steps in contact with the seabed, the hull's least clearance (m)
I_SURFACE, I_SEABED = _I.take("bounds", "SURFACE SEABED")
V_HULL, V_SEABED, V_RB_EFF, V_TAU_C, V_TAU_SUM = _V.take(
    "bounds", "HULL SEABED RB_EFF TAU_C TAU_SUM"
)
F_SURF_STEPS, F_CONTACT_STEPS, F_MIN_CLEAR = _F.take("bounds", "SURF_STEPS CONTACT_STEPS MIN_CLEAR")
# full-rate motion metrics (assembly.metrics; SI, rad): the z-criterion's λ, energy, thrust TV,
# max |u|, wrench TV; e and z of this step, ∫|e|dt and ∫e²dt (trapezoid), the settling and z
# bands, the last step k outside each band (−1: never), ∫e² dt from the end of the waves' start-up
# ramp on (rms_error_after_ramp)
F_LAM, F_ENERGY, F_TV, F_MAXU, F_TAU_TV = _F.take("metrics", "LAM ENERGY TV MAXU TAU_TV")
V_E, V_Z, V_IAE, V_ISE, V_SETTLE_BAND, V_Z_BAND, V_LAST_OUT, V_LAST_OUT_Z = _V.take(
    "metrics", "E Z IAE ISE SETTLE_BAND Z_BAND LAST_OUT LAST_OUT_Z"
)
V_ISE_RAMP = _V.take("metrics", "ISE_RAMP")
# this step's error from the set-point y_d − η (attitude wrapped; motion_metrics, read by
# station_accumulate)
V_ED = _V.take("metrics", "ED")
# the station-keeping block (station_accumulate; metrics.steady_state, metrics.fault_recovery): its
# offset in F (after the ocean block; station_block builds it)
I_STATION = _I.take("metrics", "STATION")
# health (assembly.health; uvdp_mj.simulation.metrics.health): the first physics step after the
# transient; the low-pass coefficient a = 1 − exp(−h/T_c) of the chatter filter, the total
# variation of the low-passed thrust, the steps after the transient with any thruster at a limit,
# the steps after the transient, and the "at a limit" fraction (0.999); per thruster the
# low-passed applied thrust (chatter filter state) and the steps at a limit after the transient
I_TRANSIENT_K = _I.take("health", "TRANSIENT_K")
F_LP_ALPHA, F_TV_LP, F_SAT_STEPS, F_POST_STEPS, F_SAT_FRACTION = _F.take(
    "health", "LP_ALPHA TV_LP SAT_STEPS POST_STEPS SAT_FRACTION"
)
N_LP, N_SAT = _N.take("health", "LP SAT")
# the tether ([plant.tether]; assembly.tether, tether_physics): 1 if present, its segments N, the
# fluid at its nodes re-evaluated every I_TETHER_FLUID_EVERY physics steps when there are waves
# (else every step), rows of the current's depth profile in TF after the tensions (0: none);
# τ_dist + its wrench (what hydro_qfrc_fluid gets), its body-frame wrench about the body origin,
# and the force it applies at the attach point (world NED, first 3 entries)
I_TETHER, I_TETHER_N, I_TETHER_FLUID_EVERY, I_TETHER_PROFILE = _I.take(
    "tether", "TETHER TETHER_N TETHER_FLUID_EVERY TETHER_PROFILE"
)
V_TAU_EXT, V_TAU_TETHER, V_TETHER_F = _V.take("tether", "TAU_EXT TAU_TETHER TETHER_F")
# navigation ([navigation]; assembly.navigation, uvdp_mj.navigation.loopkernels): 1 if the record
# carries η̂, ν̂, σ, NEES; the EKF's NEES of the recorded step's truth (NaN for other observers, 0
# for truth); the observer's estimate η̂, ν̂ of the last control step (held in between)
I_NAV = _I.take("navigation", "NAV")
F_NEES = _F.take("navigation", "NEES")
V_ETA_HAT, V_NU_HAT = _V.take("navigation", "ETA_HAT NU_HAT")
# the estimate's health (estimate_accumulate, every control step of the run): the control steps
# counted and Σ(η̂ − η)² per DOF (attitude wrapped); the EKF's NEES summed over them and their count (a NaN NEES — P not positive definite — is counted apart)
F_EST_STEPS, F_NEES_SUM, F_NEES_STEPS, F_NEES_BAD = _F.take(
    "navigation", "EST_STEPS NEES_SUM NEES_STEPS NEES_BAD"
)
# the step k whose NEES F_NEES holds (step_nees: computed once per step; −1: none yet)
F_NEES_K = _F.take("navigation", "NEES_K")
V_EST_SSE = _V.take("navigation", "EST_SSE")

I_SIZE, F_SIZE, V_SIZE, N_SIZE = _I.size, _F.size, _V.size, _N.size
SLOTS = {"I": _I, "F": _F, "V6": _V, "VN": _N}

# F[I[I_OCEAN]:] is the ocean block, so that the compiled loop's signature does not change with
# the sea state: the N wave components (ocean.Sea.args) amp, omega, k, cos β, sin β, phase (N each),
# then the Gauss–Markov current's parameters (2 × 6, ocean.Current.params, row-major) and its
# state [V_c, β_c] (2). loop.ocean_block() builds it.

# F[I[I_STATION]:] is the station-keeping block (station_block; its length depends on the faults):
# the steady-state window's first and last step, the histograms' bins (lowest edge, log of the
# bin ratio, count), the number of faults, the window's sample count, Σe² and max |e| per DOF of
# e = y_d − η (SI, rad, attitude wrapped), the largest horizontal distance (m) and |heading
# error| (deg); then per fault (FR_*, FR_SIZE each) and the two histograms (horizontal distance
# in m, |heading error| in deg: HIST_BINS bins each)
_SB = Slots("station")
SB_K0, SB_K1, SB_LO, SB_LOGR, SB_NB, SB_NF, SB_N = _SB.take("metrics", "K0 K1 LO LOGR NB NF N")
SB_SSE, SB_MAX, SB_DMAX, SB_PMAX = _SB.take("metrics", "SSE:6 MAX:6 DMAX PMAX")
SB_FAULTS = _SB.size  # the first fault's row
# per fault: its onset step, the pre-fault watch circle's p95 (m; NaN: no pre-fault sample), the
# peak horizontal distance after it, the last step outside that p95 (−1: never), the steps after
# it and their Σe² per DOF
_FR = Slots("station fault")
FR_K, FR_R95, FR_PEAK, FR_LAST, FR_N, FR_SSE = _FR.take("metrics", "K R95 PEAK LAST N SSE:6")
FR_SIZE = _FR.size
#: the histograms: bin 0 holds [0, HIST_LO), bin b ≥ 1 holds [HIST_LO·r^(b−1), HIST_LO·r^b) with
#: r = HIST_RATIO (a relative resolution of 0.5 %), the last bin everything above (≥ 10⁴ m or deg)
HIST_LO, HIST_RATIO = 1.0e-4, 1.005
HIST_BINS = 2 + math.ceil(math.log(1.0e4 / HIST_LO) / math.log(HIST_RATIO))

# the fault table (LoopData.faults, one row per fault, sorted by onset; assembly.faults): onset t
# (s), thruster index, kind (plant.FAULT_*), value, detection time t + detect_after (s, inf:
# never), the step time it was detected at (NaN until then; written by loop._apply_faults), the
# fault's index in plant.faults
_FT = Slots("faults")
FT_ONSET, FT_THRUSTER, FT_KIND, FT_VALUE, FT_DETECT, FT_DETECTED, FT_INDEX = _FT.take(
    "faults", "ONSET THRUSTER KIND VALUE DETECT DETECTED INDEX"
)
FT_SIZE = _FT.size

# the tether's TF (loop.tether_arrays; uvdp_mj.physics.tether): the kernels' packed parameters
# (tether.P_*), the attach point (body), scratch for the anchor's and the attach point's position
# and velocity (NED), the vehicle's world velocity and the current at the nodes, the profile's
# factor at the vehicle's initial depth (1 without a profile); full-rate accumulators over the
# applied steps: max |f|, ∫|f|dt and ∫|τ_applied[:3]|dt (the thrusters' force, for the tension's
# share of it); then the N segment tensions (T_TENSION on) and the current's depth profile
_T = Slots("TF")
T_P, T_RA, T_ANCHOR_P, T_ANCHOR_V, T_ATTACH_P, T_ATTACH_V, T_VW, T_CUR = _T.take(
    "tether", f"P:{P_SIZE} RA:3 ANCHOR_P:3 ANCHOR_V:3 ATTACH_P:3 ATTACH_V:3 VW:3 CUR:3"
)
T_CUR0, T_FMAX, T_FINT, T_UINT = _T.take("tether", "CUR0 FMAX FINT UINT")
T_TENSION = _T.size  # the tensions, then the profile: their length depends on the tether

#: every fixed-size table of slots (the range and overlap test: tests/test_state.py)
BLOCKS = {**SLOTS, "station": _SB, "station fault": _FR, "faults": _FT, "TF": _T}

# status codes (ST_OBSERVER: the observer's estimate is not finite; ST_NAV: the navigation
# block's own status, a missing refill or a full queue)
ST_OK, ST_NONFINITE, ST_EXPLODED, ST_NUMERICAL, ST_OBSERVER, ST_NAV = 0, 1, 2, 3, 4, 5


def station_block(k0: int, k1: int, fault_steps) -> np.ndarray:
    """The station-keeping block of F (see SB_*): the window [k0, k1] (steps) and the onset step of
    each fault (any order; an onset after the run never happens)."""
    nf = len(fault_steps)
    b = np.zeros(SB_FAULTS + nf * FR_SIZE + 2 * HIST_BINS)
    b[SB_K0], b[SB_K1] = k0, k1
    b[SB_LO], b[SB_LOGR], b[SB_NB], b[SB_NF] = HIST_LO, math.log(HIST_RATIO), HIST_BINS, nf
    for i, kf in enumerate(fault_steps):
        r = SB_FAULTS + i * FR_SIZE
        b[r + FR_K], b[r + FR_R95], b[r + FR_LAST] = kf, math.nan, -1.0
    return b


# -- what the record holds ------------------------------------------------------------------------
#: the record's block codes (the kernel's ``loop._record_columns`` branches on them): the step
#: time, a V6 row (its first ``width`` entries), a VN row (one per thruster), an F scalar, the
#: command each thruster receives (a t200's u in VN[N_UCMD], a linear one's VN[N_THRUST_CMD]),
#: the navigation block's 1σ (``nstd[slot : slot + width]``), the tether's node positions
K_T, K_V6, K_VN, K_F, K_U, K_STD, K_TN = 0, 1, 2, 3, 4, 5, 6
_CODE = {"t": K_T, "V6": K_V6, "VN": K_VN, "F": K_F, "U": K_U, "nstd": K_STD, "TN": K_TN}
#: widths that depend on the run: one per thruster, three per tether node
PER_THRUSTER, PER_NODE = "n", "3(N+1)"


@dataclass(frozen=True)
class Column:
    """One recorded array: its key, the block and slot it is copied from, its width (an int,
    ``PER_THRUSTER`` or ``PER_NODE``), unit and meaning, and the feature it comes with ("" —
    every run —, "tether": a [plant.tether], "navigation": a [navigation])."""

    name: str
    block: str
    slot: int
    width: int | str
    unit: str
    meaning: str
    when: str = ""

    def columns(self, n_thr: int, n_nodes: int = 0) -> int:
        """Its number of record columns with n_thr thrusters and n_nodes tether nodes."""
        if self.width == PER_THRUSTER:
            return n_thr
        if self.width == PER_NODE:
            return 3 * n_nodes
        return int(self.width)


_C = Column
#: the record's columns, in their order in a row (then the controller's internals)
# fmt: off
RECORD: tuple[Column, ...] = (
    _C("t", "t", 0, 1, "s", "simulation time"),
    _C("eta", "V6", V_ETA, 6, "m, rad", "pose η = [x, y, z, φ, θ, ψ] in NED (ψ unwrapped: continuous)"),
    _C("nu", "V6", V_NU, 6, "m/s, rad/s", "body velocity ν = [u, v, w, p, q, r] (FRD)"),
    _C("eta_dot", "V6", V_ETA_DOT, 6, "m/s, rad/s", "η̇ = J(η) ν"),
    _C("eta_meas", "V6", V_ETA_MEAS, 6, "m, rad", "measured pose given to the controller (with sensor noise)"),
    _C("eta_ref", "V6", V_REF, 6, "m, rad", "reference y_ref from the pre-filter (eq. 6)"),
    _C("eta_ref_dot", "V6", V_REF_DOT, 6, "m/s, rad/s", "ẏ_ref"),
    _C("eta_ref_ddot", "V6", V_REF_DDOT, 6, "m/s², rad/s²", "ÿ_ref"),
    _C("setpoint", "V6", V_YD, 6, "m, rad", "y_d active at this time"),
    _C("e", "V6", V_E, 6, "m, rad", "tracking error e = y_ref − y (angles wrapped), true state"),
    _C("z", "V6", V_Z, 6, "m/s, rad/s", "extensional error z = ė + λe (eq. 7), λ from the controller or 1"),
    _C("tau_cmd", "V6", V_TAU_CMD, 6, "N, N·m", "generalized force requested by the controller (body frame)"),
    _C("tau_applied", "V6", V_TAU_APP, 6, "N, N·m", "wrench the thrusters actually produced, TAM·thrust (body frame)"),
    _C("tau_dist", "V6", V_TAU_DIST, 6, "N, N·m", "external disturbance τ_dist (body frame)"),
    _C("thrust_cmd", "VN", N_THRUST_CMD, PER_THRUSTER, "N", "per-thruster command after allocation (before dead-zone/limits/lag)"),
    _C("thrust", "VN", N_OUT, PER_THRUSTER, "N", "per-thruster force actually applied"),
    _C("thruster_command", "U", N_UCMD, PER_THRUSTER, "u (t200, −1…1) or N (linear)",
       "the command each thruster receives: the T200's normalised input u, a linear thruster's thrust command (N)"),
    _C("fluid_velocity", "V6", V_FLUID, 3, "m/s", "fluid velocity at the vehicle origin, NED: current + waves (N, 3)"),
    _C("wave_elevation", "F", F_WAVE_ETA, 1, "m", "wave elevation at the vehicle's horizontal position, positive up"),
    _C("tether_tension", "V6", V_TETHER_F, 3, "N", "the force the tether applies at the attach point, world NED (N, 3)", "tether"),
    _C("tau_tether", "V6", V_TAU_TETHER, 6, "N, N·m", "the tether's wrench about the body origin, body frame (N, 6)", "tether"),
    _C("tether_shape", "TN", 0, PER_NODE, "m", "the tether's node positions, NED, x₀ y₀ z₀ x₁ …, node 0 the anchor, node N the attach point (N, 3(segments+1))", "tether"),
    _C("eta_hat", "V6", V_ETA_HAT, 6, "m, rad", "the observer's pose estimate η̂ at the last control step (N, 6)", "navigation"),
    _C("nu_hat", "V6", V_NU_HAT, 6, "m/s, rad/s", "the observer's velocity estimate ν̂ (N, 6)", "navigation"),
    _C("estimate_std", "nstd", 0, 12, "m, rad, m/s, rad/s", "the 1σ of η̂ and ν̂ (N, 12; 0 for truth, NaN for passive)", "navigation"),
    _C("nees", "F", F_NEES, 1, "—", "the EKF's 9-state NEES of the filter's state against the truth of the row (N,; NaN for passive, 0 for truth)", "navigation"),
)
# fmt: on
#: the features, in the order their columns follow the base ones
FEATURES = ("", "tether", "navigation")


def record_of(when: str) -> tuple[Column, ...]:
    """The RECORD columns of one feature ("" the base ones), in order."""
    return tuple(c for c in RECORD if c.when == when)


def _groups(when: str) -> tuple:
    """The constant slot tuples ``loop._record`` writes a feature's columns from: (block code,
    slot, width; −1: one per thruster), in RECORD order; the tether's nodes are written apart."""
    out = []
    for c in record_of(when):
        if c.block == "TN":
            continue
        w = -1 if c.width == PER_THRUSTER else int(c.width)
        out.append((_CODE[c.block], c.slot, w))
    return tuple(out)


REC_BASE, REC_TETHER, REC_NAV = _groups(""), _groups("tether"), _groups("navigation")
#: the arrays of a record row with one value per row, the others (rows, width) (store.SCALAR_KEYS)
SCALAR_KEYS = tuple(c.name for c in RECORD if c.width == 1)


def record_layout(
    n_thr: int, n_int: int, n_tether_nodes: int = 0, nav: bool = False
) -> dict[str, slice]:
    """Column slices of the record matrix, RECORD in order: the base columns, the tether's (with
    n_tether_nodes > 0: a [plant.tether] of N = n_tether_nodes − 1 segments), the navigation's
    (nav), then the controller's internals (n_int)."""
    active = {"", *(("tether",) if n_tether_nodes else ()), *(("navigation",) if nav else ())}
    cols: dict[str, slice] = {}
    c = 0
    for col in RECORD:
        if col.when in active:
            w = col.columns(n_thr, n_tether_nodes)
            cols[col.name] = slice(c, c + w)
            c += w
    cols["internals"] = slice(c, c + n_int)
    return cols


def record_columns(n_thr: int, n_int: int = 0, n_tether_nodes: int = 0, nav: bool = False) -> int:
    """How many columns a record row has (record_layout's end)."""
    return record_layout(n_thr, n_int, n_tether_nodes, nav)["internals"].stop


# -- what a run accumulates -------------------------------------------------------------------------
@dataclass(frozen=True)
class Accum:
    """One full-rate accumulator of a Result (``Result.accum[key]``): its block and slot, its
    type (float or int: a V6 or VN slot is a list, one per DOF or thruster), unit and meaning,
    and the feature it comes with ("" every run, "navigation")."""

    key: str
    block: str
    slot: int
    kind: type
    unit: str
    meaning: str
    when: str = ""

    def value(self, Ld):
        """Its value in a loop's state (JSON-ready)."""
        if self.block == "F":
            return self.kind(Ld.F[self.slot])
        row = Ld.V6[self.slot] if self.block == "V6" else Ld.VN[self.slot]
        return [self.kind(v) for v in row] if self.kind is int else row.tolist()


_A = Accum
#: the full-rate accumulators (every physics step, never decimated) a Result carries, besides
#: the station-keeping block (STATION), the fault detections and the tether's (sim._result)
# fmt: off
ACCUM: tuple[Accum, ...] = (
    _A("thrust_energy", "F", F_ENERGY, float, "N²·s", "∫Σu² dt over the applied steps"),
    _A("thrust_tv", "F", F_TV, float, "N", "Σ|Δu|, the thrusts' total variation (from rest)"),
    _A("max_abs_thrust", "F", F_MAXU, float, "N", "max |u|"),
    _A("tau_tv", "F", F_TAU_TV, float, "N, N·m", "Σ|Δτ_cmd| over the 6 DOF"),
    _A("iae", "V6", V_IAE, float, "m·s, rad·s", "∫|e|dt per DOF (trapezoid; loop.motion_metrics)"),
    _A("ise", "V6", V_ISE, float, "m²·s, rad²·s", "∫e²dt per DOF (trapezoid)"),
    _A("ise_after_ramp", "V6", V_ISE_RAMP, float, "m²·s, rad²·s", "∫e²dt from the end of the waves' start-up ramp"),
    _A("wave_ramp", "F", F_WAVE_RAMP, float, "s", "the waves' start-up ramp"),
    _A("settle_last_out", "V6", V_LAST_OUT, float, "step", "the last step k outside the settling band (−1: never)"),
    _A("z_last_out", "V6", V_LAST_OUT_Z, float, "step", "the last step k outside the z band (−1: never)"),
    _A("z_band", "V6", V_Z_BAND, float, "m/s, rad/s", "the z band"),
    _A("thrust_tv_lowpass", "F", F_TV_LP, float, "N", "Σ|Δu_lp| of the low-passed thrusts (loop.health_accumulate)"),
    _A("saturated_steps", "F", F_SAT_STEPS, int, "steps", "steps after the transient with any thruster at a limit"),
    _A("post_transient_steps", "F", F_POST_STEPS, int, "steps", "steps after the transient"),
    _A("saturated_steps_per_thruster", "VN", N_SAT, int, "steps", "steps after the transient at a limit, per thruster"),
    _A("estimate_steps", "F", F_EST_STEPS, int, "steps", "the control steps the estimate was checked at (loop.estimate_accumulate)", "navigation"),
    _A("estimate_sse", "V6", V_EST_SSE, float, "m², rad²", "Σ(η̂ − η)² per DOF (attitude wrapped)", "navigation"),
    _A("nees_sum", "F", F_NEES_SUM, float, "—", "Σ NEES over the control steps with a finite one", "navigation"),
    _A("nees_steps", "F", F_NEES_STEPS, int, "steps", "the control steps with a finite NEES", "navigation"),
    _A("nees_not_finite", "F", F_NEES_BAD, int, "steps", "the control steps with a NaN NEES (P not positive definite)", "navigation"),
    _A("surfaced_steps", "F", F_SURF_STEPS, float, "steps", "applied steps with the hull through z = 0"),
    _A("seabed_contact_steps", "F", F_CONTACT_STEPS, float, "steps", "applied steps in contact with the seabed"),
    _A("min_seabed_clearance", "F", F_MIN_CLEAR, float, "m", "the hull's least clearance (inf without a seabed)"),
)
# fmt: on

#: the station-keeping block's accumulators (loop.station_accumulate) as ``station_<key>``:
#: (key, SB_ slot, width, type) — a width of 1 is a number, more a list
STATION = (
    ("k0", SB_K0, 1, int), ("k1", SB_K1, 1, int), ("steps", SB_N, 1, int),
    ("sse", SB_SSE, 6, float), ("max", SB_MAX, 6, float), ("distance_max", SB_DMAX, 1, float),
    ("heading_max", SB_PMAX, 1, float), ("hist_lo", SB_LO, 1, float),
    ("hist_logr", SB_LOGR, 1, float),
)  # fmt: skip
#: per fault, as one entry of each ``station_fault_<key>`` list: (key, FR_ slot, width, type); a
#: pre-fault p95 of NaN (no steady-state step preceded the fault) is stored as −1
STATION_FAULT = (
    ("onset_step", FR_K, 1, int), ("r95", FR_R95, 1, float), ("peak", FR_PEAK, 1, float),
    ("last_out", FR_LAST, 1, int), ("steps", FR_N, 1, int), ("sse", FR_SSE, 6, float),
)  # fmt: skip


def _read(F, at: int, width: int, kind: type):
    return kind(F[at]) if width == 1 else F[at : at + width].tolist()


def station_accum(Ld) -> dict:
    """The station-keeping block as flat ``station_*`` accumulators of numbers and lists
    (STATION, STATION_FAULT; the two histograms ``station_distance_hist`` in m and
    ``station_heading_hist`` in deg)."""
    o = int(Ld.I[I_STATION])
    F = Ld.F
    nb, nf = int(F[o + SB_NB]), int(F[o + SB_NF])
    out = {f"station_{key}": _read(F, o + s, w, kind) for key, s, w, kind in STATION}
    hd = o + SB_FAULTS + nf * FR_SIZE
    out["station_distance_hist"] = F[hd : hd + nb].tolist()
    out["station_heading_hist"] = F[hd + nb : hd + 2 * nb].tolist()
    rows = [o + SB_FAULTS + i * FR_SIZE for i in range(nf)]
    for key, s, w, kind in STATION_FAULT:
        vals = [_read(F, r + s, w, kind) for r in rows]
        if key == "r95":
            vals = [v if math.isfinite(v) else -1.0 for v in vals]
        out[f"station_fault_{key}"] = vals
    return out


def accum(Ld) -> dict:
    """Every ACCUM accumulator of a loop's state whose feature the run has, then the
    station-keeping block's (``station_accum``)."""
    nav = int(Ld.I[I_NAV]) == 1
    out = {a.key: a.value(Ld) for a in ACCUM if a.when == "" or (a.when == "navigation" and nav)}
    return out | station_accum(Ld)


# -- a read-only view for the layers above --------------------------------------------------------
class LoopView:
    """A run's loop state read by name (``loop.LoopData``): the step, time, status, pose, the
    estimate and the accumulators, for the environments, the benchmark, the ROS 2 bridge and
    ``sim._result``. It copies what it returns; the loop's writers are ``set_status`` and
    ``set_kernel_address``."""

    __slots__ = ("_L",)

    def __init__(self, Ld):
        self._L = Ld

    @property
    def k(self) -> int:
        """The next physics step to take (the steps taken so far)."""
        return int(self._L.I[I_K])

    @property
    def dt(self) -> float:
        """The physics step h (s)."""
        return float(self._L.F[F_DT])

    @property
    def t(self) -> float:
        """The time of step k (s)."""
        return self.k * self.dt

    @property
    def n_steps(self) -> int:
        return int(self._L.I[I_NSTEPS])

    @property
    def status(self) -> int:
        """The run's status code (ST_*)."""
        return int(self._L.I[I_STATUS])

    @property
    def ok(self) -> bool:
        return self.status == ST_OK

    @property
    def navigation(self) -> bool:
        """Whether the run has a [navigation] block (the record carries η̂, ν̂, σ, NEES)."""
        return int(self._L.I[I_NAV]) == 1

    @property
    def tethered(self) -> bool:
        return int(self._L.I[I_TETHER]) == 1

    @property
    def kernel_kind(self) -> int:
        """The controller's kernel kind (−1: a Python step)."""
        return int(self._L.I[I_KIND])

    @property
    def dof_deadzone(self) -> bool:
        """Whether the DOF-level dead-zone of eq. 26 is on (its bounds: ``dof_deadzone_bounds``)."""
        return int(self._L.I[I_DOF_DZ]) == 1

    def dof_deadzone_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.v6("DOF_LO"), self.v6("DOF_HI")

    def thruster_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The allocator's thrust bounds (N, with the detected faults applied)."""
        return self.vn("LO"), self.vn("HI")

    def v6(self, name: str) -> np.ndarray:
        """A copy of the V6 row ``name`` (its slot's name without ``V_``: "ETA", "NU_HAT")."""
        return self._L.V6[_V.index[name]].copy()

    def vn(self, name: str) -> np.ndarray:
        """A copy of the VN row ``name`` (one per thruster; "OUT", "THRUST_CMD")."""
        return self._L.VN[_N.index[name]].copy()

    def f(self, name: str) -> float:
        """The F scalar ``name`` ("DT", "SURF_STEPS")."""
        return float(self._L.F[_F.index[name]])

    def pose(self, qpos, qvel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(η, ν, η̇) of a MuJoCo state as the loop reads it (ψ continuous from the loop's last)."""
        from uvdp_mj.physics.plant import body_state

        Ld = self._L
        eta, nu, eta_dot, R = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros((3, 3))
        body_state(qpos, qvel, Ld.I[I_QPOS], Ld.I[I_QVEL], Ld.F[F_PSI_PREV], R, eta, nu, eta_dot)
        return eta, nu, eta_dot

    def bound_counts(self) -> tuple[float, float]:
        """(steps with the hull through the surface, steps in contact with the seabed) so far."""
        return self.f("SURF_STEPS"), self.f("CONTACT_STEPS")

    def accum(self) -> dict:
        """The ACCUM and station-keeping accumulators so far (``accum``)."""
        return accum(self._L)


def set_status(Ld, code: int) -> None:
    """Stop a run with status ``code`` (ST_*: a numerical breakdown, a navigation failure)."""
    Ld.I[I_STATUS] = code


def set_kernel_address(Ld, address: int) -> None:
    """A plug-in's compiled kernel for the loop (its C wrapper's address, kernels.plugin_cfunc)."""
    Ld.I[I_KADDR] = address
