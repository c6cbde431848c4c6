"""The tether's cost per physics step and its measured stability limit (``uvdp_mj.physics.tether``).

    .venv/bin/python tools/tether_bench.py [--segments 20] [--steps 200000] [--json]

1. **Stable step**: for each shipped parameter set (and a stiff armoured umbilical), the largest
   substep h_s (one substep per step) for which the tether stays bounded over 3 s from a perturbed
   catenary in a 0.3 m/s current with the attach point oscillating (bisection, 14 halvings),
   against the estimate ``tether.stable_step``.
2. **Cost**: µs per physics step (h = 1 ms, the substeps ``TetherConfig.params`` chooses) of
   ``tether_vehicle_step`` (attach point, anchor, the tether's substeps, body wrench: the closed
   loop's call) from a compiled loop, against bare ``mj_step`` of models/rov6dof.xml called from
   compiled code (``uvdp_mj.studies.bench``'s C loop) and from Python, in the same process; with
   ``--closed-loop`` also the untethered closed loop of scenarios/paper_case.toml
   (wall time, and the thread's CPU time, which a loaded shared machine inflates less)
   (``uvdp_mj.studies.bench.bench``; compiles the loop on first use). Wall-clock numbers: printed,
   never asserted in a test.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from uvdp_mj.physics import tether as T  # noqa: E402

#: an armoured lift umbilical (stiff and heavy): the case that needs the most substeps
ARMOURED = {
    "length": 100.0,
    "segments": 20,
    "diameter": 0.040,
    "mass_per_length": 3.0,
    "EA": 1.0e8,
    "attach": (-1.3, 0.0, -0.8),
}

SETS = {**T.PARAMETER_SETS, "armoured": ARMOURED}
#: the attach point's mean position (NED, m; the anchor at the origin): a sagging shape, or
#: ``taut`` (at 99.9 % of the length below the anchor: a straight chain, the stiffest case)
ENDS = {"bluerov2": (20.0, 0.0, 10.0), "rexrov": (60.0, 0.0, 50.0), "armoured": (60.0, 0.0, 50.0)}


def _end(name: str, taut: bool) -> np.ndarray:
    if taut:
        L = SETS[name]["length"]
        return np.array([0.6, 0.0, 0.8]) * 0.999 * L
    return np.array(ENDS[name])


@njit(cache=True)
def _run(nsteps, pos, vel, fluid, P, ap, av, bp0, amp, omega, h, f, work, ten, R, ra, wr, check):
    """nsteps physics steps with the attach point at bp0 + amp·sin(ωt); with ``check``, returns
    max |v| of the nodes (inf once it exceeds 1 km/s or is NaN), else Σ of the wrench's X."""
    bp = np.empty(3)
    bv = np.empty(3)
    vmax = 0.0
    for k in range(nsteps):
        t = k * h
        s = math.sin(omega * t)
        c = math.cos(omega * t)
        for i in range(3):
            bp[i] = bp0[i] + amp[i] * s
            bv[i] = amp[i] * omega * c
        T.tether_step(pos, vel, fluid, P, ap, av, bp, bv, h, f, work, ten)
        T.body_wrench(R, ra, f, wr)
        if not check:
            vmax += wr[0]
            continue
        for i in range(pos.shape[0]):
            for j in range(3):
                a = abs(vel[i, j])
                if not a < 1e3:  # NaN or blown up
                    return math.inf
                if a > vmax:
                    vmax = a
    return vmax


@njit(cache=True)
def _run_vehicle(nsteps, pos, vel, fluid, P, p0, amp, omega, h, work, ten, R, ra, traj):
    """nsteps of ``tether_vehicle_step`` (the closed loop's call) with the vehicle oscillating."""
    p = np.empty(3)
    v = np.empty(3)
    w = np.zeros(3)
    buf = np.empty((4, 3))
    f = np.empty(3)
    wr = np.empty(6)
    acc = 0.0
    for k in range(nsteps):
        t = k * h
        s = math.sin(omega * t)
        c = math.cos(omega * t)
        for i in range(3):
            p[i] = p0[i] + amp[i] * s
            v[i] = amp[i] * omega * c
        T.tether_vehicle_step(
            R, p, v, w, ra, traj, t, h, pos, vel, fluid, P, work, ten, buf, f, wr
        )  # fmt: skip
        acc += wr[0]
    return acc


