"""``uvdp sweep SWEEP.toml [--workers N] [--scheduler ADDRESS]`` end to end (real runs, short):
results.parquet and aggregate.json, determinism from the seed, ``--set``, bad input, Dask."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import assert_input_error
from conftest import uvdp as _uvdp

REPO = Path(__file__).resolve().parents[1]
MODEL = REPO / "models" / "rov6dof.xml"
DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
PARAMS = ("plant.disturbance.omega", "vehicle.overrides.mass_scale", "controller.name")
OMEGA_RANGE = (0.01, 0.5)
CONTROLLERS = ("pid", "smc")
#: measured, not a function of the seed
NONDETERMINISTIC = ("wall_time",)

BASE = f"""\
[scenario]
name = "sweep_base"
duration = 2.0
seed = 0

[sim]
timestep = 0.001
control_period = 0.001

[vehicle]
model = "{MODEL}"

[plant.disturbance]
amplitude = [50, 50, 20, 10, 10, 20]
omega = 0.1

[reference]
setpoint = [0.5, 0.2, 0.3, 0, 0, 5]

[controller]
name = "pid"

[output]
rerun = false
plots = false
"""

SWEEP = """\
base = "base.toml"
samples = 6
seed = 0
[parameters]
"plant.disturbance.omega" = { loguniform = [0.01, 0.5] }
"vehicle.overrides.mass_scale" = { normal = [1.0, 0.05] }
"controller.name" = { choice = ["pid", "smc"] }
"""


def uvdp(*args, cwd, timeout=600):
    """conftest.uvdp with the sweeps' longer hang guard (spawn workers compile on a cold cache)."""
    return _uvdp(*args, cwd=cwd, timeout=timeout)


def assert_ok(proc):
    assert proc.returncode == 0, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr


def write_sweep(folder: Path, sweep: str = SWEEP, base: str | None = BASE) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if base is not None:
        (folder / "base.toml").write_text(base)
    p = folder / "sweep.toml"
    p.write_text(sweep)
    return p


def rows_of(out: Path, drop=NONDETERMINISTIC) -> list[dict]:
    rows = pq.read_table(out / "results.parquet").to_pylist()
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """The sweep run twice with 2 workers, once in-process, and with --set samples=3."""
    d = tmp_path_factory.mktemp("campaign")
    sweep = write_sweep(d)
    procs = {}
    for name, extra in {
        "first": ["--workers", 2],
        "second": ["--workers", 2],
        "inproc": ["--workers", 1],
        "three": ["--workers", 2, "--set", "samples=3"],
    }.items():
        procs[name] = uvdp("sweep", sweep, "--out", d / name, *extra, cwd=d)
    return d, sweep, procs


# -- results.parquet ---------------------------------------------------------------------------------
def test_sweep_exits_0_and_writes_both_files(campaign):
    d, _, procs = campaign
    for name, proc in procs.items():
        assert_ok(proc)
        assert (d / name / "results.parquet").is_file(), name
        assert (d / name / "aggregate.json").is_file(), name
        assert str(d / name / "results.parquet") in proc.stdout
    # no temporary directory left behind
    assert not [p.name for p in d.iterdir() if p.name.startswith(".")]


def test_results_have_one_row_per_sample_with_the_documented_columns(campaign):
    d, _, _ = campaign
    table = pq.read_table(d / "first" / "results.parquet")
    assert table.num_rows == 6
    cols = set(table.column_names)
    assert {"index", "seed", *PARAMS, "status", "passed"} <= cols
    # summary metrics: per DOF and scalars
    for metric in ("final_pose_error", "iae", "rms_error"):
        assert {f"{metric}_{dof}" for dof in DOFS} <= cols, metric
    assert {"max_abs_thrust", "thrust_energy", "n_steps"} <= cols
    rows = table.to_pylist()
    assert [r["index"] for r in rows] == list(range(6))
    for r in rows:
        # the base has no [expect]: a sample that ran says "finished" (metrics.summarize)
        assert r["status"] == "finished" and r["passed"] is True, r
        assert isinstance(r["seed"], int) and r["seed"] >= 0
        assert r["n_steps"] == 2000  # 2 s at 1 ms
        for metric in ("final_pose_error", "iae", "rms_error"):
            for dof in DOFS:
                v = r[f"{metric}_{dof}"]
                assert v is not None and math.isfinite(v), (metric, dof, v)
                if metric != "final_pose_error":  # that one is signed (y_d − η)
                    assert v >= 0, (metric, dof, v)
        assert r["max_abs_thrust"] > 0 and r["thrust_energy"] > 0
        # the run's health verdicts (metrics.health), one column each
        assert isinstance(r["health_chatter"], bool) and r["health_chatter_index"] >= 1.0 - 1e-9
        assert isinstance(r["health_within_tolerance"], bool)
        assert "health_saturation_share" in r  # None: a 2 s run ends within the transient
        # the steady state's columns (summary.json steady_state): None here for the same reason
        assert {"watch_circle_p95", "heading_band_max", "steady_rms_x", "steady_max_yaw"} <= set(r)
    # every sample has its own seed
    assert len({r["seed"] for r in rows}) == 6


