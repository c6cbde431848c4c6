"""The navigation's cost per physics step in the compiled loop (``uvdp_mj.navigation.loopkernels``).

    .venv/bin/python tools/nav_loop_bench.py [--duration 60] [--closed-loop] [--json]

A compiled mini loop (h = 1 ms, control every 10 ms) on a kinematic truth (RexROV-like motion at
100 m) calls ``nav_sample`` at every physics step and ``nav_deliver`` at every control step, the
error windows refilled per 5000-step chunk (included in the time), for:

* ``empty``: no navigation (``NavBlock.empty``: the placeholder block; the loop's calls alone);
* ``truth+sensors``: the truth observer with the sensors sampled and logged (USBL 1 Hz, DVL 5 Hz,
  IMU 100 Hz, depth 10 Hz, AHRS 10 Hz);
* ``ekf``: the EKF on the same sensors (IMU propagation at 100 Hz, delayed-fix replay);
* ``passive``: the passive observer on the same sensors.

Against bare ``mj_step`` of models/rov6dof.xml called from compiled code (``uvdp_mj.studies.bench``'s C
loop) in the same process; with ``--closed-loop`` also the closed loop with ``truth`` of
scenarios/paper_case.toml (``uvdp_mj.studies.bench.bench``; compiles the loop on first use) and the
estimated ratio (closed loop + EKF − empty) / closed loop, the issue's ≤ 1.5× goal. CPU time of
this thread (``time.thread_time``), best of 5; printed, never asserted in a test.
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

from uvdp_mj.navigation.loopkernels import nav_deliver, nav_sample  # noqa: E402
from uvdp_mj.navigation.loopstate import NavBlock  # noqa: E402
from uvdp_mj.navigation.observers import inverse_dynamics  # noqa: E402
from uvdp_mj.navigation.sensors import Seabed, parse_sensors  # noqa: E402
from uvdp_mj.navigation.truth import sinusoidal_trajectory  # noqa: E402

H, CTRL, CHUNK = 0.001, 10, 5000
SEABED = Seabed(depth=130.0)
SENSORS = [
    {"kind": "usbl", "rate": 1.0, "noise": 0.005},
    {"kind": "dvl", "rate": 5.0, "noise": [0.002, 0.003], "position": [0.5, 0.0, 0.6]},
    {"kind": "imu", "rate": 100.0, "noise": [0.01, 0.02],
     "bias": {"model": "random_walk", "sigma": [3e-4] * 3 + [2e-3] * 3}},
    {"kind": "depth", "rate": 10.0, "noise": 0.02, "position": [-0.5, 0.0, -0.3]},
    {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.1, 0.5]},
]  # fmt: skip


@njit(cache=False)
def _drive(k0, k_end, n_steps, h, ctrl, eta, nu, nud, tau, nf, ni):
    eh = np.empty(6)
    nh = np.empty(6)
    sd = np.empty(12)
    acc = 0.0
    last = k_end if k_end == n_steps else k_end - 1
    for k in range(k0, last + 1):
        t = k * h
        if k % ctrl == 0:
            nav_deliver(t, eta[k], nu[k], tau, nf, ni, eh, nh, sd)
            acc += eh[0]
        nav_sample(k, t, eta[k], nu[k], nud[k], nf, ni)
    return acc


def _run(blk, eta, nu, nud, tau):
    n = len(eta) - 1
    k0 = 0
    while True:
        k_end = min(k0 + CHUNK, n)
        blk.refill(k0, k_end)
        _drive(k0, k_end, n, H, CTRL, eta, nu, nud, tau, blk.nf, blk.ni)
        if k_end >= n:
            return
        k0 = k_end


def nav_bench(duration: float = 60.0, closed_loop: bool = False, repeats: int = 5) -> dict:
    import mujoco

    from uvdp_mj.core.data import models_dir
    from uvdp_mj.physics.vehicle import describe, load_model
    from uvdp_mj.studies import bench as B

    model = load_model(models_dir() / "rov6dof.xml")
    veh = describe(model)
    t, eta, nu, nud = sinusoidal_trajectory(
        duration, H, [20.0, -10.0, 100.0, 0.0, 0.0, 0.4], [0.3, 0.3, 0.1, 0.01, 0.01, 0.03],
        [40.0, 55.0, 30.0, 20.0, 25.0, 60.0], [0.0, 1.0, 2.0, 0.5, 1.5, 0.3],
    )  # fmt: skip
    tau = inverse_dynamics(veh, eta[:1], nu[:1], nud[:1])[0]
    specs = parse_sensors(SENSORS, seabed=SEABED)
    n = len(t) - 1

    def make(kind):
        if kind == "empty":
            return NavBlock.empty(H)
        obs = {"truth+sensors": "truth"}.get(kind, kind)
        p = {"initial_eta": eta[0], "initial_nu": nu[0]}
        return NavBlock.build(
            specs, obs, p, veh, H, duration, np.random.default_rng(0), seabed=SEABED,
            control_period=CTRL * H, chunk_steps=CHUNK,
        )  # fmt: skip

    out: dict = {"h": H, "control_every": CTRL, "steps": n, "us_per_step": {}}
    for kind in ("empty", "truth+sensors", "ekf", "passive"):
        _run(make(kind), eta[:200], nu[:200], nud[:200], tau)  # compile / warm
        best = math.inf
        for _ in range(repeats):
            blk = make(kind)
            c0 = time.thread_time()
            _run(blk, eta, nu, nud, tau)
            best = min(best, (time.thread_time() - c0) / n)
        out["us_per_step"][kind] = 1e6 * best
    data = mujoco.MjData(model)
    B._bare_c(model._address, data._address, 10)
    best = math.inf
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        c0 = time.thread_time()
        B._bare_c(model._address, data._address, 20_000)
        best = min(best, (time.thread_time() - c0) / 20_000)
    out["bare_mj_step_c_cpu_us"] = 1e6 * best
    u = out["us_per_step"]
    out["ekf_nav_us"] = u["ekf"] - u["empty"]
    out["ekf_ratio_to_mj_step"] = out["ekf_nav_us"] / out["bare_mj_step_c_cpu_us"]
    if closed_loop:
        b = B.bench(repeats=3, end_to_end=False, profile_stages=False)
        cl = b["closed_loop"]["us_per_step_median"]
        out["closed_loop_truth_us"] = cl
        out["estimated_ratio_ekf_over_truth"] = (cl + out["ekf_nav_us"]) / cl
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--closed-loop", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    r = nav_bench(a.duration, a.closed_loop)
    if a.json:
        print(json.dumps(r, indent=2))
        return 0
    for k, v in r["us_per_step"].items():
        print(f"{k:14s} {v:7.3f} µs per physics step (nav_sample + nav_deliver, thread CPU)")
    print(f"bare mj_step (rov6dof.xml, C loop): {r['bare_mj_step_c_cpu_us']:.3f} µs per step")
    print(
        f"EKF navigation: {r['ekf_nav_us']:.3f} µs per physics step = "
        f"{r['ekf_ratio_to_mj_step']:.2f}× bare mj_step"
    )
    if "closed_loop_truth_us" in r:
        print(
            f"closed loop with truth (paper_case, wall): {r['closed_loop_truth_us']:.2f} µs/step; "
            f"estimated with the EKF: {r['estimated_ratio_ekf_over_truth']:.3f}×"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
