"""Streamed runs (issue 13 item 1): the record goes to ``timeseries.parquet`` in chunks while the
loop runs, and the sensor noise is drawn in windows, so memory does not grow with the duration —
and the streamed run is the in-memory run, bit for bit."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pyarrow.parquet as pq
import pytest
from _factory import make_scenario
from conftest import REPO, uvdp

import uvdp_mj
from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.simulation import assembly, store
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation.result import ARRAYS

PROJECTED = REPO / "scenarios" / "paper_case_projected.toml"
#: sensor noise and a control period of 3 physics steps: the noise window's base is a ceiling
#: (make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=T): the streamed case)
NOISY = {
    "plant.sensors.position_std": 0.01,
    "plant.sensors.attitude_std": 0.1,
    "plant.sensors.velocity_std": 0.005,
    "sim.control_period": 0.003,
    "output.compare": {},
    "output.rerun": False,
    "output.plots": False,
    "output.decimation": 1,
}


def _stream(scn, path, monkeypatch=None, rows=None):
    if monkeypatch is not None and rows is not None:
        monkeypatch.setattr(assembly, "STREAM_ROWS", rows)
    s = simmod.build(scn, record="stream")
    w = store.TimeseriesWriter(path, s.layout, s.internal_sizes,
                               [t.name for t in s.vehicle.thrusters])  # fmt: skip
    res = simmod.execute(s, sink=w)
    w.close(store.result_meta(res))
    return res, w


def test_streamed_run_equals_the_in_memory_run_bit_for_bit(tmp_path, monkeypatch):
    # 12.3 s at 1 ms, every step recorded: 12 301 rows in buffers of 1000 (13 row groups), the
    # noise in windows of ≈ 1668 control steps (CHUNK / 3); the last row is the final state
    scn = make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=12.3)
    mem = simmod.run(scn)
    res, w = _stream(scn, tmp_path / "ts.parquet", monkeypatch, rows=1000)
    assert w.rows == mem.n_rows == len(mem.t) == 12301
    assert pq.ParquetFile(tmp_path / "ts.parquet").metadata.num_row_groups == 13
    ts = store.load_timeseries(tmp_path / "ts.parquet")
    for key in ARRAYS:
        np.testing.assert_array_equal(ts[key], getattr(mem, key), err_msg=key)
    assert set(mem.internals) and all(
        np.array_equal(ts[f"ctrl_{k}"], v) for k, v in mem.internals.items()
    )
    # the noise reached the controller: measured ≠ true pose, by about the stated std
    dev = ts["eta_meas"][1:, :3] - ts["eta"][1:, :3]
    assert 0.008 < dev.std() < 0.012
    # the streamed Result keeps the first and last rows and the same full-rate metrics
    assert res.n_rows == 12301 and len(res.t) == 2
    np.testing.assert_array_equal(res.eta[[0, -1]], mem.eta[[0, -1]])
    assert res.accum == mem.accum
    assert ts["meta"]["n_rows"] == 12301 and ts["meta"]["status"] == "ok"
    assert ts["units"]["eta"] == "m, rad"
    assert list(ts["thruster_names"]) == list(mem.thruster_names)


def test_noise_windows_draw_the_same_sequence_as_the_whole_table():
    scn = make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=20.0)
    mem = simmod.build(scn)
    s = simmod.build(scn, record="stream")
    rows = []
    for k0 in range(0, s.n_steps, assembly.CHUNK):
        k_end = min(k0 + assembly.CHUNK, s.n_steps)
        simmod._fill_noise(s, k0, k_end)
        base = s.loop.I[simmod.L.I_NOISE_BASE]
        rows.append(s.loop.noise[: s.noise_next - base].copy())
    np.testing.assert_array_equal(np.concatenate(rows), mem.loop.noise)
    assert len(mem.loop.noise) == 20.0 / 0.003 // 1 + 1
    with pytest.raises(RuntimeError, match="out of order"):
        simmod._fill_noise(s, 0, 10)  # the generator has moved on: the window cannot go back


def test_memory_is_flat_in_the_duration(tmp_path, monkeypatch):
    """Peak traced allocations (numpy reports to tracemalloc) of a streamed run do not grow with
    the duration; an in-memory run's grow in proportion (the contrast shows the probe works)."""

    def peak(fn):
        tracemalloc.start()
        fn()
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    monkeypatch.setattr(assembly, "STREAM_ROWS", 2000)
    short, long_ = (
        make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=10.0),
        make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=60.0),
    )
    _stream(short, tmp_path / "warm.parquet")  # warm-up (compiled loop, caches)
    s_short = peak(lambda: _stream(short, tmp_path / "a.parquet"))
    s_long = peak(lambda: _stream(long_, tmp_path / "b.parquet"))
    m_short = peak(lambda: simmod.run(short))
    m_long = peak(lambda: simmod.run(long_))
    assert s_long < 1.3 * s_short, (s_short, s_long)
    assert m_long > 4.0 * m_short, (m_short, m_long)
    assert s_long < m_long / 4


