"""A rerun recording of one Result, sent column-wise (one ``send_columns`` per entity; rerun-sdk ≥ 0.41).

Nothing here is logged per step: the Result's arrays are already buffered, so every time-varying
entity is one ``rr.send_columns`` call with a duration time column ``sim_time`` (s). The cost is a
few µs per recorded sample for the whole recording (see ``uvdp bench``-style timing in the tests).

Entities (NED world, right-handed z-down view coordinates; the viewer's up is −z):

====================================  =========================================================
world                                 ViewCoordinates RIGHT_HAND_Z_DOWN (static)
world/setpoint                        Points3D, every distinct y_d position (static)
world/trajectory                      LineStrips3D, the full path η[:3] (static)
world/reference                       LineStrips3D, the y_ref path (static)
world/rov                             Transform3D over time: translation η[:3], quaternion(φ, θ, ψ)
world/rov/hull                        Boxes3D, half sizes (1.3, 0.75, 0.8) m (static)
world/rov/thrusters                   Arrows3D over time, per thruster: origin at the thruster,
                                      along its axis, ARROW_M_AT_MAX_THRUST m at the vehicle's
                                      largest thrust limit (body frame; 2000 N if unknown)
world/fluid_velocity                  Arrows3D over time at the vehicle origin: the fluid velocity
                                      (current + waves, NED), FLUID_ARROW_S m per m/s
plots/eta/<dof>, plots/eta_ref/<dof>  Scalars: η and y_ref (m, deg)
plots/z/<dof>                         Scalars: z = ė + λe (m/s, deg/s)
plots/tau_cmd/<dof>, tau_applied/…    Scalars: commanded and applied generalized force (N, N·m)
plots/tau_dist/<dof>                  Scalars: disturbance (N, N·m)
plots/thrust/<thruster name>          Scalars: applied thrust (N)
plots/fluid_velocity/<n|e|d>          Scalars: fluid velocity at the vehicle origin (m/s, NED)
plots/wave_elevation                  Scalars: wave elevation at the vehicle (m, positive up)
plots/internals/<name>/<i>            Scalars: exported controller state
world/tether                          LineStrips3D over time (with a [plant.tether]): the node
                                      positions of each recorded row (anchor → attach point)
plots/tether_tension/<n|e|d|abs>      Scalars: the force the tether applies at the attach point
                                      (N, NED, and its magnitude)
world/trajectory_estimate             LineStrips3D (with [navigation]): the estimated path η̂[:3]
                                      beside the true one (static)
world/nav/<sensor>/fixes              Points3D over time (USBL, GPS): each fix at its time of
                                      validity, coloured by the χ² gate (FIX_COLORS)
world/nav/<sensor>/all_fixes          Points3D (static): every valid fix, same colours, smaller
world/nav/<sensor>/beams              Arrows3D over time (DVL): the four beams from the sensor on
                                      the true pose at each sample's time of validity, along each
                                      beam to the seabed (its measured slant range) when locked
                                      (green), to ``max_range`` when lost (red)
plots/eta_hat/<dof>                   Scalars: the estimate η̂ (m, deg)
plots/estimation_error/<dof>          Scalars: η̂ − η (m, deg)
plots/nees                            Scalars: the EKF's 9-state NEES
====================================  =========================================================

``<dof>`` is one of x, y, z, roll, pitch, yaw (also for forces: X, Y, Z, K, M, N in Fossen's
notation). Angles are degrees in the plots. A default blueprint (3-D view + time-series tabs) is
stored in the file so it opens usefully.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

# the names of kinematics.DOF_NAMES, repeated so that drawing a recording (uvdp_mj.interfaces.render, a
# process of its own) imports neither the scenario schema nor numba (tests hold them equal)
DOF_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")

APPLICATION_ID = "uvdp_mj"
TIMELINE = "sim_time"
EVENTS = "events"  #: the entity of the run's events (fault onsets and detections)
HULL_HALF_SIZES = (1.3, 0.75, 0.8)  # m
#: thruster arrow length at the vehicle's largest thrust limit (m)
ARROW_M_AT_MAX_THRUST = 1.0
#: the thrust that ARROW_M_AT_MAX_THRUST stands for when the geometry gives no limits (N)
DEFAULT_MAX_THRUST = 2000.0
#: fluid-velocity arrow length per m/s (m)
FLUID_ARROW_S = 2.0
#: at most this many time rows of thruster arrows (every k-th sample beyond)
MAX_ARROW_ROWS = 20_000

#: fix colours by the table's ``gate`` code: fused, rejected by the χ² gate, other (not processed)
FIX_COLORS = {1: (40, 170, 60), 0: (220, 30, 30), None: (140, 140, 140)}
#: DVL beam colours: bottom lock, lost
BEAM_COLORS = {True: (40, 190, 80), False: (220, 40, 40)}

_COLORS = [
    (228, 26, 28),
    (55, 126, 184),
    (77, 175, 74),
    (152, 78, 163),
    (255, 127, 0),
    (166, 86, 40),
]


def quat_xyzw(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of ZYX Euler angles (rad), vectorised; rows for each sample."""
    cr, sr = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cp, sp = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cy, sy = np.cos(0.5 * psi), np.sin(0.5 * psi)
    q = np.empty((len(phi), 4))
    q[:, 3] = cr * cp * cy + sr * sp * sy
    q[:, 0] = sr * cp * cy - cr * sp * sy
    q[:, 1] = cr * sp * cy + sr * cp * sy
    q[:, 2] = cr * cp * sy - sr * sp * cy
    return q


