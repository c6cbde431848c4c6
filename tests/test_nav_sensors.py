"""Navigation sensors against independent derivations (uvdp_mj.navigation.sensors).

Statistical checks use fixed seeds and 99.9 % bounds (two-sided unless stated): χ² for variances,
binomial for independent rates, Fisher's z for correlations, the Markov-chain variance of a mean for
dropout. A fixed seed makes each check deterministic; the bound says how unlikely a pass of a
wrong model would be for a generic seed.
"""

import math

import numpy as np
import pytest
from scipy import stats

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.navigation.sensors import (
    Bias,
    Seabed,
    bias_path,
    dropout_chain,
    generate,
    parse_sensor,
    parse_sensors,
)
from uvdp_mj.navigation.truth import sinusoidal_trajectory

Z999 = stats.norm.ppf(0.9995)  # 3.29: two-sided 99.9 %


def static_truth(duration, dt, eta0=(0.0, 0.0, 100.0, 0.0, 0.0, 0.0), nu0=None):
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    eta = np.tile(np.asarray(eta0, float), (n, 1))
    nu = np.tile(np.zeros(6) if nu0 is None else np.asarray(nu0, float), (n, 1))
    if nu0 is not None:  # constant body velocity, level, constant heading: straight line
        R = _rz(eta0[5])
        eta[:, :3] += np.outer(t, R @ np.asarray(nu0[:3]))
    return t, eta, nu, np.zeros((n, 6))


def _rz(psi):
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def chi2_ok(sum_sq_over_var, dof, p=0.999):
    lo, hi = stats.chi2.ppf((1 - p) / 2, dof), stats.chi2.ppf((1 + p) / 2, dof)
    return lo <= sum_sq_over_var <= hi, (lo, sum_sq_over_var, hi)


# ------------------------------------------------------------------------------------------------
# configuration errors name the key
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "table, key",
    [
        ({"kind": "sonar", "rate": 1.0}, "navigation.sensors[0].kind"),
        ({"kind": "depth", "rate": -1.0}, "navigation.sensors[0].rate"),
        ({"kind": "depth"}, "navigation.sensors[0].rate"),
        ({"kind": "depth", "rate": 1.0, "latency": 100.0}, "navigation.sensors[0].latency"),
        ({"kind": "depth", "rate": 1.0, "latency": -0.1}, "navigation.sensors[0].latency"),
        ({"kind": "dvl", "rate": 5.0}, "navigation.sensors[0].kind"),
        ({"kind": "depth", "rate": 1.0, "colour": 1}, "navigation.sensors[0].colour"),
        ({"kind": "usbl", "rate": 1.0, "max_range": 5}, "navigation.sensors[0].max_range"),
        ({"kind": "imu", "rate": 1.0, "noise": [1, 2, 3]}, "navigation.sensors[0].noise"),
        (
            {"kind": "depth", "rate": 1.0, "bias": {"model": "gauss_markov", "sigma": 1.0}},
            "navigation.sensors[0].bias.tau",
        ),
        (
            {"kind": "depth", "rate": 1.0, "dropout": {"probability": 0.9, "burst": 2}},
            "navigation.sensors[0].dropout.probability",
        ),
        # outages: inside the run, non-negative, non-overlapping, [t_start, duration] pairs
        ({"kind": "usbl", "rate": 1.0, "outages": [[58.0, 5.0]]}, "navigation.sensors[0].outages"),
        ({"kind": "usbl", "rate": 1.0, "outages": [[-1.0, 5.0]]}, "navigation.sensors[0].outages"),
        ({"kind": "usbl", "rate": 1.0, "outages": [[10.0, 0.0]]}, "navigation.sensors[0].outages"),
        (
            {"kind": "usbl", "rate": 1.0, "outages": [[10.0, 5.0], [14.0, 2.0]]},
            "navigation.sensors[0].outages",
        ),
        (
            {"kind": "usbl", "rate": 1.0, "outages": [[20.0, 5.0], [10.0, 2.0]]},
            "navigation.sensors[0].outages",
        ),
        ({"kind": "usbl", "rate": 1.0, "outages": [10.0, 5.0]}, "navigation.sensors[0].outages"),
        ({"kind": "usbl", "rate": 1.0, "outages": 10.0}, "navigation.sensors[0].outages"),
        (
            {"kind": "usbl", "rate": 1.0, "outages": [[2.0 * i, 1.0] for i in range(9)]},
            "navigation.sensors[0].outages",
        ),
    ],
)
def test_bad_input_names_the_key(table, key):
    with pytest.raises(UvdpInputError) as e:
        parse_sensor(table, 0, duration=60.0, seabed=None)
    assert str(e.value).startswith(key + ":"), str(e.value)
    assert "\n" not in str(e.value)


