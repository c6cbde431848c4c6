"""``uvdp`` — the command line (DESIGN.md §6).

::

    uvdp run SCENARIO [--out DIR] [--set KEY=VALUE ...] [--[no-]rerun] [--[no-]plots]
    uvdp compare SCENARIO --controllers drfnn,pid,smc [--out DIR] [--set KEY=VALUE ...]
    uvdp sweep SWEEP.toml [--workers N] [--scheduler ADDRESS] [--out DIR] [--set samples=20]
    uvdp suite [DIR] --controllers a,b:preset [--scenarios a,b] [--split train|test] [--out DIR]
               [--workers N | --scheduler ADDRESS] [--no-cache]
    uvdp tune SCENARIO|DIR --controller NAME [--preset P] --trials N --seed S --out DIR
    uvdp model MODEL.xml [--json]
    uvdp bench [SCENARIO] [--json] [--repeats N] [--cold]
    uvdp list
    uvdp keys [PREFIX]

Exit codes: 0 success; 1 the run finished but diverged or failed an expectation; 2 bad input (one
line ``uvdp: error: <file>: <key>: <message>`` on stderr, no traceback); 130 interrupted (Ctrl-C;
no half-written run directory is left behind).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import warnings
from pathlib import Path
from typing import Any

from uvdp_mj.core.errors import UvdpInputError

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141
from uvdp_mj.core.data import scenarios_dir as _scenarios_dir  # noqa: E402

SCENARIO_DIR = _scenarios_dir()
#: the progress bar appears only once a run has taken this long (wall seconds)
PROGRESS_DELAY = 2.0


class _Parser(argparse.ArgumentParser):
    """argparse with bad usage reported as exit 2 in the one-line format."""

    def error(self, message: str):
        raise UvdpInputError(f"{message} (see {self.prog} --help)")


def _with_file(exc: UvdpInputError, path: str | Path | None) -> str:
    msg = str(exc)
    if path is not None and not msg.startswith(str(path)):
        msg = f"{path}: {msg}"
    return msg


# -- run ------------------------------------------------------------------------------------------
def _progress(scn):
    """A tqdm progress callback when stderr is a terminal, else (None, None); the bar shows up
    only when the run lasts longer than PROGRESS_DELAY."""
    if not sys.stderr.isatty():
        return None, None
    from tqdm import tqdm

    bar = tqdm(
        total=round(scn.scenario.duration, 6),
        unit="sim s",
        desc=scn.scenario.name,
        delay=PROGRESS_DELAY,
        leave=False,
        file=sys.stderr,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} sim s "
        "[{elapsed}<{remaining}]",
    )

    def cb(fraction: float) -> None:
        bar.update(min(bar.total, float(fraction) * bar.total) - bar.n)

    return cb, bar


#: with stderr not a terminal, sweep/suite/tune say how far they are at most this many times
PLAIN_PROGRESS_LINES = 10


class _Progress:
    """Progress of ``total`` items (sweep samples, suite cells, tune trials): a tqdm bar on a
    terminal's stderr; otherwise no bar, only a plain line ``DESC: k/total UNITs`` every
    ``ceil(total / PLAIN_PROGRESS_LINES)`` items and at the end (a log stays short)."""

    def __init__(self, total: int, unit: str, desc: str):
        self.total, self.unit, self.desc = int(total), unit, desc
        self.n = 0
        self.every = max(1, -(-self.total // PLAIN_PROGRESS_LINES))
        self.bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr)

    def update(self, k: int = 1, note: str = "") -> None:
        before, self.n = self.n, self.n + k
        if self.bar is not None:
            self.bar.update(k)
            if note:
                self.bar.set_postfix_str(note)
            return
        if k and (self.n >= self.total or self.n // self.every > before // self.every):
            tail = f" ({note})" if note else ""
            print(f"{self.desc}: {self.n}/{self.total} {self.unit}s{tail}", file=sys.stderr,
                  flush=True)  # fmt: skip

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _build(scn, source, record: str = "memory") -> Any:
    """sim.build, its input errors naming the scenario file (nothing has been written yet)."""
    from uvdp_mj.simulation import sim

    try:
        return sim.build(scn, record=record)
    except UvdpInputError as exc:
        raise UvdpInputError(_with_file(exc, source)) from None


def _simulate(scn, source, prepared=None, *, sink=None, max_rows=None) -> Any:
    """Build (unless ``prepared``) and run one scenario, with a progress bar on a terminal.

    sink: the streamed run's sink (``sim.execute``); max_rows: keep at most that many rows in
    memory (``sim.execute_strided``), for a ``record="stream"`` build."""
    from uvdp_mj.simulation import loop, sim

    prepared = prepared if prepared is not None else _build(scn, source)
    if not loop.compiled_loop_cached(prepared.loop):
        print(
            "uvdp: compiling the closed loop for this run's features (first run after installing "
            "or changing a source: ≈ 25 s of CPU time, ≈ 60 s with [navigation] and a tether; "
            "cached afterwards) …",
            file=sys.stderr,
            flush=True,
        )
    cb, bar = _progress(scn)
    try:
        if max_rows is not None:
            return sim.execute_strided(prepared, max_rows, progress=cb)
        return sim.execute(prepared, progress=cb, sink=sink)
    except UvdpInputError as exc:
        raise UvdpInputError(_with_file(exc, source)) from None
    finally:
        if bar is not None:
            bar.close()


def _note_replacing(out: Path, marker: str) -> None:
    if (out / marker).exists():
        print(
            f"uvdp: {out}: an earlier output is there; it is replaced when this run completes",
            file=sys.stderr,
        )


def _run_paths(out: Path, summary: dict) -> list[str]:
    files = summary.get("files", {})
    lines = [f"summary:   {out / files.get('summary', 'summary.json')}"]
    lines.append(
        f"series:    {out / files.get('timeseries', 'timeseries.parquet')}   "
        "(read with: uvdp_mj.load_timeseries(run_dir))"
    )
    if "recording" in files:
        lines.append(
            f"recording: {out / files['recording']}   (open with: rerun {out / files['recording']})"
        )
    if "figures" in files:
        lines.append(f"figures:   {out / 'figures'}/ ({len(files['figures'])} PNG)")
    return lines


def _output_flag(args, name: str, default: bool) -> bool:
    """``--rerun``/``--no-rerun`` (``--plots``/``--no-plots``) over the file's ``output.<name>``;
    a caller's namespace with only ``no_<name>`` (``uvdp sweep --sample``) can only turn it off."""
    given = getattr(args, name, None)
    if given is not None:
        return bool(given)
    return default and not getattr(args, f"no_{name}", False)