@njit(cache=True)
def _run_fluid(nsteps, pos, vc, amp, omega, k, cb, sb, ph, depth, ramp, out, scratch, h):
    acc = 0.0
    for i in range(nsteps):
        T.fluid_at_nodes(pos, i * h, vc, amp, omega, k, cb, sb, ph, depth, ramp, out, scratch)
        acc += out[1, 0]
    return acc


def fluid_cost(segments: int = 20, components: int = 100, steps: int = 20_000) -> float:
    """µs per call of ``tether.fluid_at_nodes`` (current + an irregular sea at every node)."""
    from uvdp_mj.physics import ocean

    sea = ocean.realise_sea(np.random.default_rng(0), hs=2.0, tp=8.0, components=components)
    cfg = T.TetherConfig(**{**SETS["bluerov2"], "segments": segments})
    pos, _ = T.initial_state(cfg, np.array(ENDS["bluerov2"]))
    args = (pos, np.array([0.3, 0.0, 0.0]), *sea.args, np.empty_like(pos), np.empty((2, 3)), 1e-3)
    _run_fluid(10, *args)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        _run_fluid(steps, *args)
        best = min(best, (time.perf_counter() - t0) / steps)
    return 1e6 * best


def _setup(name: str, segments: int, h: float, nsub: int | None, taut: bool = False):
    cfg = T.TetherConfig(**{**SETS[name], "segments": segments})
    P = cfg.params(h)
    if nsub is not None:
        P[T.P_NSUB] = nsub
    end = _end(name, taut)
    pos, vel = T.initial_state(cfg, end)
    rng = np.random.default_rng(1)
    vel[1:-1] += rng.normal(0.0, 0.01, vel[1:-1].shape)
    fluid = np.tile([0.3, 0.0, 0.0], (segments + 1, 1))
    args = (
        pos, vel, fluid, P, np.zeros(3), np.zeros(3), end, np.array([0.2, 0.1, 0.1]), 0.5, h,
        np.empty(3), np.empty((3, *pos.shape)), np.empty(segments), np.eye(3),
        np.asarray(cfg.attach, float), np.empty(6),
    )  # fmt: skip
    return cfg, P, args


