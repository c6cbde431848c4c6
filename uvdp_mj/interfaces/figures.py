"""Static figures of a run (matplotlib, Agg; the ``plots`` extra), after the paper's Figs. 4–8.

=======================  ===================================================================
file                     content
=======================  ===================================================================
fig4_reference.png       y_ref per DOF (pre-filter output) with the setpoint y_d dashed
fig5_trajectory3d.png    the 3-D path η[:3] and the y_ref path, NED with z down
fig6_pose.png            η vs y_ref per DOF (6 subplots); ``compare`` runs overlaid
fig7_z.png               the extensional error z = ė + λe per DOF; ``compare`` runs overlaid
fig8_inputs.png          τ_cmd and τ_applied per DOF, and the thrusts; ``compare`` runs overlaid
fig9_wave_spectrum.png   with ``[plant.waves]``: the realised elevation spectrum at the vehicle
                         (Welch, after the ramp) and of the drawn components, against the
                         JONSWAP target; the recorded elevation below
fig10_tether.png         with ``[plant.tether]``: its shape and the force at the attach point
fig11_estimation_error   with ``[navigation]``: η̂ − η per DOF (m, deg) inside ±3σ of
.png                     ``estimate_std`` (``estimation_error_data``)
fig12_innovations.png    with ``[navigation]`` and an observer that forms innovations (ekf): each
                         sensor's innovation over its 1σ, y/√diag S, per component, with the ±3
                         lines; gated-out samples marked × (``innovation_data``)
fig13_control_error.png  with ``[navigation]``: the controller's error y_ref − η on the truth
                         and y_ref − η̂ on the estimate it steered by (``control_error_data``)
=======================  ===================================================================

Angles are plotted in degrees (axis labels carry units: m, deg, m/s, deg/s, N, N·m). Figures are
drawn on ``matplotlib.figure.Figure`` with the Agg canvas: no pyplot, no global backend change.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uvdp_mj.core.errors import UvdpInputError

DOF_LABELS = ("x", "y", "z", "φ (roll)", "θ (pitch)", "ψ (yaw)")
POSE_UNITS = ("m", "m", "m", "deg", "deg", "deg")
RATE_UNITS = ("m/s", "m/s", "m/s", "deg/s", "deg/s", "deg/s")
FORCE_LABELS = ("X (surge)", "Y (sway)", "Z (heave)", "K (roll)", "M (pitch)", "N (yaw)")
FORCE_UNITS = ("N", "N", "N", "N·m", "N·m", "N·m")
DPI = 110
#: fixed margins (fractions of the figure) instead of constrained layout: ~40 % faster to draw
MARGINS = dict(left=0.08, right=0.985, bottom=0.07, top=0.93, wspace=0.22, hspace=0.16)
#: at most this many points per line (a stride; a figure is ~1200 px wide)
MAX_POINTS = 4000


def require_matplotlib() -> None:
    """Raise a clear UvdpInputError when matplotlib (the ``plots`` extra) is not installed."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UvdpInputError(
            "figures need matplotlib: pip install 'uvdp-mj[plots]' (or run with --no-plots)"
        ) from None


def _figure(figsize, **margins):
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(**{**MARGINS, **margins})
    return fig