def cmd_run(args) -> int:
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.interfaces.output import check_replaceable, read_summary, stream_run
    from uvdp_mj.simulation.metrics import bounds_warnings, format_table, health_warnings
    from uvdp_mj.simulation.store import MAX_VIEW_ROWS

    scn = load_scenario(args.scenario, overrides=args.set)
    rerun = _output_flag(args, "rerun", scn.output.rerun)
    plots = _output_flag(args, "plots", scn.output.plots)
    if plots:
        from uvdp_mj.interfaces.figures import require_matplotlib

        require_matplotlib()
    out = Path(args.out) if args.out else Path("runs") / scn.scenario.name
    check_replaceable(out, "summary.json")  # before any work
    from uvdp_mj.simulation.output_size import check_output_fits

    check_output_fits(scn, out, args.scenario)  # the record fits the cap and the disk
    _note_replacing(out, "summary.json")
    # every simulation is built before any runs: a build-time input error leaves nothing behind.
    # The run streams its rows to timeseries.parquet (memory flat in the duration); the variants
    # keep at most MAX_VIEW_ROWS rows each, for the figures.
    prepared = _build(scn, args.scenario, record="stream")
    _note_output_size(scn, prepared)
    others = {}
    for label, extra in scn.output.compare.items():
        ovs = list(args.set or []) + list(extra) + ["output.compare={}"]
        v = load_scenario(args.scenario, overrides=ovs)
        others[label] = (v, _build(v, args.scenario, record="stream"))

    def variants():
        return {
            label: _simulate(v, args.scenario, b, max_rows=MAX_VIEW_ROWS)
            for label, (v, b) in others.items()
        } or None

    out, _ = stream_run(
        prepared, scn, out, lambda s, sink: _simulate(scn, args.scenario, s, sink=sink),
        rerun=rerun, plots=plots, compare=variants,
    )  # fmt: skip
    del prepared
    summary = read_summary(out)
    print(
        f"{scn.scenario.name} — controller {scn.controller.name}, "
        f"{scn.scenario.duration:g} s at {scn.sim.timestep * 1e3:g} ms"
    )
    print(format_table(summary))
    for w in health_warnings(summary.get("health") or {}):
        print(f"uvdp: warning: {w}", file=sys.stderr)
    for w in bounds_warnings(summary.get("bounds")):
        print(f"uvdp: warning: {w}", file=sys.stderr)
    for label, v in summary.get("variants", {}).items():
        ratio = ", ".join("—" if r is None else f"{r:.2f}" for r in v["iae_ratio_vs_main"])
        print(f"{label}: status {v['status']}, IAE ratio vs this run per DOF [{ratio}]")
    print("\n".join(_run_paths(out, summary)))
    return EXIT_OK if summary["passed"] else EXIT_FAILED


def _note_output_size(scn, prepared) -> None:
    """A long run says what it will write before it starts: the built record's own columns
    (controller internals included), float64, before compression."""
    from uvdp_mj.config.limits import record_rows

    rows = record_rows(prepared.n_steps, prepared.rec_every)
    size = rows * prepared.layout["internals"].stop * 8
    if size > 100e6:
        print(
            f"uvdp: {scn.scenario.duration:g} s recorded every {prepared.rec_every} steps: "
            f"timeseries.parquet {rows:,} rows, {size / 1e9:.2g} GB as float64 (≈ 45 % less on "
            "disk), streamed while the run goes",
            file=sys.stderr,
        )


# -- compare --------------------------------------------------------------------------------------
def _compare_row(name: str, s: dict, preset: str | None = None) -> dict:
    """One compare row (compare.json): its own verdict (``status``, ``passed``: the scenario's
    [expect], held to every row), the steady state (watch circle, heading band), the final
    error of the last sample, the IAE (the attitude's over the actuated DOFs), thrust and health."""
    import math

    fe = s["final_pose_error"]
    ss = s.get("steady_state") or {}
    passive = set(ss.get("passive_dofs") or [])

    def norm(v):
        if any(x is None for x in v):
            return None
        return math.sqrt(sum(x * x for x in v))

    def total(v):
        return None if any(x is None for x in v) else sum(v)

    att = [
        v for v, n in zip(s["iae"][3:], ("roll", "pitch", "yaw"), strict=True) if n not in passive
    ]
    return {
        "controller": name,
        "preset": preset,
        "status": s["status"],
        "passed": s["passed"],
        "failed": [e["name"] for e in s.get("expectations", [])
                   if not e["passed"] and not e.get("passive")],  # fmt: skip
        "holds_station": s.get("holds_station"),
        "steady_state": ss or None,
        "final_position_error": norm(fe[:3]),
        "final_attitude_error": norm([v for v, n in zip(fe[3:], ("roll", "pitch", "yaw"),
                                                        strict=True) if n not in passive]),
        "z_settle_time": s["z_settle_time"]["max"],
        "iae_position": total(s["iae"][:3]),
        "iae_attitude": total(att),
        "max_abs_thrust": s.get("max_abs_thrust"),
        "thrust_energy": s.get("thrust_energy"),
        "thrust_tv": s.get("thrust_tv"),
        "steps_per_second": s.get("steps_per_second"),
        "health": _health_brief(s.get("health")),
        "faults": s.get("faults"),
    }  # fmt: skip


def _health_brief(h: dict | None) -> dict | None:
    """The four fixed health keys of a summary (DESIGN.md §9), for a compare row, and the DOFs
    outside the tolerance."""
    if not h:
        return None
    keys = ("chatter", "chatter_index", "saturation_share", "within_tolerance",
            "outside_tolerance")  # fmt: skip
    return {k: h.get(k) for k in keys}


def _health_cells(h: dict | None) -> tuple[str, str, str]:
    """(chatter index [+ ' !'], saturation %, within tolerance yes/NO) for a table row."""
    if not h:
        return "—", "—", "—"
    idx = h.get("chatter_index")
    chat = "—" if idx is None else f"{idx:.3g}" + (" !" if h.get("chatter") else "")
    s = h.get("saturation_share")
    sat = "—" if s is None else f"{100 * s:.1f}"
    if h.get("within_tolerance"):
        return chat, sat, "yes"
    out = [t.split()[0] for t in h.get("outside_tolerance") or []]
    return chat, sat, "NO" + (f" ({','.join(out)})" if out else "")


def compare_ranks(rows: list[dict]) -> list[int | None]:
    """Each row's rank (1 = best): on a scenario that holds station by the steady state's watch
    circle p95 (then the heading band's), on a tracking one by the IAE of the position; rows that
    diverged or have no number rank last (None)."""
    import math

    def key(r):
        ss = r.get("steady_state") or {}
        if r.get("holds_station"):
            v = (
                (ss.get("watch_circle") or {}).get("p95"),
                (ss.get("heading_band") or {}).get("p95"),
            )
        else:
            v = (r.get("iae_position"), r.get("iae_attitude"))
        bad = r["status"] == "diverged" or v[0] is None
        return (bad, math.inf if v[0] is None else v[0], math.inf if v[1] is None else v[1])

    order = sorted(range(len(rows)), key=lambda i: key(rows[i]))
    ranks: list[int | None] = [None] * len(rows)
    for k, i in enumerate(order, 1):
        if not key(rows[i])[0]:
            ranks[i] = k
    return ranks


