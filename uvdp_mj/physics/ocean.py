"""The ocean environment: irregular linear waves (JONSWAP, cos-2s spreading) and a Gauss–Markov current.

Everything here is in Fossen's NED convention (DESIGN.md §1): x north, y east, z **down**, the mean
free surface at z = 0, SI units; angles in degrees only in the user-facing parameters (a direction
is the direction the waves or the current **travel to**: 0° = towards north, 90° = towards east).

Set-up (plain numpy, once per run) builds a frozen :class:`Sea` from a seeded ``numpy.random.Generator``
and a frozen :class:`Current`; the per-step kernels (``@njit(cache=True)``, scalar loops, no
allocation) evaluate them inside the compiled loop:

- :func:`wave_kinematics` — surface elevation, particle velocity and particle acceleration (NED) at a
  point, linear (Airy) theory, deep or finite depth, with a start-up ramp;
- :func:`current_update` — one exact step of the Ornstein–Uhlenbeck (first-order Gauss–Markov)
  speed and direction, with counter-based normals (no pre-drawn arrays, any step size).

Waves
-----
JONSWAP (DNV-RP-C205 §3.5.5; Fossen 2021 §10.2.1), ω in rad/s::

    S(ω) = A · S_PM(ω) · γ^exp(−(ω − ω_p)² / (2σ²ω_p²)),   σ = 0.07 (ω ≤ ω_p), 0.09 (ω > ω_p)
    S_PM(ω) = 5/16 · Hs² ω_p⁴ ω⁻⁵ exp(−5/4 (ω/ω_p)⁻⁴),     ω_p = 2π/Tp

The normalisation A is computed numerically by default so that ∫₀^∞ S dω = Hs²/16 exactly for every γ
(``normalisation="exact"``); DNV's closed form A_γ = 1 − 0.287 ln γ (``"dnv"``) is within 0.24 % of it for
γ = 3.3 but 1.8 % off at γ = 7 (the end of DNV's range 1 ≤ γ ≤ 7), and an Hs that is not the Hs the user
asked for would bias every comparison. (The integral is done once per γ in the variable y = (ω_p/ω)⁴,
where S_PM becomes the exponential density 5/4·e^(−5y/4); see :func:`jonswap_normalisation`.)

Directional spreading (Longuet-Higgins, Cartwright & Smith 1963, the cos-2s form; DNV-RP-C205 §3.5.8)::

    D(θ) = Γ(s+1) / (2√π Γ(s+½)) · cos^(2s)((θ − θ̄)/2),   |θ − θ̄| ≤ π,   ∫ D dθ = 1

``spreading=None`` is a long-crested sea (every component travels along θ̄).

Discretisation (:func:`realise_sea`): ``components`` equal-width frequency bins on
[``omega_range[0]``·ω_p, ``omega_range[1]``·ω_p] (default 0.5…5 ω_p: 0.13 % of the energy lies above,
nothing measurable below). Each bin i carries its exact energy, a_i = √(2 ∫_bin S dω) (the usual
a_i = √(2 S(ω_i) Δω) is the one-point quadrature of it), and its frequency ω_i is **drawn inside the
bin with density S/∫_bin S** (inverse CDF of the cumulative spectrum on a 64-points-per-bin grid).
Why: (1) the frequencies are incommensurate, so the record never repeats (equally spaced
frequencies repeat exactly after 2π/Δω, ≈ 180 s for 100 bins at Tp = 8 s); (2) every realisation
has exactly the band's variance Σa²/2 = ∫_band S dω (with a_i from S(ω_i) it scatters by ±2 % from
seed to seed); (3) E[a_i² g(ω_i)] = 2 ∫_bin S g dω for *any* g, so the velocity and acceleration
variances (g = ω² F², ω⁴ F²) are unbiased too. Phases are uniform on [0, 2π).
With spreading, two options:

- ``directions=None`` (default, the *single-summation* method, Jefferys 1987 "Directional seas should
  be ergodic"): each frequency gets one direction, drawn from D by stratified inverse-CDF sampling
  (a random permutation of the N strata). Same cost as a long-crested sea; the point spectrum is
  exact and the field is spatially homogeneous.
- ``directions=M`` (double summation): N × M components, a_ij = √(2 ∫_bin i S dω · ∫_bin j D dθ)
  over M equal direction bins on θ̄ ± π, the direction drawn inside its bin with density D, and
  **each cell its own random frequency** in its frequency bin (equal frequencies in several
  directions phase-lock into a spatially inhomogeneous, non-ergodic field). M times the cost.

Dispersion (:func:`wave_number`): ω² = g k tanh(k d), Newton in x = kd from Eckart's approximation;
deep water (``water_depth=None``) k = ω²/g.

Kinematics (Airy). With θ_i = ω_i t − k_i (x cos β_i + y sin β_i) + φ_i (β_i the direction of travel)::

    η_w = r(t) Σ a_i cos θ_i                                       (elevation, positive UP)
    u_h = r(t) Σ a_i ω_i F_i(z) cos θ_i  along (cos β_i, sin β_i)  (horizontal, NED north/east)
    w   = r(t) Σ a_i ω_i G_i(z) sin θ_i                            (vertical, NED: positive DOWN)

deep water F = G = e^(−kz); finite depth F = cosh(k(d − z))/sinh(kd), G = sinh(k(d − z))/sinh(kd)
(evaluated as ratios of decaying exponentials: no overflow at large kd). Signs for z down: with a
crest at θ = 0, ∂η/∂t = −aω sin θ, and the surface particle follows the surface, w_up = ∂η/∂t, so
w_NED = −w_up = +aω sin θ. At a crest w = 0 and u_h = +aω (forward, along the direction of travel);
on the front face (ahead of the crest, θ < 0) w_NED < 0: the water rises; on the back face it sinks;
in a trough u_h = −aω. The acceleration returned is the *local* (Eulerian) ∂/∂t of the returned
velocity at the fixed point, **including the ramp's derivative**:  a = r ∂v₀/∂t + ṙ v₀, so that it is
exactly the time derivative of the velocity the loop sees (checked by finite differences). Linear
theory: the convective term (v·∇)v is second order in the wave steepness and is not included.
Above the mean surface (z < 0, a vehicle at the surface in a crest) the kinematics are held at their
z = 0 values (constant extrapolation instead of the unphysical e^(k|z|) growth); below the sea bed
(z > d) they are held at z = d.

Ramp: r(t) = ½(1 − cos(π t / T_ramp)) for 0 ≤ t < T_ramp, 1 after, 0 before; default T_ramp = 2 Tp
(``ramp_time=0`` disables it). It keeps the impulsive start of a fully developed sea from kicking the
vehicle at t = 0 (a step in the fluid velocity is an infinite fluid acceleration).

Current
-------
Fossen 2021 §10.3 (and Fossen 2011 §8.3), a first-order Gauss–Markov process for the speed V_c and
the direction β_c, V̇_c + μ V_c = w with a saturation V_min ≤ V_c ≤ V_max. Here it is written about a
mean (an Ornstein–Uhlenbeck process) with the stationary standard deviation σ as parameter:

    dx = −μ (x − x̄) dt + σ √(2μ) dW,        1/μ = time constant,  Var[x] = σ²,  E[x(t)x(t+τ)] − x̄² = σ² e^(−μ|τ|)

discretised **exactly** over a step h (so the statistics do not depend on h):

    x_{n+1} = x̄ + (x_n − x̄) e^(−μh) + σ √(1 − e^(−2μh)) ξ_n,   ξ_n ~ N(0, 1)

The bounds [lower, upper] are applied after each step, by **reflection** by default (x → 2·upper − x;
the density stays continuous and, for bounds at ≥ 3σ from the mean, the statistics are unchanged) or
by **saturation** (Fossen's saturating integrator; puts a probability mass on the bound). The initial
value is drawn from the stationary distribution (no start-up transient), then bounded the same way.

The normals ξ_n are **counter-based**: ξ for step n is a function of (key, n) only — SplitMix64
(Steele, Lea & Flood 2014) outputs 2n and 2n+1 of the stream seeded with ``key`` (drawn once from the
run's Generator), through Box–Muller, the cosine branch for the speed and the sine branch for the
direction. So the update needs no pre-drawn array (a 24 h run at 1 ms would need 86 M floats per
process), gives the same sequence however the loop is split into chunks, and can run at every
physics step (≈ 30 ns) or at any coarser period with the same statistics.

NED current velocity: v_c = V_c [cos β_c, sin β_c, 0] (a horizontal current; a vertical component is
rarely needed for DP and is left out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numba import njit

G = 9.81  # m/s², the MJCF's gravity (DESIGN.md §1)

SIGMA_LOW = 0.07  # JONSWAP peak width for ω ≤ ω_p (DNV-RP-C205 §3.5.5)
SIGMA_HIGH = 0.09  # for ω > ω_p

BOUNDS_REFLECT = 0
BOUNDS_SATURATE = 1


# ==================================================================================================
# Spectrum, spreading, dispersion (set-up: numpy)
# ==================================================================================================
def _jonswap_shape(x, gamma):
    """S(ω)/(Hs²/ω_p) without the normalisation A, as a function of x = ω/ω_p (x > 0)."""
    x = np.asarray(x, dtype=float)
    sigma = np.where(x <= 1.0, SIGMA_LOW, SIGMA_HIGH)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        pm = 5.0 / 16.0 * x**-5 * np.exp(-1.25 * x**-4)
        peak = gamma ** np.exp(-0.5 * ((x - 1.0) / sigma) ** 2)
        out = pm * peak
    return np.where(x > 0.0, out, 0.0)


@lru_cache(maxsize=64)
def jonswap_normalisation(gamma: float) -> float:
    """A such that ∫₀^∞ A·S_PM·γ^r dω = Hs²/16 (computed once per γ).

    With y = x⁻⁴ (x = ω/ω_p), S_PM dω = Hs²/16 · 5/4 e^(−5y/4) dy, so 1/A = ∫₀^∞ 5/4 e^(−5y/4) γ^r(y) dy:
    a smooth integrand that decays exponentially; the trapezoid rule on y ∈ [0, 40] (e^(−50) left
    out) with 400 001 points is exact to ≈1e-9.
    """
    if gamma < 1.0:
        raise ValueError(f"gamma must be >= 1 (got {gamma})")
    y = np.linspace(0.0, 40.0, 400_001)
    with np.errstate(divide="ignore"):
        x = np.where(y > 0.0, y**-0.25, np.inf)
    sigma = np.where(x <= 1.0, SIGMA_LOW, SIGMA_HIGH)
    r = np.where(np.isfinite(x), np.exp(-0.5 * ((x - 1.0) / sigma) ** 2), 0.0)
    f = 1.25 * np.exp(-1.25 * y) * gamma**r
    integral = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(y)))
    return 1.0 / integral


def jonswap(omega, hs: float, tp: float, gamma: float = 3.3, normalisation: str = "exact"):
    """JONSWAP spectrum S(ω) (m²·s/rad), ω in rad/s (DNV-RP-C205 §3.5.5; Fossen 2021 §10.2.1).

    ``normalisation="exact"`` (default): ∫₀^∞ S dω = Hs²/16 for every γ (numerical A);
    ``"dnv"``: DNV's A_γ = 1 − 0.287 ln γ.
    """
    if hs < 0.0 or tp <= 0.0:
        raise ValueError(f"need hs >= 0 and tp > 0 (got hs={hs}, tp={tp})")
    if normalisation == "exact":
        A = jonswap_normalisation(float(gamma))
    elif normalisation == "dnv":
        A = 1.0 - 0.287 * math.log(gamma)
    else:
        raise ValueError(f"normalisation must be 'exact' or 'dnv' (got {normalisation!r})")
    wp = 2.0 * math.pi / tp
    return A * hs**2 / wp * _jonswap_shape(np.asarray(omega, dtype=float) / wp, gamma)


def spreading_function(theta, mean: float, s: float):
    """cos-2s directional spreading D(θ) (1/rad), θ and the mean in radians; ∫_{θ̄−π}^{θ̄+π} D dθ = 1."""
    if s <= 0.0:
        raise ValueError(f"spreading exponent s must be > 0 (got {s})")
    c = math.exp(math.lgamma(s + 1.0) - math.lgamma(s + 0.5)) / (2.0 * math.sqrt(math.pi))
    d = np.angle(np.exp(1j * (np.asarray(theta, dtype=float) - mean)))  # wrapped to (−π, π]
    return c * np.abs(np.cos(0.5 * d)) ** (2.0 * s)


def wave_number(omega, water_depth: float | None = None, g: float = G):
    """k (rad/m) from the dispersion relation ω² = g k tanh(k d); deep water k = ω²/g if depth is None.

    Newton on F(x) = x tanh x − y in x = kd, y = ω²d/g, started at Eckart's approximation
    x₀ = y/√tanh y (within 5 %); F is convex increasing for x > 0, so Newton converges monotonically
    after the first step. Relative residual ≈ 1e-16.
    """
    omega = np.asarray(omega, dtype=float)
    k_deep = omega**2 / g
    if water_depth is None or not np.isfinite(water_depth):
        return k_deep
    d = float(water_depth)
    if d <= 0.0:
        raise ValueError(f"water_depth must be > 0 (got {d})")
    y = k_deep * d
    x = np.where(y > 0.0, y / np.sqrt(np.tanh(np.maximum(y, 1e-300))), 0.0)
    for _ in range(60):
        th = np.tanh(x)
        f = x * th - y
        fp = th + x * (1.0 - th * th)
        dx = np.where(fp > 0.0, f / np.where(fp > 0.0, fp, 1.0), 0.0)
        x = x - dx
        if np.all(np.abs(dx) <= 1e-15 * np.maximum(x, 1e-300)):
            break
    return x / d


# ==================================================================================================
# The realised sea
# ==================================================================================================
@dataclass(frozen=True)
class Sea:
    """One realisation of an irregular sea: N linear components (arrays read-only, SI, radians).

    Pass ``sea.args`` to :func:`wave_kinematics`: (amp, omega, k, cos_beta, sin_beta, phase, depth,
    ramp_time). ``depth`` is ``inf`` for deep water.
    """

    hs: float  # m
    tp: float  # s
    gamma: float
    direction: float  # deg, mean direction of travel, NED
    spreading: float | None  # cos-2s exponent s, None = long-crested
    water_depth: float | None  # m, None = deep
    ramp_time: float  # s
    amp: np.ndarray = field(repr=False)  # m
    omega: np.ndarray = field(repr=False)  # rad/s
    k: np.ndarray = field(repr=False)  # rad/m
    beta: np.ndarray = field(repr=False)  # rad, direction of travel of each component
    phase: np.ndarray = field(repr=False)  # rad
    cos_beta: np.ndarray = field(repr=False)
    sin_beta: np.ndarray = field(repr=False)

    @property
    def depth(self) -> float:
        return math.inf if self.water_depth is None else float(self.water_depth)

    @property
    def args(self) -> tuple:
        return (
            self.amp,
            self.omega,
            self.k,
            self.cos_beta,
            self.sin_beta,
            self.phase,
            self.depth,
            self.ramp_time,
        )

    @property
    def n_components(self) -> int:
        return int(self.amp.size)

    @property
    def variance(self) -> float:
        """Σ a_i²/2: the elevation variance of this realisation (m²), ramp excluded."""
        return float(0.5 * np.sum(self.amp**2))

    def kinematics(self, t: float, p) -> tuple[float, np.ndarray, np.ndarray]:
        """(η_w, v (3, NED), a (3, NED)) at time t and point p = (x, y, z) — convenience, not for loops."""
        vel = np.empty(3)
        acc = np.empty(3)
        eta = wave_kinematics(float(t), float(p[0]), float(p[1]), float(p[2]), *self.args, vel, acc)
        return eta, vel, acc

    def series(self, t, p) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Elevation (N,), velocity (N, 3) and acceleration (N, 3) at a fixed point for times t (N,)."""
        t = np.ascontiguousarray(t, dtype=float)
        eta = np.empty(t.size)
        vel = np.empty((t.size, 3))
        acc = np.empty((t.size, 3))
        wave_series(t, float(p[0]), float(p[1]), float(p[2]), *self.args, eta, vel, acc)
        return eta, vel, acc


