"""Monte-Carlo sweeps: one scenario run per sample, in-process, in a process pool or on a Dask
cluster; rows for results.parquet and the statistics of aggregate.json (``uvdp sweep``).

The sweep file's schema and the sampling are in ``uvdp_mj.config.scenario`` (SweepConfig.draw): each
sample carries its own seed, so a row depends only on (sweep seed, sample index).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uvdp_mj.core.errors import UvdpInputError, with_file

#: per-DOF metrics flattened into results.parquet columns as <metric>_<dof>
_SWEEP_PER_DOF = ("final_pose_error", "iae", "rms_error", "settling_time")
_SWEEP_SCALARS = ("max_abs_thrust", "thrust_energy", "thrust_tv", "n_steps", "wall_time")


def sweep_sample(base: str, overrides: dict, index: int, columns: tuple[str, ...] = ()) -> dict:
    """Run one sample of a sweep (in a worker process): the results.parquet row.

    ``columns``: the sampled keys recorded in the row. A sample whose sampled values are invalid
    (e.g. a negative scale drawn from a normal) is not fatal: its row has status ``"invalid"``
    and the message in ``error``.
    """
    import warnings

    from uvdp_mj.config.scenario import DOF_NAMES, load_scenario
    from uvdp_mj.simulation.metrics import summarize

    row: dict[str, Any] = {"index": index, "seed": overrides.get("scenario.seed")}
    row.update({k: overrides.get(k) for k in columns})
    # a worker's warnings go into the row (`uvdp sweep` shows each once when it validates the
    # campaign), not to the worker's stderr
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            scn = load_scenario(base, overrides=overrides)
            from uvdp_mj.simulation import sim

            s = summarize(sim.run(scn), scn)
        except UvdpInputError as exc:
            msg = str(exc)
            if not msg.startswith(str(base)):
                msg = f"{base}: {msg}"
            row.update(status="invalid", passed=False, error=msg)
            return row
    said = dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, UserWarning))
    row.update(status=s["status"], passed=s["passed"], error="", warnings=" | ".join(said))
    # per expectation: did this sample fail it (aggregate.json: failure rate, Wilson interval)
    for e in s.get("expectations", []):  # a passive DOF's limit is reported, never failed
        row[FAILED + e["name"].replace(".", "_")] = not e["passed"] and not e.get("passive")
    for key in _SWEEP_PER_DOF:
        for j, dof in enumerate(DOF_NAMES):
            row[f"{key}_{dof}"] = s[key][j]
    row["z_settle_time"] = s["z_settle_time"]["max"]
    for key in _SWEEP_SCALARS:
        row[key] = s.get(key)
    row.update(steady_state_columns(s.get("steady_state")))
    h = s.get("health") or {}  # uvdp_mj.simulation.metrics.health: one column per verdict
    for key in ("chatter", "chatter_index", "saturation_share", "within_tolerance"):
        row[f"health_{key}"] = h.get(key)
    return row


def steady_state_columns(ss: dict | None) -> dict[str, Any]:
    """The steady-state block (summary.json ``steady_state``) as row columns: watch_circle_p50,
    watch_circle_p95, watch_circle_max (m), heading_band_p95, heading_band_max (deg),
    steady_rms_<dof> and steady_max_<dof> (m, deg); None where the window had no sample."""
    from uvdp_mj.config.scenario import DOF_NAMES

    ss = ss or {}
    wc, hb = ss.get("watch_circle") or {}, ss.get("heading_band") or {}
    out: dict[str, Any] = {f"watch_circle_{k}": wc.get(k) for k in ("p50", "p95", "max")}
    out |= {f"heading_band_{k}": hb.get(k) for k in ("p95", "max")}
    for key in ("rms", "max"):
        vals = ss.get(key) or [None] * 6
        out |= {f"steady_{key}_{d}": vals[j] for j, d in enumerate(DOF_NAMES)}
    return out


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


#: the metrics the end-of-run summary of ``uvdp sweep`` prints (``summary_lines``): every DOF's
#: final error (a pitch failure shows), the z settle time, the largest thrust and the steady
#: state's watch circle p95
SUMMARY_METRICS = (
    *(f"final_pose_error_{d}" for d in ("x", "y", "z", "roll", "pitch", "yaw")),
    "z_settle_time",
    "max_abs_thrust",
    "watch_circle_p95",
)
SUMMARY_UNITS = {"x": "m", "y": "m", "z": "m", "roll": "deg", "pitch": "deg", "yaw": "deg",
                 "z_settle_time": "s", "max_abs_thrust": "N", "watch_circle_p95": "m"}  # fmt: skip


def summary_lines(agg: dict) -> list[str]:
    """The end-of-run statistics of ``uvdp sweep`` (|value| of each ``SUMMARY_METRICS``): p50,
    p95 and max with the number of samples n; with one sample its value and "n = 1" (its
    percentiles would be that value three times)."""
    out = []
    for key in SUMMARY_METRICS:
        st = agg["metrics"].get(key, {})
        n = st.get("count", 0)
        unit = SUMMARY_UNITS.get(key.removeprefix("final_pose_error_"), "")
        if not n:
            out.append(f"  {key:<24} —  (no finite value)")
        elif n == 1:
            out.append(f"  {key:<24} {st['max']:.4g} {unit}  (n = 1)")
        else:
            out.append(
                f"  {key:<24} p50 {st['p50']:.4g}  p95 {st['p95']:.4g}  max {st['max']:.4g} {unit}"
                f"  (n = {n})"
            )
    return out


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

    from uvdp_mj.simulation.metrics import clean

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
    (``uvdp_mj.studies.jobs.map_jobs``, the one pool/cluster runner). The base scenario and its model must
    be readable at the same path on every Dask worker."""
    from uvdp_mj.studies.jobs import map_jobs

    jobs = [(base, ov, i, tuple(columns)) for i, ov in campaign]
    for _, row in map_jobs(_sweep_job, jobs, workers, scheduler):
        yield row