def measured_stable_step(
    name: str, segments: int = 20, duration: float = 3.0, taut: bool = False
) -> float:
    """Largest single-substep h (s) that stays bounded over ``duration`` (bisection)."""
    cfg = T.TetherConfig(**{**SETS[name], "segments": segments})
    est = T.stable_step(cfg)
    lo, hi = 0.25 * est, 4.0 * est
    for _ in range(14):
        mid = math.sqrt(lo * hi)
        _, _, args = _setup(name, segments, mid, 1, taut)
        ok = math.isfinite(_run(int(duration / mid), *args, True))
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def tether_bench(
    segments: int = 20, steps: int = 200_000, h: float = 1e-3, closed_loop: bool = False
) -> dict:
    """Stability limits and µs per physics step (see the module docstring)."""
    import mujoco

    from uvdp_mj.studies import bench as B

    out: dict = {"segments": segments, "h": h, "sets": {}}
    for name in SETS:
        cfg, P, args = _setup(name, segments, h, None)
        pos, vel, fluid, P = args[:4]
        ra = np.asarray(cfg.attach, float)
        vargs = (
            pos, vel, fluid, P, args[6] - ra, args[7], args[8], h, args[11], args[12], args[13],
            ra, cfg.anchor_table(),
        )  # fmt: skip
        _run_vehicle(10, *vargs)  # compile / warm
        best = math.inf
        best_cpu = math.inf
        for _ in range(5):
            t0, c0 = time.perf_counter(), time.thread_time()
            _run_vehicle(steps, *vargs)
            best = min(best, (time.perf_counter() - t0) / steps)
            best_cpu = min(best_cpu, (time.thread_time() - c0) / steps)
        out["sets"][name] = {
            "stable_step_estimate_ms": 1e3 * T.stable_step(cfg),
            "stable_step_measured_ms": 1e3 * measured_stable_step(name, segments),
            "stable_step_measured_taut_ms": 1e3 * measured_stable_step(name, segments, taut=True),
            "substeps": int(P[T.P_NSUB]),
            "us_per_step": 1e6 * best,
            "us_per_substep": 1e6 * best / P[T.P_NSUB],
            "cpu_us_per_step": 1e6 * best_cpu,
        }
    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "rov6dof.xml"))
    data = mujoco.MjData(model)
    B._bare_c(model._address, data._address, 1000)
    best_c = math.inf
    best_c_cpu = math.inf
    best_py = math.inf
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.thread_time()
        B._bare_c(model._address, data._address, steps)
        best_c = min(best_c, (time.perf_counter() - t0) / steps)
        best_c_cpu = min(best_c_cpu, (time.thread_time() - c0) / steps)
        t0 = time.perf_counter()
        for _ in range(steps // 4):
            mujoco.mj_step(model, data)
        best_py = min(best_py, (time.perf_counter() - t0) / (steps // 4))
    out["fluid_at_nodes_100_components_us"] = fluid_cost(segments)
    out["bare_mj_step_c_us"] = 1e6 * best_c
    out["bare_mj_step_c_cpu_us"] = 1e6 * best_c_cpu
    out["bare_mj_step_python_us"] = 1e6 * best_py
    if closed_loop:
        b = B.bench(repeats=3, end_to_end=False, profile_stages=False)
        out["closed_loop_untethered_us"] = b["closed_loop"]["us_per_step_median"]
    for r in out["sets"].values():
        r["ratio_to_bare_c"] = r["us_per_step"] / out["bare_mj_step_c_us"]
        r["cpu_ratio_to_bare_c"] = r["cpu_us_per_step"] / out["bare_mj_step_c_cpu_us"]
        if closed_loop:
            r["ratio_to_closed_loop"] = r["us_per_step"] / out["closed_loop_untethered_us"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, default=20)
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--closed-loop", action="store_true", help="also time the untethered loop")
    a = ap.parse_args(argv)
    res = tether_bench(a.segments, a.steps, closed_loop=a.closed_loop)
    if a.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"{a.segments} segments, physics step {1e3 * res['h']:g} ms")
    print(
        f"bare mj_step (rov6dof.xml): {res['bare_mj_step_c_us']:.2f} µs (C loop), "
        f"{res['bare_mj_step_python_us']:.2f} µs (Python loop); thread CPU time "
        f"{res['bare_mj_step_c_cpu_us']:.2f} µs (C loop)"
    )
    print(
        f"fluid_at_nodes ({a.segments + 1} nodes, 100 wave components): "
        f"{res['fluid_at_nodes_100_components_us']:.1f} µs per call"
    )
    if "closed_loop_untethered_us" in res:
        print(
            f"untethered closed loop (paper_case): {res['closed_loop_untethered_us']:.2f} µs/step"
        )
    for name, r in res["sets"].items():
        print(
            f"{name:9s} stable substep: estimate {r['stable_step_estimate_ms']:.3f} ms, measured "
            f"{r['stable_step_measured_ms']:.3f} ms (taut {r['stable_step_measured_taut_ms']:.3f}"
            f" ms); {r['substeps']} substeps: "
            f"{r['us_per_step']:.2f} µs/step ({r['us_per_substep']:.2f} µs/substep), "
            f"{r['ratio_to_bare_c']:.2f}× bare mj_step (C); CPU {r['cpu_us_per_step']:.2f} µs/step, "
            f"{r['cpu_ratio_to_bare_c']:.2f}×"
            + (
                f", {r['ratio_to_closed_loop']:.2f}× the untethered closed loop"
                if "ratio_to_closed_loop" in r
                else ""
            )
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
