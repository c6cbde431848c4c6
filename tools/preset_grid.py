"""Where each recommended preset holds (issue 29 item 4): a grid of station-keeping cells.

    python tools/preset_grid.py                       # the whole grid (432 runs of 120 s)
    python tools/preset_grid.py --quick               # 1 seed, 10 ms, 60 s: a look in minutes
    python tools/preset_grid.py --vehicles bluerov2 --disturbances gauss_markov --periods 0.01 \
        --observers truth --presets drfnn:robust,pid:default --seeds 0 --duration 30

Cells: vehicles {rexrov, bluerov2_heavy, bluerov2} × disturbances {constant current 0.2 m/s,
Gauss–Markov current 0.3 ± 0.05 m/s (5 s), JONSWAP Hs 0.5 m at 5 m depth for the BlueROV2s / Hs 2 m
at 20 m for the RexROV} × control period {1, 10, 20 ms} × observer {truth, ekf on DVL + depth +
AHRS + IMU + USBL} × preset {drfnn robust, pid default, smc default, ctpid default}, 120 s, seeds
{0, 1}. Per cell: horizontal RMS after the transient (t > 20 s), final error, saturation share and
chatter index (the run's health), thrust TV; the targets of issue 29 are checked per row
(``check``). Writes ``--out``.md (the table) and .json (every row). The default tests run a tiny
subset (tests/test_preset_grid.py); ``make results`` runs the whole grid.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

VEHICLES = {
    # model, depth of the set-point (m), physics step (s)
    "rexrov": ("rov6dof", 20.0, 0.001),
    "bluerov2_heavy": ("bluerov2_heavy", 5.0, 0.0005),
    "bluerov2": ("bluerov2", 5.0, 0.0005),
}
DISTURBANCES = ("constant", "gauss_markov", "waves")
PERIODS = (0.001, 0.01, 0.02)
OBSERVERS = ("truth", "ekf")
PRESETS = ("drfnn:robust", "pid:default", "smc:default", "ctpid:default")
SEEDS = (0, 1)
TRANSIENT = 20.0  # s: rows after it are "after the transient"

_NAV = """
[navigation]
observer = "ekf"

[[navigation.sensors]]
kind = "dvl"
rate = 10.0
noise = [0.01, 0.001]
beam_angle = 22.5
min_range = 0.05
max_range = 50.0

[[navigation.sensors]]
kind = "depth"
rate = 10.0
noise = 0.005

[[navigation.sensors]]
kind = "ahrs"
rate = 50.0
noise = [0.1, 0.1, 0.5]

[[navigation.sensors]]
kind = "imu"
rate = 100.0
noise = [0.02, 0.02]

[[navigation.sensors]]
kind = "usbl"
rate = 1.0
noise = 0.01
latency = 0.1
transceiver = [0.0, -15.0, 1.0]
"""


def scenario_text(vehicle: str, disturbance: str, period: float, observer: str, preset: str,
                  seed: int, duration: float) -> str:  # fmt: skip
    """The TOML of one cell."""
    model, depth, dt = VEHICLES[vehicle]
    name, pre = preset.split(":")
    if disturbance == "constant":
        dist = "[plant.current]\nvelocity = [0.0, 0.2, 0.0]\n"
    elif disturbance == "gauss_markov":
        dist = (
            "[plant.current]\nspeed = 0.3\nspeed_std = 0.05\nspeed_time_constant = 5.0\n"
            "direction = 90.0\ndirection_std = 10.0\ndirection_time_constant = 5.0\n"
        )
    else:
        hs, tp = (2.0, 8.0) if vehicle == "rexrov" else (0.5, 5.0)
        dist = f"[plant.waves]\nhs = {hs}\ntp = {tp}\ndirection = 30.0\ncomponents = 100\n"
    nav = _NAV if observer == "ekf" else ""
    return f"""[scenario]
name = "grid_{vehicle}_{disturbance}_{int(round(period * 1000))}ms_{observer}_{name}_{pre}_{seed}"
duration = {duration}
seed = {seed}

[sim]
timestep = {dt}
control_period = {period}

[vehicle]
model = "{model}"
initial_pose = [0, 0, {depth}, 0, 0, 0]

{dist}
[plant.seabed]
depth = {depth + 10.0}
{nav}
[reference]
setpoint = [0, 0, {depth}, 0, 0, 0]
prefilter = {{ zeta = 3.0, omega = 2.0 }}

[controller]
name = "{name}"
preset = "{pre}"