# -- resume: a journal of finished samples -------------------------------------------------------
def sample_hash(scn) -> str:
    """The identity of a sample: sha256 of its resolved scenario (defaults filled in, the base's
    path and every override applied) as canonical JSON. Same hash, same run."""
    import hashlib

    from uvdp_mj.config.scenario import scenario_to_dict
    from uvdp_mj.simulation.metrics import clean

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

        from uvdp_mj.simulation.metrics import clean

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


# -- reproducing one sample ----------------------------------------------------------------------
def _shell_path(path) -> str:
    """A path as the command should show it: relative to the working directory when inside it."""
    import os
    from pathlib import Path

    p = Path(path).resolve()
    try:
        return str(p.relative_to(Path.cwd()))
    except ValueError:
        return os.fspath(p)


def run_command(base, overrides: dict, out=None) -> str:
    """The ``uvdp run`` command that runs exactly one sample: the base scenario with every
    override of the sample (its seed, the sweep's ``[set]``, the sampled values) as
    ``--set key=VALUE``, VALUE written as TOML (a float's shortest repr reads back as the same
    double), each shell word quoted."""
    import shlex

    from uvdp_mj.config.scenario import toml_repr

    words = ["uvdp", "run", _shell_path(base)]
    for key, value in overrides.items():
        words += ["--set", f"{key}={toml_repr(value, basic=True)}"]
    if out is not None:
        words += ["--out", _shell_path(out)]
    return shlex.join(words)


def sweep_command(sweep_file, index: int, sets=()) -> str:
    """``uvdp sweep FILE --sample I [--set …]``: the same sample through the sweep file."""
    import shlex

    words = ["uvdp", "sweep", _shell_path(sweep_file), "--sample", str(index)]
    for item in sets or ():
        words += ["--set", item]
    return shlex.join(words)


