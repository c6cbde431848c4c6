"""Throughput of the vectorised environment (uvdp_mj.vector) against N separate processes.

    .venv/bin/python tools/vector_bench.py                      # N = 1 2 4 8, threads 1 2
    .venv/bin/python tools/vector_bench.py --n 1 4 --steps 100 --json out.json

For each N it times, on the same scenario (default: the calm station-keeping suite scenario, RexROV,
1 ms physics step, 0.1 s per action = 100 physics steps):

* ``vector``: one ``StationKeepingVectorEnv(num_envs=N, threads=T)`` in this process (the
  compiled loop; T threads over the nogil chunk);
* ``async single``: ``gymnasium.vector.AsyncVectorEnv`` of N ``StationKeepingEnv`` (N worker
  processes, each the Python split-step loop of the dm_control-style env);
* ``async vector(1)``: ``AsyncVectorEnv`` of N one-environment ``StationKeepingVectorEnv`` (N
  worker processes, each the compiled loop);

and once ``bare mj_step``: ``mujoco.mj_step(model, data, nstep)`` on the same model in this process
(MuJoCo's rigid body alone: no hydrodynamics, thrusters, allocation, nor environment) as the unit of
the ratios. Each measurement is the median of ``--repeats`` timed runs of ``--steps`` vector steps
(after a warm-up); env-steps/s = N·steps/time (actions per second), physics steps/s = that ×
steps per action. Beside the wall-clock rates, the same per CPU second: the CPU time of this
process (all threads) plus, for the AsyncVectorEnv rows, that of its workers (read from each worker
through ``call("cpu")``) — on a shared machine the wall-clock rate says what you got under its load,
the CPU rate what the work costs. The load average (1 min) is read before and after each measurement: the machine
may be shared. ``cpu/wall`` > 1 on an in-process row means its threads ran at once (the chunks
overlapped: the GIL was released).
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

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import gymnasium as gym  # noqa: E402
import mujoco  # noqa: E402

import uvdp_mj.gym as ugym  # noqa: E402
from uvdp_mj.vector import StationKeepingVectorEnv  # noqa: E402


class OneOfVector(gym.Env):
    """A one-environment StationKeepingVectorEnv as a gym.Env (for AsyncVectorEnv workers)."""

    def __init__(self, scenario=None, **kwargs):
        self.v = StationKeepingVectorEnv(
            scenario, 1, threads=1, autoreset_mode="disabled", **kwargs
        )
        self.action_space = self.v.single_action_space
        self.observation_space = self.v.single_observation_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, info = self.v.reset(seed=seed)
        return {k: o[0] for k, o in obs.items()}, {}

    def step(self, action):
        obs, r, term, trunc, _ = self.v.step(np.asarray(action)[None])
        return {k: o[0] for k, o in obs.items()}, float(r[0]), bool(term[0]), bool(trunc[0]), {}

    def close(self):
        self.v.close()


class CpuMeter(gym.Wrapper):
    """``cpu()``: the CPU time of the worker process (AsyncVectorEnv.call("cpu"))."""

    def cpu(self) -> float:
        return time.process_time()


def _make_single(scenario):
    return lambda: CpuMeter(ugym.StationKeepingEnv(scenario))


def _make_one_of_vector(scenario):
    return lambda: CpuMeter(OneOfVector(scenario))


def _cpu(env) -> float:
    """CPU time (s) of this process (all its threads) and of an AsyncVectorEnv's workers."""
    c = time.process_time()
    if isinstance(env, gym.vector.AsyncVectorEnv):
        c += sum(env.call("cpu"))
    return c


def _time(env, steps: int, repeats: int, rng) -> tuple[float, float, list[float]]:
    """Median wall time (s) of ``steps`` vector steps, the median CPU time spent on them (this
    process and the workers, ``_cpu``), and the load averages seen."""
    env.reset(seed=0)
    shape = env.action_space.shape
    for _ in range(5):  # warm-up (first calls, page faults, worker start)
        env.step(rng.uniform(-0.2, 0.2, shape))
    times, cpus, loads = [], [], [os.getloadavg()[0]]
    for _ in range(repeats):
        actions = rng.uniform(-0.2, 0.2, (steps, *shape))
        c0 = _cpu(env)
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        times.append(time.perf_counter() - t0)
        cpus.append(_cpu(env) - c0)
        loads.append(os.getloadavg()[0])
    return statistics.median(times), statistics.median(cpus), loads


def bare_mj_step(scenario, nstep: int, repeats: int) -> tuple[float, float]:
    """Physics steps per wall second and per CPU second of bare ``mj_step`` on the environment's
    model (MuJoCo's own C loop, ``nstep``; this process)."""
    v = StationKeepingVectorEnv(scenario, 1, threads=1)
    model = v.units[0].model
    data = mujoco.MjData(model)
    data.qpos[:] = v.units[0].data.qpos
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=1000)
    times, cpus = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        mujoco.mj_step(model, data, nstep=nstep)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    v.close()
    return nstep / statistics.median(times), nstep / statistics.median(cpus)


