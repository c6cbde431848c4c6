"""What a run's recorded time series would weigh, and the check that it fits (``uvdp run``).

The estimate is rows × columns × 8 bytes (float64, i.e. before ``timeseries.parquet``'s
compression, which saves ≈ 40 % on the paper case: an upper bound on the file): rows = the
recorded steps at ``output.decimation`` (``config.limits.record_rows``), columns = the record of
``state.RECORD`` with the model's thrusters, the scenario's tether (3 + 6 + 3(segments + 1)) and
navigation (25) columns, and no controller internals (so the estimate is a lower bound). It must
be at most ``MAX_OUTPUT_BYTES`` (64 GiB) and at most the free space of the file system that will
hold the run directory (``shutil.disk_usage``); else bad input (``UvdpInputError``: one line naming
the file and the key, exit 2, nothing written).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from uvdp_mj.config.limits import record_rows
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation.state import record_columns, record_of

#: the largest recorded time series a run may write (bytes, the estimate of ``output_bytes``)
MAX_OUTPUT_BYTES = 64 * 2**30


def tether_nodes(scn) -> int:
    """The tether's nodes (segments + 1) of a scenario, 0 without a [plant.tether]."""
    tether = getattr(scn.plant, "tether", None)
    return 0 if tether is None else tether.segments + 1


def has_navigation(scn) -> bool:
    return getattr(scn, "navigation", None) is not None


def output_columns(scn, n_thrusters: int, n_internals: int = 0) -> int:
    """The record's columns of a scenario (state.record_columns with its tether and navigation)."""
    return record_columns(n_thrusters, n_internals, tether_nodes(scn), has_navigation(scn))


def tether_columns(scn) -> int:
    """The record columns of a [plant.tether] (state.RECORD's "tether" rows), 0 without one."""
    n = tether_nodes(scn)
    return sum(c.columns(0, n) for c in record_of("tether")) if n else 0


def output_bytes(scn, n_thrusters: int, n_internals: int = 0) -> int:
    """The estimated size (bytes, float64) of a scenario's recorded time series."""
    n_steps = round(scn.scenario.duration / scn.sim.timestep)
    rows = record_rows(n_steps, scn.output.decimation)
    return rows * output_columns(scn, n_thrusters, n_internals) * 8


def _free_bytes(out_dir: Path) -> int:
    p = Path(out_dir).resolve()
    while not p.exists() and p != p.parent:  # the nearest existing ancestor's file system
        p = p.parent
    return shutil.disk_usage(p).free


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_output_fits(scn, out_dir: Path, file: str, n_thrusters: int | None = None) -> int:
    """Refuse a run whose recorded time series would exceed ``MAX_OUTPUT_BYTES`` or the free
    space where ``out_dir`` is to be written; returns the estimate (bytes)."""
    if n_thrusters is None:
        from uvdp_mj.physics.vehicle import load_model

        try:
            n_thrusters = int(load_model(scn.vehicle.model).nu)
        except UvdpInputError:  # a bad model: the build reports it, naming the scenario too
            n_thrusters = 0
    size = output_bytes(scn, n_thrusters)
    n_steps = round(scn.scenario.duration / scn.sim.timestep)
    what = (
        f"the recorded time series would be ≈ {_gb(size)} "
        f"({record_rows(n_steps, scn.output.decimation)} rows × "
        f"{output_columns(scn, n_thrusters)} columns × 8 bytes at output.decimation = "
        f"{scn.output.decimation})"
    )
    hint = "shorten the duration or raise output.decimation"
    if size > MAX_OUTPUT_BYTES:
        raise UvdpInputError(
            f"{file}: scenario.duration: {what}, more than the cap of "
            f"{_gb(MAX_OUTPUT_BYTES)}; {hint}"
        )
    free = _free_bytes(out_dir)
    if size > free:
        raise UvdpInputError(
            f"{file}: scenario.duration: {what}, more than the {_gb(free)} free on the file "
            f"system of {out_dir}; {hint}"
        )
    return size
