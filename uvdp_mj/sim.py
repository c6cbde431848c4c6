"""Build and run one scenario: model (+ overrides) → vehicle → controller → loop → Result.

``run(scenario)`` chooses the compiled loop when the controller has a compiled kernel (the
built-ins, and a plug-in whose ``fast_kernel()`` gives an ``@njit`` kernel) and the Python loop
otherwise; ``engine="python"`` forces the latter (``step()``), which is the readable reference the
compiled path is tested against.
"""

from __future__ import annotations

import functools
import math
import time
import warnings
from dataclasses import asdict, dataclass, is_dataclass, replace
from typing import Any

import mujoco
import numpy as np
from numba.core.registry import CPUDispatcher

from uvdp_mj import loop as L
from uvdp_mj import thruster_models as tm
from uvdp_mj import vehicle as V
from uvdp_mj.allocation import effective_tam
from uvdp_mj.controller import KIND_PLUGIN, Controller, ControllerContext, get_controller_class
from uvdp_mj.errors import UvdpInputError
from uvdp_mj.kinematics import quat_from_euler, rzyx, tzyx, wrap_angle
from uvdp_mj.metrics import SETTLE_FRACTION, ZERO_STEP_BAND
from uvdp_mj.metrics import wrap_rad as wrap_angle_array
from uvdp_mj.plant import FAULT_EFFICIENCY, FAULT_OFF, FAULT_STUCK
from uvdp_mj.reference import transition_matrices
from uvdp_mj.result import Result
from uvdp_mj.vehicle import VehicleDescription, describe, load_model

#: the scenario's fault kinds → the plant's codes (one definition: uvdp_mj.plant)
FAULT_KINDS = {"off": FAULT_OFF, "stuck": FAULT_STUCK, "efficiency": FAULT_EFFICIENCY}
POSITION_LIMIT = 1.0e4  # m: beyond this the run is declared diverged
VELOCITY_LIMIT = 1.0e3  # m/s and rad/s
CHUNK = 5000  # physics steps per compiled call (progress granularity)
#: record="stream": rows of the record buffer handed to the sink when it cannot take the next
#: chunk (4096 rows × ≈ 160 columns × 8 B ≈ 5 MB; one Parquet row group per hand-over). 16384
#: rows cost 48 MB more peak RSS (the buffer, two queued copies, their encoding) for no speed
STREAM_ROWS = 4096
#: the ways a run keeps its record (``build(record=…)``)
RECORD_MODES = ("memory", "stream", "none")


@dataclass
class Simulation:
    """A prepared run: MuJoCo objects, the (plant) vehicle, the controller and the loop arrays."""

    scenario: Any
    model: mujoco.MjModel
    data: mujoco.MjData
    vehicle: VehicleDescription
    controller: Controller
    loop: L.LoopData
    layout: dict[str, slice]
    internal_sizes: dict[str, int]
    n_steps: int
    ctrl_every: int
    rec_every: int
    numerical_error: str = ""
    sea: Any = None  #: the realised ocean.Sea of [plant.waves], or None
    current: Any = None  #: the ocean.Current of a Gauss–Markov [plant.current], or None
    fast_kernel: Any = None  #: the controller's FastKernel, or None (a Python-only controller)
    #: a plug-in kernel's numba.cfunc (kernels.plugin_cfunc), kept alive while its address is in
    #: loop.I[I_KADDR] (set by execute on the compiled engine)
    kernel_cfunc: Any = None
    #: "memory": the whole record in loop.rec (Result arrays); "stream": loop.rec is a buffer
    #: of STREAM_ROWS handed to execute's sink; "none": nothing recorded (0 rows)
    record: str = "memory"
    #: record="stream": the sensor noise is a window of loop.noise refilled by execute from
    #: this generator (the same draws, in the same order, as the whole table of "memory")
    noise_rng: Any = None
    noise_std: Any = None  #: (12,) the noise's standard deviations (SI, rad), or None
    noise_next: int = 0  #: the first control step whose noise is not drawn yet
    rows_flushed: int = 0  #: record="stream": rows handed to the sink so far
    cpu_time: float = 0.0  #: s, the process's CPU time during execute's loop
    #: record="stream": the first and the latest recorded row (for the Result's summary)
    first_row: Any = None
    last_row: Any = None
    #: the health definitions' inputs (metrics.health): chatter_time_constant, transient_end,
    #: vehicle_length, sensor_noise
    health: Any = None
    #: the navigation block (uvdp_mj.navigation.loopstate.NavBlock; NavBlock.empty without a
    #: [navigation]) and, after execute, its measurement tables (one Measurements per sensor)
    nav: Any = None
    nav_tables: Any = None


def apply_overrides(model: mujoco.MjModel, overrides) -> None:
    """[vehicle.overrides]: the plant differs from the model file (uncertainty studies)."""
    bid = _free_body(model)
    if overrides.mass_scale != 1.0:
        model.body_mass[bid] *= overrides.mass_scale
        model.body_inertia[bid] *= overrides.mass_scale
    for key, names in (
        ("added_mass_scale", ("added_mass",)),
        ("damping_scale", ("damping_linear", "damping_quadratic")),
        ("buoyancy_scale", ("volume",)),
    ):
        s = getattr(overrides, key)
        if s != 1.0:
            for nm in names:
                try:
                    model.numeric(nm).data[:] *= s
                except KeyError:
                    raise UvdpInputError(
                        f'vehicle.overrides.{key}: the model has no <numeric name="{nm}"> to scale'
                    ) from None


def _free_body(model) -> int:
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return int(model.jnt_bodyid[j])
    raise UvdpInputError("vehicle.model: the model has no free-floating body")


