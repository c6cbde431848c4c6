"""Run metrics and expectation checks, computed from a Result (DESIGN.md §6 ``summary.json``).

Arrays in a Result are SI with angles in radians, sampled every ``record_every`` physics steps
(row 0 is t = 0). Every metric here is human-facing, so **angles are degrees**: per-DOF lists
are ordered [x, y, z, roll, pitch, yaw] in m (or m·s, m/s …) for the first three and deg (deg·s,
deg/s …) for the last three.

=====================  ==========================================================================
key                    definition
=====================  ==========================================================================
final_pose_error       y_d(T) − η(T) per DOF (angles wrapped to (−180°, 180°]); m, deg
rms_error              sqrt(∫ e² dt / T) of e = y_ref − y (angles wrapped); m, deg
rms_error_after_ramp   with [plant.waves]: the same from the end of the sea's start-up ramp
                       (ramp_time) on, sqrt(Σ h e² / T_after); None without waves; m, deg
iae                    ∫ |e| dt (trapezoid over every physics step); m·s, deg·s
settling_time          first time after which |y_d − y| stays within 2 % of the step |y_d(T) − y(0)|
                       (1 cm / 0.1° when the step is 0); s, None if it never settles
z_settle_time          per_dof: first time after which |z_i| stays below output.z_tolerance·|step_i|
                       (angles in deg; a zero step uses z_tolerance·1 m or 1°); max: the largest
                       (None if any DOF never settles); s
max_abs_thrust         max |u| over thrusters and time; N
thrust_energy          ∫ Σ u² dt; N²·s
thrust_tv              Σ_k Σ_i |u_i(k) − u_i(k−1)| (total variation); N
tau_tv                 the same for τ_cmd, summed over the 6 DOF; N and N·m mixed
=====================  ==========================================================================

**Metrics describe the motion, not the recording.** IAE, RMS, settling and z-settle times are
accumulated in the loop at every physics step (``uvdp_mj.simulation.loop.motion_metrics``), and the thrust
figures too, so none of them depends on ``output.decimation``: a chattering excursion between two
recorded samples still counts. A settle time is (k + 1)·h for the last step k outside the band,
None if that is the final step, if the band held less than 1 s before the end, or if the run
diverged. Only a Result built by hand (no ``accum``) falls back to the recorded samples;
``motion_metrics`` / ``thrust_source`` then say so.

**No NaN or inf ever reaches the JSON**: every non-finite number becomes ``None`` (JSON ``null``),
see ``clean``. A diverged run is summarised over the rows it recorded before stopping.

Status: ``result.status`` is "ok" or "diverged"; ``summarize`` sets ``"expectation_failed"`` when
the run was ok but an expectation failed, and ``"finished"`` when it ran without diverging but the
scenario has no ``[expect]`` (no limit and no ``expect.status``): "ok" means "ran and met its
[expect]", "finished" only "did not diverge" (exit code 0 for both). ``passed`` is True when every
expectation holds — including ``expect.status``, so a scenario that *expects* divergence passes
when it diverges; an entry on a passive DOF (``"passive": true``) is reported, never counted.

**Health** (``summary["health"]``, ``health``): whether the run looks healthy, whatever its
``[expect]`` says. All of it is accumulated in the loop at every physics step
(``uvdp_mj.simulation.loop.health_accumulate``), never from the recording.

=====================  ==========================================================================
key                    definition
=====================  ==========================================================================
chatter_index          TV(u) / TV(u_lp): the total variation of the applied thrusts Σ_k Σ_j
                       |u_j(k) − u_j(k−1)| over that of a first-order low-passed copy of them,
                       u_lp ← u_lp + a(u − u_lp), a = 1 − exp(−h/T_c), both from rest over the
                       whole run. T_c = CHATTER_TIME_CONSTANT (1 s; at least CHATTER_MIN_PERIODS
                       control periods): a DP loop's own content (reference, disturbances, its
                       closed-loop modes) lies below 1 rad/s and passes the filter almost
                       unchanged: index ≈ 1 (a step too: it is smoothed, not shortened); a ±A
                       square wave at the control rate has index ≈ 2T_c/h (≈ 2000 at 1 ms).
                       White sensor noise through the gains raises it too (pid: 12–17)
chatter                chatter_index > CHATTER_THRESHOLD (30; measured: the table below)
thrust_tv_per_second   TV(u) / T; N/s
saturation_share       share of the physics steps after the transient at which any thruster is
                       at a limit: its motor force ≥ SATURATION_FRACTION (0.999) of a non-zero
                       limit on that side (T200 limits are asymmetric; a thruster that is off or
                       stuck does not count, one with an efficiency fault by the force its motor
                       is asked for). None when the run ends before the transient does
transient_end          s: the last waypoint switch (0 for a set-point) + the pre-filter's 2 %
                       settling time (slowest DOF, closed form of eq. 6 from rest)
within_tolerance       every |final_pose_error_i| ≤ tolerance_i, tolerance = max(TOLERANCE_STEP ·
                       |step_i|, floor_i), floor = TOLERANCE_LENGTH · L in position (L = ∛∇, the
                       side of a cube of the displaced volume) and TOLERANCE_ATTITUDE in attitude;
                       False for a diverged run
=====================  ==========================================================================

A chatter index above the threshold or a saturation share above SATURATION_WARN_SHARE adds a
warning (``health_warnings``: the terminal and ``summary.json`` ``warnings``). ``within_tolerance``
leaves the vehicle's passive DOFs out and, on an observer, adds 3σ of the estimate
(``estimate_sigma``); ``outside_tolerance`` names the DOFs that miss it. ``health.estimate.sensors``
counts each sensor's samples (``sensor_health``: received, used, rejected by the χ² gate, lost), a
share rejected above REJECTED_WARN_SHARE (10 %) is warned of, and an unhealthy estimate's reason
is the observer's, with its likely cause.

**Steady state and faults** (``steady_state``, ``fault_recovery``; DESIGN.md §10), from the loop's
station-keeping accumulators (``loop.station_accumulate``, every physics step):

=====================  ==========================================================================
key                    definition
=====================  ==========================================================================
steady_state.window    [t0, t1] s: ``output.steady_state_window``, else [transient_end, duration]
steady_state.rms/max   per DOF of e = y_d − η over the window (attitude wrapped); m, deg
watch_circle           p50, p95, max of √(e_x² + e_y²) over the window; m (percentiles from a
                       log histogram: at most PERCENTILE_RESOLUTION = 0.5 % above the exact one)
heading_band           p95, max of |e_ψ| over the window; deg
passive_dofs           the vehicle's passive DOFs: in rms/max, never in a verdict or tolerance
faults[i].recovery     peak_error (m), recovery_time (s, back inside the pre-fault watch circle's
                       p95 for good; null if never), rms_after (6; m, deg), pre_fault_p95 (m)
=====================  ==========================================================================

**The chatter threshold, measured** (2026-12-20, full runs of the shipped files; the index for
T_c = 0.1 / 0.25 / 0.5 / 1 / 2 s, computed from every-step records by the same filter):

==========================================  =============================  =================
run                                          index (T_c = 0.1 … 2 s)        thrust TV, N/s
==========================================  =============================  =================
smooth: paper_case_projected (drfnn)        1.07 1.17 1.30 **1.51** 1.86   200
smooth: pid_paper_deadzone                  1.07 1.19 1.39 **1.76** 2.49   383
smooth: bluerov2 survey_pid                 1.05 1.11 1.17 **1.26** 1.46   4.3
smooth: bluerov2 heading turn, pid (¹)      1.01 1.02 1.04 **1.07** 1.11   0.99
smooth: suite waves_rexrov / waves_bluerov2 **1.42** / **1.92** (T_c = 1 s)   781 / 7.7
smooth: suite current45_heading             1.27 1.72 2.34 **3.35** 5.01   123
sensor noise, pid: suite noise_lag          7.78 10.1 12.6 **16.4** 23.5   3 780
sensor noise, pid: yaw_waypoints (Ω = 0.5)  6.89 8.26 9.70 **12.4** 17.9   1 040
noise, drfnn crisp: yaw_waypoints           9.92 13.1 15.5 **18.9** 25.7   1 940 (1.9× pid)
noise, drfnn paper: suite noise_lag         2.79 6.20 11.5 **20.7** 36.2   11 700 (3.1× pid)
noise, smc / ctpid: suite noise_lag         **54.7** / **68.9** (T_c = 1 s)   14 600 / 15 100 (4×)
chatter: paper_case (crisp compensator)     173  421  814  **1560** 2990   5.3·10⁶ (TV 5.3·10⁸ N)
chatter: bluerov2 heading turn, robust (¹)  8.55 20.3 37.9 **67.5** 114    297 (300× pid)
chatter: bluerov2 survey_drfnn_robust       8.25 19.6 36.3 **63.9** 105    620 (144× pid)
chatter: bluerov2 thruster_failure, robust  8.81 21.7 42.6 **82.4** 155    1 270 (630× pid)
chatter: bluerov2 station_keeping, paper    5.66 13.5 26.8 **53.4** 107    14 000 (61 % saturated)
==========================================  =============================  =================

(¹) issue 20's case: ``heading_turn_*.toml`` with ``plant.deadzone.level = "thruster"`` (the
T200 dead-band left to the controller), a 0.22 m/s beam current and a 30° heading change.

White sensor noise through the gains raises the index as the filter gets slower, as chatter
does; a fixed T_c keeps one threshold for every scenario (with T_c = 1/Ω of the pre-filter, the
same kind of noise through pid gave 12.6 on Ω = 2 and 17.9 on Ω = 0.5). At T_c = 1 s the smooth
runs stay below 3.4, sensor noise through pid at 12–17, and every run whose thrust TV is ≥ 10×
pid's on the same case at 53 or more: the threshold 30 sits between (×1.8 above the noisy pid,
÷1.8 below the least chattering run). Noise amplified by a high-gain law (smc, ctpid: 4× pid's TV)
is flagged too; the warning then says the scenario has sensor noise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uvdp_mj.config.scenario import DOF_NAMES

ANGLE = slice(3, 6)
#: settling band when the step is zero: 1 cm, 0.1°
ZERO_STEP_BAND = np.array([0.01, 0.01, 0.01, 0.1, 0.1, 0.1])
#: 2 % settling band
SETTLE_FRACTION = 0.02

UNITS = {
    "final_pose_error": "m, deg",
    "rms_error": "m, deg",
    "rms_error_after_ramp": "m, deg",
    "iae": "m·s, deg·s",
    "settling_time": "s",
    "z_settle_time": "s",
    "max_abs_thrust": "N",
    "thrust_energy": "N²·s",
    "thrust_tv": "N",
    "tau_tv": "N, N·m",
    "wall_time": "s",
    "jit_time": "s",
    "cpu_time": "s",
    "steps_per_second": "1/s",
    "steps_per_cpu_second": "1/s",
}


def clean(obj: Any) -> Any:
    """JSON-safe copy: numpy → Python, non-finite floats → None, tuples → lists."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return clean(obj.tolist())
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def wrap_rad(a: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) to (−π, π]."""
    return a - 2.0 * np.pi * np.ceil((a - np.pi) / (2.0 * np.pi))


def to_deg(a: np.ndarray) -> np.ndarray:
    """A copy of a (…, 6) array with the angle columns in degrees."""
    out = np.array(a, dtype=float)
    out[..., ANGLE] = np.rad2deg(out[..., ANGLE])
    return out


def pose_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a − b for poses (…, 6), angles wrapped; SI/rad in, m/deg out."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d[..., ANGLE] = wrap_rad(d[..., ANGLE])
    return to_deg(d)


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    if len(t) < 2:
        return np.zeros(y.shape[1:]) if y.ndim > 1 else np.float64(0.0)
    return np.trapezoid(y, t, axis=0)


MIN_DWELL = 1.0  # s: a settle time needs the band to hold at least this long before the end


def settle_time(
    t: np.ndarray, err: np.ndarray, band: np.ndarray, min_dwell: float = MIN_DWELL
) -> list[float | None]:
    """Per column: the first time after which |err| ≤ band for the rest of the run (None: never).

    Returns t[k+1] where k is the last sample outside the band (t[0] if never outside). A band
    entered less than ``min_dwell`` before the end does not count as settled (None): one sample
    inside at the last instant is not settling. A non-finite error counts as outside.
    """
    out: list[float | None] = []
    if len(t) == 0:
        return [None] * err.shape[1]
    outside = ~(np.abs(err) <= band)  # NaN → outside
    for j in range(err.shape[1]):
        idx = np.flatnonzero(outside[:, j])
        if idx.size == 0:
            out.append(float(t[0]))
        elif idx[-1] == len(t) - 1:
            out.append(None)
        elif t[-1] - t[idx[-1] + 1] < min_dwell:
            out.append(None)
        else:
            out.append(float(t[idx[-1] + 1]))
    return out


def _thrust_metrics(result) -> dict[str, Any]:
    acc = result.accum or {}
    t = result.t
    u = result.thrust
    has = all(k in acc for k in ("max_abs_thrust", "thrust_energy", "thrust_tv"))
    if has:
        out = {k: acc[k] for k in ("max_abs_thrust", "thrust_energy", "thrust_tv")}
        out["thrust_source"] = "accumulated"
    else:
        finite = u[np.isfinite(u)] if u.size else u
        out = {
            "max_abs_thrust": float(np.max(np.abs(finite))) if finite.size else None,
            "thrust_energy": float(_trapz(np.sum(u**2, axis=1), t)) if u.size else 0.0,
            "thrust_tv": float(np.sum(np.abs(np.diff(u, axis=0)))) if len(u) > 1 else 0.0,
            "thrust_source": "recorded",
        }
    if "tau_tv" in acc:
        out["tau_tv"] = acc["tau_tv"]
    elif len(result.tau_cmd) > 1:
        out["tau_tv"] = float(np.sum(np.abs(np.diff(result.tau_cmd, axis=0))))
    else:
        out["tau_tv"] = 0.0
    return out


def _motion_metrics(result, acc) -> dict[str, Any]:
    """IAE, RMS, settling and z-settle times from the loop's full-rate accumulators."""
    h = result.timestep
    k_end = int(result.n_steps)
    T = k_end * h
    deg = np.r_[np.ones(3), np.full(3, 180.0 / math.pi)]

    def settled(last_out) -> list[float | None]:
        if result.status != "ok":
            return [None] * 6  # a run that did not finish has not settled
        out: list[float | None] = []
        for k in np.asarray(last_out, float):
            t_in = 0.0 if k < 0 else (k + 1) * h
            out.append(None if k >= k_end or T - t_in < MIN_DWELL else float(t_in))
        return out

    z_per = settled(acc["z_last_out"])
    # waves: the RMS after the sea's start-up ramp as well (the whole run's includes the ramp)
    ramp = float(acc.get("wave_ramp") or 0.0)
    k0 = math.ceil(ramp / h - 1e-9) if ramp > 0 else 0
    T_after = (k_end - k0 + 1) * h
    after = (
        np.sqrt(np.asarray(acc["ise_after_ramp"]) / T_after) * deg
        if ramp > 0 and k0 <= k_end and "ise_after_ramp" in acc
        else None
    )
    return {
        "iae": np.asarray(acc["iae"]) * deg,
        "rms_error": np.sqrt(np.asarray(acc["ise"]) / T) * deg if T > 0 else np.zeros(6),
        "rms_error_after_ramp": after,
        "settling_time": settled(acc["settle_last_out"]),
        "z_settle_time": {
            "per_dof": z_per,
            "max": None if any(v is None for v in z_per) else max(z_per),
            "tolerance": np.asarray(acc["z_band"]) * deg,
        },
        "motion_metrics": "full rate (every physics step)",
    }