def test_sampled_values_lie_in_their_supports(campaign):
    d, _, _ = campaign
    table = pq.read_table(d / "first" / "results.parquet")
    omega = table.column("plant.disturbance.omega").to_pylist()
    mass = table.column("vehicle.overrides.mass_scale").to_pylist()
    name = table.column("controller.name").to_pylist()
    assert all(isinstance(v, float) and OMEGA_RANGE[0] <= v <= OMEGA_RANGE[1] for v in omega)
    # normal(1, 0.05): any finite real; drawn values are not all the mean, and none absurd
    assert all(isinstance(v, float) and math.isfinite(v) for v in mass)
    assert len(set(mass)) == 6 and all(abs(v - 1.0) < 0.05 * 6 for v in mass)
    assert all(v in CONTROLLERS for v in name)
    assert len(set(omega)) == 6  # continuous draws differ


def test_a_row_is_the_run_of_its_sampled_values(campaign):
    """Re-run two samples (one per controller if both were drawn) in-process: same metrics."""
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation import sim
    from uvdp_mj.simulation.metrics import summarize

    d, _, _ = campaign
    rows = rows_of(d / "first")
    picked = {r["controller.name"]: r for r in reversed(rows)}
    for r in picked.values():
        ov = {"scenario.seed": r["seed"], **{k: r[k] for k in PARAMS}}
        scn = load_scenario(d / "base.toml", overrides=ov)
        assert scn.controller.name == r["controller.name"]
        s = summarize(sim.run(scn), scn)
        for metric in ("final_pose_error", "iae", "rms_error"):
            for j, dof in enumerate(DOFS):
                assert r[f"{metric}_{dof}"] == pytest.approx(s[metric][j], rel=1e-12, abs=0)
        assert r["thrust_energy"] == pytest.approx(s["thrust_energy"], rel=1e-12)