def _deg(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out[:, 3:6] = np.rad2deg(out[:, 3:6])
    return out


def _finite_rows(a: np.ndarray) -> np.ndarray:
    return np.all(np.isfinite(a.reshape(len(a), -1)), axis=1)


class _Times:
    """The sim_time column, built once and reused by every series without missing samples."""

    def __init__(self, rr, t: np.ndarray):
        self.rr, self.t = rr, t
        self.full = rr.TimeColumn(TIMELINE, duration=t)

    def column(self, ok: np.ndarray):
        return self.full if ok.all() else self.rr.TimeColumn(TIMELINE, duration=self.t[ok])


def _series(rec, rr, path: str, times: _Times, values: np.ndarray, name: str, color) -> None:
    """One scalar series: static style + one send_columns call (NaN samples are dropped)."""
    ok = np.isfinite(values)
    rec.log(path, rr.SeriesLines(names=name, colors=[color]), static=True)
    if not ok.any():
        return
    rec.send_columns(
        path,
        indexes=[times.column(ok)],
        columns=rr.Scalars.columns(scalars=values if ok.all() else values[ok]),
    )


def _group(rec, rr, prefix: str, times, arr: np.ndarray, names, dashed: bool = False) -> None:
    label = prefix.split("/")[-1]
    for j, name in enumerate(names):
        color = _COLORS[j % len(_COLORS)]
        if dashed:  # the reference: lighter shade of the same colour
            color = tuple(int(c + (255 - c) * 0.55) for c in color)
        values = np.ascontiguousarray(arr[:, j], dtype=np.float64)
        _series(rec, rr, f"{prefix}/{name}", times, values, f"{label} {name}", color)


def build_blueprint(thruster_names: tuple[str, ...], internals: dict[str, Any], nav: bool = False):
    """3-D view on the left; tabs of time-series views (pose, z, wrench, thrust, …) on the right."""
    import rerun.blueprint as rrb

    pose_views = [
        rrb.TimeSeriesView(
            name=f"{d} ({'m' if j < 3 else 'deg'})",
            origin="/plots",
            contents=[f"/plots/eta/{d}", f"/plots/eta_ref/{d}"],
        )
        for j, d in enumerate(DOF_NAMES)
    ]
    tau_views = [
        rrb.TimeSeriesView(
            name=f"τ {d} ({'N' if j < 3 else 'N·m'})",
            origin="/plots",
            contents=[f"/plots/tau_cmd/{d}", f"/plots/tau_applied/{d}"],
        )
        for j, d in enumerate(DOF_NAMES)
    ]
    tabs = [
        rrb.Grid(*pose_views, name="pose η vs y_ref", grid_columns=2),
        rrb.TimeSeriesView(name="z = ė + λe (m/s, deg/s)", origin="/plots/z"),
        rrb.Grid(*tau_views, name="τ cmd vs applied", grid_columns=2),
        rrb.TimeSeriesView(name="thrust (N)", origin="/plots/thrust"),
        rrb.TimeSeriesView(name="τ_dist (N, N·m)", origin="/plots/tau_dist"),
        rrb.Vertical(
            rrb.TimeSeriesView(name="fluid velocity (m/s, NED)", origin="/plots/fluid_velocity"),
            rrb.TimeSeriesView(name="wave elevation (m)", origin="/plots/wave_elevation"),
            name="ocean",
        ),
    ]
    if internals:
        tabs.append(rrb.TimeSeriesView(name="controller internals", origin="/plots/internals"))
    if nav:
        tabs.append(
            rrb.Vertical(
                rrb.TimeSeriesView(name="η̂ − η (m, deg)", origin="/plots/estimation_error"),
                rrb.TimeSeriesView(name="NEES", origin="/plots/nees"),
                name="navigation",
            )
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="vehicle (NED)", origin="/world"),
            rrb.Tabs(*tabs),
            column_shares=[2, 3],
        ),
        collapse_panels=False,
    )