def _recorded_motion_metrics(result, t, T, step, z_tolerance) -> dict[str, Any]:
    """The same metrics from the recorded (possibly decimated) samples."""
    e_deg = to_deg(result.e)
    dist = pose_diff(result.setpoint, result.eta)
    band = np.where(step > 1e-12, SETTLE_FRACTION * step, ZERO_STEP_BAND)
    zscale = np.where(step > 1e-12, step, 1.0)
    z_per = settle_time(t, to_deg(result.z), z_tolerance * zscale)
    return {
        "iae": _trapz(np.abs(e_deg), t),
        "rms_error": (
            np.sqrt(_trapz(e_deg**2, t) / T) if T > 0 else np.sqrt(np.mean(e_deg**2, axis=0))
        ),
        "settling_time": settle_time(t, dist, band),
        "z_settle_time": {
            "per_dof": z_per,
            "max": None if any(v is None for v in z_per) else max(z_per),
            "tolerance": z_tolerance * zscale,
        },
        "motion_metrics": "recorded samples",
    }


def compute_metrics(result, z_tolerance: float = 0.01) -> dict[str, Any]:
    """The per-DOF and thrust metrics of a Result (see the module docstring); not yet cleaned."""
    t = np.asarray(result.t, float)
    n = len(t)
    T = float(t[-1] - t[0]) if n > 1 else 0.0
    m: dict[str, Any] = {}
    if n == 0:
        nan6 = [None] * 6
        m.update(
            final_pose_error=nan6,
            rms_error=nan6,
            iae=nan6,
            settling_time=nan6,
            z_settle_time={"per_dof": nan6, "max": None},
        )
    else:
        m["final_pose_error"] = pose_diff(result.setpoint[-1], result.eta[-1])
        step = np.abs(pose_diff(result.setpoint[-1], result.eta[0]))
        m["step"] = step
        acc = result.accum or {}
        if "iae" in acc:
            m.update(_motion_metrics(result, acc))
        else:  # a Result built by hand: from the recorded samples
            m.update(_recorded_motion_metrics(result, t, T, step, z_tolerance))
    m.update(_thrust_metrics(result))
    m["health"] = health(result, m["final_pose_error"] if n else None, m.get("step"))
    station = station_from_accum(result.accum or {})
    if station is not None:
        m["steady_state"] = steady_state(result, station)
    m["n_steps"] = int(result.n_steps)
    m["n_samples"] = n if getattr(result, "n_rows", None) is None else int(result.n_rows)
    m["sim_time"] = float(t[-1]) if n else 0.0
    m["wall_time"] = float(result.wall_time)
    m["jit_time"] = float(getattr(result, "jit_time", 0.0))
    m["steps_per_second"] = result.n_steps / result.wall_time if result.wall_time > 0 else None
    cpu = float(getattr(result, "cpu_time", 0.0))
    m["cpu_time"] = cpu
    m["steps_per_cpu_second"] = result.n_steps / cpu if cpu > 0 else None
    return m