def test_aggregate_counts_match_the_rows(campaign):
    d, sweep, _ = campaign
    rows = rows_of(d / "first", drop=())
    agg = json.loads((d / "first" / "aggregate.json").read_text())
    assert agg["samples"] == len(rows) == 6
    assert agg["status_counts"] == dict(Counter(r["status"] for r in rows))
    assert sum(agg["status_counts"].values()) == 6
    assert agg["pass_rate"] == pytest.approx(sum(r["passed"] for r in rows) / 6)
    assert agg["seed"] == 0
    assert set(agg["parameters"]) == set(PARAMS)
    assert Path(agg["base"]) == (d / "base.toml").resolve()
    assert agg["metrics_of"] == "|value|"
    for key in ("final_pose_error_x", "final_pose_error_yaw", "iae_yaw", "max_abs_thrust"):
        st = agg["metrics"][key]
        # statistics of |x| (a signed final error of -0.2 m counts as 0.2 m), numpy on the rows
        x = np.abs(np.array([r[key] for r in rows if r[key] is not None], float))
        assert st["count"] == x.size == 6
        assert st["mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert st["std"] == pytest.approx(x.std(), rel=1e-12)
        assert st["min"] == x.min() and st["max"] == x.max()
        for q in (5, 25, 50, 75, 95):
            assert st[f"p{q:02d}"] == pytest.approx(np.percentile(x, q), rel=1e-12)
    # a failure rate per expectation: the rows' failed_* flags, counted
    flags = sorted({k for r in rows for k in r if k.startswith("failed_")})
    assert "failed_status" in flags
    assert sorted("failed_" + k for k in agg["failure_rates"]) == flags
    for k in flags:
        held = [r[k] for r in rows if r[k] is not None]
        fr = agg["failure_rates"][k.removeprefix("failed_")]
        assert (fr["failures"], fr["runs"]) == (sum(held), len(held))
        assert fr["wilson95"] == pytest.approx(wilson_closed_form(sum(held), len(held)))
    n_failed = sum(not r["passed"] for r in rows)
    assert agg["failure_rate"]["failures"] == n_failed and agg["failure_rate"]["runs"] == 6
    # the sampled keys are not summarized as metrics
    assert not set(PARAMS) & set(agg["metrics"])
    agg3 = json.loads((d / "three" / "aggregate.json").read_text())
    assert agg3["samples"] == 3 and sum(agg3["status_counts"].values()) == 3


def wilson_closed_form(k: int, n: int) -> tuple[float, float]:
    """The Wilson score interval as the two roots p of (p̂ − p)² = z² p (1 − p) / n."""
    from scipy.stats import norm

    z = norm.ppf(0.975)
    ph = k / n
    # (1 + z²/n) p² − (2 p̂ + z²/n) p + p̂² = 0
    roots = np.roots([1 + z * z / n, -(2 * ph + z * z / n), ph * ph])
    lo, hi = sorted(float(np.real(r)) for r in roots)
    return max(lo, 0.0), min(hi, 1.0)


@pytest.mark.parametrize("k, n", [(0, 8), (1, 8), (4, 8), (8, 8), (3, 10), (17, 200), (1, 1)])
def test_wilson_interval_is_the_closed_form(k, n):
    from scipy.stats import norm

    from uvdp_mj.studies.sweep import Z95, wilson_interval

    assert Z95 == pytest.approx(norm.ppf(0.975), rel=1e-15)
    lo, hi = wilson_interval(k, n)
    elo, ehi = wilson_closed_form(k, n)
    assert lo == pytest.approx(elo, abs=1e-12) and hi == pytest.approx(ehi, abs=1e-12)
    assert lo <= k / n <= hi
    assert wilson_interval(0, 0) is None


def test_the_end_of_run_summary_prints_every_dof_and_says_n():
    """Every DOF's final error (a pitch failure shows; it printed x, z and yaw only), and one
    sample says n = 1 instead of three equal percentiles."""
    from uvdp_mj.studies.sweep import SUMMARY_METRICS, aggregate, summary_lines

    dofs = ("x", "y", "z", "roll", "pitch", "yaw")
    row = {"index": 0, "seed": 0, "status": "ok", "passed": True, "z_settle_time": 3.0,
           "max_abs_thrust": 100.0} | {f"final_pose_error_{d}": 0.1 * k for k, d in
                                       enumerate(dofs, 1)}  # fmt: skip
    one = summary_lines(aggregate([row], []))
    assert len(one) == len(SUMMARY_METRICS) == 9
    for d, line in zip(dofs, one, strict=False):
        assert (
            line.split()[0] == f"final_pose_error_{d}" and "(n = 1)" in line and "p50" not in line
        )
    assert "0.5 deg" in one[4]  # pitch: its value, in its unit
    rows = [dict(row, index=i, final_pose_error_pitch=float(i)) for i in range(21)]
    many = summary_lines(aggregate(rows, []))
    pitch = many[4]
    assert (
        "p50 10 " in pitch and "p95 19 " in pitch and "max 20 deg" in pitch and "(n = 21)" in pitch
    )


def test_aggregate_of_hand_made_rows():
    from uvdp_mj.studies.sweep import aggregate

    e = [-0.2, 0.1, -0.4, 0.3, None]
    rows = [
        {"index": i, "seed": i, "p": 1.0, "status": s, "passed": ok, "error": "",
         "final_pose_error_x": v, "failed_status": fs, "failed_final_pose_error_x": fx}
        for i, (v, s, ok, fs, fx) in enumerate(zip(
            e, ["ok", "ok", "expectation_failed", "ok", "invalid"],
            [True, True, False, True, False], [False, False, False, False, None],
            [False, False, True, False, None], strict=True))
    ]  # fmt: skip
    agg = aggregate(rows, ["p"])
    st = agg["metrics"]["final_pose_error_x"]
    x = np.array([0.2, 0.1, 0.4, 0.3])
    assert st["count"] == 4 and st["mean"] == pytest.approx(0.25) and st["min"] == 0.1
    assert st["std"] == pytest.approx(np.sqrt(np.mean((x - 0.25) ** 2)))
    assert st["p50"] == pytest.approx(0.25) and st["max"] == 0.4
    assert "p" not in agg["metrics"] and "failed_status" not in agg["metrics"]
    assert agg["status_counts"] == {"ok": 3, "expectation_failed": 1, "invalid": 1}
    assert agg["pass_rate"] == pytest.approx(3 / 5)
    # the invalid sample ran no expectation: 1 of 4 failed the limit, 0 of 4 the status
    fx = agg["failure_rates"]["final_pose_error_x"]
    assert (fx["failures"], fx["runs"], fx["rate"]) == (1, 4, 0.25)
    assert fx["wilson95"] == pytest.approx(wilson_closed_form(1, 4))
    assert agg["failure_rates"]["status"]["failures"] == 0
    # overall: every sample, the invalid one counted as failed
    fr = agg["failure_rate"]
    assert (fr["failures"], fr["runs"]) == (2, 5)
    assert fr["wilson95"] == pytest.approx(wilson_closed_form(2, 5))


# -- determinism and --set ---------------------------------------------------------------------------
def test_same_sweep_twice_gives_identical_results(campaign):
    d, _, _ = campaign
    first = pq.read_table(d / "first" / "results.parquet")
    second = pq.read_table(d / "second" / "results.parquet")
    assert first.schema == second.schema
    assert first.num_rows == second.num_rows == 6
    assert rows_of(d / "first") == rows_of(d / "second")
    keep = [c for c in first.column_names if c not in NONDETERMINISTIC]
    assert first.select(keep).equals(second.select(keep))


def test_process_pool_and_in_process_give_the_same_rows(campaign):
    d, _, _ = campaign
    assert rows_of(d / "first") == rows_of(d / "inproc")


def test_set_samples_overrides_the_sweep_file(campaign):
    d, _, _ = campaign
    rows = rows_of(d / "three")
    assert len(rows) == 3
    assert [r["index"] for r in rows] == [0, 1, 2]
    six = rows_of(d / "first")
    # sample i (its seed and its sampled values, hence its whole row) does not depend on how
    # many samples are drawn: a short preview is a prefix of the full campaign
    assert rows == six[:3]


def test_a_sample_does_not_depend_on_the_order_of_the_parameters(tmp_path):
    from uvdp_mj.config.scenario import load_sweep

    lines = SWEEP.splitlines()
    start = lines.index("[parameters]") + 1
    params = [ln for ln in lines[start:] if ln.strip() and not ln.startswith("[")]
    assert len(params) > 1
    reordered = "\n".join(lines[:start] + params[::-1] + lines[start + len(params) :]) + "\n"
    a = load_sweep(write_sweep(tmp_path / "a", SWEEP)).draw()
    b = load_sweep(write_sweep(tmp_path / "b", reordered)).draw()
    assert a == b


def test_another_seed_gives_another_campaign(campaign, tmp_path):
    d, sweep, _ = campaign
    proc = uvdp(
        "sweep", sweep, "--out", tmp_path / "s1", "--set", "seed=1", "--set", "samples=3", cwd=d
    )
    assert_ok(proc)
    other = rows_of(tmp_path / "s1")
    six = rows_of(d / "first")
    assert len(other) == 3
    assert [r["plant.disturbance.omega"] for r in other] != [
        r["plant.disturbance.omega"] for r in six[:3]
    ]
    assert {r["seed"] for r in other}.isdisjoint({r["seed"] for r in six})


# -- vectors, same_as, [set], --set on the base --------------------------------------------------
VEC_SWEEP = """\
base = "base.toml"
samples = 4
seed = 3
[set]
"scenario.duration" = 1.0
expect = {}
[parameters]
"plant.current.velocity" = [{ uniform = [-0.3, 0.3] }, { normal = [0.0, 0.1] }, 0.05]
"vehicle.overrides.mass_scale" = { uniform = [0.8, 1.2] }
"vehicle.overrides.buoyancy_scale" = { same_as = "vehicle.overrides.mass_scale" }
"""


def _stream(seed: int, i: int, key: str, *j: int):
    import zlib

    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(i, zlib.crc32(key.encode()), *j))
    )