def _deg(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    out[:, 3:6] = np.rad2deg(out[:, 3:6])
    return out


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


class _Thin:
    """A read-only view of a Result with every array strided to at most MAX_POINTS rows."""

    def __init__(self, result):
        self._r = result
        self._k = max(1, int(np.ceil(len(result.t) / MAX_POINTS)))

    def __getattr__(self, name):
        v = getattr(self._r, name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == len(self._r.t):
            if self._k > 1:
                idx = np.r_[np.arange(0, len(v), self._k), len(v) - 1]
                return v[idx]
        return v


def _runs(result, compare, label: str | None = None) -> list[tuple[str, object]]:
    """[(label, result)]: the main run first (``label``, e.g. compare's row label
    ``pid:default``; else its controller's name), then the compared runs by their labels."""
    main = label or (f"{result.controller}" if result.controller else "run")
    runs = [(main, result)]
    for label, res in (compare or {}).items():
        runs.append((label, _Thin(res)))
    return runs


#: how each kind of event is drawn on the time axes: colour (none of a run's C0–C9), line style,
#: legend label
EVENT_STYLE = {
    "fault": ("m", "--", "fault"),
    "detected": ("m", ":", "fault detected"),
    "waypoint": ("0.35", "-.", "waypoint switch"),
}


def run_events(result, vehicle: dict | None = None) -> list[tuple[float, str, str]]:
    """The events marked on every time axis, [(t (s), kind, text)] in time order: each fault at
    its onset ``at`` (kind "fault") and, when the allocation and the controller learn of it
    later (``detect_after`` > 0 and finite), at ``at + detect_after`` ("detected"); each switch
    of the recorded set-point y_d after t = 0 ("waypoint", at the first recorded row that holds
    the new y_d). ``vehicle["faults"]``: (at, thruster, kind[, detect_after]) per fault, as
    ``output.vehicle_geometry`` gives them. Events after the run's last row are left out."""
    r = getattr(result, "_r", result)  # the full record, not a strided view
    t = np.asarray(r.t, float)
    if t.size == 0:
        return []
    t_end = float(t[-1])
    out = []
    for f in (vehicle or {}).get("faults", []) or []:
        at, thruster, kind, *rest = f
        if at > t_end:
            continue
        out.append((float(at), "fault", f"{thruster} {kind}"))
        detect = float(rest[0]) if rest and rest[0] is not None else 0.0
        if 0.0 < detect < np.inf and at + detect <= t_end:
            out.append((float(at + detect), "detected", "detected"))
    sp = np.asarray(r.setpoint, float)
    if sp.ndim == 2 and len(sp) > 1:
        with np.errstate(invalid="ignore"):
            moved = np.any(np.abs(np.diff(sp, axis=0)) > 1e-9, axis=1)
        out += [(float(t[i + 1]), "waypoint", "y_d") for i in np.flatnonzero(moved)]
    return sorted(out)


def mark_events(ax, events, *, text: bool = False) -> None:
    """Vertical lines at ``events`` (``run_events``) on ``ax``, one legend entry per kind;
    ``text``: the fault's thruster and kind written at the top of the axes."""
    seen = set()
    for t, kind, what in events:
        color, ls, label = EVENT_STYLE[kind]
        ax.axvline(t, color=color, ls=ls, lw=0.9, label=None if kind in seen else label)
        seen.add(kind)
        if text and kind != "waypoint":  # the detection a line lower: it may follow closely
            y = 1.0 if kind == "fault" else 0.93
            ax.annotate(f" {what}", (t, y), xycoords=("data", "axes fraction"), va="top",
                        fontsize=7, color=color)  # fmt: skip


def _style(i: int) -> dict:
    """Run i's line style: the main run solid, compare variants dashed on top of it, so a variant
    that coincides with the main run (e.g. the paper case without its NN) stays visible as such."""
    return {"color": f"C{i}", "ls": "-" if i == 0 else (0, (5, 3))}


def fig_reference(result, path: Path, events=()) -> Path:
    fig = _figure((10, 7))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    ref, sp = _deg(result.eta_ref), _deg(result.setpoint)
    for j, ax in enumerate(axes):
        ax.plot(result.t, ref[:, j], color="C0", label="y_ref")
        ax.plot(result.t, sp[:, j], color="k", ls="--", lw=0.8, label="y_d")
        mark_events(ax, events, text=j == 0)
        ax.set_ylabel(f"{DOF_LABELS[j]} ({POSE_UNITS[j]})")
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Fig. 4 — reference trajectory y_ref ({result.scenario})")
    return _save(fig, path)


def fig_trajectory3d(result, path: Path, compare=None, label=None) -> Path:
    fig = _figure((8, 7), left=0.02, right=0.95, bottom=0.04, top=0.95)
    ax = fig.add_subplot(projection="3d")
    for i, (name, res) in enumerate(_runs(result, compare, label)):
        ax.plot(res.eta[:, 0], res.eta[:, 1], res.eta[:, 2], **_style(i), label=name)
    ax.plot(
        result.eta_ref[:, 0],
        result.eta_ref[:, 1],
        result.eta_ref[:, 2],
        color="0.5",
        ls="--",
        lw=1,
        label="y_ref",
    )
    ax.scatter(*result.eta[0, :3], color="k", marker="o", label="start")
    sp = result.setpoint[-1]
    ax.scatter(sp[0], sp[1], sp[2], color="r", marker="*", s=80, label="y_d")
    ax.set_xlabel("x north (m)")
    ax.set_ylabel("y east (m)")
    ax.set_zlabel("z down (m)")
    ax.invert_zaxis()  # NED: depth grows downwards
    ax.legend(fontsize=8)
    ax.set_title(f"Fig. 5 — 3-D trajectory, NED ({result.scenario})")
    return _save(fig, path)


def fig_pose(result, path: Path, compare=None, label=None, events=()) -> Path:
    fig = _figure((11, 8))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    ref = _deg(result.eta_ref)
    runs = [(name, _deg(res.eta), res.t) for name, res in _runs(result, compare, label)]
    for j, ax in enumerate(axes):
        ax.plot(result.t, ref[:, j], color="k", ls="--", lw=1, label="y_ref")
        for i, (name, eta, t) in enumerate(runs):
            ax.plot(t, eta[:, j], **_style(i), lw=1.2, label=f"η ({name})")
        mark_events(ax, events, text=j == 0)
        ax.set_ylabel(f"{DOF_LABELS[j]} ({POSE_UNITS[j]})")
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    axes[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"Fig. 6 — pose η vs reference y_ref ({result.scenario})")
    return _save(fig, path)


def fig_z(result, path: Path, compare=None, label=None, events=()) -> Path:
    fig = _figure((11, 8))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    runs = [(name, _deg(res.z), res.t) for name, res in _runs(result, compare, label)]
    for j, ax in enumerate(axes):
        for i, (name, z, t) in enumerate(runs):
            ax.plot(t, z[:, j], **_style(i), lw=1.1, label=name)
        ax.axhline(0.0, color="k", lw=0.6)
        mark_events(ax, events, text=j == 0)
        ax.set_ylabel(f"z {DOF_LABELS[j]} ({RATE_UNITS[j]})")
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Fig. 7 — extensional error z = ė + λe ({result.scenario})")
    return _save(fig, path)


def fig_inputs(result, path: Path, vehicle: dict | None = None, compare=None, label=None,
               events=None) -> Path:  # fmt: skip
    """Fig. 8. ``vehicle`` (optional, ``output.vehicle_geometry``): thrust limits drawn as dotted
    lines and fault onsets as vertical lines. ``compare`` ({label: Result}, e.g. ``uvdp compare``'s
    other controllers): every run overlaid — τ_cmd (solid, one colour per run) and τ_applied
    (dotted, same colour) per DOF, and every run's thrusts in its colour."""
    return _save(inputs_figure(result, vehicle, compare, label, events), path)


#: a thrust limit is drawn (and the axis stretched to it) while it is within this factor of the
#: largest recorded |thrust|; beyond, it would flatten the thrusts: the panel names it instead
LIMIT_IN_VIEW = 2.0


def thrust_axis_limits(thrusts, limits) -> tuple[tuple[float, float], list[float], list[float]]:
    """The thrust panel's y-range (N) from the data, and which thrust limits are drawn inside
    it and which are off its scale: ((lo, hi), drawn, off). A limit is drawn when
    |limit| ≤ LIMIT_IN_VIEW · max|thrust| (then the range reaches it); 8 % margins."""
    vals = np.concatenate([np.asarray(a, float).ravel() for a in thrusts] or [np.zeros(1)])
    vals = vals[np.isfinite(vals)]
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 0.0)
    top = max(abs(lo), abs(hi))
    drawn = [b for b in limits if top > 0.0 and abs(b) <= LIMIT_IN_VIEW * top]
    off = [b for b in limits if b not in drawn]
    lo, hi = min([lo, *drawn]), max([hi, *drawn])
    pad = 0.08 * (hi - lo) if hi > lo else max(1.0, 0.1 * top)
    return (lo - pad, hi + pad), drawn, off


def inputs_figure(result, vehicle: dict | None = None, compare=None, label=None, events=None):
    """The Figure of ``fig_inputs`` (its axes: 6 DOF panels, then the thrusts). The thrust
    panel is scaled to the recorded thrusts (``thrust_axis_limits``); faults and waypoint
    switches (``run_events``) are marked on every panel."""
    vehicle = vehicle or {}
    runs = _runs(result, compare, label)
    overlay = len(runs) > 1
    events = run_events(result, vehicle) if events is None else events
    fig = _figure((11, 10.5), hspace=0.22, bottom=0.1, top=0.94)
    grid = fig.add_gridspec(4, 2)
    for j in range(6):
        ax = fig.add_subplot(grid[j % 3, j // 3])
        if not overlay:
            ax.plot(result.t, result.tau_cmd[:, j], color="C0", lw=1.0, label="τ_cmd")
            ax.plot(result.t, result.tau_applied[:, j], color="C1", lw=1.0, ls="--",
                    label="τ_applied")  # fmt: skip
        else:
            for i, (name, res) in enumerate(runs):
                ax.plot(res.t, res.tau_cmd[:, j], color=f"C{i}", lw=1.0, label=f"τ_cmd ({name})")
                ax.plot(res.t, res.tau_applied[:, j], color=f"C{i}", lw=0.9, ls=":",
                        label=f"τ_applied ({name})")  # fmt: skip
        mark_events(ax, events)
        ax.set_ylabel(f"{FORCE_LABELS[j]} ({FORCE_UNITS[j]})")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(loc="upper right", fontsize=7 if overlay else 8)
    ax = fig.add_subplot(grid[3, :])
    if not overlay:
        for i, name in enumerate(result.thruster_names):
            ax.plot(result.t, result.thrust[:, i], lw=0.9, label=name)
    else:  # every thruster of a run in the run's colour: which controller works its thrusters
        for i, (name, res) in enumerate(runs):
            for k in range(res.thrust.shape[1]):
                ax.plot(res.t, res.thrust[:, k], color=f"C{i}", lw=0.7, alpha=0.7,
                        label=f"thrusts ({name})" if k == 0 else None)  # fmt: skip
    bounds = sorted({b for pair in vehicle.get("thrust_limits", []) for b in pair if b is not None})
    ylim, drawn, off = thrust_axis_limits([res.thrust for _, res in runs], bounds)
    for k, b in enumerate(drawn):
        ax.axhline(b, color="k", ls=":", lw=1.0, label="thrust limit" if k == 0 else None)
    if off:
        ax.annotate("thrust limit " + " / ".join(f"{b:+g}" for b in off) + " N: off this scale",
                    (0.005, 0.02), xycoords="axes fraction", fontsize=7, color="0.3")  # fmt: skip
    ax.set_ylim(*ylim)
    mark_events(ax, events, text=True)
    ax.set_ylabel("thrust (N)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    if result.thruster_names:  # below the axes: the thrusts fill the plot
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.28), fontsize=7, ncols=5)
    who = ", ".join(name for name, _ in runs)
    fig.suptitle(f"Fig. 8 — control inputs ({result.scenario}, {who})")
    return fig


def welch_spectrum(x: np.ndarray, dt: float, segment: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectrum of x (unit²·s/rad) against ω (rad/s): Welch, Hann windows of
    ``segment`` s with 50 % overlap, mean removed; ∫S dω ≈ the variance of x (numpy only)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    n = int(min(len(x), max(16, round(segment / dt))))
    if len(x) < 16:
        return np.zeros(0), np.zeros(0)
    win = np.hanning(n)
    step = max(1, n // 2)
    starts = range(0, len(x) - n + 1, step)
    acc = np.zeros(n // 2 + 1)
    for i in starts:
        seg = x[i : i + n]
        acc += np.abs(np.fft.rfft((seg - seg.mean()) * win)) ** 2
    p = acc / len(starts) * dt / np.sum(win**2)  # two-sided density per Hz
    p[1:-1] *= 2.0  # one-sided
    f = np.fft.rfftfreq(n, dt)
    return 2.0 * np.pi * f, p / (2.0 * np.pi)  # per rad/s


def realised_wave_spectrum(result) -> tuple[np.ndarray, np.ndarray]:
    """(ω, S) of the recorded wave elevation after the ramp (Welch, 8 Tp segments), or empty."""
    w = getattr(result, "waves", None)
    if not w:
        return np.zeros(0), np.zeros(0)
    t = np.asarray(result.t)
    keep = (t >= w["ramp_time"]) & np.isfinite(result.wave_elevation)
    if keep.sum() < 16:
        return np.zeros(0), np.zeros(0)
    dt = float(np.median(np.diff(t[keep])))
    return welch_spectrum(result.wave_elevation[keep], dt, 8.0 * w["tp"])


def fig_wave_spectrum(result, path: Path, events=()) -> Path:
    """Fig. 9: the realised sea against its JONSWAP target (``result.waves``, sim.sea_summary)."""
    from uvdp_mj.physics.ocean import jonswap

    w = result.waves
    wp = 2.0 * np.pi / w["tp"]
    fig = _figure((10, 7.5), hspace=0.32, bottom=0.08, top=0.92)
    ax, ax2 = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2, 1]})
    om = np.linspace(0.2 * wp, 5.0 * wp, 2000)
    target = jonswap(om, w["hs"], w["tp"], w["gamma"])
    m0 = w["hs"] ** 2 / 16.0
    ax.plot(om, target, color="k", lw=1.6, label=f"JONSWAP target (m₀ = Hs²/16 = {m0:.4g} m²)")
    amp, omc = np.asarray(w["amp"]), np.asarray(w["omega"])
    if amp.size:
        dw = 4.5 * wp / amp.size  # the equal bins of ocean.realise_sea on [0.5, 5]·ω_p
        order = np.argsort(omc)
        ax.plot(omc[order], (amp**2 / (2.0 * dw))[order], "o", ms=2.5, color="C1",
                label=f"components a²/(2Δω) (Σa²/2 = {w['variance']:.4g} m²)")  # fmt: skip
    ws, S = realised_wave_spectrum(result)
    if ws.size:
        var = float(np.sum(S) * (ws[1] - ws[0]))
        peak = float(ws[np.argmax(S)])
        ax.plot(ws, S, color="C0", lw=1.2,
                label=f"recorded at the vehicle, Welch (m₀ = {var:.4g} m², ω_peak = {peak:.3g} "
                f"rad/s; target ω_p = {wp:.3g})")  # fmt: skip
    ax.set_xlim(0.0, 4.0 * wp)
    ax.set_xlabel("ω (rad/s)")
    ax.set_ylabel("S(ω) (m²·s/rad)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax2.plot(result.t, result.wave_elevation, color="C0", lw=0.7)
    ax2.axvline(w["ramp_time"], color="k", ls=":", lw=1.0, label="end of the start-up ramp")
    mark_events(ax2, events, text=True)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("η_w at the vehicle (m)")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8, loc="upper right")
    spread = "long-crested" if w["spreading"] is None else f"cos-2s, s = {w['spreading']:g}"
    depth = "deep water" if w["water_depth"] is None else f"depth {w['water_depth']:g} m"
    fig.suptitle(
        f"Fig. 9 — wave spectrum ({result.scenario}): Hs {w['hs']:g} m, Tp {w['tp']:g} s, "
        f"γ {w['gamma']:g}, {w['components']} components, {spread}, {depth}",
        fontsize=10,
    )
    return _save(fig, path)


def write_figures(
    result,
    out_dir: str | Path,
    *,
    compare: dict | None = None,
    vehicle: dict | None = None,
    measurements: dict | None = None,
    label: str | None = None,
) -> list[Path]:
    """Write Figs. 4–8 into ``out_dir`` (created), Fig. 9 when the run had waves, Fig. 10 with a
    tether, Figs. 11–13 with ``[navigation]`` (12 only with innovations); ``compare`` = {label:
    Result} overlaid on 5–8, 10, 11 and 13 (each run in its colour, named by its label; the main
    run by ``label``, e.g. ``uvdp compare``'s row label ``pid:default``, else its controller);
    ``vehicle`` (thrust limits, faults) annotates Fig. 8; faults (at their onset and, with a
    ``detect_after``, when detected) and waypoint switches are marked on every time axis
    (``run_events``); ``measurements``: the run's measurement tables
    (``store.read_measurement_tables``) for Fig. 12 (the main run's: a compare draws it in each
    run's own folder).

    Returns the written paths. Raises UvdpInputError when matplotlib is missing.
    """
    require_matplotlib()
    events = run_events(result, vehicle)
    result = _Thin(result)
    runs = _runs(result, compare, label)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        fig_reference(result, out / "fig4_reference.png", events),
        fig_trajectory3d(result, out / "fig5_trajectory3d.png", compare, label),
        fig_pose(result, out / "fig6_pose.png", compare, label, events),
        fig_z(result, out / "fig7_z.png", compare, label, events),
        fig_inputs(result, out / "fig8_inputs.png", vehicle, compare, label, events),
    ]
    if getattr(result, "waves", None):  # the full-resolution record for the spectrum
        paths.append(fig_wave_spectrum(result._r, out / "fig9_wave_spectrum.png", events))
    tethered = [(n, r) for n, r in runs if getattr(r, "tether_shape", None) is not None]
    if tethered:
        paths.append(fig_tether(tethered, out / "fig10_tether.png", events))
    navigated = [(n, r) for n, r in runs if getattr(r, "eta_hat", None) is not None]
    if navigated:
        paths.append(fig_estimation_error(navigated, out / "fig11_estimation_error.png", events))
        inn = innovation_data(measurements)
        if inn:
            paths.append(fig_innovations(runs[0], inn, out / "fig12_innovations.png", events))
        paths.append(fig_control_error(navigated, out / "fig13_control_error.png", events))
    return paths


def _as_runs(runs) -> list[tuple[str, object]]:
    """[(label, result)] from a list of them or one Result (its controller's name the label)."""
    if isinstance(runs, list | tuple) and runs and isinstance(runs[0], tuple):
        return list(runs)
    return _runs(runs, None)


def _title_runs(runs) -> str:
    """The scenario and every run's label, for a suptitle: "(scenario, pid:default, smc:default)"."""
    return f"({runs[0][1].scenario}, {', '.join(name for name, _ in runs)})"


# ==================================================================================================
# navigation (Figs. 11–13): the data each draws, then the drawing
# ==================================================================================================
#: the components of each kind's innovation (loopstate.INNOVATION_DIM) and their units as plotted
INNOVATION_LABELS = {
    "usbl": ("x (m)", "y (m)", "z (m)"),
    "dvl": ("u (m/s)", "v (m/s)", "w (m/s)"),
    "depth": ("z (m)",),
    "ahrs": ("φ (rad)", "θ (rad)", "ψ (rad)"),
    "gps": ("x (m)", "y (m)"),
}


def _wrap_pi(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, float) + np.pi) % (2.0 * np.pi) - np.pi