# -- station keeping ------------------------------------------------------------------------------
#: the steady-state percentiles' relative resolution: the histogram's bin ratio − 1 (loop.HIST_RATIO;
#: a percentile is its bin's upper edge: at most 0.5 % above the exact one, never below it; values
#: below loop.HIST_LO = 0.1 mm or 1e-4 deg share one bin)
PERCENTILE_RESOLUTION = 0.005


def station_from_accum(acc: dict[str, Any]) -> dict[str, Any] | None:
    """The station-keeping accumulators (``station_*`` of a Result's accum, state.station_accum)
    as one dict, the faults (state.STATION_FAULT) as a list of dicts; None for a Result without
    them."""
    from uvdp_mj.simulation.state import STATION_FAULT

    if "station_steps" not in acc:
        return None
    st = {k[len("station_"):]: v for k, v in acc.items()
          if k.startswith("station_") and not k.startswith("station_fault_")}  # fmt: skip
    fields = tuple(key for key, *_ in STATION_FAULT)
    cols = [acc[f"station_fault_{f}"] for f in fields]
    st["faults"] = [
        dict(zip(fields, vals, strict=True)) | {"r95": vals[1] if vals[1] >= 0 else math.nan}
        for vals in zip(*cols, strict=True)
    ]
    return st


def _percentile(hist, n, p, station, vmax) -> float | None:
    from uvdp_mj.simulation.loop import hist_quantile

    if n <= 0:
        return None
    return float(hist_quantile(np.asarray(hist, float), float(n), p, station["hist_lo"],
                               station["hist_logr"], float(vmax)))  # fmt: skip