def write_recording(
    result, path: str | Path, *, vehicle_geometry: dict | None = None, measurements=None
) -> Path:
    """Write ``result`` as a rerun recording to ``path`` (.rrd); returns the path.

    vehicle_geometry (optional): ``{"hull_half_sizes": (3,), "thruster_positions": (n, 3),
    "thruster_directions": (n, 3)}`` in the body frame (FRD, m). Without thruster geometry the
    thruster arrows are omitted (the thrust time series are always there). measurements
    (optional): the run's navigation tables ({name: dict}, ``store.read_measurement_tables``):
    the USBL/GPS fixes and the DVL beams.
    """
    import rerun as rr

    path = Path(path)
    geom = vehicle_geometry or {}
    n = len(result.t)
    keep = _finite_rows(result.eta) & np.isfinite(result.t)
    t = np.asarray(result.t, dtype=np.float64)

    rec = rr.RecordingStream(APPLICATION_ID, send_properties=True)
    eta_hat = getattr(result, "eta_hat", None)
    nav = eta_hat is not None and len(eta_hat) == n
    rec.save(path, default_blueprint=build_blueprint(result.thruster_names, result.internals, nav))
    try:
        rec.send_recording_name(f"{result.scenario} ({result.controller})")
        # -- static scene ---------------------------------------------------------------------
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)
        half = np.asarray(geom.get("hull_half_sizes", HULL_HALF_SIZES), dtype=np.float32)
        rec.log(
            "world/rov/hull",
            rr.Boxes3D(half_sizes=[half], colors=[(240, 200, 40)], fill_mode="solid"),
            static=True,
        )
        sp = result.setpoint[_finite_rows(result.setpoint)] if n else np.zeros((0, 6))
        if len(sp):
            uniq = sp[np.r_[True, np.any(np.diff(sp, axis=0) != 0, axis=1)]][:, :3]
            rec.log(
                "world/setpoint",
                rr.Points3D(uniq, radii=0.15, colors=[(220, 30, 30)]),
                static=True,
            )
        if keep.sum() >= 2:
            rec.log(
                "world/trajectory",
                rr.LineStrips3D([result.eta[keep, :3]], colors=[(40, 120, 220)], radii=0.03),
                static=True,
            )
        ref_ok = _finite_rows(result.eta_ref)
        if ref_ok.sum() >= 2:
            rec.log(
                "world/reference",
                rr.LineStrips3D([result.eta_ref[ref_ok, :3]], colors=[(150, 150, 150)], radii=0.02),
                static=True,
            )
        # -- vehicle pose over time -------------------------------------------------------------
        if keep.any():
            tk = t[keep]
            eta = result.eta[keep]
            rec.send_columns(
                "world/rov",
                indexes=[rr.TimeColumn(TIMELINE, duration=tk)],
                columns=rr.Transform3D.columns(
                    translation=eta[:, :3], quaternion=quat_xyzw(eta[:, 3], eta[:, 4], eta[:, 5])
                ),
            )
        _send_events(rec, rr, geom.get("events", ()))
        _send_arrows(rec, rr, result, geom, t)
        _send_fluid_arrows(rec, rr, result, t)
        _send_tether(rec, rr, result, t)
        if nav:
            _send_estimate_path(rec, rr, np.asarray(eta_hat, np.float64))
        for name, m in (measurements or {}).items():
            _send_measurements(rec, rr, result, name, m, t, keep)
        # -- time series --------------------------------------------------------------------------
        t = _Times(rr, t)
        _group(rec, rr, "plots/eta", t, _deg(result.eta), DOF_NAMES)
        _group(rec, rr, "plots/eta_ref", t, _deg(result.eta_ref), DOF_NAMES, dashed=True)
        _group(rec, rr, "plots/z", t, _deg(result.z), DOF_NAMES)
        _group(rec, rr, "plots/tau_cmd", t, result.tau_cmd, DOF_NAMES)
        _group(rec, rr, "plots/tau_applied", t, result.tau_applied, DOF_NAMES, dashed=True)
        _group(rec, rr, "plots/tau_dist", t, result.tau_dist, DOF_NAMES)
        _group(rec, rr, "plots/thrust", t, result.thrust, result.thruster_names)
        fluid = getattr(result, "fluid_velocity", None)
        if fluid is not None and len(fluid) == n:
            _group(rec, rr, "plots/fluid_velocity", t, np.asarray(fluid), ("n", "e", "d"))
        elev = getattr(result, "wave_elevation", None)
        if elev is not None and len(elev) == n:
            _series(rec, rr, "plots/wave_elevation", t, np.asarray(elev, np.float64),
                    "wave elevation", _COLORS[1])  # fmt: skip
        f = getattr(result, "tether_tension", None)
        if f is not None and len(f) == n:
            f = np.asarray(f, np.float64)
            f4 = np.c_[f, np.linalg.norm(f, axis=1)]
            _group(rec, rr, "plots/tether_tension", t, f4, ("n", "e", "d", "abs"))
        if nav:
            eh = np.asarray(eta_hat, np.float64)
            _group(rec, rr, "plots/eta_hat", t, _deg(eh), DOF_NAMES)
            err = eh - np.asarray(result.eta, np.float64)
            err[:, 3:6] = (err[:, 3:6] + np.pi) % (2.0 * np.pi) - np.pi
            _group(rec, rr, "plots/estimation_error", t, _deg(err), DOF_NAMES)
            nees = getattr(result, "nees", None)
            if nees is not None and len(nees) == n:
                _series(rec, rr, "plots/nees", t, np.asarray(nees, np.float64), "NEES",
                        _COLORS[3])  # fmt: skip
        for name, arr in result.internals.items():
            arr2 = np.asarray(arr, dtype=np.float64).reshape(len(arr), -1)
            _group(
                rec, rr, f"plots/internals/{name}", t, arr2, [str(i) for i in range(arr2.shape[1])]
            )
        rec.flush()
    finally:
        rec.disconnect()
    return path