def _per(value, n, what):
    a = np.asarray(value, float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise UvdpInputError(f"{what}: needs 1 or {n} values, got {a.size}")
    return a.copy()


#: beyond this heading (deg) a per-DOF law in the body frame (the paper's eq. 5 split) stopped
#: converging on the paper case (README "Large headings": fine at 20°, 1.7 m off at 25°)
BODY_FRAME_MAX_HEADING = 20.0


def _warn_body_frame_heading(scn, controller: Controller) -> None:
    if getattr(controller.params, "frame", None) != "body":
        return
    _, poses = scn.reference.waypoints_si()
    psis = np.r_[poses[:, 5], scn.vehicle.initial_pose_si()[5]]
    worst = max(math.degrees(abs(wrap_angle(float(psi)))) for psi in psis)
    if worst > BODY_FRAME_MAX_HEADING:
        warnings.warn(
            f'controller.params.frame = "body" with a heading of {worst:g}°: the paper\'s per-DOF '
            f"split (eq. 5) converged only up to {BODY_FRAME_MAX_HEADING:g}° on the paper case; "
            'frame = "earth" holds at any heading',
            stacklevel=3,
        )


def build(
    scenario, controller: Controller | None = None, scale=None, record: str = "memory"
) -> Simulation:
    """Prepare a run (compiles the model, resets the controller, preallocates the record).

    scale: multipliers of the scenario controller's preset values (a point of its
    ``search_space``, ``uvdp tune``); only when the controller is built here.
    record: "memory" (the whole record, returned in the Result's arrays), "stream" (a buffer of
    ``STREAM_ROWS`` rows handed to ``execute``'s sink as it fills, and a window of sensor noise:
    memory does not grow with the duration) or "none" (no rows recorded; metrics and the final
    state are still exact, from the loop's accumulators).
    """
    if record not in RECORD_MODES:
        raise ValueError(f"record must be one of {RECORD_MODES}, not {record!r}")
    scn = scenario
    model = load_model(scn.vehicle.model)
    model.opt.timestep = scn.sim.timestep
    model.opt.integrator = {
        "Euler": mujoco.mjtIntegrator.mjINT_EULER,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }[scn.sim.integrator]
    # the controller is given the nominal vehicle (the model file), never the perturbed plant;
    # describing it first also checks the model before the overrides touch its numerics
    nominal = describe(model, str(scn.vehicle.model))
    for msg in (
        V.timestep_warning(nominal, scn.sim.timestep),
        V.passive_reference_warning(nominal, scn.reference.waypoints_si()[1]),
    ):
        if msg:
            where = f"{scn.source}: " if getattr(scn, "source", None) else ""
            warnings.warn(where + msg, stacklevel=2)
    ov = scn.vehicle.overrides
    perturbed = any(
        getattr(ov, k) != 1.0
        for k in ("mass_scale", "added_mass_scale", "damping_scale", "buoyancy_scale")
    )
    apply_overrides(model, ov)
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    vehicle = describe(model, str(scn.vehicle.model)) if perturbed else nominal
    n = vehicle.n_thrusters
    h = scn.sim.timestep
    ctrl_every = int(round(scn.sim.control_period / h))
    n_steps = int(round(scn.scenario.duration / h))
    rec_every = int(scn.output.decimation)

    # one seeded RNG, split for the controller, the sensors and the ocean (spawned children are
    # keyed by their index: adding the third leaves the first two, and every run without an
    # ocean, bit-identical)
    rng = np.random.default_rng(scn.scenario.seed)
    rng_ctrl, rng_noise, rng_ocean = rng.spawn(3)
    (rng_nav,) = rng.spawn(1)  # the 4th child: the three above are unchanged

    if controller is None:
        cls = get_controller_class(scn.controller.name)
        sn = scn.plant.sensors
        noise = (sn.position_std, sn.attitude_std, sn.velocity_std)
        context = ControllerContext(
            nominal, scn.sim.control_period, scn.plant.deadzone.level, noise
        )
        values = cls.resolve(scn.controller.preset, dict(scn.controller.params), context, scale)
        controller = cls.from_config(values)
        controller.preset = scn.controller.preset
    try:
        controller.reset(nominal, rng_ctrl, scn.sim.control_period)
    except ValueError as exc:
        raise UvdpInputError(f"controller.params: {exc}") from None
    internal_sizes = dict(controller.internal_sizes())
    n_int = sum(internal_sizes.values())
    thrust_cmd = controller.command == "thrusts"
    level = scn.plant.deadzone.level
    if thrust_cmd and level == "dof":
        raise UvdpInputError(
            "plant.deadzone.level: 'dof' needs a controller that commands a wrench; "
            f"'{scn.controller.name}' commands thrusts (use level = 'thruster')"
        )

    # -- initial state ------------------------------------------------------------------------
    qa, va = vehicle.qpos_adr, vehicle.qvel_adr
    pose = np.asarray(scn.vehicle.initial_pose, float)
    att = np.deg2rad(pose[3:])
    vel = np.asarray(scn.vehicle.initial_velocity, float)
    nu0 = np.concatenate([vel[:3], np.deg2rad(vel[3:])])
    data.qpos[qa : qa + 3] = pose[:3]
    data.qpos[qa + 3 : qa + 7] = quat_from_euler(*att)
    R0 = rzyx(*att)
    data.qvel[va : va + 3] = R0 @ nu0[:3]
    data.qvel[va + 3 : va + 6] = nu0[3:]
    mujoco.mj_forward(model, data)

    # -- loop arrays --------------------------------------------------------------------------
    I = np.zeros(L.I_SIZE, np.int64)
    I[L.I_QPOS], I[L.I_QVEL] = qa, va
    I[L.I_CTRL_EVERY], I[L.I_REC_EVERY], I[L.I_NSTEPS] = ctrl_every, rec_every, n_steps
    I[L.I_DOF_DZ] = 1 if level == "dof" else 0
    I[L.I_REALLOC] = 1
    I[L.I_THRUST_CMD] = 1 if thrust_cmd else 0
    I[L.I_NINT] = n_int
    F = np.zeros(L.F_SIZE)
    F[L.F_DT] = h
    F[L.F_DIST_OMEGA] = scn.plant.disturbance.omega
    F[L.F_DIST_PHASE] = scn.plant.disturbance.phase
    F[L.F_BUOY] = vehicle.buoyancy
    F[L.F_LAM] = scn.output.z_lambda if scn.output.z_lambda is not None else controller.lam
    F[L.F_PSI_PREV] = att[2]
    F[L.F_POS_LIMIT], F[L.F_VEL_LIMIT] = POSITION_LIMIT, VELOCITY_LIMIT

    sea, current = make_ocean(scn.plant, rng_ocean)
    F[L.F_WAVE_DEPTH] = math.inf if sea is None else sea.depth
    F[L.F_WAVE_RAMP] = 0.0 if sea is None else sea.ramp_time
    F[L.F_FK_MASS] = vehicle.buoyancy / vehicle.g  # ρ∇ (kg): the Froude–Krylov force's mass
    I[L.I_WAVES] = 0 if sea is None else sea.n_components
    I[L.I_CUR_GM] = 0 if current is None else 1
    I[L.I_CUR_KEY] = 0 if current is None else np.array(current.key, np.uint64).view(np.int64)
    I[L.I_OCEAN] = L.F_SIZE
    F = np.concatenate([F, L.ocean_block(sea, current)])

    V6 = np.zeros((L.V_SIZE, 6))
    V6[L.V_FLUID, :3] = scn.plant.current.velocity
    V6[L.V_DL], V6[L.V_DQ] = vehicle.D_l, vehicle.D_q
    V6[L.V_DIST] = scn.plant.disturbance.amplitude
    if level == "dof":
        V6[L.V_DOF_LO] = _per(scn.plant.deadzone.lower, 6, "plant.deadzone.lower")
        V6[L.V_DOF_HI] = _per(scn.plant.deadzone.upper, 6, "plant.deadzone.upper")
    pf = scn.reference.prefilter
    V6[L.V_ZETA] = _per(pf.zeta, 6, "reference.prefilter.zeta")
    V6[L.V_OMEGA] = _per(pf.omega, 6, "reference.prefilter.omega")
    eta0 = np.concatenate([pose[:3], att])
    eta_dot0 = np.concatenate([R0 @ nu0[:3], tzyx(att[0], att[1]) @ nu0[3:]])  # J(η₀)ν₀
    V6[L.V_REF] = eta0
    V6[L.V_REF_DOT] = eta_dot0
    V6[L.V_SETTLE_BAND], V6[L.V_Z_BAND] = metric_bands(
        _final_setpoint(scn.reference, n_steps * h), eta0, scn.output.z_tolerance
    )
    V6[L.V_LAST_OUT] = V6[L.V_LAST_OUT_Z] = -1.0

    VN = np.zeros((L.N_SIZE, n))
    VN[L.N_UMIN] = [t.min_thrust for t in vehicle.thrusters]
    VN[L.N_UMAX] = [t.max_thrust for t in vehicle.thrusters]
    if level == "thruster":
        dz = scn.plant.deadzone
        VN[L.N_DZ_LO] = (
            _per(dz.lower, n, "plant.deadzone.lower")
            if dz.lower is not None
            else [t.deadzone_lower for t in vehicle.thrusters]
        )
        VN[L.N_DZ_HI] = (
            _per(dz.upper, n, "plant.deadzone.upper")
            if dz.upper is not None
            else [t.deadzone_upper for t in vehicle.thrusters]
        )
    tc = scn.plant.thrusters
    if tc.lag:
        T = np.array([tc.time_constant or t.time_constant for t in vehicle.thrusters], float)
        if np.any(T <= 0):
            raise UvdpInputError("plant.thrusters.lag: a thruster has no time constant > 0")
        VN[L.N_LAG] = 1.0 - np.exp(-h / T)
    else:
        VN[L.N_LAG] = 1.0
    VN[L.N_FKIND] = -1
    VN[L.N_LO], VN[L.N_HI] = VN[L.N_UMIN], VN[L.N_UMAX]
    VN[L.N_EFF] = 1.0
    I[L.I_T200] = _t200_rows(VN, vehicle, scn.plant, h)

    faults = _faults(scn.plant.faults, vehicle)
    # an under-actuated vehicle re-allocating a wrench: a fault must not take an actuated
    # direction away (its passive subspace would no longer be the one the presets assume); a
    # fully actuated vehicle keeps the best-effort least-squares re-allocation it always had
    if not all(vehicle.actuated) and not thrust_cmd:
        msg = V.fault_rank_error(vehicle, _lost_thrusters(faults))
        if msg:
            raise UvdpInputError(msg)
    for i, f in enumerate(scn.plant.faults):
        if f.at >= scn.scenario.duration:
            warnings.warn(
                f"plant.faults[{i}].at = {f.at:g} s is not before the end of the run "
                f"(scenario.duration = {scn.scenario.duration:g} s): the fault never happens",
                stacklevel=2,
            )
    if thrust_cmd and len(faults):
        warnings.warn(
            f"controller '{scn.controller.name}' commands thrusts itself: its thrusts are applied "
            "as commanded, without re-allocation around the failed thruster",
            stacklevel=2,
        )
    waypoints = _waypoints(scn.reference)
    _warn_body_frame_heading(scn, controller)
    health = _health_inputs(scn, vehicle, waypoints, F, I)
    n_ctrl = n_steps // ctrl_every + 1
    if record == "stream":  # a window, refilled by execute (_fill_noise)
        noise = np.zeros((min(n_ctrl, CHUNK // ctrl_every + 2), 12))
    else:
        noise = _noise(scn.plant.sensors, n_ctrl, rng_noise)
    B_eff, B_pinv = effective_tam(vehicle.tam, np.ones(n), np.ones(n, bool), vehicle.actuated)
    M_inv = np.linalg.inv(vehicle.M_RB + vehicle.M_A)

    fk = controller.fast_kernel()
    if fk is not None and fk.kind == KIND_PLUGIN:
        fk = _checked_plugin_kernel(fk, controller, n if thrust_cmd else 6, internal_sizes)
    n_cmd = fk.n_cmd if fk is not None else (n if thrust_cmd else 6)
    n_rows = n_steps // rec_every + 1 + (1 if n_steps % rec_every else 0)  # + the final state
    n_rows = {"memory": n_rows, "stream": min(n_rows, STREAM_ROWS), "none": 0}[record]
    TN, TF, TT = _tether_arrays(scn, model, vehicle, I, h, eta0, sea, current)
    nav = _nav_block(scn, nominal, h, eta0, nu0, rng_nav, I)
    layout = L.record_layout(n, n_int, TN.shape[1] if I[L.I_TETHER] else 0, bool(I[L.I_NAV]))
    loopdata = L.LoopData(
        I=I, F=F, V6=V6, VN=VN,
        M_RB=np.ascontiguousarray(vehicle.M_RB), M_A=np.ascontiguousarray(vehicle.M_A),
        M_inv=M_inv, tam=np.ascontiguousarray(vehicle.tam), B_eff=B_eff,
        B_pinv=np.ascontiguousarray(B_pinv), r_b=np.asarray(vehicle.r_b, float).copy(),
        v_current=np.asarray(scn.plant.current.velocity, float).copy(),
        Phi=transition_matrices(V6[L.V_ZETA], V6[L.V_OMEGA], h), waypoints=waypoints,
        faults=faults, noise=noise,
        act_ids=np.array([t.actuator_id for t in vehicle.thrusters], np.int64),
        R=np.eye(3), J=np.eye(6), obs=np.zeros(36), cmd=np.zeros(n_cmd),
        internals=np.zeros(n_int),
        cparams=fk.params if fk is not None else np.zeros(1),
        cstate=fk.state if fk is not None else np.zeros(1),
        rec=np.full((n_rows, layout["internals"].stop), np.nan), TN=TN, TF=TF, TT=TT,
        nf=nav.nf, ni=nav.ni, nstd=np.zeros(12),
    )  # fmt: skip
    _scale_current(scn, loopdata, eta0)
    I[L.I_KIND] = fk.kind if fk is not None else -1
    I[L.I_NCMD] = n_cmd
    return Simulation(
        scn, model, data, vehicle, controller, loopdata, layout, internal_sizes, n_steps,
        ctrl_every, rec_every, sea=sea, current=current, fast_kernel=fk, record=record,
        health=health, nav=nav,
        noise_rng=rng_noise if record == "stream" else None,
        noise_std=_noise_std(scn.plant.sensors) if record == "stream" else None,
    )  # fmt: skip


def _nav_block(scn, nominal, h, eta0, nu0, rng_nav, I):
    """The loop's navigation block of [navigation] (NavBlock.empty without one); its notes
    (a rate rounded to whole physics steps) are warned of."""
    from uvdp_mj.navigation.loopstate import NavBlock
    from uvdp_mj.scenario import navigation_specs

    cfg = getattr(scn, "navigation", None)
    if cfg is None:
        return NavBlock.empty(h)
    seabed = scn.plant.seabed.seabed() if scn.plant.seabed is not None else None
    params = dict(cfg.params) | {"initial_eta": eta0.copy(), "initial_nu": nu0.copy()}
    blk = NavBlock.build(
        navigation_specs(scn), cfg.observer, params, nominal, h, scn.scenario.duration, rng_nav,
        seabed=seabed, control_period=scn.sim.control_period, chunk_steps=CHUNK,
    )  # fmt: skip
    for note in blk.notes:
        warnings.warn(note, stacklevel=3)
    # rebuild(rng): the same block on another navigation Generator (the environments' reset(seed))
    blk.rebuild = functools.partial(
        NavBlock.build, navigation_specs(scn), cfg.observer, params, nominal, h,
        scn.scenario.duration, seabed=seabed, control_period=scn.sim.control_period,
        chunk_steps=CHUNK,
    )  # fmt: skip
    I[L.I_NAV] = 1
    return blk


def _health_inputs(scn, vehicle, waypoints, F, I) -> dict:
    """Set the loop's health constants (loop.health_accumulate) and return their definitions'
    inputs (uvdp_mj.metrics: chatter filter, transient, vehicle length)."""
    from uvdp_mj import metrics

    pf = scn.reference.prefilter
    h = scn.sim.timestep
    tc = metrics.chatter_time_constant(scn.sim.control_period)
    switches = waypoints[waypoints[:, 0] <= scn.scenario.duration + 1e-12, 0]
    t_tr = metrics.transient_end(float(switches.max()), pf.zeta_vec(), pf.omega_vec())
    F[L.F_LP_ALPHA] = -math.expm1(-h / tc)
    F[L.F_SAT_FRACTION] = metrics.SATURATION_FRACTION
    # the first step after the transient (past the run's end when it never settles: None share)
    I[L.I_TRANSIENT_K] = math.ceil(min(t_tr / h, float(I[L.I_NSTEPS] + 1)) - 1e-9)
    length = metrics.vehicle_length(vehicle.volume, vehicle.mass, vehicle.rho)
    sn = scn.plant.sensors
    noise = any(v > 0 for v in (sn.position_std, sn.attitude_std, sn.velocity_std))
    return {"chatter_time_constant": tc, "transient_end": t_tr, "vehicle_length": length,
            "sensor_noise": noise}  # fmt: skip


#: with waves, the fluid at the tether's nodes is re-evaluated every this many seconds (loop.tether_physics:
#: the wave kinematics at 21 nodes cost ≈ 120 µs for 100 components, 60× a physics step); at 20 ms the
#: shortest wave of interest (a 3 s period) is sampled 150 times per period
TETHER_FLUID_PERIOD = 0.02


def _tether_accum(res: Result, Ld) -> None:
    """res.accum["tether"] (with a [plant.tether]): full-rate max and mean |f| at the attach point
    (N), the thrusters' mean force |τ_applied[:3]| (N) and the tension's share of it."""
    if Ld.I[L.I_TETHER] != 1:
        return
    T = max(int(Ld.I[L.I_K]), 1) * float(Ld.F[L.F_DT])
    mean_f, mean_u = Ld.TF[L.T_FINT] / T, Ld.TF[L.T_UINT] / T
    res.accum["tether"] = {
        "max_tension": float(Ld.TF[L.T_FMAX]),
        "mean_tension": float(mean_f),
        "mean_thrust_force": float(mean_u),
        "tension_share": float(mean_f / mean_u) if mean_u > 0 else None,
        "segments": int(Ld.I[L.I_TETHER_N]),
    }


def _scale_current(scn, loopdata, eta0) -> None:
    """[plant.current] profile: the vehicle sees velocity × factor(its initial depth)."""
    f0 = scn.plant.current.profile_factor(float(eta0[2]))
    if f0 != 1.0:
        loopdata.v_current *= f0
        loopdata.V6[L.V_FLUID, :3] *= f0


def _tether_arrays(scn, model, vehicle, I, h, eta0, sea, current):
    """The loop's tether arrays (loop.tether_arrays) for [plant.tether], or the placeholders.

    ρ is the model's fluid density (or ``plant.tether.rho``), g the model's gravity; the initial
    shape (``initial_shape``) spans the anchor at t = 0 and the attach point of the initial pose, in
    the fluid of t = 0 (the current; the waves are not used to relax it).
    """
    cfg = getattr(scn.plant, "tether", None)
    if cfg is None:
        return L.tether_arrays(0)
    profile = scn.plant.current.profile or []
    from uvdp_mj import tether as T

    rho = float(cfg.rho if cfg.rho is not None else vehicle.rho)
    g = float(model.opt.gravity[2])
    R0 = rzyx(*eta0[3:])
    r_a = np.asarray(cfg.attach, float)
    attach = eta0[:3] + R0 @ r_a
    cfg.check_reach(attach)
    fluid = np.asarray(scn.plant.current.velocity, float)
    if current is not None:
        from uvdp_mj.ocean import current_velocity

        fluid = np.zeros(3)
        current_velocity(current.initial_state(), fluid)
    nseg = cfg.segments
    P = cfg.params(h, rho, g)
    if profile:  # each node in the current of its depth (the relaxed shape settles in it)
        pos, vel = T.initial_state(cfg.model_copy(update={"initial_shape": "catenary"}), attach,
                                   rho, g, h=h)  # fmt: skip
        if cfg.initial_shape == "straight":
            pos, vel = T.initial_state(cfg, attach, rho, g, h=h)
        cur = scn.plant.current
        fluid = (
            np.asarray(cur.velocity, float)
            * np.array([cur.profile_factor(z) for z in pos[:, 2]])[:, None]
        )
        if cfg.initial_shape == "relaxed" and nseg > 1 and cfg.relax_time > 0:
            T.relax(pos, vel, fluid, P, pos[0].copy(), pos[-1].copy(), h, cfg.relax_time)
            vel[:] = 0.0
    else:
        pos, vel = T.initial_state(cfg, attach, rho, g, fluid=fluid, h=h)
    TN, TF, TT = L.tether_arrays(nseg, len(profile))
    TN[0], TN[1], TN[2] = pos, vel, fluid
    TF[L.T_P : L.T_P + T.P_SIZE] = P
    TF[L.T_RA : L.T_RA + 3] = r_a
    if profile:
        TF[L.T_TENSION + nseg :] = np.ravel(np.asarray(profile, float))
        TF[L.T_CUR0] = scn.plant.current.profile_factor(float(eta0[2]))
        I[L.I_TETHER_PROFILE] = len(profile)
    TT = np.ascontiguousarray(cfg.anchor_table())
    I[L.I_TETHER], I[L.I_TETHER_N] = 1, nseg
    I[L.I_TETHER_FLUID_EVERY] = max(1, int(round(TETHER_FLUID_PERIOD / h)))
    # the explicit coupling: the last segment's spring against the vehicle's mass
    k_seg = cfg.EA / (cfg.length / nseg)
    x = h * math.sqrt(k_seg / vehicle.mass)
    if x > 0.5:
        warnings.warn(
            f"plant.tether.EA: the last segment's spring ({k_seg:.3g} N/m) against the vehicle's "
            f"mass ({vehicle.mass:.4g} kg) gives h·√(k/m) = {x:.2g} > 0.5 at sim.timestep = {h:g} s:"
            " the explicit coupling may be unstable (fewer segments, a smaller EA or timestep)",
            stacklevel=3,
        )
    return TN, TF, TT


def _checked_plugin_kernel(fk, controller, n_cmd: int, internal_sizes) -> Any:
    """A plug-in's FastKernel with params/state as contiguous 1-D float64 arrays (so the compiled
    loop's argument types never change), or a one-line input error naming what is wrong."""
    where = f"controller '{controller.name}': fast_kernel()"
    if not isinstance(fk.function, CPUDispatcher):
        got = "none" if fk.function is None else f"a {type(fk.function).__name__}"
        raise UvdpInputError(
            f"{where}: kind=KIND_PLUGIN needs function=<a numba @njit kernel> (got {got})"
        )
    if fk.n_cmd != n_cmd:
        raise UvdpInputError(
            f"{where}: n_cmd = {fk.n_cmd}, but a '{controller.command}' command has {n_cmd}"
        )
    if dict(fk.internal_sizes) != dict(internal_sizes):
        raise UvdpInputError(
            f"{where}: internal_sizes {dict(fk.internal_sizes)} differ from internal_sizes() "
            f"{dict(internal_sizes)}"
        )
    arrays = {}
    for field in ("params", "state"):
        a = np.asarray(getattr(fk, field), dtype=np.float64)
        if a.ndim != 1:
            raise UvdpInputError(f"{where}: {field} must be a flat array (shape {a.shape})")
        arrays[field] = np.ascontiguousarray(a)
    return replace(fk, **arrays)


def make_ocean(plant, rng: np.random.Generator):
    """(ocean.Sea | None, ocean.Current | None) of [plant.waves] and a Gauss–Markov
    [plant.current], from the run's ocean RNG (its two spawned children: the waves' and the
    current's draws never shift each other). A constant ``velocity`` current is no Current."""
    from uvdp_mj import ocean

    rng_waves, rng_current = rng.spawn(2)
    sea = None
    w = plant.waves
    if w is not None:
        try:
            sea = ocean.realise_sea(
                rng_waves, w.hs, w.tp, gamma=w.gamma, direction=w.direction,
                spreading=w.spreading, components=w.components, water_depth=w.water_depth,
                ramp_time=w.ramp_time,
            )  # fmt: skip
        except ValueError as exc:
            raise UvdpInputError(f"plant.waves: {exc}") from None
    c = plant.current
    current = None
    if c.speed is not None:
        inf = math.inf
        try:
            current = ocean.make_current(
                rng_current, c.speed, speed_std=c.speed_std,
                speed_time_constant=c.speed_time_constant or inf, speed_min=c.speed_min,
                speed_max=inf if c.speed_max is None else c.speed_max, direction=c.direction,
                direction_std=c.direction_std,
                direction_time_constant=c.direction_time_constant or inf,
                direction_min=-inf if c.direction_min is None else c.direction_min,
                direction_max=inf if c.direction_max is None else c.direction_max,
                bounds=c.bounds,
            )  # fmt: skip
        except ValueError as exc:
            raise UvdpInputError(f"plant.current: {exc}") from None
    return sea, current


def sea_summary(sea) -> dict:
    """The realised sea for the Result (JSON-ready): its parameters and components (SI, rad)."""
    return {
        "hs": sea.hs, "tp": sea.tp, "gamma": sea.gamma, "direction": sea.direction,
        "spreading": sea.spreading, "water_depth": sea.water_depth, "ramp_time": sea.ramp_time,
        "components": sea.n_components, "variance": sea.variance,
        "amp": sea.amp.tolist(), "omega": sea.omega.tolist(),
    }  # fmt: skip


def _t200_rows(VN: np.ndarray, vehicle, plant, h: float) -> int:
    """Fill the t200 rows of VN (loop.t200_thrusters); returns 1 if the vehicle has a t200.

    A t200's dead-band is its curve's (user field 5), never eq. 26: its dead-zone and lag rows of
    plant.thruster_update are neutral (0, 0, α = 1). plant.deadzone.level = "thruster" leaves the
    dead-band to the controller (a thrust command meets eq. 26 with D± = d·F_max±, the thruster's
    deadzone_lower/upper); otherwise the loop inverts the curve (no dead-zone left). Rotor
    dynamics: the model's (user field 6), or with plant.thrusters.lag a first-order lag of
    plant.thrusters.time_constant (default: the thruster's, for K(s) its dominant lag).
    """
    is_t200 = [t.model == "t200" for t in vehicle.thrusters]
    if not any(is_t200):
        return 0
    dz = plant.deadzone
    if dz.level == "thruster" and (dz.lower is not None or dz.upper is not None):
        raise UvdpInputError(
            "plant.deadzone.lower/upper: a t200 thruster's dead-band is its curve's (the model's "
            "user field 5); at level 'thruster' leave the bounds out"
        )
    bank = tm.bank(vehicle.thrusters, h)
    tc = plant.thrusters
    for j, t in enumerate(vehicle.thrusters):
        if not is_t200[j]:
            continue
        d, k_pos, k_neg, _ = bank["params"][j]
        VN[L.N_MODEL, j] = tm.MODEL_T200
        VN[L.N_MAP, j] = 1.0 if dz.level == "thruster" else 0.0
        VN[L.N_TD, j], VN[L.N_TKP, j], VN[L.N_TKN, j] = d, k_pos, k_neg
        VN[L.N_DZ_LO, j] = VN[L.N_DZ_HI, j] = 0.0
        VN[L.N_LAG, j] = 1.0
        if tc.lag:
            Ad, Bd, C, D = tm.first_order(tc.time_constant or t.time_constant, h)
        else:
            Ad, Bd, C, D = bank["Ad"][j], bank["Bd"][j], bank["C"][j], bank["D"][j]
        VN[L.N_AD : L.N_AD + 9, j] = np.ravel(Ad)
        VN[L.N_BD : L.N_BD + 3, j] = Bd
        VN[L.N_CD : L.N_CD + 3, j] = C
        VN[L.N_DD, j] = D
    return 1


def _faults(faults, vehicle) -> np.ndarray:
    names = [t.name for t in vehicle.thrusters]
    rows = []
    for i, f in enumerate(faults):
        if isinstance(f.thruster, str):
            if f.thruster not in names:
                raise UvdpInputError(
                    f"plant.faults[{i}].thruster: no thruster named '{f.thruster}' "
                    f"(have {', '.join(names)})"
                )
            j = names.index(f.thruster)
        else:
            j = int(f.thruster)
            if j >= len(names):
                raise UvdpInputError(
                    f"plant.faults[{i}].thruster: index {j} out of range (0..{len(names) - 1}); "
                    f"give a name: {', '.join(f'{k} = {n!r}' for k, n in enumerate(names))}"
                )
        value = 0.0 if f.value is None else float(f.value)
        t = vehicle.thrusters[j]
        if f.kind == "stuck" and not t.min_thrust <= value <= t.max_thrust:
            raise UvdpInputError(
                f"plant.faults[{i}].value: a thruster stuck at {value:g} N is outside its limits "
                f"[{t.min_thrust:g}, {t.max_thrust:g}] N"
            )
        rows.append((float(f.at), j, FAULT_KINDS[f.kind], value))
    rows.sort(key=lambda r: r[0])
    return np.array(rows, float).reshape(-1, 4)


def _lost_thrusters(faults: np.ndarray) -> list[tuple[float, int]]:
    """(time, thruster) of the faults that take a thruster out of the allocation (off,
    stuck, efficiency 0), in time order."""
    return [
        (float(f[0]), int(f[1]))
        for f in faults
        if int(f[2]) in (FAULT_OFF, FAULT_STUCK) or (int(f[2]) == FAULT_EFFICIENCY and f[3] == 0.0)
    ]


def _final_setpoint(ref, t_end: float) -> np.ndarray:
    """y_d active at t_end (m, rad)."""
    wp = _waypoints(ref)
    return wp[np.flatnonzero(wp[:, 0] <= t_end + 1e-12)[-1], 1:]


def metric_bands(y_final: np.ndarray, eta0: np.ndarray, z_tolerance: float):
    """(settling band, z band) per DOF in SI/rad, from the overall step |y_d(T) − η(0)|.

    Settling: SETTLE_FRACTION·step (ZERO_STEP_BAND when the step is 0); z: z_tolerance·step in m
    and deg (z_tolerance·1 m or 1° when the step is 0). See uvdp_mj.metrics.
    """
    step = np.abs(y_final - eta0)
    step[3:] = np.abs(wrap_angle_array(y_final[3:] - eta0[3:]))
    zero = step <= np.r_[np.full(3, 1e-12), np.full(3, math.radians(1e-12))]
    settle = np.where(
        zero, np.r_[ZERO_STEP_BAND[:3], np.deg2rad(ZERO_STEP_BAND[3:])], SETTLE_FRACTION * step
    )
    unit = np.r_[np.ones(3), np.full(3, math.radians(1.0))]
    z_band = z_tolerance * np.where(zero, unit, step)
    return settle, z_band


def _waypoints(ref) -> np.ndarray:
    if ref.setpoint is not None:
        rows = [[0.0, *ref.setpoint]]
    else:
        rows = [list(r) for r in ref.waypoints]
    wp = np.array(rows, float)
    wp[:, 4:7] = np.deg2rad(wp[:, 4:7])
    return wp


def _noise_std(sensors) -> np.ndarray:
    """The 12 standard deviations of the sensor noise on η and η̇ (SI, rad)."""
    return np.array(
        [sensors.position_std] * 3
        + [math.radians(sensors.attitude_std)] * 3
        + [sensors.velocity_std] * 3
        + [math.radians(sensors.velocity_std)] * 3
    )


def _fill_noise(sim: Simulation, k0: int, k_end: int) -> None:
    """record="stream": put the noise of the control steps of steps k0 … k_end−1 (… k_end when
    it is the last) in the window loop.noise and set I[I_NOISE_BASE] to the first of them.

    The rows are drawn once each, in order, from the run's noise generator, so the sequence
    equals the whole table that record="memory" draws at once (``_noise``).
    """
    Ld = sim.loop
    ce = sim.ctrl_every
    k_last = k_end if k_end >= sim.n_steps else k_end - 1
    base = -(-k0 // ce)  # the first control step at or after k0
    last = k_last // ce
    count = last - base + 1
    Ld.I[L.I_NOISE_BASE] = base
    if count <= 0:
        return
    if count > Ld.noise.shape[0] or base != sim.noise_next:
        raise RuntimeError(f"noise window: steps {k0}…{k_end} out of order or longer than CHUNK")
    if sim.noise_std.any():
        Ld.noise[:count] = sim.noise_rng.standard_normal((count, 12)) * sim.noise_std
    sim.noise_next = last + 1


def _noise(sensors, n_ctrl, rng) -> np.ndarray:
    std = _noise_std(sensors)
    if not std.any():
        return np.zeros((n_ctrl, 12))
    return rng.standard_normal((n_ctrl, 12)) * std


STATUS_TEXT = {
    L.ST_NUMERICAL: "a numerical error inside a step",
    L.ST_NONFINITE: "a non-finite value appeared in the state or in the commands",
    L.ST_OBSERVER: "the observer's estimate is not finite",
    L.ST_NAV: "the navigation block failed (a sensor's queue overflowed or a window was missed)",
    L.ST_EXPLODED: f"the state left the bounds |position| ≤ {POSITION_LIMIT:g} m, "
    f"|velocity| ≤ {VELOCITY_LIMIT:g}",
}


def run(scenario, *, progress=None, engine: str = "auto", controller=None, scale=None) -> Result:
    """Run one scenario and return its Result (status 'ok' or 'diverged').

    progress: optional callable(fraction_done) called between chunks of the run.
    engine: "auto" (compiled when the controller has a kernel), "compiled" or "python".
    controller, scale: see ``build``.
    """
    sim = build(scenario, controller, scale)
    return execute(sim, progress=progress, engine=engine)


def execute(sim: Simulation, *, progress=None, engine: str = "auto", sink=None) -> Result:
    """Run a prepared Simulation to the end (or to divergence).

    sink: with ``build(record="stream")``, an object whose ``append(rows)`` takes each full
    buffer of record rows (a (rows, columns) float64 array in the layout of ``sim.layout``,
    valid only during the call) — e.g. ``uvdp_mj.store.TimeseriesWriter``. The Result then
    holds only the first and the last recorded row (``n_rows`` tells how many were recorded).
    """
    Ld = sim.loop
    if (sim.record == "stream") != (sink is not None):
        raise ValueError("a sink goes with build(record='stream'), and only with it")
    use_compiled = engine == "compiled" or (engine == "auto" and Ld.I[L.I_KIND] >= 0)
    if use_compiled and Ld.I[L.I_KIND] < 0:
        raise UvdpInputError(f"controller '{sim.controller.name}' has no compiled kernel")
    names = list(sim.internal_sizes)
    t_jit = time.perf_counter()
    if use_compiled and Ld.I[L.I_KIND] == KIND_PLUGIN:
        from uvdp_mj.controllers.kernels import plugin_cfunc

        try:
            sim.kernel_cfunc = plugin_cfunc(sim.fast_kernel.function)
        except Exception as exc:  # a typing error of the author's kernel: bad input, one line
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise UvdpInputError(
                f"controller '{sim.controller.name}': its kernel does not compile as "
                f"(t, obs, J, params, state, cmd, internals) on float64 arrays: "
                f"{type(exc).__name__}: {first}"
            ) from exc
        Ld.I[L.I_KADDR] = sim.kernel_cfunc.address
    if use_compiled:
        L.prepare_compiled(sim.model, sim.data, Ld)
    jit_time = time.perf_counter() - t_jit
    t0, c0 = time.perf_counter(), time.process_time()
    k_end = 0
    chunk = CHUNK
    if sim.record == "stream":  # a chunk must fit the buffer: ≤ step/decimation + 1 rows + final
        chunk = min(CHUNK, max(1, Ld.rec.shape[0] - 2) * sim.rec_every)
    chunk_rows = chunk // sim.rec_every + 2  # the most rows one chunk can add
    while True:
        k0, k_end = k_end, min(k_end + chunk, sim.n_steps)
        if sim.record == "stream":
            _fill_noise(sim, k0, k_end)
        sim.nav.refill(k0, k_end)
        try:
            if use_compiled:
                L.run_compiled(sim.model, sim.data, Ld, k_end)
            else:
                L.run_python(sim.model, sim.data, Ld, k_end, sim.controller, names)
        except (np.linalg.LinAlgError, ZeroDivisionError, FloatingPointError) as exc:
            # numerical breakdown inside a step (e.g. a singular J(η) at θ = ±90°): a divergence
            Ld.I[L.I_STATUS] = L.ST_NUMERICAL
            sim.numerical_error = f"{type(exc).__name__}: {exc}"
        done = Ld.I[L.I_STATUS] != L.ST_OK or k_end >= sim.n_steps
        if sink is not None and (done or Ld.I[L.I_ROW] + chunk_rows > Ld.rec.shape[0]):
            _flush(sim, sink)
        if progress is not None:
            progress(min(1.0, Ld.I[L.I_K] / max(sim.n_steps, 1)))
        if done:
            break
    wall = time.perf_counter() - t0
    sim.cpu_time = time.process_time() - c0
    sim.nav.flush()
    sim.nav_tables = sim.nav.tables()
    if sim.nav.status != 0 and Ld.I[L.I_STATUS] == L.ST_OK:
        Ld.I[L.I_STATUS] = L.ST_NAV
    if use_compiled:
        sim.controller.load_fast_state(Ld.cstate)
    return _result(sim, wall, jit_time)


def _flush(sim: Simulation, sink) -> None:
    """Hand the buffered record rows to the sink and empty the buffer (record="stream")."""
    Ld = sim.loop
    rows = int(Ld.I[L.I_ROW])
    if rows == 0:
        return
    if sim.first_row is None:
        sim.first_row = Ld.rec[0].copy()
    sim.last_row = Ld.rec[rows - 1].copy()
    sink.append(Ld.rec[:rows])
    sim.rows_flushed += rows
    Ld.I[L.I_ROW] = 0


class StridedSink:
    """A sink (``execute(sink=…)``) keeping every ``every``-th record row and the last one in
    memory: a long run's rows to draw (e.g. a comparison variant of ``uvdp run``) with memory
    bounded by n_rows / every."""

    def __init__(self, every: int):
        self.every = max(1, int(every))
        self.parts: list[np.ndarray] = []
        self.n = 0
        self.last: np.ndarray | None = None

    def append(self, rows: np.ndarray) -> None:
        start = (-self.n) % self.every  # the next global row index that is a multiple of every
        self.parts.append(rows[start :: self.every].copy())
        self.n += len(rows)
        self.last = rows[-1].copy()

    def rows(self) -> np.ndarray:
        kept = np.concatenate(self.parts) if self.parts else np.zeros((0, 0))
        if self.last is not None and (self.n - 1) % self.every:
            kept = np.vstack([kept, self.last])
        return kept


def execute_strided(sim: Simulation, max_rows: int, *, progress=None) -> Result:
    """Run a ``build(record="stream")`` Simulation keeping at most ≈ max_rows rows in memory
    (evenly strided, the first and the last kept) as the Result's arrays; the metrics are the
    full-rate ones all the same."""
    n_rows = sim.n_steps // sim.rec_every + 2
    sink = StridedSink(-(-n_rows // max(max_rows - 1, 1)))
    res = execute(sim, progress=progress, sink=sink)
    _set_arrays(res, sim, sink.rows())
    return res


def _set_arrays(res: Result, sim: Simulation, rec: np.ndarray) -> None:
    """The Result's named arrays from record rows (every layout column, result.ARRAYS)."""
    for name, sl in sim.layout.items():
        if name == "internals":
            continue
        arr = np.ascontiguousarray(rec[:, sl])
        setattr(res, name, arr[:, 0] if name in ("t", "wave_elevation", "nees") else arr)
    c = sim.layout["internals"].start
    res.internals = {}
    for name, size in sim.internal_sizes.items():
        res.internals[name] = np.ascontiguousarray(rec[:, c : c + size])
        c += size


def _result(sim: Simulation, wall: float, jit_time: float) -> Result:
    Ld = sim.loop
    if sim.record == "stream":
        # the summary needs the first and the final row; the sink has them all
        kept = [] if sim.first_row is None else [sim.first_row]
        if sim.rows_flushed > 1:
            kept.append(sim.last_row)
        rec = np.array(kept).reshape(len(kept), Ld.rec.shape[1])
        n_rows = sim.rows_flushed
    else:
        rows = int(Ld.I[L.I_ROW])
        rec = Ld.rec[:rows]
        n_rows = rows
    n = sim.vehicle.n_thrusters
    res = Result.allocate(
        0, n, {},
        scenario=sim.scenario.scenario.name, controller=sim.controller.name,
        timestep=sim.scenario.sim.timestep, control_period=sim.scenario.sim.control_period,
        record_every=sim.rec_every, thruster_names=tuple(t.name for t in sim.vehicle.thrusters),
    )  # fmt: skip
    # every layout column (result.ARRAYS), e.g. thruster_command (u for a t200, N for a linear one)
    _set_arrays(res, sim, rec)
    F = Ld.F
    res.accum = {
        "thrust_energy": float(F[L.F_ENERGY]),
        "thrust_tv": float(F[L.F_TV]),
        "max_abs_thrust": float(F[L.F_MAXU]),
        "tau_tv": float(F[L.F_TAU_TV]),
        # motion metrics (motion_metrics: every physics step; SI, rad)
        "iae": Ld.V6[L.V_IAE].tolist(),
        "ise": Ld.V6[L.V_ISE].tolist(),
        "ise_after_ramp": Ld.V6[L.V_ISE_RAMP].tolist(),
        "wave_ramp": float(F[L.F_WAVE_RAMP]),
        "settle_last_out": Ld.V6[L.V_LAST_OUT].tolist(),
        "z_last_out": Ld.V6[L.V_LAST_OUT_Z].tolist(),
        "z_band": Ld.V6[L.V_Z_BAND].tolist(),
        # health (loop.health_accumulate: every applied step)
        "thrust_tv_lowpass": float(F[L.F_TV_LP]),
        "saturated_steps": int(F[L.F_SAT_STEPS]),
        "post_transient_steps": int(F[L.F_POST_STEPS]),
        "saturated_steps_per_thruster": [int(v) for v in Ld.VN[L.N_SAT]],
    }
    res.health_inputs = dict(sim.health or {})

    _tether_accum(res, Ld)
    res.measurements = sim.nav_tables or None
    status = int(Ld.I[L.I_STATUS])
    res.n_steps = int(Ld.I[L.I_K])
    res.n_rows = n_rows
    res.wall_time = wall
    res.cpu_time = sim.cpu_time
    res.jit_time = jit_time
    params = getattr(sim.controller, "params", None)
    if is_dataclass(params):
        res.controller_params = asdict(params)
    res.controller_preset = getattr(sim.controller, "preset", None)
    res.lam = float(F[L.F_LAM])
    res.waves = None if sim.sea is None else sea_summary(sim.sea)
    bad_warnings = [
        w for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                    mujoco.mjtWarning.mjWARN_BADQPOS)
        if sim.data.warning[int(w)].number > 0
    ]  # fmt: skip
    if status != L.ST_OK:
        res.status = "diverged"
        res.status_reason = STATUS_TEXT.get(status, "unknown")
        if status == L.ST_OBSERVER:
            res.status_reason = f"the {sim.nav.observer} observer's estimate is not finite"
        if sim.numerical_error:
            res.status_reason += f" ({sim.numerical_error})"
        res.diverged_at = res.n_steps * sim.scenario.sim.timestep
    elif bad_warnings:
        res.status = "diverged"
        res.status_reason = f"MuJoCo reported {bad_warnings[0].name} (it reset the state)"
    return res