_SUB = 64  # grid points per frequency bin for the cumulative spectrum


@lru_cache(maxsize=16)
def _spreading_cdf(s: float) -> tuple[np.ndarray, np.ndarray]:
    """(θ − θ̄ on [−π, π], cumulative ∫D) for inverse-CDF sampling of the cos-2s spreading."""
    th = np.linspace(-math.pi, math.pi, 20_001)
    dens = spreading_function(th, 0.0, s)
    cdf = np.concatenate(([0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(th))))
    cdf /= cdf[-1]
    th.setflags(write=False)
    cdf.setflags(write=False)
    return th, cdf


def _readonly(a) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def realise_sea(
    rng: np.random.Generator,
    hs: float,
    tp: float,
    gamma: float = 3.3,
    direction: float = 0.0,
    spreading: float | None = None,
    components: int = 100,
    directions: int | None = None,
    water_depth: float | None = None,
    ramp_time: float | None = None,
    omega_range: tuple[float, float] = (0.5, 5.0),
    normalisation: str = "exact",
) -> Sea:
    """Draw one sea: JONSWAP(hs m, tp s, gamma) travelling towards ``direction`` (deg, NED).

    ``components`` frequency bins (equal width on omega_range × ω_p; in each one frequency drawn
    with density S, amplitude √(2 ∫_bin S dω)); ``spreading`` s of cos-2s (None: long-crested); ``directions`` None = one direction per
    component (single summation), M = M direction bins per frequency bin (N·M components);
    ``water_depth`` m (None: deep); ``ramp_time`` s (None: 2·tp; 0: no ramp). Draws, in this order,
    the frequencies, the directions and the phases from ``rng``: same Generator state → bit-identical.
    """
    if hs < 0.0 or tp <= 0.0:
        raise ValueError(f"need hs >= 0 and tp > 0 (got hs={hs}, tp={tp})")
    if components < 1:
        raise ValueError(f"components must be >= 1 (got {components})")
    lo, hi = omega_range
    if not 0.0 < lo < hi:
        raise ValueError(f"omega_range must be 0 < lo < hi (got {omega_range})")
    if directions is not None and (spreading is None or directions < 1):
        raise ValueError("directions needs a spreading exponent and must be >= 1")
    wp = 2.0 * math.pi / tp
    theta_mean = math.radians(direction)
    # the cumulative spectrum E(ω) on a grid of _SUB points per bin, aligned with the bin edges
    n = components
    grid = np.linspace(lo * wp, hi * wp, n * _SUB + 1)
    S = jonswap(grid, hs, tp, gamma, normalisation)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (S[1:] + S[:-1]) * np.diff(grid))))
    e_edge = cum[::_SUB]  # E at the n + 1 bin edges
    e_bin = np.diff(e_edge)  # ∫_bin S dω

    def draw_omega(size):
        # ω with density S/∫_bin S inside bin i (inverse CDF); size = (n,) or (n, M)
        u = rng.random(size)
        target = e_edge[:-1].reshape((n,) + (1,) * (len(size) - 1)) + u * e_bin.reshape(
            (n,) + (1,) * (len(size) - 1)
        )
        return np.interp(target, cum, grid)

    if spreading is None or directions is None:
        omega = draw_omega((n,))
        amp = np.sqrt(2.0 * e_bin)
        if spreading is None:
            beta = np.full(n, theta_mean)
        else:
            # stratified inverse-CDF sample of D (single summation): stratum j → u in [j, j+1)/N
            th, cdf = _spreading_cdf(spreading)
            u = (rng.permutation(n) + rng.random(n)) / n
            beta = theta_mean + np.interp(u, cdf, th)
    else:
        M = int(directions)
        omega = draw_omega((n, M)).ravel()
        th, cdf = _spreading_cdf(spreading)
        c_edge = np.interp(np.linspace(-math.pi, math.pi, M + 1), th, cdf)  # D-mass at bin edges
        d_bin = np.diff(c_edge)
        u = c_edge[None, :-1] + rng.random((n, M)) * d_bin[None, :]
        beta = theta_mean + np.interp(u, cdf, th).ravel()
        amp = np.sqrt(2.0 * (e_bin[:, None] * d_bin[None, :]).ravel())
    phase = 2.0 * math.pi * rng.random(amp.size)
    k = wave_number(omega, water_depth)
    ramp = 2.0 * tp if ramp_time is None else float(ramp_time)
    if ramp < 0.0:
        raise ValueError(f"ramp_time must be >= 0 (got {ramp})")
    return Sea(
        hs=float(hs),
        tp=float(tp),
        gamma=float(gamma),
        direction=float(direction),
        spreading=None if spreading is None else float(spreading),
        water_depth=None if water_depth is None else float(water_depth),
        ramp_time=ramp,
        amp=_readonly(amp),
        omega=_readonly(omega),
        k=_readonly(k),
        beta=_readonly(beta),
        phase=_readonly(phase),
        cos_beta=_readonly(np.cos(beta)),
        sin_beta=_readonly(np.sin(beta)),
    )