def test_a_vector_parameter_draws_each_component_from_its_own_stream(tmp_path):
    from uvdp_mj.config.scenario import load_sweep

    cfg = load_sweep(write_sweep(tmp_path, VEC_SWEEP))
    key, mkey = "plant.current.velocity", "vehicle.overrides.mass_scale"
    for i, ov in enumerate(cfg.draw()):
        v = ov[key]
        assert v == [
            _stream(3, i, key, 0).uniform(-0.3, 0.3),
            _stream(3, i, key, 1).normal(0.0, 0.1),
            0.05,
        ]
        assert ov[mkey] == _stream(3, i, mkey).uniform(0.8, 1.2)
        assert ov["vehicle.overrides.buoyancy_scale"] == ov[mkey]
        # [set] in every sample, before the sampled keys
        assert ov["scenario.duration"] == 1.0 and ov["expect"] == {}
        assert list(ov)[:3] == ["scenario.seed", "scenario.duration", "expect"]


def test_set_reaches_the_sweep_file_and_the_base_with_quoted_dotted_keys(tmp_path):
    from uvdp_mj.config.scenario import Normal, load_sweep

    sweep = write_sweep(tmp_path, VEC_SWEEP)
    cfg = load_sweep(sweep, [
        "samples=2", "set.scenario.duration=2.5", "set.controller.params.K=[1, 2, 3, 4, 5, 6]",
        'parameters."vehicle.overrides.mass_scale"={ normal = [1.0, 0.01] }',
    ])  # fmt: skip
    assert cfg.samples == 2
    assert cfg.set == {
        "scenario.duration": 2.5, "expect": {}, "controller.params.K": [1, 2, 3, 4, 5, 6],
    }  # fmt: skip
    assert cfg.parameters["vehicle.overrides.mass_scale"] == Normal(normal=(1.0, 0.01))
    # a nested [set] table is the same as its dotted keys
    nested = VEC_SWEEP.replace('"scenario.duration" = 1.0', "scenario.duration = 1.0")
    assert load_sweep(write_sweep(tmp_path / "n", nested)).set == load_sweep(sweep).set


SET_ERRORS = {
    "set-and-sampled": (
        ['set."vehicle.overrides.mass_scale"=1.0'],
        'set."vehicle.overrides.mass_scale": is sampled too',
    ),
    "same-as-unknown": (
        ['parameters."vehicle.overrides.buoyancy_scale"={ same_as = "nope" }'],
        '"nope" is not a sampled parameter',
    ),
    "bad-key": (["parameters..x=1"], "empty key segment"),
    "bad-component": (
        ['parameters."plant.current.velocity"=[{ uniform = [0, 1] }, "x"]'],
        'parameters."plant.current.velocity"[1]',
    ),
}


@pytest.mark.parametrize("case", list(SET_ERRORS))
def test_bad_set_and_vectors_exit_2_with_one_line(tmp_path, case):
    sets, needle = SET_ERRORS[case]
    sweep = write_sweep(tmp_path, VEC_SWEEP)
    out = tmp_path / "out"
    args = [a for x in sets for a in ("--set", x)]
    assert_input_error(
        uvdp("sweep", sweep, "--out", out, *args, cwd=tmp_path), "sweep.toml", needle
    )
    assert not out.exists()