def resume_command(sweep_file, out, sets=(), workers: int = 1, scheduler=None) -> str:
    """``uvdp sweep FILE --out OUT [--set …] [--workers N | --scheduler A]``: the call that
    resumes an interrupted campaign (its finished samples are in the journal)."""
    import shlex

    words = ["uvdp", "sweep", _shell_path(sweep_file), "--out", _shell_path(out)]
    for item in sets or ():
        words += ["--set", item]
    if scheduler:
        words += ["--scheduler", str(scheduler)]
    elif workers != 1:
        words += ["--workers", str(workers)]
    return shlex.join(words)


def final_errors(row: dict) -> tuple[float | None, float | None]:
    """(|position| m, |attitude| deg) of a row's final pose error (None when missing)."""
    import math

    from uvdp_mj.config.scenario import DOF_NAMES

    fe = [row.get(f"final_pose_error_{d}") for d in DOF_NAMES]
    pos = None if any(v is None for v in fe[:3]) else math.hypot(*fe[:3])
    att = None if any(v is None for v in fe[3:]) else math.hypot(*fe[3:])
    return pos, att


def worst_row(rows: list[dict]) -> dict | None:
    """The sample to look at first: a failed one before a passed one, then the largest final
    |position| error (a non-finite or missing one counts as the largest); invalid rows are left
    out (they did not run)."""
    import math

    ran = [r for r in rows if r.get("status") != "invalid"]
    if not ran:
        return None

    def key(r):
        pos, _ = final_errors(r)
        size = math.inf if pos is None or not math.isfinite(pos) else pos
        return (not r.get("passed"), size)

    return max(ran, key=key)


# -- empirical CDFs of the campaign --------------------------------------------------------------
#: the metrics of ecdf.json and the figures: name → (unit, how a row gives it)
def _ecdf_metrics() -> dict:
    from uvdp_mj.config.scenario import DOF_NAMES

    def col(name):
        return lambda r: None if r.get(name) is None else abs(r[name])

    units = ("m", "m", "m", "deg", "deg", "deg")
    out = {
        "final_position_error": ("m", lambda r: final_errors(r)[0]),
        "final_attitude_error": ("deg", lambda r: final_errors(r)[1]),
    }
    for d, u in zip(DOF_NAMES, units, strict=True):
        out[f"final_pose_error_{d}"] = (u, col(f"final_pose_error_{d}"))
    out["z_settle_time"] = ("s", col("z_settle_time"))
    out["max_abs_thrust"] = ("N", col("max_abs_thrust"))
    out["thrust_energy"] = ("N²·s", col("thrust_energy"))
    out["iae_position"] = (
        "m·s", lambda r: _sum(r, [f"iae_{d}" for d in DOF_NAMES[:3]])
    )  # fmt: skip
    out["iae_attitude"] = (
        "deg·s", lambda r: _sum(r, [f"iae_{d}" for d in DOF_NAMES[3:]])
    )  # fmt: skip
    return out


def _sum(row: dict, keys: list[str]) -> float | None:
    vals = [row.get(k) for k in keys]
    return None if any(v is None for v in vals) else float(sum(vals))


def ecdf(values) -> dict:
    """The empirical CDF of the finite values: sorted ``x`` and ``p`` = F(x) = #{v ≤ x} / n at
    each point (a step function, right-continuous); ``n`` finite values, ``missing`` the others
    (None, NaN, ±inf: a sample that did not run or diverged)."""
    import math

    finite = sorted(float(v) for v in values if v is not None and math.isfinite(v))
    n = len(finite)
    missing = sum(1 for v in values if v is None or not math.isfinite(v))
    # F at x_k counts every value ≤ x_k: with ties, the last of equal values carries the step
    p, k = [], 0
    for i in range(n):
        while k < n and finite[k] <= finite[i]:
            k += 1
        p.append(k / n)
    return {"n": n, "missing": missing, "x": finite, "p": p}