def _pose_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a − b per DOF (n × 6), the angles wrapped to (−π, π] then in degrees."""
    d = np.asarray(a, float) - np.asarray(b, float)
    d[:, 3:6] = np.rad2deg(_wrap_pi(d[:, 3:6]))
    return d


def estimation_error_data(result) -> dict:
    """Fig. 11's data: ``t`` (s), ``error`` = η̂ − η (n × 6; m, deg, angles wrapped) and
    ``band`` = 3·estimate_std[:, :6] (m, deg; NaN for the passive observer, 0 for truth)."""
    std = np.asarray(result.estimate_std, float)[:, :6].copy()
    std[:, 3:6] = np.rad2deg(std[:, 3:6])
    return {"t": np.asarray(result.t, float), "error": _pose_diff(result.eta_hat, result.eta),
            "band": 3.0 * std}  # fmt: skip


def control_error_data(result) -> dict:
    """Fig. 13's data: ``t`` (s), ``truth`` = y_ref − η and ``estimate`` = y_ref − η̂ (n × 6; m,
    deg, angles wrapped): the controller acts on the second; the first is what the vehicle did."""
    return {"t": np.asarray(result.t, float), "truth": _pose_diff(result.eta_ref, result.eta),
            "estimate": _pose_diff(result.eta_ref, result.eta_hat)}  # fmt: skip


def innovation_data(measurements: dict | None) -> list[dict]:
    """Fig. 12's data, one dict per sensor whose table has innovations: ``name``, ``kind``,
    ``t`` (t_valid, s), ``normalised`` = innovation / innovation_std (n × m, NaN where none),
    ``gate`` (n, the table's codes), ``labels`` (m). ``measurements``: {name: table} as
    ``store.read_measurement_tables`` returns (dicts) or ``store.load_measurements`` (objects)."""
    out = []
    for name, m in (measurements or {}).items():
        get = m.get if isinstance(m, dict) else lambda k, m=m: getattr(m, k)
        extra = get("extra") or {}
        y = extra.get("innovation")
        if y is None or y.shape[1] == 0:
            continue
        with np.errstate(invalid="ignore", divide="ignore"):
            z = np.asarray(y, float) / np.asarray(extra["innovation_std"], float)
        if not np.isfinite(z).any():
            continue  # an observer without innovations (truth, passive)
        kind = get("kind")
        labels = INNOVATION_LABELS.get(kind, tuple(str(i) for i in range(y.shape[1])))
        out.append({"name": name, "kind": kind, "t": np.asarray(get("t_valid"), float),
                    "normalised": z, "gate": np.asarray(extra["gate"]),
                    "labels": labels[: y.shape[1]]})  # fmt: skip
    return out


def fig_estimation_error(runs, path: Path, events=()) -> Path:
    """Fig. 11: η̂ − η per DOF inside its ±3σ band (``estimation_error_data``); ``runs``:
    [(label, Result)] overlaid (each its colour; a single run: the band blue, the error red), or
    one Result."""
    runs = _as_runs(runs)
    data = [(name, estimation_error_data(res)) for name, res in runs]
    single = len(runs) == 1
    fig = _figure((11, 8))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    for j, ax in enumerate(axes):
        top = 0.0
        for i, (name, d) in enumerate(data):
            band_c, line_c = ("C0", "C3") if single else (f"C{i}", f"C{i}")
            tag = "" if single else f" ({name})"
            b = d["band"][:, j]
            if np.isfinite(b).any():
                ax.fill_between(d["t"], -b, b, color=band_c, alpha=0.18 if single else 0.1, lw=0,
                                label=f"±3σ{tag}")  # fmt: skip
            ax.plot(d["t"], d["error"][:, j], color=line_c, lw=0.9, label=f"η̂ − η{tag}")
            # the limits from the settled part: the initial σ₀ would squash the rest of the run
            tail = slice(len(b) // 10, None)
            top = np.nanmax(np.r_[top, np.abs(d["error"][tail, j]), b[tail], 0.0])
        ax.axhline(0.0, color="k", lw=0.5)
        mark_events(ax, events, text=j == 0)
        if np.isfinite(top) and top > 0.0:
            ax.set_ylim(-1.3 * top, 1.3 * top)
        ax.set_ylabel(f"{DOF_LABELS[j]} ({POSE_UNITS[j]})")
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    axes[0].legend(loc="upper right", fontsize=7 if not single else 8)
    fig.suptitle(f"Fig. 11 — estimation error η̂ − η with ±3σ {_title_runs(runs)}")
    return _save(fig, path)


def fig_innovations(run, data: list[dict], path: Path, events=()) -> Path:
    """Fig. 12: one panel per sensor, each component's innovation over its 1σ against t_valid,
    the ±3 lines, and the samples the χ² gate rejected marked × (``innovation_data``); ``run``:
    (label, Result) or a Result (its controller the label)."""
    (run,) = _as_runs(run) if not isinstance(run, tuple) else [run]
    fig = _figure((11, 2.3 * len(data) + 1.2), hspace=0.35, bottom=0.06, top=0.94)
    axes = np.atleast_1d(fig.subplots(len(data), 1, sharex=True))
    for ax, d in zip(axes, data, strict=True):
        z, t = d["normalised"], d["t"]
        for i, label in enumerate(d["labels"]):
            ax.plot(t, z[:, i], ".", ms=2.5, color=f"C{i}", label=label)
        rej = d["gate"] == 0
        if rej.any():  # every component of a gated-out sample, clipped into the axes
            ax.plot(np.repeat(t[rej], z.shape[1]), np.clip(z[rej].ravel(), -5.8, 5.8), "x",
                    color="k", ms=6, label=f"rejected ({int(rej.sum())})")  # fmt: skip
        for v in (-3.0, 3.0):
            ax.axhline(v, color="k", ls="--", lw=0.8)
        mark_events(ax, events, text=ax is axes[0])
        ax.set_ylim(-6.0, 6.0)
        ax.set_ylabel(f"{d['name']}\ny / σ_y")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncols=4)
    axes[-1].set_xlabel("time of validity (s)")
    fig.suptitle(f"Fig. 12 — normalised innovations per sensor ({run[1].scenario}, {run[0]}; "
                 "|y/σ| > 6 clipped)")  # fmt: skip
    return _save(fig, path)


def fig_control_error(runs, path: Path, events=()) -> Path:
    """Fig. 13: y_ref − η (truth, solid) and y_ref − η̂ (the estimate, dotted) per DOF
    (``control_error_data``); ``runs``: [(label, Result)] overlaid, each its colour, or one
    Result (truth blue, estimate orange)."""
    runs = _as_runs(runs)
    single = len(runs) == 1
    fig = _figure((11, 8))
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    data = [(name, control_error_data(res)) for name, res in runs]
    for j, ax in enumerate(axes):
        for i, (name, d) in enumerate(data):
            est_c, tru_c = ("C1", "C0") if single else (f"C{i}", f"C{i}")
            tag = "" if single else f" ({name})"
            ax.plot(d["t"], d["estimate"][:, j], color=est_c, lw=0.8, ls="-" if single else ":",
                    label=f"y_ref − η̂ (estimate){tag}")  # fmt: skip
            ax.plot(d["t"], d["truth"][:, j], color=tru_c, lw=1.1, label=f"y_ref − η (truth){tag}")
        ax.axhline(0.0, color="k", lw=0.5)
        mark_events(ax, events, text=j == 0)
        ax.set_ylabel(f"{DOF_LABELS[j]} ({POSE_UNITS[j]})")
        ax.grid(alpha=0.3)
    for ax in (axes[2], axes[5]):
        ax.set_xlabel("time (s)")
    axes[0].legend(loc="upper right", fontsize=8 if single else 6)
    fig.suptitle(f"Fig. 13 — the controller's error on the truth and on the estimate "
                 f"{_title_runs(runs)}")  # fmt: skip
    return _save(fig, path)


#: the number of times at which fig_tether draws the tether's shape
TETHER_SHAPES = 5


def fig_tether(runs, path: Path, events=()) -> Path:
    """Fig. 10 (with a [plant.tether]): the tether's shape in the x–z and y–z planes (NED,
    depth down) and the force it applies at the attach point over time. One run (a Result, or
    [(label, Result)] of one): the shape at TETHER_SHAPES times evenly spread over the run, the
    force's world NED components and magnitude. Several: each run's final shape and its |f|, in
    the run's colour."""
    runs = _as_runs(runs)
    single = len(runs) == 1
    fig = _figure((12, 8))
    gs = fig.add_gridspec(2, 2, height_ratios=[3, 2])
    ax_xz, ax_yz = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1])
    ax_f = fig.add_subplot(gs[1, :])
    for ri, (name, result) in enumerate(runs):
        t = np.asarray(result.t, float)
        shape = np.asarray(result.tether_shape, float)
        ok = np.flatnonzero(np.all(np.isfinite(shape), axis=1))
        if ok.size:
            picks = (ok[np.unique(np.linspace(0, ok.size - 1, TETHER_SHAPES).round().astype(int))]
                     if single else ok[-1:])  # fmt: skip
            for i, r in enumerate(picks):
                p = shape[r].reshape(-1, 3)
                color = f"C{i}" if single else f"C{ri}"
                lab = f"t = {t[r]:.4g} s" if single else f"{name}, t = {t[r]:.4g} s"
                ax_xz.plot(p[:, 0], p[:, 2], ".-", color=color, ms=3, lw=1, label=lab)
                ax_yz.plot(p[:, 1], p[:, 2], ".-", color=color, ms=3, lw=1)
                ax_xz.plot(p[-1, 0], p[-1, 2], "s", color=color, ms=5)
                ax_yz.plot(p[-1, 1], p[-1, 2], "s", color=color, ms=5)
        f = np.asarray(result.tether_tension, float)
        if single:
            for j, comp in enumerate(("north", "east", "down")):
                ax_f.plot(t, f[:, j], color=f"C{j}", lw=0.8, label=comp)
            ax_f.plot(t, np.linalg.norm(f, axis=1), color="k", lw=1.0, label="|f|")
        else:
            ax_f.plot(t, np.linalg.norm(f, axis=1), color=f"C{ri}", lw=1.0, label=f"|f| ({name})")
    for ax, h in ((ax_xz, "x (north), m"), (ax_yz, "y (east), m")):
        ax.set_xlabel(h)
        ax.set_ylabel("z (down), m")
        ax.invert_yaxis()
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    ax_xz.legend(fontsize=8, loc="best")
    ax_xz.set_title("tether shape (■ the attach point)" + ("" if single else ", at the end"),
                    fontsize=10)  # fmt: skip
    mark_events(ax_f, events, text=True)
    ax_f.set_xlabel("t, s")
    ax_f.set_ylabel("force at the attach point, N (NED)")
    ax_f.legend(fontsize=8, ncol=4, loc="best")
    ax_f.grid(alpha=0.3)
    fig.suptitle(f"Fig. 10 — tether {_title_runs(runs)}", fontsize=10)
    return _save(fig, path)