def test_a_vector_sweep_runs_each_row_with_its_vector(tmp_path):
    sweep = write_sweep(tmp_path, VEC_SWEEP)
    out = tmp_path / "out"
    proc = uvdp(
        "sweep",
        sweep,
        "--out",
        out,
        "--set",
        "samples=2",
        "--set",
        "set.scenario.duration=0.5",
        cwd=tmp_path,
    )
    assert_ok(proc)
    rows = rows_of(out)
    from uvdp_mj.config.scenario import load_sweep

    draws = load_sweep(sweep, ["samples=2"]).draw()
    for r, ov in zip(rows, draws, strict=True):
        assert json.loads(r["plant.current.velocity"]) == ov["plant.current.velocity"]
        assert r["n_steps"] == 500  # set.scenario.duration=0.5 at 1 ms
    agg = json.loads((out / "aggregate.json").read_text())
    assert agg["set"] == {"scenario.duration": 0.5, "expect": {}}
    assert agg["parameters"]["plant.current.velocity"]["vector"][2] == 0.05


EXAMPLES = sorted((REPO / "scenarios" / "sweeps").glob("*_sweep.toml"))


def test_the_example_sweeps_ship_and_every_sample_validates():
    from uvdp_mj.config.scenario import load_scenario, load_sweep, read_toml
    from uvdp_mj.studies.study import derive_overrides

    names = [p.name for p in EXAMPLES]
    assert names == ["paper_case_mismatch_sweep.toml", "robust_current_noise_sweep.toml"]
    for path in EXAMPLES:
        cfg = load_sweep(path)
        assert 1 <= cfg.samples <= 10  # minutes, not hours
        own = read_toml(cfg.base).get("controller", {})
        for ov in cfg.draw():
            load_scenario(cfg.base, overrides=derive_overrides(own, ov))
    pc = load_sweep(EXAMPLES[0])
    for k in ("mass_scale", "added_mass_scale", "damping_scale"):
        assert pc.parameters[f"vehicle.overrides.{k}"].uniform == (0.7, 1.3)
    for ov in pc.draw():
        assert ov["vehicle.overrides.buoyancy_scale"] == ov["vehicle.overrides.mass_scale"]
    rc = load_sweep(EXAMPLES[1])
    assert read_toml(rc.base)["controller"] == {"name": "drfnn", "preset": "robust"}
    assert len(rc.parameters["plant.current.velocity"].vector) == 3


def test_sweep_help_documents_the_format_and_set():
    proc = uvdp("sweep", "--help", cwd=REPO)
    assert proc.returncode == 0
    out = " ".join(proc.stdout.split())
    for needle in ("[parameters]", "[set]", "same_as", "uniform", "loguniform", "normal",
                   "choice", "docs/SWEEPS.md", "override a key of the SWEEP FILE",
                   "set.scenario.duration=20", 'parameters."plant.disturbance.omega"'):  # fmt: skip
        assert needle in out, needle


# -- bad input -------------------------------------------------------------------------------------
BAD_SWEEPS = {
    "unknown-distribution": (
        SWEEP.replace("normal = [1.0, 0.05]", "gaussian = [1.0, 0.05]"),
        ("sweep.toml", "vehicle.overrides.mass_scale"),
    ),
    "not-a-scenario-key": (
        SWEEP.replace('"plant.disturbance.omega"', '"plant.disturbance.omegga"'),
        ("sweep.toml", "plant.disturbance.omegga", "unknown key"),
    ),
    "bad-distribution-bounds": (
        SWEEP.replace("loguniform = [0.01, 0.5]", "loguniform = [0.0, 0.5]"),
        ("sweep.toml", "plant.disturbance.omega"),
    ),
}


@pytest.mark.parametrize("case", list(BAD_SWEEPS))
def test_bad_sweep_input_exits_2_with_one_line(tmp_path, case):
    text, needles = BAD_SWEEPS[case]
    sweep = write_sweep(tmp_path, text)
    out = tmp_path / "out"
    assert_input_error(uvdp("sweep", sweep, "--out", out, "--workers", 2, cwd=tmp_path), *needles)
    assert not out.exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_missing_base_file_exits_2_naming_it(tmp_path):
    sweep = write_sweep(tmp_path, SWEEP.replace("base.toml", "missing_base.toml"), base=None)
    out = tmp_path / "out"
    assert_input_error(
        uvdp("sweep", sweep, "--out", out, cwd=tmp_path), "sweep.toml", "base", "missing_base.toml"
    )
    assert not out.exists()


def test_missing_sweep_file_and_bad_workers_exit_2(tmp_path):
    assert_input_error(uvdp("sweep", tmp_path / "nope.toml", cwd=tmp_path), "nope.toml")
    sweep = write_sweep(tmp_path)
    assert_input_error(uvdp("sweep", sweep, "--workers", 0, cwd=tmp_path), "--workers")


