"""What a run with [navigation] draws (issue 21 items 1 and 5): Figs. 11–13 beside Figs. 4–8, their
data equal to the recorded arrays (the data-preparation functions, not pixels), and the rerun
recording's navigation entities (estimated path, USBL fixes, DVL beams by lock state) read back from
the .rrd; the measurement tables' innovation columns survive the store."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import REPO

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.interfaces import figures, output
from uvdp_mj.simulation import sim as simmod
from uvdp_mj.simulation import store

NAV = REPO / "scenarios" / "navigation" / "rexrov_usbl_ekf.toml"
NAV_FIGS = ("fig11_estimation_error.png", "fig12_innovations.png", "fig13_control_error.png")


@pytest.fixture(scope="module")
def nav_run(tmp_path_factory):
    scn = load_scenario(NAV, overrides={"scenario.duration": 8.0})
    s = simmod.build(scn, record="stream")
    out, _ = output.stream_run(
        s, scn, tmp_path_factory.mktemp("nav") / "run",
        lambda sim, sink: simmod.execute(sim, sink=sink), rerun=True, plots=True,
    )  # fmt: skip
    return out


def test_nav_figures_are_written(nav_run):
    summary = json.loads((nav_run / "summary.json").read_text())
    names = [f.split("/")[-1] for f in summary["files"]["figures"]]
    for name in NAV_FIGS:
        assert name in names and (nav_run / "figures" / name).stat().st_size > 10_000, name
    assert summary["peak_rss_bytes_by_process"]["drawing"] is not None  # drawn by the child


def _wrap_deg(a):
    return np.rad2deg((a + np.pi) % (2 * np.pi) - np.pi)


def test_figure_data_equal_the_recorded_arrays(nav_run):
    view = store.read_result(nav_run)
    ts = store.load_timeseries(nav_run)
    eta, eta_hat, std, ref = ts["eta"], ts["eta_hat"], ts["estimate_std"], ts["eta_ref"]
    assert len(view.t) == len(ts["t"])
    d = figures.estimation_error_data(view)
    np.testing.assert_allclose(d["error"][:, :3], eta_hat[:, :3] - eta[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["error"][:, 3:], _wrap_deg(eta_hat[:, 3:] - eta[:, 3:]),
                               rtol=0, atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(d["band"][:, :3], 3 * std[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["band"][:, 3:6], 3 * np.rad2deg(std[:, 3:6]), rtol=1e-12)
    assert np.all(d["band"][len(d["t"]) // 2 :, :3] > 0)  # the EKF's σ is not zero
    c = figures.control_error_data(view)
    np.testing.assert_allclose(c["truth"][:, :3], ref[:, :3] - eta[:, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(c["estimate"][:, :3], ref[:, :3] - eta_hat[:, :3], atol=1e-12)
    np.testing.assert_allclose(c["estimate"][:, 3:], _wrap_deg(ref[:, 3:] - eta_hat[:, 3:]),
                               atol=1e-9)  # fmt: skip
    tables = store.load_measurements(nav_run)
    inn = {x["name"]: x for x in figures.innovation_data(store.read_measurement_tables(nav_run))}
    assert set(inn) == {"usbl", "dvl", "depth", "ahrs"}  # the IMU has no innovation
    for name, x in inn.items():
        ex = tables[name].extra
        np.testing.assert_array_equal(x["t"], tables[name].t_valid)
        np.testing.assert_allclose(x["normalised"], ex["innovation"] / ex["innovation_std"],
                                   rtol=1e-15, equal_nan=True)  # fmt: skip
        np.testing.assert_array_equal(x["gate"], ex["gate"])
        assert (ex["gate"] == 1).sum() >= len(ex["gate"]) - 3, name  # nearly every sample fused


def test_innovation_columns_in_the_store(nav_run):
    import pyarrow.parquet as pq

    cols = pq.read_table(nav_run / "measurements" / "usbl.parquet").column_names
    for c in ("innovation[0]", "innovation[2]", "innovation_std[1]", "nis", "gate"):
        assert c in cols, c
    imu = pq.read_table(nav_run / "measurements" / "imu.parquet").column_names
    assert "innovation[0]" not in imu and "gate" in imu
    t = store.load_measurements(nav_run)
    assert set(t["imu"].extra["gate"].tolist()) == {-3}  # not processed as a measurement
    g = t["dvl"].extra["geometry"]
    assert g["beam_angle"] > 0 and g["max_range"] > 0 and len(g["R_m"]) == 9


def _chunks(path):
    from rerun.chunk import RrdReader

    rows, static, colors = {}, set(), {}
    for c in RrdReader(path).stream().to_chunks():
        if c.is_static:
            static.add(c.entity_path)
            continue
        rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
        if c.entity_path.endswith("/beams"):
            batch = c.to_record_batch()
            col = [n for n in batch.schema.names if n.endswith("colors")][0]
            import pyarrow as pa

            colors.setdefault(c.entity_path, []).append(
                pa.array(batch.column(col)).flatten().to_numpy(zero_copy_only=False)
            )
    return rows, static, colors


def test_recording_has_the_navigation_entities(nav_run):
    from uvdp_mj.interfaces.rerun_sink import BEAM_COLORS

    rows, static, colors = _chunks(nav_run / "recording.rrd")
    t = store.load_measurements(nav_run)
    usbl, dvl = t["usbl"], t["dvl"]
    assert "/world/trajectory_estimate" in static and "/world/trajectory" in static
    assert "/world/nav/usbl/all_fixes" in static
    assert rows["/world/nav/usbl/fixes"] == int(usbl.valid[:, 0].sum()) > 0
    assert rows["/world/nav/dvl/beams"] == len(dvl.t_valid)  # one row of 4 beams per sample
    n = len(store.read_result(nav_run).t)
    assert rows["/plots/nees"] == n and rows["/plots/eta_hat/x"] == n
    # the beams' colours are their lock states: one colour per beam, locked = a measured range
    col = np.concatenate(colors["/world/nav/dvl/beams"]).astype(np.uint32)
    locked = np.isfinite(dvl.value[:, 4:8]).ravel()
    rgba = lambda c: (c[0] << 24) | (c[1] << 16) | (c[2] << 8) | 255  # noqa: E731
    want = np.where(locked, rgba(BEAM_COLORS[True]), rgba(BEAM_COLORS[False]))
    np.testing.assert_array_equal(col, want)


def test_beam_directions_are_the_sensors():
    from uvdp_mj.interfaces.rerun_sink import janus_directions as drawn
    from uvdp_mj.navigation.sensors import janus_directions

    for a in (0.3, 0.5236, 0.7):
        np.testing.assert_allclose(drawn(a), janus_directions(a), rtol=0, atol=1e-15)


def test_no_navigation_figures_without_navigation(tmp_path):
    scn = load_scenario(REPO / "scenarios" / "paper_case_projected.toml",
                        overrides={"scenario.duration": 1.0, "output.compare": {}})  # fmt: skip
    s = simmod.build(scn, record="stream")
    out, _ = output.stream_run(s, scn, tmp_path / "run",
                               lambda sim, sink: simmod.execute(sim, sink=sink), rerun=True)  # fmt: skip
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert not set(NAV_FIGS) & set(names) and len(names) == 5
    rows, static, _ = _chunks(out / "recording.rrd")
    assert not [p for p in list(rows) + list(static) if "/nav/" in p or "estimate" in p]
