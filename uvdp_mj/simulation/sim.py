"""Build and run one scenario: model (+ overrides) → vehicle → controller → loop → Result.

``build`` is the list of the parts' assemblers (``uvdp_mj.simulation.assembly``); ``run(scenario)``
chooses the compiled loop when the controller has a compiled kernel (the built-ins, and a plug-in
whose ``fast_kernel()`` gives an ``@njit`` kernel) and the Python loop otherwise;
``engine="python"`` forces the latter (``step()``), which is the readable reference the compiled
path is tested against.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, is_dataclass

import mujoco
import numpy as np

from uvdp_mj.control.controller import KIND_PLUGIN, Controller, ControllerLost
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation import assembly as A
from uvdp_mj.simulation import loop as L

# the assembled run and the names callers know from here (sim.make_ocean, …); the build's knobs
# CHUNK and STREAM_ROWS are read from assembly (patch them there)
from uvdp_mj.simulation.assembly import (  # noqa: F401
    FAULT_KINDS,
    POSITION_LIMIT,
    RECORD_MODES,
    TETHER_FLUID_PERIOD,
    VELOCITY_LIMIT,
    Simulation,
    apply_overrides,
    make_ocean,
    metric_bands,
)
from uvdp_mj.simulation.result import Result
from uvdp_mj.simulation.state import FT_DETECTED, FT_INDEX, SCALAR_KEYS, LoopView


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

    Each part of the loop state is filled by its owner's assembler, in this order (each reads
    what the ones before it set; ``uvdp_mj.simulation.assembly``).
    """
    a = A.begin(scenario, record)
    A.controller(a, controller, scale)
    A.initial_state(a)
    A.run(a)
    A.plant(a)
    A.ocean(a)
    A.reference(a)
    A.bounds(a)
    A.metrics(a)
    A.thrusters(a)
    A.faults(a)
    A.health(a)
    A.sensors(a)
    A.kernel(a)
    A.tether(a)
    A.navigation(a)
    return A.finish(a)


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


def sea_summary(sea) -> dict:
    """The realised sea for the Result (JSON-ready): its parameters and components (SI, rad)."""
    return {
        "hs": sea.hs, "tp": sea.tp, "gamma": sea.gamma, "direction": sea.direction,
        "spreading": sea.spreading, "water_depth": sea.water_depth, "ramp_time": sea.ramp_time,
        "components": sea.n_components, "variance": sea.variance,
        "amp": sea.amp.tolist(), "omega": sea.omega.tolist(),
    }  # fmt: skip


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
    valid only during the call) — e.g. ``uvdp_mj.simulation.store.TimeseriesWriter``. The Result then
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
    # a controller with attach/detach (e.g. the ros2 bridge; Controller docstring) sees the
    # prepared run before the first step and is let go after the last, whatever happens
    attach = getattr(sim.controller, "attach", None) if not use_compiled else None
    detach = getattr(sim.controller, "detach", None) if not use_compiled else None
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        if attach is not None:
            attach(sim)
        sim.controller_lost = _run_chunks(sim, use_compiled, names, sink, progress)
    finally:
        if detach is not None:
            detach()
    wall = time.perf_counter() - t0
    sim.cpu_time = time.process_time() - c0
    sim.nav.flush()
    sim.nav_tables = sim.nav.tables()
    if sim.nav.status != 0 and Ld.I[L.I_STATUS] == L.ST_OK:
        Ld.I[L.I_STATUS] = L.ST_NAV
    if use_compiled:
        sim.controller.load_fast_state(Ld.cstate)
    return _result(sim, wall, jit_time)


def _run_chunks(sim: Simulation, use_compiled: bool, names, sink, progress) -> str:
    """The run's chunks of steps until its end, a stop or a lost controller; returns the
    reason a controller was lost ("" if none: ``ControllerLost``)."""
    Ld = sim.loop
    lost = ""
    k_end = 0
    chunk = A.CHUNK
    if sim.record == "stream":  # a chunk must fit the buffer: ≤ step/decimation + 1 rows + final
        chunk = min(A.CHUNK, max(1, Ld.rec.shape[0] - 2) * sim.rec_every)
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
        except ControllerLost as exc:  # the run ends at this step; its rows so far are kept
            lost = str(exc) or "the controller was lost"
        done = bool(lost) or Ld.I[L.I_STATUS] != L.ST_OK or k_end >= sim.n_steps
        if sink is not None and (done or Ld.I[L.I_ROW] + chunk_rows > Ld.rec.shape[0]):
            _flush(sim, sink)
        if progress is not None:
            progress(min(1.0, Ld.I[L.I_K] / max(sim.n_steps, 1)))
        if done:
            return lost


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
        setattr(res, name, arr[:, 0] if name in SCALAR_KEYS else arr)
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
    # the full-rate accumulators (state.ACCUM: motion, health, the estimate's with a
    # [navigation], the sea's bounds; the station-keeping block) and when each fault was
    # detected (s, in plant.faults order; NaN: never)
    view = LoopView(Ld)
    res.accum = view.accum()
    res.health_inputs = dict(sim.health or {})
    detected = [math.nan] * len(Ld.faults)
    for row in Ld.faults:
        detected[int(row[FT_INDEX])] = float(row[FT_DETECTED])
    res.accum["faults_detected_at"] = detected

    _tether_accum(res, Ld)
    res.measurements = sim.nav_tables or None
    status = view.status
    res.n_steps = view.k
    res.n_rows = n_rows
    res.wall_time = wall
    res.cpu_time = sim.cpu_time
    res.jit_time = jit_time
    params = getattr(sim.controller, "params", None)
    if is_dataclass(params):
        res.controller_params = asdict(params)
    res.controller_preset = getattr(sim.controller, "preset", None)
    res.lam = view.f("LAM")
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
    elif sim.controller_lost:
        res.status = "controller_lost"
        res.status_reason = sim.controller_lost
    elif bad_warnings:
        res.status = "diverged"
        res.status_reason = f"MuJoCo reported {bad_warnings[0].name} (it reset the state)"
    return res
