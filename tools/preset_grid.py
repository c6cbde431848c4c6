"""Where each recommended preset holds (issue 29 item 4): a grid of station-keeping cells.

    make grid                                          # = python tools/preset_grid.py
    python tools/preset_grid.py --quick                # 1 seed, 10 ms, 60 s: a look in minutes
    python tools/preset_grid.py --vehicles bluerov2 --disturbances gauss_markov --periods 0.01 \
        --observers truth --presets drfnn:robust,pid:default --seeds 0 --duration 30
    python tools/preset_grid.py --no-run               # the table from the cached cells only

Cells: vehicles {rexrov, bluerov2_heavy, bluerov2} × disturbances {constant current 0.2 m/s,
Gauss–Markov current 0.3 ± 0.05 m/s (5 s), JONSWAP Hs 0.5 m at 5 m depth for the BlueROV2s / Hs 2 m
at 20 m for the RexROV} × control period {1, 10, 20 ms} × observer {truth, ekf on DVL + depth +
AHRS + IMU + USBL} × preset {drfnn robust, pid default, smc default, ctpid default}, 120 s, seeds
{0, 1}; plus pid ``tuned`` in every cell as the reference of the IAE target (it is not judged).
Per cell: horizontal RMS after the transient (t > 20 s), final error, saturation share and
chatter index (the run's health), thrust TV, IAE; the targets of issue 29 are checked per row
(``check``). Writes ``--out``.md (the table) and .json (every row).

Resumable: every cell's row is cached under ``$UVDP_CACHE_DIR``/grid (``uvdp_mj.studies.study``:
its ``cell_key`` — the resolved scenario, the vehicle model's content and
``code_version(controller)``, so any edit of the package, the shared controller modules or the
cell's own controller recomputes, and an edit of ``drfnn.py`` leaves pid's cells cached — and
``ROW_VERSION`` of this file), so an
interrupted run continues where it stopped. Cells run in priority order (seed 0 at 10 ms first),
so a partial run covers whole slices; cells not run are counted in the table's header.
``--budget`` stops starting cells after that many seconds of wall time. Progress: one line per
cell on stderr. The default tests run a tiny subset (tests/test_preset_grid.py).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: bump when run_cell's row changes (the cache then recomputes every cell)
ROW_VERSION = 2  # (iae_ratio is computed in check, not cached)

VEHICLES = {
    # model, depth of the set-point (m), physics step (s)
    "rexrov": ("rov6dof", 20.0, 0.001),
    "bluerov2_heavy": ("bluerov2_heavy", 5.0, 0.0005),
    "bluerov2": ("bluerov2", 5.0, 0.0005),
}
DISTURBANCES = ("constant", "gauss_markov", "waves")
#: priority order: a partial run covers 10 ms first (the issue's harbour case), then 20 and 1 ms
PERIODS = (0.01, 0.02, 0.001)
OBSERVERS = ("truth", "ekf")
PRESETS = ("drfnn:robust", "pid:default", "smc:default", "ctpid:default")
#: run in every cell for the IAE target of drfnn robust; reported, never judged
REFERENCE = "pid:tuned"
SEEDS = (0, 1)
TRANSIENT = 20.0  # s: rows after it are "after the transient"
#: m (x y z), deg (roll pitch yaw): an IAE below this × the duration is floored (iae_ratio)
IAE_FLOOR = (0.001, 0.001, 0.001, 0.01, 0.01, 0.01)
IAE_RATIO_MAX = 1.5  # drfnn robust's IAE ≤ 1.5 × pid tuned's (geometric mean over actuated DOFs)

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


def _load(text: str):
    import uvdp_mj

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "cell.toml"
        path.write_text(text)
        return uvdp_mj.load_scenario(path)


def cell_cache_key(text: str) -> str:
    """The cache key of a cell: ``study.cell_key`` of its scenario (the code version included)
    and ROW_VERSION."""
    from uvdp_mj.studies.study import cell_key

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        k = cell_key(_load(text), per_controller=True)
    return hashlib.sha256(f"{k}:{ROW_VERSION}".encode()).hexdigest()


def _cache_file(key: str) -> Path:
    from uvdp_mj.studies.study import cache_dir

    return cache_dir() / "grid" / f"{key}.json"


def cached(key: str) -> dict | None:
    try:
        return json.loads(_cache_file(key).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def store(key: str, row: dict) -> None:
    """Keep a cell's row (atomic: an interrupted write leaves no half file)."""
    p = _cache_file(key)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(row))
    os.replace(tmp, p)


