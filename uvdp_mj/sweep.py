"""Monte-Carlo sweeps: one scenario run per sample, in-process, in a process pool or on a Dask
cluster; rows for results.parquet and the statistics of aggregate.json (``uvdp sweep``).

The sweep file's schema and the sampling are in ``uvdp_mj.scenario`` (SweepConfig.draw): each
sample carries its own seed, so a row depends only on (sweep seed, sample index).
"""

from __future__ import annotations

import json
from typing import Any

from uvdp_mj.errors import UvdpInputError

#: per-DOF metrics flattened into results.parquet columns as <metric>_<dof>
_SWEEP_PER_DOF = ("final_pose_error", "iae", "rms_error", "settling_time")
_SWEEP_SCALARS = ("max_abs_thrust", "thrust_energy", "thrust_tv", "n_steps", "wall_time")


def sweep_sample(base: str, overrides: dict, index: int, columns: tuple[str, ...] = ()) -> dict:
    """Run one sample of a sweep (in a worker process): the results.parquet row.

    ``columns``: the sampled keys recorded in the row. A sample whose sampled values are invalid
    (e.g. a negative scale drawn from a normal) is not fatal: its row has status ``"invalid"``
    and the message in ``error``.
    """
    from uvdp_mj.metrics import summarize
    from uvdp_mj.scenario import DOF_NAMES, load_scenario

    row: dict[str, Any] = {"index": index, "seed": overrides.get("scenario.seed")}
    row.update({k: overrides.get(k) for k in columns})
    try:
        scn = load_scenario(base, overrides=overrides)
        from uvdp_mj import sim

        s = summarize(sim.run(scn), scn)
    except UvdpInputError as exc:
        msg = str(exc)
        if not msg.startswith(str(base)):
            msg = f"{base}: {msg}"
        row.update(status="invalid", passed=False, error=msg)
        return row
    row.update(status=s["status"], passed=s["passed"], error="")
    for key in _SWEEP_PER_DOF:
        for j, dof in enumerate(DOF_NAMES):
            row[f"{key}_{dof}"] = s[key][j]
    row["z_settle_time"] = s["z_settle_time"]["max"]
    for key in _SWEEP_SCALARS:
        row[key] = s.get(key)
    return row


def aggregate(rows: list[dict], params: list[str]) -> dict:
    """aggregate.json: status counts, pass rate and statistics of every numeric metric column."""
    import numpy as np

    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    skip = {"index", "seed", "passed", *params}
    stats = {}
    numeric = [k for k in rows[0] if k not in skip] if rows else []
    for key in numeric:
        vals = [r.get(key) for r in rows]
        if not all(v is None or isinstance(v, int | float) for v in vals):
            continue
        x = np.array([v for v in vals if v is not None], dtype=float)
        x = x[np.isfinite(x)]
        stats[key] = {"count": int(x.size)}
        if x.size:
            stats[key].update(
                mean=x.mean(), std=x.std(), min=x.min(), p05=np.percentile(x, 5),
                p50=np.median(x), p95=np.percentile(x, 95), max=x.max(),
            )  # fmt: skip
    n = len(rows)
    return {
        "samples": n,
        "status_counts": counts,
        "pass_rate": sum(bool(r["passed"]) for r in rows) / n if n else None,
        "metrics": stats,
    }


def parquet_table(rows: list[dict], columns: list[str]):
    """rows → a pyarrow Table; a sampled column of mixed ints/floats becomes float, of mixed
    kinds (e.g. strings and numbers from a ``choice``) becomes strings."""
    import pyarrow as pa

    from uvdp_mj.metrics import clean

    rows = clean(rows)
    for key in columns:
        vals = [r.get(key) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if kinds <= {int, float} and len(kinds) > 1:
            conv = float
        elif len(kinds) > 1 or kinds & {list, dict}:
            conv = json.dumps if kinds & {list, dict} else str
        else:
            continue
        for r in rows:
            if r.get(key) is not None:
                r[key] = conv(r[key])
    return pa.Table.from_pylist(rows)


def run_samples(base: str, campaign: list[tuple[int, dict]], workers, scheduler, columns):
    """Yield rows as samples finish: in-process (1 worker), a process pool, or a Dask cluster."""
    jobs = [(base, ov, i, tuple(columns)) for i, ov in campaign]
    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise UvdpInputError("--scheduler: needs Dask: pip install 'uvdp-mj[dask]'") from None
        # the base scenario and its model must be readable at the same path on every worker
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TimeoutError) as exc:
            raise UvdpInputError(f"--scheduler: cannot connect to {scheduler}: {exc}") from None
        with client:
            futures = client.map(sweep_sample, *zip(*jobs, strict=True), pure=False)
            for fut in as_completed(futures):
                yield fut.result()
        return
    if workers <= 1:
        for job in jobs:
            yield sweep_sample(*job)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(sweep_sample, *job) for job in jobs]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
