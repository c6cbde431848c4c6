"""Navigation inside the compiled loop (uvdp_mj.navigation.loopkernels / loopstate): the single-
sample measurement equals the vectorised one, the error windows stream the same draws as one piece,
and a pure-numba mini loop (h = 1 ms, control every 10 ms) driving nav_sample / nav_deliver along a
kinematic truth gives the offline replay's estimate (run_observer, same draws) and its accuracy."""

import math

import numpy as np
import pytest
from numba import njit

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.navigation import reference
from uvdp_mj.navigation.kernels import MV
from uvdp_mj.navigation.loopkernels import (
    NAV_OK,
    measure_one,
    nav_deliver,
    nav_nees,
    nav_sample,
)
from uvdp_mj.navigation.loopstate import MAX_SENSORS, NavBlock
from uvdp_mj.navigation.observers import inverse_dynamics, run_observer
from uvdp_mj.navigation.sensors import (
    ErrorStream,
    Seabed,
    error_rows,
    generate_streamed,
    measure,
    parse_sensors,
    seabed_row,
    spec_row,
)
from uvdp_mj.navigation.truth import sinusoidal_trajectory
from uvdp_mj.physics.vehicle import describe, load_model

SEABED = Seabed(depth=130.0)
H = 0.001
CTRL = 10


@pytest.fixture(scope="module")
def rexrov():
    from uvdp_mj.core.data import models_dir

    return describe(load_model(models_dir() / "rov6dof.xml"))


def suite(usbl_latency=0.0, usbl_outliers=None, dvl_dropout=None, ahrs_bias=None):
    usbl = {"kind": "usbl", "rate": 1.0, "noise": 0.005, "latency": usbl_latency}
    if usbl_outliers:
        usbl["outliers"] = usbl_outliers
    dvl = {
        "kind": "dvl", "rate": 5.0, "noise": [0.002, 0.003], "max_range": 100.0,
        "position": [0.5, 0.0, 0.6],
    }  # fmt: skip
    if dvl_dropout:
        dvl["dropout"] = dvl_dropout
    imu = {
        "kind": "imu", "rate": 100.0, "noise": [0.01, 0.02],
        "bias": {"model": "random_walk", "sigma": [3e-4] * 3 + [2e-3] * 3},
    }  # fmt: skip
    ahrs = {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.1, 0.5]}
    if ahrs_bias:
        ahrs["bias"] = ahrs_bias
    depth = {"kind": "depth", "rate": 10.0, "noise": 0.02, "position": [-0.5, 0.0, -0.3]}
    return parse_sensors([usbl, dvl, imu, depth, ahrs], seabed=SEABED)


def trajectory(duration, dt=H, amp=(1.0, 1.0, 0.3, 0.03, 0.03, 0.2)):
    return sinusoidal_trajectory(
        duration, dt, [20.0, -10.0, 100.0, 0.0, 0.0, 0.4], amp, [40.0, 55.0, 30.0, 20.0, 25.0, 60.0],
        [0.0, 1.0, 2.0, 0.5, 1.5, 0.3],
    )  # fmt: skip


# ------------------------------------------------------------------------------------------------
# 1. measure_one = measure, every kind
# ------------------------------------------------------------------------------------------------
KIND_TABLES = [
    {"kind": "usbl", "rate": 1.0, "noise": 0.01, "transceiver": [3.0, -2.0, 1.0], "latency": 0.2,
     "position": [0.2, -0.1, 0.3], "orientation": [1, 2, 3],
     "bias": {"constant": [0.1, -0.2, 0.05], "model": "random_walk", "sigma": 0.01},
     "dropout": {"probability": 0.2, "burst": 2}, "outliers": {"probability": 0.2, "magnitude": 5},
     "outages": [[10.0, 5.0], [40.0, 20.0]]},
    {"kind": "dvl", "rate": 5.0, "noise": [0.01, 0.003], "max_range": 40.0, "min_range": 0.5,
     "beam_angle": 25.0, "position": [0.5, 0.1, 0.6], "orientation": [0, 0, 45],
     "dropout": {"probability": 0.3, "burst": 2}, "outliers": {"probability": 0.1, "magnitude": 1},
     "bias": {"constant": [0.01, 0, 0], "model": "gauss_markov", "sigma": 0.002, "tau": 10.0},
     "outages": [[70.0, 10.0]]},
    {"kind": "depth", "rate": 10.0, "noise": 0.02, "position": [-0.5, 0.0, -0.3],
     "dropout": {"probability": 0.1}, "outliers": {"probability": 0.1, "magnitude": 2}},
    {"kind": "ahrs", "rate": 10.0, "noise": [0.1, 0.2, 0.5], "orientation": [2, -3, 170],
     "bias": {"model": "gauss_markov", "sigma": [0, 0, 1.0], "tau": 50.0}},
    {"kind": "imu", "rate": 100.0, "noise": [0.01, 0.02], "position": [0.3, -0.2, 0.1],
     "orientation": [3, 1, -20], "bias": {"model": "random_walk", "sigma": [1e-3] * 6},
     "outliers": {"probability": 0.05, "magnitude": 0.5}},
    {"kind": "gps", "rate": 1.0, "noise": 1.5, "position": [0.0, 0.0, -0.4],
     "dropout": {"probability": 0.1}},
]  # fmt: skip


