"""Per-sample overhead and scaling of ``uvdp sweep`` on the paper-case sweep (issue 13).

    .venv/bin/python tools/sweep_scaling.py --out docs/sweep_scaling.json [--samples 12]

Measures, on ``scenarios/sweeps/paper_case_mismatch_sweep.toml`` (the paper case, 100 s at 1 ms,
drfnn, ±30 % model mismatch):

(a) **per-sample overhead** = (sample wall − loop wall) / loop wall in a warm worker (one that has
    run a sample already, so the compiled kernels are loaded and the modules imported): sample wall
    is ``uvdp_mj.studies.sweep.sweep_sample`` end to end (load and validate the scenario, build — the
    MuJoCo model, the controller, the preallocated record —, run, summarise), loop wall the
    closed loop's own ``wall_time``; target ≤ 20 %.
(b) **1 vs 2 local workers**: the campaign through ``uvdp_mj.studies.study.map_jobs`` (the runner of
    ``uvdp sweep``) on 1 worker and on a 2-process spawn pool; "warm": the pool has run one
    sample per worker before the clock starts (steady-state throughput, what a long campaign
    sees); "cold": the pool's start-up (spawn, imports, kernel cache loads) included; target ≥ 1.8×.
(c) **local pool vs Dask**: the same campaign on a ``distributed.LocalCluster`` (2 worker
    processes, 1 thread each; ``uvdp sweep --scheduler ADDRESS`` runs exactly this call), warm.
    The rows of every configuration must be identical (``wall_time`` aside).

The machine is shared: ``os.getloadavg()`` is recorded before and after every measurement; a
1-minute load above the core count means other work competed for the cores. The whole script
takes about 1.5–3 minutes on 2 idle cores.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SWEEP = REPO / "scenarios" / "sweeps" / "paper_case_mismatch_sweep.toml"
sys.path.insert(0, str(REPO))


def campaign(samples: int) -> tuple[str, list[tuple[int, dict]], tuple[str, ...]]:
    """(base, [(index, overrides)], sampled columns) of the paper-case sweep, as cmd_sweep."""
    from uvdp_mj.config.scenario import load_sweep, read_toml
    from uvdp_mj.studies.study import derive_overrides

    cfg = load_sweep(SWEEP, overrides=[f"samples={samples}"])
    base = str(cfg.base)
    own = read_toml(base).get("controller", {})
    return (
        base,
        [(i, derive_overrides(own, ov)) for i, ov in enumerate(cfg.draw())],
        tuple(cfg.parameters),
    )


def timed_sample(job: tuple) -> dict:
    """A sweep sample (the job of ``uvdp sweep``) with its wall time and the worker's pid."""
    from uvdp_mj.studies.sweep import sweep_sample

    t0 = time.perf_counter()
    row = sweep_sample(*job)
    row["_sample_wall"] = time.perf_counter() - t0
    row["_pid"] = os.getpid()
    return row


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _measure(label: str, fn) -> dict:
    before = _load()
    t0 = time.perf_counter()
    value = fn()
    wall = time.perf_counter() - t0
    after = _load()
    print(f"  {label}: {wall:.2f} s (load {before} → {after})", file=sys.stderr, flush=True)
    return {"wall": wall, "load_before": before, "load_after": after, "value": value}


def _rows(jobs, workers=1, scheduler=None, pool=None) -> list[dict]:
    from uvdp_mj.studies.study import map_jobs

    rows = [None] * len(jobs)
    for i, row in map_jobs(timed_sample, jobs, workers, scheduler, pool):
        rows[i] = row
    return rows


def _table(rows: list[dict]) -> list[dict]:
    """The rows without what is measured (wall times, pid): equal across configurations."""
    return [{k: v for k, v in r.items() if k not in ("wall_time", "_sample_wall", "_pid")}
            for r in rows]  # fmt: skip


def overhead(base, camp, columns, n: int) -> dict:
    """(a) in this process, after a warm-up sample: per-sample overhead of n samples."""
    jobs = [(base, ov, i, columns) for i, ov in camp[:n]]
    _rows(jobs[:1])  # warm-up: imports, kernel cache load, first model
    m = _measure(f"overhead, {n} samples in one warm process", lambda: _rows(jobs))
    rows = m.pop("value")
    per = [(r["_sample_wall"] - r["wall_time"]) / r["wall_time"] for r in rows]
    return {
        **m,
        "samples": n,
        "sample_wall": [r["_sample_wall"] for r in rows],
        "loop_wall": [r["wall_time"] for r in rows],
        "overhead": per,
        "overhead_median": statistics.median(per),
        "overhead_max": max(per),
        "target": 0.20,
    }