def run_cell(vehicle, disturbance, period, observer, preset, seed, duration, params=None) -> dict:
    """One cell's row (SI; angles in degrees). ``params``: extra ``controller.params`` (TOML
    inline-table body, e.g. ``use_nn = false``)."""
    import uvdp_mj
    from uvdp_mj.config.scenario import DOF_NAMES
    from uvdp_mj.simulation.metrics import summarize

    text = scenario_text(vehicle, disturbance, period, observer, preset, seed, duration)
    if params:
        text = text.replace("[output]", f"[controller.params]\n{params}\n\n[output]")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = _load(text)
        t0 = time.perf_counter()
        r = uvdp_mj.run(scn)
        wall = time.perf_counter() - t0
        s = summarize(r, scn)
    e = r.eta - r.setpoint
    k = r.t > min(TRANSIENT, 0.5 * duration)
    hor = np.hypot(e[:, 0], e[:, 1])
    h = s["health"]
    est = h.get("estimate") or {}
    pr = est.get("position_rms")
    final = s["final_pose_error"]
    passive = [DOF_NAMES.index(n) for n in (h.get("passive_dofs") or [])]
    return {
        "vehicle": vehicle, "disturbance": disturbance, "period": period, "observer": observer,
        "preset": preset, "seed": seed, "status": s["status"],
        "hrms": float(np.sqrt(np.mean(hor[k] ** 2))), "final": [float(x) for x in final],
        "final_h": float(hor[-1]), "saturation": float(h.get("saturation_share") or 0.0),
        "chatter": float(h.get("chatter_index") or 0.0), "thrust_tv": float(s["thrust_tv"]),
        "iae": [float(x) for x in s["iae"]], "passive": passive,
        "estimate_hrms": float(math.hypot(pr[0], pr[1])) if pr else None,
        "duration": duration, "wall_time": wall,
    }  # fmt: skip


def _cell(r: dict) -> tuple:
    return (r["vehicle"], r["disturbance"], r["period"], r["observer"], r["seed"])


def iae_ratio(r: dict, ref: dict) -> float:
    """Geometric mean over the actuated DOFs of IAE / the reference's IAE (unit-free, as the
    suite's score). Each IAE is floored at IAE_FLOOR × the run's duration (what a constant 1 mm /
    0.01° error gives): on station in a steady current a DOF's IAE can be 1e-9 for one preset, and
    a ratio of two such numbers says nothing (both below the floor: 1)."""
    logs = []
    for j in range(6):
        if j in r.get("passive", []):
            continue
        f = IAE_FLOOR[j] * r.get("duration", 120.0)
        logs.append(math.log(max(r["iae"][j], f) / max(ref["iae"][j], f)))
    return math.exp(sum(logs) / len(logs)) if logs else 1.0


def check(rows: list[dict]) -> list[dict]:
    """Issue 29's targets per row (``misses``: the names of the missed ones, with numbers).

    The best preset of a cell is taken over the judged presets (not the reference, pid tuned);
    the reference's rows get no misses. drfnn robust's IAE ratio to pid tuned (``iae_ratio``) is
    set whenever both rows are there."""
    best: dict = {}
    truth_tv = {}
    ref = {}
    for r in rows:
        cell = _cell(r)
        if r["preset"] == REFERENCE:
            ref[cell] = r
            continue
        best[cell] = min(best.get(cell, math.inf), r["hrms"])
        if r["observer"] == "truth":
            truth_tv[cell[:3] + (r["preset"], r["seed"])] = r["thrust_tv"]
    for r in rows:
        miss = []
        cell = _cell(r)
        r["misses"] = miss
        if r["preset"] == REFERENCE:
            continue
        act = [j for j in range(6) if j not in r.get("passive", [])]
        if r["status"] not in ("ok", "finished", "expectation_failed"):
            miss.append(f"status {r['status']}")
        if r["chatter"] > 30.0:
            miss.append(f"chatter {r['chatter']:.0f} > 30")
        if r["observer"] == "truth":
            if r["disturbance"] == "constant":
                f = np.abs(r["final"])
                lim = np.array([0.02] * 3 + [0.5] * 3)
                bad = [j for j in act if f[j] > lim[j]]
                if bad:
                    miss.append(f"final {np.round(f, 3).tolist()} > 2 cm / 0.5°")
            elif r["hrms"] > 2.0 * best[cell]:
                miss.append(f"hrms {r['hrms']:.3g} > 2× best {best[cell]:.3g}")
            if r["disturbance"] != "waves" and r["saturation"] > 0.0:
                miss.append(f"saturation {100 * r['saturation']:.1f} %")
        else:
            eh = r["estimate_hrms"]
            if eh is not None and r["hrms"] > 1.5 * eh:
                miss.append(f"hrms {r['hrms']:.3g} > 1.5× estimate {eh:.3g}")
            tv = truth_tv.get(cell[:3] + (r["preset"], r["seed"]))
            if tv and r["thrust_tv"] > 10.0 * tv:
                miss.append(f"thrust TV {r['thrust_tv'] / tv:.1f}× truth's")
        if r["preset"] == "drfnn:robust" and cell in ref:
            r["iae_ratio"] = iae_ratio(r, ref[cell])
            if r["iae_ratio"] > IAE_RATIO_MAX:
                miss.append(f"IAE {r['iae_ratio']:.2f}× pid tuned's")
    return rows