def test_strided_sink_keeps_every_kth_row_and_the_last(monkeypatch):
    scn = make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=3.0)
    mem = simmod.run(scn)  # 3001 rows
    monkeypatch.setattr(assembly, "STREAM_ROWS", 700)
    res = simmod.execute_strided(simmod.build(scn, record="stream"), max_rows=100)
    every = -(-(3000 // 1 + 2) // 99)
    idx = np.r_[np.arange(0, 3001, every), 3000]
    np.testing.assert_array_equal(res.t, mem.t[idx])
    np.testing.assert_array_equal(res.thrust, mem.thrust[idx])
    assert len(res.t) <= 101 and res.n_rows == 3001 and res.accum == mem.accum


def test_load_timeseries_selects_keys_and_strides(tmp_path):
    scn = make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=2.0)
    _stream(scn, tmp_path / "timeseries.parquet")
    full = store.load_timeseries(tmp_path)
    part = uvdp_mj.load_timeseries(tmp_path, ["t", "eta"], max_rows=50)
    assert set(part) == {"t", "eta", "thruster_names", "units", "meta"}
    assert len(part["t"]) <= 50 and part["t"][0] == 0.0 and part["t"][-1] == full["t"][-1]
    every = store.load_timeseries(tmp_path, ["thrust"], every=7)["thrust"]
    np.testing.assert_array_equal(every, full["thrust"][np.r_[np.arange(0, 2001, 7), 2000]])
    # arrays the caller owns, whole or strided (not Arrow's read-only views)
    assert all(full[k].flags.writeable for k in ("t", "eta", "wave_elevation"))
    assert part["t"].flags.writeable and every.flags.writeable
    with pytest.raises(KeyError, match="no key 'etta'"):
        store.load_timeseries(tmp_path, ["etta"])
    with pytest.raises(FileNotFoundError, match="no time series"):
        store.load_timeseries(tmp_path / "nowhere")
    # a third party reads it without this package: one float64 column per component
    t = pq.read_table(tmp_path / "timeseries.parquet", columns=["t", "eta[5]", "thrust[7]"])
    np.testing.assert_array_equal(t.column("eta[5]").to_numpy(), full["eta"][:, 5])


def test_uvdp_run_streams_and_draws_from_the_store(tmp_path):
    # 30 s recorded every step: 30 001 rows, more than the 20 000 the figures and recording draw
    out = tmp_path / "run"
    proc = uvdp("run", PROJECTED, "--out", out, "--set", "scenario.duration=30",
                "--set", "output.decimation=1", "--set", "output.compare={}", cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["figures", "recording.rrd", "summary.json", "timeseries.parquet"]
    ts = uvdp_mj.load_timeseries(out, ["t"])
    assert len(ts["t"]) == 30001 and ts["meta"]["n_rows"] == 30001
    view = store.read_result(out)
    assert len(view.t) <= store.MAX_VIEW_ROWS and view.t[-1] == 30.0
    s = json.loads((out / "summary.json").read_text())
    assert s["n_samples"] == 30001 and s["files"]["timeseries"] == "timeseries.parquet"
    # the loop's CPU time (steps per CPU second compare runs on a loaded machine) and the
    # process's peak RSS are in the summary (present and consistent; their size is uvdp bench's)
    assert 0 < s["cpu_time"] and s["steps_per_cpu_second"] == pytest.approx(30000 / s["cpu_time"])
    assert isinstance(s["peak_rss_bytes"], int) and s["peak_rss_bytes"] > 0


def test_a_long_run_states_the_rows_and_bytes_it_will_write(capsys):
    """The note before a long run counts the built record's columns, controller internals
    included (the earlier estimate left them out and said "≤" while 60 of 167 columns were
    internals), and one row per 100 steps plus the final state."""
    from uvdp_mj.interfaces.cli import _note_output_size
    from uvdp_mj.simulation.state import record_columns

    scn = load_scenario(REPO / "scenarios" / "long" / "soak_24h.toml")
    prepared = simmod.build(scn, record="stream")
    n_int = sum(prepared.internal_sizes.values())
    cols = record_columns(prepared.vehicle.n_thrusters, n_int)
    assert n_int > 0 and cols == prepared.layout["internals"].stop
    _note_output_size(scn, prepared)
    err = capsys.readouterr().err
    rows = 86_400_000 // 100 + 1
    assert f"{rows:,} rows, {rows * cols * 8 / 1e9:.2g} GB as float64" in err, err
    short = simmod.build(
        make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=1.0), record="stream"
    )  # 1 001 rows: below 100 MB, nothing said
    _note_output_size(
        make_scenario(PROJECTED, keep_expect=True, **NOISY, scenario__duration=1.0), short
    )
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    "duration, decimation, rows",
    [
        # 20 s at decimation 10: 2 001 rows, fewer than one buffer of the default 4 096: only the
        # final flush writes anything (the case: 1 500 of 2 001 rows without it)
        (20.0, 10, None),
        # 7.3 s at decimation 7 (7 300 steps: not a multiple of 7, the final state is its own row)
        # in buffers of 300 rows: 1 044 rows, the last buffer partial
        (7.3, 7, 300),
        # 4.0 s at decimation 3 in buffers of 128: several flushes mid-run and a partial last one
        (4.0, 3, 128),
    ],
)
def test_the_last_partial_buffer_is_written_and_summarised(
    tmp_path, monkeypatch, duration, decimation, rows
):
    """The stream's final partial buffer: the rows, the final row and the summary of a streamed
    run with decimation > 1 and a length that is not a multiple of the buffer equal the in-memory
    run's (the number of rows counted by hand, not from the code)."""
    from uvdp_mj.simulation.metrics import summarize

    scn = make_scenario(
        PROJECTED,
        keep_expect=True,
        **{**NOISY, "output.decimation": decimation},
        scenario__duration=duration,
    )
    mem = simmod.run(scn)
    n_steps = round(duration / 0.001)
    expected_rows = n_steps // decimation + 1 + (1 if n_steps % decimation else 0)
    assert len(mem.t) == mem.n_rows == expected_rows
    res, w = _stream(scn, tmp_path / "ts.parquet", monkeypatch, rows=rows)
    assert w.rows == res.n_rows == expected_rows
    ts = store.load_timeseries(tmp_path / "ts.parquet")
    assert len(ts["t"]) == expected_rows and ts["meta"]["n_rows"] == expected_rows
    assert ts["t"][-1] == pytest.approx(duration, abs=1e-9)  # the final state, at t = duration
    for key in ARRAYS:
        np.testing.assert_array_equal(ts[key], getattr(mem, key), err_msg=key)
    # the streamed Result's final row is the run's final state: the summary is the in-memory one
    assert res.t[-1] == mem.t[-1] == ts["t"][-1]
    np.testing.assert_array_equal(res.eta[-1], mem.eta[-1])
    s_mem, s_stream = summarize(mem, scn), summarize(res, scn)
    for key in ("final_pose_error", "rms_error", "iae", "settling_time", "n_samples"):
        assert s_stream[key] == s_mem[key], key
    assert s_stream["n_samples"] == expected_rows


def test_uvdp_run_of_a_20_s_paper_case_writes_every_row_and_the_final_error(tmp_path):
    """`uvdp run` of the 20 s projected paper case (decimation 10: 2 001 rows, one partial buffer)
    writes every row and reports the final error of t = 20 s, the in-memory run's."""
    from uvdp_mj.simulation.metrics import summarize

    out = tmp_path / "run"
    proc = uvdp("run", PROJECTED, "--out", out, "--set", "scenario.duration=20",
                "--set", "output.compare={}", "--no-rerun", "--no-plots", cwd=tmp_path)  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    ts = uvdp_mj.load_timeseries(out, ["t", "eta"])
    assert len(ts["t"]) == 2001 and ts["t"][-1] == pytest.approx(20.0)
    scn = load_scenario(PROJECTED, overrides={"scenario.duration": 20.0, "output.compare": {}})
    mem = simmod.run(scn)
    np.testing.assert_array_equal(ts["eta"][-1], mem.eta[-1])
    s = json.loads((out / "summary.json").read_text())
    assert s["n_samples"] == 2001
    assert s["final_pose_error"] == summarize(mem, scn)["final_pose_error"]