@njit(cache=True)
def _measure_rows(sp, ew, sb, t, eta, nu, nud, val, vld, ta):
    for j in range(t.shape[0]):
        ta[j] = measure_one(sp, ew[j], sb, t[j], eta[j], nu[j], nud[j], val[j], vld[j])


@pytest.mark.parametrize("table", KIND_TABLES, ids=[d["kind"] for d in KIND_TABLES])
def test_measure_one_equals_measure(table):
    sb = Seabed(depth=30.0, slope=(4.0, -3.0))
    (spec,) = parse_sensors([table], seabed=sb)
    g = np.random.default_rng(7)
    n = 400
    t = np.sort(g.uniform(0, 100, n))
    eta = np.column_stack([
        g.normal(0, 20, n), g.normal(0, 20, n),
        # depths spanning the DVL's lock range (beams lost beyond 40 m slant, below 0.5 m) and the
        # GPS's surface band
        g.uniform(-1.0, 30.0, n) if spec.kind != "gps" else g.uniform(-0.5, 1.5, n),
        g.normal(0, 0.3, n), g.normal(0, 0.3, n), g.uniform(-math.pi, math.pi, n),
    ])  # fmt: skip
    nu = g.normal(0, 0.5, (n, 6))
    nud = g.normal(0, 0.3, (n, 6))
    err = ErrorStream(spec, np.random.default_rng(3)).draw(n)
    ref = reference.measure(spec, t, eta, nu, nud, err, sb)  # the vectorised NumPy oracle
    val = np.zeros((n, MV))
    vld = np.zeros((n, MV))
    ta = np.zeros(n)
    _measure_rows(
        spec_row(spec), error_rows(spec, err), seabed_row(sb), t, eta, nu, nud, val, vld, ta
    )
    d = spec.DIM
    np.testing.assert_array_equal(vld[:, :d] != 0, ref.valid)
    np.testing.assert_allclose(val[:, :d], ref.value, rtol=1e-12, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(ta, ref.t_avail, rtol=1e-12, atol=1e-12)
    some_valid = ref.valid.any(axis=1)
    assert some_valid.any()
    if spec.kind == "dvl":  # every lock count: beam loss by range and dropout, 3-beam solutions
        nlock = ref.extra["lock"].sum(axis=1)
        assert {0, 1, 2, 3, 4} <= set(nlock.tolist()), np.bincount(nlock)
    if spec.kind == "gps":
        assert 0.2 < ref.valid[:, 0].mean() < 0.8
    got = measure(spec, t, eta, nu, nud, err, sb)  # the offline tables: the same kernel
    np.testing.assert_array_equal(got.valid, ref.valid)
    np.testing.assert_allclose(got.value, ref.value, rtol=1e-12, atol=1e-12, equal_nan=True)
    if spec.outages:  # the compiled twin loses the same samples in the windows
        out = ref.extra["outage"]
        assert out.sum() > 5 and not ref.valid[out].any() and not vld[out].any()


# ------------------------------------------------------------------------------------------------
# 2. the error stream: pieces = one piece
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("table", KIND_TABLES, ids=[d["kind"] for d in KIND_TABLES])
def test_error_stream_pieces_equal_one_draw(table):
    (spec,) = parse_sensors([table], seabed=SEABED)
    one = ErrorStream(spec, np.random.default_rng(5)).draw(60)
    st = ErrorStream(spec, np.random.default_rng(5))
    parts = [st.draw(n) for n in (1, 0, 7, 23, 29)]
    for f in ("normals", "bias", "dropped", "outlier", "outlier_vec"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(p, f) for p in parts]), getattr(one, f)
        )


