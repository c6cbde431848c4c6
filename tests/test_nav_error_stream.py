"""The closed loop's error generator (``sensors.ErrorStream``) against the bias processes' theory.

``tests/test_nav_loop.py`` holds the stream's pieces equal to one draw (the generator against
itself); here its bias processes are checked against their discretisation, drawn in pieces as the
loop draws them: a random walk's increments are N(0, σ² dt) (χ² on Σ Δx²/(σ² dt)), a
Gauss–Markov process is stationary with variance σ² and lag-k autocorrelation e^{−k dt/τ}, and
its innovations x_j − a x_{j−1} are N(0, σ²(1 − a²)). Fixed seeds, 99.9 % two-sided bounds.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from uvdp_mj.navigation.sensors import ErrorStream, parse_sensor

Z999 = stats.norm.ppf(0.9995)  # two-sided 99.9 %


def _chi2_ok(value, dof):
    lo, hi = stats.chi2.ppf(0.0005, dof), stats.chi2.ppf(0.9995, dof)
    return lo <= value <= hi, (lo, value, hi)


def _bias(spec, rng, pieces):
    """The bias rows of ``spec``'s ErrorStream drawn in ``pieces`` (as the loop's windows)."""
    st = ErrorStream(spec, rng)
    return np.concatenate([st.draw(n).bias for n in pieces])


def test_random_walk_increments_have_variance_sigma2_dt():
    """IMU bias random walk, σ per axis (m/s²/√s, deg/s/√s in the file), 50 Hz: the increments of
    each of the six axes are independent N(0, σ_i² dt); the walk starts at the constant."""
    sig_file = [0.02, 0.05, 0.1, 0.3, 0.6, 1.0]
    spec = parse_sensor(
        {
            "kind": "imu",
            "rate": 50.0,
            "bias": {"model": "random_walk", "sigma": sig_file, "constant": [0.1, 0, 0, 0, 0, 2.0]},
        }  # fmt: skip
    )
    sig = np.asarray(spec.bias.sigma)
    dt = 1.0 / 50.0
    b = _bias(spec, np.random.default_rng(11), [1, 499, 1000, 2500])
    n = b.shape[0]
    np.testing.assert_allclose(b[0], spec.bias.constant, rtol=0, atol=0)  # x₀ = 0
    d = np.diff(b, axis=0)
    for i in range(6):
        ok, info = _chi2_ok(np.sum(d[:, i] ** 2) / (sig[i] ** 2 * dt), n - 1)
        assert ok, ("axis", i, info)
    # the increments are white (lag-1 correlation 0, Fisher z)
    for i in range(6):
        r = np.corrcoef(d[:-1, i], d[1:, i])[0, 1]
        assert abs(math.atanh(r)) * math.sqrt(n - 4) < Z999, (i, r)


def test_gauss_markov_stationary_variance_and_autocorrelation():
    """Depth bias Gauss–Markov (σ = 0.2 m, τ = 2 s) at 5 Hz, 400 independent streams of 41 samples
    drawn in pieces: Var x_j = σ² at every j (χ²(400)), corr(x_j, x_{j+k}) = e^{−k dt/τ} (Fisher
    z), and the innovations x_j − a x_{j−1} have variance σ²(1 − a²) (χ²)."""
    sig, tau, rate = 0.2, 2.0, 5.0
    spec = parse_sensor(
        {
            "kind": "depth",
            "rate": rate,
            "bias": {"model": "gauss_markov", "sigma": sig, "tau": tau},
        }  # fmt: skip
    )
    dt = 1.0 / rate
    a = math.exp(-dt / tau)
    m, n = 400, 41
    root = np.random.default_rng(12)
    x = np.stack([_bias(spec, g, [3, 17, 21])[:, 0] for g in root.spawn(m)])  # (m, n)
    assert x.shape == (m, n)
    for j in (0, 1, 20, 40):
        ok, info = _chi2_ok(np.sum(x[:, j] ** 2) / sig**2, m)
        assert ok, ("variance at", j, info)
    for k in (1, 3, 8, 20):
        r = np.corrcoef(x[:, 10], x[:, 10 + k])[0, 1]
        rho = a**k
        z = (math.atanh(r) - math.atanh(rho)) * math.sqrt(m - 3)
        assert abs(z) < Z999, (k, r, rho)
    w = x[:, 1:] - a * x[:, :-1]
    ok, info = _chi2_ok(np.sum(w**2) / (sig**2 * (1.0 - a * a)), w.size)
    assert ok, ("innovations", info)
