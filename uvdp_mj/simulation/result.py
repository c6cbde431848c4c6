"""The result of one closed-loop run: preallocated named arrays (python-control style).

Sinks (summary, timeseries.parquet, rerun, figures) only read a Result. Arrays are sampled every
``record_every`` physics steps (row 0 is the initial state at t = 0; the last row is always the final
state at t = duration); SI units, angles in radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uvdp_mj.simulation.state import RECORD, record_of

#: name → (unit, description) of the arrays every run records (state.RECORD)
ARRAYS: dict[str, tuple[str, str]] = {c.name: (c.unit, c.meaning) for c in record_of("")}
#: the columns of each array (an int, or "n": one per thruster; "t" and wave_elevation are (N,))
COLUMNS: dict[str, int | str] = {c.name: c.width for c in RECORD}
#: arrays present only with a [plant.tether] (sim.build; state.record_layout): name → (unit, text)
TETHER_ARRAYS: dict[str, tuple[str, str]] = {
    c.name: (c.unit, c.meaning) for c in record_of("tether")
}
#: arrays present only with a [navigation] (sim.build; state.record_layout): name → (unit, text)
NAV_ARRAYS: dict[str, tuple[str, str]] = {
    c.name: (c.unit, c.meaning) for c in record_of("navigation")
}
#: the arrays of a Result that only some runs have (None otherwise)
OPTIONAL_ARRAYS = {**TETHER_ARRAYS, **NAV_ARRAYS}


#: the run statuses of a run that did not finish (a failed cell whatever its [expect] says)
RUN_FAILED = ("diverged", "controller_lost")


@dataclass
class Result:
    """Named arrays of one run plus status and in-loop accumulators.

    ``internals`` holds each exported controller state (e.g. ``"d_hat_plus"``: (N, 6)).
    ``accum`` holds full-rate accumulators (every physics step, not decimated):
    ``thrust_energy`` (N²·s, ∫Σu² dt), ``thrust_tv`` (N, Σ|Δu|), ``max_abs_thrust`` (N),
    ``tau_tv`` (N, Σ|Δτ_cmd| over the 6 DOF); per DOF (lists of 6, SI, rad): ``iae`` (∫|e|dt),
    ``ise`` (∫e²dt), ``settle_last_out`` / ``z_last_out`` (the last step k outside the settling /
    z band, −1 if never) and ``z_band`` (uvdp_mj.simulation.loop.motion_metrics); health
    (uvdp_mj.simulation.loop.health_accumulate): ``thrust_tv_lowpass`` (N, Σ|Δu_lp| of the low-passed
    thrusts), ``saturated_steps`` (steps after the transient with any thruster at a limit),
    ``post_transient_steps``, ``saturated_steps_per_thruster``.
    """

    scenario: str
    controller: str
    timestep: float
    control_period: float
    record_every: int
    thruster_names: tuple[str, ...]
    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    eta_dot: np.ndarray
    eta_meas: np.ndarray
    eta_ref: np.ndarray
    eta_ref_dot: np.ndarray
    eta_ref_ddot: np.ndarray
    setpoint: np.ndarray
    e: np.ndarray
    z: np.ndarray
    tau_cmd: np.ndarray
    tau_applied: np.ndarray
    tau_dist: np.ndarray
    thrust_cmd: np.ndarray
    thrust: np.ndarray
    thruster_command: np.ndarray
    fluid_velocity: np.ndarray
    wave_elevation: np.ndarray
    internals: dict[str, np.ndarray] = field(default_factory=dict)
    accum: dict[str, float | list[float]] = field(default_factory=dict)
    #: "ok" | "diverged" | "controller_lost" (an external controller stopped answering: the ros2
    #: bridge; RUN_FAILED) — expectation_failed is set by the scenario checks
    status: str = "ok"
    status_reason: str = ""
    diverged_at: float | None = None
    n_steps: int = 0  # physics steps actually taken
    #: rows recorded (None: len(t)); a streamed run (sim.build(record="stream")) keeps only its
    #: first and last row here, the sink (timeseries.parquet) has all n_rows
    n_rows: int | None = None
    wall_time: float = 0.0  # s, the loop only
    #: s, CPU time of the process during the loop (its threads too: the streamed output's writer);
    #: steps per CPU second compare runs on a shared machine, where wall time depends on the load
    cpu_time: float = 0.0
    jit_time: float = 0.0  # s, compiling or loading the compiled loop before it ran
    lam: float = 1.0  # λ used for z in this result
    #: the controller's parameters as resolved (defaults filled in), for the summary
    controller_params: dict = field(default_factory=dict)
    controller_preset: str | None = None  #: the [controller] preset the parameters came from
    #: the realised sea of [plant.waves] (sim.sea_summary: hs, tp, gamma, …, amp, omega), or None
    waves: dict | None = None
    #: the inputs of the health definitions (uvdp_mj.simulation.metrics.health): chatter_time_constant (s),
    #: transient_end (s), vehicle_length (m), sensor_noise (bool: [plant.sensors] declares noise),
    #: passive_dofs (names), steady_state_window ([t0, t1] s), observer (name, None without one)
    health_inputs: dict = field(default_factory=dict)
    #: with a [plant.tether] (else None): TETHER_ARRAYS
    tether_tension: np.ndarray | None = None
    tau_tether: np.ndarray | None = None
    tether_shape: np.ndarray | None = None
    #: with a [navigation] (else None): NAV_ARRAYS
    eta_hat: np.ndarray | None = None
    nu_hat: np.ndarray | None = None
    estimate_std: np.ndarray | None = None
    nees: np.ndarray | None = None
    #: with [[navigation.sensors]]: one navigation.Measurements per sensor (store.MEASUREMENTS)
    measurements: list | None = None

    @classmethod
    def allocate(
        cls,
        n_rows: int,
        n_thrusters: int,
        internals: dict[str, int],
        **meta,
    ) -> Result:
        """Preallocate every array (NaN-filled so an unwritten row can never pass as data)."""
        arrays = {}
        for name in ARRAYS:
            cols = COLUMNS[name]
            if cols == 1:
                arrays[name] = np.full(n_rows, np.nan)
            else:
                arrays[name] = np.full((n_rows, n_thrusters if cols == "n" else cols), np.nan)
        ints = {k: np.full((n_rows, size), np.nan) for k, size in internals.items()}
        return cls(**meta, **arrays, internals=ints)

    def truncate(self, n_rows: int) -> None:
        """Keep the first n_rows (after a divergence), so no unwritten NaN row remains."""
        for name in ARRAYS:
            setattr(self, name, getattr(self, name)[:n_rows])
        for name in OPTIONAL_ARRAYS:
            if getattr(self, name) is not None:
                setattr(self, name, getattr(self, name)[:n_rows])
        self.internals = {k: v[:n_rows] for k, v in self.internals.items()}

    def arrays(self) -> dict[str, np.ndarray]:
        """All named arrays, internals prefixed with ``ctrl_`` (the keys of ``load_timeseries``)."""
        out = {name: getattr(self, name) for name in ARRAYS}
        out.update({k: getattr(self, k) for k in OPTIONAL_ARRAYS if getattr(self, k) is not None})
        out.update({f"ctrl_{k}": v for k, v in self.internals.items()})
        return out