# ==================================================================================================
# Per-step kernels (numba)
# ==================================================================================================
# sin and cos together, branch-free: ≈ 2.3× faster than math.sin + math.cos (which dominate the
# per-step cost of the waves), error ≤ 2.3e-16 for |x| ≤ 1.6e6 rad (ω t for 4.6 days at 4 rad/s).
# Cody–Waite reduction by π/2 (fdlibm's 33-bit pio2_1 and its tail: n·P1 is exact for n < 2²⁰),
# then Cephes' minimax polynomials for sin and cos on |r| ≤ π/4.
_PIO2_1 = 1.57079632673412561417e00
_PIO2_1T = 6.07710050650619224932e-11
_S1, _S2, _S3 = -1.66666666666666307295e-1, 8.33333333332211858878e-3, -1.98412698295895385996e-4
_S4, _S5, _S6 = 2.75573136213857245213e-6, -2.50507477628578072866e-8, 1.58962301576546568060e-10
_C1, _C2, _C3 = 4.16666666666665929218e-2, -1.38888888888730564116e-3, 2.48015872888517045348e-5
_C4, _C5, _C6 = -2.75573141792967388112e-7, 2.08757008419747316778e-9, -1.13585365213876817300e-11


@njit(cache=True, inline="always")
def sincos(x):
    """(sin x, cos x) — see the comment above for the method and accuracy."""
    n = math.floor(x * 0.63661977236758134308 + 0.5)
    r = (x - n * _PIO2_1) - n * _PIO2_1T
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    q = int(n)
    odd = (q & 1) == 1
    sign = 1.0 - 2.0 * ((q >> 1) & 1)
    so = c if odd else s
    co = -s if odd else c
    return sign * so, sign * co