def steady_state(result, station: dict) -> dict[str, Any]:
    """The steady-state block (DESIGN.md §10) from the loop's full-rate station-keeping
    accumulators (loop.station_accumulate: every physics step in the window, never decimated).

    e = y_d − η, the error from the set-point (attitude wrapped): ``rms`` sqrt(Σe²/N) and ``max``
    max |e| per DOF over the N steps of ``window`` [t0, t1] (s; ``output.steady_state_window``, by
    default from the transient's end, ``health.transient_end``, to the end of the run), m and deg;
    ``watch_circle`` the 50th and 95th percentiles and the max of the horizontal distance
    √(e_x² + e_y²) (m); ``heading_band`` the 95th percentile and the max of |e_ψ| (deg). The
    percentiles come from a fixed histogram in the loop (memory independent of the duration):
    the inverted-CDF percentile's bin's upper edge, at most PERCENTILE_RESOLUTION (0.5 %) above
    the exact one (never below). ``passive_dofs``: the vehicle's passive DOFs (e.g. the standard
    BlueROV2's pitch), reported in rms and max but left out of every verdict and tolerance.
    All None when no step fell in the window (it starts after the run ended or diverged)."""
    hin = getattr(result, "health_inputs", None) or {}
    n = int(station["steps"])
    deg = np.r_[np.ones(3), np.full(3, 180.0 / math.pi)]
    win = hin.get("steady_state_window") or [station["k0"] * result.timestep,
                                              station["k1"] * result.timestep]  # fmt: skip
    out: dict[str, Any] = {
        "window": [float(win[0]), float(win[1])],
        "samples": n,
        "rms": np.sqrt(np.asarray(station["sse"]) / n) * deg if n else [None] * 6,
        "max": np.asarray(station["max"]) * deg if n else [None] * 6,
        "watch_circle": {
            "p50": _percentile(station["distance_hist"], n, 0.50, station, station["distance_max"]),
            "p95": _percentile(station["distance_hist"], n, 0.95, station, station["distance_max"]),
            "max": station["distance_max"] if n else None,
        },
        "heading_band": {
            "p95": _percentile(station["heading_hist"], n, 0.95, station, station["heading_max"]),
            "max": station["heading_max"] if n else None,
        },
        "passive_dofs": list(hin.get("passive_dofs") or []),
        "percentile_resolution": PERCENTILE_RESOLUTION,
    }
    return out


def fault_recovery(result, station: dict, index: int) -> dict[str, Any]:
    """The recovery of fault ``index`` (scenario order; DESIGN.md §10 ``faults[i].recovery``) from
    the loop's full-rate accumulators (loop.station_accumulate), from the fault's onset step t_f
    (the first step at or after its ``at``) to the end of the run:

    ``peak_error`` the largest horizontal distance from the set-point (m); ``recovery_time`` the
    time from t_f after which the horizontal distance stays within ``pre_fault_p95`` (the watch
    circle's p95 over the steady-state window's steps before the fault), 0 if it never left it,
    None if it is outside at the end, if it held less than MIN_DWELL (1 s) before the end, if the
    run diverged, or if no steady-state step precedes the fault (a fault inside the transient:
    no watch circle of before); ``rms_after`` sqrt(Σe²/N) per DOF of e = y_d − η over those steps
    (m, deg). All None for a fault that never happens (at or after the end)."""
    f = station["faults"][index]
    h = float(result.timestep)
    k_end = int(result.n_steps)
    n = int(f["steps"])
    deg = np.r_[np.ones(3), np.full(3, 180.0 / math.pi)]
    r95 = f["r95"] if math.isfinite(f["r95"]) else None
    out: dict[str, Any] = {
        "onset": f["onset_step"] * h,
        "pre_fault_p95": r95,
        "peak_error": f["peak"] if n else None,
        "recovery_time": None,
        "rms_after": np.sqrt(np.asarray(f["sse"]) / n) * deg if n else None,
    }
    if n and r95 is not None and result.status == "ok":
        last = f["last_out"]
        if last < 0:
            out["recovery_time"] = 0.0
        else:
            t_in = (last + 1) * h
            if last < k_end and k_end * h - t_in >= MIN_DWELL:
                out["recovery_time"] = t_in - f["onset_step"] * h
    return out


#: a scenario holds station when its one set-point is this close to the initial pose (m,
#: horizontal; deg, heading): a start 1.4 m off (suite calm_station_keeping) is an approach to
#: the station, the paper case's 5.4 m step a manoeuvre (ranked on the IAE)
HOLD_DISTANCE, HOLD_HEADING = 1.5, 15.0


def holds_station(scenario) -> bool:
    """Whether a scenario holds station: one constant set-point (``reference.setpoint``, or a
    single waypoint) within HOLD_DISTANCE horizontally and HOLD_HEADING in heading of the initial
    pose. Compare and the leaderboard rank such a scenario on its watch circle (the steady-state
    p95), a manoeuvre or a tracking one on the IAE."""
    ref = scenario.reference
    if ref.setpoint is not None:
        sp = list(ref.setpoint)
    elif len(ref.waypoints or []) == 1:
        sp = list(ref.waypoints[0][1:])
    else:
        return False
    p0 = list(scenario.vehicle.initial_pose)
    dpsi = (float(sp[5]) - float(p0[5]) + 180.0) % 360.0 - 180.0
    return math.hypot(sp[0] - p0[0], sp[1] - p0[1]) <= HOLD_DISTANCE and abs(dpsi) <= HOLD_HEADING


# -- health ---------------------------------------------------------------------------------------
#: s, the chatter filter's time constant T_c: one value for every scenario, so that one threshold
#: holds (measured for T_c = 0.1 … 2 s: the module docstring; 1/Ω of the pre-filter made the
#: index of sensor noise through pid 12.6 on Ω = 2 and 17.9 on Ω = 0.5)
CHATTER_TIME_CONSTANT = 1.0
#: chatter when TV(u)/TV(u_lp) exceeds this (measured at T_c = 1 s: smooth runs 1.0–3.4, sensor
#: noise through pid 12–17, chattering runs 53–1560; the module docstring)
CHATTER_THRESHOLD = 30.0
#: the chatter filter's time constant is at least this many control periods
CHATTER_MIN_PERIODS = 10
#: a thruster is "at a limit" from this fraction of it on
SATURATION_FRACTION = 0.999
#: a saturation share after the transient above this is sustained saturation (a warning)
SATURATION_WARN_SHARE = 0.05
#: within_tolerance: a fraction of the step, floored by a fraction of the vehicle's length L
#: (positions) and an angle (attitudes, deg)
TOLERANCE_STEP = SETTLE_FRACTION  # the settling band (2 %)
TOLERANCE_LENGTH = 0.01
TOLERANCE_ATTITUDE = 0.5


def chatter_time_constant(control_period: float) -> float:
    """T_c (s) of the chatter filter: CHATTER_TIME_CONSTANT, at least CHATTER_MIN_PERIODS
    control periods."""
    return max(CHATTER_TIME_CONSTANT, CHATTER_MIN_PERIODS * float(control_period))


