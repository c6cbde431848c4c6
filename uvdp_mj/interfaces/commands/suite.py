"""``uvdp suite``: every controller (× every observer) on every scenario of a suite folder, scored
against the anchor (``uvdp_mj.studies.study``), into a leaderboard."""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

from uvdp_mj.interfaces.commands import common

NAME = "suite"


def register(sub) -> None:
    su = sub.add_parser(NAME, help="benchmark suite: every controller on every scenario")
    su.add_argument("dir", nargs="?", help="suite folder (default: scenarios/suite)")
    su.add_argument("--controllers", required=True, help=common.controllers_help("pid:default"))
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
    su.add_argument("--scheduler", help=common.SCHEDULER_HELP)
    su.add_argument("--observers", metavar="A,B", help=common.OBSERVERS_HELP + " on the scenarios "
                    "with [[navigation.sensors]] (the others are skipped, with a printed reason)")  # fmt: skip
    common.add_set(su)
    su.set_defaults(func=cmd)


def cmd(args) -> int:
    done = run_board(
        args.dir, args.controllers, scenarios=args.scenarios, split=args.split,
        observers=args.observers, sets=args.set, out=args.out, workers=args.workers,
        scheduler=args.scheduler, cache=not args.no_cache,
    )  # fmt: skip
    return report(done)


@dataclass(frozen=True)
class SuiteDone:
    """A finished ``uvdp suite``: its output directory and the leaderboard (leaderboard.json)."""

    out: Path
    board: dict


def run_board(folder=None, controllers: str = "", *, scenarios=None, split=None, observers=None,
              sets=(), out=None, workers: int = 1, scheduler=None, cache: bool = True) -> SuiteDone:  # fmt: skip
    """Run the suite of ``folder`` (default the shipped scenarios/suite; only ``scenarios``
    ``A,B`` and ``split``'s if given) for every spec of ``controllers`` (× every observer of
    ``observers``) and the anchor, into ``out`` (default ``runs/suite``): leaderboard.json,
    leaderboard.md and leaderboard.png, written atomically. A progress line (a bar on a
    terminal) per cell on stderr."""
    from uvdp_mj.interfaces.output import check_replaceable
    from uvdp_mj.simulation.metrics import format_health
    from uvdp_mj.studies import study

    common.check_workers(workers)
    folder = Path(folder) if folder else common.SCENARIO_DIR / "suite"
    names = scenarios.split(",") if scenarios else None
    files = study.suite_files(folder, split, names)
    specs = study.parse_specs(controllers)
    observers = study.parse_observers(observers)
    out = Path(out) if out else Path("runs") / "suite"
    check_replaceable(out, "leaderboard.json")  # before any work
    if observers is None:
        n = len(files) * (len(specs) + (study.ANCHOR not in specs))
    else:  # every spec × every observer on the scenarios with sensors, and the anchor
        n = len(study.observer_files(files, sets)[0]) * (len(specs) * len(observers) + 1)
    bar = common.Progress(max(n, 1), "cell", "suite")

    def progress(done, total, row):
        label = study.row_label(row)
        cached = ", cached" if row.get("cached") else ""
        health = format_health(row.get("health") or {})
        bar.update(1, f"last: {row['scenario']} {label} {row['status']}{cached}, {health}")

    try:
        board = study.run_suite(
            files, specs, observers=observers, workers=workers, scheduler=scheduler,
            sets=list(sets or []), progress=progress, cache=cache,
        )  # fmt: skip
    finally:
        bar.close()
    board["suite"] = str(folder.resolve())
    for sk in board.get("skipped", []):
        print(f"uvdp: skipped {sk['file']}: {sk['reason']}", file=sys.stderr)
    write_board(board, out)
    return SuiteDone(out, board)


def write_board(board: dict, out: Path) -> None:
    """leaderboard.json, leaderboard.md and leaderboard.png, staged and swapped in together."""
    from uvdp_mj.interfaces.output import staged_dir, write_json
    from uvdp_mj.simulation.metrics import clean
    from uvdp_mj.studies import study

    md = study.format_leaderboard(board)
    with staged_dir(out, "leaderboard.json") as tmp:
        write_json(tmp / "leaderboard.json", clean(board))
        (tmp / "leaderboard.md").write_text(md)
        try:
            study.leaderboard_figure(board, tmp / "leaderboard.png")
        except ImportError:
            common.warn("no matplotlib: leaderboard.png not written")


def report(done: SuiteDone) -> int:
    """Print the ranking per split, the score's definition and the unhealthy cells; the exit
    code (1 if a cell diverged or failed to run)."""
    from uvdp_mj.simulation.result import RUN_FAILED
    from uvdp_mj.studies import study

    board, out = done.board, done.out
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
        common.warn(line)
    print(f"leaderboard: {out / 'leaderboard.json'}  ({out / 'leaderboard.md'})")
    failed = any(r["run_status"] in RUN_FAILED for r in board["rows"])
    return common.EXIT_FAILED if failed else common.EXIT_OK
