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
steps per action. The load average (1 min) is read before and after each measurement: the machine
may be shared, and the numbers are only as good as it was idle.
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


def _make_single(scenario):
    return lambda: ugym.StationKeepingEnv(scenario)


def _make_one_of_vector(scenario):
    return lambda: OneOfVector(scenario)


def _time(env, n: int, steps: int, repeats: int, rng) -> tuple[float, list[float]]:
    """Median wall time (s) of ``steps`` vector steps, and the load averages seen."""
    env.reset(seed=0)
    shape = env.action_space.shape
    for _ in range(5):  # warm-up (first calls, page faults, worker start)
        env.step(rng.uniform(-0.2, 0.2, shape))
    times, loads = [], [os.getloadavg()[0]]
    for _ in range(repeats):
        actions = rng.uniform(-0.2, 0.2, (steps, *shape))
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        times.append(time.perf_counter() - t0)
        loads.append(os.getloadavg()[0])
    return statistics.median(times), loads


def bare_mj_step(scenario, nstep: int, repeats: int) -> float:
    """Physics steps/s of bare ``mj_step`` on the environment's model (C loop, this process)."""
    v = StationKeepingVectorEnv(scenario, 1, threads=1)
    model = v.units[0].model
    data = mujoco.MjData(model)
    data.qpos[:] = v.units[0].data.qpos
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=1000)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep=nstep)
        times.append(time.perf_counter() - t0)
    v.close()
    return nstep / statistics.median(times)


def compiled_loop_only(scenario, steps: int, repeats: int) -> float:
    """Physics steps/s of one environment's compiled chunks alone (no Gymnasium step around)."""
    v = StationKeepingVectorEnv(scenario, 1, threads=1)
    u = v.units[0]
    times = []
    for _ in range(repeats):
        u.reset(0)
        t0 = time.perf_counter()
        for _ in range(steps):
            u.advance()
        times.append(time.perf_counter() - t0)
    v.close()
    return steps * u.repeat / statistics.median(times)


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
    bare = bare_mj_step(scn, 200_000, args.repeats)
    loop1 = compiled_loop_only(scn, 2 * args.steps, args.repeats)
    spa = StationKeepingVectorEnv(scn, 1, threads=1).steps_per_action

    def add(mode, n, threads, wall, loads):
        eps = n * args.steps / wall
        rows.append({
            "mode": mode, "N": n, "threads": threads, "env_steps_per_s": eps,
            "physics_steps_per_s": eps * spa, "ratio_to_mj_step": eps * spa / bare,
            "load_min": min(loads), "load_max": max(loads),
        })  # fmt: skip
        r = rows[-1]
        print(f"{mode:18s} N={n:<2d} T={threads!s:>2s}  {eps:8.0f} env-steps/s  "
              f"{r['physics_steps_per_s']:9.0f} steps/s  ×{r['ratio_to_mj_step']:.3f} mj_step  "
              f"load {r['load_min']:.1f}–{r['load_max']:.1f}", flush=True)  # fmt: skip

    print(f"bare mj_step: {bare:.0f} steps/s; one compiled loop alone: {loop1:.0f} steps/s "
          f"(×{loop1 / bare:.3f})", flush=True)  # fmt: skip
    for n in args.n:
        for t in args.threads:
            if t > n:
                continue
            env = StationKeepingVectorEnv(scn, n, threads=t)
            wall, loads = _time(env, n, args.steps, args.repeats, rng)
            env.close()
            add("vector", n, str(t), wall, loads)
        if args.no_async:
            continue
        for mode, factory in (
            ("async single", _make_single),
            ("async vector(1)", _make_one_of_vector),
        ):
            env = gym.vector.AsyncVectorEnv([factory(scn) for _ in range(n)])
            wall, loads = _time(env, n, args.steps, args.repeats, rng)
            env.close()
            add(mode, n, "-", wall, loads)
    out = {
        "machine": {
            "cpu": _cpu_name(), "cpus": os.cpu_count(),
            "affinity": len(os.sched_getaffinity(0)), "python": platform.python_version(),
            "mujoco": mujoco.__version__, "gymnasium": gym.__version__,
        },
        "scenario": scn, "steps": args.steps, "repeats": args.repeats,
        "steps_per_action": spa, "bare_mj_step_per_s": bare, "compiled_loop_per_s": loop1,
        "wall_s": time.time() - t_start, "rows": rows,
    }  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    return 0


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