def ecdf_table(rows: list[dict]) -> dict:
    """ecdf.json: for every metric of ``_ecdf_metrics`` over the samples that ran (not the
    invalid ones): unit and ``ecdf``, plus each point's sample index (``index``, same order as
    ``x``)."""
    ran = [r for r in rows if r.get("status") != "invalid"]
    out = {}
    for name, (unit, get) in _ecdf_metrics().items():
        vals = [get(r) for r in ran]
        e = ecdf(vals)
        order = sorted(
            (i for i, v in enumerate(vals) if v is not None and v == v and abs(v) != float("inf")),
            key=lambda i: (vals[i], ran[i]["index"]),
        )
        e["index"] = [ran[i]["index"] for i in order]
        out[name] = {"unit": unit, **e}
    return {
        "definition": "F(x) = #{samples with value ≤ x} / n over the n samples with a finite "
        "value (|value| for signed metrics; position and attitude errors are the Euclidean norms "
        "of the final x, y, z and roll, pitch, yaw errors)",
        "samples_ran": len(ran),
        "metrics": out,
    }


#: the figures of a sweep's output: file → metrics drawn (panels)
SWEEP_FIGURES = {
    "ecdf_final_error.png": (
        ("final_position_error", "final_pose_error_x", "final_pose_error_y", "final_pose_error_z"),
        ("final_attitude_error", "final_pose_error_roll", "final_pose_error_pitch",
         "final_pose_error_yaw"),
    ),
    "ecdf_metrics.png": (
        ("z_settle_time",), ("max_abs_thrust",), ("iae_position",), ("iae_attitude",),
    ),
}  # fmt: skip


