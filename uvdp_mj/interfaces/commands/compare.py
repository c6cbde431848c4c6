"""``uvdp compare``: several controllers (and observers) on the same plant, ranked."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import common

NAME = "compare"


def register(sub) -> None:
    c = sub.add_parser(NAME, help="run several controllers on the same plant")
    c.add_argument("scenario")
    c.add_argument("--controllers", required=True, help=common.controllers_help("drfnn:robust,pid"))
    c.add_argument("--out", help="output directory (default: runs/<scenario name>_compare)")
    c.add_argument("--observers", metavar="A,B", help=common.OBSERVERS_HELP + "; the scenario "
                   "must have [[navigation.sensors]]")  # fmt: skip
    common.add_set(c)
    c.add_argument("--no-rerun", action="store_true")
    c.add_argument("--no-plots", action="store_true")
    c.set_defaults(func=cmd)


def cmd(args) -> int:
    done = run_compare(
        args.scenario, args.controllers, observers=args.observers, sets=args.set, out=args.out,
        rerun=False if args.no_rerun else None, plots=False if args.no_plots else None,
    )  # fmt: skip
    return report(done)


@dataclass(frozen=True)
class CompareDone:
    """A finished ``uvdp compare``: its directory, the rows' labels, compare.json's rows, each
    run's summary.json and the overlay figures written."""

    out: Path
    names: list
    rows: list
    summaries: dict
    plots: bool
    figures: list

    @property
    def passed(self) -> bool:
        return all(r["passed"] for r in self.rows)


def run_compare(scenario, controllers: str, *, observers=None, sets=(), out=None, rerun=None,
                plots=None) -> CompareDone:  # fmt: skip
    """Run every spec of ``controllers`` (``NAME[:PRESET],…``; × every observer of
    ``observers``, ``A,B``) on scenario file ``scenario`` into ``out`` (default
    ``runs/<scenario name>_compare``): one run directory per row, compare.json and the overlay
    figures. ``rerun``/``plots``: None the file's ``output.rerun``/``output.plots``, False off.
    Every row's simulation is built before anything runs or is written."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.interfaces.output import (
        check_replaceable,
        read_summary,
        vehicle_geometry,
        write_json,
        write_run,
    )
    from uvdp_mj.simulation.metrics import clean, holds_station
    from uvdp_mj.studies import study

    specs = study.parse_specs(controllers)
    if len(set(specs)) != len(specs):
        raise UvdpInputError("--controllers: a controller is given twice")
    observers = study.parse_observers(observers)
    sets = list(sets or [])
    base = load_scenario(scenario, overrides=sets)
    scns = derived_rows(scenario, base, specs, observers, sets)
    names = list(scns)
    # every controller's simulation is built before anything runs or is written: a build-time
    # input error in the last one leaves no run directory of the first behind
    prepared = {c: common.build(scn, scenario) for c, scn in scns.items()}
    out = Path(out) if out else Path("runs") / f"{base.scenario.name}_compare"
    check_replaceable(out, "compare.json")  # never write into a directory that is not ours
    common.note_replacing(out, "compare.json")
    plots = base.output.plots and plots is not False
    if plots:
        from uvdp_mj.interfaces.figures import require_matplotlib

        require_matplotlib()
    rerun = base.output.rerun and rerun is not False
    # one vehicle for every controller: its geometry, limits and faults are read once
    geometry = (vehicle_geometry(base) or {}) if (rerun or plots) else None  # {}: none to draw
    results, rows, summaries = {}, [], {}
    for c, scn in scns.items():
        print(f"running {c} ...", file=sys.stderr, flush=True)
        results[c] = common.simulate(scn, scenario, prepared.pop(c))
        run_dir = write_run(results[c], scn, out / _run_dir_name(c), rerun=rerun, plots=plots,
                            geometry=geometry)  # fmt: skip
        summaries[c] = read_summary(run_dir)
        rows.append(_compare_row(c, summaries[c], scn.controller.preset))
        if observers is not None:
            rows[-1]["observer"] = scn.navigation.observer
        est = (summaries[c].get("health") or {}).get("estimate")
        if est is not None:  # a [navigation] run: the observer's health, per sensor
            rows[-1]["estimate"] = est
    figs = []
    if plots:
        from uvdp_mj.interfaces.figures import write_figures

        first, *others = names
        figs = write_figures(
            results[first], out / "figures", compare={c: results[c] for c in others},
            vehicle=geometry, label=first,  # every run by its row's label, the first one too
        )  # fmt: skip
    write_json(out / "compare.json", clean({
        "scenario": base.scenario.name, "controllers": names, "rows": rows,
        "ranks": dict(zip(names, compare_ranks(rows), strict=True)),
        "ranked_on": "watch_circle.p95" if holds_station(base) else "iae_position",
        "passed": all(r["passed"] for r in rows),
        "runs": {c: str(out / _run_dir_name(c)) for c in names},
    }))  # fmt: skip
    return CompareDone(out, names, rows, summaries, plots, figs)


def derived_rows(scenario, base, specs, observers, sets) -> dict:
    """label → the scenario derived for that row (``uvdp_mj.studies.study.derive``: the
    scenario's parameters belong to its own controller, its [expect] limits to the task, every
    row is held to them). A label means what ran: NAME:PRESET that preset, "NAME (scenario)" the
    scenario's own [controller] table; with observers every spec × every observer (an observer
    not the scenario's own drops its [navigation.params] as another controller does). One
    z = ė + λe for every row: the scenario controller's λ."""
    from uvdp_mj.control.controller import get_controller_class
    from uvdp_mj.studies import study

    lam = base.output.z_lambda
    if lam is None:
        lam = (
            get_controller_class(base.controller.name).from_config(dict(base.controller.params)).lam
        )
    scns = {}
    for (name, preset), obs in ((sp, o) for sp in specs for o in (observers or [None])):
        scn = study.derive(scenario, name, preset, sets + [f"output.z_lambda={lam!r}"], obs)
        same = scn.controller == base.controller
        c = study.own_label(name) if same and preset is None else study.spec_label(name, preset)
        if obs is not None:
            c = f"{c} @ {obs}"
        if c in scns:
            raise UvdpInputError(
                f"--controllers: '{c}' is given twice (NAME alone is the scenario's own table)"
            )
        scns[c] = scn
    return scns


def report(done: CompareDone) -> int:
    """Print a finished compare (the ranked table, the estimates, failed checks, warnings,
    files); its exit code."""
    from uvdp_mj.simulation.metrics import bounds_warnings, failed_checks, health_warnings

    rows, out = done.rows, done.out
    print(format_compare(rows))
    if any(r.get("estimate") for r in rows):
        print(format_estimates(rows))
    for c, summ in done.summaries.items():
        for line in failed_checks(summ):
            print(f"{c}: {line}")
        for w in health_warnings(summ.get("health") or {}):
            common.warn(f"{c}: {w}")
        for w in bounds_warnings(summ.get("bounds")):
            common.warn(f"{c}: {w}")
    print(f"compare:   {out / 'compare.json'}")
    for c in done.names:
        print(
            f"run:       {out / _run_dir_name(c)}" + ("   (figures/ inside)" if done.plots else "")
        )
    if done.figures:
        print(f"figures:   {out / 'figures'}/ ({len(done.figures)} PNG)")
    return common.EXIT_OK if done.passed else common.EXIT_FAILED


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