# ------------------------------------------------------------------------------------------------
# 3. the mini loop
# ------------------------------------------------------------------------------------------------
@njit(cache=True)
def mini_loop(k0, k_end, n_steps, h, ctrl, loop_order, eta, nu, nud, tau, nf, ni, out, nees):
    """Steps k0 … k_end−1 (… n_steps at the end) of a loop on a recorded truth: on control steps
    nav_deliver (before sampling in the loop's order, after it otherwise), nav_sample each step.
    out: (n_ctrl, 24) rows η̂, ν̂, σ12. Returns False at a non-finite estimate."""
    eh = np.empty(6)
    nh = np.empty(6)
    sd = np.empty(12)
    last = k_end if k_end == n_steps else k_end - 1
    for k in range(k0, last + 1):
        t = k * h
        if loop_order:
            if k % ctrl == 0:
                if not nav_deliver(t, eta[k], nu[k], tau[k], nf, ni, eh, nh, sd):
                    return False
                c = k // ctrl
                out[c, :6] = eh
                out[c, 6:12] = nh
                out[c, 12:] = sd
                nees[c] = nav_nees(eta[k], nu[k], nf, ni)
            nav_sample(k, t, eta[k], nu[k], nud[k], nf, ni)
        else:
            nav_sample(k, t, eta[k], nu[k], nud[k], nf, ni)
            if k % ctrl == 0:
                if not nav_deliver(t, eta[k], nu[k], tau[k], nf, ni, eh, nh, sd):
                    return False
                c = k // ctrl
                out[c, :6] = eh
                out[c, 6:12] = nh
                out[c, 12:] = sd
                nees[c] = nav_nees(eta[k], nu[k], nf, ni)
    return True