def test_names_and_units():
    s = parse_sensors(
        [
            {"kind": "ahrs", "rate": 10, "noise": [0.1, 0.2, 0.5], "bias": {"constant": [0, 0, 2]}},
            {"kind": "ahrs", "rate": 10},
            {"kind": "imu", "rate": 100, "noise": [0.01, 0.5]},
        ]
    )
    assert [x.name for x in s] == ["ahrs", "ahrs_1", "imu"]
    np.testing.assert_allclose(s[0].noise, np.radians([0.1, 0.2, 0.5]))
    np.testing.assert_allclose(s[0].bias.constant, [0, 0, math.radians(2)])
    np.testing.assert_allclose(s[2].noise, [0.01, math.radians(0.5)])
    with pytest.raises(UvdpInputError, match=r"navigation.sensors\[1\].name"):
        parse_sensors([{"kind": "depth", "rate": 1}, {"kind": "depth", "rate": 1, "name": "depth"}])


# ------------------------------------------------------------------------------------------------
# rate and latency
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("rate", [1.0, 5.0, 8.0, 100.0])
def test_rate_and_latency(rate):
    t, eta, nu, nud = static_truth(10.0, 0.001)
    spec = parse_sensor({"kind": "depth", "rate": rate, "latency": 0.25})
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(0))
    n = math.floor(10.0 * rate + 1e-9) + 1
    assert len(m.t_valid) == n
    np.testing.assert_allclose(np.diff(m.t_valid), 1.0 / rate, atol=1e-12)
    np.testing.assert_allclose(m.t_avail - m.t_valid, 0.25, atol=1e-12)


