"""What a run can honour: the physics-step cap, and the recorded rows an output estimate counts.

**Step cap** (scenario validation, every command): ``scenario.duration / sim.timestep`` must be a
finite number of at most ``MAX_STEPS`` = 2**40 (≈ 1.1e12) physics steps — e.g.
``scenario.duration = 1e12`` at 1 ms, or ``sim.timestep = 1e-300``, are refused as bad input
(``UvdpInputError``: one line naming the file and the key, exit 2, nothing written). The key
named is ``sim.timestep`` when the duration alone would be within the cap at the default 1 ms
step, else ``scenario.duration``.

The output-size check (``uvdp run``: the recorded time series within ``MAX_OUTPUT_BYTES`` and the
free disk) counts the record's columns, which the loop's schema declares
(``uvdp_mj.simulation.state.RECORD``), so it lives beside it, in
``uvdp_mj.simulation.output_size``; ``record_rows`` (below) counts its rows.
"""

from __future__ import annotations

import math

from uvdp_mj.core.errors import UvdpInputError

#: the most physics steps one run may take (scenario.duration / sim.timestep)
MAX_STEPS = 2**40
#: the default physics step (s), SimConfig.timestep's default: decides which key is blamed
_DEFAULT_TIMESTEP = 0.001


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