def prefilter_settle_time(zeta, omega, band: float = SETTLE_FRACTION) -> float:
    """The slowest DOF's 2 % settling time (s) of the pre-filter (eq. 6) for a step from rest:
    the last time |y_ref − y_d| > band·|step| (closed form, any ξ > 0)."""
    zeta = np.broadcast_to(np.asarray(zeta, float), (6,))
    omega = np.broadcast_to(np.asarray(omega, float), (6,))
    worst = 0.0
    for z, w in {(float(a), float(b)) for a, b in zip(zeta, omega, strict=True)}:
        # the slowest decay rate σ bounds the horizon: the error is below band well before 30/σ
        sigma = w * (z - math.sqrt(z * z - 1.0)) if z > 1.0 else z * w
        if not sigma > 1e-12:  # a pre-filter this slow never settles within any run
            return math.inf
        t = np.linspace(0.0, 30.0 / sigma, 60001)
        if abs(z - 1.0) < 1e-9:
            e = (1.0 + w * t) * np.exp(-w * t)
        elif z > 1.0:
            r = w * math.sqrt(z * z - 1.0)
            s1, s2 = -z * w + r, -z * w - r
            e = (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)
        else:
            wd = w * math.sqrt(1.0 - z * z)
            e = np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))
        out = np.flatnonzero(np.abs(e) > band)
        if out.size:
            worst = max(worst, float(t[min(out[-1] + 1, t.size - 1)]))
    return worst


def transient_end(last_switch: float, zeta, omega) -> float:
    """s: the last waypoint switch (0 for a set-point) + the pre-filter's settling time."""
    return float(last_switch) + prefilter_settle_time(zeta, omega)


def vehicle_length(volume: float, mass: float, rho: float) -> float:
    """L (m) = ∛∇, the side of a cube of the displaced volume (∛(m/ρ) when the model has no
    volume): RexROV 1.23 m, BlueROV2 Heavy 0.24 m."""
    v = volume if volume and volume > 0 else (mass / rho if rho > 0 else 0.0)
    return float(v) ** (1.0 / 3.0)


def health_tolerance(step, length: float | None) -> np.ndarray:
    """The final-error tolerance per DOF (m, deg) of ``within_tolerance`` for the step (m, deg)."""
    step = np.abs(np.asarray(step, float))
    floor = np.r_[np.full(3, TOLERANCE_LENGTH * (length or 0.0)), np.full(3, TOLERANCE_ATTITUDE)]
    return np.maximum(TOLERANCE_STEP * step, floor)


#: the EKF's mean 9-state NEES above which its estimate is called overconfident: the χ²(9)
#: 99.9 % quantile (a consistent filter's per-step NEES has mean 9, and its mean over many steps
#: spreads less than one sample: a mean above one sample's 99.9 % quantile is overconfidence)
NEES_LIMIT = 27.877


#: a sensor whose share of fixes refused by the observer's gate exceeds this is warned of
REJECTED_WARN_SHARE = 0.10


def sensor_health(tables, observer: str | None, t_end: float) -> dict[str, dict[str, Any]]:
    """``health.estimate.sensors`` (DESIGN.md §10): per sensor (its name) the counts of its samples
    over the run, from its measurement table (``Result.measurements``, the ``measurements/``
    Parquet files): ``received`` every sample the sensor produced; ``lost`` those with no valid
    channel (a dropout, an outage, out of range or without bottom lock); ``rejected`` those the
    observer's χ² gate refused (the table's ``gate`` = 0); ``used`` those the observer took: the
    EKF's fused samples (``gate`` = 1), and for a sample without an innovation (the EKF's IMU,
    every sensor of the passive observer) a valid one available by the end; 0 for the truth
    observer (it takes none). ``rejected_share`` = rejected / received. What is left over
    (received − used − rejected − lost) was still pending at the end or older than the EKF's
    replay buffer."""
    out: dict[str, dict[str, Any]] = {}
    for m in tables or []:
        n = len(m.t_valid)
        # (n, channels); a sensor that produced no sample has an empty table of any shape
        lost = ~np.asarray(m.valid, bool).reshape(n, -1).any(axis=1) if n else np.zeros(0, bool)
        gate = np.asarray(m.extra.get("gate", np.full(n, -3)))
        rejected = int(np.count_nonzero(gate == 0))
        if observer == "truth" or observer is None:
            used = 0
        elif np.any(gate >= 0) or (observer == "ekf" and m.kind != "imu"):
            used = int(np.count_nonzero(gate == 1))
        else:  # no innovation: the observer takes every valid sample it is given
            used = int(np.count_nonzero(~lost & (np.asarray(m.t_avail) <= t_end + 1e-9)))
        out[m.name] = {
            "kind": m.kind,
            "received": n,
            "used": used,
            "rejected": rejected,
            "lost": int(np.count_nonzero(lost)),
            "rejected_share": rejected / n if n else None,
        }
    return out


def estimate_health(acc: dict[str, Any], sensors=None, observer: str | None = None):
    """The estimate's health of a [navigation] run from the loop's full-rate accumulators
    (loop.estimate_accumulate), over the whole run — a filter overconfident in a manoeuvre is
    unhealthy even if the manoeuvre is the reference's transient; None without [navigation].

    ``position_rms`` (m, x y z) and ``attitude_rms`` (deg, φ θ ψ): RMS of η̂ − η over the
    control steps (the estimate the controller is given against that step's truth: 0 for the
    truth observer); ``nees_mean``: the EKF's 9-state NEES averaged over the same steps (None for
    truth and passive); ``unhealthy`` with its ``reason``: a
    NEES mean above ``NEES_LIMIT`` (overconfident: the truth lies outside what the filter
    believes), a NEES that could not be formed (P not positive definite), or an estimate that
    is not finite. The RMS is reported, not judged: what is good depends on the sensors.
    """
    if "estimate_steps" not in acc:
        return None
    sensors = sensors or {}
    n = acc["estimate_steps"]
    sse = np.asarray(acc["estimate_sse"], float)
    rms = np.sqrt(sse / n) if n > 0 else np.full(6, np.nan)
    finite = bool(np.all(np.isfinite(rms))) or n == 0
    ns = acc.get("nees_steps") or 0
    nees = acc["nees_sum"] / ns if ns > 0 else None
    bad = acc.get("nees_not_finite") or 0
    reason = None
    if not finite:
        reason = "the estimate is not finite"
    elif bad:
        reason = f"the EKF's covariance was not positive definite at {bad} control steps"
    elif nees is not None and nees > NEES_LIMIT:
        reason = f"NEES mean {nees:.3g} ≫ {NEES_LIMIT:g}: the filter is overconfident"
    refused = [
        f"{name}: {100 * v['rejected_share']:.0f} % rejected"
        for name, v in sensors.items()
        if v.get("rejected_share") is not None and v["rejected_share"] > REJECTED_WARN_SHARE
    ]
    if reason is not None and nees is not None and nees > NEES_LIMIT and finite and not bad:
        # the likely cause: its covariance is smaller than its error, so its gate refuses fixes
        # that disagree with it (most often in manoeuvres, where the prediction is worst)
        reason += (
            " (its covariance is smaller than its error; its χ² gate refuses the fixes that "
            "disagree with it, most in manoeuvres)"
            if refused
            else " (its covariance is smaller than its error)"
        )
    if refused and reason is not None:
        reason = ", ".join(refused) + "; " + reason

    def listed(v):
        return [float(x) if math.isfinite(x) else None for x in v]

    return {
        "position_rms": listed(rms[:3]) if n else None,
        "attitude_rms": listed(np.degrees(rms[3:])) if n else None,
        "nees_mean": nees,
        "nees_limit": NEES_LIMIT,
        "unhealthy": reason is not None,
        "reason": reason,
        "observer": observer,
        "steps": int(n),
        "sensors": sensors,
    }