def _send_events(rec, rr, events) -> None:
    """The run's events (``fault_events``: each fault's onset and detection) as text log
    entries on the timeline, at ``EVENTS``."""
    for t, level, text in events:
        rec.set_time(TIMELINE, duration=float(t))
        rec.log(EVENTS, rr.TextLog(text, level=level))
    rec.reset_time()


def fault_events(faults: list[dict]) -> list[tuple[float, str, str]]:
    """(t s, level, text) of the summary's ``faults`` entries: the onset (WARN) and, when it came,
    the detection (INFO) of each, in time order."""
    out = []
    for i, f in enumerate(faults or []):
        what = f"fault {i}: {f.get('thruster') or f.get('given')} {f.get('kind')}"
        if f.get("value") is not None:
            what += f" {f['value']:g}"
        out.append((float(f["at"]), "WARN", f"{what} (onset)"))
        if f.get("detected_at") is not None:
            after = float(f["detected_at"]) - float(f["at"])
            out.append((float(f["detected_at"]), "INFO",
                        f"{what} detected {after:g} s after onset: re-allocated"))  # fmt: skip
        else:
            out.append((float(f["at"]), "WARN", f"{what}: never detected in this run"))
    return sorted(out, key=lambda e: e[0])


def max_thrust(geom: dict) -> float:
    """The largest |thrust limit| (N) of the geometry's ``thrust_limits`` (None = unbounded), or
    DEFAULT_MAX_THRUST when there is none."""
    bounds = [
        abs(float(b))
        for pair in geom.get("thrust_limits") or ()
        for b in pair
        if b is not None and np.isfinite(b)
    ]
    top = max(bounds, default=0.0)
    return top if top > 0.0 else DEFAULT_MAX_THRUST


def _send_fluid_arrows(rec, rr, result, t: np.ndarray) -> None:
    v = getattr(result, "fluid_velocity", None)
    if v is None or len(v) != len(t):
        return
    ok = _finite_rows(v) & _finite_rows(result.eta)
    if not ok.any() or not np.any(v[ok]):
        return  # no current, no waves: no arrow
    idx = np.flatnonzero(ok)
    idx = idx[:: max(1, int(np.ceil(idx.size / MAX_ARROW_ROWS)))]
    rec.send_columns(
        "world/fluid_velocity",
        indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
        columns=rr.Arrows3D.columns(
            vectors=(v[idx] * FLUID_ARROW_S).astype(np.float32),
            origins=result.eta[idx, :3].astype(np.float32),
            colors=np.tile(np.array([[0, 170, 220]], np.uint8), (len(idx), 1)),
        ).partition(np.ones(len(idx), dtype=int)),
    )