def format_compare(rows: list[dict]) -> str:
    def f(v, fmt="{:.3g}"):
        return "—" if v is None else fmt.format(v)

    station = any(r.get("holds_station") for r in rows)
    ranks = compare_ranks(rows)
    w = max([12, *(len(r["controller"]) for r in rows)])
    head = (
        f"{'rank':>4} {'controller':<{w}} {'verdict':<7} {'status':<18} "
        f"{'WC p50 m':>8} {'WC p95 m':>8} {'WC max m':>8} {'hdg p95°':>8} {'hdg max°':>8} "
        f"{'|e_pos| end m':>13} {'IAE pos m·s':>11} {'IAE att °·s':>11} {'max|u| N':>8} "
        f"{'TV N':>8} {'chatter':>8} {'sat %':>6} {'in tol':<14}"
    )
    lines = [head, "-" * len(head)]
    for r, rank in zip(rows, ranks, strict=True):
        ss = r.get("steady_state") or {}
        wc, hb = ss.get("watch_circle") or {}, ss.get("heading_band") or {}
        verdict = "PASS" if r.get("passed") else "FAIL"
        lines.append(
            f"{f(rank, '{:d}'):>4} {r['controller']:<{w}} {verdict:<7} {r['status']:<18} "
            f"{f(wc.get('p50')):>8} {f(wc.get('p95')):>8} {f(wc.get('max')):>8} "
            f"{f(hb.get('p95')):>8} {f(hb.get('max')):>8} "
            f"{f(r['final_position_error']):>13} {f(r['iae_position']):>11} "
            f"{f(r['iae_attitude']):>11} {f(r['max_abs_thrust'], '{:.1f}'):>8} "
            f"{f(r['thrust_tv']):>8} "
            + " ".join(
                f"{c:>{w}}" for c, w in zip(_health_cells(r.get("health")), (8, 6, 0), strict=True)
            )
        )
    first = next((r.get("steady_state") for r in rows if r.get("steady_state")), None) or {}
    win = first.get("window")
    passive = first.get("passive_dofs") or []
    lines.append(
        "verdict: the scenario's [expect] limits, held to every row (FAIL: a limit missed or a "
        "divergence; a passive DOF is never judged); rank: "
        + ("by the watch circle p95 (the scenario holds station)" if station else
           "by IAE pos (the scenario tracks waypoints)")
        + "; WC: watch circle, the horizontal distance from the set-point (50th, 95th percentile, "
        "max), hdg: |heading error| (95th percentile, max), both over the steady state"
        + (f" {win[0]:.3g}–{win[1]:.3g} s" if win else "")
        + " at every physics step; |e_pos| end: the last sample's position error; IAE att over "
        "the actuated attitude DOFs"
        + (f" ({', '.join(passive)} passive: left out)" if passive else "")
        + "; TV: thrust total variation; chatter: thrust TV over that of its low-passed copy "
        "('!': chatter); sat %: share of the time after the transient with a thruster at a "
        "limit; in tol: the final error of the actuated DOFs within the vehicle/step tolerance "
        "(+ 3σ of the estimate on an observer; the DOFs outside it in brackets)"
    )  # fmt: skip
    return "\n".join(lines)


def format_estimates(rows: list[dict]) -> str:
    """The estimate's health per row of ``uvdp compare --observers`` (each run's
    health.estimate: the observer's, not the controller's), with its sensors' samples used /
    rejected by the observer's gate / lost, per sensor."""
    from uvdp_mj.simulation.metrics import REJECTED_WARN_SHARE

    def g(v):
        return "—" if v is None else f"{v:.3g}"

    names: list[str] = []
    for r in rows:
        for n in (r.get("estimate") or {}).get("sensors") or {}:
            if n not in names:
                names.append(n)
    w = max([12, *(len(r["controller"]) for r in rows)])
    sw = 22
    head = (f"{'controller @ observer':<{w}} {'est. pos RMS x, y, z (m)':<26} {'NEES mean':>9} "
            + " ".join(f"{n + ' used/rej/lost':>{sw}}" for n in names) + "  estimate health")  # fmt: skip
    lines = [head]
    for r in rows:
        e = r.get("estimate") or {}
        rms = ", ".join(g(v) for v in e.get("position_rms", [None] * 3))
        sens = e.get("sensors") or {}
        cells = []
        for n in names:
            v = sens.get(n)
            if v is None or e.get("observer") == "truth":  # the truth takes no sensor
                cells.append(f"{'—':>{sw}}")
                continue
            sh = v.get("rejected_share") or 0.0
            mark = (
                f" {100 * sh:.2g}%" + ("!" if sh > REJECTED_WARN_SHARE else "")
                if v["rejected"]
                else ""
            )
            cells.append(
                f"{str(v['used']) + '/' + str(v['rejected']) + '/' + str(v['lost']) + mark:>{sw}}"
            )
        obs = e.get("observer") or r.get("observer") or "observer"
        verdict = f"the {obs} observer's: {e['reason']}" if e.get("unhealthy") else "ok"
        lines.append(f"{r['controller']:<{w}} {rms:<26} {g(e.get('nees_mean')):>9} "
                     + " ".join(cells) + f"  {verdict}")  # fmt: skip
    lines.append(
        "estimate: RMS of the position estimate's error over the run's control steps, per axis; "
        "NEES mean: the EKF's 9-state NEES averaged over them (≈ 9 when consistent; unhealthy "
        "above 27.9, the χ²(9) 99.9 % quantile); — for truth and passive; per sensor: samples "
        "used by the observer / rejected by its χ² gate (share of those received; '!' above "
        f"{100 * REJECTED_WARN_SHARE:g} %) / lost (dropout, outage, range); an unhealthy "
        "estimate is the observer's (its tuning or its sensors), not the controller's"
    )
    return "\n".join(lines)


def _run_dir_name(label: str) -> str:
    """A compare row's run directory: ``pid:default`` → ``pid_default``, ``pid (scenario)`` →
    ``pid_scenario``, ``pid:default @ ekf`` → ``pid_default@ekf``."""
    from uvdp_mj.studies.study import OWN_SUFFIX

    label, at, obs = label.partition(" @ ")
    if label.endswith(OWN_SUFFIX):
        label = label[: -len(OWN_SUFFIX)] + "_scenario"
    return label.replace(":", "_") + (f"@{obs}" if at else "")


