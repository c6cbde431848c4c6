"""The EKF's innovations in the record (issue 21 item 2): the kernel equals its NumPy twin, the
loop's tables equal the offline replay, the recorded innovation is z − h(x̂⁻) recomputed here
from the filter's state, and on a consistent case the normalised innovations have mean 0 and the
NIS mean is the measurement dimension (χ² bounds)."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from tests.test_nav_loop import _block, _offline, drive
from tests.test_nav_loop import suite as loop_suite
from tests.test_nav_loop import trajectory as loop_trajectory
from tests.test_nav_observers import SEABED, suite, trajectory
from uvdp_mj.navigation.loopstate import GATE_NOT_PROCESSED, INNOVATION_DIM
from uvdp_mj.navigation.observers import S_GATE, make_observer, run_observer
from uvdp_mj.navigation.sensors import generate

KEYS = ("innovation", "innovation_std", "nis")


def _outlier_suite():
    return suite(
        usbl_latency=0.3,
        usbl_outliers={"probability": 0.15, "magnitude": 30.0},
        dvl_dropout={"probability": 0.2, "burst": 3},
        ahrs_bias={"model": "gauss_markov", "sigma": [0, 0, 1.0], "tau": 100.0},
    )


def test_innovations_kernel_equals_reference():
    """Delayed USBL fixes (replays), outliers (gated) and DVL dropouts: every sample's innovation,
    1σ, NIS and gate code are the same from the numba kernel and the NumPy reference."""
    specs = _outlier_suite()
    t, eta, nu, nud = trajectory(12.0)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(11), SEABED)
    kw = dict(seabed=SEABED, measurements=meas, params={"perturb_initial": True})
    a = run_observer(t, eta, nu, nud, specs, "ekf", seed=3, engine="numba", **kw)
    b = run_observer(t, eta, nu, nud, specs, "ekf", seed=3, engine="python", **kw)
    assert a["observer"].ist[5] > 0  # replays happened
    codes = set()
    for s, ia, ib in zip(specs, a["innovations"], b["innovations"], strict=True):
        for key in KEYS:
            np.testing.assert_allclose(ia[key], ib[key], rtol=1e-10, atol=1e-12,
                                       equal_nan=True, err_msg=f"{s.name} {key}")  # fmt: skip
        np.testing.assert_array_equal(ia["gate"], ib["gate"])
        assert ia["innovation"].shape[1] == INNOVATION_DIM[s.kind]
        codes |= set(np.unique(ia["gate"]).tolist())
    assert {1, 0, -1} <= codes  # fused, gated out, nothing to fuse (DVL dropouts) all exercised
    usbl = a["innovations"][0]
    # a gated-out fix is an outlier: its NIS is above the gate, the fused ones' below
    gate = a["observer"].sens[0, S_GATE]
    assert np.all(usbl["nis"][usbl["gate"] == 0] > gate)
    assert np.all(usbl["nis"][usbl["gate"] == 1] <= gate)


def test_loop_tables_carry_the_offline_innovations():
    """The compiled loop's measurement tables (chunks not aligned to the periods) hold the same
    innovations as the offline replay in the loop's order, for every sample."""
    specs = loop_suite(
        usbl_latency=0.3,
        usbl_outliers={"probability": 0.15, "magnitude": 30.0},
        dvl_dropout={"probability": 0.2, "burst": 3},
    )
    t, eta, nu, nud = loop_trajectory(20.0)
    blk = _block(specs, "ekf", eta, nu, seed=4, chunk=1700)
    drive(blk, eta, nu, nud, chunk=1700)
    ref = _offline(specs, t, eta, nu, nud, "ekf", 4, causal=True)
    n_fused = 0
    for s, tab, inn in zip(specs, blk.tables(), ref["innovations"], strict=True):
        ex = tab.extra
        # the last samples may still be queued at the end of the loop (−3); else as offline
        done = ex["gate"] != GATE_NOT_PROCESSED
        assert done.sum() >= len(done) - 2 or s.kind == "imu", s.name
        for key in KEYS:
            np.testing.assert_allclose(ex[key][done], inn[key][done], rtol=1e-9, atol=1e-9,
                                       equal_nan=True, err_msg=f"{s.name} {key}")  # fmt: skip
        np.testing.assert_array_equal(ex["gate"][done], inn["gate"][done])
        n_fused += int((ex["gate"] == 1).sum())
    assert n_fused > 300