def _send_tether(rec, rr, result, t: np.ndarray) -> None:
    """world/tether: one line strip (the tether's nodes) per recorded row (at most
    MAX_ARROW_ROWS rows, evenly strided)."""
    shape = getattr(result, "tether_shape", None)
    if shape is None or len(shape) != len(t):
        return
    ok = _finite_rows(shape)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return
    idx = idx[:: max(1, int(np.ceil(idx.size / MAX_ARROW_ROWS)))]
    strips = [np.asarray(shape[i], np.float32).reshape(-1, 3) for i in idx]
    rec.send_columns(
        "world/tether",
        indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
        columns=rr.LineStrips3D.columns(
            strips=strips, colors=np.tile(np.array([[255, 140, 0]], np.uint8), (len(idx), 1)),
            radii=np.full(len(idx), 0.02, np.float32),
        ).partition(np.ones(len(idx), dtype=int)),
    )  # fmt: skip


def _send_arrows(rec, rr, result, geom: dict, t: np.ndarray) -> None:
    pos = geom.get("thruster_positions")
    dirs = geom.get("thruster_directions")
    u = result.thrust
    if pos is None or dirs is None or u.size == 0:
        return
    pos = np.asarray(pos, dtype=np.float32)
    dirs = np.asarray(dirs, dtype=np.float64)
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    nt = len(pos)
    if u.shape[1] != nt:
        return
    ok = _finite_rows(u)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return
    step = max(1, int(np.ceil(idx.size / MAX_ARROW_ROWS)))
    idx = idx[::step]
    scale = ARROW_M_AT_MAX_THRUST / max_thrust(geom)
    vec = (u[idx, :, None] * dirs[None, :, :] * scale).astype(np.float32).reshape(-1, 3)
    org = np.broadcast_to(pos, (len(idx), nt, 3)).reshape(-1, 3)
    colors = np.where(u[idx].reshape(-1, 1) >= 0, [[30, 160, 60]], [[200, 60, 200]]).astype(
        np.uint8
    )
    rec.send_columns(
        "world/rov/thrusters",
        indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
        columns=rr.Arrows3D.columns(vectors=vec, origins=org, colors=colors).partition(
            np.full(len(idx), nt)
        ),
    )


# ----------------------------------------------------------------------------------------------
# navigation
# ----------------------------------------------------------------------------------------------
def janus_directions(beam_angle: float) -> np.ndarray:
    """(4, 3) unit beam directions in the sensor frame: azimuths 45°, 135°, 225°, 315° at
    ``beam_angle`` from the sensor's z axis (the same as ``navigation.sensors.janus_directions``,
    repeated so that drawing imports no numba; a test holds them equal)."""
    az = np.pi / 4.0 + np.arange(4) * np.pi / 2.0
    sa, ca = np.sin(beam_angle), np.cos(beam_angle)
    return np.stack([sa * np.cos(az), sa * np.sin(az), np.full(4, ca)], axis=1)


def rot_zyx(phi: np.ndarray, theta: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """(n, 3, 3) body → NED rotations R(Θ) = Rz(ψ) Ry(θ) Rx(φ) (Fossen 2021 eq. 2.18)."""
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))  # fmt: skip
    R = np.empty((len(phi), 3, 3))
    R[:, 0, 0] = cp * ct
    R[:, 0, 1] = -sp * cf + cp * st * sf
    R[:, 0, 2] = sp * sf + cp * cf * st
    R[:, 1, 0] = sp * ct
    R[:, 1, 1] = cp * cf + sf * st * sp
    R[:, 1, 2] = -cp * sf + st * sp * cf
    R[:, 2, 0] = -st
    R[:, 2, 1] = ct * sf
    R[:, 2, 2] = ct * cf
    return R


def pose_at(result, keep: np.ndarray, tq: np.ndarray) -> np.ndarray:
    """η (n × 6) at the times ``tq`` (s), linear between the recorded rows ``keep`` (angles
    unwrapped first), held beyond the first/last row."""
    t = np.asarray(result.t, np.float64)[keep]
    eta = np.asarray(result.eta, np.float64)[keep].copy()
    eta[:, 3:6] = np.unwrap(eta[:, 3:6], axis=0)
    return np.stack([np.interp(tq, t, eta[:, j]) for j in range(6)], axis=1)