def cmd_compare(args) -> int:
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.interfaces.output import (
        check_replaceable,
        read_summary,
        vehicle_geometry,
        write_json,
        write_run,
    )
    from uvdp_mj.simulation.metrics import bounds_warnings, clean, failed_checks, health_warnings
    from uvdp_mj.studies import study

    specs = study.parse_specs(args.controllers)
    if len(set(specs)) != len(specs):
        raise UvdpInputError("--controllers: a controller is given twice")
    observers = study.parse_observers(args.observers)
    base = load_scenario(args.scenario, overrides=args.set)
    # one z = ė + λe for every row: the scenario controller's λ
    from uvdp_mj.control.controller import get_controller_class

    lam = base.output.z_lambda
    if lam is None:
        base_cls = get_controller_class(base.controller.name)
        lam = base_cls.from_config(dict(base.controller.params)).lam
    # the one rule of uvdp_mj.studies.study.derive: the scenario's parameters belong to its own
    # controller, its [expect] limits to the task (every row is held to them). A label means what
    # ran: NAME:PRESET that preset, "NAME (scenario)" the scenario's own [controller] table
    # --observers: every spec × every observer (an observer not the scenario's own drops its
    # [navigation.params] as another controller does)
    scns, names = {}, []
    for (name, preset), obs in ((sp, o) for sp in specs for o in (observers or [None])):
        sets = list(args.set or []) + [f"output.z_lambda={lam!r}"]
        scn = study.derive(args.scenario, name, preset, sets, obs)
        same = scn.controller == base.controller
        c = study.own_label(name) if same and preset is None else study.spec_label(name, preset)
        if obs is not None:
            c = f"{c} @ {obs}"
        if c in scns:
            raise UvdpInputError(
                f"--controllers: '{c}' is given twice (NAME alone is the scenario's own table)"
            )
        names.append(c)
        scns[c] = scn
    # every controller's simulation is built before anything runs or is written: a build-time
    # input error in the last one leaves no run directory of the first behind
    prepared = {c: _build(scn, args.scenario) for c, scn in scns.items()}
    out = Path(args.out) if args.out else Path("runs") / f"{base.scenario.name}_compare"
    check_replaceable(out, "compare.json")  # never write into a directory that is not ours
    _note_replacing(out, "compare.json")
    plots = base.output.plots and not args.no_plots
    if plots:
        from uvdp_mj.interfaces.figures import require_matplotlib

        require_matplotlib()
    rerun = base.output.rerun and not args.no_rerun
    # one vehicle for every controller: its geometry, limits and faults are read once
    geometry = (vehicle_geometry(base) or {}) if (rerun or plots) else None  # {}: none to draw
    results, rows, summaries = {}, [], {}
    for c, scn in scns.items():
        print(f"running {c} ...", file=sys.stderr, flush=True)
        results[c] = _simulate(scn, args.scenario, prepared.pop(c))
        sub = out / _run_dir_name(c)
        run_dir = write_run(results[c], scn, sub, rerun=rerun, plots=plots, geometry=geometry)
        summaries[c] = read_summary(run_dir)
        rows.append(_compare_row(c, summaries[c], scn.controller.preset))
        if observers is not None:
            rows[-1]["observer"] = scn.navigation.observer
        est = (summaries[c].get("health") or {}).get("estimate")
        if est is not None:  # a [navigation] run: the observer's health, per sensor
            rows[-1]["estimate"] = est
    from uvdp_mj.simulation.metrics import holds_station

    base_station = holds_station(base)
    figs = []
    if plots:
        from uvdp_mj.interfaces.figures import write_figures

        first, *others = names
        figs = write_figures(
            results[first],
            out / "figures",
            compare={c: results[c] for c in others},
            vehicle=geometry,
            label=first,  # every run by its row's label (pid:default), the first one too
        )
    write_json(
        out / "compare.json",
        clean(
            {
                "scenario": base.scenario.name,
                "controllers": names,
                "rows": rows,
                "ranks": dict(zip(names, compare_ranks(rows), strict=True)),
                "ranked_on": "watch_circle.p95" if base_station else "iae_position",
                "passed": all(r["passed"] for r in rows),
                "runs": {c: str(out / _run_dir_name(c)) for c in names},
            }
        ),
    )
    print(format_compare(rows))
    if any(r.get("estimate") for r in rows):
        print(format_estimates(rows))
    for c, summ in summaries.items():
        for line in failed_checks(summ):
            print(f"{c}: {line}")
        for w in health_warnings(summ.get("health") or {}):
            print(f"uvdp: warning: {c}: {w}", file=sys.stderr)
        for w in bounds_warnings(summ.get("bounds")):
            print(f"uvdp: warning: {c}: {w}", file=sys.stderr)
    print(f"compare:   {out / 'compare.json'}")
    for c in names:
        print(f"run:       {out / _run_dir_name(c)}" + ("   (figures/ inside)" if plots else ""))
    if figs:
        print(f"figures:   {out / 'figures'}/ ({len(figs)} PNG)")
    return EXIT_OK if all(r["passed"] for r in rows) else EXIT_FAILED


# -- model, bench, list, sweep --------------------------------------------------------------------
def cmd_model(args) -> int:
    from uvdp_mj.core.data import resolve_model_name
    from uvdp_mj.physics import vehicle

    path = Path(args.model)
    if not path.is_file():
        shipped = resolve_model_name(args.model)  # a shipped model by name ("bluerov2")
        if shipped is None:
            raise UvdpInputError(f"{path}: file not found")
        path = shipped
    if args.check:
        desc, summary = vehicle.check(path)
        if args.json:
            print(json.dumps(desc.report(), indent=2, allow_nan=False))
        print(summary, file=sys.stderr if args.json else sys.stdout)
        return EXIT_OK
    desc = vehicle.describe(vehicle.load_model(path), path)
    if args.json:
        print(json.dumps(desc.report(), indent=2, allow_nan=False))
    else:
        print(vehicle.format_report(desc))
    return EXIT_OK


def cmd_bench(args) -> int:
    if args.scenario is not None and not Path(args.scenario).is_file():
        raise UvdpInputError(f"{args.scenario}: file not found")
    if args.repeats < 1:
        raise UvdpInputError("--repeats: must be >= 1")
    if args.scenario is not None:
        from uvdp_mj.config.scenario import read_toml

        from_file = (read_toml(args.scenario).get("controller") or {}).get("name")
        names = [s.split("=", 1)[1].strip().strip("'\"") for s in args.set
                 if s.startswith("controller.name=")]  # fmt: skip
        if (names[-1] if names else from_file) == "ros2":  # an external node: its round trip
            from uvdp_mj.interfaces import ros2_bridge

            report = ros2_bridge.bench(args.scenario, args.set, repeats=args.repeats)
            if args.json:
                from uvdp_mj.simulation.metrics import clean

                print(json.dumps(clean(report), indent=2, allow_nan=False))
            else:
                print(ros2_bridge.format_bench(report))
            return EXIT_OK
    if args.set:
        raise UvdpInputError("--set: only with a scenario whose controller is ros2")
    from uvdp_mj.studies import bench

    try:
        report = bench.bench(args.scenario, repeats=args.repeats, cold=args.cold)
    except UvdpInputError as exc:
        raise UvdpInputError(_with_file(exc, args.scenario)) from None
    if args.json:
        from uvdp_mj.simulation.metrics import clean

        print(json.dumps(clean(report), indent=2, allow_nan=False))
    else:
        print(bench.format_bench(report))
    return EXIT_OK


def cmd_export(args) -> int:
    run_dir = Path(args.run_dir)
    if not (run_dir / "summary.json").is_file():
        raise UvdpInputError(f"{run_dir}: not a run directory (no summary.json)")
    if not args.rosbag:
        raise UvdpInputError("uvdp export: give a format: --rosbag")
    from uvdp_mj.interfaces.ros2_bridge import require_ros2

    require_ros2("uvdp export --rosbag")
    if args.namespace is not None and not args.namespace.startswith("/"):
        raise UvdpInputError(f"--namespace: {args.namespace!r} is not an absolute ROS name")
    from uvdp_mj.interfaces.rosbag import write_rosbag

    dest = write_rosbag(run_dir, namespace=args.namespace, frames=args.frames)
    print(f"rosbag:    {dest}   (ros2 bag info {dest}; opens in Foxglove)")
    return EXIT_OK


def list_scenarios(folder: Path = SCENARIO_DIR) -> list[dict]:
    """The scenario files of a folder (name, duration, controller, description), read as TOML."""
    from uvdp_mj.config.scenario import read_toml

    out = []
    for p in sorted(folder.glob("*.toml")):
        try:
            d = read_toml(p)
        except UvdpInputError as exc:
            out.append({"file": p.name, "error": str(exc)})
            continue
        if "scenario" not in d:  # e.g. a sweep file
            kind = "sweep" if "base" in d else "other"
            out.append(
                {"file": p.name, "kind": kind, "base": d.get("base"), "samples": d.get("samples")}
            )
            continue
        sc = d.get("scenario", {})
        out.append({
            "file": p.name,
            "kind": "scenario",
            "name": sc.get("name", "?"),
            "duration": sc.get("duration"),
            "controller": d.get("controller", {}).get("name", "?"),
            "description": sc.get("description", ""),
        })  # fmt: skip
    return out


def scenario_folders(root: Path = SCENARIO_DIR) -> dict[str, list[dict]]:
    """{folder relative to ``root`` ("" for root itself): its ``list_scenarios``}, for every
    folder under ``root`` that holds a TOML file (suite, robustness, bluerov2, waves, sweeps, …)."""
    root = Path(root)
    folders = [root] + sorted(
        d for d in root.rglob("*") if d.is_dir() and any(d.glob("*.toml"))
    )  # fmt: skip
    return {
        ("" if d == root else d.relative_to(root).as_posix()): list_scenarios(d) for d in folders
    }


