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
import os
import re
import sys
import warnings

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces.commands import COMMANDS

# the names the commands share, kept here for the importers of the shell (tests, tools)
from uvdp_mj.interfaces.commands.common import (  # noqa: F401
    EXIT_BROKEN_PIPE,
    EXIT_FAILED,
    EXIT_INPUT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    OBSERVERS_HELP,
    PLAIN_PROGRESS_LINES,
    PROGRESS_DELAY,
    SCENARIO_DIR,
)
from uvdp_mj.interfaces.commands.common import Progress as _Progress  # noqa: F401
from uvdp_mj.interfaces.commands.common import build as _build  # noqa: F401
from uvdp_mj.interfaces.commands.common import simulate as _simulate  # noqa: F401
from uvdp_mj.interfaces.commands.compare import compare_ranks, format_compare  # noqa: F401
from uvdp_mj.interfaces.commands.listing import list_scenarios, scenario_folders  # noqa: F401
from uvdp_mj.interfaces.commands.run import note_output_size as _note_output_size  # noqa: F401
from uvdp_mj.interfaces.commands.sweep import SWEEP_EPILOG  # noqa: F401


class _Parser(argparse.ArgumentParser):
    """argparse with bad usage reported as exit 2 in the one-line format."""

    def error(self, message: str):
        raise UvdpInputError(f"{message} (see {self.prog} --help)")


def _version_line() -> str:
    from importlib.metadata import PackageNotFoundError, version

    def v(dist: str) -> str:
        try:
            return version(dist)
        except PackageNotFoundError:
            return "not installed"

    return f"uvdp-mj {v('uvdp-mj')} (mujoco {v('mujoco')}, numba {v('numba')}, rerun-sdk {v('rerun-sdk')})"


def build_parser() -> argparse.ArgumentParser:
    """The ``uvdp`` parser: one sub-parser per registered command (``commands.COMMANDS``)."""
    p = _Parser(prog="uvdp", description="MuJoCo testbed for dynamic positioning of an ROV.")
    p.add_argument("--version", action="version", version=_version_line())
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in COMMANDS:
        command.register(sub)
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