@njit(cache=True)
def ramp(t, ramp_T):
    """(r, ṙ): ½(1 − cos(π t/T)) on [0, T), 1 after, 0 before; (1, 0) if T ≤ 0."""
    if ramp_T <= 0.0 or t >= ramp_T:
        return 1.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0
    c = math.pi / ramp_T
    return 0.5 * (1.0 - math.cos(c * t)), 0.5 * c * math.sin(c * t)


@njit(cache=True)
def wave_kinematics(
    t, x, y, z, amp, omega, k, cos_beta, sin_beta, phase, depth, ramp_T, out_vel, out_acc
):
    """Airy kinematics at p = (x, y, z) m (NED, z down) and t s; returns η_w (m, positive up).

    out_vel (3) ← particle velocity (m/s, NED), out_acc (3) ← ∂v/∂t at p (m/s², NED, ramp's
    derivative included). depth in m, ``inf`` for deep water. No allocation: one :func:`sincos` and
    one (deep) or two (finite depth) exp per component.
    """
    r, rdot = ramp(t, ramp_T)
    finite = depth < math.inf
    zz = z
    if zz < 0.0:
        zz = 0.0  # above the mean surface: held at z = 0
    if finite and zz > depth:
        zz = depth
    eta = 0.0
    vn = 0.0
    ve = 0.0
    vd = 0.0
    an = 0.0
    ae = 0.0
    ad = 0.0
    for i in range(amp.size):
        ki = k[i]
        w = omega[i]
        th = w * t - ki * (x * cos_beta[i] + y * sin_beta[i]) + phase[i]
        s, c = sincos(th)
        ez = math.exp(-ki * zz)
        if finite:
            # cosh(k(d−z))/sinh(kd) = (e^(−kz) + e^(−k(2d−z))) / (1 − e^(−2kd)), likewise sinh
            eb = math.exp(-ki * (2.0 * depth - zz))
            inv = 1.0 / (1.0 - ez * eb)
            fh = (ez + eb) * inv
            fv = (ez - eb) * inv
        else:
            fh = ez
            fv = ez
        aw = amp[i] * w
        uh = aw * fh  # horizontal speed amplitude
        uv = aw * fv
        eta += amp[i] * c
        # velocity: u_h cos θ along β, w_NED = +aωG sin θ (water rises where sin θ < 0: the front face)
        h_v = uh * c
        h_a = -uh * w * s
        vn += h_v * cos_beta[i]
        ve += h_v * sin_beta[i]
        vd += uv * s
        an += h_a * cos_beta[i]
        ae += h_a * sin_beta[i]
        ad += uv * w * c
    out_vel[0] = r * vn
    out_vel[1] = r * ve
    out_vel[2] = r * vd
    out_acc[0] = r * an + rdot * vn
    out_acc[1] = r * ae + rdot * ve
    out_acc[2] = r * ad + rdot * vd
    return r * eta