def write_ecdf_figures(table: dict, folder, title: str = "", limits: dict | None = None) -> list:
    """The ECDF figures (matplotlib, Agg) of ``ecdf_table`` into ``folder``; returns the paths.
    ``limits``: metric → a limit drawn as a dashed vertical line (e.g. the [expect] limit)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for fname, panels in SWEEP_FIGURES.items():
        ncol = 2
        nrow = (len(panels) + 1) // 2
        fig, axes = plt.subplots(nrow, ncol, figsize=(10, 3.6 * nrow), squeeze=False)
        for ax, names in zip(axes.flat, panels, strict=False):
            unit = table["metrics"][names[0]]["unit"]
            positive = True
            for j, name in enumerate(names):
                e = table["metrics"][name]
                if not e["n"]:
                    continue
                x = [e["x"][0], *e["x"]]
                p = [0.0, *e["p"]]
                positive &= e["x"][0] > 0
                label = name.removeprefix("final_pose_error_").replace("_", " ")
                ax.step(x, p, where="post", lw=2.2 if j == 0 else 1.2, label=label)
                if limits and name in limits and limits[name] is not None:
                    ax.axvline(limits[name], ls="--", lw=0.8, color=ax.lines[-1].get_color())
            if positive and any(table["metrics"][n]["n"] for n in names):
                ax.set_xscale("log")
            ax.set_xlabel(f"{names[0].replace('_', ' ')} ({unit})")
            ax.set_ylabel("fraction of samples ≤ x")
            ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
            if len(names) > 1:
                ax.legend(fontsize=8)
        for ax in list(axes.flat)[len(panels) :]:
            ax.set_visible(False)
        n = table["samples_ran"]
        fig.suptitle(f"{title}: empirical CDFs over {n} sample{'s' if n != 1 else ''}")
        fig.tight_layout()
        path = folder / fname
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def output_readme(agg: dict, files: list[str]) -> str:
    """README.md of a sweep's output directory: what each file is, the worst sample's command."""
    lines = [
        f"# Sweep `{agg.get('sweep')}`",
        "",
        f"{agg['samples']} samples of `{agg.get('base')}` (sweep file `{agg.get('sweep_file')}`, "
        f"seed {agg.get('seed')}); pass rate {agg['pass_rate']:.1%}."
        if agg.get("pass_rate") is not None
        else f"{agg['samples']} samples.",
        "",
        "| file | what |",
        "|---|---|",
    ]
    what = {
        "results.parquet": "one row per sample: index, seed, sampled values, status, metrics, "
        "`command` (the `uvdp run` that reproduces it)",
        "aggregate.json": "status counts, failure rates with Wilson 95 % intervals, statistics "
        "of absolute values, the worst sample",
        "ecdf.json": "empirical CDF (sorted x, F(x), sample index) of the final errors and "
        "other metrics",
        "figures/ecdf_final_error.png": "ECDFs of the final position and attitude error norms "
        "and of each DOF's absolute final error",
        "figures/ecdf_metrics.png": "ECDFs of the z settling time, max thrust, IAE",
    }
    for f in files:
        lines.append(f"| `{f}` | {what.get(f, '')} |")
    worst = agg.get("worst_sample")
    if worst:
        lines += [
            "",
            f"Worst sample: {worst['index']} (status {worst['status']}, final |position| error "
            f"{worst['final_position_error']} m, |attitude| {worst['final_attitude_error']} deg). "
            "Reproduce it with:",
            "",
            "```",
            worst["command"],
            worst["sweep_command"],
            "```",
        ]
    return "\n".join(lines) + "\n"


# -- a campaign, from the sweep file to its output directory ---------------------------------------
def plan_campaign(sweep_file, sets=(), workers: int = 1):
    """The sweep file (with ``--set`` overrides of its keys) and its samples' overrides, each after
    the study's derive rule (as in compare, suite and tune: another controller starts from its own
    parameters, not the base's; sampled ``controller.params.*`` keys still apply): (cfg, base,
    [overrides of sample i])."""
    from uvdp_mj.config.scenario import load_sweep, read_toml
    from uvdp_mj.studies.specs import derive_overrides

    cfg = load_sweep(sweep_file, overrides=list(sets or ()))
    if workers < 1:
        raise UvdpInputError("--workers: must be >= 1")
    base = str(cfg.base)
    own = read_toml(base).get("controller", {})
    return cfg, base, [derive_overrides(own, ov) for ov in cfg.draw()]


def sample_overrides(sweep_file, index: int, sets=(), workers: int = 1) -> tuple[str, dict, str]:
    """(base scenario, overrides, sweep name) of sample ``index``: ``uvdp run BASE --set …`` of
    them runs exactly that sample (``uvdp sweep --sample``)."""
    cfg, base, campaign = plan_campaign(sweep_file, sets, workers)
    if not 0 <= index < len(campaign):
        raise UvdpInputError(
            f"--sample: {index} is not a sample of {sweep_file} (0 … {len(campaign) - 1})"
        )
    return base, campaign[index], cfg.name


def _check_samples(sweep_file, base: str, campaign: list[dict]):
    """Every sample resolved up front: (the first valid scenario, {i: message} of the invalid
    draws, {i: sample_hash}). An invalid draw (e.g. a negative scale from a normal) becomes an
    "invalid" row; a campaign of which no sample is valid (an unknown key, a wrong type) or none
    builds (a fault on a missing thruster, …) is bad input — samples are built in order until one
    builds, the rest are checked when they run."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation import sim

    first, invalid, digests = None, {}, {}
    for i, ov in enumerate(campaign):
        try:
            scn = load_scenario(base, overrides=ov)
            first = first or scn
            digests[i] = sample_hash(scn)  # resume: a finished sample is skipped by its hash
        except UvdpInputError as exc:
            invalid[i] = str(exc)
    if first is None:
        raise UvdpInputError(f"{sweep_file}: no valid sample; sample 0: {invalid[0]}")
    build_errors = {}
    for i, ov in enumerate(campaign):
        if i in invalid:
            continue
        try:
            sim.build(load_scenario(base, overrides=ov))
            break
        except UvdpInputError as exc:
            build_errors[i] = with_file(exc, base)
    else:
        i0 = min(build_errors)
        raise UvdpInputError(f"{sweep_file}: no sample builds; sample {i0}: {build_errors[i0]}")
    return first, invalid, digests


