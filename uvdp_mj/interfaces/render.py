"""Draw a streamed run's recording and figures in a child process (``python -m uvdp_mj.interfaces.render``).

Why a process of its own: the run's process holds numba/llvmlite (≈ 130 MiB), scipy and MuJoCo by
the end of the loop; drawing then adds rerun (≈ 50–70 MiB), matplotlib (≈ 30–40 MiB) and the
12 000-row view on top, which took a 24 h soak's peak RSS to 468–658 MiB. A child that imports only
numpy, pyarrow, rerun and matplotlib draws the same files from ``timeseries.parquet`` at ≈ 200 MiB,
and the run's peak is the larger of the two processes' instead of their sum. ``output.stream_run``
uses it; ``summary.json`` records both peaks (``peak_rss_bytes`` is the larger).

Protocol: the parent pickles a job {like, rerun, plots, geometry, compare} into
``<run>/.render_job.pkl`` (``like``: the run's Result — a streamed Result holds two rows;
``compare``: the ``[output] compare`` variants, ≤ 12 000 rows each, overlaid); the child reads
the strided view from the store, writes ``recording.rrd`` and ``figures/``, and answers in
``<run>/.render_out.json`` {files, peak_rss_bytes}. Any failure of the child makes the parent draw
in its own process (same files), with a warning.
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
from pathlib import Path

JOB = ".render_job.pkl"
OUT = ".render_out.json"


def draw(tmp: Path, view, *, rerun: bool, plots: bool, geometry, compare=None) -> dict:
    """Write the recording and the figures of ``view`` into ``tmp``; {"recording": …, "figures": […]}."""
    from uvdp_mj.simulation import store

    files: dict = {}
    # the navigation measurement tables (written before drawing; {} without [navigation])
    meas = store.read_measurement_tables(tmp) if (rerun or plots) else {}
    if rerun:
        from uvdp_mj.interfaces.rerun_sink import write_recording

        write_recording(view, tmp / "recording.rrd", vehicle_geometry=geometry, measurements=meas)
        files["recording"] = "recording.rrd"
        store.release_memory()
    if plots:
        from uvdp_mj.interfaces.figures import write_figures

        figs = write_figures(view, tmp / "figures", compare=compare, vehicle=geometry,
                             measurements=meas)  # fmt: skip
        files["figures"] = [f"figures/{p.name}" for p in figs]
    return files


def draw_in_child(tmp: Path, like, *, rerun: bool, plots: bool, geometry, compare=None) -> dict:
    """Run ``draw`` in a child process; returns {files, peak_rss_bytes}. Raises RuntimeError with
    the child's last error line on failure (the caller then draws in-process)."""
    tmp = Path(tmp)
    job = {"like": like, "rerun": rerun, "plots": plots, "geometry": geometry, "compare": compare}
    with open(tmp / JOB, "wb") as f:
        pickle.dump(job, f, protocol=pickle.HIGHEST_PROTOCOL)
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "uvdp_mj.interfaces.render", str(tmp)],
            capture_output=True, text=True, check=False,
        )  # fmt: skip
        if proc.returncode != 0 or not (tmp / OUT).is_file():
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"the drawing process failed (exit {proc.returncode}): {last}")
        return json.loads((tmp / OUT).read_text())
    finally:
        for name in (JOB, OUT):
            (tmp / name).unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    (arg,) = sys.argv[1:] if argv is None else argv
    tmp = Path(arg)
    with open(tmp / JOB, "rb") as f:
        job = pickle.load(f)  # noqa: S301 - written by our parent, in the run's own staging folder
    from uvdp_mj.simulation import store

    view = store.read_result(tmp, like=job["like"])
    store.release_memory()
    files = draw(tmp, view, rerun=job["rerun"], plots=job["plots"], geometry=job["geometry"],
                 compare=job.get("compare"))  # fmt: skip
    out = {"files": files, "peak_rss_bytes": store.peak_rss_bytes()}
    (tmp / OUT).write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
