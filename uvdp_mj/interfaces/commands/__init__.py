"""The commands of ``uvdp``, one module per command.

Each module has ``NAME``, ``register(subparsers)`` (its parser, with ``func`` = its ``cmd``) and
``cmd(args) -> exit code``, which parses, calls one library function and prints
(``uvdp_mj.interfaces.cli`` is the shell that registers them). ``COMMANDS`` is the registry, in
the order of ``uvdp --help``; a new command is a module here and one entry below.
"""

from uvdp_mj.interfaces.commands import (
    bench,
    compare,
    export,
    init,
    keys,
    listing,
    model,
    run,
    suite,
    sweep,
    tune,
)

COMMANDS = (run, compare, sweep, suite, tune, model, bench, export, init, listing, keys)
