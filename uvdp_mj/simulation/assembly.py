"""Assembling a run: each part of the loop state is filled by the assembler of its owner.

``sim.build`` is the list of these calls, in this order (each reads what the ones before it set):

=================  ==========================================================================
``begin``          the model (+ ``[vehicle.overrides]``), the nominal and the plant vehicle, the
                   step counts, the one seeded RNG split for controller, sensors, ocean and
                   navigation, and the four loop arrays (``loop.I_SIZE`` …, all zero)
``controller``     the controller resolved from its preset and reset on the nominal vehicle
``initial_state``  η₀, ν₀ into MuJoCo's qpos/qvel and the reference's initial state
``run``            the run's slots (addresses, periods, limits)
``plant``          Fossen's D_l, D_q, B, the disturbance and the constant current
``ocean``          the realised sea and the Gauss–Markov current, and their block of F
``reference``      the pre-filter (eq. 6) and the waypoints
``bounds``         the free surface and the seabed's contact plane: the hull's box, the plane
``metrics``        the full-rate metrics' bands and the z-criterion's λ
``thrusters``      limits, dead-zones (eq. 26), lag, t200 rows, effective TAM
``faults``         the fault table, checked against the vehicle
``health``         the chatter filter and the transient (metrics.health)
``sensors``        the [plant.sensors] noise table (or its streaming window)
``kernel``         the controller's compiled kernel and its command size
``tether``         the lumped-mass cable's arrays
``navigation``     the sensors' and the observer's block
``finish``         the record matrix and ``loop.LoopData`` → a ``Simulation``
=================  ==========================================================================

The slots each one fills are declared in ``loop.py`` under the same owner names
(``loop.SLOTS[...].by_owner()``): a new term takes a slot in its owner's block there and is
filled here, in its owner's assembler.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np
from numba.core.registry import CPUDispatcher

from uvdp_mj.control.controller import (
    KIND_PLUGIN,
    Controller,
    ControllerContext,
    get_controller_class,
)
from uvdp_mj.control.reference import transition_matrices
from uvdp_mj.core.errors import UvdpInputError, with_file
from uvdp_mj.physics import thruster_models as tm
from uvdp_mj.physics import vehicle as V
from uvdp_mj.physics.allocation import effective_tam
from uvdp_mj.physics.kinematics import quat_from_euler, rzyx, tzyx, wrap_angle
from uvdp_mj.physics.plant import FAULT_EFFICIENCY, FAULT_OFF, FAULT_STUCK
from uvdp_mj.physics.vehicle import VehicleDescription, describe, load_model
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation.metrics import SETTLE_FRACTION, ZERO_STEP_BAND
from uvdp_mj.simulation.metrics import wrap_rad as wrap_angle_array

#: the scenario's fault kinds → the plant's codes (one definition: uvdp_mj.physics.plant)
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

#: beyond this heading (deg) a per-DOF law in the body frame (the paper's eq. 5 split) stopped
#: converging on the paper case (README "Large headings": fine at 20°, 1.7 m off at 25°)
BODY_FRAME_MAX_HEADING = 20.0

#: with waves, the fluid at the tether's nodes is re-evaluated every this many seconds (loop.tether_physics:
#: the wave kinematics at 21 nodes cost ≈ 120 µs for 100 components, 60× a physics step); at 20 ms the
#: shortest wave of interest (a 3 s period) is sampled 150 times per period
TETHER_FLUID_PERIOD = 0.02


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
    #: why the controller was lost mid-run ("": it was not; sim.execute, ControllerLost)
    controller_lost: str = ""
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


@dataclass
class Assembly:
    """A run being assembled: what the assemblers read (the scenario, MuJoCo's objects, the
    vehicles, the RNG's children) and the loop's arrays and tables as they fill them."""

    scn: Any
    record: str
    model: mujoco.MjModel
    data: mujoco.MjData
    nominal: VehicleDescription  #: the model file's vehicle: what the controller is given
    vehicle: VehicleDescription  #: the plant (after [vehicle.overrides])
    h: float  #: s, the physics step
    n_steps: int
    ctrl_every: int
    rec_every: int
    rng_ctrl: np.random.Generator
    rng_noise: np.random.Generator
    rng_ocean: np.random.Generator
    rng_nav: np.random.Generator
    I: np.ndarray
    F: np.ndarray
    V6: np.ndarray
    VN: np.ndarray
    controller: Controller | None = None
    internal_sizes: dict | None = None
    thrust_cmd: bool = False
    eta0: Any = None  #: (6,) m, rad
    nu0: Any = None  #: (6,) m/s, rad/s
    ocean_block: Any = None  #: F's tail (loop.ocean_block)
    station_block: Any = None  #: after it: the station-keeping block (loop.station_block)
    sea: Any = None
    current: Any = None
    waypoints: Any = None
    faults: Any = None
    health: Any = None
    noise: Any = None
    fk: Any = None
    n_cmd: int = 6
    B_eff: Any = None
    B_pinv: Any = None
    TN: Any = None
    TF: Any = None
    TT: Any = None
    nav: Any = None

    @property
    def n(self) -> int:
        """The number of thrusters."""
        return self.vehicle.n_thrusters

    @property
    def level(self) -> str:
        """Where the dead-zone of eq. 26 acts: "dof", "thruster" or "none"."""
        return self.scn.plant.deadzone.level


def begin(scn, record: str) -> Assembly:
    """The model (+ overrides), the nominal and the plant vehicle, the step counts, the RNG split,
    and the loop arrays of their declared sizes."""
    if record not in RECORD_MODES:
        raise ValueError(f"record must be one of {RECORD_MODES}, not {record!r}")
    bed = scn.plant.seabed
    # the seabed is a contact plane added at load (the model files describe only the vehicle)
    model = load_model(scn.vehicle.model, None if bed is None else (bed.depth, tuple(bed.slope)))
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
            warnings.warn(where + msg, stacklevel=3)
    ov = scn.vehicle.overrides
    perturbed = any(
        getattr(ov, k) != 1.0
        for k in ("mass_scale", "added_mass_scale", "damping_scale", "buoyancy_scale")
    )
    apply_overrides(model, ov)
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    vehicle = describe(model, str(scn.vehicle.model)) if perturbed else nominal
    h = scn.sim.timestep
    # one seeded RNG, split for the controller, the sensors and the ocean (spawned children are
    # keyed by their index: adding the third leaves the first two, and every run without an
    # ocean, bit-identical)
    rng = np.random.default_rng(scn.scenario.seed)
    rng_ctrl, rng_noise, rng_ocean = rng.spawn(3)
    (rng_nav,) = rng.spawn(1)  # the 4th child: the three above are unchanged
    return Assembly(
        scn=scn, record=record, model=model, data=data, nominal=nominal, vehicle=vehicle, h=h,
        n_steps=int(round(scn.scenario.duration / h)),
        ctrl_every=int(round(scn.sim.control_period / h)), rec_every=int(scn.output.decimation),
        rng_ctrl=rng_ctrl, rng_noise=rng_noise, rng_ocean=rng_ocean, rng_nav=rng_nav,
        I=np.zeros(L.I_SIZE, np.int64), F=np.zeros(L.F_SIZE), V6=np.zeros((L.V_SIZE, 6)),
        VN=np.zeros((L.N_SIZE, vehicle.n_thrusters)),
    )  # fmt: skip


def controller(a: Assembly, controller: Controller | None, scale) -> None:
    """The scenario's controller from its preset (unless one is given), reset on the nominal
    vehicle with its own RNG; its slots: internals' size, command kind."""
    scn = a.scn
    if controller is None:
        cls = get_controller_class(scn.controller.name)
        context = controller_context(scn, a.nominal)
        values = cls.resolve(scn.controller.preset, dict(scn.controller.params), context, scale)
        try:  # with a preset the table is whole only now: its errors name the file, as at load
            controller = cls.from_config(values)
        except UvdpInputError as exc:
            raise UvdpInputError(with_file(exc, getattr(scn, "source", None))) from None
        controller.preset = scn.controller.preset
    try:
        controller.reset(a.nominal, a.rng_ctrl, scn.sim.control_period)
    except ValueError as exc:
        raise UvdpInputError(f"controller.params: {exc}") from None
    a.controller = controller
    a.internal_sizes = dict(controller.internal_sizes())
    a.thrust_cmd = controller.command == "thrusts"
    if a.thrust_cmd and a.level == "dof":
        raise UvdpInputError(
            "plant.deadzone.level: 'dof' needs a controller that commands a wrench; "
            f"'{scn.controller.name}' commands thrusts (use level = 'thruster')"
        )
    a.I[L.I_NINT] = sum(a.internal_sizes.values())
    a.I[L.I_THRUST_CMD] = 1 if a.thrust_cmd else 0
    a.F[L.F_LAM] = scn.output.z_lambda if scn.output.z_lambda is not None else controller.lam


def initial_state(a: Assembly) -> None:
    """η₀ = [x, y, z, φ, θ, ψ] and ν₀ of [vehicle] into MuJoCo's free joint (world-frame linear
    velocity R(Θ)ν₁), and the pre-filter's initial state y_d = η₀, ẏ_d = J(η₀)ν₀."""
    scn, vehicle = a.scn, a.vehicle
    qa, va = vehicle.qpos_adr, vehicle.qvel_adr
    pose = np.asarray(scn.vehicle.initial_pose, float)
    att = np.deg2rad(pose[3:])
    vel = np.asarray(scn.vehicle.initial_velocity, float)
    nu0 = np.concatenate([vel[:3], np.deg2rad(vel[3:])])
    a.data.qpos[qa : qa + 3] = pose[:3]
    a.data.qpos[qa + 3 : qa + 7] = quat_from_euler(*att)
    R0 = rzyx(*att)
    a.data.qvel[va : va + 3] = R0 @ nu0[:3]
    a.data.qvel[va + 3 : va + 6] = nu0[3:]
    mujoco.mj_forward(a.model, a.data)
    a.eta0, a.nu0 = np.concatenate([pose[:3], att]), nu0
    a.V6[L.V_REF] = a.eta0
    a.V6[L.V_REF_DOT] = np.concatenate([R0 @ nu0[:3], tzyx(att[0], att[1]) @ nu0[3:]])  # J(η₀)ν₀
    a.F[L.F_PSI_PREV] = att[2]


def run(a: Assembly) -> None:
    """The run's slots: the free body's addresses, the periods and length in steps, the limits
    beyond which it is declared diverged."""
    I, F = a.I, a.F
    I[L.I_QPOS], I[L.I_QVEL] = a.vehicle.qpos_adr, a.vehicle.qvel_adr
    I[L.I_CTRL_EVERY], I[L.I_REC_EVERY], I[L.I_NSTEPS] = a.ctrl_every, a.rec_every, a.n_steps
    F[L.F_DT] = a.h
    F[L.F_POS_LIMIT], F[L.F_VEL_LIMIT] = POSITION_LIMIT, VELOCITY_LIMIT


def plant(a: Assembly) -> None:
    """Fossen's damping D_l, D_q and buoyancy B of the plant vehicle, the sinusoidal
    disturbance of [plant.disturbance], the constant current of [plant.current]."""
    p = a.scn.plant
    a.F[L.F_DIST_OMEGA] = p.disturbance.omega
    a.F[L.F_DIST_PHASE] = p.disturbance.phase_si  # the file's degrees in rad
    a.F[L.F_BUOY] = a.vehicle.buoyancy
    a.V6[L.V_FLUID, :3] = p.current.velocity
    a.V6[L.V_DL], a.V6[L.V_DQ] = a.vehicle.D_l, a.vehicle.D_q
    a.V6[L.V_DIST] = p.disturbance.amplitude


def bounds(a: Assembly) -> None:
    """The free surface (plant.surface) and the seabed's contact plane ([plant.seabed], added to
    the model by ``begin``): their flags, the hull's box (vehicle.hull_box: the collision
    geometry), the plane, and the accumulators' start; warnings for a hull that starts through
    the surface or the floor, or whose set-point puts it into the floor."""
    scn, vehicle = a.scn, a.vehicle
    hull = V.hull_box(a.model, vehicle.body_id)
    if not hull[3:].any():  # no geoms: a cube of the displaced volume at the centre of buoyancy
        hull = np.r_[vehicle.r_b, np.full(3, 0.5 * vehicle.volume ** (1.0 / 3.0))]
    a.V6[L.V_HULL] = hull
    a.I[L.I_SURFACE] = 1 if scn.plant.surface else 0
    a.F[L.F_MIN_CLEAR] = math.inf
    bed = scn.plant.seabed
    notes = []
    R0 = rzyx(*a.eta0[3:])
    top = a.eta0[2] + R0[2] @ hull[:3] - np.abs(R0[2]) @ hull[3:]
    if scn.plant.surface and top < 0.0:
        notes.append(
            f"vehicle.initial_pose: the hull's top starts {-top:.3g} m above the free surface "
            f"(z = {a.eta0[2]:g} m; its box reaches {hull[2] - hull[5]:.3g} m above the origin)"
        )
    if bed is not None:
        point, normal = V.seabed_plane(bed.depth, bed.slope)
        a.V6[L.V_SEABED] = np.r_[normal, point[2], 0.0, 0.0]
        a.I[L.I_SEABED] = 1
        for what, eta in [("vehicle.initial_pose", a.eta0)] + [
            (f"reference set-point (t = {w[0]:g} s)", w[1:]) for w in a.waypoints
        ]:
            R = rzyx(*eta[3:])
            c = normal @ (eta[:3] + R @ hull[:3] - point) - np.abs(normal @ R) @ hull[3:]
            if c < 0.0:
                notes.append(
                    f"{what}: the hull reaches {-c:.3g} m into the seabed there (z = {eta[2]:g} "
                    f"m; the box's lowest point is {hull[2] + hull[5]:.3g} m below the origin): "
                    "it rests on the floor instead"
                )
    for msg in notes:
        where = f"{scn.source}: " if getattr(scn, "source", None) else ""
        warnings.warn(where + msg, stacklevel=3)


def ocean(a: Assembly) -> None:
    """The realised JONSWAP sea and the Gauss–Markov current (their own RNG), their slots, and
    F's ocean block (appended by ``finish``)."""
    sea, current = make_ocean(a.scn.plant, a.rng_ocean)
    I, F = a.I, a.F
    F[L.F_WAVE_DEPTH] = math.inf if sea is None else sea.depth
    F[L.F_WAVE_RAMP] = 0.0 if sea is None else sea.ramp_time
    F[L.F_FK_MASS] = a.vehicle.buoyancy / a.vehicle.g  # ρ∇ (kg): the Froude–Krylov force's mass
    I[L.I_WAVES] = 0 if sea is None else sea.n_components
    I[L.I_CUR_GM] = 0 if current is None else 1
    I[L.I_CUR_KEY] = 0 if current is None else np.array(current.key, np.uint64).view(np.int64)
    I[L.I_OCEAN] = L.F_SIZE
    a.sea, a.current, a.ocean_block = sea, current, L.ocean_block(sea, current)


def reference(a: Assembly) -> None:
    """The pre-filter's ζ, ω (eq. 6) per DOF and the waypoint table (t, y_d in m, rad)."""
    pf = a.scn.reference.prefilter
    a.V6[L.V_ZETA] = _per(pf.zeta, 6, "reference.prefilter.zeta")
    a.V6[L.V_OMEGA] = _per(pf.omega, 6, "reference.prefilter.omega")
    a.waypoints = _waypoints(a.scn.reference)


def metrics(a: Assembly) -> None:
    """The settling and z bands of the full-rate metrics, from the overall step; the
    station-keeping block (loop.station_accumulate): the steady-state window in steps and each
    fault's onset step."""
    scn = a.scn
    a.V6[L.V_SETTLE_BAND], a.V6[L.V_Z_BAND] = metric_bands(
        _final_setpoint(scn.reference, a.n_steps * a.h), a.eta0, scn.output.z_tolerance
    )
    a.V6[L.V_LAST_OUT] = a.V6[L.V_LAST_OUT_Z] = -1.0
    t0, t1 = steady_state_window(scn, a.waypoints)
    # the steps k with t0 ≤ k·h ≤ t1 (a window after the end — also a transient that never ends,
    # e.g. a pre-filter with Ω → 0 — has no sample: an empty block)
    k0 = math.ceil(t0 / a.h - 1e-9) if t0 <= a.n_steps * a.h else a.n_steps + 1
    k1 = min(math.floor(t1 / a.h + 1e-9), a.n_steps)
    # a fault acts from the first step with k·h ≥ at (loop._apply_faults)
    onsets = [math.ceil(float(f.at) / a.h - 1e-9) for f in scn.plant.faults]
    a.station_block = L.station_block(k0, k1, onsets)


def steady_state_window(scn, waypoints) -> tuple[float, float]:
    """[t0, t1] (s) of the steady-state statistics: ``output.steady_state_window``, else from the
    transient's end (metrics.transient_end: the last waypoint switch + the pre-filter's settling
    time) to the end of the run."""
    if scn.output.steady_state_window is not None:
        t0, t1 = scn.output.steady_state_window
        return float(t0), float(t1)
    return _transient_end(scn, waypoints), float(scn.scenario.duration)


def _transient_end(scn, waypoints) -> float:
    from uvdp_mj.simulation import metrics as M

    pf = scn.reference.prefilter
    switches = waypoints[waypoints[:, 0] <= scn.scenario.duration + 1e-12, 0]
    return M.transient_end(float(switches.max()), pf.zeta_vec(), pf.omega_vec())


def thrusters(a: Assembly) -> None:
    """Limits, the dead-zone of eq. 26 (per DOF or per thruster), the first-order lag, the t200
    rows, and the allocation's effective TAM and its pseudo-inverse."""
    scn, vehicle, VN, n, h = a.scn, a.vehicle, a.VN, a.n, a.h
    level = a.level
    a.I[L.I_DOF_DZ] = 1 if level == "dof" else 0
    a.I[L.I_REALLOC] = 1
    if level == "dof":
        a.V6[L.V_DOF_LO] = _per(scn.plant.deadzone.lower, 6, "plant.deadzone.lower")
        a.V6[L.V_DOF_HI] = _per(scn.plant.deadzone.upper, 6, "plant.deadzone.upper")
    for j, t in enumerate(vehicle.thrusters):  # the sites (loop._ventilate at the surface)
        VN[L.N_TPOS : L.N_TPOS + 3, j] = t.position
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
    a.I[L.I_T200] = _t200_rows(VN, vehicle, scn.plant, h)
    a.B_eff, a.B_pinv = effective_tam(vehicle.tam, np.ones(n), np.ones(n, bool), vehicle.actuated)


def faults(a: Assembly) -> None:
    """The fault table (t, thruster, kind, value), checked against the vehicle; warnings for a
    fault after the end and for a thrust-commanding controller (no re-allocation)."""
    scn, vehicle = a.scn, a.vehicle
    a.faults = _faults(scn.plant.faults, vehicle)
    # an under-actuated vehicle re-allocating a wrench: a fault must not take an actuated
    # direction away (its passive subspace would no longer be the one the presets assume); a
    # fully actuated vehicle keeps the best-effort least-squares re-allocation it always had
    if not all(vehicle.actuated) and not a.thrust_cmd:
        msg = V.fault_rank_error(vehicle, _lost_thrusters(a.faults))
        if msg:
            raise UvdpInputError(msg)
    for i, f in enumerate(scn.plant.faults):
        if f.at >= scn.scenario.duration:
            warnings.warn(
                f"plant.faults[{i}].at = {f.at:g} s is not before the end of the run "
                f"(scenario.duration = {scn.scenario.duration:g} s): the fault never happens",
                stacklevel=3,
            )
    if a.thrust_cmd and len(a.faults):
        warnings.warn(
            f"controller '{scn.controller.name}' commands thrusts itself: its thrusts are applied "
            "as commanded, without re-allocation around the failed thruster",
            stacklevel=3,
        )
    _warn_body_frame_heading(scn, a.controller)


def health(a: Assembly) -> None:
    """The health slots (loop.health_accumulate) and their definitions' inputs."""
    a.health = _health_inputs(a.scn, a.vehicle, a.waypoints, a.F, a.I)


def sensors(a: Assembly) -> None:
    """The [plant.sensors] noise on η and η̇ per control step: the whole table (drawn now), or
    for record="stream" a window that execute refills from the same generator."""
    n_ctrl = a.n_steps // a.ctrl_every + 1
    if a.record == "stream":
        a.noise = np.zeros((min(n_ctrl, CHUNK // a.ctrl_every + 2), 12))
    else:
        a.noise = _noise(a.scn.plant.sensors, n_ctrl, a.rng_noise)


def kernel(a: Assembly) -> None:
    """The controller's compiled kernel (a plug-in's checked), its kind and command size."""
    fk = a.controller.fast_kernel()
    n_cmd = a.n if a.thrust_cmd else 6
    if fk is not None and fk.kind == KIND_PLUGIN:
        fk = _checked_plugin_kernel(fk, a.controller, n_cmd, a.internal_sizes)
    a.fk = fk
    a.n_cmd = fk.n_cmd if fk is not None else n_cmd
    a.I[L.I_KIND] = fk.kind if fk is not None else -1
    a.I[L.I_NCMD] = a.n_cmd


def tether(a: Assembly) -> None:
    """[plant.tether]'s arrays (TN, TF, TT) and slots, or the placeholders."""
    a.TN, a.TF, a.TT = _tether_arrays(a.scn, a.model, a.vehicle, a.I, a.h, a.eta0, a.sea, a.current)


def navigation(a: Assembly) -> None:
    """[navigation]'s block (sensors and observer, NavBlock), or NavBlock.empty."""
    a.nav = _nav_block(a.scn, a.nominal, a.h, a.eta0, a.nu0, a.rng_nav, a.I)
    a.F[L.F_NEES_K] = -1.0  # no step's NEES computed yet


def finish(a: Assembly) -> Simulation:
    """The record matrix of its layout, ``loop.LoopData`` of everything assembled, and the
    ``Simulation`` that ``execute`` runs."""
    scn, vehicle, I, n = a.scn, a.vehicle, a.I, a.n
    n_int = int(I[L.I_NINT])
    n_rows = (
        a.n_steps // a.rec_every + 1 + (1 if a.n_steps % a.rec_every else 0)
    )  # + the final state
    n_rows = {"memory": n_rows, "stream": min(n_rows, STREAM_ROWS), "none": 0}[a.record]
    layout = L.record_layout(n, n_int, a.TN.shape[1] if I[L.I_TETHER] else 0, bool(I[L.I_NAV]))
    fk = a.fk
    I[L.I_STATION] = L.F_SIZE + len(a.ocean_block)
    loopdata = L.LoopData(
        I=I, F=np.concatenate([a.F, a.ocean_block, a.station_block]), V6=a.V6, VN=a.VN,
        M_RB=np.ascontiguousarray(vehicle.M_RB), M_A=np.ascontiguousarray(vehicle.M_A),
        M_inv=np.linalg.inv(vehicle.M_RB + vehicle.M_A), tam=np.ascontiguousarray(vehicle.tam),
        B_eff=a.B_eff, B_pinv=np.ascontiguousarray(a.B_pinv),
        r_b=np.asarray(vehicle.r_b, float).copy(),
        v_current=np.asarray(scn.plant.current.velocity, float).copy(),
        Phi=transition_matrices(a.V6[L.V_ZETA], a.V6[L.V_OMEGA], a.h), waypoints=a.waypoints,
        faults=a.faults, noise=a.noise,
        act_ids=np.array([t.actuator_id for t in vehicle.thrusters], np.int64),
        R=np.eye(3), J=np.eye(6), obs=np.zeros(36), cmd=np.zeros(a.n_cmd),
        internals=np.zeros(n_int),
        cparams=fk.params if fk is not None else np.zeros(1),
        cstate=fk.state if fk is not None else np.zeros(1),
        rec=np.full((n_rows, layout["internals"].stop), np.nan), TN=a.TN, TF=a.TF, TT=a.TT,
        nf=a.nav.nf, ni=a.nav.ni, nstd=np.zeros(12),
    )  # fmt: skip
    _scale_current(scn, loopdata, a.eta0)
    stream = a.record == "stream"
    return Simulation(
        scn, a.model, a.data, vehicle, a.controller, loopdata, layout, a.internal_sizes,
        a.n_steps, a.ctrl_every, a.rec_every, sea=a.sea, current=a.current, fast_kernel=fk,
        record=a.record, health=a.health, nav=a.nav,
        noise_rng=a.rng_noise if stream else None,
        noise_std=sensor_noise_std(scn.plant.sensors) if stream else None,
    )  # fmt: skip


# -- the parts' helpers ------------------------------------------------------------------------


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


def make_ocean(plant, rng: np.random.Generator):
    """(ocean.Sea | None, ocean.Current | None) of [plant.waves] and a Gauss–Markov
    [plant.current], from the run's ocean RNG (its two spawned children: the waves' and the
    current's draws never shift each other). A constant ``velocity`` current is no Current."""
    from uvdp_mj.physics import ocean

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
        # one row of state.FT_* (detected at: the loop writes it), sorted by onset
        row = np.empty(L.FT_SIZE)
        row[L.FT_ONSET], row[L.FT_THRUSTER], row[L.FT_KIND] = f.at, j, FAULT_KINDS[f.kind]
        row[L.FT_VALUE], row[L.FT_DETECT] = value, f.at + f.detect_after
        row[L.FT_DETECTED], row[L.FT_INDEX] = np.nan, i
        rows.append(row)
    rows.sort(key=lambda r: r[L.FT_ONSET])
    return np.array(rows, float).reshape(-1, L.FT_SIZE)


def _lost_thrusters(faults: np.ndarray) -> list[tuple[float, int]]:
    """(time, thruster) of the faults that take a thruster out of the allocation (off,
    stuck, efficiency 0), in time order."""
    return [
        (float(f[L.FT_ONSET]), int(f[L.FT_THRUSTER]))
        for f in faults
        if int(f[L.FT_KIND]) in (FAULT_OFF, FAULT_STUCK)
        or (int(f[L.FT_KIND]) == FAULT_EFFICIENCY and f[L.FT_VALUE] == 0.0)
    ]


def _waypoints(ref) -> np.ndarray:
    if ref.setpoint is not None:
        rows = [[0.0, *ref.setpoint]]
    else:
        rows = [list(r) for r in ref.waypoints]
    wp = np.array(rows, float)
    wp[:, 4:7] = np.deg2rad(wp[:, 4:7])
    return wp


def _final_setpoint(ref, t_end: float) -> np.ndarray:
    """y_d active at t_end (m, rad)."""
    wp = _waypoints(ref)
    return wp[np.flatnonzero(wp[:, 0] <= t_end + 1e-12)[-1], 1:]


def metric_bands(y_final: np.ndarray, eta0: np.ndarray, z_tolerance: float):
    """(settling band, z band) per DOF in SI/rad, from the overall step |y_d(T) − η(0)|.

    Settling: SETTLE_FRACTION·step (ZERO_STEP_BAND when the step is 0); z: z_tolerance·step in m
    and deg (z_tolerance·1 m or 1° when the step is 0). See uvdp_mj.simulation.metrics.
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


def controller_context(scn, nominal) -> ControllerContext:
    """What a preset rule is told about the scenario (``ControllerContext``): the nominal vehicle,
    the control period, the dead-zone level, the declared noise of [plant.sensors] and of the
    observer's sensors, the thrusters' lag, the disturbance's time scale."""
    sn = scn.plant.sensors
    th = scn.plant.thrusters
    lag = None
    if th is not None and th.lag:
        own = [float(t.time_constant) for t in nominal.thrusters]
        lag = float(th.time_constant) if th.time_constant is not None else max(own, default=0.0)
    return ControllerContext(
        nominal,
        scn.sim.control_period,
        scn.plant.deadzone.level,
        (sn.position_std, sn.attitude_std, sn.velocity_std),
        thruster_lag=lag,
        estimate_std=declared_estimate_std(scn),
        disturbance_time_scale=disturbance_time_scale(scn),
    )


def declared_estimate_std(scn) -> tuple[float, float, float] | None:
    """(position m, attitude deg, velocity m/s) standard deviations of the estimate an observer
    builds from [[navigation.sensors]], from the sensors' declared noise: position the most precise
    fix (a USBL's fraction × the slant range from its transceiver to the initial pose, a GPS's
    noise; horizontal), attitude the AHRS's mean noise, velocity the DVL's per-beam noise (the
    bottom-track velocity dominates the EKF's velocity). A stand-in for the observer's steady
    covariance, known before the run; None with the truth observer or no [navigation]."""
    from uvdp_mj.navigation.sensors import _DEFAULT_NOISE

    nav = getattr(scn, "navigation", None)
    if nav is None or nav.observer == "truth" or not nav.sensors:
        return None
    eta0 = np.asarray(scn.vehicle.initial_pose, float)
    pos, att, vel = [], [], []
    for sen in nav.sensors:
        n = sen.noise if sen.noise is not None else _DEFAULT_NOISE[sen.kind]
        n = np.atleast_1d(np.asarray(n, float))
        if sen.kind == "usbl":
            tr = np.asarray(sen.transceiver if sen.transceiver is not None else (0, 0, 0), float)
            pos.append(float(n[0]) * float(np.linalg.norm(eta0[:3] - tr)))
        elif sen.kind == "gps":
            pos.append(float(n[0]))
        elif sen.kind == "ahrs":
            att.append(float(np.mean(n)))
        elif sen.kind == "dvl":
            vel.append(float(n[-1]))
    return (min(pos, default=0.0), min(att, default=0.0), min(vel, default=0.0))


def disturbance_time_scale(scn) -> float:
    """The declared disturbance's shortest time scale, s: the Gauss–Markov current's correlation
    times (where its std is > 0), the waves' peak period; 0 when the disturbance is steady."""
    ts = []
    c = scn.plant.current
    if c is not None:
        if getattr(c, "speed_std", 0.0) and c.speed_time_constant:
            ts.append(float(c.speed_time_constant))
        if getattr(c, "direction_std", 0.0) and c.direction_time_constant:
            ts.append(float(c.direction_time_constant))
    w = scn.plant.waves
    if w is not None and w.hs > 0:
        ts.append(float(w.tp))
    return min(ts, default=0.0)


def sensor_noise_std(sensors) -> np.ndarray:
    """The 12 standard deviations of the sensor noise on η and η̇ (SI, rad)."""
    return np.array(
        [sensors.position_std] * 3
        + [math.radians(sensors.attitude_std)] * 3
        + [sensors.velocity_std] * 3
        + [math.radians(sensors.velocity_std)] * 3
    )


def _noise(sensors, n_ctrl, rng) -> np.ndarray:
    std = sensor_noise_std(sensors)
    if not std.any():
        return np.zeros((n_ctrl, 12))
    return rng.standard_normal((n_ctrl, 12)) * std


def _health_inputs(scn, vehicle, waypoints, F, I) -> dict:
    """Set the loop's health constants (loop.health_accumulate) and return their definitions'
    inputs (uvdp_mj.simulation.metrics: chatter filter, transient, vehicle length)."""
    from uvdp_mj.simulation import metrics

    h = scn.sim.timestep
    tc = metrics.chatter_time_constant(scn.sim.control_period)
    t_tr = _transient_end(scn, waypoints)
    F[L.F_LP_ALPHA] = -math.expm1(-h / tc)
    F[L.F_SAT_FRACTION] = metrics.SATURATION_FRACTION
    # the first step after the transient (past the run's end when it never settles: None share)
    I[L.I_TRANSIENT_K] = math.ceil(min(t_tr / h, float(I[L.I_NSTEPS] + 1)) - 1e-9)
    length = metrics.vehicle_length(vehicle.volume, vehicle.mass, vehicle.rho)
    sn = scn.plant.sensors
    noise = any(v > 0 for v in (sn.position_std, sn.attitude_std, sn.velocity_std))
    return {"chatter_time_constant": tc, "transient_end": t_tr, "vehicle_length": length,
            "sensor_noise": noise, "passive_dofs": list(vehicle.passive_dofs),
            "observer": scn.navigation.observer if scn.navigation is not None else None,
            "steady_state_window": list(steady_state_window(scn, waypoints))}  # fmt: skip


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
    from uvdp_mj.physics import tether as T

    rho = float(cfg.rho if cfg.rho is not None else vehicle.rho)
    g = float(model.opt.gravity[2])
    R0 = rzyx(*eta0[3:])
    r_a = np.asarray(cfg.attach, float)
    attach = eta0[:3] + R0 @ r_a
    cfg.check_reach(attach)
    fluid = np.asarray(scn.plant.current.velocity, float)
    if current is not None:
        from uvdp_mj.physics.ocean import current_velocity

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


def _scale_current(scn, loopdata, eta0) -> None:
    """[plant.current] profile: the vehicle sees velocity × factor(its initial depth)."""
    f0 = scn.plant.current.profile_factor(float(eta0[2]))
    if f0 != 1.0:
        loopdata.v_current *= f0
        loopdata.V6[L.V_FLUID, :3] *= f0


def _nav_block(scn, nominal, h, eta0, nu0, rng_nav, I):
    """The loop's navigation block of [navigation] (NavBlock.empty without one); its notes
    (a rate rounded to whole physics steps) are warned of."""
    from uvdp_mj.config.scenario import navigation_specs
    from uvdp_mj.navigation.loopstate import NavBlock

    cfg = getattr(scn, "navigation", None)
    if cfg is None:
        return NavBlock.empty(h)
    seabed = scn.plant.seabed.seabed() if scn.plant.seabed is not None else None
    params = cfg.params_si() | {"initial_eta": eta0.copy(), "initial_nu": nu0.copy()}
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
