"""The ocean module against theory: JONSWAP, spreading, dispersion, Airy kinematics, Gauss–Markov current."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit
from scipy import integrate, signal

from uvdp_mj.physics import ocean as oc

HS, TP = 2.0, 8.0
WP = 2.0 * math.pi / TP
M0 = HS**2 / 16.0
DT = 0.25  # s, record sampling
DURATION = 3 * 3600.0  # s, one record
SEEDS = (1, 2, 3, 4)


def _records(depth, z, direction=30.0):
    """Pooled 3 h records (after the ramp) at (0, 0, z) for SEEDS: eta, velocity, acceleration."""
    t = np.arange(0.0, DURATION, DT) + 10 * TP
    out = []
    for seed in SEEDS:
        sea = oc.realise_sea(
            np.random.default_rng(seed), HS, TP, direction=direction, water_depth=depth
        )
        out.append((sea, *sea.series(t, (0.0, 0.0, z))))
    return t, out


@pytest.fixture(scope="module")
def deep_records():
    return _records(None, 10.0)


@pytest.fixture(scope="module")
def finite_records():
    return _records(30.0, 10.0)


def _theory(g, depth=None):
    """∫ S(ω) g(ω, k) dω over (0, ∞), k from the dispersion relation."""

    def f(w):
        k = float(oc.wave_number(np.array([w]), depth)[0])
        return float(oc.jonswap(w, HS, TP)) * g(w, k)

    return integrate.quad(f, 1e-3, 8.0 * WP, points=[WP], limit=400)[0]


# -- spectrum and spreading ------------------------------------------------------------------------
@pytest.mark.parametrize("gamma", [1.0, 3.3, 7.0])
def test_jonswap_area_and_peak(gamma):
    f = lambda w: float(oc.jonswap(w, HS, TP, gamma))  # noqa: E731
    m0 = integrate.quad(f, 0.0, WP, limit=400)[0] + integrate.quad(f, WP, np.inf, limit=400)[0]
    assert abs(m0 / M0 - 1.0) < 1e-6
    w = np.linspace(0.5 * WP, 2 * WP, 200_001)
    assert abs(w[np.argmax(oc.jonswap(w, HS, TP, gamma))] / WP - 1.0) < 1e-4
    # DNV's closed-form A_γ: close to the exact normalisation (0.24 % at 3.3, 1.8 % at 7)
    ratio = oc.jonswap(WP, HS, TP, gamma, "dnv") / oc.jonswap(WP, HS, TP, gamma)
    assert abs(ratio - 1.0) < 0.02


def test_jonswap_gamma_one_is_pierson_moskowitz():
    w = np.linspace(0.2, 3.0, 57)
    pm = 5.0 / 16.0 * HS**2 * WP**4 * w**-5 * np.exp(-1.25 * (w / WP) ** -4)
    np.testing.assert_allclose(oc.jonswap(w, HS, TP, 1.0), pm, rtol=1e-8)


@pytest.mark.parametrize("s", [1.0, 4.0, 25.0])
def test_spreading_normalised(s):
    mean = math.radians(40.0)
    area = integrate.quad(
        lambda th: float(oc.spreading_function(th, mean, s)), mean - math.pi, mean + math.pi
    )[0]
    assert abs(area - 1.0) < 1e-9
    # first circular moment of cos-2s: E[cos(θ − θ̄)] = s/(s + 1)
    m1 = integrate.quad(
        lambda th: math.cos(th - mean) * float(oc.spreading_function(th, mean, s)),
        mean - math.pi,
        mean + math.pi,
    )[0]
    assert abs(m1 - s / (s + 1.0)) < 1e-9


@pytest.mark.parametrize("directions", [None, 12])
def test_spread_sea_energy_over_direction(directions):
    s, mean = 4.0, math.radians(120.0)
    m1, m1s = [], []
    for seed in range(20):
        sea = oc.realise_sea(
            np.random.default_rng(seed), HS, TP, direction=120.0, spreading=s, directions=directions
        )
        assert sea.n_components == 100 * (directions or 1)
        assert abs(sea.variance / M0 - 1.0) < 0.005  # 0.13 % above the band
        e = sea.amp**2
        m1.append(np.sum(e * np.cos(sea.beta - mean)) / np.sum(e))
        m1s.append(np.sum(e * np.sin(sea.beta - mean)) / np.sum(e))
    assert abs(np.mean(m1) - s / (s + 1.0)) < 0.01
    assert abs(np.mean(m1s)) < 0.03  # symmetric about θ̄


def test_long_crested_travels_to_direction():
    sea = oc.realise_sea(np.random.default_rng(0), HS, TP, direction=90.0)
    np.testing.assert_allclose(sea.cos_beta, 0.0, atol=1e-15)
    np.testing.assert_allclose(sea.sin_beta, 1.0)
    # the pattern moves east: η(x=0, y, t) repeats at y + c·Δt for the dominant component alone
    one = _one_component(direction=90.0)
    eta0 = oc.wave_elevation(3.0, 0.0, 0.0, *one[:6], 0.0)
    c = one[1][0] / one[2][0]
    assert eta0 == pytest.approx(oc.wave_elevation(5.0, 0.0, 2.0 * c, *one[:6], 0.0), abs=1e-12)


# -- dispersion --------------------------------------------------------------------------------------
@pytest.mark.parametrize("depth", [0.5, 5.0, 30.0, 200.0, 5000.0])
def test_dispersion_residual(depth):
    w = np.geomspace(1e-3, 20.0, 2000)
    k = oc.wave_number(w, depth)
    res = np.abs(oc.G * k * np.tanh(k * depth) - w**2) / w**2
    assert res.max() < 1e-12


def test_dispersion_limits():
    w = np.geomspace(0.05, 5.0, 200)
    np.testing.assert_array_equal(oc.wave_number(w, None), w**2 / oc.G)
    # deep: kd > 20 → tanh = 1 to 1e-17
    d = 5000.0
    k = oc.wave_number(w, d)
    deep = k * d > 20.0
    assert deep.sum() > 100
    np.testing.assert_allclose(k[deep], w[deep] ** 2 / oc.G, rtol=1e-14)
    # shallow: kd → 0 gives c = √(gd); first correction k ≈ k₀(1 + (k₀d)²/6), k₀ = ω/√(gd)
    d = 1.0
    w = np.geomspace(1e-3, 0.1, 50)
    k0 = w / math.sqrt(oc.G * d)
    k = oc.wave_number(w, d)
    assert np.all(k * d < 0.05)
    np.testing.assert_allclose(k, k0 * (1.0 + (k0 * d) ** 2 / 6.0), rtol=1e-5)
    assert np.max(np.abs(k / k0 - 1.0)) < 2e-3


# -- kinematics --------------------------------------------------------------------------------------
def _one_component(direction=0.0, depth=math.inf, a=1.0, w=WP):
    k = float(oc.wave_number(np.array([w]), None if math.isinf(depth) else depth)[0])
    b = math.radians(direction)
    arr = lambda v: np.array([v])  # noqa: E731
    return (arr(a), arr(w), arr(k), arr(math.cos(b)), arr(math.sin(b)), arr(0.0), depth, 0.0)


@pytest.mark.parametrize("depth", [math.inf, 15.0])
def test_signs_z_down(depth):
    one = _one_component(direction=0.0, depth=depth)
    a, w, k = one[0][0], one[1][0], one[2][0]
    v, acc = np.empty(3), np.empty(3)
    z = 4.0
    fh = (
        math.exp(-k * z) if math.isinf(depth) else math.cosh(k * (depth - z)) / math.sinh(k * depth)
    )
    fv = (
        math.exp(-k * z) if math.isinf(depth) else math.sinh(k * (depth - z)) / math.sinh(k * depth)
    )
    # crest at the origin at t = 0: elevation +a, no vertical velocity, forward horizontal velocity
    eta = oc.wave_kinematics(0.0, 0.0, 0.0, z, *one, v, acc)
    assert eta == pytest.approx(a)
    assert v[0] == pytest.approx(a * w * fh) and abs(v[1]) < 1e-15 and abs(v[2]) < 1e-15
    assert acc[2] == pytest.approx(a * w**2 * fv)  # downward acceleration under a crest (NED +)
    # front face (ahead of the crest, x > 0): the surface rises and the water moves up (w_NED < 0)
    x = 0.1 / k
    oc.wave_kinematics(0.0, x, 0.0, z, *one, v, acc)
    assert v[2] < 0.0
    assert oc.wave_elevation(0.01, x, 0.0, *one[:6], 0.0) > oc.wave_elevation(
        0.0, x, 0.0, *one[:6], 0.0
    )
    # trough: backward horizontal velocity
    oc.wave_kinematics(math.pi / w, 0.0, 0.0, z, *one, v, acc)
    assert v[0] == pytest.approx(-a * w * fh)


@pytest.mark.parametrize("depth", [None, 20.0])
def test_surface_follows_elevation(depth):
    # kinematic boundary condition (linear): at z = 0, w_NED = −∂η/∂t (after the ramp: inside it
    # ∂(rη₀)/∂t has the extra ṙη₀ while w = r w₀)
    sea = oc.realise_sea(np.random.default_rng(5), HS, TP, direction=200.0, water_depth=depth)
    h = 1e-4
    for t in (16.0, 40.0, 123.4):
        _, v, _ = sea.kinematics(t, (7.0, -3.0, 0.0))
        deta = (
            sea.kinematics(t + h, (7.0, -3.0, 0.0))[0] - sea.kinematics(t - h, (7.0, -3.0, 0.0))[0]
        ) / (2 * h)
        assert v[2] == pytest.approx(-deta, rel=1e-6, abs=1e-9)
    # above the mean surface the kinematics are held at z = 0
    a = sea.kinematics(50.0, (1.0, 2.0, 0.0))
    b = sea.kinematics(50.0, (1.0, 2.0, -0.7))
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])


@pytest.mark.parametrize("depth", [None, 25.0])
@pytest.mark.parametrize("spreading", [None, 6.0])
def test_acceleration_is_velocity_derivative(depth, spreading):
    sea = oc.realise_sea(
        np.random.default_rng(11), HS, TP, direction=45.0, spreading=spreading, water_depth=depth
    )
    h = 1e-4
    for t in (0.5, 7.0, 15.9, 16.0, 60.0, 1000.0):  # ramp is 16 s: inside, at its end, after
        for p in ((0.0, 0.0, 0.0), (12.0, -5.0, 6.0)):
            _, _, acc = sea.kinematics(t, p)
            fd = (sea.kinematics(t + h, p)[1] - sea.kinematics(t - h, p)[1]) / (2 * h)
            scale = max(np.max(np.abs(acc)), 1e-3)
            assert np.max(np.abs(fd - acc)) / scale < 1e-6, (t, p)


def test_ramp():
    sea = oc.realise_sea(np.random.default_rng(2), HS, TP)
    assert sea.ramp_time == 2 * TP
    assert oc.ramp(0.0, sea.ramp_time) == (0.0, 0.0)
    assert oc.ramp(sea.ramp_time, sea.ramp_time) == (1.0, 0.0)
    assert oc.ramp(0.5 * sea.ramp_time, sea.ramp_time)[0] == pytest.approx(0.5)
    eta, v, a = sea.kinematics(0.0, (0.0, 0.0, 3.0))
    assert eta == 0.0 and not v.any() and not a.any()
    flat = oc.realise_sea(np.random.default_rng(2), HS, TP, ramp_time=0.0)
    np.testing.assert_array_equal(flat.phase, sea.phase)
    t = 100.0
    assert flat.kinematics(t, (1.0, 1.0, 1.0))[0] == sea.kinematics(t, (1.0, 1.0, 1.0))[0]


# -- statistics of the realised sea --------------------------------------------------------------------
def test_elevation_variance_and_peak(deep_records):
    _, recs = deep_records
    eta = np.concatenate([r[1] for r in recs])
    ratio = np.var(eta) / M0
    assert abs(ratio - 1.0) < 0.10, ratio
    # Welch PSD (one-sided, per Hz) pooled over the seeds, → per rad/s; smoothed over ±0.05 ω_p
    psd = []
    for r in recs:
        f, p = signal.welch(r[1], fs=1.0 / DT, nperseg=2048)
        psd.append(p)
    w = 2 * math.pi * f
    S = np.mean(psd, axis=0) / (2 * math.pi)
    n = max(1, int(round(0.05 * WP / (w[1] - w[0]))))
    Ss = np.convolve(S, np.ones(2 * n + 1) / (2 * n + 1), mode="same")
    w_peak = w[np.argmax(Ss)]
    assert abs(w_peak / WP - 1.0) < 0.05, w_peak / WP
    # and the PSD integrates to the variance (Parseval through Welch)
    assert abs(np.trapezoid(S, w) / np.var(eta) - 1.0) < 0.05


def _velocity_check(records, depth, z):
    _, recs = records
    b = math.radians(30.0)
    vel = np.concatenate([r[2] for r in recs])
    along = vel[:, 0] * math.cos(b) + vel[:, 1] * math.sin(b)
    across = -vel[:, 0] * math.sin(b) + vel[:, 1] * math.cos(b)
    if depth is None:
        fh = lambda w, k: w**2 * math.exp(-2 * k * z)  # noqa: E731
        fv = fh
    else:
        fh = lambda w, k: w**2 * (math.cosh(k * (depth - z)) / math.sinh(k * depth)) ** 2  # noqa: E731
        fv = lambda w, k: w**2 * (math.sinh(k * (depth - z)) / math.sinh(k * depth)) ** 2  # noqa: E731
    th, tv = _theory(fh, depth), _theory(fv, depth)
    rh, rv = np.var(along) / th, np.var(vel[:, 2]) / tv
    assert abs(rh - 1.0) < 0.10, rh
    assert abs(rv - 1.0) < 0.10, rv
    assert np.var(across) < 1e-20  # long-crested
    return rh, rv


def test_velocity_variance_deep(deep_records):
    _velocity_check(deep_records, None, 10.0)


def test_velocity_variance_finite_depth(finite_records):
    rh, rv = _velocity_check(finite_records, 30.0, 10.0)
    # finite depth matters here (kd ≈ 2): the deep-water formula would be off by more than the tolerance
    z, d = 10.0, 30.0
    deep_h = _theory(lambda w, k: w**2 * math.exp(-2 * k * z), d)
    fin_h = _theory(lambda w, k: w**2 * (math.cosh(k * (d - z)) / math.sinh(k * d)) ** 2, d)
    assert fin_h / deep_h > 1.15


# -- determinism ---------------------------------------------------------------------------------------
def test_same_seed_bit_identical():
    kw = dict(direction=10.0, spreading=3.0, water_depth=40.0)
    a = oc.realise_sea(np.random.default_rng(42), HS, TP, **kw)
    b = oc.realise_sea(np.random.default_rng(42), HS, TP, **kw)
    c = oc.realise_sea(np.random.default_rng(43), HS, TP, **kw)
    for name in ("amp", "omega", "k", "beta", "phase", "cos_beta", "sin_beta"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
    assert a.phase.tobytes() != c.phase.tobytes() and a.omega.tobytes() != c.omega.tobytes()
    with pytest.raises(ValueError):
        a.amp[0] = 0.0  # read-only arrays inside a frozen dataclass
    kc = dict(speed_std=0.1, speed_time_constant=50.0, direction=30.0, direction_std=5.0,
              direction_time_constant=200.0)  # fmt: skip
    ca = oc.make_current(np.random.default_rng(7), 0.5, **kc).series(5000, 0.1)
    cb = oc.make_current(np.random.default_rng(7), 0.5, **kc).series(5000, 0.1)
    cc = oc.make_current(np.random.default_rng(8), 0.5, **kc).series(5000, 0.1)
    assert ca[0].tobytes() == cb[0].tobytes() and ca[1].tobytes() == cb[1].tobytes()
    assert ca[0].tobytes() != cc[0].tobytes()


# -- current ------------------------------------------------------------------------------------------
@njit(cache=True)
def _normals(key, n):
    out = np.empty((n, 2))
    for i in range(n):
        a, b = oc.normal_pair(key, i)
        out[i, 0] = a
        out[i, 1] = b
    return out


def test_counter_normals():
    x = _normals(np.uint64(123456789), 1_000_000)
    for j in range(2):
        assert abs(x[:, j].mean()) < 5e-3
        assert abs(x[:, j].var() - 1.0) < 5e-3
        assert abs(np.mean(x[1:, j] * x[:-1, j])) < 5e-3  # serially uncorrelated
        assert abs(np.mean(x[:, j] ** 4) - 3.0) < 0.03  # Gaussian kurtosis
    assert abs(np.mean(x[:, 0] * x[:, 1])) < 5e-3  # speed and direction independent
    assert np.all(np.isfinite(x))
    assert not np.array_equal(x[:1000], _normals(np.uint64(123456790), 1000))


def _acf_time(x, h, tau_guess):
    """Correlation time from a least-squares fit of log ACF on lags 0..tau_guess (through 0)."""
    x = x - x.mean()
    n = x.size
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / np.arange(n, 0, -1)
    acf /= acf[0]
    lags = np.arange(1, int(tau_guess / h) + 1)
    slope = np.sum(lags * np.log(acf[lags])) / np.sum(lags**2)
    return -h / slope


@pytest.mark.parametrize("h", [0.05, 2.0])
def test_gauss_markov_statistics(h):
    # mean 0.5 m/s, σ 0.1 m/s, τ 20 s; bounds at ±4σ (reflection), direction 60° ± 8°, τ 30 s
    tau = 20.0
    cur = oc.make_current(
        np.random.default_rng(3),
        0.5,
        speed_std=0.1,
        speed_time_constant=tau,
        speed_min=0.1,
        speed_max=0.9,
        direction=60.0,
        direction_std=8.0,
        direction_time_constant=30.0,
    )
    T = 4000 * tau
    V, beta = cur.series(int(T / h), h)
    assert abs(V.mean() / 0.5 - 1.0) < 0.10 * 0.1 / 0.5  # within 10 % of σ
    assert abs(V.std() / 0.1 - 1.0) < 0.10
    assert abs(_acf_time(V, h, tau) / tau - 1.0) < 0.10
    assert abs(math.degrees(beta.mean()) - 60.0) < 0.8
    assert abs(math.degrees(beta.std()) / 8.0 - 1.0) < 0.10
    assert abs(_acf_time(beta, h, 30.0) / 30.0 - 1.0) < 0.10
    assert V.min() >= 0.1 and V.max() <= 0.9
    # the NED velocity the loop gets
    state = np.array([V[-1], beta[-1]])
    v = np.empty(3)
    oc.current_velocity(state, v)
    np.testing.assert_allclose(v, V[-1] * np.array([math.cos(beta[-1]), math.sin(beta[-1]), 0.0]))


@pytest.mark.parametrize("bounds", ["reflect", "saturate"])
def test_gauss_markov_bounds(bounds):
    cur = oc.make_current(
        np.random.default_rng(4), 0.5, 0.3, 10.0, speed_min=0.3, speed_max=0.8, bounds=bounds
    )
    V, beta = cur.series(200_000, 0.5)
    assert V.min() >= 0.3 and V.max() <= 0.8
    hits = np.mean((V == 0.3) | (V == 0.8))
    if bounds == "saturate":
        assert hits > 0.1  # probability mass on the bounds (Fossen's saturating integrator)
    else:
        assert hits < 1e-3  # reflection: a continuous density
        assert np.mean(V < 0.35) > 0.02  # ...that still reaches the bounds
    np.testing.assert_array_equal(beta, 0.0)  # no direction noise requested


def test_constant_current():
    cur = oc.make_current(np.random.default_rng(0), 0.4, direction=90.0)
    V, beta = cur.series(100, 0.01)
    np.testing.assert_array_equal(V, 0.4)
    v = np.empty(3)
    oc.current_update(cur.initial_state(), cur.params, cur.key_u64, 0, 0.01, v)
    np.testing.assert_allclose(v, [0.0, 0.4, 0.0], atol=1e-16)


@njit(cache=True)
def _sincos_error(x):
    e = 0.0
    for v in x:
        s, c = oc.sincos(v)
        e = max(e, abs(s - math.sin(v)), abs(c - math.cos(v)))
    return e


def test_sincos_accuracy():
    rng = np.random.default_rng(0)
    for span in (1.0, 10.0, 1e3, 1.6e6):
        x = rng.uniform(-span, span, 200_000)
        assert _sincos_error(x) < 5e-16, span
    k = np.arange(-8, 9) * (math.pi / 4)  # quadrant boundaries and the octant points
    assert _sincos_error(np.concatenate([k, k + 1e-9, k - 1e-9])) < 5e-16