@njit(cache=True)
def wave_elevation(t, x, y, amp, omega, k, cos_beta, sin_beta, phase, ramp_T):
    """η_w(x, y, t) (m, positive up) alone: one cos per component."""
    r, _ = ramp(t, ramp_T)
    eta = 0.0
    for i in range(amp.size):
        eta += amp[i] * math.cos(
            omega[i] * t - k[i] * (x * cos_beta[i] + y * sin_beta[i]) + phase[i]
        )
    return r * eta


@njit(cache=True)
def wave_series(
    times, x, y, z, amp, omega, k, cos_beta, sin_beta, phase, depth, ramp_T, eta, vel, acc
):
    """wave_kinematics at a fixed point for each time: eta (N), vel (N, 3), acc (N, 3)."""
    v = np.empty(3)
    a = np.empty(3)
    for n in range(times.size):
        eta[n] = wave_kinematics(
            times[n], x, y, z, amp, omega, k, cos_beta, sin_beta, phase, depth, ramp_T, v, a
        )
        for j in range(3):
            vel[n, j] = v[j]
            acc[n, j] = a[j]


# ==================================================================================================
# Current: counter-based normals and the exact Ornstein–Uhlenbeck step
# ==================================================================================================
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_M53 = 1.0 / 9007199254740992.0  # 2⁻⁵³