def table(rows: list[dict]) -> str:
    head = (
        "| vehicle | disturbance | h (ms) | observer | preset | seed | horiz. RMS (m) | final "
        "horiz. (m) | final yaw (°) | saturation | chatter | thrust TV (N) | IAE / pid tuned "
        "| misses |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {r['vehicle']} | {r['disturbance']} | {r['period'] * 1000:g} | {r['observer']} | "
        f"{r['preset']}{' (ref.)' if r['preset'] == REFERENCE else ''} | {r['seed']} | "
        f"{r['hrms']:.4f} | {r['final_h']:.4f} | "
        f"{r['final'][5]:.2f} | {100 * r['saturation']:.1f} % | {r['chatter']:.1f} | "
        f"{r['thrust_tv']:.3g} | {r['iae_ratio']:.2f} |" if "iae_ratio" in r else
        f"| {r['vehicle']} | {r['disturbance']} | {r['period'] * 1000:g} | {r['observer']} | "
        f"{r['preset']}{' (ref.)' if r['preset'] == REFERENCE else ''} | {r['seed']} | "
        f"{r['hrms']:.4f} | {r['final_h']:.4f} | "
        f"{r['final'][5]:.2f} | {100 * r['saturation']:.1f} % | {r['chatter']:.1f} | "
        f"{r['thrust_tv']:.3g} | — |"
        for r in rows
    ]  # fmt: skip
    lines = [ln + f" {'; '.join(r['misses']) or '—'} |" for ln, r in zip(lines, rows, strict=True)]
    return head + "\n".join(lines) + "\n"


def summary(rows: list[dict]) -> str:
    """Misses by target and by preset (the judged rows)."""
    judged = [r for r in rows if r["preset"] != REFERENCE]
    by_target: dict[str, int] = {}
    by_preset: dict[str, list[int]] = {}
    for r in judged:
        n = by_preset.setdefault(r["preset"], [0, 0])
        n[0] += 1
        n[1] += bool(r["misses"])
        for m in r["misses"]:
            t = m.split(" ")[0] if not m.startswith("thrust TV") else "thrust TV"
            if m.startswith("hrms") and "estimate" in m:
                t = "hrms (EKF)"
            elif m.startswith("hrms"):
                t = "hrms (2× best)"
            by_target[t] = by_target.get(t, 0) + 1
    ratios = [r["iae_ratio"] for r in judged if "iae_ratio" in r]
    out = ["| preset | rows | rows missing a target |", "|---|---|---|"]
    out += [f"| {p} | {n} | {m} |" for p, (n, m) in by_preset.items()]
    out += ["", "| target | misses |", "|---|---|"]
    out += [f"| {t} | {n} |" for t, n in sorted(by_target.items(), key=lambda x: -x[1])]
    if ratios:
        out += ["", f"drfnn robust IAE / pid tuned IAE (geometric mean over the actuated DOFs), "
                    f"{len(ratios)} cells: min {min(ratios):.2f}, median "
                    f"{float(np.median(ratios)):.2f}, max {max(ratios):.2f}."]  # fmt: skip
    return "\n".join(out) + "\n"


def missed_list(rows: list[dict]) -> str:
    """One line per judged row that misses a target: the cell and the misses with their numbers."""
    return "".join(
        f"- {r['vehicle']} {r['disturbance']} {r['period'] * 1000:g} ms {r['observer']} "
        f"{r['preset']} seed {r['seed']}: {'; '.join(r['misses'])}\n"
        for r in rows
        if r["misses"]
    )