def _count(items: list[dict]) -> str:
    kinds = [it.get("kind", "invalid") for it in items]
    parts = [(kinds.count(k), k) for k in ("scenario", "sweep", "other", "invalid") if k in kinds]
    return ", ".join(f"{n} {k}{'s' if n != 1 and k != 'other' else ''}" for n, k in parts)


def cmd_list(args) -> int:
    from uvdp_mj.control.controller import get_controller_class, registry

    root = Path(args.dir) if args.dir else SCENARIO_DIR
    folders = scenario_folders(root)
    print(f"scenarios ({root}; `uvdp keys` lists every key of a scenario file):")
    for rel, items in folders.items():
        if rel:
            print(f"  {rel}/ ({_count(items)})")
        elif not items:
            print("  (none)")
        pad = "    " if rel else "  "
        w = max([28, *(len(it["file"]) for it in items)])  # the file: what `uvdp run` takes
        for it in items:
            if "error" in it:
                print(f"{pad}{it['file']:<{w}} INVALID: {it['error']}")
            elif it["kind"] == "sweep":
                print(f"{pad}{it['file']:<{w}} sweep over {it['base']} ({it['samples']} samples)")
            elif it["kind"] == "scenario":
                dur = f"{it['duration']:g} s" if isinstance(it["duration"], int | float) else "?"
                print(f"{pad}{it['file']:<{w}} {dur:>8}  {it['controller']:<6} {it['description']}")
    print(
        'controllers:  (presets: [controller] preset = "NAME"; unregistered ones by '
        '"pkg.mod:Class" or "path/to/file.py:Class", docs/WRITING_A_CONTROLLER.md)'
    )
    for name, target in sorted(registry().items()):
        print(f"  {name:<12} {target}")
        try:
            presets = get_controller_class(name).presets
        except Exception as exc:  # a registered plug-in that cannot be imported
            print(f"    (cannot load: {type(exc).__name__}: {exc})")
            continue
        for pname, preset in sorted(presets.items()):
            print(f"    preset {pname:<10} {preset.doc}")
    return EXIT_OK


def cmd_keys(args) -> int:
    """The key reference (docs/SCENARIO.md), or the keys under a dotted prefix."""
    from uvdp_mj.config import keyref

    prefix = args.prefix
    if prefix and not keyref.select(prefix):
        near = keyref.suggest(prefix)
        hint = f" (did you mean {near}?)" if near else " (`uvdp keys` lists every key)"
        raise UvdpInputError(f"keys: no scenario key or table '{prefix}'{hint}")
    sys.stdout.write(keyref.render(prefix))
    return EXIT_OK


# -- sweep ----------------------------------------------------------------------------------------
SWEEP_EPILOG = """\
sweep file (docs/SWEEPS.md; examples in scenarios/sweeps/):
  base = "../paper_case.toml"        # the base scenario, relative to this file
  samples = 8                        # samples drawn
  seed = 0                           # sample i depends only on (seed, i)
  [set]                              # fixed overrides of the base, in every sample
  "scenario.duration" = 20.0
  expect = {}                        # {} empties a table (here: the base's limits)
  [parameters]                       # distributions over dotted scenario keys
  "vehicle.overrides.mass_scale" = { uniform = [0.7, 1.3] }
  "plant.disturbance.omega" = { loguniform = [0.01, 0.5] }
  "plant.sensors.position_std" = { normal = [0.01, 0.002] }
  "controller.name" = { choice = ["drfnn", "pid"] }
  "plant.current.velocity" = [{ uniform = [-0.3, 0.3] }, { uniform = [-0.3, 0.3] }, 0.0]
  "vehicle.overrides.buoyancy_scale" = { same_as = "vehicle.overrides.mass_scale" }

a list is one distribution (or a fixed number) per component; same_as copies another
parameter's draw. A sample whose draw is invalid (e.g. a negative scale) is an "invalid" row.
finished rows are journaled in .<out name>.rows.jsonl beside the output: after a crash or
Ctrl-C, the same command resumes, skipping samples whose resolved scenario (sha256) is done.
outputs: results.parquet (a row per sample, with the `uvdp run` command that reproduces it),
aggregate.json (the worst sample too), ecdf.json and figures/ecdf_*.png, README.md;
--sample I runs only sample I, as that command (a run directory).
exit: 0 every sample passed; 1 some sample failed or diverged; 2 bad input; 130 interrupted.
"""


