"""``uvdp sweep``: a Monte-Carlo campaign over scenario keys (``uvdp_mj.studies.sweep``), or one
of its samples as ``uvdp run`` of its command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uvdp_mj.interfaces.commands import common

NAME = "sweep"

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


def register(sub) -> None:
    s = sub.add_parser(
        NAME,
        help="Monte-Carlo campaign over scenario keys",
        description="Run a base scenario once per sample, with keys drawn from distributions;\n"
        "write results.parquet (one row per sample) and aggregate.json (|value| statistics,\n"
        "failure rates with Wilson 95 % intervals) into the output directory.",
        epilog=SWEEP_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument("sweep_file", help="sweep file (TOML), e.g. scenarios/sweeps/*_sweep.toml")
    s.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    s.add_argument("--scheduler", help=common.SCHEDULER_HELP)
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
    s.set_defaults(func=cmd)


def cmd(args) -> int:
    from uvdp_mj.studies import sweep

    if args.sample is not None:  # one sample, exactly as `uvdp run` of its command
        return run_sample(args)
    bar = None

    def progress(done: int, total: int, name: str) -> None:
        nonlocal bar
        if bar is None:
            bar = common.Progress(total, "sample", name)
        bar.update(done - bar.n)

    try:
        c = sweep.run_campaign(
            args.sweep_file, sets=args.set, out=args.out, workers=args.workers,
            scheduler=args.scheduler, progress=progress,
        )  # fmt: skip
    finally:
        if bar is not None:
            bar.close()
    return report(c)


def run_sample(args) -> int:
    """``--sample I``: that sample's ``uvdp run`` (its command on stderr), into a run directory."""
    from uvdp_mj.config.scenario import toml_repr
    from uvdp_mj.interfaces.commands import run
    from uvdp_mj.studies import sweep

    base, ov, name = sweep.sample_overrides(args.sweep_file, args.sample, args.set, args.workers)
    out = Path(args.out) if args.out else Path("runs") / f"{name}_sample_{args.sample}"
    print(f"sample {args.sample}: {sweep.run_command(base, ov, out)}", file=sys.stderr)
    done = run.run_scenario(
        base, out=out, sets=[f"{k}={toml_repr(v, basic=True)}" for k, v in ov.items()],
        rerun=False if args.no_rerun else None, plots=False if args.no_plots else None,
    )  # fmt: skip
    return run.report(done)


def report(c) -> int:
    """Print a finished campaign (``uvdp_mj.studies.sweep.Campaign``); its exit code."""
    from uvdp_mj.studies.sweep import summary_lines

    agg, out = c.aggregate, c.out
    counts = ", ".join(f"{k}: {v}" for k, v in sorted(agg["status_counts"].items()))
    print(f"{c.name}: {len(c.rows)} samples of {c.base.name} in {c.wall_time:.1f} s ({counts})")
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
    return common.EXIT_OK if c.passed else common.EXIT_FAILED