def health(result, final_pose_error, step) -> dict[str, Any]:
    """The run's health (module docstring) from the loop's accumulators; not yet cleaned."""
    acc = result.accum or {}
    hin = getattr(result, "health_inputs", None) or {}
    T = float(result.n_steps) * float(result.timestep)
    tv, tv_lp = acc.get("thrust_tv"), acc.get("thrust_tv_lowpass")
    if tv is None or tv_lp is None:
        index = None
    elif tv_lp > 0.0:
        index = tv / tv_lp
    else:
        index = 1.0 if tv == 0.0 else math.inf
    post = acc.get("post_transient_steps")
    sat = acc.get("saturated_steps")
    if post:
        share = sat / post
        per = [s / post for s in acc.get("saturated_steps_per_thruster", [])]
    else:
        share, per = None, None
    length = hin.get("vehicle_length")
    tol = health_tolerance(step if step is not None else np.zeros(6), length)
    observer = hin.get("observer")
    sensors = (
        sensor_health(getattr(result, "measurements", None), observer,
                      float(result.n_steps) * float(result.timestep))
        if "estimate_steps" in acc else None
    )  # fmt: skip
    est = estimate_health(acc, sensors, observer)
    sigma = estimate_sigma(result, est)
    if sigma is not None:  # the controller holds η̂, not η: it cannot do better than η̂'s error
        tol = tol + 3.0 * sigma
    passive = set(hin.get("passive_dofs") or [])
    judged = [j for j, name in enumerate(DOF_NAMES) if name not in passive]
    fe = final_pose_error
    within = (
        result.status == "ok"
        and fe is not None
        and all(fe[j] is not None and math.isfinite(fe[j]) for j in judged)
        and all(abs(float(fe[j])) <= tol[j] for j in judged)
    )
    unit = ("m", "m", "m", "deg", "deg", "deg")
    outside = [
        f"{DOF_NAMES[j]} {float(fe[j]):.3g} > {tol[j]:.3g} {unit[j]}"
        for j in judged
        if fe is not None and fe[j] is not None and not abs(float(fe[j])) <= tol[j]
    ]
    return {
        "chatter": bool(index is not None and math.isfinite(index) and index > CHATTER_THRESHOLD),
        "outside_tolerance": outside,
        "chatter_index": index,
        "saturation_share": share,
        "within_tolerance": bool(within),
        "chatter_threshold": CHATTER_THRESHOLD,
        "chatter_time_constant": hin.get("chatter_time_constant"),
        "thrust_tv_per_second": tv / T if (tv is not None and T > 0) else None,
        "transient_end": hin.get("transient_end"),
        "saturation_share_per_thruster": per,
        "tolerance": tol,
        "tolerance_estimate_3sigma": None if sigma is None else 3.0 * sigma,
        "passive_dofs": sorted(passive, key=DOF_NAMES.index),
        "vehicle_length": length,
        "sensor_noise": hin.get("sensor_noise"),
        "estimate": est,
    }


def estimate_sigma(result, est: dict[str, Any] | None) -> np.ndarray | None:
    """The estimate's 1σ per DOF (m, deg) that ``within_tolerance`` adds 3× of on a [navigation]
    run: the larger of the RMS of η̂ − η over the run (``health.estimate``: what the estimate's
    error was) and the observer's own final 1σ (its covariance; the ``estimate_std`` of the last
    recorded row); None without an observer, 0 for the truth."""
    if not est or est.get("position_rms") is None:
        return None
    rms = np.array([np.nan if v is None else v for v in
                    (est["position_rms"] + est["attitude_rms"])], float)  # fmt: skip
    own = np.zeros(6)
    std = getattr(result, "estimate_std", None)
    if std is not None and len(std):
        last = np.asarray(std[-1, :6], float)
        if np.all(np.isfinite(last)):
            own = to_deg(last)
    return np.fmax(np.nan_to_num(rms, nan=0.0), own)


def health_warnings(h: dict[str, Any]) -> list[str]:
    """The warnings of a health dict: chatter, sustained saturation."""

    def g(v) -> str:
        return "—" if v is None else f"{v:.3g}"

    out = []
    if h.get("chatter"):
        out.append(
            f"thrust chatter: chatter index {g(h['chatter_index'])} > {CHATTER_THRESHOLD:g} "
            f"(thrust TV {g(h.get('thrust_tv_per_second'))} N/s against its own low-passed copy, "
            f"T_c = {g(h.get('chatter_time_constant'))} s)"
            + (
                "; the scenario has sensor noise: the noise passed on by the controller's gains "
                "counts too"
                if h.get("sensor_noise")
                else ""
            )
        )
    s = h.get("saturation_share")
    if s is not None and s > SATURATION_WARN_SHARE:
        out.append(
            f"sustained saturation: a thruster at its limit {100 * s:.1f} % of the time after the "
            f"transient (t > {g(h.get('transient_end'))} s; more than "
            f"{100 * SATURATION_WARN_SHARE:g} %)"
        )
    est = h.get("estimate") or {}
    obs = f"the {est['observer']} observer's" if est.get("observer") else "the observer's"
    if est.get("unhealthy"):
        pos = est.get("position_rms") or [None] * 3
        out.append(
            f"{obs} estimate is unhealthy (the navigation's, not the "
            f"controller's): {est['reason']}; position estimate error RMS "
            f"{' / '.join(g(v) for v in pos)} m (x / y / z) over the run"
        )
    else:
        for name, v in (est.get("sensors") or {}).items():
            sh = v.get("rejected_share")
            if sh is not None and sh > REJECTED_WARN_SHARE:
                out.append(
                    f"{obs} gate rejected {v['rejected']} of {v['received']} "
                    f"{name} samples ({100 * sh:.0f} % > {100 * REJECTED_WARN_SHARE:g} %)"
                )
    return out