[output]
rerun = false
plots = false
decimation = 20
"""


def run_cell(vehicle, disturbance, period, observer, preset, seed, duration) -> dict:
    """One cell's row (SI; angles in degrees)."""
    import uvdp_mj
    from uvdp_mj.simulation.metrics import summarize

    text = scenario_text(vehicle, disturbance, period, observer, preset, seed, duration)
    with tempfile.TemporaryDirectory() as d, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = Path(d) / "cell.toml"
        path.write_text(text)
        scn = uvdp_mj.load_scenario(path)
        r = uvdp_mj.run(scn)
        s = summarize(r, scn)
    e = r.eta - r.setpoint
    k = r.t > min(TRANSIENT, 0.5 * duration)
    hor = np.hypot(e[:, 0], e[:, 1])
    h = s["health"]
    est = h.get("estimate") or {}
    pr = est.get("position_rms")
    final = s["final_pose_error"]
    return {
        "vehicle": vehicle, "disturbance": disturbance, "period": period, "observer": observer,
        "preset": preset, "seed": seed, "status": s["status"],
        "hrms": float(np.sqrt(np.mean(hor[k] ** 2))), "final": [float(x) for x in final],
        "final_h": float(hor[-1]), "saturation": float(h.get("saturation_share") or 0.0),
        "chatter": float(h.get("chatter_index") or 0.0), "thrust_tv": float(s["thrust_tv"]),
        "iae": [float(x) for x in s["iae"]],
        "estimate_hrms": float(math.hypot(pr[0], pr[1])) if pr else None,
    }  # fmt: skip


def check(rows: list[dict]) -> list[dict]:
    """Issue 29's targets per row (``misses``: the names of the missed ones, with numbers)."""
    best = {}
    truth_tv = {}
    for r in rows:
        cell = (r["vehicle"], r["disturbance"], r["period"], r["observer"], r["seed"])
        best[cell] = min(best.get(cell, math.inf), r["hrms"])
        if r["observer"] == "truth":
            truth_tv[cell[:3] + (r["preset"], r["seed"])] = r["thrust_tv"]
    for r in rows:
        miss = []
        cell = (r["vehicle"], r["disturbance"], r["period"], r["observer"], r["seed"])
        if r["status"] not in ("ok", "finished", "expectation_failed"):
            miss.append(f"status {r['status']}")
        if r["chatter"] > 30.0:
            miss.append(f"chatter {r['chatter']:.0f} > 30")
        if r["observer"] == "truth":
            if r["disturbance"] == "constant":
                f = np.abs(r["final"])
                if np.any(f[:3] > 0.02) or np.any(f[[3, 5]] > 0.5):
                    miss.append(f"final {np.round(f, 3).tolist()} > 2 cm / 0.5°")
            elif r["hrms"] > 2.0 * best[cell]:
                miss.append(f"hrms {r['hrms']:.3f} > 2× best {best[cell]:.3f}")
            if r["disturbance"] != "waves" and r["saturation"] > 0.0:
                miss.append(f"saturation {100 * r['saturation']:.1f} %")
        else:
            eh = r["estimate_hrms"]
            if eh is not None and r["hrms"] > 1.5 * eh:
                miss.append(f"hrms {r['hrms']:.3f} > 1.5× estimate {eh:.3f}")
            tv = truth_tv.get(cell[:3] + (r["preset"], r["seed"]))
            if tv and r["thrust_tv"] > 10.0 * tv:
                miss.append(f"thrust TV {r['thrust_tv'] / tv:.1f}× truth's")
        r["misses"] = miss
    return rows


def table(rows: list[dict]) -> str:
    head = (
        "| vehicle | disturbance | h (ms) | observer | preset | seed | horiz. RMS (m) | final "
        "horiz. (m) | final yaw (°) | saturation | chatter | thrust TV (N) | misses |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['vehicle']} | {r['disturbance']} | {r['period'] * 1000:g} | {r['observer']} | "
        f"{r['preset']} | {r['seed']} | {r['hrms']:.4f} | {r['final_h']:.4f} | "
        f"{r['final'][5]:.2f} | {100 * r['saturation']:.1f} % | {r['chatter']:.1f} | "
        f"{r['thrust_tv']:.3g} | {'; '.join(r['misses']) or '—'} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", default=",".join(VEHICLES))
    ap.add_argument("--disturbances", default=",".join(DISTURBANCES))
    ap.add_argument("--periods", default=",".join(str(p) for p in PERIODS))
    ap.add_argument("--observers", default=",".join(OBSERVERS))
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--seeds", default=",".join(str(s) for s in SEEDS))
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--quick", action="store_true", help="1 seed, 10 ms, 60 s")
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "preset_grid"))
    a = ap.parse_args(argv)
    if a.quick:
        a.seeds, a.periods, a.duration = "0", "0.01", 60.0
    rows = []
    for v in a.vehicles.split(","):
        for d in a.disturbances.split(","):
            for h in (float(x) for x in a.periods.split(",")):
                for o in a.observers.split(","):
                    for p in a.presets.split(","):
                        for s in (int(x) for x in a.seeds.split(",")):
                            row = run_cell(v, d, h, o, p, s, a.duration)
                            rows.append(row)
                            print(json.dumps(row), file=sys.stderr, flush=True)
    rows = check(rows)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    missed = sum(bool(r["misses"]) for r in rows)
    cmd = "python tools/preset_grid.py " + " ".join(argv if argv is not None else sys.argv[1:])
    out.with_suffix(".md").write_text(
        f"# Where each preset holds (issue 29 item 4)\n\n`{cmd.strip()}`, {a.duration:g} s per "
        f"run; {len(rows)} rows, {missed} miss a target (column `misses`).\n\n" + table(rows)
    )
    print(f"{len(rows)} rows, {missed} with a missed target: {out.with_suffix('.md')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