def _ecdf_limits(scn) -> dict:
    """The first sample's [expect] final-error limits, drawn on the ECDFs (per DOF)."""
    from uvdp_mj.config.scenario import DOF_NAMES

    lim = scn.expect.final_pose_error_max
    if lim is None:
        return {}
    return {f"final_pose_error_{d}": v for d, v in zip(DOF_NAMES, lim, strict=True)}


def _stderr(msg: str) -> None:
    import sys

    print(msg, file=sys.stderr, flush=True)


@dataclass(frozen=True)
class Campaign:
    """A finished campaign (``run_campaign``): its output directory and what it holds."""

    name: str  #: the sweep's name
    base: Path  #: the base scenario
    out: Path  #: the output directory (absolute)
    rows: list  #: results.parquet's rows, by sample index
    aggregate: dict  #: aggregate.json (status counts, pass rate, statistics, the worst sample)
    wall_time: float  #: s

    @property
    def passed(self) -> bool:
        """Every sample passed (``uvdp sweep`` exit 0)."""
        return self.aggregate["pass_rate"] == 1.0


def run_campaign(
    sweep_file,
    *,
    sets=(),
    out=None,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    log: Callable[[str], None] = _stderr,
) -> Campaign:
    """Run the campaign of ``sweep_file`` (``--set`` overrides of its keys in ``sets``) into
    ``out`` (default ``runs/<sweep name>``) and return it: every sample validated up front (bad
    input before any work), the finished samples of an interrupted call with the same resolved
    scenario taken from the journal (``journal_path``), the others run (``run_samples``), then
    results.parquet, aggregate.json, ecdf.json, figures/ and README.md written atomically (the
    journal is removed once they are). ``progress(done, total, name)`` after each sample;
    ``log``: the notes on resuming, an interruption (with the command that resumes), a figure
    not drawn."""
    import time

    from uvdp_mj.config.scenario import scenario_to_dict
    from uvdp_mj.core.staging import check_replaceable

    cfg, base, campaign = plan_campaign(sweep_file, sets, workers)
    first, invalid, digests = _check_samples(sweep_file, base, campaign)
    columns = tuple(cfg.parameters)
    try:
        import pyarrow.parquet  # noqa: F401  (results.parquet)
    except ImportError:
        raise UvdpInputError("uvdp sweep needs pyarrow: pip install 'uvdp-mj[dask]'") from None
    out = (Path(out) if out else Path("runs") / cfg.name).resolve()
    check_replaceable(out, "aggregate.json")  # before any work
    t0 = time.perf_counter()
    # each sample's reproduction: `uvdp run BASE --set …` (and `uvdp sweep FILE --sample I`)
    commands = {i: run_command(base, ov) for i, ov in enumerate(campaign)}
    jpath = journal_path(out)
    rows, todo = _known_rows(campaign, invalid, digests, columns, read_journal(jpath))
    n_valid = len(campaign) - len(invalid)
    if len(todo) < n_valid:
        log(f"uvdp: resuming: {n_valid - len(todo)} of {n_valid} samples already done ({jpath})")
    if progress is not None:
        progress(len(rows), len(campaign), cfg.name)
    journal = Journal(jpath)
    try:
        try:
            for row in run_samples(base, todo, workers, scheduler, columns):
                row["command"] = commands[row["index"]]
                rows.append(row)
                journal.append(digests[row["index"]], row)
                if progress is not None:
                    progress(len(rows), len(campaign), cfg.name)
        except KeyboardInterrupt:
            journal.close()
            # what the journal holds (the signal may land between a row's write and the count)
            saved = len(set(read_journal(jpath)) & set(digests.values()))
            resume = resume_command(sweep_file, out, sets, workers, scheduler)
            log(
                f"uvdp: interrupted: {saved} of {n_valid} samples saved ({jpath}); resume with:\n"
                f"  {resume}"
            )
            raise
        journal.close()
        rows.sort(key=lambda r: r["index"])
        for r in rows:  # a journaled row keeps its command; an invalid one gets its own
            r["command"] = commands[r["index"]]
        # every row has every column (invalid rows: metrics None), in the order of a full row
        keys = max((list(r) for r in rows), key=len)
        rows = [{k: r.get(k) for k in keys} for r in rows]
        wall = time.perf_counter() - t0
        agg = aggregate(rows, list(columns))
        agg.update(
            sweep=cfg.name, sweep_file=str(Path(sweep_file).resolve()), base=base,
            seed=cfg.seed, parameters={k: d.model_dump() for k, d in cfg.parameters.items()},
            set=cfg.set, wall_time=wall, workers=workers, scheduler=scheduler,
            base_config=scenario_to_dict(first),
        )  # fmt: skip
        worst = _worst_sample(rows, sweep_file, sets)
        if worst is not None:
            agg["worst_sample"] = worst
        _write_output(out, rows, agg, columns, cfg.name, first, log)
        jpath.unlink(missing_ok=True)  # complete: the next call starts afresh
    finally:
        journal.close()
    return Campaign(cfg.name, Path(cfg.base), out, rows, agg, wall)


