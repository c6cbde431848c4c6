"""Exceptions with a user-facing meaning (the CLI maps them to exit codes)."""


class UvdpInputError(Exception):
    """Bad input: a file, key or value the user must fix. The CLI prints one line and exits 2."""


class ModelError(UvdpInputError):
    """The MJCF model cannot be used as a vehicle (missing file, no thrusters, rank-deficient TAM, ...)."""


def with_file(exc: Exception, path) -> str:
    """The message of ``exc`` naming the file ``path`` first (unless it already does): the one
    line of an input error is ``<file>: <key>: <message>``."""
    msg = str(exc)
    if path is not None and not msg.startswith(str(path)):
        msg = f"{path}: {msg}"
    return msg