def drive(blk, eta, nu, nud, tau=None, loop_order=True, chunk=5000):
    n_steps = len(eta) - 1
    tau = np.zeros((len(eta), 6)) if tau is None else tau
    out = np.full((n_steps // CTRL + 1, 24), np.nan)
    nees = np.full(n_steps // CTRL + 1, np.nan)
    k0 = 0
    while True:
        k_end = min(k0 + chunk, n_steps)
        blk.refill(k0, k_end)
        assert mini_loop(
            k0, k_end, n_steps, H, CTRL, loop_order, eta, nu, nud, tau, blk.nf, blk.ni, out, nees
        )
        if k_end >= n_steps:
            break
        k0 = k_end
    blk.flush()
    assert blk.status == NAV_OK
    return out, nees


def _offline(specs, t, eta, nu, nud, observer, seed, causal, **kw):
    rng_s, rng_o = np.random.default_rng(seed).spawn(2)
    meas = generate_streamed(specs, t, eta, nu, nud, rng_s, SEABED)
    return run_observer(
        t, eta, nu, nud, specs, observer, seabed=SEABED, measurements=meas, causal=causal,
        rng_observer=rng_o, record_every=CTRL, **kw,
    )  # fmt: skip


def _block(specs, observer, eta, nu, seed, vehicle=None, chunk=5000, params=None):
    p = {"initial_eta": eta[0], "initial_nu": nu[0]} | (params or {})
    return NavBlock.build(
        specs, observer, p, vehicle, H, (len(eta) - 1) * H, np.random.default_rng(seed),
        seabed=SEABED, control_period=CTRL * H, chunk_steps=chunk,
    )  # fmt: skip


@pytest.mark.parametrize("loop_order", [True, False], ids=["loop-order", "sample-first"])
def test_mini_loop_ekf_equals_offline_replay(loop_order):
    specs = suite(
        usbl_latency=0.3,
        usbl_outliers={"probability": 0.15, "magnitude": 30.0},
        dvl_dropout={"probability": 0.2, "burst": 3},
        ahrs_bias={"model": "gauss_markov", "sigma": [0, 0, 1.0], "tau": 100.0},
    )
    t, eta, nu, nud = trajectory(20.0)
    blk = _block(specs, "ekf", eta, nu, seed=4, chunk=1700)  # chunks not aligned to the periods
    out, nees = drive(blk, eta, nu, nud, loop_order=loop_order, chunk=1700)
    ref = _offline(specs, t, eta, nu, nud, "ekf", 4, causal=loop_order, nees=True)
    # the block's measurement tables are the offline tables of the same draws
    for a, b in zip(blk.tables(), ref["measurements"], strict=True):
        np.testing.assert_allclose(a.t_valid, b.t_valid, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.t_avail, b.t_avail, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a.valid, b.valid)
        np.testing.assert_allclose(a.value, b.value, rtol=1e-12, atol=1e-12, equal_nan=True)
    dev = {
        "eta_hat": np.max(np.abs(out[:, :6] - ref["eta_hat"])),
        "nu_hat": np.max(np.abs(out[:, 6:12] - ref["nu_hat"])),
        "estimate_std": np.max(np.abs(out[:, 12:] - ref["estimate_std"])),
        "nees": np.nanmax(np.abs(nees - ref["nees"]) / np.maximum(1.0, np.abs(ref["nees"]))),
    }
    print(f"mini loop vs offline ({'loop order' if loop_order else 'sample first'}): {dev}")
    for key, d in dev.items():
        assert d < 1e-9, (key, d)
    assert blk.diag()[0, 3] > 0  # the gate rejected USBL outliers in the loop too


def test_mini_loop_error_windows_stream_identically():
    """Chunks of 1700 steps vs one chunk: the same tables and estimates, bit for bit."""
    specs = suite(dvl_dropout={"probability": 0.2, "burst": 3})
    t, eta, nu, nud = trajectory(8.0)
    a = _block(specs, "ekf", eta, nu, seed=9, chunk=1700)
    b = _block(specs, "ekf", eta, nu, seed=9, chunk=len(t))
    oa, _ = drive(a, eta, nu, nud, chunk=1700)
    ob, _ = drive(b, eta, nu, nud, chunk=len(t))
    np.testing.assert_array_equal(oa, ob)
    for x, y in zip(a.tables(), b.tables(), strict=True):
        np.testing.assert_array_equal(x.value, y.value)
        np.testing.assert_array_equal(x.t_avail, y.t_avail)


def test_mini_loop_passive_equals_offline_replay(rexrov):
    specs = suite()
    t, eta, nu, nud = trajectory(12.0)
    tau = np.tile(inverse_dynamics(rexrov, eta[:1], nu[:1], nud[:1])[0], (len(t), 1))
    params = {"initial_eta": eta[0] + 0.3}
    blk = _block(specs, "passive", eta, nu, seed=6, vehicle=rexrov, params=params)
    out, _ = drive(blk, eta, nu, nud, tau=tau)
    ref = _offline(specs, t, eta, nu, nud, "passive", 6, causal=True, vehicle=rexrov, tau=tau,
                   params=params)  # fmt: skip
    d = np.max(np.abs(out[:, :12] - np.hstack([ref["eta_hat"], ref["nu_hat"]])))
    print(f"passive mini loop vs offline: max |Δ| = {d:.3g}")
    assert d < 1e-9
    assert np.all(np.isnan(out[:, 12:]))


def test_mini_loop_truth_is_the_true_state():
    specs = suite()
    t, eta, nu, nud = trajectory(2.0)
    blk = _block(specs, "truth", eta, nu, seed=1)
    out, _ = drive(blk, eta, nu, nud)
    np.testing.assert_array_equal(out[:, :6], eta[::CTRL])
    np.testing.assert_array_equal(out[:, 6:12], nu[::CTRL])
    np.testing.assert_array_equal(out[:, 12:], 0.0)
    # no navigation at all: the placeholder block, same behaviour
    empty = NavBlock.empty(H)
    assert empty.nf.size == 1
    out2, _ = drive(empty, eta, nu, nud)
    np.testing.assert_array_equal(out2, out)


def test_mini_loop_rexrov_100m_ekf_rms_below_half_the_usbl_noise():
    """The offline acceptance case (tests/test_nav_observers.py) through the loop's calls:
    RexROV-like station keeping at 100 m, USBL 0.5 % of slant range at 1 Hz + DVL 5 Hz + IMU
    100 Hz + depth + AHRS; 3-D position error RMS after 30 s ≤ half the raw USBL fixes'."""
    specs = suite()
    t, eta, nu, nud = trajectory(300.0, amp=(0.3, 0.3, 0.1, 0.01, 0.01, 0.03))
    blk = _block(specs, "ekf", eta, nu, seed=5)
    out, _ = drive(blk, eta, nu, nud)
    m = blk.tables()[0]
    idx = np.rint(m.t_valid / H).astype(int)
    raw = m.value - eta[idx, :3]
    raw_rms = float(np.sqrt(np.mean(np.sum(raw**2, axis=1))))
    tc = np.arange(out.shape[0]) * CTRL * H
    e = out[tc >= 30.0, :3] - eta[::CTRL][tc >= 30.0, :3]
    ekf_rms = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    print(
        f"mini loop RexROV at 100 m: EKF position RMS {ekf_rms:.3f} m vs raw USBL {raw_rms:.3f} m"
    )
    assert ekf_rms <= 0.5 * raw_rms


# ------------------------------------------------------------------------------------------------
# 4. bad input
# ------------------------------------------------------------------------------------------------
def _one_line(exc, key):
    msg = str(exc.value)
    assert msg.startswith(key + ":") and "\n" not in msg, msg


def test_block_bad_input_names_the_key(rexrov):
    eta, nu = np.zeros((2, 6)), np.zeros((2, 6))
    many = parse_sensors([{"kind": "depth", "rate": 1.0}] * (MAX_SENSORS + 1))
    with pytest.raises(UvdpInputError) as e:
        _block(many, "ekf", eta, nu, 0, rexrov)
    _one_line(e, "navigation.sensors")
    fast = parse_sensors([{"kind": "depth", "rate": 1.0}, {"kind": "imu", "rate": 2000.0}])
    with pytest.raises(UvdpInputError) as e:
        _block(fast, "truth", eta, nu, 0)
    _one_line(e, "navigation.sensors[1].rate")
    with pytest.raises(UvdpInputError) as e:
        _block(suite(), "kalman", eta, nu, 0)
    _one_line(e, "navigation.observer")
    no_imu = parse_sensors([{"kind": "usbl", "rate": 1.0}])
    with pytest.raises(UvdpInputError) as e:
        _block(no_imu, "ekf", eta, nu, 0)
    _one_line(e, "navigation.observer")


def test_period_not_a_whole_number_of_steps_is_rounded_and_noted():
    specs = parse_sensors([{"kind": "depth", "rate": 3.0}, {"kind": "depth", "rate": 10.0}])
    t, eta, nu, nud = trajectory(2.0)
    blk = _block(specs, "truth", eta, nu, 0)
    assert len(blk.notes) == 1 and "\n" not in blk.notes[0]
    assert blk.notes[0].startswith("navigation.sensors[0].rate: 3 Hz")
    assert "every 333 steps" in blk.notes[0]
    assert blk.specs[0].rate == pytest.approx(1.0 / 0.333)
    drive(blk, eta, nu, nud)
    tv = blk.tables()[0].t_valid
    np.testing.assert_allclose(np.diff(tv), 0.333, atol=1e-12)
    np.testing.assert_allclose(np.diff(blk.tables()[1].t_valid), 0.1, atol=1e-12)


def test_missing_refill_and_full_queue_are_reported():
    from uvdp_mj.navigation.loopkernels import H_NOVER, H_STATUS, NAV_QUEUE, NAV_WINDOW

    specs = suite()
    z = np.zeros(6)
    blk = _block(specs, "truth", np.zeros((2, 6)), np.zeros((2, 6)), 0)
    nav_sample(0, 0.0, z, z, z, blk.nf, blk.ni)  # no refill: no error rows drawn
    assert blk.ni[H_STATUS] == NAV_WINDOW
    blk = _block(specs, "truth", np.zeros((5001, 6)), np.zeros((5001, 6)), 0)
    blk.refill(0, 5000)
    for k in range(0, 5000, 10):  # IMU samples never delivered: its 4-item queue fills
        nav_sample(k, k * H, z, z, z, blk.nf, blk.ni)
    assert blk.ni[H_STATUS] == NAV_QUEUE and blk.ni[H_NOVER] > 0


def test_one_compiled_signature_for_every_block(rexrov):
    """The flat block keeps the loop's compiled signature whatever the sensors and the observer."""
    t, eta, nu, nud = trajectory(1.0)
    blocks = [
        NavBlock.empty(H),
        _block(suite(), "truth", eta, nu, 0),
        _block(suite()[:3], "ekf", eta, nu, 0),
        _block(suite(), "passive", eta, nu, 0, vehicle=rexrov),
    ]
    for blk in blocks:
        drive(blk, eta, nu, nud)
    assert len(mini_loop.nopython_signatures) == 1, mini_loop.nopython_signatures
