"""Navigation measurements (issue 21): EKF accuracy on a RexROV at 100 m and the kernel's cost.

    .venv/bin/python tools/nav_ekf_report.py [--seeds 5] [--duration 300] [--json]

Case: RexROV station keeping at 100 m depth with small motion (kinematic: ±0.3 m, ±0.1 m heave,
±0.6° roll/pitch, ±1.7° yaw, periods 30–60 s), a USBL transceiver at the surface above the
set-point (slant range ≈ 100 m), USBL 0.5 % of slant range at 1 Hz (latency = its two-way travel
time), DVL 5 Hz (Janus 30°, noise 0.2 % + 3 mm/s per beam, 0.5 m forward and 0.6 m below the
origin), IMU 100 Hz (0.01 m/s², 0.02 °/s, bias random walks), depth 10 Hz (2 cm), AHRS 10 Hz
(0.1°, 0.1°, 0.5°); a flat bottom at 130 m.

Reported: the EKF's 3-D and horizontal position error RMS (after a 30 s start) against the raw
USBL fixes' 3-D error RMS, per seed and their mean; the passive observer on the same data; the
cost of the compiled kernels (µs per call, warm, this machine): ``ekf_imu`` (one 100 Hz IMU step:
propagation + snapshot), a DVL update,
the delay replay's extra cost per USBL fix with a 1 s USBL latency (replay − ignore on the
same data) and the whole
offline replay per IMU step (every update amortised, Python wrapper included).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from uvdp_mj.core.data import models_dir
from uvdp_mj.navigation.observers import EKF, ekf_imu, ekf_measure, run_observer
from uvdp_mj.navigation.sensors import Seabed, generate, parse_sensors
from uvdp_mj.navigation.truth import sinusoidal_trajectory
from uvdp_mj.physics.vehicle import describe, load_model

SEABED = Seabed(depth=130.0)
TABLES = [
    {"kind": "usbl", "rate": 1.0, "noise": 0.005, "transceiver": [0.0, 0.0, 0.0]},
    {"kind": "dvl", "rate": 5.0, "noise": [0.002, 0.003], "max_range": 100.0, "position": [0.5, 0.0, 0.6]},
    {"kind": "imu", "rate": 100.0, "noise": [0.01, 0.02], "bias": {"model": "random_walk", "sigma": [3e-4] * 3 + [2e-3] * 3}},
    {"kind": "depth", "rate": 10.0, "noise": 0.02, "position": [-0.5, 0.0, -0.3]},
    {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.1, 0.5]},
]  # fmt: skip


def truth(duration: float):
    return sinusoidal_trajectory(
        duration, 0.01, [0.0, 0.0, 100.0, 0.0, 0.0, 0.4], [0.3, 0.3, 0.1, 0.01, 0.01, 0.03],
        [40.0, 55.0, 30.0, 20.0, 25.0, 60.0], [0.0, 1.0, 2.0, 0.5, 1.5, 0.3],
    )  # fmt: skip


def accuracy(seeds: int, duration: float) -> dict:
    specs = parse_sensors(TABLES, seabed=SEABED)
    veh = describe(load_model(models_dir() / "rov6dof.xml"))
    t, eta, nu, nud = truth(duration)
    rows = []
    for seed in range(seeds):
        meas = generate(specs, t, eta, nu, nud, np.random.default_rng(seed), SEABED)
        m = meas[0]
        raw = m.value - eta[m.extra["truth_index"], :3]
        row = {"seed": seed, "usbl_raw_rms_3d": float(np.sqrt(np.mean(np.sum(raw**2, axis=1))))}
        for name in ("ekf", "passive"):
            r = run_observer(
                t, eta, nu, nud, specs, name, seabed=SEABED, vehicle=veh, measurements=meas
            )
            k = r["t"] >= 30.0
            e = r["error_eta"][k]
            row[f"{name}_rms_3d"] = float(np.sqrt(np.mean(np.sum(e[:, :3] ** 2, axis=1))))
            row[f"{name}_rms_horizontal"] = float(np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1))))
            row[f"{name}_rms_yaw_deg"] = float(np.degrees(np.sqrt(np.mean(e[:, 5] ** 2))))
        rows.append(row)
    mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0] if k != "seed"}
    mean["ekf_over_usbl"] = mean["ekf_rms_3d"] / mean["usbl_raw_rms_3d"]
    return {"runs": rows, "mean": mean}


def kernel_cost(n: int = 20000) -> dict:
    """µs per call of the compiled kernels (warm; perf_counter around a loop of direct calls)."""
    specs = parse_sensors(TABLES, seabed=SEABED)
    t, eta, nu, nud = truth(n / 100.0 + 2.0)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(0), SEABED)
    o = EKF().reset(None, specs, {"initial_eta": eta[0], "initial_nu": nu[0]})
    imu = meas[2]
    # warm-up (compile / load from the cache)
    for j in range(3):
        ekf_imu(imu.t_valid[j], imu.value[j], o.x, o.P, o.prm, o.bx, o.bP, o.bt, o.bu, o.ist)
    best = []
    for rep in range(5):  # best of 5 blocks: the machine is shared
        a, b = 3 + rep * (n - 3) // 5, 3 + (rep + 1) * (n - 3) // 5
        t0 = time.process_time()
        for j in range(a, b):
            ekf_imu(imu.t_valid[j], imu.value[j], o.x, o.P, o.prm, o.bx, o.bP, o.bt, o.bu, o.ist)
        best.append((time.process_time() - t0) / (b - a) * 1e6)
    imu_us = min(best)

    def meas_cost(si, rows, t_at=None):
        m = meas[si]
        d = m.value.shape[1]
        calls = []
        for j in rows:
            v = np.zeros(8)
            b = np.zeros(8, dtype=np.bool_)
            v[:d] = np.nan_to_num(m.value[j])
            b[:d] = m.valid[j]
            tv = m.t_valid[j] if t_at is None else t_at
            calls.append((si, tv, v, b, o.x, o.P, o.prm, o.sens, o.diag, o.bx, o.bP, o.bt, o.bu, o.ist, o.lt, o.lsnap, o.ls, o.lval, o.lvld))  # fmt: skip
        ekf_measure(*calls[0])  # warm-up: this signature's first call loads it from the cache
        t1 = time.process_time()
        for args in calls:
            ekf_measure(*args)
        return (time.process_time() - t1) / len(calls) * 1e6

    # a DVL sample valid now (no replay) and a USBL fix valid 0.14 s ago (rollback + replay)
    t_now = o.bt[(o.ist[0] - 1) % o.ist[6]]
    dvl_rows = [j for j in range(len(meas[1].t_valid)) if meas[1].t_valid[j] <= t_now][-50:]
    dvl_us = meas_cost(1, dvl_rows * 20, t_now)
    # the whole replay (every update through the Python wrapper), per IMU step; the delay replay's
    # extra cost per USBL fix = (replay − ignore) / fixes, on the same data (best of 3 each)
    d = 60.0
    t, eta, nu, nud = truth(d)
    tables = [dict(TABLES[0], latency=1.0)] + TABLES[1:]  # a 1 s processing delay on the USBL
    specs = parse_sensors(tables, seabed=SEABED)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(1), SEABED)
    cost = {}
    for mode in ("replay", "ignore"):
        best = []
        for _ in range(3):
            t0 = time.process_time()
            run_observer(
                t, eta, nu, nud, specs, "ekf", seabed=SEABED, measurements=meas,
                record_every=len(t) - 1, params={"delay": mode},
            )  # fmt: skip
            best.append(time.process_time() - t0)
        cost[mode] = min(best)
    total_us = cost["replay"] / (d * 100) * 1e6
    usbl_us = (cost["replay"] - cost["ignore"]) / len(meas[0].t_valid) * 1e6
    return {
        "ekf_imu_us": imu_us,
        "dvl_update_us": dvl_us,
        "usbl_1s_delay_replay_extra_us_per_fix": usbl_us,
        "offline_replay_us_per_imu_step_incl_python": total_us,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = {"accuracy": accuracy(a.seeds, a.duration), "cost": kernel_cost()}
    if a.json:
        print(json.dumps(out, indent=2))
        return
    m = out["accuracy"]["mean"]
    print(f"RexROV at 100 m, {a.seeds} seeds × {a.duration:g} s (after 30 s):")
    print(f"  raw USBL 3-D error RMS   {m['usbl_raw_rms_3d']:.3f} m")
    print(f"  EKF position RMS         {m['ekf_rms_3d']:.3f} m 3-D, {m['ekf_rms_horizontal']:.3f} m horizontal "
          f"({m['ekf_over_usbl']:.3f} × USBL), yaw {m['ekf_rms_yaw_deg']:.3f}°")  # fmt: skip
    print(
        f"  passive position RMS     {m['passive_rms_3d']:.3f} m 3-D, yaw {m['passive_rms_yaw_deg']:.3f}°"
    )
    for r in out["accuracy"]["runs"]:
        print(
            f"    seed {r['seed']}: USBL {r['usbl_raw_rms_3d']:.3f}  EKF {r['ekf_rms_3d']:.3f}  passive {r['passive_rms_3d']:.3f}"
        )
    c = out["cost"]
    print("Kernel cost (µs per call, warm):")
    for k, v in c.items():
        print(f"  {k:45s} {v:8.2f}")


if __name__ == "__main__":
    main()