def _known_rows(campaign, invalid, digests, columns, done) -> tuple[list[dict], list]:
    """The rows known before any sample runs — the invalid draws', and (resume) those of samples
    an earlier, interrupted call finished with the same resolved scenario (``done``: the
    journal) — and the (index, overrides) left to run."""
    rows, todo = [], []
    for i, msg in invalid.items():
        row = {"index": i, "seed": campaign[i].get("scenario.seed")}
        row.update({k: campaign[i].get(k) for k in columns})
        rows.append({**row, "status": "invalid", "passed": False, "error": msg})
    for i, ov in enumerate(campaign):
        if i in invalid:
            continue
        if digests[i] in done:
            row = dict(done[digests[i]])
            row.update(index=i, seed=ov.get("scenario.seed"), **{k: ov.get(k) for k in columns})
            rows.append(row)
        else:
            todo.append((i, ov))
    return rows, todo


def _worst_sample(rows, sweep_file, sets) -> dict | None:
    """aggregate.json's ``worst_sample``: the sample to look at first and how to reproduce it."""
    worst = worst_row(rows)
    if worst is None:
        return None
    pos, att = final_errors(worst)
    return {
        "index": worst["index"], "status": worst["status"],
        "final_position_error": pos, "final_attitude_error": att,
        "command": worst["command"],
        "sweep_command": sweep_command(sweep_file, worst["index"], sets),
        "rule": "a failed sample before a passed one, then the largest final |position| error",
    }  # fmt: skip


def _write_output(out, rows, agg, columns, title, first, log) -> None:
    """results.parquet, ecdf.json, figures/, aggregate.json (with its ``files``) and README.md,
    staged and swapped in together."""
    import pyarrow.parquet as pq

    from uvdp_mj.core.staging import staged_dir

    with staged_dir(out, "aggregate.json") as tmp:
        pq.write_table(parquet_table(rows, list(columns)), tmp / "results.parquet")
        table = ecdf_table(rows)
        _write_json(tmp / "ecdf.json", table)
        files = ["results.parquet", "aggregate.json", "ecdf.json"]
        try:
            figs = write_ecdf_figures(table, tmp / "figures", title, _ecdf_limits(first))
            files += [f"figures/{p.name}" for p in figs]
        except ImportError:
            log("uvdp: warning: no matplotlib: sweep figures not written")
        agg["files"] = files
        _write_json(tmp / "aggregate.json", agg)
        (tmp / "README.md").write_text(output_readme(agg, files), encoding="utf-8")


def _write_json(path, obj) -> None:
    """JSON without NaN/inf (``null``), into a staged directory (renamed into place as a whole)."""
    from uvdp_mj.simulation.metrics import clean

    text = json.dumps(clean(obj), indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    path.write_text(text, encoding="utf-8")