def test_usbl_latency_is_two_way_travel_time():
    t, eta, nu, nud = sinusoidal_trajectory(
        20.0, 0.001, [300, -200, 800, 0, 0, 1], [5, 5, 2, 0.1, 0.1, 0.5], [20, 30, 25, 15, 17, 40]
    )
    tx = np.array([10.0, 20.0, 3.0])
    spec = parse_sensor(
        {
            "kind": "usbl", "rate": 1.0, "latency": 0.3, "transceiver": tx.tolist(),
            "sound_speed": 1480.0, "position": [1.0, -0.5, 0.4],
        }
    )  # fmt: skip
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(0))
    k = m.extra["truth_index"]
    # transponder from the angles directly: R = Rz Ry Rx
    out = []
    for e in eta[k]:
        cf, sf, ct, st, cp, sp = (
            math.cos(e[3]),
            math.sin(e[3]),
            math.cos(e[4]),
            math.sin(e[4]),
            math.cos(e[5]),
            math.sin(e[5]),
        )
        Rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
        Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
        Rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
        out.append(e[:3] + Rz @ Ry @ Rx @ np.array([1.0, -0.5, 0.4]))
    rng_ = np.linalg.norm(np.array(out) - tx, axis=1)
    np.testing.assert_allclose(m.t_avail - m.t_valid - 0.3, 2.0 * rng_ / 1480.0, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------------
# noise variances (χ², 99.9 %)
# ------------------------------------------------------------------------------------------------
def test_depth_and_gps_and_ahrs_noise_variance():
    t, eta, nu, nud = static_truth(200.0, 0.01, eta0=(3.0, 4.0, 0.2, 0.1, -0.05, 2.0))
    specs = parse_sensors(
        [
            {"kind": "depth", "rate": 100, "noise": 0.05},
            {"kind": "gps", "rate": 50, "noise": 1.5},
            {"kind": "ahrs", "rate": 100, "noise": [0.1, 0.2, 0.7]},
        ]
    )
    d, g, a = generate(specs, t, eta, nu, nud, np.random.default_rng(1))
    ok, info = chi2_ok(np.sum((d.value[:, 0] - 0.2) ** 2) / 0.05**2, len(d.value))
    assert ok, info
    assert g.valid.all()
    ok, info = chi2_ok(np.sum((g.value - [3.0, 4.0]) ** 2) / 1.5**2, g.value.size)
    assert ok, info
    for i, sd in enumerate([0.1, 0.2, 0.7]):
        r = (a.value[:, i] - eta[0, 3 + i] + np.pi) % (2 * np.pi) - np.pi
        ok, info = chi2_ok(np.sum(r**2) / math.radians(sd) ** 2, len(r))
        assert ok, (i, info)


def test_usbl_noise_is_fraction_of_slant_range():
    """The transceiver off the origin (a ship at (−10, 25, 5) m) and the transponder on a lever
    arm of a yawed vehicle: σ = k · |p_s − transceiver|, p_s = p + R r, per axis."""
    eta0 = (30.0, 40.0, 120.0, 0, 0, math.radians(90.0))
    t, eta, nu, nud = static_truth(2000.0, 0.1, eta0=eta0)
    spec = parse_sensor({"kind": "usbl", "rate": 10, "noise": 0.01,
                         "transceiver": [-10.0, 25.0, 5.0], "position": [2.0, 0.0, -1.0]})  # fmt: skip
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(2))
    p_s = np.array([30.0, 42.0, 119.0])  # R_z(90°) [2, 0, −1] = [0, 2, −1]
    R = np.linalg.norm(p_s - [-10.0, 25.0, 5.0])  # = √(40² + 17² + 114²) = 122.0 m
    assert R == pytest.approx(122.004, abs=1e-3)
    r = (m.value - p_s) / (0.01 * R)
    ok, info = chi2_ok(np.sum(r**2), r.size)
    assert ok, info
    # against the range from the origin (129.7 m) the variance is off by (129.7/122)² = 1.13
    r0 = (m.value - p_s) / (0.01 * np.linalg.norm(p_s))
    assert not chi2_ok(np.sum(r0**2), r0.size)[0]


def test_dvl_noise_from_beams():
    """Four Janus beams, σ_b = f|v_s| + c per beam ⇒ Var(u) = Var(v) = σ_b²/(2 sin²a), Var(w) =
    σ_b²/(4 cos²a) (AᵀA = diag(2 sin²a, 2 sin²a, 4 cos²a)); a turning vehicle (ω ≠ 0) with the
    DVL on a lever arm r: the sensor's velocity v_s = v + ω × r is the mean and sets σ_b."""
    nu0 = [0.5, -0.2, 0.1, 0.05, -0.04, 0.3]  # rad/s on p, q, r
    r = np.array([0.8, -0.3, 0.5])
    t, eta, nu, nud = static_truth(100.0, 0.02, eta0=(0, 0, 50.0, 0, 0, 0.3), nu0=nu0)
    sb = Seabed(depth=80.0)
    spec = parse_sensor(
        {"kind": "dvl", "rate": 50, "noise": [0.01, 0.003], "beam_angle": 25.0, "max_range": 60,
         "position": r.tolist()},
        seabed=sb,
    )  # fmt: skip
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(3), sb)
    assert m.valid[:, :3].all()
    v_s = np.asarray(nu0[:3]) + np.cross(nu0[3:], r)  # ω × r = [0.07, 0.215, 0.017]
    np.testing.assert_allclose(v_s, [0.57, 0.015, 0.117], atol=1e-12)
    a = math.radians(25.0)
    sb_ = 0.01 * np.linalg.norm(v_s) + 0.003
    var = np.array([sb_**2 / (2 * math.sin(a) ** 2)] * 2 + [sb_**2 / (4 * math.cos(a) ** 2)])
    for i in range(3):
        ok, info = chi2_ok(np.sum((m.value[:, i] - v_s[i]) ** 2) / var[i], len(m.value))
        assert ok, (i, info)