@njit(cache=True)
def splitmix64(key, counter):
    """Output number ``counter`` (0, 1, …) of the SplitMix64 stream seeded with ``key`` (uint64)."""
    z = key + (np.uint64(counter) + np.uint64(1)) * _GOLDEN  # wraps mod 2⁶⁴
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit(cache=True)
def normal_pair(key, n):
    """Two independent N(0, 1) for index n (Box–Muller on SplitMix64 outputs 2n, 2n+1)."""
    u1 = 1.0 - float(splitmix64(key, 2 * n) >> _S11) * _TWO_M53  # (0, 1]: log is finite
    u2 = float(splitmix64(key, 2 * n + 1) >> _S11) * _TWO_M53
    rad = math.sqrt(-2.0 * math.log(u1))
    ang = 2.0 * math.pi * u2
    return rad * math.cos(ang), rad * math.sin(ang)


@njit(cache=True)
def bound(x, lower, upper, mode):
    """Reflect (mode 0) into or saturate (mode 1) at [lower, upper]."""
    if mode == BOUNDS_SATURATE:
        return min(max(x, lower), upper)
    width = upper - lower
    if width <= 0.0:
        return lower
    for _ in range(64):  # folds back any overshoot (more than one fold only for huge steps)
        if x > upper:
            x = 2.0 * upper - x
        elif x < lower:
            x = 2.0 * lower - x
        else:
            return x
    return min(max(x, lower), upper)