def cmd_sweep(args) -> int:
    import time

    from uvdp_mj.config.scenario import (
        load_scenario,
        load_sweep,
        read_toml,
        scenario_to_dict,
        toml_repr,
    )
    from uvdp_mj.interfaces.output import check_replaceable, staged_dir, write_json
    from uvdp_mj.studies.sweep import (
        Journal,
        aggregate,
        ecdf_table,
        final_errors,
        journal_path,
        output_readme,
        parquet_table,
        read_journal,
        resume_command,
        run_command,
        run_samples,
        sample_hash,
        summary_lines,
        sweep_command,
        worst_row,
        write_ecdf_figures,
    )

    cfg = load_sweep(args.sweep_file, overrides=args.set)
    if args.workers < 1:
        raise UvdpInputError("--workers: must be >= 1")
    base = str(cfg.base)
    from uvdp_mj.studies.study import derive_overrides

    # the study's derive rule (as in compare, suite and tune): another controller starts from its
    # own parameters, not the base's (sampled controller.params.* keys still apply)
    own = read_toml(base).get("controller", {})
    campaign = [derive_overrides(own, ov) for ov in cfg.draw()]
    if args.sample is not None:  # one sample, exactly as `uvdp run` of its command
        if not 0 <= args.sample < len(campaign):
            raise UvdpInputError(
                f"--sample: {args.sample} is not a sample of {args.sweep_file} "
                f"(0 … {len(campaign) - 1})"
            )
        ov = campaign[args.sample]
        run_out = Path(args.out) if args.out else Path("runs") / f"{cfg.name}_sample_{args.sample}"
        print(f"sample {args.sample}: {run_command(base, ov, run_out)}", file=sys.stderr)
        run_args = argparse.Namespace(
            scenario=base, out=str(run_out), no_rerun=args.no_rerun, no_plots=args.no_plots,
            set=[f"{k}={toml_repr(v, basic=True)}" for k, v in ov.items()],
        )  # fmt: skip
        return cmd_run(run_args)
    # validate every sample up front: an invalid draw (e.g. a negative scale from a normal) becomes
    # an "invalid" row; a campaign in which no sample is valid (an unknown key, a wrong type) is
    # bad input
    first, invalid, digests = None, {}, {}
    for i, ov in enumerate(campaign):
        try:
            scn = load_scenario(base, overrides=ov)
            first = first or scn
            digests[i] = sample_hash(scn)  # resume: a finished sample is skipped by its hash
        except UvdpInputError as exc:
            invalid[i] = str(exc)
    if first is None:
        raise UvdpInputError(f"{args.sweep_file}: no valid sample; sample 0: {invalid[0]}")
    # a campaign of which no sample can be built (a fault on a missing thruster, …) is bad input
    # too: build samples in order until one builds (the rest are checked when they run)
    from uvdp_mj.simulation import sim

    build_errors = {}
    for i, ov in enumerate(campaign):
        if i in invalid:
            continue
        try:
            sim.build(load_scenario(base, overrides=ov))
            break
        except UvdpInputError as exc:
            build_errors[i] = _with_file(exc, base)
    else:
        i0 = min(build_errors)
        raise UvdpInputError(
            f"{args.sweep_file}: no sample builds; sample {i0}: {build_errors[i0]}"
        )
    columns = tuple(cfg.parameters)
    try:
        import pyarrow.parquet as pq
    except ImportError:
        raise UvdpInputError("uvdp sweep needs pyarrow: pip install 'uvdp-mj[dask]'") from None

    out = (Path(args.out) if args.out else Path("runs") / cfg.name).resolve()
    check_replaceable(out, "aggregate.json")  # before any work
    progress = _Progress(len(campaign), "sample", cfg.name)
    t0 = time.perf_counter()
    rows = []
    # each sample's reproduction: `uvdp run BASE --set …` (and `uvdp sweep FILE --sample I`)
    commands = {i: run_command(base, ov) for i, ov in enumerate(campaign)}
    for i, msg in invalid.items():
        row = {"index": i, "seed": campaign[i].get("scenario.seed")}
        row.update({k: campaign[i].get(k) for k in columns})
        rows.append({**row, "status": "invalid", "passed": False, "error": msg})
    # resume: rows of samples finished by an earlier, interrupted call (same resolved scenario)
    jpath = journal_path(out)
    done = read_journal(jpath)
    todo = []
    for i, ov in enumerate(campaign):
        if i in invalid:
            continue
        if digests[i] in done:
            row = dict(done[digests[i]])
            row.update(index=i, seed=ov.get("scenario.seed"), **{k: ov.get(k) for k in columns})
            rows.append(row)
        else:
            todo.append((i, ov))
    if len(todo) < len(campaign) - len(invalid):
        print(
            f"uvdp: resuming: {len(campaign) - len(invalid) - len(todo)} of "
            f"{len(campaign) - len(invalid)} samples already done ({jpath})",
            file=sys.stderr,
        )
    progress.update(len(rows))
    journal = Journal(jpath)
    n_valid = len(campaign) - len(invalid)
    try:
        try:
            for row in run_samples(base, todo, args.workers, args.scheduler, columns):
                row["command"] = commands[row["index"]]
                rows.append(row)
                journal.append(digests[row["index"]], row)
                progress.update(1)
        except KeyboardInterrupt:
            journal.close()
            # what the journal holds (the signal may land between a row's write and the count)
            saved = len(set(read_journal(jpath)) & set(digests.values()))
            resume = resume_command(args.sweep_file, out, args.set, args.workers, args.scheduler)
            print(
                f"uvdp: interrupted: {saved} of {n_valid} samples saved ({jpath}); resume with:\n"
                f"  {resume}",
                file=sys.stderr,
            )
            raise
        journal.close()
        rows.sort(key=lambda r: r["index"])
        for r in rows:  # a journaled row keeps its command; an invalid one gets its own
            r["command"] = commands[r["index"]]
        # every row has every column (invalid rows: metrics None), in the order of a full row
        keys = max((list(r) for r in rows), key=len)
        rows = [{k: r.get(k) for k in keys} for r in rows]
        wall = time.perf_counter() - t0
        worst = worst_row(rows)
        with staged_dir(out, "aggregate.json") as tmp:
            pq.write_table(parquet_table(rows, list(cfg.parameters)), tmp / "results.parquet")
            agg = aggregate(rows, list(cfg.parameters))
            agg.update(
                sweep=cfg.name, sweep_file=str(Path(args.sweep_file).resolve()), base=base,
                seed=cfg.seed, parameters={k: d.model_dump() for k, d in cfg.parameters.items()},
                set=cfg.set,
                wall_time=wall, workers=args.workers, scheduler=args.scheduler,
                base_config=scenario_to_dict(first),
            )  # fmt: skip
            if worst is not None:
                pos, att = final_errors(worst)
                agg["worst_sample"] = {
                    "index": worst["index"], "status": worst["status"],
                    "final_position_error": pos, "final_attitude_error": att,
                    "command": worst["command"],
                    "sweep_command": sweep_command(args.sweep_file, worst["index"], args.set),
                    "rule": "a failed sample before a passed one, then the largest final "
                    "|position| error",
                }  # fmt: skip
            table = ecdf_table(rows)
            write_json(tmp / "ecdf.json", table)
            files = ["results.parquet", "aggregate.json", "ecdf.json"]
            try:
                limits = _ecdf_limits(first)
                figs = write_ecdf_figures(table, tmp / "figures", cfg.name, limits)
                files += [f"figures/{p.name}" for p in figs]
            except ImportError:
                print("uvdp: warning: no matplotlib: sweep figures not written", file=sys.stderr)
            agg["files"] = files
            write_json(tmp / "aggregate.json", agg)
            (tmp / "README.md").write_text(output_readme(agg, files), encoding="utf-8")
        jpath.unlink(missing_ok=True)  # complete: the next call starts afresh
    finally:
        journal.close()
        progress.close()
    counts = ", ".join(f"{k}: {v}" for k, v in sorted(agg["status_counts"].items()))
    print(f"{cfg.name}: {len(rows)} samples of {cfg.base.name} in {wall:.1f} s ({counts})")
    print(f"pass rate: {agg['pass_rate']:.1%}")
    print("\n".join(summary_lines(agg)))
    print(f"results:   {out / 'results.parquet'}")
    print(f"aggregate: {out / 'aggregate.json'}")
    figs = [f for f in agg["files"] if f.startswith("figures/")]
    print(
        f"ecdf:      {out / 'ecdf.json'}"
        + (f"  ({out / 'figures'}/, {len(figs)} PNG)" if figs else "")
    )
    if "worst_sample" in agg:
        w = agg["worst_sample"]
        print(f"worst sample {w['index']} ({w['status']}), reproduce with:\n  {w['command']}")
    return EXIT_OK if agg["pass_rate"] == 1.0 else EXIT_FAILED


def _ecdf_limits(scn) -> dict:
    """The first sample's [expect] final-error limits, drawn on the ECDFs (per DOF)."""
    from uvdp_mj.config.scenario import DOF_NAMES

    lim = scn.expect.final_pose_error_max
    if lim is None:
        return {}
    return {f"final_pose_error_{d}": v for d, v in zip(DOF_NAMES, lim, strict=True)}


OBSERVERS_HELP = (
    "comma-separated observers (truth, passive, ekf): run every controller with every observer "
    "(navigation.observer; rows NAME[:PRESET] @ OBSERVER)"
)


