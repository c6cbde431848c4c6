"""What a run can honour: the physics-step cap and the size of the recorded time series.

Two checks, both refusing the input as bad input (``UvdpInputError``: one line naming the file
and the key, exit 2, nothing written):

* **Step cap** (scenario validation, every command): ``scenario.duration / sim.timestep`` must be
  a finite number of at most ``MAX_STEPS`` = 2**40 (≈ 1.1e12) physics steps — e.g.
  ``scenario.duration = 1e12`` at 1 ms, or ``sim.timestep = 1e-300``, are refused. The key named
  is ``sim.timestep`` when the duration alone would be within the cap at the default 1 ms step,
  else ``scenario.duration``.
* **Output size** (``uvdp run``, once the run directory is known): the recorded time series is
  estimated as rows × columns × 8 bytes (float64, i.e. before ``timeseries.parquet``'s
  compression, which saves ≈ 40 % on the paper case: an upper bound on the file), rows = the recorded steps at
  ``output.decimation`` (``record_rows``), columns = the record layout of
  ``uvdp_mj.simulation.loop.record_layout`` with the model's thrusters and no controller internals (so the
  estimate is a lower bound). It must be at most ``MAX_OUTPUT_BYTES`` (64 GiB) and at most the
  free space of the file system that will hold the run directory (``shutil.disk_usage``).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError

#: the most physics steps one run may take (scenario.duration / sim.timestep)
MAX_STEPS = 2**40
#: the largest recorded time series a run may write (bytes, the estimate of ``output_bytes``)
MAX_OUTPUT_BYTES = 64 * 2**30
#: the default physics step (s), SimConfig.timestep's default: decides which key is blamed
_DEFAULT_TIMESTEP = 0.001
#: 6-column arrays of the record (uvdp_mj.simulation.loop.REC_6)
_N_REC6 = 13


def check_steps(duration: float, timestep: float, file: str) -> None:
    """Refuse a step count that overflows or exceeds ``MAX_STEPS`` (one line naming the key)."""
    steps = duration / timestep
    if math.isfinite(steps) and steps <= MAX_STEPS:
        return
    key = "sim.timestep" if duration / _DEFAULT_TIMESTEP <= MAX_STEPS else "scenario.duration"
    raise UvdpInputError(
        f"{file}: {key}: scenario.duration = {duration:g} s at sim.timestep = {timestep:g} s is "
        f"{steps:.3g} physics steps, more than the cap of 2**40 ≈ {MAX_STEPS:.3g}"
    )


def record_rows(n_steps: int, decimation: int) -> int:
    """Rows of the record: every decimation-th step from step 0, plus the final state."""
    return n_steps // decimation + 1 + (1 if n_steps % decimation else 0)


def record_columns(n_thrusters: int, n_internals: int = 0) -> int:
    """Columns of the record (uvdp_mj.simulation.loop.record_layout): t, 13 six-column arrays, three
    per-thruster arrays, fluid velocity (3), wave elevation (1), controller internals."""
    return 1 + 6 * _N_REC6 + 3 * n_thrusters + 4 + n_internals


def output_bytes(scn, n_thrusters: int, n_internals: int = 0) -> int:
    """The estimated size (bytes, float64) of a scenario's recorded time series."""
    n_steps = round(scn.scenario.duration / scn.sim.timestep)
    rows = record_rows(n_steps, scn.output.decimation)
    return rows * (record_columns(n_thrusters, n_internals) + tether_columns(scn)) * 8


def tether_columns(scn) -> int:
    """The record columns of a [plant.tether] (loop._tether_layout): 3 + 6 + 3(segments + 1)."""
    tether = getattr(scn.plant, "tether", None)
    return 0 if tether is None else 9 + 3 * (tether.segments + 1)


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
        f"({record_rows(n_steps, scn.output.decimation)} rows × {record_columns(n_thrusters)} "
        f"columns × 8 bytes at output.decimation = {scn.output.decimation})"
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