@njit(cache=True)
def ou_step(x, mean, std, mu, lower, upper, mode, h, xi):
    """Exact OU step over h s: x̄ + (x − x̄)e^(−μh) + σ√(1 − e^(−2μh)) ξ, then bounded."""
    if mu <= 0.0 or std <= 0.0:
        return bound(x, lower, upper, mode)
    phi = math.exp(-mu * h)
    x = mean + (x - mean) * phi + std * math.sqrt(1.0 - phi * phi) * xi
    return bound(x, lower, upper, mode)


# params rows: 0 speed (m/s), 1 direction (rad); columns:
P_MEAN, P_STD, P_MU, P_LOWER, P_UPPER, P_MODE = 0, 1, 2, 3, 4, 5


@njit(cache=True)
def current_update(state, params, key, n, h, out_v):
    """Advance [V_c (m/s), β_c (rad)] in ``state`` from step n to n+1 (h s); out_v ← v_c (3, NED).

    ``n`` is the step index (0, 1, …): the normals depend on (key, n) only.
    """
    xi_v, xi_b = normal_pair(key, n)
    state[0] = ou_step(
        state[0],
        params[0, P_MEAN],
        params[0, P_STD],
        params[0, P_MU],
        params[0, P_LOWER],
        params[0, P_UPPER],
        int(params[0, P_MODE]),
        h,
        xi_v,
    )
    state[1] = ou_step(
        state[1],
        params[1, P_MEAN],
        params[1, P_STD],
        params[1, P_MU],
        params[1, P_LOWER],
        params[1, P_UPPER],
        int(params[1, P_MODE]),
        h,
        xi_b,
    )
    current_velocity(state, out_v)


@njit(cache=True)
def current_velocity(state, out_v):
    """v_c = V_c [cos β_c, sin β_c, 0] (m/s, NED) from state [V_c, β_c]."""
    out_v[0] = state[0] * math.cos(state[1])
    out_v[1] = state[0] * math.sin(state[1])
    out_v[2] = 0.0