def _field(m, key):
    return m[key] if isinstance(m, dict) else getattr(m, key)


def _gate_colors(gate: np.ndarray) -> np.ndarray:
    g = np.asarray(gate)
    out = np.tile(np.array([FIX_COLORS[None]], np.uint8), (len(g), 1))
    for code in (0, 1):
        out[g == code] = FIX_COLORS[code]
    return out


def _send_estimate_path(rec, rr, eta_hat: np.ndarray) -> None:
    ok = _finite_rows(eta_hat)
    if ok.sum() >= 2:
        rec.log(
            "world/trajectory_estimate",
            rr.LineStrips3D([eta_hat[ok, :3]], colors=[(255, 120, 0)], radii=0.02),
            static=True,
        )


def _send_measurements(rec, rr, result, name: str, m, t: np.ndarray, keep: np.ndarray) -> None:
    """The fixes (USBL, GPS: points) or the beams (DVL: arrows) of one sensor table."""
    kind = _field(m, "kind")
    tv = np.asarray(_field(m, "t_valid"), np.float64)
    val = np.asarray(_field(m, "value"), np.float64)
    extra = _field(m, "extra") or {}
    gate = np.asarray(extra.get("gate", np.full(len(tv), -3)))
    if kind in ("usbl", "gps") and len(tv):
        pos = np.zeros((len(tv), 3))
        pos[:, : 3 if kind == "usbl" else 2] = val[:, : 3 if kind == "usbl" else 2]
        if kind == "gps":
            pos[:, 2] = 0.0  # a GPS fix is at the surface
        ok = _finite_rows(pos)
        idx = np.flatnonzero(ok)
        if idx.size == 0:
            return
        colors = _gate_colors(gate[idx])
        p32 = pos[idx].astype(np.float32)
        rec.log(f"world/nav/{name}/all_fixes", rr.Points3D(p32, colors=colors, radii=0.04),
                static=True)  # fmt: skip
        idx_t = idx[:: max(1, int(np.ceil(idx.size / MAX_ARROW_ROWS)))]
        rec.send_columns(
            f"world/nav/{name}/fixes",
            indexes=[rr.TimeColumn(TIMELINE, duration=tv[idx_t])],
            columns=rr.Points3D.columns(
                positions=pos[idx_t].astype(np.float32), colors=_gate_colors(gate[idx_t]),
                radii=np.full(len(idx_t), 0.12, np.float32),
            ).partition(np.ones(len(idx_t), dtype=int)),
        )  # fmt: skip
    elif kind == "dvl" and len(tv) and keep.any():
        geom = extra.get("geometry") or {}
        if "beam_angle" not in geom:
            return
        idx = np.arange(len(tv))[:: max(1, int(np.ceil(len(tv) / MAX_ARROW_ROWS)))]
        eta = pose_at(result, keep, tv[idx])
        R = rot_zyx(eta[:, 3], eta[:, 4], eta[:, 5])
        r = np.asarray(geom.get("position", (0.0, 0.0, 0.0)), np.float64)
        Rm = np.asarray(geom.get("R_m", np.eye(3).ravel()), np.float64).reshape(3, 3)
        D = janus_directions(geom["beam_angle"]) @ Rm.T  # body frame, (4, 3)
        origin = eta[:, :3] + R @ r  # (n, 3)
        dirs = np.einsum("nij,bj->nbi", R, D)  # (n, 4, 3) NED
        srange = val[idx, 4:8]
        locked = np.isfinite(srange)
        length = np.where(locked, srange, float(geom.get("max_range", 10.0)))
        vec = (dirs * length[:, :, None]).astype(np.float32).reshape(-1, 3)
        org = np.repeat(origin, 4, axis=0).astype(np.float32)
        colors = np.where(locked.reshape(-1, 1), [BEAM_COLORS[True]], [BEAM_COLORS[False]])
        rec.send_columns(
            f"world/nav/{name}/beams",
            indexes=[rr.TimeColumn(TIMELINE, duration=tv[idx])],
            columns=rr.Arrows3D.columns(
                vectors=vec, origins=org, colors=colors.astype(np.uint8),
                radii=np.full(len(vec), 0.015, np.float32),
            ).partition(np.full(len(idx), 4)),
        )  # fmt: skip