def test_imu_specific_force_and_noise():
    # noise-free on a moving, rotating trajectory: f = Rᵀ(p̈ − g) with p̈ from the analytic motion
    A = np.array([2.0, 1.0, 0.5, 0.2, 0.15, 0.6])
    Tp = np.array([10.0, 12.0, 8.0, 9.0, 11.0, 13.0])
    t, eta, nu, nud = sinusoidal_trajectory(10.0, 0.001, [0, 0, 50, 0, 0, 0], A, Tp)
    spec = parse_sensor({"kind": "imu", "rate": 100, "noise": [0.0, 0.0]})
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(0))
    k = m.extra["truth_index"]
    w = 2 * np.pi / Tp
    pdd = -A[:3] * w[:3] ** 2 * np.sin(np.outer(t[k], w[:3]))
    from uvdp_mj.navigation.sensors import rot_zyx

    R = rot_zyx(eta[k, 3], eta[k, 4], eta[k, 5])
    f = np.einsum("nji,nj->ni", R, pdd - [0, 0, 9.81])
    np.testing.assert_allclose(m.value[:, :3], f, atol=1e-9)
    np.testing.assert_allclose(m.value[:, 3:], nu[k, 3:], atol=1e-12)
    # at rest, level: f = [0, 0, −g]; white noise of the specified σ
    t, eta, nu, nud = static_truth(100.0, 0.01)
    spec = parse_sensor({"kind": "imu", "rate": 100, "noise": [0.02, 0.05]})
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(4))
    r = m.value - [0, 0, -9.81, 0, 0, 0]
    ok, info = chi2_ok(np.sum(r[:, :3] ** 2) / 0.02**2, r[:, :3].size)
    assert ok, info
    ok, info = chi2_ok(np.sum(r[:, 3:] ** 2) / math.radians(0.05) ** 2, r[:, 3:].size)
    assert ok, info


# ------------------------------------------------------------------------------------------------
# bias processes
# ------------------------------------------------------------------------------------------------
def test_random_walk_variance_grows_linearly():
    """Var[b(t_j)] = σ² t_j (x₀ = 0), checked across 4000 independent channels at three times."""
    m, sig, dt = 4000, 0.3, 0.1
    b = Bias(constant=np.zeros(m), model="random_walk", sigma=np.full(m, sig))
    x = bias_path(b, 1001, dt, np.random.default_rng(5))
    assert np.all(x[0] == 0.0)
    for j in (10, 200, 1000):
        ok, info = chi2_ok(np.sum(x[j] ** 2) / (sig**2 * j * dt), m)
        assert ok, (j, info)


def test_gauss_markov_variance_and_autocorrelation():
    """Stationary Var = σ², corr(x_j, x_{j+k}) = e^{−kΔ/τ} (Fisher z across 4000 channels)."""
    m, sig, tau, dt = 4000, 2.0, 5.0, 0.5
    b = Bias(constant=np.zeros(m), model="gauss_markov", sigma=np.full(m, sig), tau=tau)
    x = bias_path(b, 60, dt, np.random.default_rng(6))
    for j in (0, 30, 59):
        ok, info = chi2_ok(np.sum(x[j] ** 2) / sig**2, m)
        assert ok, (j, info)
    for k in (1, 4, 10, 20):
        r = np.corrcoef(x[20], x[20 + k])[0, 1]
        rho = math.exp(-k * dt / tau)
        z = (math.atanh(r) - math.atanh(rho)) * math.sqrt(m - 3)
        assert abs(z) < Z999, (k, r, rho)


def test_bias_through_a_sensor():
    t, eta, nu, nud = static_truth(100.0, 0.1)
    spec = parse_sensor(
        {
            "kind": "depth", "rate": 10, "noise": 0.0,
            "bias": {"constant": 0.7, "model": "random_walk", "sigma": 0.01},
        }
    )  # fmt: skip
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(7))
    b = m.value[:, 0] - 100.0
    assert b[0] == pytest.approx(0.7, abs=1e-12)
    # increments of a random walk are white with variance σ²Δ
    ok, info = chi2_ok(np.sum(np.diff(b) ** 2) / (0.01**2 * 0.1), len(b) - 1)
    assert ok, info