@njit(cache=True)
def _current_series(state, params, key, n0, h, speed, beta):
    v = np.empty(3)
    for i in range(speed.size):
        speed[i] = state[0]
        beta[i] = state[1]
        current_update(state, params, key, n0 + i, h, v)


@dataclass(frozen=True)
class GaussMarkov:
    """One first-order Gauss–Markov (OU) variable: mean, stationary std, time constant 1/μ (s), bounds.

    Units are the caller's (m/s for the speed; the direction is given in degrees to
    :func:`make_current` and stored in radians). std = 0 or time_constant = inf: constant at mean.
    """

    mean: float
    std: float = 0.0
    time_constant: float = math.inf
    lower: float = -math.inf
    upper: float = math.inf

    def __post_init__(self):
        if not self.std >= 0.0:
            raise ValueError(f"std must be >= 0 (got {self.std})")
        if not self.time_constant > 0.0:
            raise ValueError(f"time_constant must be > 0 (got {self.time_constant})")
        if not self.lower <= self.mean <= self.upper:
            raise ValueError(
                f"need lower <= mean <= upper (got {self.lower}, {self.mean}, {self.upper})"
            )

    @property
    def mu(self) -> float:
        return 0.0 if math.isinf(self.time_constant) else 1.0 / self.time_constant


@dataclass(frozen=True)
class Current:
    """A Gauss–Markov current: speed (m/s) and direction of travel (rad, NED), bounds mode, RNG key."""

    speed: GaussMarkov
    direction: GaussMarkov  # radians
    key: int  # uint64 seed of the counter-based normals
    initial: tuple[float, float]  # (V_c m/s, β_c rad) at t = 0
    bounds: str = "reflect"

    @property
    def params(self) -> np.ndarray:
        """(2, 6) float64 rows speed, direction: mean, std, μ, lower, upper, mode (for the kernels)."""
        mode = BOUNDS_REFLECT if self.bounds == "reflect" else BOUNDS_SATURATE
        return np.array(
            [
                [gm.mean, gm.std, gm.mu, gm.lower, gm.upper, float(mode)]
                for gm in (self.speed, self.direction)
            ]
        )

    @property
    def key_u64(self) -> np.uint64:
        return np.uint64(self.key)

    def initial_state(self) -> np.ndarray:
        """A fresh state array [V_c, β_c] for :func:`current_update`."""
        return np.array(self.initial, dtype=float)

    def series(self, n: int, h: float, n0: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(V_c (n,), β_c (n,) rad) at t = 0, h, …, (n−1)h — the sequence the loop sees."""
        state = self.initial_state()
        speed = np.empty(n)
        beta = np.empty(n)
        _current_series(state, self.params, self.key_u64, n0, float(h), speed, beta)
        return speed, beta


def make_current(
    rng: np.random.Generator,
    speed_mean: float,
    speed_std: float = 0.0,
    speed_time_constant: float = math.inf,
    speed_min: float = 0.0,
    speed_max: float = math.inf,
    direction: float = 0.0,
    direction_std: float = 0.0,
    direction_time_constant: float = math.inf,
    direction_min: float = -math.inf,
    direction_max: float = math.inf,
    bounds: str = "reflect",
) -> Current:
    """A Gauss–Markov current (Fossen 2021 §10.3): speed in m/s, direction (of travel, NED) in deg.

    Draws from ``rng``, in this order: the uint64 key of the normals, the initial speed and direction
    (stationary distribution, bounded). Time constants in s (1/μ).
    """
    if bounds not in ("reflect", "saturate"):
        raise ValueError(f"bounds must be 'reflect' or 'saturate' (got {bounds!r})")
    speed = GaussMarkov(speed_mean, speed_std, speed_time_constant, speed_min, speed_max)
    rad = math.radians
    dirn = GaussMarkov(
        rad(direction),
        rad(direction_std),
        direction_time_constant,
        rad(direction_min),
        rad(direction_max),
    )
    key = int(rng.integers(0, 2**64, dtype=np.uint64))
    xi = rng.standard_normal(2)
    mode = BOUNDS_REFLECT if bounds == "reflect" else BOUNDS_SATURATE
    init = tuple(
        float(bound(gm.mean + gm.std * z, gm.lower, gm.upper, mode))
        for gm, z in zip((speed, dirn), xi, strict=True)
    )
    return Current(speed=speed, direction=dirn, key=key, initial=init, bounds=bounds)
