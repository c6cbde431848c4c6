"""uvdp_mj.controllers.drfnn building blocks against the paper's formulas and closed-form ODE solutions
(mutation-testing gaps, issue 15).

The layers (eqs. 15–17) are evaluated element by element with Python loops; the discretised
adaptation laws against the exact solutions of their ODEs over one control period, computed here
independently (and by scipy's ODE solver for eq. 35).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from uvdp_mj.controllers.drfnn import (
    _delta_step,
    _leak_step,
    compensator_rule,
    delta_update,
    drfnn_forward,
    drfnn_gradient,
    earth_to_body_rate,
    leak_update,
    memberships,
    normalise,
    rule_activations,
    t_inverse,
)

RNG = np.random.default_rng(11)


def test_memberships_are_gaussian_products_per_rule():
    m = 5
    centres = RNG.normal(size=(m, 2)) * 3
    widths = RNG.uniform(0.5, 4.0, (m, 2))
    x = RNG.normal(size=(3, 2)) * 2  # a batch of three inputs
    rho = memberships(x, centres, widths)
    assert rho.shape == (3, m)
    for b in range(3):
        for l in range(m):
            want = 1.0
            for j in range(2):
                want *= math.exp(-(((x[b, j] - centres[l, j]) / widths[l, j]) ** 2))
            assert rho[b, l] == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("recurrence", ["self", "global"])
def test_rule_activations_are_the_recurrent_sigmoid(recurrence):
    m, mu = 4, 1.7
    rho = RNG.uniform(0, 1, m)
    WR = RNG.normal(size=m)
    prev = RNG.uniform(0, 1, m)
    a = rule_activations(rho, WR, prev, mu, recurrence)
    for l in range(m):
        f = WR[l] * prev[l] if recurrence == "self" else sum(WR[j] * prev[j] for j in range(m))
        assert a[l] == pytest.approx(1.0 / (1.0 + math.exp(-mu * (f + rho[l] - 0.5))), rel=1e-12)


def test_forward_output_is_the_normalised_weighted_sum():
    m = 6
    centres, widths = RNG.normal(size=(m, 2)), RNG.uniform(1, 2, (m, 2))
    W, WR, prev = RNG.normal(size=m), RNG.normal(size=m), RNG.uniform(0, 1, m)
    x = np.array([0.3, -0.7])
    y, alpha, alpha_bar, rho = drfnn_forward(x, W, WR, prev, centres, widths, 1.3, "self")
    np.testing.assert_allclose(alpha_bar, alpha / alpha.sum(), rtol=1e-14)
    assert alpha_bar.sum() == pytest.approx(1.0, abs=1e-14)
    assert y == pytest.approx(sum(W[l] * alpha[l] for l in range(m)) / alpha.sum(), rel=1e-12)
    np.testing.assert_allclose(normalise(np.array([[1.0, 3.0]])), [[0.25, 0.75]])


@pytest.mark.parametrize("recurrence", ["self", "global"])
def test_gradient_by_central_differences_of_the_one_step_map(recurrence):
    m, mu = 5, 1.4
    centres, widths = RNG.normal(size=(m, 2)), RNG.uniform(1, 2, (m, 2))
    W, WR, prev = RNG.normal(size=m), RNG.normal(size=m), RNG.uniform(0.1, 0.9, m)
    x = np.array([0.2, 0.5])

    def y_of(W_, WR_):
        return drfnn_forward(x, W_, WR_, prev, centres, widths, mu, recurrence)[0]

    _, alpha, _, _ = drfnn_forward(x, W, WR, prev, centres, widths, mu, recurrence)
    dW, dWR = drfnn_gradient(W, prev, alpha, mu, recurrence)
    eps = 1e-6
    for l in range(m):
        e = np.zeros(m)
        e[l] = eps
        assert dW[l] == pytest.approx((y_of(W + e, WR) - y_of(W - e, WR)) / (2 * eps), abs=1e-8)
        assert dWR[l] == pytest.approx((y_of(W, WR + e) - y_of(W, WR - e)) / (2 * eps), abs=1e-8)


def test_compensator_crisp_and_smooth():
    tau = np.array([-2.0, 0.0, 3.0])
    dp, dm = np.array([10.0, 20.0, 30.0]), np.array([-1.0, -2.0, -3.0])
    tf, xp, xm = compensator_rule(tau, dp, dm)
    np.testing.assert_array_equal(xp, [0.0, 1.0, 1.0])  # τ = 0 belongs to X₊
    np.testing.assert_array_equal(xm, [1.0, 0.0, 0.0])
    np.testing.assert_array_equal(tf, [-1.0, 20.0, 30.0])
    w = np.array([1.0, 2.0, 4.0])
    tf, xp, xm = compensator_rule(tau, dp, dm, w)
    want = 0.5 * (1.0 + np.tanh(tau / w))
    np.testing.assert_allclose(xp, want, rtol=1e-14)
    np.testing.assert_allclose(xm, 1.0 - want, rtol=1e-14)
    np.testing.assert_allclose(tf, dp * want + dm * (1 - want), rtol=1e-14)
    # a zero width anywhere: the crisp rule
    _, xp, _ = compensator_rule(tau, dp, dm, np.array([1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(xp, [0.0, 1.0, 1.0])


def _leak_exact(E, drive, g, lam, h):
    """Ė = g(drive − λE) over h: E e^{−gλh} + (drive/λ)(1 − e^{−gλh}); λ = 0: E + g·h·drive."""
    if lam == 0.0:
        return E + g * h * drive
    return E * math.exp(-g * lam * h) - drive / lam * math.expm1(-g * lam * h)


@pytest.mark.parametrize("lam", [0.0, 1e-15, 0.3, 6.2, 400.0])
def test_leak_update_modes(lam):
    E, drive, g, h = 0.7, -2.5, 20.0, 0.01
    hg = h * g
    exact = _leak_exact(E, drive, g, lam, h)
    assert float(leak_update(E, drive, hg, lam, "exact")) == pytest.approx(exact, rel=1e-12)
    assert float(leak_update(E, drive, hg, lam, "implicit")) == pytest.approx(
        (E + hg * drive) / (1 + hg * lam), rel=1e-14
    )  # backward Euler
    assert float(leak_update(E, drive, hg, lam, "euler")) == pytest.approx(
        E + hg * (drive - lam * E), rel=1e-14
    )
    codes = {"euler": 0, "implicit": 1, "exact": 2}
    for mode, code in codes.items():
        assert _leak_step(E, drive, g, lam, h, code) == pytest.approx(
            float(leak_update(E, drive, hg, lam, mode)), rel=1e-12
        )


def _delta_ode(delta, z, a, Dh, gD, h):
    sol = solve_ivp(lambda t, d: [-gD * a * Dh / (z * z + d[0])], (0, h), [delta],
                    rtol=1e-12, atol=1e-14)  # fmt: skip
    return sol.y[0, -1]


@pytest.mark.parametrize(("z", "a", "Dh"), [(0.3, 1.0, 2.0), (1.5, 0.5, -4.0), (0.0, 1.0, 0.1)])
def test_delta_update_is_the_exact_solution_of_eq35(z, a, Dh):
    delta, gD, h = 0.5, 0.1, 0.01
    ode = _delta_ode(delta, z, a, Dh, gD, h)
    exact = float(delta_update(delta, z, a, Dh, h * gD, 0.0, "exact"))
    assert exact == pytest.approx(ode, rel=1e-9)
    assert _delta_step(delta, z, a, Dh, h * gD, 0.0, 2) == pytest.approx(ode, rel=1e-9)
    euler = delta - h * gD * a * Dh / (z * z + delta)
    assert float(delta_update(delta, z, a, Dh, h * gD, 0.0, "euler")) == pytest.approx(euler)
    assert _delta_step(delta, z, a, Dh, h * gD, 0.0, 0) == pytest.approx(euler)


def test_delta_update_floor():
    # a large step would drive δ below zero: both modes stop at δ_min
    for mode, code in (("exact", 2), ("euler", 0)):
        assert float(delta_update(0.1, 0.0, 1.0, 50.0, 1.0, 0.02, mode)) == 0.02
        assert _delta_step(0.1, 0.0, 1.0, 50.0, 1.0, 0.02, code) == 0.02
    # above the floor, the floor does nothing
    assert float(delta_update(0.5, 0.0, 1.0, -1.0, 0.1, 0.02, "exact")) == pytest.approx(
        math.sqrt(0.25 + 0.2)
    )


def test_t_inverse_and_earth_to_body_rate():
    phi, theta, psi = 0.3, -0.5, 1.2
    T = np.array(
        [
            [1.0, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
            [0.0, math.cos(phi), -math.sin(phi)],
            [0.0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)],
        ]
    )
    np.testing.assert_allclose(t_inverse(phi, theta) @ T, np.eye(3), atol=1e-12)
    cz, sz = math.cos(psi), math.sin(psi)
    R = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])  # any rotation will do
    J = np.zeros((6, 6))
    J[:3, :3], J[3:, 3:] = R, T
    v = np.array([1.0, -2.0, 0.5, 0.1, 0.2, -0.3])
    eta = np.array([0.0, 0.0, 0.0, phi, theta, psi])
    np.testing.assert_allclose(earth_to_body_rate(J, eta, v), np.linalg.solve(J, v), atol=1e-12)


# -- parameters: documented limits at the boundary, the default rule grid, the paper preset ------
from uvdp_mj.controllers.drfnn import DRFNNParams, paper_preset  # noqa: E402


@pytest.mark.parametrize(
    "name",
    ["lam", "mu", "gamma", "sigma", "gamma_Delta", "delta0", "delta_min", "eps_tanh",
     "centre_span"],
)  # fmt: skip
def test_positive_parameters(name):
    DRFNNParams(**{name: 1e-9, "delta_min": 1e-9 if name != "delta0" else 1e-10})
    with pytest.raises(ValueError, match=f"{name}: must be > 0"):
        DRFNNParams(**{name: 0.0})


@pytest.mark.parametrize(
    "name", ["sigma_d", "sigma_Delta", "Delta0", "width_max", "membership_filter", "gamma_d"]
)
def test_non_negative_parameters(name):
    DRFNNParams(**{name: 0.0})
    with pytest.raises(ValueError, match=f"{name}: must be >= 0"):
        DRFNNParams(**{name: -1e-9})


def test_parameter_sequences_and_bounds():
    p = DRFNNParams(K=5.0, input_scale=[1, 2, 3, 4, 5, 6], gamma_b=[0, 0, 0, 1, 2, 3],
                    tau_width=[1.0, 2.0], d_max=[3.0, 4.0], adapt_band=[0.0, 0.5])  # fmt: skip
    assert p.K == (5.0,) * 6 and p.input_scale == (1, 2, 3, 4, 5, 6)
    assert p.gamma_b == (0, 0, 0, 1, 2, 3) and p.tau_width == (1.0, 2.0)
    assert p.d_max == (3.0, 4.0) and p.adapt_band == (0.0, 0.5)
    DRFNNParams(gamma_b=0.0, d_max=0.0, adapt_band=0.0)
    for kw, match in [
        ({"gamma_b": -0.1}, "gamma_b: must be >= 0"),
        ({"tau_width": 0.0}, "tau_width: must be > 0"),
        ({"tau_width": []}, "tau_width"),
        ({"tau_width": [1.0, np.inf]}, "tau_width"),
        ({"d_max": -1.0}, "d_max: must be >= 0"),
        ({"d_max": [1.0, np.nan]}, "d_max"),
        ({"adapt_band": -1.0}, "adapt_band: must be >= 0"),
        ({"adapt_band": []}, "adapt_band"),
        ({"n_rules": 0}, "n_rules: must be a positive integer"),
        ({"n_rules": 2.5}, "n_rules: must be a positive integer"),
        ({"n_rules": 1}, "1 rule needs explicit centres"),
        ({"membership": "fuzzy"}, "membership: must be one of"),
    ]:
        with pytest.raises(ValueError, match=match):
            DRFNNParams(**kw)


def test_explicit_centres_and_widths():
    c = ((0.0, 1.0), (2.0, 3.0))
    p = DRFNNParams(n_rules=2, centres=c, widths=((1.0, 1.0), (0.5, 2.0)))
    centres, widths = p.rule_grid()
    np.testing.assert_array_equal(centres, c)
    np.testing.assert_array_equal(widths, [[1.0, 1.0], [0.5, 2.0]])
    DRFNNParams(n_rules=1, centres=((0.0, 0.0),))
    with pytest.raises(ValueError, match="centres: expected 2×2"):
        DRFNNParams(n_rules=2, centres=((0.0, 1.0),))
    with pytest.raises(ValueError, match="widths: must be > 0"):
        DRFNNParams(n_rules=2, widths=((1.0, 0.0), (1.0, 1.0)))
    with pytest.raises(ValueError, match="widths: expected"):
        DRFNNParams(n_rules=2, widths=((1.0, np.nan), (1.0, 1.0)))


def test_default_rule_grid_is_linspace_with_spacing_widths():
    centres, widths = DRFNNParams(n_rules=5, centre_span=4.0).rule_grid()
    np.testing.assert_allclose(centres, np.c_[[-4, -2, 0, 2, 4], [-4, -2, 0, 2, 4]])
    np.testing.assert_allclose(widths, np.full((5, 2), 2.0))
    _, w1 = DRFNNParams(n_rules=1, centres=((0.0, 0.0),), centre_span=3.0).rule_grid()
    np.testing.assert_allclose(w1, [[3.0, 3.0]])  # one rule: the span


def test_compensator_initial_widths_within_the_projections():
    DRFNNParams(width_max=10.0, d_plus0=6.0, d_minus0=-4.0)  # width 10 = width_max
    with pytest.raises(ValueError, match="d_plus0 - d_minus0"):
        DRFNNParams(width_max=10.0, d_plus0=6.0, d_minus0=-4.5)
    with pytest.raises(ValueError, match="d_plus0 - d_minus0"):
        DRFNNParams(width_max=10.0, d_plus0=-1.0, d_minus0=0.0)
    DRFNNParams(d_max=5.0, d_plus0=5.0, d_minus0=-5.0)
    for dp, dm in [(5.1, 0.0), (0.0, -5.1), (-0.1, 0.0), (0.0, 0.1)]:
        with pytest.raises(ValueError, match="d_plus0, d_minus0"):
            DRFNNParams(d_max=[5.0, 7.0], d_plus0=dp, d_minus0=dm)
    DRFNNParams(delta0=1e-6, delta_min=1e-6)
    with pytest.raises(ValueError, match="delta0: must be >= delta_min"):
        DRFNNParams(delta0=1e-7, delta_min=1e-6)


def test_paper_preset_is_the_paper_case_file():
    import tomllib
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "paper_case.toml"
    params = tomllib.loads(path.read_text())["controller"]["params"]
    preset = paper_preset(None)
    for k, v in preset.items():
        if k == "compensator_at":
            assert v == "auto" and params[k] == "dof"  # auto = where the plant's dead-zone is
            continue
        want = params[k]
        assert (tuple(want) if isinstance(want, list) else want) == v, k


# -- the vehicle-aware presets by hand (robust_preset's docstring is the rule) --------------------
import types  # noqa: E402

from uvdp_mj.controllers.drfnn import TUNED, DRFNNController, robust_preset, tuned_preset  # noqa: E402

from uvdp_mj.control.controller import ControllerContext  # noqa: E402

# a described vehicle whose scales are easy by hand: thruster j pushes DOF j alone with arm a_j
# (TAM = diag(a), signs mixed), limits −40 / +50 N, so the capacity of DOF j (the smaller sign of
# the minimum-norm allocation TAM⁺ = diag(1/a)) is 40·|a_j|; masses = diag(M_RB + M_A)
ARMS = np.array([3.0, -4.0, 2.0, 0.5, -0.8, 1.5])  # z has the smallest capacity
M_RB = np.diag([100.0, 110.0, 120.0, 10.0, 20.0, 30.0])
M_A = np.diag([50.0, 60.0, 70.0, 5.0, 6.0, 7.0])
MASS = np.diag(M_RB + M_A)
CAP = 40.0 * np.abs(ARMS)
DEG = math.pi / 180.0


def _described(model="linear", dynamics=0, time_constant=0.0):
    thr = types.SimpleNamespace(min_thrust=-40.0, max_thrust=50.0, model=model,
                                dynamics=dynamics, time_constant=time_constant)  # fmt: skip
    return types.SimpleNamespace(tam=np.diag(ARMS), thrusters=(thr,) * 6, n_thrusters=6,
                                 M_RB=M_RB, M_A=M_A)  # fmt: skip


def _robust_by_hand(h, tau, noisy, noise=(0.0, 0.0, 0.0), T_d=0.0, band=False, level="dof"):
    """robust_preset's docstring: b_max,i = min(1/(h/0.25 + τ_rotor), 0.05·c_i/(m_i·σ_ν,i)) (the
    noise bound, σ_ν in m/s and rad/s); K_i = k·m_i (k = 1 1/s on x, y, z; 10 1/s on φ, θ, ψ, then
    per degree: × π/180), k at most b_max; d_max = 0.2·c_i; tau_width = max(d_max·K_i/(m_i·b_w),
    3·K_i·σ_z) with b_w = 0.1/(h + τ_rotor), σ_z = √(σ_ν² + (λσ_η)²); γ_d = min(0.03, 3e-4 s/h)·min(c_x, c_y, c_z);
    γ_b = 0.2·m_i on the positions (0.6·m_i with a declared dead-band on each thruster) and
    0.75·K_i on the attitudes, |b̂| ≤ c_i; Δ_max = 0.1·c_i;
    δ_floor = (3σ_z)² (controller units); γ_d = min(0.15, 3e-4 s/h)·min c at level "dof"; σ_Δ =
    1/(0.1·T_leak), T_leak = 1000 s or the disturbance's time scale within [1/λ, 1000], with declared
    noise at most 0.1·Δ_max,i/(0.1·√(2/π)·σ_z,i) (not below 1/λ); no
    freezing on saturation; membership_filter = 0.03 s with declared noise, else 0; rate_filter
    T_f = min(1/(4k), max(0, 1/k − (h/0.25 + τ))) (s) with declared noise, else 0."""
    pos_n, att_n, vel_n = noise
    K, width, d_max, gamma_b, Dmax, floor, T_f = [], [], [], [], [], [], []
    for i in range(6):
        per = DEG if i >= 3 else 1.0
        sv = vel_n * (DEG if i >= 3 else 1.0)
        b_max = 1.0 / (h / 0.25 + tau)
        if sv > 0:
            b_max = min(b_max, 0.05 * CAP[i] / (MASS[i] * sv))
        k = min(10.0 if i >= 3 else 1.0, b_max)
        K_si = k * MASS[i]
        K.append(K_si * per)
        s_z = math.sqrt(vel_n**2 + (0.7 * (att_n if i >= 3 else pos_n)) ** 2)
        d_max.append(0.2 * CAP[i])
        width.append(max(d_max[i] * K_si * (h + tau) / (MASS[i] * 0.1), 3.0 * K[i] * s_z))
        gamma_b.append(0.75 * K[i] if i >= 3 else (0.6 if band else 0.2) * MASS[i])
        Dmax.append(0.1 * CAP[i])
        floor.append((3.0 * s_z) ** 2)
        # derivative filter: pole at 4·K/m, within the lag budget 1/k − (h/0.25 + τ)
        T_f.append(min(1.0 / (4.0 * k), max(0.0, 1.0 / k - (h / 0.25 + tau))) if noisy else 0.0)
    T_leak = min(max(T_d, 1.0 / 0.7), 1000.0) if T_d > 0 else 1000.0
    # declared noise: γ_Δ·T_leak·√(2/π)·σ_z,i ≤ 0.1·Δ_max,i on every DOF (T_leak ≥ 1/λ)
    bounds = []
    for i in range(6):
        s_z = math.sqrt(vel_n**2 + (0.7 * (att_n if i >= 3 else pos_n)) ** 2)
        if s_z > 0:
            bounds.append(0.1 * Dmax[i] / (0.1 * math.sqrt(2.0 / math.pi) * s_z))
    if bounds:
        T_leak = min(T_leak, max(min(bounds), 1.0 / 0.7))
    return {
        "lam": 0.7, "K": K, "feedback": "kz", "frame": "earth", "membership": "smooth",
        "tau_width": width, "d_max": d_max, "gamma_d": min(0.15 if level == "dof" else 0.03, 3e-4 / h) * min(CAP[:3]), "sigma_d": 0.0,
        "gamma_b": gamma_b, "b_limit": list(CAP), "robust_variant": "leakage",
        "gamma_Delta": 0.1, "sigma_Delta": 1.0 / (0.1 * T_leak), "Delta_max": Dmax,
        "delta_floor": floor, "freeze_on_saturation": False,
        "leakage_update": "exact", "compensator_at": "dof",
        "membership_filter": 0.03 if noisy else 0.0, "rate_filter": T_f,
    }  # fmt: skip


def _assert_params_equal(got, want):
    assert set(got) == set(want)
    for key, v in want.items():
        if isinstance(v, str | bool):
            assert got[key] == v, key
        else:
            np.testing.assert_allclose(got[key], v, rtol=1e-12, atol=0.0, err_msg=key)


@pytest.mark.parametrize(
    ("noise", "noisy"),
    [
        ((0.0, 0.0, 0.0), False),
        ((0.005, 0.0, 0.0), True),
        ((0.0, 0.0, 1e-6), True),
        ((0.005, 0.05, 0.01), True),  # the noise bound binds on the attitudes (0.05·c/(m·σ_ν))
        ((0.0, 0.0, 0.5), True),  # and on every DOF
    ],
)
def test_robust_preset_by_hand_for_a_described_vehicle(noise, noisy):
    h = 0.002
    got = robust_preset(ControllerContext(_described(), h, "dof", noise))
    want = _robust_by_hand(h, 0.0, noisy, noise)  # linear thrusters: τ_rotor = 0
    _assert_params_equal(got, want)
    # the same noise declared as the observer's estimate (ControllerContext.estimate_std)
    got = robust_preset(ControllerContext(_described(), h, "dof", estimate_std=noise))
    _assert_params_equal(got, want)


@pytest.mark.parametrize(("T_d", "T_leak"), [(5.0, 5.0), (0.5, 1.0 / 0.7), (1e4, 1000.0)])
def test_robust_preset_leakage_follows_the_disturbance_time_scale(T_d, T_leak):
    h = 0.002
    got = robust_preset(ControllerContext(_described(), h, "dof", disturbance_time_scale=T_d))
    assert got["sigma_Delta"] == pytest.approx(1.0 / (0.1 * T_leak), rel=1e-12)
    _assert_params_equal(got, _robust_by_hand(h, 0.0, False, T_d=T_d))


@pytest.mark.parametrize(
    ("lag", "T_att"),
    [(0.0, 0.025), (0.05, 0.025), (0.07, 0.1 - 0.078), (0.09, 0.1 - 0.098), (0.2, 0.0)],
)
def test_robust_rate_filter_within_the_lag_budget(lag, T_att):
    """With declared noise and a thruster lag τ: T_f = 1/(4k) while it fits the budget
    1/k − (h/0.25 + τ), the budget when smaller, 0 once k sits at the bound (τ = 0.2 s: k_att =
    1/0.208); the positions (k = 1) keep 0.25 s. h = 2 ms."""
    noise = (0.0, 0.0, 1e-6)
    ctx = ControllerContext(_described(), 0.002, "dof", estimate_std=noise, thruster_lag=lag)
    got = robust_preset(ctx)
    np.testing.assert_allclose(got["rate_filter"][3:], T_att, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got["rate_filter"][:3], 0.25, rtol=1e-12)
    _assert_params_equal(got, _robust_by_hand(0.002, lag, True, noise))


def test_robust_integral_is_faster_with_a_dead_band_on_each_thruster():
    """γ_b = 0.6·m_i on x, y, z only where the dead-zone is on the thrusters and they declare a
    band; the same thrusters at level "dof" or without a band: 0.2·m_i."""
    v = _described()
    thr = types.SimpleNamespace(**vars(v.thrusters[0]), deadzone_lower=-3.02, deadzone_upper=3.86)
    banded = types.SimpleNamespace(**{**vars(v), "thrusters": (thr,) * 6})
    got = robust_preset(ControllerContext(banded, 0.002, "thruster"))
    _assert_params_equal(got, _robust_by_hand(0.002, 0.0, False, band=True, level="thruster"))
    np.testing.assert_allclose(got["gamma_b"][:3], 0.6 * MASS[:3], rtol=1e-12)
    _assert_params_equal(
        robust_preset(ControllerContext(banded, 0.002, "dof")), _robust_by_hand(0.002, 0.0, False)
    )
    got = robust_preset(ControllerContext(v, 0.002, "thruster"))
    _assert_params_equal(got, _robust_by_hand(0.002, 0.0, False, level="thruster"))


def test_robust_preset_follows_a_declared_thruster_lag():
    # [plant.thrusters] lag (ControllerContext.thruster_lag) replaces the vehicle's own rotor τ
    got = robust_preset(ControllerContext(_described(), 0.002, "dof", thruster_lag=0.05))
    _assert_params_equal(got, _robust_by_hand(0.002, 0.05, False))


def test_robust_preset_attitude_layer_follows_the_rotor_lag():
    # a t200 thruster with its own dynamics, τ = 0.05 s: every width uses h + τ, and the attitude
    # rate gain cap 1/(h/0.25 + τ) = 17.2 1/s stays above 10 1/s
    v = _described(model="t200", dynamics=1, time_constant=0.05)
    got = robust_preset(ControllerContext(v, 0.002, "dof"))
    _assert_params_equal(got, _robust_by_hand(0.002, 0.05, False))
    # τ = 0.2 s: the cap 1/(0.008 + 0.2) = 4.8 1/s binds on the attitudes
    v = _described(model="t200", dynamics=1, time_constant=0.2)
    got = robust_preset(ControllerContext(v, 0.002, "dof"))
    want = _robust_by_hand(0.002, 0.2, False)
    np.testing.assert_allclose(want["K"][3:], 1.0 / 0.208 * MASS[3:] * DEG, rtol=1e-12)
    _assert_params_equal(got, want)


def test_robust_at_the_thrusters_by_hand_and_auto_level():
    """DRFNNController.resolve: compensator_at = "thruster" by hand gives d_max = 0.2·u_j (the
    thrust limit min(50, 40) = 40 N) and tau_width = d_max·k_pos·(h + τ_rotor)/c (robust_preset);
    "auto" follows plant.deadzone.level (resolve_auto)."""
    h = 0.002
    ctx = ControllerContext(_described(), h, "thruster")
    vals = DRFNNController.resolve("robust", {"compensator_at": "thruster"}, ctx)
    np.testing.assert_allclose(vals["d_max"], [0.2 * 40.0] * 6, rtol=1e-12)
    np.testing.assert_allclose(vals["tau_width"], [0.2 * 40.0 * 1.0 * h / 0.1] * 6, rtol=1e-12)
    # given widths are kept
    vals = DRFNNController.resolve("robust", {"compensator_at": "thruster", "tau_width": 3.0}, ctx)
    assert vals["tau_width"] == 3.0
    for level, want in (("thruster", "thruster"), ("dof", "dof"), ("none", "dof")):
        ctx = ControllerContext(_described(), h, level)
        assert DRFNNController.resolve("paper", {}, ctx)["compensator_at"] == want, level
        out = DRFNNController.resolve_auto({"compensator_at": "auto"}, ctx)
        assert out == {"compensator_at": want}
        assert DRFNNController.resolve_auto({}, ctx) == {}  # the default is "dof"
    ctx = ControllerContext(_described(), h, "thruster")
    assert DRFNNController.resolve_auto({"compensator_at": "dof"}, ctx)["compensator_at"] == "dof"


# the recorded result of `uvdp tune scenarios/suite --controller drfnn --preset robust --trials 40
# --seed 0` (round 4's re-tune, tools/retune.py; objective 1.26 → 0.746): a change of these numbers
# is a retune and must be made here too
TUNED_RECORD = {"K_pos": 1.38125, "K_att": 4.1762, "lam": 2.6629, "gamma_d": 0.12664,
                "tau_width": 5.10002, "gamma_b_att": 4.60109}  # fmt: skip


def test_tuned_preset_is_the_robust_rule_times_the_recorded_multipliers():
    assert TUNED == TUNED_RECORD
    h = 0.002
    got = tuned_preset(ControllerContext(_described(), h, "dof"))
    want = _robust_by_hand(h, 0.0, False)
    t = TUNED_RECORD
    want["K"] = [v * (t["K_pos"] if i < 3 else t["K_att"]) for i, v in enumerate(want["K"])]
    want["lam"] = 0.7 * t["lam"]
    want["gamma_d"] *= t["gamma_d"]
    want["tau_width"] = [v * t["tau_width"] for v in want["tau_width"]]
    want["gamma_b"] = [v * (t["gamma_b_att"] if i >= 3 else 1.0) for i, v in
                       enumerate(want["gamma_b"])]  # fmt: skip
    _assert_params_equal(got, want)


def test_search_space_multipliers_bracket_the_preset():
    """uvdp tune samples each multiplier log-uniformly (Search.log): the bounds must be > 0, and
    the preset itself (multiplier 1) inside them. The declared space, as the class states it."""
    space = DRFNNController.search_space
    want = {"K_pos": ("K", 0.2, 5.0, (0, 1, 2)), "K_att": ("K", 0.2, 5.0, (3, 4, 5)),
            "lam": ("lam", 0.3, 3.0, None), "gamma_d": ("gamma_d", 0.1, 10.0, None),
            "tau_width": ("tau_width", 0.3, 10.0, None),
            "gamma_b_att": ("gamma_b", 0.2, 5.0, (3, 4, 5))}  # fmt: skip
    assert set(space) == set(want)
    for label, (param, lo, hi, index) in want.items():
        sp = space[label]
        assert (sp.param, sp.low, sp.high, sp.index, sp.log) == (param, lo, hi, index, True)
        assert 0.0 < sp.low < 1.0 < sp.high, label


def test_kernel_with_unequal_explicit_centres_matches_step():
    """The kernel reads the second input's centre c_l2 (params[oC + 2l + 1]); with the default
    grid both inputs have equal centres, so use explicit, unequal ones and unequal widths."""
    from uvdp_mj.controllers.drfnn import drfnn_kernel

    from uvdp_mj.control.controller import Observation
    from uvdp_mj.physics.kinematics import jacobian

    h = 1e-3
    centres = ((-1.0, 1.5), (0.5, -0.7), (1.2, 0.1))
    widths = ((1.0, 0.6), (0.8, 1.4), (1.5, 0.9))
    thr = types.SimpleNamespace(min_thrust=-2000.0, max_thrust=2000.0)
    veh = types.SimpleNamespace(tam=np.eye(6), thrusters=(thr,) * 6, n_thrusters=6)
    c = DRFNNController(n_rules=3, centres=centres, widths=widths, W0=0.4, WR0=0.3,
                        input_scale=(0.5, 2.0, 1.5, 0.7, 1.3, 0.9), compensator_at="dof")  # fmt: skip
    c.reset(veh, np.random.default_rng(0), h)
    fk = c.fast_kernel()
    state, cmd = fk.state.copy(), np.zeros(fk.n_cmd)
    internals = np.zeros(sum(fk.internal_sizes.values()))
    rng = np.random.default_rng(5)
    for k in range(30):
        eta = rng.normal(0.0, [1.0, 1.0, 1.0, 0.2, 0.2, 0.5])
        J = jacobian(eta)
        eta_dot = rng.normal(0.0, 0.05, 6)
        y_ref = eta + rng.normal(0.0, 0.05, 6)
        obs = Observation(k * h, eta, eta_dot, np.linalg.solve(J, eta_dot), y_ref,
                          eta_dot + rng.normal(0.0, 0.05, 6), np.zeros(6), J)  # fmt: skip
        want = c.step(obs)
        drfnn_kernel(obs.t, obs.flat(), obs.J, fk.params, state, cmd, internals)
        np.testing.assert_allclose(cmd, want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(internals, np.concatenate(list(c.internals().values())),
                                   rtol=1e-12, atol=1e-12)  # fmt: skip


def test_compensator_initial_widths_at_zero_and_below_one():
    # d̂₊ − d̂₋ = 0 lies in [0, width_max]; bounds below 1 are checked as well
    DRFNNParams(width_max=10.0, d_plus0=0.0, d_minus0=0.0)
    DRFNNParams(width_max=0.5, d_plus0=0.3, d_minus0=-0.2)
    with pytest.raises(ValueError, match="d_plus0 - d_minus0"):
        DRFNNParams(width_max=0.5, d_plus0=0.4, d_minus0=-0.2)
    DRFNNParams(d_max=0.5, d_plus0=0.5, d_minus0=-0.5)
    for dp, dm in [(0.6, 0.0), (0.0, -0.6)]:
        with pytest.raises(ValueError, match="d_plus0, d_minus0"):
            DRFNNParams(d_max=0.5, d_plus0=dp, d_minus0=dm)


def test_the_papers_open_choices_are_the_defaults():
    """paper_preset's docstring: the paper's open choices (written out in scenarios/paper_case.toml,
    "chosen: …") are the DRFNNParams defaults, so every key of the file that the preset does not
    set is the dataclass default."""
    import dataclasses
    import tomllib
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scenarios" / "paper_case.toml"
    params = tomllib.loads(path.read_text())["controller"]["params"]
    defaults = {f.name: f.default for f in dataclasses.fields(DRFNNParams)}
    rest = {k: v for k, v in params.items() if k not in paper_preset(None)}
    assert {"W0", "WR0", "alpha0", "mu", "centre_span", "delta_min"} <= set(rest)
    for k, v in rest.items():
        assert defaults[k] == v and type(defaults[k]) is type(v), k


def test_tanh_abs_uses_the_default_width():
    # z·tanh(z/ε) with ε = eps_tanh, default 0.01 (controller units of z; DRFNNParams)
    c = DRFNNController(robust_abs="tanh")
    z = np.array([-0.02, -0.005, 0.0, 0.001, 0.01, 0.5])
    np.testing.assert_allclose(c._abs_z(z), [v * math.tanh(v / 0.01) for v in z], rtol=1e-14)
    np.testing.assert_array_equal(DRFNNController()._abs_z(z), np.abs(z))


def test_internals_before_the_first_step_are_the_initial_state():
    """internals(): "before reset: the initial state" — sized as internal_sizes() says (6 per DOF
    for a DOF compensator, also before reset)."""
    want = {"u_r": 6, "u_s": 6, "tau_F": 6, "d_hat_plus": 6, "d_hat_minus": 6, "Delta_hat": 6,
            "delta": 6, "W_norm": 6, "WR_norm": 6, "b_hat": 6, "frozen": 1}  # fmt: skip
    c = DRFNNController(n_rules=4, W0=0.5, d_plus0=2.0, d_minus0=-1.0, Delta0=0.3, delta0=0.7)
    assert c.internal_sizes() == want
    thr = types.SimpleNamespace(min_thrust=-10.0, max_thrust=10.0)
    c.reset(types.SimpleNamespace(tam=np.eye(6), thrusters=(thr,) * 6, n_thrusters=6),
            np.random.default_rng(0), 0.01)  # fmt: skip
    assert c.internal_sizes() == want
    got = c.internals()
    assert {k: v.shape for k, v in got.items()} == {k: (n,) for k, n in want.items()}
    for k in ("u_r", "u_s", "tau_F", "WR_norm", "b_hat", "frozen"):
        np.testing.assert_array_equal(got[k], 0.0)
    np.testing.assert_array_equal(got["d_hat_plus"], 2.0)
    np.testing.assert_array_equal(got["d_hat_minus"], -1.0)
    np.testing.assert_array_equal(got["Delta_hat"], 0.3)
    np.testing.assert_array_equal(got["delta"], 0.7)
    np.testing.assert_allclose(got["W_norm"], math.sqrt(4 * 0.25), rtol=1e-15)  # ‖(0.5,)·4‖


def test_the_dataclass_defaults_marked_paper_are_the_papers_values():
    """DRFNNParams documents λ, K, m, γ, σ, γ_Δ, Δ̂(0) and δ(0) as the paper's §5 values: a bare
    DRFNNController is the paper's controller in those keys (the paper preset repeats them)."""
    import dataclasses

    defaults = {f.name: f.default for f in dataclasses.fields(DRFNNParams)}
    paper = {"lam": 0.7, "K": (300.0, 200.0, 200.0, 300.0, 200.0, 200.0), "n_rules": 10,
             "gamma": 20.0, "sigma": 6.2, "gamma_Delta": 0.1, "Delta0": 0.0, "delta0": 0.5}  # fmt: skip
    assert {k: defaults[k] for k in paper} == paper
    assert {k: paper_preset(None)[k] for k in paper} == paper


@pytest.mark.parametrize(
    ("h", "level", "frac"),
    [(0.001, "dof", 0.15), (0.002, "dof", 0.15), (0.01, "dof", 0.03), (0.02, "dof", 0.015),
     (0.001, "none", 0.03), (0.001, "thruster", 0.03), (0.02, "none", 0.015)],
)  # fmt: skip
def test_robust_compensator_gain_is_bounded_per_control_period(h, level, frac):
    """γ_d = min(0.15 at level "dof", else 0.03; 3e-4 s/h)·min(c_x, c_y, c_z): h·γ_d ≤ 3e-4 s ×
    capacity per period."""
    got = robust_preset(ControllerContext(_described(), h, level))
    assert got["gamma_d"] == pytest.approx(frac * min(CAP[:3]), rel=1e-12)
    _assert_params_equal(got, _robust_by_hand(h, 0.0, False, level=level))