def format_health(h: dict[str, Any]) -> str:
    """One line: ``health: chatter no (index 1.02), saturation 0.0 % after 11.6 s, within
    tolerance yes``."""
    idx = h.get("chatter_index")
    idx_s = "—" if idx is None else f"{idx:.3g}"
    s = h.get("saturation_share")
    sat = "— (the run ends within the transient)" if s is None else f"{100 * s:.1f} %"
    te = h.get("transient_end")
    after = f" after {te:.3g} s" if (s is not None and te is not None) else ""
    line = (
        f"health: chatter {'YES' if h.get('chatter') else 'no'} (index {idx_s}), "
        f"saturation {sat}{after}, within tolerance "
        f"{'yes' if h.get('within_tolerance') else 'NO'}"
    )
    out = h.get("outside_tolerance") or []
    if out:
        line += " (" + ", ".join(out) + ")"
    est = h.get("estimate")
    if est:
        pos = est.get("position_rms") or []
        rms = max((v for v in pos if v is not None), default=None)
        nees = est.get("nees_mean")
        line += (
            f", {est.get('observer') or 'observer'} estimate "
            f"{'UNHEALTHY' if est.get('unhealthy') else 'ok'} (position error RMS ≤ "
            f"{'—' if rms is None else f'{rms:.3g}'} m"
            + ("" if nees is None else f", NEES mean {nees:.3g}")
            + ")"
        )
        if est.get("sensors"):
            line += "; sensors " + format_sensors(est["sensors"])
    passive = h.get("passive_dofs")
    if passive:
        line += f" ({', '.join(passive)} passive: not judged)"
    return line


def format_sensors(sensors: dict[str, dict[str, Any]], sep: str = ", ") -> str:
    """``dvl 417 used / 484 rejected (54 % !) / 0 lost of 901`` per sensor; ``!`` above
    REJECTED_WARN_SHARE."""
    parts = []
    for name, v in sensors.items():
        sh = v.get("rejected_share")
        pct = "" if not v.get("rejected") else (
            f" ({100 * sh:.2g} %{' !' if sh > REJECTED_WARN_SHARE else ''})"
        )  # fmt: skip
        parts.append(f"{name} {v['used']} used / {v['rejected']} rejected{pct} / {v['lost']} lost "
                     f"of {v['received']}")  # fmt: skip
    return sep.join(parts)


def _limit_entry(name: str, value: Any, limit: float) -> dict[str, Any]:
    ok = value is not None and math.isfinite(value) and abs(value) <= limit
    return {"name": name, "value": value, "limit": limit, "passed": bool(ok)}


def failed_checks(summary: dict[str, Any]) -> list[str]:
    """One line per failed ``[expect]`` check of a summary: ``FAILED name: value (limit …)``."""
    out = []
    for e in summary.get("expectations", []):
        if not e["passed"] and not e.get("passive"):
            v = f"{e['value']:.4g}" if isinstance(e["value"], float) else e["value"]
            out.append(f"FAILED {e['name']}: {v} (limit {e['limit']})")
    return out


def check_expectations(summary: dict[str, Any], expect) -> list[dict[str, Any]]:
    """Each [expect] limit → ``{name, value, limit, passed}`` (per-DOF limits: one entry per DOF,
    named e.g. ``final_pose_error.x``; values compared by absolute value, None fails).

    ``status`` is always checked (expected ``expect.status``). When divergence is expected, only the
    status is checked.
    """
    run_status = summary.get("run_status", summary.get("status"))
    out = [
        {
            "name": "status",
            "value": run_status,
            "limit": expect.status,
            "passed": run_status == expect.status,
        }
    ]
    if expect.status == "diverged":
        return out

    def val(x):
        return None if x is None or not math.isfinite(float(x)) else float(x)

    # a passive DOF (the vehicle's; e.g. the standard BlueROV2's pitch) is reported, never judged
    passive = set((summary.get("health") or {}).get("passive_dofs") or [])

    def dof_entry(name, j, v, lim):
        e = _limit_entry(f"{name}.{DOF_NAMES[j]}", v, lim)
        if DOF_NAMES[j] in passive:
            e["passive"] = True
        return e

    if expect.final_pose_error_max is not None:
        for j, lim in enumerate(expect.final_pose_error_max):
            v = val(summary["final_pose_error"][j])
            out.append(dof_entry("final_pose_error", j, v, lim))
    if expect.iae_max is not None:
        for j, lim in enumerate(expect.iae_max):
            out.append(dof_entry("iae", j, val(summary["iae"][j]), lim))
    if expect.z_settle_time_max is not None:
        v = summary["z_settle_time"]["max"]
        out.append(
            _limit_entry(
                "z_settle_time", val(v) if v is not None else None, expect.z_settle_time_max
            )
        )
    if expect.max_abs_thrust_max is not None:
        v = summary.get("max_abs_thrust")
        out.append(
            _limit_entry(
                "max_abs_thrust", val(v) if v is not None else None, expect.max_abs_thrust_max
            )
        )
    return out


def fault_entries(result, scenario) -> list[dict[str, Any]]:
    """summary.json ``faults``: one entry per [[plant.faults]] in the file's order — the
    thruster (name, 0-based ``index``, what the file ``given``), ``kind``, ``value``, ``at`` (s,
    onset: the thruster fails), ``detect_after`` (s; None for inf: never) and ``detected_at``
    (s: the step the allocation learnt of it, from the loop; None if it never did within the
    run) — and its ``recovery`` (``fault_recovery``: from the loop's station accumulators)."""
    names = tuple(getattr(result, "thruster_names", ()) or ())
    detected = (result.accum or {}).get("faults_detected_at")
    station = station_from_accum(result.accum or {})
    out = []
    for i, f in enumerate(scenario.plant.faults):
        e = f.resolved(names)
        e["detect_after"] = f.detect_after if math.isfinite(f.detect_after) else None
        if detected is not None and i < len(detected):
            e["detected_at"] = None if math.isnan(detected[i]) else float(detected[i])
        else:  # a Result without the loop's record of it (e.g. read back from an old store)
            e["detected_at"] = f.detected_at(scenario.scenario.duration)
        if station is not None and i < len(station["faults"]):
            e["recovery"] = fault_recovery(result, station, i)
        out.append(e)
    return out


def bounds_entry(result, scenario) -> dict[str, Any]:
    """summary.json ``bounds`` (full rate, loop.post_control): ``surfaced_time`` (s with the hull's
    top above the free surface; None without plant.surface), ``seabed_contact_time`` (s in
    contact with the seabed) and ``min_altitude`` (m: the hull's least clearance above it, ≤ 0 in
    contact; both None without [plant.seabed])."""
    acc = result.accum or {}
    h = scenario.sim.timestep
    bed = scenario.plant.seabed is not None

    def steps(key, on):
        return float(acc[key]) * h if on and key in acc else None

    clear = acc.get("min_seabed_clearance")
    return {
        "surfaced_time": steps("surfaced_steps", scenario.plant.surface),
        "seabed_contact_time": steps("seabed_contact_steps", bed),
        "min_altitude": float(clear) if bed and clear is not None and math.isfinite(clear)
        else None,
    }  # fmt: skip


def bounds_warnings(b: dict[str, Any] | None) -> list[str]:
    """The warnings of a summary's ``bounds``: the hull through the surface, on the seabed."""
    b = b or {}
    out = []
    if b.get("surfaced_time"):
        out.append(f"surfaced: the hull was through the free surface for {b['surfaced_time']:.3g} s "
                   "(its buoyancy reduced, thrusters above the water idle)")  # fmt: skip
    if b.get("seabed_contact_time"):
        alt = b.get("min_altitude")
        depth = "" if alt is None else f", {max(-alt, 0.0) * 1e3:.3g} mm into it at most"
        out.append(f"grounded: the hull touched the seabed for {b['seabed_contact_time']:.3g} s"
                   f"{depth}")  # fmt: skip
    return out