def _R(q):
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def _S(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_recorded_innovation_is_measurement_minus_prediction():
    """z − h(x̂⁻) from the filter's state just before each update, written out here (USBL
    p + R r, depth (p + R r)_z, DVL Rᵀv + ω × r, AHRS Θ(R) + [0, 0, b_ψ], with the lever arms of
    ``suite``), and the USBL's σ_y from H P Hᵀ + (k·range)² I; ``delay = ignore`` fuses each on
    arrival, so the prior is the state before the call."""
    specs = suite()
    t, eta, nu, nud = trajectory(6.0)
    meas = generate(specs, t, eta, nu, nud, np.random.default_rng(5), SEABED)
    obs = make_observer("ekf")
    obs.reset(None, specs, {"initial_eta": eta[0], "initial_nu": nu[0], "delay": "ignore"},
              np.random.default_rng(1))  # fmt: skip
    events = sorted((float(m.t_avail[j]), si, j) for si, m in enumerate(meas)
                    for j in range(len(m.t_valid)))  # fmt: skip
    checked = {k: 0 for k in ("usbl", "dvl", "depth", "ahrs")}
    for _, si, j in events:
        m, s = meas[si], specs[si]
        x, P, u = obs.x.copy(), obs.P.copy(), obs.u.copy()
        code = obs.update(si, (m.t_valid[j], m.value[j], m.valid[j]))
        if s.kind == "imu" or code < 0:
            continue
        got_code, y, sy, nis = obs.innovation(si)
        assert got_code == code
        R = _R(x[6:10])
        r = np.asarray(s.position, float)
        p_s = x[:3] + R @ r
        z = np.asarray(m.value[j], float)
        if s.kind == "usbl":
            want = z[:3] - p_s
            H = np.zeros((3, 16))
            H[:, :3] = np.eye(3)
            H[:, 6:9] = -R @ _S(r)
            k = float(np.asarray(s.noise).ravel()[0])
            Sm = H @ P @ H.T + (k * np.linalg.norm(p_s - s.transceiver)) ** 2 * np.eye(3)
            np.testing.assert_allclose(sy, np.sqrt(np.diag(Sm)), rtol=1e-9)
            np.testing.assert_allclose(nis, want @ np.linalg.solve(Sm, want), rtol=1e-8)
        elif s.kind == "depth":
            want = z[:1] - p_s[2]
        elif s.kind == "dvl":
            w = u[3:6] - x[13:16]
            want = z[:3] - (R.T @ x[3:6] + np.cross(w, r))
        else:  # ahrs, mounted straight: Θ(R), roll/pitch/yaw of the ZYX convention
            phi = math.atan2(R[2, 1], R[2, 2])
            theta = -math.asin(R[2, 0])
            psi = math.atan2(R[1, 0], R[0, 0])
            want = np.array([_wrap(z[0] - phi), _wrap(z[1] - theta), _wrap(z[2] - psi - x[16])])
        np.testing.assert_allclose(y, want, rtol=0, atol=1e-9, err_msg=s.kind)
        checked[s.kind] += 1
    assert all(n >= 5 for n in checked.values()), checked


def test_innovations_are_white_and_nis_is_chi2_on_a_consistent_case():
    """Every sensor as the filter models it, no outliers, no gate, P₀ drawn: over N samples of
    each sensor the normalised innovations y/σ have mean 0 within ±3.29/√N and a variance inside
    the χ²(N − 1)/(N − 1) interval; Σ NIS ~ χ²(N·m), its mean inside its interval (all 99.9 %)."""
    specs = suite()
    t, eta, nu, nud = trajectory(40.0)
    r = run_observer(t, eta, nu, nud, specs, "ekf", seed=21, seabed=SEABED,
                     params={"perturb_initial": True, "gate_probability": 1.0})  # fmt: skip
    report = {}
    for s, inn in zip(specs, r["innovations"], strict=True):
        m = INNOVATION_DIM[s.kind]
        if m == 0:
            continue
        ok = inn["gate"] == 1
        N = int(ok.sum())
        assert N >= 30, (s.name, N)
        zn = inn["innovation"][ok] / inn["innovation_std"][ok]
        mean = zn.mean(axis=0)
        nis = inn["nis"][ok]
        lo = stats.chi2.ppf(0.0005, N * m) / N
        hi = stats.chi2.ppf(0.9995, N * m) / N
        report[s.name] = (N, mean.round(3).tolist(), zn.var(axis=0).round(3).tolist(),
                          round(float(nis.mean()), 3), (round(lo, 3), round(hi, 3)))  # fmt: skip
        assert np.all(np.abs(mean) < 3.29 / math.sqrt(N)), (s.name, mean, N)
        v_lo = stats.chi2.ppf(0.0005, N - 1) / (N - 1)
        v_hi = stats.chi2.ppf(0.9995, N - 1) / (N - 1)
        assert np.all((v_lo <= zn.var(axis=0)) & (zn.var(axis=0) <= v_hi)), (s.name, zn.var(0))
        assert lo <= nis.mean() <= hi, (s.name, nis.mean(), lo, hi)
    print("N, mean y/σ, var y/σ, NIS mean, 99.9 % interval:", report)