# -- suite and tune (uvdp_mj.studies.study) -----------------------------------------------------------------
def cmd_suite(args) -> int:
    import math

    from uvdp_mj.interfaces.output import check_replaceable, staged_dir, write_json
    from uvdp_mj.simulation.metrics import clean, format_health
    from uvdp_mj.studies import study

    if args.workers < 1:
        raise UvdpInputError("--workers: must be >= 1")
    folder = Path(args.dir) if args.dir else SCENARIO_DIR / "suite"
    names = args.scenarios.split(",") if args.scenarios else None
    files = study.suite_files(folder, args.split, names)
    specs = study.parse_specs(args.controllers)
    observers = study.parse_observers(args.observers)
    out = Path(args.out) if args.out else Path("runs") / "suite"
    check_replaceable(out, "leaderboard.json")  # before any work
    if observers is None:
        n = len(files) * (len(specs) + (study.ANCHOR not in specs))
    else:  # every spec × every observer on the scenarios with sensors, and the anchor
        n = len(study.observer_files(files, args.set)[0]) * (len(specs) * len(observers) + 1)
    bar = _Progress(max(n, 1), "cell", "suite")

    def progress(done, total, row):
        label = study.row_label(row)
        cached = ", cached" if row.get("cached") else ""
        health = format_health(row.get("health") or {})
        bar.update(1, f"last: {row['scenario']} {label} {row['status']}{cached}, {health}")

    try:
        board = study.run_suite(
            files, specs, observers=observers, workers=args.workers, scheduler=args.scheduler,
            sets=args.set, progress=progress, cache=not args.no_cache,
        )  # fmt: skip
    finally:
        bar.close()
    board["suite"] = str(folder.resolve())
    for sk in board.get("skipped", []):
        print(f"uvdp: skipped {sk['file']}: {sk['reason']}", file=sys.stderr)
    md = study.format_leaderboard(board)
    with staged_dir(out, "leaderboard.json") as tmp:
        write_json(tmp / "leaderboard.json", clean(board))
        (tmp / "leaderboard.md").write_text(md)
        try:
            study.leaderboard_figure(board, tmp / "leaderboard.png")
        except ImportError:
            print("uvdp: warning: no matplotlib: leaderboard.png not written", file=sys.stderr)
    for split, table in board["ranking"].items():
        print(f"{split} split:")
        for k, t in enumerate(table, 1):
            sc = t["aggregate_score"]
            sc = "inf (diverged)" if sc == math.inf else f"{sc:.3g}"
            est = ""
            if t.get("estimate_unhealthy"):
                est = f"  estimate unhealthy {t['estimate_unhealthy']}/{t['estimate_cells']}"
            print(
                f"  {k}. {t['controller']:<18} score {sc:<16} diverged {t['diverged']}/{t['scenarios']}"
                f", passed [expect] {t.get('passed', '—')}/{t['scenarios']}" + est
            )
    print(f"score: {board['definition']}")
    for line in study.unhealthy_lines(board):
        print(f"uvdp: warning: {line}", file=sys.stderr)
    print(f"leaderboard: {out / 'leaderboard.json'}  ({out / 'leaderboard.md'})")
    from uvdp_mj.simulation.result import RUN_FAILED

    return EXIT_OK if all(r["run_status"] not in RUN_FAILED for r in board["rows"]) else EXIT_FAILED


def cmd_tune(args) -> int:
    import time

    from uvdp_mj.interfaces.output import check_replaceable, staged_dir, write_json
    from uvdp_mj.simulation.metrics import clean
    from uvdp_mj.studies import study

    if args.workers < 1:
        raise UvdpInputError("--workers: must be >= 1")
    target = Path(args.target)
    if target.is_dir():
        files = study.suite_files(target, split="train")
        if not files:
            raise UvdpInputError(f"{target}: no scenario with scenario.split = 'train'")
    elif target.is_file():
        files = [target]
    else:
        raise UvdpInputError(f"{target}: file or directory not found")
    name, preset = study.parse_spec(args.controller + (f":{args.preset}" if args.preset else ""))
    if preset is None:
        preset = study.default_preset(name)
        if preset is not None:
            print(f"uvdp tune: starting from preset '{preset}' (no --preset)", file=sys.stderr)
    out = Path(args.out)
    check_replaceable(out, "best.toml")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise UvdpInputError("uvdp tune needs pyarrow: pip install 'uvdp-mj[dask]'") from None
    bar = _Progress(args.trials, "trial", f"tune {study.spec_label(name, preset)}")

    def progress(k, total, obj, best):
        bar.update(1, f"objective {obj:.4g}, best {best:.4g}")

    t0 = time.perf_counter()
    try:
        res = study.tune(
            files, name, preset, trials=args.trials, seed=args.seed, workers=args.workers,
            scheduler=args.scheduler, sets=args.set, progress=progress, cache=not args.no_cache,
        )  # fmt: skip
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    if res["best"] is None:
        print("uvdp tune: every trial diverged", file=sys.stderr)
        return EXIT_FAILED
    with staged_dir(out, "best.toml") as tmp:
        (tmp / "best.toml").write_text(study.best_toml(res))
        pq.write_table(pa.Table.from_pylist(res["trials"]), tmp / "trials.parquet")
        write_json(
            tmp / "tune.json",
            clean({k: res[k] for k in ("controller", "preset", "seed", "best_objective",
                                        "start_objective", "definition")}
                  | {"scale": res["best"]["scale"], "train": [str(f) for f in files],
                     "trials": len(res["trials"]), "wall_time": wall}),
        )  # fmt: skip
        try:
            study.tune_figure(res, tmp / "convergence.png")
        except ImportError:
            print("uvdp: warning: no matplotlib: convergence.png not written", file=sys.stderr)
    print(
        f"tune {study.spec_label(name, preset)}: {len(res['trials'])} trials on {len(files)} "
        f"scenario(s) in {wall:.0f} s; objective {res['start_objective']:.4g} (start) → "
        f"{res['best_objective']:.4g} (best)"
    )
    print("multipliers: " + ", ".join(f"{k} {v:.4g}" for k, v in res["best"]["scale"].items()))
    print(
        f"best:   {out / 'best.toml'}   (run it on any vehicle: "
        f'[controller] name = "{name}", preset = "tuned:{(out / "best.toml").resolve()}")'
    )
    print(f"trials: {out / 'trials.parquet'}")
    return EXIT_OK


