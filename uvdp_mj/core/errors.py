"""Exceptions with a user-facing meaning (the CLI maps them to exit codes)."""


class UvdpInputError(Exception):
    """Bad input: a file, key or value the user must fix. The CLI prints one line and exits 2."""


class ModelError(UvdpInputError):
    """The MJCF model cannot be used as a vehicle (missing file, no thrusters, rank-deficient TAM, ...)."""
