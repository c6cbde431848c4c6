"""``uvdp run``: one scenario into a run directory (summary, time series, recording, figures)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from uvdp_mj.interfaces.commands import common

NAME = "run"


def register(sub) -> None:
    r = sub.add_parser(NAME, help="run one scenario: summary, timeseries, recording, figures")
    r.add_argument("scenario", help="scenario file (TOML)")
    r.add_argument("--out", help="run directory (default: runs/<scenario name>)")
    common.add_set(r)
    r.add_argument(
        "--rerun", action=argparse.BooleanOptionalAction, default=None,
        help="write recording.rrd (default: the scenario's output.rerun)",
    )  # fmt: skip
    r.add_argument(
        "--plots", action=argparse.BooleanOptionalAction, default=None,
        help="write figures/*.png (default: the scenario's output.plots)",
    )  # fmt: skip
    r.set_defaults(func=cmd)


def cmd(args) -> int:
    done = run_scenario(
        args.scenario, out=args.out, sets=args.set, rerun=args.rerun, plots=args.plots
    )
    return report(done)


@dataclass(frozen=True)
class RunDone:
    """A finished ``uvdp run``: the scenario, its run directory and its summary.json."""

    scenario: object  #: the resolved scenario (``config.scenario.Scenario``)
    out: Path
    summary: dict

    @property
    def passed(self) -> bool:
        return bool(self.summary["passed"])


def run_scenario(scenario, *, out=None, sets=(), rerun=None, plots=None) -> RunDone:
    """Run scenario file ``scenario`` (``--set`` overrides ``sets``) into the run directory
    ``out`` (default ``runs/<scenario name>``), written atomically, its variants
    (``output.compare``) too. ``rerun``/``plots``: write the recording/figures (None: the file's
    ``output.rerun``/``output.plots``). Every simulation is built before any runs: a build-time
    input error leaves nothing behind."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.interfaces.output import check_replaceable, read_summary, stream_run
    from uvdp_mj.simulation.output_size import check_output_fits
    from uvdp_mj.simulation.store import MAX_VIEW_ROWS

    sets = list(sets or [])
    scn = load_scenario(scenario, overrides=sets)
    rerun = scn.output.rerun if rerun is None else bool(rerun)
    plots = scn.output.plots if plots is None else bool(plots)
    if plots:
        from uvdp_mj.interfaces.figures import require_matplotlib

        require_matplotlib()
    out = Path(out) if out else Path("runs") / scn.scenario.name
    check_replaceable(out, "summary.json")  # before any work
    check_output_fits(scn, out, scenario)  # the record fits the cap and the disk
    common.note_replacing(out, "summary.json")
    # the run streams its rows to timeseries.parquet (memory flat in the duration); the variants
    # keep at most MAX_VIEW_ROWS rows each, for the figures
    prepared = common.build(scn, scenario, record="stream")
    note_output_size(scn, prepared)
    others = {}
    for label, extra in scn.output.compare.items():
        v = load_scenario(scenario, overrides=sets + list(extra) + ["output.compare={}"])
        others[label] = (v, common.build(v, scenario, record="stream"))

    def variants():
        return {
            label: common.simulate(v, scenario, b, max_rows=MAX_VIEW_ROWS)
            for label, (v, b) in others.items()
        } or None

    out, _ = stream_run(
        prepared, scn, out, lambda s, sink: common.simulate(scn, scenario, s, sink=sink),
        rerun=rerun, plots=plots, compare=variants,
    )  # fmt: skip
    del prepared
    return RunDone(scn, out, read_summary(out))


def report(done: RunDone) -> int:
    """Print a finished run (its table, warnings, variants, files); its exit code."""
    from uvdp_mj.simulation.metrics import bounds_warnings, format_table, health_warnings

    scn, summary = done.scenario, done.summary
    print(
        f"{scn.scenario.name} — controller {scn.controller.name}, "
        f"{scn.scenario.duration:g} s at {scn.sim.timestep * 1e3:g} ms"
    )
    print(format_table(summary))
    for w in health_warnings(summary.get("health") or {}):
        common.warn(w)
    for w in bounds_warnings(summary.get("bounds")):
        common.warn(w)
    for label, v in summary.get("variants", {}).items():
        ratio = ", ".join("—" if r is None else f"{r:.2f}" for r in v["iae_ratio_vs_main"])
        print(f"{label}: status {v['status']}, IAE ratio vs this run per DOF [{ratio}]")
    print("\n".join(run_paths(done.out, summary)))
    return common.EXIT_OK if done.passed else common.EXIT_FAILED


def run_paths(out: Path, summary: dict) -> list[str]:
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


def note_output_size(scn, prepared) -> None:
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
