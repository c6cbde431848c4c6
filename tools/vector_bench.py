"""Throughput of the vectorised environment (uvdp_mj.envs.vector) against N separate processes.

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

and ``bare mj_step``: ``mujoco.mj_step(model, data, nstep)`` on the same model in this process
(MuJoCo's rigid body alone: no hydrodynamics, thrusters, allocation, nor environment) as the unit of
the ratios, and one environment's compiled chunks alone (no Gymnasium step around them).

Every configuration is built first (all the worker processes started and warmed up), then timed
round-robin, ``--repeats`` rounds of ``--steps`` vector steps each: a change of the machine's load
during the measurement falls on every configuration alike. Reported: the median over the rounds
(and the slowest and fastest round); env-steps/s = N·steps/time (actions per second), physics
steps/s = that × steps per action; the ratio to bare ``mj_step`` is taken per round (against that
round's ``mj_step``). Beside the wall-clock rates, the same per CPU second: the CPU time of this
process (all threads) plus, for the AsyncVectorEnv rows, that of its workers (read from each worker
through ``call("cpu")``) — on a shared machine the wall-clock rate says what you got under its load,
the CPU rate what the work costs. ``cpu/wall`` > 1 on an in-process row means its threads ran at
once. The load average (1 min) is read after each round. Before all that, ``gil_check`` shows that
the compiled chunk releases the GIL.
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

import uvdp_mj.envs.gym as ugym  # noqa: E402
from uvdp_mj.envs.vector import StationKeepingVectorEnv  # noqa: E402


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


def _timed(env, steps: int, rng) -> tuple[float, float]:
    """(wall, CPU) seconds of ``steps`` vector steps; CPU: this process's and the workers' (``_cpu``)."""
    actions = rng.uniform(-0.2, 0.2, (steps, *env.action_space.shape))
    c0 = _cpu(env)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    wall = time.perf_counter() - t0
    return wall, _cpu(env) - c0


def bare_mj_step(model, data, nstep: int) -> tuple[float, float]:
    """(wall, CPU) seconds of bare ``mj_step(model, data, nstep)`` (MuJoCo's own C loop)."""
    c0, t0 = time.process_time(), time.perf_counter()
    mujoco.mj_step(model, data, nstep=nstep)
    return time.perf_counter() - t0, time.process_time() - c0


def compiled_loop_only(u, actions: int) -> tuple[float, float]:
    """(wall, CPU) seconds of ``actions`` compiled chunks of one environment (``_Unit``) alone,
    with no Gymnasium step around them, from a reset."""
    u.reset(0)
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(actions):
        u.advance()
    return time.perf_counter() - t0, time.process_time() - c0


def gil_check(scenario) -> dict:
    """Does the compiled chunk release the GIL? One whole episode's chunk (60 000 physics steps)
    runs in a worker thread while this thread keeps taking timestamps: with the GIL held for the
    chunk, none would fall inside it. Returns the chunk's duration and the main-thread iterations
    (and the share of the chunk's time they cover) while it ran."""
    import threading

    from uvdp_mj.simulation import loop as L

    v = StationKeepingVectorEnv(scenario, 1, threads=1)
    u = v.units[0]
    u.reset(0)
    span = {}

    def work():
        span["t0"] = time.perf_counter()
        L.run_compiled(u.model, u.data, u.loop, u.n_steps)
        span["t1"] = time.perf_counter()

    stamps = []
    th = threading.Thread(target=work)
    th.start()
    while th.is_alive():
        stamps.append(time.perf_counter())
    th.join()
    v.close()
    t = np.array(stamps)
    inside = t[(t > span["t0"]) & (t < span["t1"])]
    covered = float(np.diff(inside).clip(max=1e-3).sum()) if inside.size > 1 else 0.0
    dt = span["t1"] - span["t0"]
    return {"chunk_s": dt, "main_iterations_inside": int(inside.size),
            "main_share_inside": covered / dt}  # fmt: skip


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

    t_start = time.time()
    load0 = os.getloadavg()
    gil = gil_check(scn)
    print(f"GIL: while a {gil['chunk_s']:.2f} s chunk ran in a worker thread, this thread ran "
          f"{gil['main_iterations_inside']} iterations ({100 * gil['main_share_inside']:.0f} % "
          "of the chunk's time; 0 if the chunk held the GIL)", flush=True)  # fmt: skip
    # every configuration is built first, then timed round-robin: a change of the machine's load
    # during the measurement falls on every configuration alike
    ref = StationKeepingVectorEnv(scn, 1, threads=1)
    spa = ref.steps_per_action
    u_ref = ref.units[0]
    mj_data = mujoco.MjData(u_ref.model)
    mj_data.qpos[:] = u_ref.data.qpos
    mujoco.mj_forward(u_ref.model, mj_data)
    configs = []
    for n in args.n:
        for t in args.threads:
            if t <= n:
                configs.append(("vector", n, str(t), StationKeepingVectorEnv(scn, n, threads=t)))
        if not args.no_async:
            for mode, factory in (("async single", _make_single),
                                  ("async vector(1)", _make_one_of_vector)):  # fmt: skip
                env = gym.vector.AsyncVectorEnv([factory(scn) for _ in range(n)])
                configs.append((mode, n, "-", env))
    for *_, env in configs:  # warm-up (first calls, page faults, workers started)
        env.reset(seed=0)
        _timed(env, 5, rng)
    nstep = args.steps * spa
    samples = {i: [] for i in range(len(configs))}
    bare, loop1, loads = [], [], [os.getloadavg()[0]]
    for r in range(args.repeats):
        bare.append(bare_mj_step(u_ref.model, mj_data, nstep))
        loop1.append(compiled_loop_only(u_ref, min(args.steps, ref.episode_steps)))
        for i, (*_, env) in enumerate(configs):
            samples[i].append(_timed(env, args.steps, rng))
        loads.append(os.getloadavg()[0])
        print(f"round {r + 1}/{args.repeats} done, load {loads[-1]:.1f}", flush=True)
    for *_, env in configs:
        env.close()
    ref.close()
    med = statistics.median
    bare_wall = med(nstep / w for w, _ in bare)
    bare_cpu = med(nstep / c for _, c in bare)
    loop_wall = med(args.steps * spa / w for w, _ in loop1)
    loop_cpu = med(args.steps * spa / c for _, c in loop1)
    print(
        f"bare mj_step: {bare_wall:.0f} steps/s wall, {bare_cpu:.0f} per CPU-s; one compiled "
        f"loop alone: {loop_wall:.0f} wall, {loop_cpu:.0f} per CPU-s (×{loop_cpu / bare_cpu:.3f})"
    )
    rows = []
    for i, (mode, n, t, _) in enumerate(configs):
        walls = [w for w, _ in samples[i]]
        cpus = [c for _, c in samples[i]]
        eps = n * args.steps / med(walls)
        eps_cpu = n * args.steps / med(cpus)
        rows.append({
            "mode": mode, "N": n, "threads": t, "env_steps_per_s": eps,
            "env_steps_per_s_range": [n * args.steps / max(walls), n * args.steps / min(walls)],
            "physics_steps_per_s": eps * spa,
            # per round against that round's bare mj_step, then the median
            "ratio_to_mj_step": med(n * args.steps * spa / w / (nstep / bw)
                                    for w, (bw, _) in zip(walls, bare, strict=True)),
            "env_steps_per_cpu_s": eps_cpu,
            "cpu_ratio_to_mj_step": med(n * args.steps * spa / c / (nstep / bc)
                                        for c, (_, bc) in zip(cpus, bare, strict=True)),
            "cpu_per_wall": med(c / w for w, c in samples[i]),
        })  # fmt: skip
        x = rows[-1]
        print(f"{mode:15s} N={n:<2d} T={t:>2s} {eps:6.0f} env-steps/s "
              f"{x['physics_steps_per_s']:7.0f} steps/s ×{x['ratio_to_mj_step']:.3f} | "
              f"{eps_cpu:6.0f} per CPU-s ×{x['cpu_ratio_to_mj_step']:.3f} | cpu/wall "
              f"{x['cpu_per_wall']:.2f}", flush=True)  # fmt: skip
    out = {
        "machine": {
            "cpu": _cpu_name(), "cpus": os.cpu_count(),
            "affinity": len(os.sched_getaffinity(0)), "python": platform.python_version(),
            "mujoco": mujoco.__version__, "gymnasium": gym.__version__,
        },
        "scenario": scn, "steps": args.steps, "repeats": args.repeats,
        "steps_per_action": spa, "bare_mj_step_per_s": bare_wall,
        "bare_mj_step_per_cpu_s": bare_cpu, "compiled_loop_per_s": loop_wall,
        "compiled_loop_per_cpu_s": loop_cpu, "gil_check": gil, "load_start": load0,
        "loads": loads, "load_end": os.getloadavg(), "wall_s": time.time() - t_start,
        "rows": rows,
    }  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    print()
    print(markdown(out))
    return 0


def markdown(out: dict) -> str:
    """The rows as the table of docs/VECTOR.md (env-steps/s: the median, [slowest, fastest])."""
    lines = [
        "| N | mode | threads | env-steps/s [range] | physics steps/s | ÷ bare mj_step | "
        "env-steps per CPU-s | ÷ mj_step per CPU-s | CPU/wall |",
        "|---:|---|:---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in out["rows"]:
        lo, hi = r["env_steps_per_s_range"]
        lines.append(
            f"| {r['N']} | {r['mode']} | {r['threads']} | {r['env_steps_per_s']:.0f} "
            f"[{lo:.0f}, {hi:.0f}] | {r['physics_steps_per_s']:.0f} | "
            f"{r['ratio_to_mj_step']:.2f} | {r['env_steps_per_cpu_s']:.0f} | "
            f"{r['cpu_ratio_to_mj_step']:.2f} | {r['cpu_per_wall']:.2f} |"
        )
    loads = out["loads"]
    lines.append("")
    lines.append(
        f"Load average (1 min) during the rounds: {min(loads):.1f}–{max(loads):.1f}; bare mj_step "
        f"{out['bare_mj_step_per_s']:.0f} steps/s wall, {out['bare_mj_step_per_cpu_s']:.0f} per "
        f"CPU-s; one compiled loop alone {out['compiled_loop_per_cpu_s']:.0f} per CPU-s."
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
