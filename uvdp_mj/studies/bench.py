"""``uvdp bench``: the closed loop against bare ``mj_step`` on the same compiled model, one process.

Measured (median and spread over ``repeats``):

* ``bare_python``: ``mujoco.mj_step`` called from a Python loop (what a user script pays);
* ``bare_c``: ``mj_step`` called from compiled code through MuJoCo's C API (the engine's own cost);
* ``closed_loop``: the full scenario loop (controller every control step, exact hydrodynamics,
  allocation, dead-zones, recording), compiled;
* ratios closed_loop / bare for both;
* ``end_to_end``: ``uvdp run SCENARIO --no-plots --no-rerun`` in a fresh process (start-up: import,
  model compile, cached JIT load; writing outputs), its wall time and peak RSS, split into import,
  JIT load, loop and the rest (scenario, model compile, outputs) from the run's own summary;
* ``stages_us``: each stage of one closed-loop step repeated in a compiled loop on the state the
  last closed-loop repeat ended in (``stage_time``): MuJoCo's ``mj_step1`` + ``mj_step2``, ``pre_control``
  (pose, J(η), observation), the controller kernel, allocation (over the run's own sequence of
  dead-zoned commands, so the share of saturated QP solves is the real one), thrusters + wrench, and
  the hydrodynamics; "other" is the closed loop minus their sum (disturbance, recording, checks,
  accumulators, pre-filter, loop overhead);
* ``end_to_end_cold`` (``cold=True``): the same with an empty numba cache, i.e. the first run after
  installing or editing the sources, which compiles the kernels;
* ``observer_vs_truth`` (a ``[navigation]`` scenario whose observer is not ``truth``): the same
  closed loop with ``navigation.observer = "truth"`` (the sensors still sampled), timed in
  alternation with it (each repeat: one run of each), wall and thread CPU time per step, and the
  ratios observer / truth: of the medians and per pair (min, max) — the issue's "closed loop with
  the EKF at a 100 Hz IMU ≤ 1.5× the same loop with truth" on a loaded machine, where the CPU
  time is the steadier figure.

Speed is reported, never asserted in tests.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
from numba import njit, types

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.data import scenarios_dir as _scenarios_dir  # noqa: E402
from uvdp_mj.simulation import loop as L  # registers mj_step1/mj_step2 symbols
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation import stages as stages_mod
from uvdp_mj.simulation.state import LoopView

DEFAULT_SCENARIO = _scenarios_dir() / "paper_case.toml"

L.llvm.add_symbol("mj_step", L.ctypes.cast(L._lib.mj_step, L.ctypes.c_void_p).value)
_mj_step = types.ExternalFunction("mj_step", types.void(types.intp, types.intp))


@njit(cache=True)
def _bare_c(mp, dp, n):
    for _ in range(n):
        _mj_step(mp, dp)


# each stage of one closed-loop step, repeated on a loop's state (uvdp_mj.simulation.stages)
STAGES = stages_mod.STAGES


def _stats(samples: list[float], n: int) -> dict:
    us = np.array(samples) / n * 1e6
    return {
        "us_per_step_median": float(np.median(us)),
        "us_per_step_min": float(us.min()),
        "us_per_step_max": float(us.max()),
        "steps_per_second": float(1e6 / np.median(us)),
    }


def stages(sim, res, reps: int = 100_000) -> dict:
    """µs per call of each stage of one closed-loop step (see the module docstring), on the state a
    finished run ``sim`` (with its result ``res``) ended in."""
    Ld = sim.loop
    view = LoopView(Ld)
    args = L._compiled_args(sim.model, sim.data, Ld, 0)
    out = {}
    # MuJoCo last: repeating mj_step moves the state the other stages are timed on
    for code in (1, 2, 3, 4, 5, 0):
        name = STAGES[code]
        if name == "allocation":
            taus = res.tau_cmd[np.all(np.isfinite(res.tau_cmd), axis=1)]
            if view.dof_deadzone:  # what the allocator sees: the DOF dead-zone of eq. 26
                taus = np.vectorize(L.deadzone)(taus, *view.dof_deadzone_bounds())
            taus = np.ascontiguousarray(taus)
            u = np.zeros(Ld.VN.shape[1])
            lo, hi = view.thruster_bounds()
            allocation = stages_mod.allocation_repeat
            allocation(taus, 10, Ld.B_eff, Ld.B_pinv, lo, hi, u)  # load the compiled function
            t = time.perf_counter()
            sat = allocation(taus, reps, Ld.B_eff, Ld.B_pinv, lo, hi, u)
            out[name] = (time.perf_counter() - t) / reps * 1e6
            out["allocation_saturated_share"] = sat / reps
            continue
        if name == "controller" and view.kernel_kind < 0:
            out[name] = None  # a Python plug-in: not a compiled stage
            continue
        stages_mod.stage_repeat(code, 10, *args)
        t = time.perf_counter()
        stages_mod.stage_repeat(code, reps, *args)
        out[name] = (time.perf_counter() - t) / reps * 1e6
    out["stage_time"] = float(res.t[-1])
    return out


def bench(
    scenario_path=None,
    repeats: int = 5,
    end_to_end: bool = True,
    cold: bool = False,
    profile_stages: bool = True,
) -> dict:
    """Run the benchmark; returns a JSON-ready dict. ``cold`` adds an end-to-end run with an
    empty JIT cache: the first run after installing (the compile of the loop's specialisation
    for this scenario's features: 25 s of CPU time for the paper case, README "First run")."""
    path = Path(scenario_path) if scenario_path else DEFAULT_SCENARIO
    scn = load_scenario(path, ["output.rerun=false", "output.plots=false"])
    sim0 = simmod.build(scn)
    n = sim0.n_steps
    model, data = sim0.model, sim0.data

    nav = getattr(scn, "navigation", None)
    vs_truth = nav is not None and nav.observer != "truth"
    if vs_truth:
        scn_t = load_scenario(
            path, ["output.rerun=false", "output.plots=false", 'navigation.observer="truth"']
        )
        simmod.execute(simmod.build(scn_t))  # warm-up of the truth path
    bare_py, bare_c, closed = [], [], []
    cpu, wall_t, cpu_t = [], [], []
    _bare_c(model._address, data._address, 10)  # load the compiled function
    # warm-up (a [navigation] sensor's latency must stay shorter than the run: the whole run)
    warm = [] if getattr(scn, "navigation", None) is not None else ["scenario.duration=0.01"]
    simmod.execute(simmod.build(load_scenario(path, warm)))
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        t = time.perf_counter()
        for _ in range(n):
            mujoco.mj_step(model, data)
        bare_py.append(time.perf_counter() - t)
        mujoco.mj_resetData(model, data)
        t = time.perf_counter()
        _bare_c(model._address, data._address, n)
        bare_c.append(time.perf_counter() - t)
        sim = simmod.build(scn)
        c0 = time.thread_time()
        res = simmod.execute(sim)
        cpu.append(time.thread_time() - c0)
        closed.append(res.wall_time)
        if vs_truth:
            c0 = time.thread_time()
            rt = simmod.execute(simmod.build(scn_t))
            cpu_t.append(time.thread_time() - c0)
            wall_t.append(rt.wall_time)
    out = {
        "scenario": str(path),
        "controller": scn.controller.name,
        "n_steps": n,
        "timestep": scn.sim.timestep,
        "control_period": scn.sim.control_period,
        "repeats": repeats,
        "status": res.status,
        "bare_python": _stats(bare_py, n),
        "bare_c": _stats(bare_c, n),
        "closed_loop": _stats(closed, n),
    }
    cl = out["closed_loop"]["us_per_step_median"]
    out["ratio_vs_bare_python"] = cl / out["bare_python"]["us_per_step_median"]
    out["ratio_vs_bare_c"] = cl / out["bare_c"]["us_per_step_median"]
    if vs_truth:
        rw = np.array(closed) / np.array(wall_t)
        rc = np.array(cpu) / np.array(cpu_t)
        out["observer_vs_truth"] = {
            "observer": nav.observer,
            "wall_observer": _stats(closed, n),
            "wall_truth": _stats(wall_t, n),
            "cpu_observer": _stats(cpu, n),
            "cpu_truth": _stats(cpu_t, n),
            "ratio_wall_median": float(np.median(closed) / np.median(wall_t)),
            "ratio_wall_pairs": [float(rw.min()), float(rw.max())],
            "ratio_cpu_median": float(np.median(cpu) / np.median(cpu_t)),
            "ratio_cpu_pairs": [float(rc.min()), float(rc.max())],
        }
    if profile_stages:
        st = stages(sim, res)
        parts = sum(v for k, v in st.items() if k in STAGES and v is not None)
        st["other"] = cl - parts
        out["stages_us"] = st
    if end_to_end:
        out["end_to_end"] = _end_to_end(path)
    if cold:
        out["end_to_end_cold"] = _end_to_end(path, cold=True)
    return out


def _end_to_end(path: Path, cold: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ)
        if cold:  # an empty cache folder: numba compiles every kernel
            env["UVDP_CACHE_DIR"] = f"{tmp}/cache"
        cmd = [
            sys.executable,
            "-m",
            "uvdp_mj.interfaces.cli",
            "run",
            str(path),
            "--out",
            f"{tmp}/run",
            "--no-plots",
            "--no-rerun",
            "--set",
            "output.compare={}",
        ]  # one run: no variants
        # Linux carries a process's peak RSS across fork and exec, so a child forked from this
        # (large) process would report at least our own peak. A small launcher process forks the
        # run and reports the run's own peak (kB) on its last line.
        # It also reports the run's CPU time (user + system, s): on a shared machine the wall
        # time of a compile measures the other jobs too.
        launcher = (
            "import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]).returncode; "
            "u = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "print(u.ru_utime + u.ru_stime); print(u.ru_maxrss); sys.exit(r)"
        )
        load = os.getloadavg()[0]
        t = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", launcher, *cmd], capture_output=True, text=True, env=env
        )
        wall = time.perf_counter() - t
        code = proc.returncode
        *_, cpu, peak_kb = proc.stdout.strip().splitlines()
        cpu, peak_kb = float(cpu), int(peak_kb)
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import uvdp_mj.simulation.sim"], check=True, env=env)
        imp = time.perf_counter() - t
        summary = Path(tmp) / "run" / "summary.json"
        s = json.loads(summary.read_text()) if summary.is_file() else {}
    jit, loop = s.get("jit_time"), s.get("wall_time")
    rest = wall - imp - jit - loop if jit is not None and loop is not None else None
    return {
        "wall_s": wall,
        "import_s": imp,
        "jit_s": jit,
        "loop_s": loop,
        "other_s": rest,
        "cpu_s": cpu,
        "load_1min": load,
        "peak_rss_mb": peak_kb / 1024.0,
        "exit_code": code,
    }