def compiled_loop_only(scenario, steps: int, repeats: int) -> tuple[float, float]:
    """Physics steps per wall and per CPU second of one environment's compiled chunks alone (no
    Gymnasium step around them)."""
    v = StationKeepingVectorEnv(scenario, 1, threads=1)
    u = v.units[0]
    steps = min(steps, v.episode_steps)  # beyond the episode's end a chunk does nothing
    times, cpus = [], []
    for _ in range(repeats):
        u.reset(0)
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            u.advance()
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    v.close()
    n = steps * u.repeat
    return n / statistics.median(times), n / statistics.median(cpus)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ugym.DEFAULT_SCENARIO))
    ap.add_argument("--n", type=int, nargs="+", default=[1, 2, 4, 8])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=100, help="timed vector steps per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-async", action="store_true", help="skip the N-process measurements")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    scn = args.scenario

    rows = []
    t_start = time.time()
    load0 = os.getloadavg()
    bare, bare_cpu = bare_mj_step(scn, 200_000, args.repeats)
    loop1, loop1_cpu = compiled_loop_only(scn, 5 * args.steps, args.repeats)
    spa = StationKeepingVectorEnv(scn, 1, threads=1).steps_per_action
    print(f"bare mj_step: {bare:.0f} steps/s wall, {bare_cpu:.0f} per CPU-s; one compiled loop "
          f"alone: {loop1:.0f} wall, {loop1_cpu:.0f} per CPU-s (×{loop1_cpu / bare_cpu:.3f})",
          flush=True)  # fmt: skip

    def add(mode, n, threads, wall, cpu, loads):
        eps = n * args.steps / wall
        eps_cpu = n * args.steps / cpu
        rows.append({
            "mode": mode, "N": n, "threads": threads, "env_steps_per_s": eps,
            "physics_steps_per_s": eps * spa, "ratio_to_mj_step": eps * spa / bare,
            "env_steps_per_cpu_s": eps_cpu, "cpu_ratio_to_mj_step": eps_cpu * spa / bare_cpu,
            "cpu_per_wall": cpu / wall, "load_min": min(loads), "load_max": max(loads),
        })  # fmt: skip
        r = rows[-1]
        print(f"{mode:15s} N={n:<2d} T={threads!s:>2s} {eps:6.0f} env-steps/s "
              f"{r['physics_steps_per_s']:7.0f} steps/s ×{r['ratio_to_mj_step']:.3f} | "
              f"{eps_cpu:6.0f} per CPU-s ×{r['cpu_ratio_to_mj_step']:.3f} | cpu/wall "
              f"{cpu / wall:.2f} load {r['load_min']:.1f}–{r['load_max']:.1f}",
              flush=True)  # fmt: skip

    for n in args.n:
        for t in args.threads:
            if t > n:
                continue
            env = StationKeepingVectorEnv(scn, n, threads=t)
            add("vector", n, str(t), *_time(env, args.steps, args.repeats, rng))
            env.close()
        if args.no_async:
            continue
        for mode, factory in (("async single", _make_single),
                              ("async vector(1)", _make_one_of_vector)):  # fmt: skip
            env = gym.vector.AsyncVectorEnv([factory(scn) for _ in range(n)])
            add(mode, n, "-", *_time(env, args.steps, args.repeats, rng))
            env.close()
    out = {
        "machine": {
            "cpu": _cpu_name(), "cpus": os.cpu_count(),
            "affinity": len(os.sched_getaffinity(0)), "python": platform.python_version(),
            "mujoco": mujoco.__version__, "gymnasium": gym.__version__,
        },
        "scenario": scn, "steps": args.steps, "repeats": args.repeats,
        "steps_per_action": spa, "bare_mj_step_per_s": bare, "bare_mj_step_per_cpu_s": bare_cpu,
        "compiled_loop_per_s": loop1, "compiled_loop_per_cpu_s": loop1_cpu,
        "load_start": load0, "load_end": os.getloadavg(), "wall_s": time.time() - t_start,
        "rows": rows,
    }  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    print()
    print(markdown(out))
    return 0


def markdown(out: dict) -> str:
    """The rows as the table of docs/VECTOR.md."""
    lines = [
        "| N | mode | threads | env-steps/s | physics steps/s | ÷ bare mj_step | env-steps per "
        "CPU-s | ÷ mj_step per CPU-s | CPU/wall | load (1 min) |",
        "|---:|---|:---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in out["rows"]:
        lines.append(
            f"| {r['N']} | {r['mode']} | {r['threads']} | {r['env_steps_per_s']:.0f} | "
            f"{r['physics_steps_per_s']:.0f} | {r['ratio_to_mj_step']:.2f} | "
            f"{r['env_steps_per_cpu_s']:.0f} | {r['cpu_ratio_to_mj_step']:.2f} | "
            f"{r['cpu_per_wall']:.2f} | {r['load_min']:.1f}–{r['load_max']:.1f} |"
        )
    return "\n".join(lines)


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == "__main__":
    raise SystemExit(main())