# -- Dask --------------------------------------------------------------------------------------------
def test_dask_scheduler_gives_the_same_rows(campaign, tmp_path):
    from distributed import LocalCluster

    d, sweep, _ = campaign
    # a TCP scheduler on loopback: the sweep runs in another process (an inproc address is not
    # reachable from there)
    with LocalCluster(
        n_workers=1,
        processes=False,
        threads_per_worker=1,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        address = cluster.scheduler_address
        proc = uvdp("sweep", sweep, "--out", tmp_path / "dask", "--scheduler", address, cwd=d)
    assert_ok(proc)
    assert rows_of(tmp_path / "dask") == rows_of(d / "first")
    agg = json.loads((tmp_path / "dask" / "aggregate.json").read_text())
    assert agg["scheduler"] == address


def test_unreachable_scheduler_is_bad_input(campaign, tmp_path):
    d, sweep, _ = campaign
    proc = uvdp("sweep", sweep, "--out", tmp_path / "x", "--scheduler", "tcp://127.0.0.1:9", cwd=d)
    assert proc.returncode == 2, proc.stderr
    assert "--scheduler" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists()


# -- resume ------------------------------------------------------------------------------------------
def _journal(out: Path) -> Path:
    return out.parent / f".{out.name}.rows.jsonl"


def _digests(sweep: Path, sets=()) -> list[str]:
    import hashlib

    from uvdp_mj.config.scenario import load_scenario, load_sweep, read_toml, scenario_to_dict
    from uvdp_mj.simulation.metrics import clean
    from uvdp_mj.studies.study import derive_overrides

    cfg = load_sweep(sweep, list(sets))
    own = read_toml(cfg.base).get("controller", {})
    out = []
    for ov in cfg.draw():
        d = scenario_to_dict(load_scenario(cfg.base, overrides=derive_overrides(own, ov)))
        text = json.dumps(clean(d), sort_keys=True, separators=(",", ":"))
        out.append(hashlib.sha256(text.encode()).hexdigest())
    return out


def test_a_journaled_sample_is_skipped_by_the_hash_of_its_resolved_scenario(campaign, tmp_path):
    d, _, _ = campaign
    sweep = write_sweep(tmp_path / "s", SWEEP)
    out = tmp_path / "out"
    digests = _digests(sweep, ["samples=3"])
    assert len(set(digests)) == 3
    full = rows_of(d / "first", drop=())[:3]
    fake = {**full[1], "index": 99, "iae_x": 12345.0, "wall_time": -1.0}
    j = _journal(out)
    # a finished sample 1, another sweep's row and a line cut short by a crash
    j.write_text(
        json.dumps({"hash": digests[1], "row": fake}) + "\n"
        + json.dumps({"hash": "0" * 64, "row": {**full[0], "iae_x": -1.0}}) + "\n"
        + '{"hash": "' + digests[2][:20]
    )  # fmt: skip
    proc = uvdp("sweep", sweep, "--out", out, "--set", "samples=3", cwd=tmp_path)
    assert_ok(proc)
    assert "resuming: 1 of 3 samples already done" in proc.stderr
    rows = rows_of(out, drop=())
    assert rows[1]["iae_x"] == 12345.0 and rows[1]["wall_time"] == -1.0  # taken, not rerun
    assert rows[1]["index"] == 1  # its own index, not the journal's
    # (the command's paths are relative to the directory the sweep ran in)
    strip = lambda r: {k: v for k, v in r.items() if k not in ("wall_time", "command")}  # noqa: E731
    assert strip(rows[0]) == strip(full[0]) and strip(rows[2]) == strip(full[2])  # rerun
    assert not j.exists()  # complete: the journal is gone
    # the base changed: the same sample is another scenario, the journal row is not reused
    j.write_text(json.dumps({"hash": digests[1], "row": fake}) + "\n")
    (tmp_path / "s" / "base.toml").write_text(BASE.replace("duration = 2.0", "duration = 1.0"))
    proc = uvdp("sweep", sweep, "--out", out, "--set", "samples=3", cwd=tmp_path)
    assert_ok(proc)
    assert "resuming" not in proc.stderr
    assert rows_of(out)[1]["iae_x"] != 12345.0 and rows_of(out)[1]["n_steps"] == 1000


def test_sigint_stops_a_sweep_and_the_next_call_resumes(tmp_path):
    import signal
    import time

    sweep = write_sweep(tmp_path, SWEEP)
    # samples long enough (60 s simulated each) that the other seven cannot finish between the
    # first journal line and the signal, however idle the machine
    sets = ["--set", "samples=8", "--set", "set.scenario.duration=60"]
    out, ref = tmp_path / "out", tmp_path / "ref"
    args = [
        sys.executable,
        "-m",
        "uvdp_mj.interfaces.cli",
        "sweep",
        str(sweep),
        "--out",
        str(out),
        *sets,
    ]
    # a shell that started this run in the background ignores SIGINT, and a child inherits that;
    # give the sweep the default disposition so Python installs its KeyboardInterrupt handler
    proc = subprocess.Popen(
        args,
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    j = _journal(out)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300 and proc.poll() is None:
        if j.exists() and j.read_text().count("\n") >= 1:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    assert not out.exists()  # no complete-looking output
    lines = j.read_text().splitlines()
    done = [json.loads(ln) for ln in lines]  # every line complete
    assert 1 <= len(done) < 8
    # Ctrl-C says how many samples were saved and the command that resumes
    assert f"interrupted: {len(done)} of 8 samples saved" in err, err
    import shlex

    resume = err.split("resume with:")[1].strip().splitlines()[0]
    words = shlex.split(resume)
    assert words[:2] == ["uvdp", "sweep"] and "--out" in words
    again = uvdp(*words[1:], cwd=tmp_path)  # the printed command, as it is
    assert_ok(again)
    assert f"resuming: {len(done)} of 8 samples already done" in again.stderr
    rows = rows_of(out, drop=())
    for rec in done:  # the finished samples were not run again: their rows, to the wall time
        assert rows[rec["row"]["index"]] == rec["row"]
    assert_ok(uvdp("sweep", sweep, "--out", ref, *sets, cwd=tmp_path))
    assert rows_of(out) == rows_of(ref)  # an interrupted campaign gives the uninterrupted rows


# -- reproducing a sample, ECDFs and figures (issue 13) -------------------------------------------
def _run_words(command: str) -> list[str]:
    """A stored ``uvdp …`` command as argv for this interpreter (python -m uvdp_mj.interfaces.cli …)."""
    import shlex

    words = shlex.split(command)
    assert words[0] == "uvdp"
    return words[1:]


def test_every_row_stores_the_command_that_reproduces_it_bit_for_bit(campaign, tmp_path):
    d, sweep, procs = campaign
    rows = rows_of(d / "first", drop=())
    agg = json.loads((d / "first" / "aggregate.json").read_text())
    worst = agg["worst_sample"]
    # the worst sample (a failed one first, then the largest final |position| error) is printed
    fe_pos = [math.hypot(*(r[f"final_pose_error_{x}"] for x in DOFS[:3])) for r in rows]
    assert worst["index"] == int(np.argmax(fe_pos))  # every sample passed here
    assert worst["final_position_error"] == max(fe_pos)
    assert worst["command"] == rows[worst["index"]]["command"]
    assert f"worst sample {worst['index']} (finished), reproduce with:\n  {worst['command']}" in (
        procs["first"].stdout
    )
    for r in (rows[worst["index"]], rows[0]):
        assert r["command"].startswith("uvdp run base.toml --set ")
        assert f"--set scenario.seed={r['seed']} " in r["command"]
        out = tmp_path / f"run{r['index']}"
        proc = uvdp(*_run_words(r["command"]), "--out", out, "--no-plots", "--no-rerun", cwd=d)
        assert_ok(proc)
        s = json.loads((out / "summary.json").read_text())
        for metric in ("final_pose_error", "iae", "rms_error"):
            assert s[metric] == [r[f"{metric}_{dof}"] for dof in DOFS], metric  # bit for bit
        assert s["thrust_energy"] == r["thrust_energy"]
        assert s["config"]["scenario"]["seed"] == r["seed"]
    # the same sample through the sweep file: uvdp sweep FILE --sample I
    i = worst["index"]
    assert worst["sweep_command"] == f"uvdp sweep sweep.toml --sample {i}"
    out = tmp_path / "by_sample"
    proc = uvdp(
        *_run_words(worst["sweep_command"]), "--out", out, "--no-plots", "--no-rerun", cwd=d
    )
    assert_ok(proc)
    s = json.loads((out / "summary.json").read_text())
    assert s["final_pose_error"] == [rows[i][f"final_pose_error_{dof}"] for dof in DOFS]
    assert f"sample {i}: uvdp run base.toml" in proc.stderr
    assert_input_error(uvdp("sweep", sweep, "--sample", 6, cwd=d), "--sample", "0 … 5")


def _hand_ecdf(values):
    """F(x_k) = #{v ≤ x_k} / n over the sorted finite values, by counting."""
    x = sorted(v for v in values if v is not None and math.isfinite(v))
    return x, [sum(1 for v in x if v <= xk) / len(x) for xk in x]


def test_ecdf_json_and_figures_are_written_and_listed(campaign):
    d, _, _ = campaign
    out = d / "first"
    rows = rows_of(out, drop=())
    agg = json.loads((out / "aggregate.json").read_text())
    figures = ["figures/ecdf_final_error.png", "figures/ecdf_metrics.png"]
    assert agg["files"] == ["results.parquet", "aggregate.json", "ecdf.json", *figures]
    for f in figures:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
    readme = (out / "README.md").read_text()
    assert (
        all(f"`{f}`" in readme for f in agg["files"]) and agg["worst_sample"]["command"] in readme
    )
    table = json.loads((out / "ecdf.json").read_text())
    assert table["samples_ran"] == 6
    hand = {
        "final_position_error": [math.hypot(*(r[f"final_pose_error_{x}"] for x in DOFS[:3])) for r in rows],
        "final_attitude_error": [math.hypot(*(r[f"final_pose_error_{x}"] for x in DOFS[3:])) for r in rows],
        **{f"final_pose_error_{x}": [abs(r[f"final_pose_error_{x}"]) for r in rows] for x in DOFS},
        "z_settle_time": [None if r["z_settle_time"] is None else abs(r["z_settle_time"]) for r in rows],
        "max_abs_thrust": [r["max_abs_thrust"] for r in rows],
        "thrust_energy": [r["thrust_energy"] for r in rows],
        "iae_position": [float(sum(r[f"iae_{x}"] for x in DOFS[:3])) for r in rows],
        "iae_attitude": [float(sum(r[f"iae_{x}"] for x in DOFS[3:])) for r in rows],
    }  # fmt: skip
    assert set(table["metrics"]) == set(hand)
    for name, values in hand.items():
        e = table["metrics"][name]
        x, p = _hand_ecdf(values)
        assert (e["x"], e["p"]) == (x, p), name
        assert e["n"] + e["missing"] == 6, name
        assert [values[i] for i in e["index"]] == x, name  # each point's sample


def test_ecdf_counts_ties_and_leaves_out_missing_values():
    from uvdp_mj.studies.sweep import ecdf, worst_row

    e = ecdf([3.0, 1.0, None, 1.0, math.nan, 2.0, math.inf])
    assert e == {"n": 4, "missing": 3, "x": [1.0, 1.0, 2.0, 3.0], "p": [0.5, 0.5, 0.75, 1.0]}
    assert ecdf([]) == {"n": 0, "missing": 0, "x": [], "p": []}

    def row(i, passed, x, status="ok"):
        fe = {f"final_pose_error_{d}": v for d, v in zip(DOFS, [x, 0, 0, 0, 0, 0], strict=True)}
        return {"index": i, "passed": passed, "status": status, **fe}

    rows = [row(0, True, 5.0), row(1, False, 0.1), row(2, False, 0.2), row(3, False, 9, "invalid")]
    assert worst_row(rows)["index"] == 2  # failed before passed, then the largest error
    assert worst_row([row(0, True, 1.0), row(1, True, None)])["index"] == 1  # missing = largest
    assert worst_row([row(0, False, 1.0, "invalid")]) is None


def test_pool_workers_get_single_threaded_blas_unless_told_otherwise(monkeypatch):
    """OpenBLAS's spinning helper thread took ≈ 15 % of a core per run: with one worker per
    core, two workers ran at 0.78 of one's speed. The pool's workers get 1 thread, but a value
    the user set is kept."""
    import os

    from uvdp_mj.studies.study import BLAS_THREAD_VARS, process_pool

    for var in BLAS_THREAD_VARS:
        monkeypatch.setenv(var, "x")  # recorded: monkeypatch restores the caller's environment
        monkeypatch.delenv(var)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")
    pool = process_pool(2)
    try:
        got = [pool.submit(os.getenv, var).result() for var in BLAS_THREAD_VARS]
    finally:
        pool.shutdown()
    assert got == ["1", "1", "3"]
    assert process_pool(1) is None  # in-process: the caller's threads are left alone


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
def test_importing_uvdp_mj_gives_single_threaded_openblas_unless_set():
    """Without it OpenBLAS starts a helper thread per core that spins beside the loop; a user's
    own OPENBLAS_NUM_THREADS is kept."""
    code = (
        "import os, uvdp_mj; from uvdp_mj.simulation import sim;"
        "r = uvdp_mj.run(uvdp_mj.load_scenario('scenarios/paper_case.toml',"
        " ['scenario.duration=0.2']));"
        "print(os.environ['OPENBLAS_NUM_THREADS'], len(os.listdir('/proc/self/task')), r.status)"
    )
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True
    )
    assert out.stdout.split() == ["1", "1", "ok"], out.stderr
    env["OPENBLAS_NUM_THREADS"] = "2"
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True
    )
    got = out.stdout.split()  # numpy's and scipy's OpenBLAS: one helper thread each
    assert got[0] == "2" and int(got[1]) > 1 and got[2] == "ok", out.stderr


def test_a_set_table_is_not_filled_by_a_later_dotted_key():
    """[set] expect = {} then "expect.final_pose_error_max" = […] (the example sweep): the
    reproduce command said expect={ final_pose_error_max = … } because the override wrote into
    the sweep's own {}; overrides copy the values they place."""
    from uvdp_mj.config.scenario import apply_overrides, load_scenario, load_sweep
    from uvdp_mj.studies.sweep import run_command

    given = {"expect": {}, "expect.iae_max": [1.0] * 6}
    doc = apply_overrides({"expect": {"iae_max": [2.0] * 6}}, given)
    assert doc == {"expect": {"iae_max": [1.0] * 6}} and given["expect"] == {}
    sw = load_sweep(REPO / "scenarios" / "sweeps" / "paper_case_mismatch_sweep.toml")
    ov = sw.draw()[0]
    load_scenario(sw.base, overrides=ov)  # what validating and running a sample does
    assert ov["expect"] == {} and sw.set["expect"] == {}, (ov, sw.set)
    assert "'expect={}'" in run_command(sw.base, ov)