# ------------------------------------------------------------------------------------------------
# dropout and outliers
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("p, burst", [(0.1, 1.0), (0.2, 5.0), (0.05, 20.0)])
def test_dropout_rate_and_burst_length(p, burst):
    n = 200_000
    lost = dropout_chain(p, burst, n, 1, np.random.default_rng(8))[:, 0]
    b = 1.0 / burst
    a = p * b / (1 - p)
    lam = 1.0 - a - b  # the chain's second eigenvalue: Var(mean) = p(1−p)/n · (1+λ)/(1−λ)
    se = math.sqrt(p * (1 - p) / n * (1 + lam) / (1 - lam))
    assert abs(lost.mean() - p) < Z999 * se, (lost.mean(), p, se)
    # burst lengths are geometric with mean L, variance (1 − b)/b²
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    lengths = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
    se_l = math.sqrt((1 - b) / b**2 / len(lengths))
    assert abs(lengths.mean() - burst) < Z999 * se_l + 1e-12, (lengths.mean(), burst)


def test_outlier_rate_and_magnitude():
    t, eta, nu, nud = static_truth(2000.0, 0.1, eta0=(0, 0, 50.0, 0, 0, 0))
    spec = parse_sensor(
        {
            "kind": "usbl",
            "rate": 10,
            "noise": 0.0,
            "outliers": {"probability": 0.03, "magnitude": 25.0},
        }
    )
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(9))
    n = len(m.value)
    dev = np.linalg.norm(m.value - [0, 0, 50.0], axis=1)
    k = int(np.sum(dev > 1e-9))
    lo, hi = stats.binom.ppf(0.0005, n, 0.03), stats.binom.ppf(0.9995, n, 0.03)
    assert lo <= k <= hi, (lo, k, hi)
    np.testing.assert_allclose(dev[dev > 1e-9], 25.0, rtol=1e-12)
    np.testing.assert_array_equal(dev > 1e-9, m.extra["outlier"])


def test_usbl_dropout_marks_invalid():
    t, eta, nu, nud = static_truth(5000.0, 1.0)
    spec = parse_sensor({"kind": "usbl", "rate": 1, "dropout": {"probability": 0.1, "burst": 5}})
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(10))
    np.testing.assert_array_equal(~m.valid[:, 0], m.extra["dropout"][:, 0])
    assert np.isnan(m.value[~m.valid]).all()


@pytest.mark.parametrize("kind", ["usbl", "dvl", "depth"])
def test_outage_loses_exactly_the_samples_in_its_windows(kind):
    """outages = [[30, 5], [41.5, 2]] at 1 Hz on a 60 s run (physics step 1 ms, whose k·h carries
    round-off at the edges): the samples with t_valid in [30, 35) and [41.5, 43.5) are invalid,
    every other one is valid, and the table keeps the rate (61 rows, 1 s apart); the outage draws
    nothing, so the valid samples equal the same sensor's without it."""
    t, eta, nu, nud = static_truth(60.0, 0.001)
    base = {"kind": kind, "rate": 1.0}
    seabed = Seabed(depth=130.0) if kind == "dvl" else None
    win = [[30.0, 5.0], [41.5, 2.0]]
    spec = parse_sensor(base | {"outages": win}, duration=60.0, seabed=seabed)
    ref = parse_sensor(base, duration=60.0, seabed=seabed)
    (m,) = generate([spec], t, eta, nu, nud, np.random.default_rng(4), seabed)
    (m0,) = generate([ref], t, eta, nu, nud, np.random.default_rng(4), seabed)
    assert len(m.t_valid) == 61
    np.testing.assert_allclose(np.diff(m.t_valid), 1.0, atol=1e-12)
    tv = np.round(m.t_valid, 6)  # the nominal instants j / rate
    inside = ((tv >= 30.0) & (tv < 35.0)) | ((tv >= 41.5) & (tv < 43.5))
    assert inside.sum() == 5 + 2  # 30 … 34 s and 42, 43 s
    assert not m.valid[inside].any()
    assert m.valid[~inside, 0].all()
    np.testing.assert_array_equal(m.extra["outage"], inside)
    np.testing.assert_array_equal(m.value[~inside], m0.value[~inside])