# -- main -----------------------------------------------------------------------------------------
def _version_line() -> str:
    from importlib.metadata import PackageNotFoundError, version

    def v(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return f"uvdp-mj {v('uvdp-mj')} (mujoco {v('mujoco')}, numba {v('numba')}, rerun-sdk {v('rerun-sdk')})"


def cmd_init(args) -> int:
    from uvdp_mj.core.data import copy_examples

    dest = Path(args.dir)
    try:
        files = copy_examples(dest)
    except FileExistsError as exc:
        raise UvdpInputError(f"uvdp init: {exc} (choose a new folder)") from None
    folders = sorted({f.parent.relative_to(dest).as_posix() for f in files} - {"."})
    print(f"copied {len(files)} example files into {dest}/ (folders: {', '.join(folders)})")
    print(f'next: uvdp run {dest / "paper_case.toml"}   (models are named, e.g. model = "rov6dof")')
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="uvdp", description="MuJoCo testbed for dynamic positioning of an ROV.")
    p.add_argument("--version", action="version", version=_version_line())
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add_set(sp):
        sp.add_argument(
            "--set", action="append", default=[], metavar="KEY=VALUE",
            help="override a scenario key (VALUE parsed as TOML, never evaluated); repeatable",
        )  # fmt: skip

    r = sub.add_parser("run", help="run one scenario: summary, timeseries, recording, figures")
    r.add_argument("scenario", help="scenario file (TOML)")
    r.add_argument("--out", help="run directory (default: runs/<scenario name>)")
    add_set(r)
    r.add_argument(
        "--rerun", action=argparse.BooleanOptionalAction, default=None,
        help="write recording.rrd (default: the scenario's output.rerun)",
    )  # fmt: skip
    r.add_argument(
        "--plots", action=argparse.BooleanOptionalAction, default=None,
        help="write figures/*.png (default: the scenario's output.plots)",
    )  # fmt: skip
    r.set_defaults(func=cmd_run)

    c = sub.add_parser("compare", help="run several controllers on the same plant")
    c.add_argument("scenario")
    c.add_argument(
        "--controllers",
        required=True,
        help="comma-separated NAME[:PRESET], pkg.mod:Class[:PRESET] or path/to/file.py:Class[:PRESET], "
        "e.g. drfnn:robust,pid",
    )
    c.add_argument("--out", help="output directory (default: runs/<scenario name>_compare)")
    c.add_argument("--observers", metavar="A,B", help=OBSERVERS_HELP + "; the scenario must "
                   "have [[navigation.sensors]]")  # fmt: skip
    add_set(c)
    c.add_argument("--no-rerun", action="store_true")
    c.add_argument("--no-plots", action="store_true")
    c.set_defaults(func=cmd_compare)

    s = sub.add_parser(
        "sweep",
        help="Monte-Carlo campaign over scenario keys",
        description="Run a base scenario once per sample, with keys drawn from distributions;\n"
        "write results.parquet (one row per sample) and aggregate.json (|value| statistics,\n"
        "failure rates with Wilson 95 % intervals) into the output directory.",
        epilog=SWEEP_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument("sweep_file", help="sweep file (TOML), e.g. scenarios/sweeps/*_sweep.toml")
    s.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    s.add_argument("--scheduler", help="Dask scheduler address (default: local processes)")
    s.add_argument("--out", help="output directory (default: runs/<sweep name>)")
    s.add_argument(
        "--sample", type=int, metavar="I",
        help="run only sample I, as `uvdp run` of its command (a run directory, default "
        "runs/<sweep name>_sample_<I>)",
    )  # fmt: skip
    s.add_argument("--no-rerun", action="store_true", help="with --sample: no recording.rrd")
    s.add_argument("--no-plots", action="store_true", help="with --sample: no figures")
    s.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a key of the SWEEP FILE (TOML dotted key, VALUE parsed as TOML), e.g. "
        "samples=20 or 'parameters.\"plant.disturbance.omega\"={ uniform = [0.01, 0.1] }'; "
        "set.<scenario key>=VALUE overrides a key of the base scenario in every sample, e.g. "
        "set.scenario.duration=20; repeatable",
    )  # fmt: skip
    s.set_defaults(func=cmd_sweep)

    su = sub.add_parser("suite", help="benchmark suite: every controller on every scenario")
    su.add_argument("dir", nargs="?", help="suite folder (default: scenarios/suite)")
    su.add_argument(
        "--controllers",
        required=True,
        help="comma-separated NAME[:PRESET], pkg.mod:Class[:PRESET] or path/to/file.py:Class[:PRESET], "
        "e.g. pid:default",
    )
    su.add_argument(
        "--scenarios", metavar="A,B",
        help="only these scenarios of the folder (file stems or scenario names)",
    )  # fmt: skip
    su.add_argument("--split", choices=("train", "test"), help="only this split's scenarios")
    su.add_argument("--out", help="output directory (default: runs/suite)")
    su.add_argument(
        "--no-cache", action="store_true",
        help="run the anchor's cells again (default: reuse them when the resolved scenario and "
        "the code are unchanged; cache in $UVDP_CACHE_DIR or ~/.cache/uvdp-mj)",
    )  # fmt: skip
    su.add_argument("--workers", type=int, default=1)
    su.add_argument("--scheduler", help="Dask scheduler address (default: local processes)")
    su.add_argument("--observers", metavar="A,B", help=OBSERVERS_HELP + " on the scenarios "
                    "with [[navigation.sensors]] (the others are skipped, with a printed reason)")  # fmt: skip
    add_set(su)
    su.set_defaults(func=cmd_suite)

    t = sub.add_parser("tune", help="tune a controller's search space on the train split (Optuna)")
    t.add_argument("target", help="a scenario file, or a suite folder (its train split)")
    t.add_argument("--controller", required=True)
    t.add_argument(
        "--preset", help="the starting preset (trial 0; default: the controller's 'default')"
    )
    t.add_argument("--trials", type=int, required=True)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, help="output directory")
    t.add_argument("--no-cache", action="store_true", help="run the anchor's cells again")
    t.add_argument("--workers", type=int, default=1)
    t.add_argument("--scheduler", help="Dask scheduler address (default: local processes)")
    add_set(t)
    t.set_defaults(func=cmd_tune)

    m = sub.add_parser(
        "model",
        help="the vehicle's Fossen parameters, TAM, actuated/passive DOFs and largest step",
    )
    m.add_argument("model", help="an MJCF file or a shipped model's name (rov6dof, bluerov2, ...)")
    m.add_argument("--json", action="store_true")
    m.add_argument(
        "--check",
        action="store_true",
        help="validate the file as a vehicle: one-line OK (exit 0) or error (exit 2)",
    )
    m.set_defaults(func=cmd_model)

    b = sub.add_parser("bench", help="closed loop vs bare mj_step, one process")
    b.add_argument("scenario", nargs="?")
    b.add_argument("--json", action="store_true")
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--cold", action="store_true", help="also time a run with an empty JIT cache")
    b.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key (a ros2 scenario only: its round trip and real-time factor)",
    )  # fmt: skip
    b.set_defaults(func=cmd_bench)

    ex = sub.add_parser("export", help="write a finished run in another format (--rosbag)")
    ex.add_argument("run_dir", help="a run directory (uvdp run --out)")
    ex.add_argument(
        "--rosbag", action="store_true",
        help="write RUN_DIR/rosbag (rosbag2, MCAP): the run's series as ROS 2 messages",
    )  # fmt: skip
    ex.add_argument(
        "--frames",
        choices=("ros", "ned"),
        default=None,
        help="frame convention (default: the run's ros2 controller's, else ros)",
    )
    ex.add_argument(
        "--namespace",
        default=None,
        help="topics' namespace (default: the run's ros2 controller's, else /uvdp)",
    )
    ex.set_defaults(func=cmd_export)

    ini = sub.add_parser("init", help="copy the shipped example scenarios into a new folder")
    ini.add_argument("dir", help="a folder that does not exist yet (or is empty)")
    ini.set_defaults(func=cmd_init)

    li = sub.add_parser("list", help="scenarios (every folder) and registered controllers")
    li.add_argument("--dir", help=argparse.SUPPRESS)
    li.set_defaults(func=cmd_list)

    k = sub.add_parser(
        "keys",
        help="the scenario key reference (docs/SCENARIO.md): type, unit, default, range, meaning",
    )
    k.add_argument("prefix", nargs="?", help="a dotted key or table, e.g. plant.waves")
    k.set_defaults(func=cmd_keys)
    return p


def _error(msg: str) -> int:
    msg = " ".join(str(msg).split())  # one line
    print(f"uvdp: error: {msg}", file=sys.stderr)
    return EXIT_INPUT


#: a terminal escape sequence (colour, bold) as numba writes them into its warnings
_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    # one line, like the errors; no source location (it is the tool speaking, not a script);
    # no terminal escapes (numba highlights its messages for a terminal of its own)
    print(f"uvdp: warning: {_ANSI.sub('', str(message))}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    warnings.showwarning = _show_warning
    try:
        args = build_parser().parse_args(argv)
        from uvdp_mj.core.data import resolve_scenario

        for name in ("scenario", "sweep_file"):  # a shipped example by name (sweeps/…)
            if isinstance(getattr(args, name, None), str):
                setattr(args, name, resolve_scenario(getattr(args, name)))
        return int(args.func(args))
    except KeyboardInterrupt:
        print("uvdp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # e.g. `uvdp model x.xml | head`: stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except UvdpInputError as exc:
        return _error(str(exc))
    except FileNotFoundError as exc:
        name = exc.filename or ""
        return _error(f"{name}: {exc.strerror or 'file not found'}" if name else str(exc))
    except Exception as exc:
        from pydantic import ValidationError

        if isinstance(exc, ValidationError):
            first = exc.errors(include_url=False)[0]
            loc = ".".join(str(x) for x in first["loc"])
            return _error(f"{exc.title}: {loc}: {first['msg']}")
        raise


if __name__ == "__main__":
    sys.exit(main())
