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
    # per expectation: did this sample fail it (aggregate.json: failure rate, Wilson interval)
    for e in s.get("expectations", []):
        row[FAILED + e["name"].replace(".", "_")] = not e["passed"]
    for key in _SWEEP_PER_DOF:
        for j, dof in enumerate(DOF_NAMES):
            row[f"{key}_{dof}"] = s[key][j]
    row["z_settle_time"] = s["z_settle_time"]["max"]
    for key in _SWEEP_SCALARS:
        row[key] = s.get(key)
    return row


#: row columns "failed_<expectation>" (e.g. failed_final_pose_error_x): the sample failed that limit
FAILED = "failed_"
#: the standard normal quantile of a two-sided 95 % interval, Φ⁻¹(0.975)
Z95 = 1.959963984540054


def wilson_interval(failures: int, n: int, z: float = Z95) -> tuple[float, float] | None:
    """The Wilson score interval of a binomial proportion failures/n (None if n = 0)."""
    if n == 0:
        return None
    p = failures / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z / den * (p * (1.0 - p) / n + z * z / (4 * n * n)) ** 0.5
    return max(0.0, centre - half), min(1.0, centre + half)


def _rate(failures: int, n: int) -> dict:
    return {"failures": failures, "runs": n, "rate": failures / n if n else None,
            "wilson95": wilson_interval(failures, n)}  # fmt: skip


def aggregate(rows: list[dict], params: list[str]) -> dict:
    """aggregate.json: status counts, pass rate, a failure rate with its Wilson 95 % interval per
    expectation, and statistics of the absolute value |x| of every numeric metric column (a
    final pose error of −0.2 m counts as 0.2 m): count, mean, std (population), min, p05, p25,
    p50, p75, p95, max over the finite values."""
    import numpy as np

    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    skip = {"index", "seed", "passed", *params}
    stats = {}
    keys = list(dict.fromkeys(k for r in rows for k in r))
    numeric = [k for k in keys if k not in skip and not k.startswith(FAILED)]
    for key in numeric:
        vals = [r.get(key) for r in rows]
        if not all(v is None or isinstance(v, int | float) for v in vals):
            continue
        if any(isinstance(v, bool) for v in vals):
            continue
        x = np.abs(np.array([v for v in vals if v is not None], dtype=float))
        x = x[np.isfinite(x)]
        stats[key] = {"count": int(x.size)}
        if x.size:
            q = np.percentile(x, [5, 25, 50, 75, 95])
            stats[key].update(
                mean=x.mean(), std=x.std(), min=x.min(), p05=q[0], p25=q[1], p50=q[2],
                p75=q[3], p95=q[4], max=x.max(),
            )  # fmt: skip
    # failure rate per expectation over the samples that ran it (an invalid sample runs none)
    failures = {}
    for key in keys:
        if key.startswith(FAILED):
            flags = [bool(r[key]) for r in rows if r.get(key) is not None]
            failures[key.removeprefix(FAILED)] = _rate(sum(flags), len(flags))
    n = len(rows)
    n_passed = sum(bool(r["passed"]) for r in rows)
    return {
        "samples": n,
        "status_counts": counts,
        "pass_rate": n_passed / n if n else None,
        # every sample, an invalid one included, fails or passes as a whole
        "failure_rate": _rate(n - n_passed, n),
        "failure_rates": failures,
        "metrics_of": "|value|",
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


def _sweep_job(job: tuple) -> dict:
    return sweep_sample(*job)


def run_samples(base: str, campaign: list[tuple[int, dict]], workers, scheduler, columns):
    """Yield rows as samples finish: in-process (1 worker), a process pool, or a Dask cluster
    (``uvdp_mj.study.map_jobs``, the one pool/cluster runner). The base scenario and its model must
    be readable at the same path on every Dask worker."""
    from uvdp_mj.study import map_jobs

    jobs = [(base, ov, i, tuple(columns)) for i, ov in campaign]
    for _, row in map_jobs(_sweep_job, jobs, workers, scheduler):
        yield row


# -- resume: a journal of finished samples -------------------------------------------------------
def sample_hash(scn) -> str:
    """The identity of a sample: sha256 of its resolved scenario (defaults filled in, the base's
    path and every override applied) as canonical JSON. Same hash, same run."""
    import hashlib

    from uvdp_mj.metrics import clean
    from uvdp_mj.scenario import scenario_to_dict

    text = json.dumps(clean(scenario_to_dict(scn)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def journal_path(out) -> Any:
    """The journal of a sweep writing ``out``: a hidden sibling ``.<name>.rows.jsonl``."""
    from pathlib import Path

    out = Path(out).resolve()
    return out.parent / f".{out.name}.rows.jsonl"


def read_journal(path) -> dict[str, dict]:
    """hash → row of every complete line (a line cut short by a crash is ignored)."""
    done: dict[str, dict] = {}
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return done
    for line in text.splitlines():
        try:
            rec = json.loads(line)
            done[rec["hash"]] = rec["row"]
        except (ValueError, KeyError, TypeError):
            continue
    return done


class Journal:
    """Appends one JSON line {hash, row} per finished sample, flushed and fsynced as it comes:
    an interrupted sweep loses at most the samples in flight."""

    def __init__(self, path):
        self.path = path
        self._fh = None  # opened at the first row: a call that runs nothing leaves no file

    def append(self, digest: str, row: dict) -> None:
        import os

        from uvdp_mj.metrics import clean

        if self._fh is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = self.path.open("a", encoding="utf-8")
        self._fh.write(json.dumps({"hash": digest, "row": clean(row)}) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