# ------------------------------------------------------------------------------------------------
# DVL geometry and GPS availability
# ------------------------------------------------------------------------------------------------
def test_dvl_beam_loss_at_the_right_altitude():
    """Level flight, flat bottom: slant range = altitude / cos a; all four beams are lost when the
    altitude passes max_range·cos a (here the vehicle rises at 0.5 m/s)."""
    sb = Seabed(depth=200.0)
    a_deg, max_range = 30.0, 100.0
    dt = 0.001
    n = 40_001
    t = np.arange(n) * dt
    eta = np.zeros((n, 6))
    eta[:, 2] = 200.0 - 80.0 - 0.5 * t  # altitude 80 m → 100 m over 40 s
    eta[:, 5] = 0.7
    nu = np.zeros((n, 6))
    nu[:, 2] = -0.5
    spec = parse_sensor(
        {"kind": "dvl", "rate": 1000, "noise": [0, 0], "beam_angle": a_deg, "max_range": max_range},
        seabed=sb,
    )
    (m,) = generate([spec], t, eta, nu, np.zeros_like(nu), np.random.default_rng(0), sb)
    alt = 200.0 - eta[m.extra["truth_index"], 2]
    a = math.radians(a_deg)
    lock = m.valid[:, 4:8]
    np.testing.assert_array_equal(lock, np.repeat((alt / math.cos(a) <= max_range)[:, None], 4, 1))
    t_loss = (max_range * math.cos(a) - 80.0) / 0.5  # 13.205 s
    first_lost = m.t_valid[np.argmax(~lock[:, 0])]
    assert t_loss <= first_lost <= t_loss + 1e-3
    ok = lock[:, 0]
    np.testing.assert_allclose(
        m.value[ok, 4:8], (alt[ok] / math.cos(a))[:, None] * np.ones(4), rtol=1e-12
    )
    np.testing.assert_allclose(m.value[ok, 3], alt[ok], rtol=1e-12)
    np.testing.assert_allclose(m.value[ok, :3], [[0, 0, -0.5]] * int(ok.sum()), atol=1e-12)
    assert not m.valid[~ok, :4].any()


def test_dvl_three_beams_still_give_velocity():
    """Pitched nose-up so the forward beams grow longer: with one beam beyond max_range the
    velocity comes from three beams (exact without noise); with two beams lost there is none."""
    sb = Seabed(depth=100.0)
    spec = parse_sensor({"kind": "dvl", "rate": 10, "noise": [0, 0], "max_range": 40.0}, seabed=sb)
    from uvdp_mj.navigation.sensors import janus_directions, rot_zyx

    D = janus_directions(math.radians(30))

    def case(alt, phi, theta):
        t = np.arange(11) * 0.1
        eta = np.tile([0, 0, 100.0 - alt, phi, theta, 0.0], (11, 1))
        nu = np.tile([0.3, -0.1, 0.05, 0, 0, 0], (11, 1))
        (m,) = generate([spec], t, eta, nu, np.zeros_like(nu), np.random.default_rng(0), sb)
        d = rot_zyx(phi, theta, 0.0) @ D.T  # NED beam directions (4 columns)
        slant = alt / d[2]
        return m, slant

    m, slant = case(30.0, 0.15, 0.2)
    lost = slant > 40.0
    assert lost.sum() == 1
    np.testing.assert_array_equal(m.valid[0, 4:8], ~lost)
    assert m.valid[:, :3].all()
    np.testing.assert_allclose(m.value[:, :3], [[0.3, -0.1, 0.05]] * 11, atol=1e-12)
    m, slant = case(32.0, 0.0, 0.35)
    assert (slant > 40.0).sum() == 2
    assert not m.valid[:, :3].any() and m.valid[:, 3].all()


def test_gps_only_near_the_surface():
    n = 2001
    t = np.arange(n) * 0.01
    eta = np.zeros((n, 6))
    eta[:, 2] = np.linspace(-0.5, 1.5, n)
    spec = parse_sensor({"kind": "gps", "rate": 10, "noise": 0.0})
    (m,) = generate([spec], t, eta, np.zeros((n, 6)), np.zeros((n, 6)), np.random.default_rng(0))
    z = eta[m.extra["truth_index"], 2]
    np.testing.assert_array_equal(m.valid[:, 0], z <= 0.5)