def format_bench(b: dict) -> str:
    """A short human-readable table."""
    lines = [
        f"scenario {b['scenario']}  controller {b['controller']}  {b['n_steps']} steps of "
        f"{b['timestep'] * 1e3:g} ms, control every {b['control_period'] * 1e3:g} ms, "
        f"{b['repeats']} repeats",
        f"{'':28s}{'µs/step (median)':>18s}{'min':>8s}{'max':>8s}{'steps/s':>12s}",
    ]
    for key, label in (("bare_c", "bare mj_step (C loop)"), ("bare_python", "bare mj_step (Python)"),
                       ("closed_loop", "closed loop (compiled)")):  # fmt: skip
        s = b[key]
        lines.append(
            f"{label:28s}{s['us_per_step_median']:18.2f}{s['us_per_step_min']:8.2f}"
            f"{s['us_per_step_max']:8.2f}{s['steps_per_second']:12,.0f}"
        )
    lines.append(
        f"ratio closed loop / bare: {b['ratio_vs_bare_python']:.2f}× (Python mj_step), "
        f"{b['ratio_vs_bare_c']:.2f}× (C mj_step)"
    )
    if "observer_vs_truth" in b:
        o = b["observer_vs_truth"]
        lines.append(
            f"{o['observer']} / truth observer, same loop: {o['ratio_cpu_median']:.2f}× CPU time "
            f"(pairs {o['ratio_cpu_pairs'][0]:.2f}–{o['ratio_cpu_pairs'][1]:.2f}), "
            f"{o['ratio_wall_median']:.2f}× wall (pairs {o['ratio_wall_pairs'][0]:.2f}–"
            f"{o['ratio_wall_pairs'][1]:.2f}); truth {o['cpu_truth']['us_per_step_median']:.2f} "
            f"µs/step CPU"
        )
    if "stages_us" in b:
        st = b["stages_us"]
        parts = ", ".join(f"{k} {st[k]:.2f}" for k in (*STAGES, "other") if st.get(k) is not None)
        lines.append(
            f"closed-loop step by stage (µs, state at t = {st['stage_time']:g} s): {parts}; "
            f"{100 * st['allocation_saturated_share']:.0f} % of allocations hit a limit"
        )
    for key, label in (("end_to_end", "cached JIT"), ("end_to_end_cold", "empty JIT cache")):
        if key not in b:
            continue
        e = b[key]
        parts = f"import {e['import_s']:.2f} s"
        if e["jit_s"] is not None:
            parts += (
                f", JIT {e['jit_s']:.2f} s, loop {e['loop_s']:.2f} s, "
                f"model + outputs {e['other_s']:.2f} s"
            )
        cpu = f", {e['cpu_s']:.2f} s CPU (load {e['load_1min']:.1f})" if "cpu_s" in e else ""
        lines.append(
            f"end to end `uvdp run`, {label} (no figures/recording): {e['wall_s']:.2f} s wall{cpu} "
            f"({parts}), peak RSS {e['peak_rss_mb']:.0f} MB, exit {e['exit_code']}"
        )
    return "\n".join(lines)
