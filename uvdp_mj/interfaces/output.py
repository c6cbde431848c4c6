"""The run directory, written atomically.

``write_run`` builds everything in a hidden sibling ``.<name>.tmp-<pid>`` and renames it to the
output directory only when every file is complete; an existing output directory is replaced only
after that success. On any failure (including Ctrl-C) the temporary directory is removed and
nothing at the output path changes, so a directory that exists always is a complete run.

Contents:

``summary.json``
    metrics, expectations, status and ``health`` (``uvdp_mj.simulation.metrics.summarize``; the health
    warnings are appended to ``warnings``), ``config`` (the resolved
    scenario, ``scenario_to_dict``), ``versions`` (uvdp_mj, mujoco, numpy, rerun, python) and
    ``files`` (the written files, relative).
    JSON without NaN/inf (``null`` instead).
``timeseries.parquet``
    the recorded rows, streamed to disk while the run goes (``uvdp_mj.simulation.store``: one float64
    column per component, zstd; memory does not grow with the duration). Read it with
    ``uvdp_mj.load_timeseries(run_dir)`` (or pandas, polars, DuckDB …). The keys it returns
    (N = recorded rows, n = thrusters; SI, angles in **radians**):
    ``t`` (N,) s; ``eta``, ``nu``, ``eta_dot``, ``eta_meas``, ``eta_ref``, ``eta_ref_dot``,
    ``eta_ref_ddot``, ``setpoint``, ``e``, ``z``, ``tau_cmd``, ``tau_applied``, ``tau_dist`` (N, 6);
    ``thrust_cmd``, ``thrust`` (N, n) N; ``thruster_command`` (N, n) the command each thruster
    receives (a T200's normalised u in [−1, 1], a linear thruster's thrust command in N);
    ``fluid_velocity`` (N, 3) m/s, NED, current + waves at the vehicle origin; ``wave_elevation``
    (N,) m, positive up, at the vehicle's horizontal position (0 without ``[plant.waves]``);
    ``ctrl_<name>`` (N, k) each exported controller state;
    ``thruster_names`` (n,) str; ``units`` — {key: unit}; ``meta`` — (scenario, controller,
    timestep, control_period, record_every, lam, status, status_reason, n_steps, n_rows).
    There is no ``timeseries.npz`` any more (one format for short and long runs).
``recording.rrd``
    the rerun recording (``uvdp_mj.interfaces.rerun_sink``), if requested.
``figures/*.png``
    Figs. 4–8 (``uvdp_mj.interfaces.figures``), if requested.
``rosbag/``
    the series as a ROS 2 bag (rosbag2, MCAP; ``uvdp_mj.interfaces.rosbag``), with
    ``output.rosbag = true`` (or later: ``uvdp export RUN_DIR --rosbag``).

The recording and the figures are drawn from the store, at most ``store.MAX_VIEW_ROWS``
(20 000) rows evenly strided (first and last kept); the metrics in ``summary.json`` come from
the loop's full-rate accumulators and the final state, never from the strided view.
"""

from __future__ import annotations

import json
import os
import platform
import warnings
from contextlib import suppress
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from uvdp_mj.config.scenario import scenario_to_dict
from uvdp_mj.core.staging import check_replaceable, staged_dir, swap_in  # noqa: F401 (re-exported)
from uvdp_mj.simulation import store
from uvdp_mj.simulation.metrics import bounds_warnings, clean, health_warnings, summarize

SUMMARY = "summary.json"
TIMESERIES = store.TIMESERIES
RECORDING = "recording.rrd"
FIGURES = "figures"


def versions() -> dict[str, str | None]:
    """Versions of the software that produced a run."""

    def ver(dist: str) -> str | None:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    out = {
        "uvdp_mj": ver("uvdp-mj"),
        "mujoco": ver("mujoco"),
        "numpy": np.__version__,
        "rerun_sdk": ver("rerun-sdk"),
        "python": platform.python_version(),
    }
    return out


