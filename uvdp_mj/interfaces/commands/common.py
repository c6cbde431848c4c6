"""What the commands share: exit codes, progress on stderr, building and running one scenario
with its input errors naming the file, the ``--set`` option."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from uvdp_mj.core.data import scenarios_dir
from uvdp_mj.core.errors import UvdpInputError, with_file

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141
SCENARIO_DIR = scenarios_dir()
#: the progress bar appears only once a run has taken this long (wall seconds)
PROGRESS_DELAY = 2.0
#: with stderr not a terminal, sweep/suite/tune say how far they are at most this many times
PLAIN_PROGRESS_LINES = 10

OBSERVERS_HELP = (
    "comma-separated observers (truth, passive, ekf): run every controller with every observer "
    "(navigation.observer; rows NAME[:PRESET] @ OBSERVER)"
)
SCHEDULER_HELP = "Dask scheduler address (default: local processes)"


def controllers_help(example: str) -> str:
    return (
        "comma-separated NAME[:PRESET], pkg.mod:Class[:PRESET] or path/to/file.py:Class[:PRESET], "
        f"e.g. {example}"
    )


def add_set(sp: argparse.ArgumentParser) -> None:
    sp.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key (VALUE parsed as TOML, never evaluated); repeatable",
    )  # fmt: skip


def check_workers(workers: int) -> None:
    if workers < 1:
        raise UvdpInputError("--workers: must be >= 1")


def run_progress(scn):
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


class Progress:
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


def build(scn, source, record: str = "memory") -> Any:
    """sim.build, its input errors naming the scenario file (nothing has been written yet)."""
    from uvdp_mj.simulation import sim

    try:
        return sim.build(scn, record=record)
    except UvdpInputError as exc:
        raise UvdpInputError(with_file(exc, source)) from None


def simulate(scn, source, prepared=None, *, sink=None, max_rows=None) -> Any:
    """Build (unless ``prepared``) and run one scenario, with a progress bar on a terminal.

    sink: the streamed run's sink (``sim.execute``); max_rows: keep at most that many rows in
    memory (``sim.execute_strided``), for a ``record="stream"`` build."""
    from uvdp_mj.simulation import loop, sim

    prepared = prepared if prepared is not None else build(scn, source)
    if not loop.compiled_loop_cached(prepared.loop):
        print(
            "uvdp: compiling the closed loop for this run's features (first run after installing "
            "or changing a source: ≈ 25 s of CPU time, ≈ 60 s with [navigation] and a tether; "
            "cached afterwards) …",
            file=sys.stderr,
            flush=True,
        )
    cb, bar = run_progress(scn)
    try:
        if max_rows is not None:
            return sim.execute_strided(prepared, max_rows, progress=cb)
        return sim.execute(prepared, progress=cb, sink=sink)
    except UvdpInputError as exc:
        raise UvdpInputError(with_file(exc, source)) from None
    finally:
        if bar is not None:
            bar.close()


def note_replacing(out: Path, marker: str) -> None:
    if (out / marker).exists():
        print(
            f"uvdp: {out}: an earlier output is there; it is replaced when this run completes",
            file=sys.stderr,
        )


def warn(line: str) -> None:
    print(f"uvdp: warning: {line}", file=sys.stderr)