def phases(base, camp, n: int) -> dict:
    """Where a warm sample's overhead goes: median seconds of load_scenario (read, override,
    validate), sim.build (the MuJoCo model from its XML, the controller and its preset, the
    preallocated record), sim.execute beyond the loop's own wall time, and summarize."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation import sim
    from uvdp_mj.simulation.metrics import summarize

    out: dict[str, list[float]] = {"load_scenario": [], "build": [], "execute_minus_loop": [],
                                   "summarize": [], "loop": []}  # fmt: skip
    for _, ov in camp[:n]:
        t0 = time.perf_counter()
        scn = load_scenario(base, overrides=ov)
        t1 = time.perf_counter()
        prepared = sim.build(scn)
        t2 = time.perf_counter()
        res = sim.execute(prepared)
        t3 = time.perf_counter()
        summarize(res, scn)
        t4 = time.perf_counter()
        out["load_scenario"].append(t1 - t0)
        out["build"].append(t2 - t1)
        out["execute_minus_loop"].append(t3 - t2 - res.wall_time)
        out["summarize"].append(t4 - t3)
        out["loop"].append(res.wall_time)
    return {k: statistics.median(v) for k, v in out.items()}


def local(base, camp, columns) -> dict:
    """(b) the campaign on 1 worker (in-process, warm) and on a 2-process pool, warm and cold."""
    from uvdp_mj.studies.study import process_pool

    jobs = [(base, ov, i, columns) for i, ov in camp]
    _rows(jobs[:1])  # this process is warm
    one = _measure(f"1 worker, {len(jobs)} samples (warm)", lambda: _rows(jobs))

    def cold():
        pool = process_pool(2)
        try:
            return _rows(jobs, pool=pool)
        finally:
            pool.shutdown()

    two_cold = _measure(f"2 workers, {len(jobs)} samples (cold: pool start-up included)", cold)
    pool = process_pool(2)
    try:
        warm_pids = {r["_pid"] for r in _rows(jobs[:2] * 2, pool=pool)}  # one per worker, likely
        two = _measure(f"2 workers, {len(jobs)} samples (warm)", lambda: _rows(jobs, pool=pool))
    finally:
        pool.shutdown()
    t1, t2, t2c = (_table(x["value"]) for x in (one, two, two_cold))
    same = t1 == t2 == t2c
    out = {}
    for name, m in (("one_worker", one), ("two_workers_warm", two), ("two_workers_cold", two_cold)):
        rows = m.pop("value")
        out[name] = {**m, "samples_per_second": len(rows) / m["wall"],
                     "workers_used": len({r["_pid"] for r in rows})}  # fmt: skip
    out["two_workers_warm"]["warm_workers"] = len(warm_pids)
    out["speedup_warm"] = out["one_worker"]["wall"] / out["two_workers_warm"]["wall"]
    out["speedup_cold"] = out["one_worker"]["wall"] / out["two_workers_cold"]["wall"]
    out["target"] = 1.8
    out["same_rows"] = same
    out["_rows"] = t1
    return out


def dask(base, camp, columns, reference: list[dict]) -> dict:
    """(c) the campaign on a LocalCluster of 2 worker processes, through its TCP address."""
    from distributed import LocalCluster

    jobs = [(base, ov, i, columns) for i, ov in camp]
    t0 = time.perf_counter()
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, protocol="tcp", host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:  # fmt: skip
        address = cluster.scheduler_address
        start = time.perf_counter() - t0
        _rows(jobs[:2] * 2, scheduler=address)  # warm the workers
        m = _measure(f"Dask LocalCluster, 2 workers, {len(jobs)} samples (warm)",
                     lambda: _rows(jobs, scheduler=address))  # fmt: skip
    rows = m.pop("value")
    return {
        **m,
        "cluster_start": start,
        "samples_per_second": len(rows) / m["wall"],
        "workers_used": len({r["_pid"] for r in rows}),
        "same_rows_as_local": _table(rows) == reference,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/sweep_scaling.json")
    ap.add_argument("--samples", type=int, default=12, help="campaign size for (b) and (c)")
    ap.add_argument("--overhead-samples", type=int, default=6)
    ap.add_argument("--no-dask", action="store_true")
    args = ap.parse_args(argv)
    base, camp, columns = campaign(max(args.samples, args.overhead_samples))
    print(f"sweep scaling on {SWEEP.name}: {os.cpu_count()} cores", file=sys.stderr)
    report = {
        "sweep": str(SWEEP.relative_to(REPO)),
        "when": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {
            "cores": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },  # fmt: skip
        "load_start": _load(),
    }
    report["overhead"] = overhead(base, camp, columns, args.overhead_samples)
    report["overhead"]["phases_median_s"] = phases(base, camp, 3)
    report["local"] = local(base, camp[: args.samples], columns)
    reference = report["local"].pop("_rows")
    if not args.no_dask:
        report["dask"] = dask(base, camp[: args.samples], columns, reference)
    report["load_end"] = _load()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=2) + "\n")
    o, lo = report["overhead"], report["local"]
    print(f"per-sample overhead: median {o['overhead_median']:.1%}, max {o['overhead_max']:.1%} "
          f"(loop {statistics.median(o['loop_wall']):.2f} s, sample "
          f"{statistics.median(o['sample_wall']):.2f} s)")  # fmt: skip
    print(f"1 → 2 workers: ×{lo['speedup_warm']:.2f} warm, ×{lo['speedup_cold']:.2f} cold "
          f"(same rows: {lo['same_rows']})")  # fmt: skip
    if "dask" in report:
        dk = report["dask"]
        print(f"Dask: {dk['samples_per_second']:.2f} samples/s vs local "
              f"{lo['two_workers_warm']['samples_per_second']:.2f} (same rows: "
              f"{dk['same_rows_as_local']})")  # fmt: skip
    print(f"load: {report['load_start']} → {report['load_end']}; written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