def build_summary(result, scenario) -> dict[str, Any]:
    """summary.json content: metrics + expectations + scenario echo + versions."""
    s = summarize(result, scenario)
    s["config"] = scenario_to_dict(scenario)
    # every parameter the controller ran with, defaults included (the file may give only some)
    s["controller_preset"] = getattr(result, "controller_preset", None)
    s["controller_params"] = dict(getattr(result, "controller_params", {}) or {})
    s["versions"] = versions()
    # the load-time warnings (also printed): a summary read later still says the limits were doubtful
    s["warnings"] = list(getattr(scenario, "warnings", ()))
    # and the run's health warnings (chatter, sustained saturation; uvdp_mj.simulation.metrics.health)
    s["warnings"] += health_warnings(s.get("health") or {})
    s["warnings"] += bounds_warnings(s.get("bounds"))  # surfaced or grounded, with the numbers
    return clean(s)


def write_json(path: str | Path, obj: Any) -> None:
    """JSON (no NaN/inf: ``clean`` first), written to a temporary file and renamed into place."""
    path = Path(path)
    text = json.dumps(clean(obj), indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        with suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_timeseries(result, path: Path) -> None:
    """timeseries.parquet of an in-memory Result (keys in the module docstring)."""
    store.write_result(result, path)


def vehicle_geometry(scenario) -> dict | None:
    """Thruster positions/directions (body frame) for the recording, from ``uvdp_mj.physics.vehicle``.

    Decoration only: returns None (with a warning) when the description is unavailable.
    """
    try:
        from uvdp_mj.physics import vehicle

        path = scenario.vehicle.model
        rep = vehicle.describe(vehicle.load_model(path), path).report()
        thr = rep["thrusters"]
        return {
            "thruster_positions": np.array([t["position"] for t in thr], dtype=float),
            "thruster_directions": np.array([t["direction"] for t in thr], dtype=float),
            # for the figures: the limits (None = unbounded), when each fault starts and how
            # long until the allocation learns of it (detect_after, s; 0 without the key)
            "thrust_limits": [(t["min_thrust"], t["max_thrust"]) for t in thr],
            "faults": [
                (f.at, f.thruster, f.kind, getattr(f, "detect_after", 0.0))
                for f in scenario.plant.faults
            ],
        }
    except Exception as exc:  # recording and figures work without it
        warnings.warn(f"recording and Fig. 8 without thruster geometry: {exc}", stacklevel=2)
        return None


def write_run(
    result,
    scenario,
    out_dir: str | Path,
    *,
    rerun: bool = True,
    plots: bool = True,
    geometry: dict | None = None,
    compare: dict | None = None,
) -> Path:
    """Write the run directory atomically (see the module docstring); returns ``out_dir``.

    geometry: thruster geometry, limits and faults for the recording and Fig. 8 (default: from the
    scenario's model file, see ``vehicle_geometry``);
    compare: {label: Result} overlaid on the figures and summarised under "variants" in
    summary.json (e.g. the paper case without its compensator, Figs. 6–7).
    """
    out_dir = Path(out_dir).resolve()
    with staged_dir(out_dir, SUMMARY) as tmp:
        write_timeseries(result, tmp / TIMESERIES)
        view = store.read_result(tmp, like=result) if (rerun or plots) else result
        finish_run(tmp, result, view, scenario, rerun=rerun, plots=plots, geometry=geometry,
                   compare=compare)  # fmt: skip
    return out_dir


def stream_run(sim, scenario, out_dir, execute, *, rerun=True, plots=True, compare=None,
               geometry=None):  # fmt: skip
    """Run ``sim`` (built with ``record="stream"``) straight into a run directory.

    ``execute(sim, sink)`` runs it (e.g. ``lambda s, k: uvdp_mj.simulation.sim.execute(s, sink=k)``) while
    its rows go to ``timeseries.parquet`` in the staged directory; the recording and the figures
    are then drawn from that store. ``compare``: a callable returning {label: Result} run after
    the main run (so that their memory is not held together), or a dict. Returns
    (out_dir, the run's Result — first and last row only, see ``sim.execute``).
    """
    out_dir = Path(out_dir).resolve()
    with staged_dir(out_dir, SUMMARY) as tmp:
        thr = tuple(t.name for t in sim.vehicle.thrusters)
        writer = store.TimeseriesWriter(tmp / TIMESERIES, sim.layout, sim.internal_sizes, thr)
        try:
            result = execute(sim, writer)
        except BaseException:
            writer.abort()
            raise
        writer.close(store.result_meta(result))
        store.release_memory()
        variants = compare() if callable(compare) else compare
        # the recording and figures are drawn by a child process that never loads numba
        # (uvdp_mj.interfaces.render): the peak RSS is the larger of the two processes', not their sum
        finish_run(tmp, result, None, scenario, rerun=rerun, plots=plots, geometry=geometry,
                   compare=variants, child=True)  # fmt: skip
    return out_dir, result


def finish_run(
    tmp: Path, result, view, scenario, *, rerun, plots, geometry, compare, child: bool = False
) -> None:
    """Write the summary (from ``result``: full-rate metrics) and the recording and figures (from
    ``view``: the rows to draw) into the staged run directory ``tmp``. ``child``: draw them in a
    child process from the store instead (``uvdp_mj.interfaces.render``; ``view`` is then unused)."""
    from uvdp_mj.interfaces.render import draw, draw_in_child

    summary = build_summary(result, scenario)
    files = {"summary": SUMMARY, "timeseries": TIMESERIES}
    meas = store.write_measurements(getattr(result, "measurements", None), tmp)
    if meas:
        files["measurements"] = meas
    if (rerun or plots) and geometry is None:
        geometry = vehicle_geometry(scenario)
    if rerun:  # the faults' onsets and detections, as this run had them (the summary's faults)
        from uvdp_mj.interfaces.rerun_sink import fault_events

        geometry = dict(geometry or {}, events=fault_events(summary.get("faults")))
    drawn, child_peak = None, None
    if child and (rerun or plots):
        try:
            out = draw_in_child(tmp, result, rerun=rerun, plots=plots, geometry=geometry,
                                compare=compare)  # fmt: skip
            drawn, child_peak = out["files"], out["peak_rss_bytes"]
        except Exception as exc:  # e.g. no fork allowed: the same files, drawn here
            warnings.warn(f"recording and figures drawn in-process ({exc})", stacklevel=2)
    if child and drawn is None and (rerun or plots):
        view = store.read_result(tmp, like=result)
    if drawn is None and (rerun or plots):
        drawn = draw(tmp, view, rerun=rerun, plots=plots, geometry=geometry, compare=compare)
    files.update(drawn or {})
    if scenario.output.rosbag:  # the series as a ROS 2 bag (uvdp_mj.interfaces.rosbag)
        from uvdp_mj.interfaces.rosbag import ROSBAG, write_rosbag

        write_rosbag(tmp, config=summary["config"])
        files["rosbag"] = ROSBAG
    summary["files"] = files
    own = store.peak_rss_bytes()  # of this process, up to here
    summary["peak_rss_bytes"] = max(own or 0, child_peak or 0) or None
    summary["peak_rss_bytes_by_process"] = {"run": own, "drawing": child_peak}
    if compare:
        summary["variants"] = {
            label: _variant_summary(res, scenario, summary) for label, res in compare.items()
        }
    write_json(tmp / SUMMARY, summary)


def _variant_summary(res, scenario, main: dict) -> dict[str, Any]:
    """The headline metrics of a comparison variant, and the IAE ratio variant / main per DOF."""
    s = build_summary(res, scenario)
    keys = ("status", "final_pose_error", "iae", "z_settle_time", "max_abs_thrust", "thrust_tv",
            "health")  # fmt: skip
    out = {k: s[k] for k in keys}
    out["status"] = res.status  # the run's own status: the main run's [expect] is not its contract
    out["iae_ratio_vs_main"] = [
        None if (a is None or b in (None, 0)) else a / b
        for a, b in zip(s["iae"], main["iae"], strict=True)
    ]
    return out


def read_summary(run_dir: str | Path) -> dict[str, Any]:
    return json.loads((Path(run_dir) / SUMMARY).read_text(encoding="utf-8"))