def cells(a) -> list[tuple]:
    """The selected cells in priority order: seed, period (as given), then vehicle, disturbance,
    observer (truth first: the EKF rows are judged against it), preset."""
    presets = a.presets.split(",") + ([REFERENCE] if a.reference else [])
    presets = list(dict.fromkeys(presets))
    return [
        (v, d, h, o, p, s)
        for s in (int(x) for x in a.seeds.split(","))
        for h in (float(x) for x in a.periods.split(","))
        for v in a.vehicles.split(",")
        for d in a.disturbances.split(",")
        for o in a.observers.split(",")
        for p in presets
    ]


def _validate(a) -> None:
    bad = []
    bad += [v for v in a.vehicles.split(",") if v not in VEHICLES]
    bad += [d for d in a.disturbances.split(",") if d not in DISTURBANCES]
    bad += [o for o in a.observers.split(",") if o not in OBSERVERS]
    bad += [p for p in a.presets.split(",") if ":" not in p]
    if bad:
        print(f"preset_grid: unknown value(s): {', '.join(bad)}", file=sys.stderr)
        raise SystemExit(2)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", default=",".join(VEHICLES))
    ap.add_argument("--disturbances", default=",".join(DISTURBANCES))
    ap.add_argument("--periods", default=",".join(str(p) for p in PERIODS))
    ap.add_argument("--observers", default=",".join(OBSERVERS))
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--no-reference", dest="reference", action="store_false",
                    help=f"do not run {REFERENCE} (the IAE target's reference)")  # fmt: skip
    ap.add_argument("--seeds", default=",".join(str(s) for s in SEEDS))
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--quick", action="store_true", help="1 seed, 10 ms, 60 s")
    ap.add_argument("--no-run", action="store_true", help="only the table of the cached cells")
    ap.add_argument("--budget", type=float, default=None,
                    help="s of wall time after which no new cell starts")  # fmt: skip
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "preset_grid"))
    a = ap.parse_args(argv)
    if a.quick:
        a.seeds, a.periods, a.duration = "0", "0.01", 60.0
    _validate(a)
    todo = cells(a)
    rows, missing = [], []
    start = time.perf_counter()
    spent, ran = 0.0, 0
    for i, c in enumerate(todo, 1):
        text = scenario_text(*c, a.duration)
        key = cell_cache_key(text)
        row = cached(key)
        tag = "cached"
        if row is None:
            over = a.budget is not None and time.perf_counter() - start > a.budget
            if a.no_run or over:
                missing.append(c)
                continue
            t0 = time.perf_counter()
            row = run_cell(*c, a.duration)
            store(key, row)
            dt = time.perf_counter() - t0
            spent, ran = spent + dt, ran + 1
            left = sum(1 for _ in todo[i:]) * spent / ran
            tag = f"{dt:.0f} s, ≈ {left / 60:.0f} min left if none is cached"
        rows.append(row)
        print(f"[{i}/{len(todo)}] {' '.join(str(x) for x in c)}: hrms {row['hrms']:.4f} m, "
              f"chatter {row['chatter']:.1f} ({tag})", file=sys.stderr, flush=True)  # fmt: skip
    rows = check(rows)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    judged = [r for r in rows if r["preset"] != REFERENCE]
    missed = sum(bool(r["misses"]) for r in judged)
    cmd = "python tools/preset_grid.py " + " ".join(argv if argv is not None else sys.argv[1:])
    not_run = (
        f" **{len(missing)} of the {len(todo)} selected cells are not run yet** (not cached; "
        "run the same command again to compute them)." if missing else ""
    )  # fmt: skip
    out.with_suffix(".md").write_text(
        f"# Where each preset holds (issue 29 item 4)\n\n`{cmd.strip()}`, {a.duration:g} s per "
        f"run; {len(rows)} rows ({len(judged)} judged, the rest the reference {REFERENCE}), "
        f"{missed} miss a target (column `misses`).{not_run}\n\n"
        + summary(rows)
        + "\n## The rows that miss a target\n\n"
        + (missed_list(rows) or "None.\n")
        + "\n## Every row\n\n"
        + table(rows)
    )
    print(f"{len(rows)} rows, {missed} with a missed target, {len(missing)} not run: "
          f"{out.with_suffix('.md')}", file=sys.stderr)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