def summarize(result, scenario) -> dict[str, Any]:
    """Metrics, expectations and status of one run (JSON-ready: no NaN/inf, numpy → Python).

    Keys: scenario, controller, status, run_status, status_reason, diverged_at, passed, dofs, units,
    the metrics of the module docstring, n_steps, n_samples, sim_time, wall_time, steps_per_second,
    expectations (list of {name, value, limit, passed}).
    """
    m = compute_metrics(result, scenario.output.z_tolerance)
    summary: dict[str, Any] = {
        "scenario": result.scenario or scenario.scenario.name,
        "controller": result.controller or scenario.controller.name,
        "status": result.status,
        "run_status": result.status,
        "status_reason": result.status_reason,
        "diverged_at": result.diverged_at,
        "dofs": list(DOF_NAMES),
        "units": UNITS,
    }
    summary.update(clean(m))
    if "tether" in (result.accum or {}):  # [plant.tether]: sim._tether_accum (N, full rate)
        summary["tether"] = clean(result.accum["tether"])
    summary["holds_station"] = holds_station(scenario)
    # an entry per fault, in the file's order, with its detection and recovery
    summary["faults"] = clean(fault_entries(result, scenario))
    summary["bounds"] = bounds_entry(result, scenario)
    exps = check_expectations(summary, scenario.expect)
    summary["expectations"] = clean(exps)
    summary["passed"] = all(e["passed"] for e in exps if not e.get("passive"))
    if result.status == "ok" and not summary["passed"]:
        summary["status"] = "expectation_failed"
    elif result.status == "ok" and not has_expect(scenario.expect):
        summary["status"] = "finished"  # it ran; there was nothing to meet
    return clean(summary)


def has_expect(expect) -> bool:
    """Whether a scenario states an [expect]: a numeric limit or an explicit ``expect.status``."""
    return expect.has_limits() or "status" in getattr(expect, "model_fields_set", ())


def format_table(summary: dict[str, Any]) -> str:
    """A short human table: per DOF the final error (the last sample), settling time, z-criterion
    settling time, IAE, the whole run's RMS and the steady state's RMS and max; the steady-state
    line (watch circle, heading band), the faults' recovery, the health line and the status."""

    def f(v, fmt="{:.4g}"):
        return "—" if v is None else fmt.format(v)

    unit = ["m", "m", "m", "deg", "deg", "deg"]
    ss = summary.get("steady_state") or {}
    passive = set(ss.get("passive_dofs") or [])
    lines = [
        f"{'DOF':<9} {'final error':>13} {'settling s':>10} {'z-crit. s':>9} "
        f"{'IAE':>14} {'RMS run':>11} {'RMS steady':>11} {'max steady':>11}"
    ]
    for j, name in enumerate(DOF_NAMES):
        rms_ss = (ss.get("rms") or [None] * 6)[j]
        max_ss = (ss.get("max") or [None] * 6)[j]
        label = name + (" (p)" if name in passive else "")
        lines.append(
            f"{label:<9} {f(summary['final_pose_error'][j]) + ' ' + unit[j]:>13} "
            f"{f(summary['settling_time'][j]):>10} "
            f"{f(summary['z_settle_time']['per_dof'][j]):>9} "
            f"{f(summary['iae'][j]) + ' ' + unit[j] + '·s':>14} "
            f"{f(summary['rms_error'][j]) + ' ' + unit[j]:>11} "
            f"{f(rms_ss) + ' ' + unit[j]:>11} {f(max_ss) + ' ' + unit[j]:>11}"
        )
    notes = "final error: the last sample; z-crit.: |z| settled; RMS run: of y_ref − η"
    if passive:
        notes += "; (p) passive DOF: reported, never judged"
    lines.append(notes)
    if ss:
        lines.append(format_steady_state(ss))
    for e in summary.get("faults") or []:
        lines.append(format_recovery(e))
    sps = summary.get("steps_per_second")
    lines.append(
        f"max |u| {f(summary.get('max_abs_thrust'), '{:.1f}')} N, thrust energy "
        f"{f(summary.get('thrust_energy'), '{:.4g}')} N²·s, z settled by "
        f"{f(summary['z_settle_time']['max'])} s; {summary.get('n_steps')} steps in "
        f"{f(summary.get('wall_time'), '{:.2f}')} s ({f(sps, '{:,.0f}')} steps/s)"
    )
    if summary.get("health"):
        lines.append(format_health(summary["health"]))
    lines += failed_checks(summary)
    status = summary["status"]
    if summary.get("status_reason"):
        status += f" ({summary['status_reason']})"
    lines.append(f"status: {status}" + ("" if summary.get("passed", True) else "  [FAIL]"))
    return "\n".join(lines)


def format_steady_state(ss: dict[str, Any]) -> str:
    """``steady state 11.5–120 s: watch circle p50 / p95 / max 0.012 / 0.031 / 0.05 m, heading
    p95 / max 0.12 / 0.3 deg``."""

    def g(v):
        return "—" if v is None else f"{v:.3g}"

    w, hb = ss.get("watch_circle") or {}, ss.get("heading_band") or {}
    t0, t1 = ss.get("window") or (None, None)
    return (
        f"steady state {g(t0)}–{g(t1)} s (every physics step): watch circle p50 / p95 / max "
        f"{g(w.get('p50'))} / {g(w.get('p95'))} / {g(w.get('max'))} m, heading band p95 / max "
        f"{g(hb.get('p95'))} / {g(hb.get('max'))} deg"
    )


def format_recovery(entry: dict[str, Any]) -> str:
    """``fault of thruster_2 (off at 30 s): peak horizontal error 0.21 m, back inside after 4.1 s
    the pre-fault watch circle p95 0.03 m; RMS after …``."""

    def g(v):
        return "—" if v is None else f"{v:.3g}"

    r = entry.get("recovery") or {}
    rt = r.get("recovery_time")
    if rt is None:
        back = "not back inside (for good, ≥ 1 s before the end)"
    elif rt == 0.0:
        back = "never left"
    else:
        back = f"back inside after {g(rt)} s"
    rms = r.get("rms_after") or [None] * 6
    if "detected_at" not in entry:  # an entry without the loop's detection (an older summary)
        seen = ""
    elif entry["detected_at"] is None:
        seen = ", never detected"
    else:
        seen = f", detected at {g(entry['detected_at'])} s"
    return (
        f"fault of {entry.get('thruster')} ({entry.get('kind')} at "
        f"{g(entry.get('at'))} s{seen}): peak horizontal error {g(r.get('peak_error'))} m, {back} the "
        f"pre-fault watch circle p95 {g(r.get('pre_fault_p95'))} m; RMS after x / y / z "
        f"{' / '.join(g(v) for v in rms[:3])} m"
    )
