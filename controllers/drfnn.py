"""The seed paper's controller: DRFNN-based robust adaptive DP control, fuzzy dead-zone compensator.

Equation numbers refer to the seed paper (``seed/000_5dfaedc32f9263c4.txt``); see DESIGN.md §5.

Per DOF i (the SISO split of eq. 5), every control step k (period h):

* tracking error e = y_ref − y (angles wrapped to (−π, π]), ė = ẏ_ref − η̇ (measured η̇: DVL/IMU);
  extensional error z = ė + λe (eq. 7);
* DRFNN (eqs. 14–17), inputs x = [y_i, y_ref_i]·input_scale_i, m rules:

    ρ_l(k) = Π_j exp(−((x_j − c_lj)/b_lj)²)         Gaussian fuzzy layer × product rule layer
    α_l(k) = 1/(1 + exp(−μ(f_l + ρ_l(k) − 0.5)))      recurrent rule node, with
      f_l = w^R_l α_l(k−1)        recurrence = "self" (default: one self-loop per rule)
      f_l = Σ_j w^R_j α_j(k−1)    recurrence = "global" (the literal sum of eq. 17, same for all l)
    ᾱ_l = α_l / Σ_j α_j                                normalisation (eq. 16)
    y_DRFNN = Σ_l W_l ᾱ_l (eq. 15),  û_r = output_scale_i · y_DRFNN  (output_scale = 1: the paper)

  One network per DOF (6 networks of 2 inputs, 10 rules, 1 output). The alternative reading of
  Fig. 1 is a single MIMO network with 12 inputs [y, y_ref] and 6 outputs sharing one rule layer;
  the per-DOF form follows the SISO design of §3 (each sub-system has its own E_i, eqs. 18–25) and
  needs 2-D instead of 12-D membership grids.
* adaptive law (eq. 25), E = [W, W^R]: Ė = γ(z ∂y_DRFNN/∂E − σ|z|E), with the exact partial
  derivatives of the one-step map (α(k−1) held fixed: a truncated, depth-1 real-time-recurrent
  gradient), through the sigmoid and the normalisation:

    ∂y/∂W_l   = ᾱ_l
    ∂y/∂α_l   = (W_l − y)/Σα,   ∂α_l/∂f_l = μ α_l(1 − α_l)
    ∂y/∂w^R_l = ∂y/∂α_l · μα_l(1−α_l) · α_l(k−1)             ("self")
    ∂y/∂w^R_j = α_j(k−1) · Σ_l ∂y/∂α_l · μα_l(1−α_l)          ("global")

  output_scale is a fixed post-gain outside the network, so the gradient is that of y_DRFNN
  (eq. 25 as written). With this leakage |W_l| ≲ ᾱ_l/σ, hence |û_r| ≲ output_scale/σ (≈ 0.16 N for
  σ = 6.2): the paper's NN contributes almost nothing in newtons; measure it (internal "u_r").
* fuzzy dead-zone compensator (eqs. 28–29, 32), at the plant input:

    τ_F = d̂₊ if τ ≥ 0 else d̂₋  (X₊(τ) = 1 for τ ≥ 0, eq. 28),   τ̄ = τ + τ_F
    d̂̇₊ = γ_d(z X₊(τ) − σ_d|z| d̂₊),   d̂̇₋ = γ_d(z X₋(τ) − σ_d|z| d̂₋)

  τ is the pre-compensation command. compensator_at = "dof" (the paper's case study: one
  compensator per body-frame DOF command) or "thruster" (the design card's dead-zone on each
  thruster): the controller then allocates u = TAM⁺ τ_body itself (Moore–Penrose pseudo-inverse of
  vehicle.tam), compensates every thrust, u_j + (d̂₊ⱼ if u_j ≥ 0 else d̂₋ⱼ), and returns thrusts
  (command = "thrusts"). Thruster-space adaptation signal: a thrust deficit d̃ (n) is a body
  wrench deficit TAM·d̃, so the Lyapunov cross term is z_bodyᵀ·TAM·d̃ = (TAMᵀ z_body)ᵀ d̃; the
  per-thruster error is therefore s = TAMᵀ z_body and d̂̇ⱼ = γ_d(s_j X(u_j) − σ_d|s_j| d̂ⱼ), the
  DOF rule with z → s (thruster_error = "transpose"). That derivation weights the DOF errors
  with the identity, whereas their true weighting (the unknown J M⁻¹ and the deg/m units) is not;
  TAM·TAMᵀ is far from diagonal for RexROV (a pitch error in degrees drives surge thrust
  patterns), and on a Fossen model of RexROV (thruster dead-zone −300/400 N, feedback = "paper",
  γ_d = 150) TAMᵀz diverged in yaw. The default thruster_error = "pinv" uses s = TAM⁺ z_body =
  TAMᵀ(TAM TAMᵀ)⁻¹ z_body: the thrust pattern the allocation uses for a wrench ∝ z, so each
  DOF's error acts on its own DOF as in the SISO design (the same cross term with the DOF
  weighting (TAM TAMᵀ)⁻¹); it converged in the same test.
  membership = "smooth" replaces the crisp X(τ) by X₊ = (1 + tanh(τ/tau_width))/2 (a fuzzy
  partition in the proper sense). Reason: with crisp memberships and σ_d = 0, d̂ integrates z
  through the start-up transient, d̂± reach ≈ 4× the real dead-zone on the Fossen RexROV model
  and τ_F becomes a ±1.6 kN relay switching every 1–2 control steps near τ = 0 (the pose
  converges, the command chatters). Smooth memberships make τ_F continuous (chattering gone;
  slower convergence, cm-level residual). σ_d > 0 bounds d̂ ≲ 1/σ_d: it must stay below
  1/(dead-zone width) (≈ 0.0025) or it removes the compensation.

  Why d̂ overestimates (σ_d = 0). Write d̂± = m̂ ± ĥ. Eq. 32 gives dm̂/dt = γ_d z/2 and
  dĥ/dt = γ_d z(X₊ − X₋)/2. While sign τ = sign e (τ ≈ λKe, û_r and u_s small), z·sign(e) =
  λ|e| + d|e|/dt, so d̂₊ − d̂₋ = γ_d(λ∫|e|dt + |e|): the estimated total width integrates every
  tracking error (transient, B − W, restoring moments, Δf) and never decreases, ≈ γ_d λ·IAE at the
  end (MuJoCo paper case, surge: 150·0.7·30 m·s = 3150 vs 3190 N measured). m̂ = γ_d(e + λ∫e)/2
  is the loop's only integral action and carries the steady loads. The crisp compensator is
  therefore an integrator plus a relay of amplitude ĥ: its sliding mode on τ = 0 gives both the
  3e-5 m accuracy and the ±1.2 kN chatter. On the paper case (MuJoCo, 100 s) the variants
  measure: d_max = 500 (projecting d̂± one by one also caps m̂): 0.4–1.9 m / 0.6–2° errors;
  width_max (bounds ĥ only, m̂ free): position loops oscillate, no settling within 100 s; σ_d
  (0.001 to 0.0025): cm to m errors; adapting only outside a band in |τ| (5 or 50 N) or |z|
  (0.01 or 0.05): no effect, since the wind-up happens at large |τ| and |z|, so these are not
  options.
  The smooth memberships are a boundary layer: within |τ| ≲ tau_width the compensated map
  τ → τ + τ_F has slope S ≈ 1 + (d̂₊ − d̂₋)/(2·tau_width), an in-band gain S on the feedback,
  which needs feedback = "kz" (with λKe alone there is no damping and the loop diverges). The
  residual error is about tau_width/(λK), and the loop chatters once S·K·h/M (M the DOF's mass
  or inertia, unknown to the controller) approaches the discrete limit: positions held S ≈ 3700
  (and chattered at 11000), attitudes (K per degree) only ≈ 70–200. Hence tau_width may be given
  per channel. Since d̂₊ − d̂₋ grows without end, S does too: d_max bounds it
  (S ≤ d_max/tau_width) and bounds the thrust. d_max must exceed the width plus the steady load
  m̂ carries, and gamma_b takes that load off the attitudes.
* offset estimate (gamma_b > 0, a departure from the paper): τ = λKe + û_r + u_s + b̂ with
  b̂̇ = γ_b z per DOF of the law (explicit Euler, no leakage). It is an integral action kept
  separate from the widths. In roll and pitch it carries the restoring moment at 5° (≈ 480 N·m,
  which never crosses zero), so those DOFs run outside the band with S = 1. Position loops cannot
  take it: with λK = 140–210 N/m on 2600–5500 kg, and damping only from K ė (feedback = "kz")
  plus hydrodynamics, Routh allows γ_b ≲ 20–50. γ_b = 20 on every DOF left 1–2 mm position
  errors and a heave oscillation. γ_b = 150 on every DOF (with d_max = 500) left 0.7–1.6 m errors
  and saturated the thrusters. So the recommended variant (paper_case_projected) uses γ_b = 150
  on the attitudes only. In yaw the load (Δf) crosses zero: when it does, b̂ hands its share over
  to the band, which costs a ≈ 0.25° bump for a few seconds. Yaw without b̂ needs
  tau_width ≲ 5 for 0.05°, which is too close to the chatter limit once d̂ has grown.
* robust term (eqs. 34–35): u_s = z|z|Δ̂/(z² + δ), Δ̂̇ = γ_Δ|z|, δ̇ = −γ_Δ|z|Δ̂/(z² + δ), with δ
  projected onto [delta_min, ∞) after every Euler step (explicit Euler alone can cross zero, and
  δ ≤ 0 makes u_s singular). robust_abs = "tanh" replaces |z| = z·sign(z) by z·tanh(z/eps_tanh)
  everywhere in eqs. 34–35 (the paper's remark against chattering). robust_variant = "leakage"
  uses Δ̂̇ = γ_Δ(|z| − σ_Δ Δ̂) (a documented departure: in the paper Δ̂ only grows, so under sensor
  noise it grows forever; with leakage Δ̂ stays near mean|z|/σ_Δ).
* final law (eq. 36): τ̄ = λKe + û_r + u_s + τ_F. feedback = "kz" uses K·z = K(ė + λe) instead of
  λKe (the explicit K ė part of the ideal law, eq. 9, which eq. 36 leaves to the NN; without it
  all damping comes from the vehicle's hydrodynamics). With use_nn, use_compensator and
  use_robust all False the law is exactly λKe.
* frame = "body" (the paper): the per-DOF command is the body-frame τ. frame = "earth": the
  per-DOF law (feedback + NN + robust) is an η-space force τ_η and τ_body = J(η)ᵀ τ_η
  (power-conjugate to η̇ = Jν); the compensator stays at the plant input (body DOF command or
  thrusts, where the dead-zone acts) and adapts with z_body = J(η)⁻¹ z (J⁻¹ = diag(Rᵀ, T⁻¹)), the
  velocity-like error that the body forces see.

Units. angle_unit = "deg" (default): the attitude components (3–5) of e, ė, y, y_ref, hence z
and the NN inputs, are in degrees inside the law, so K = 300 means 300 N·m per degree (DESIGN §5:
the case study is in engineering units; in radians the attitude loop is 57× weaker and the
vehicle tumbles). Commands are always SI (N, N·m; thrusts in N). "rad" keeps radians.

Integration. The paper gives continuous-time laws; their discretisation over the control period
h is ours, and it must not add instabilities the continuous law does not have. Each law with a
leakage, Ė = g(drive − λE) (E, Eᴿ: g = γ, λ = σ|z|; d̂±: γ_d, σ_d|z|; Δ̂ (leakage variant):
γ_Δ, σ_Δ), is advanced with its inputs held over the period (zero-order hold, the values of step
k). leakage_update selects how:

* "exact" (default): the exact solution of the held linear ODE,
  E ← E·e^(−x) + h·g·drive·(1 − e^(−x))/x with x = h·g·λ (→ Euler as x → 0). Unconditionally
  stable, first-order accurate like Euler, and never overshoots the equilibrium drive/λ.
* "implicit": E ← (E + h·g·drive)/(1 + x). Also unconditionally stable, first order.
* "euler": E ← E + h·g·(drive − λE), the naive explicit step. It is an artefact, kept for
  comparison only: it is unstable once x = hγσ|z| > 2 (|z| > 16 m/s or deg/s at h = 1 ms with the
  paper's γ, σ), which the continuous law never is; on main it diverged to NaN on 3 of 4 plants
  nobody tuned it on, and on the paper case itself with use_robust = false (23 s) or h = 10 ms.

δ of eq. 35, δ̇ = −γ_Δ a Δ̂/(z² + δ) (a = |z| or z·tanh(z/ε)), with z and Δ̂ held: d(z² + δ)²/dt =
−2γ_Δ a Δ̂, so "exact" sets (z² + δ)² ← (z² + δ)² − 2hγ_Δ a Δ̂ (the square root of a clipped
difference); "euler" and "implicit" take the explicit step. Both are projected onto [delta_min, ∞).
b̂ (b̂̇ = γ_b z, no leakage) and Δ̂ of the paper's variant (Δ̂̇ = γ_Δ|z|) are exact by Euler. The
recurrent memory α(k) is a discrete map (eq. 17) and needs no integration. The command of step k
uses the state before the update, and internals() exports those values.

Values the paper does not give (every one is a Params field):

=================  ==========  ================================================================
field              default     reason
=================  ==========  ================================================================
angle_unit         "deg"       the case study's engineering units (see Units)
recurrence         "self"      eq. 17's sum is ambiguous; a self-loop per rule is the usual
                               DRFNN (Zhang, the paper's ref. [15]); "global" is the literal sum
mu                 1.0         sigmoid slope, not given; with ρ ∈ [0, 1], f = 0: α ∈ [0.38, 0.62]
centre_span        10.0        centres c_l = linspace(−10, 10, m) on both inputs (the diagonal
                               y = y_ref, where a tracking loop lives): ±10 m and ±10° at
                               input_scale = 1, the case study's 0 → 5 with margin
widths             spacing     b = 2·centre_span/(m − 1) ≈ 2.22 on both inputs: neighbours
                               overlap at exp(−1/4) ≈ 0.78 per input
input_scale        1.0         maps each DOF's operating range onto the grid (per DOF or scalar)
output_scale       1.0         the paper (no output gain)
W0, WR0            0.0         no prior knowledge; û_r(0) = 0
alpha0             0.5         the sigmoid midpoint (α for ρ = 0.5 and no feedback): a neutral
                               memory; makes ∂y/∂W^R non-zero from the first step
gamma_d            150.0       DESIGN §5: γ_d ≈ 100–200 converged on RexROV dynamics (degrees),
                               500 diverged
sigma_d            0.0         DESIGN §5: σ_d = 0 worked; leakage biases d̂ below the width
d_plus0, d_minus0  0.0         nothing known about the dead-zone
delta_min          1e-6        projection floor of δ (> 0 keeps u_s finite)
eps_tanh           0.01        tanh width (m/s, deg/s): |z| ≫ 0.01 behaves like sign
sigma_Delta        0.01        leakage variant only: Δ̂ relaxes with time constant
                               1/(γ_Δ σ_Δ) = 1000 s
feedback           "paper"     eq. 36 as written
frame              "body"      the paper; "earth" keeps working at large yaw
compensator_at     "dof"       the paper's case study
thruster_error     "pinv"      s = TAM⁺ z_body (see the compensator above; "transpose" = TAMᵀ)
membership         "crisp"     eq. 28 as written; "smooth" removes the relay chattering
tau_width          50.0        "smooth" only: N (N·m), ≈ 1/8 of the case study's dead-zone width;
                               a number or one per channel (paper_case_projected: 0.3 N for
                               positions, 10 N·m for attitudes, see the boundary layer above)
d_max              0.0         off (eq. 32 as written). > 0: d̂₊ ∈ [0, d_max], d̂₋ ∈ [−d_max, 0]
                               after every step (projection with a known bound; per channel, a
                               0 among positive bounds turns that channel off). Applied after
                               width_max. paper_case_projected: 1000 N = 2.5× the widths, leaving
                               room for B − W (263 N) and Δf in heave
adapt_band         0.0         off (eq. 32 as written). > 0: d̂± adapt only while |s| exceeds it
                               (dead-zone modification); the robust preset sets it from the
                               sensor noise in z, see robust_preset
width_max          0.0         off. > 0: d̂₊ − d̂₋ projected onto [0, width_max] keeping
                               (d̂₊ + d̂₋)/2 (the integral part); measured, not recommended
gamma_b            0.0         off (the paper has no offset term); a number or one per DOF, N per
                               (unit of z)·s. paper_case_projected: [0, 0, 0, 150, 150, 150]
b_limit            0.0         off: b̂ unbounded. > 0: |b̂_i| ≤ b_limit_i (projection); the robust
                               preset bounds it by the DOF's capacity
leakage_update     "exact"     the paper is silent; "exact" is stable for any h (see Integration)
delta_floor        0.0         off (eq. 35 as written). > 0: δ_i ≥ delta_floor_i, the robust
                               term's boundary layer (robust_preset sizes it from b_max and the
                               declared noise)
Delta_max          None        off (Δ̂ unbounded, eq. 35). Δ̂_i ∈ [0, Delta_max_i] (projection;
                               0 on a DOF: no robust term there)
rate_filter        0.0         off (eq. 7 as written). > 0: z = ė_f + λe, ė_f a first-order
                               low-pass of ė (T_f s, exact ZOH); robust: from the declared noise,
                               within the rate loop's lag budget (``rate_filter_time``)
freeze_on_sat.     False       off (the paper). True: while the command saturates the allocation
                               (TAM⁺τ outside a thruster's limits) no adaptive law is driven:
                               W, Wᴿ, Δ̂ only leak, d̂±, b̂, δ are held; internal "frozen"
=================  ==========  ================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np
from numba import njit
from uvdp_mj.controllers.common import (
    HW_LIMIT,
    actuated_mask,
    angle_factors,
    context_lag,
    derivative_filter_time,
    dof_error,
    error_signals,
    filter_gain,
    filtered_rate,
    rate_bound,
    tuned_rule,
    vehicle_scales,
)
from uvdp_mj.controllers.common import per_dof as _per_dof

from uvdp_mj.control.controller import (
    Controller,
    ControllerContext,
    FastKernel,
    Observation,
    Preset,
    Search,
)

KIND = 1

_CHOICES = {
    "angle_unit": ("deg", "rad"),
    "recurrence": ("self", "global"),
    "robust_abs": ("abs", "tanh"),
    "robust_variant": ("paper", "leakage"),
    "feedback": ("paper", "kz"),
    "frame": ("body", "earth"),
    "compensator_at": ("dof", "thruster", "auto"),
    "leakage_update": ("exact", "implicit", "euler"),
    "thruster_error": ("pinv", "transpose"),
    "membership": ("crisp", "smooth"),
}


@dataclass(frozen=True)
class DRFNNParams:
    """Parameters of the DRFNN controller; defaults are the paper's case study (§5) where given.

    Units: "controller units" are m, m/s for positions and deg, deg/s (angle_unit = "deg") for
    attitudes; commands are SI.
    """

    # -- final law (eq. 36) and error (eq. 7) --
    #: λ of z = ė + λe (eq. 7) and of λKe (eq. 36), 1/s (paper §5)
    lam: float = 0.7
    #: K_i (eq. 36): N per m (positions), N·m per deg (attitudes, angle_unit = "deg") (paper §5)
    K: tuple[float, ...] = (300.0, 200.0, 200.0, 300.0, 200.0, 200.0)
    #: "paper": λKe (eq. 36) | "kz": K·z (adds the K ė of eq. 9)
    feedback: str = "paper"
    #: "body": the paper (eq. 5) | "earth": per-DOF law in η-space, τ_body = J(η)ᵀ τ_η
    frame: str = "body"
    #: "deg" | "rad": unit of the attitude components of e, ė, y, y_ref inside the law
    angle_unit: str = "deg"
    use_nn: bool = True  #: DRFNN term û_r (eqs. 14–17, 25)
    use_compensator: bool = True  #: dead-zone compensator τ_F (eqs. 28–29, 32)
    use_robust: bool = True  #: robust term u_s (eqs. 34–35)
    # -- DRFNN (eqs. 14–17) and adaptation (eq. 25) --
    n_rules: int = 10  #: rule nodes m (paper §5)
    mu: float = 1.0  #: sigmoid slope μ of eq. 17 (not given)
    #: "self": f_l = w^R_l α_l(k−1) | "global": f_l = Σ_j w^R_j α_j(k−1) (eq. 17 literally)
    recurrence: str = "self"
    #: default centres linspace(−span, span, m) on both inputs, in scaled input units
    centre_span: float = 10.0
    centres: tuple[tuple[float, float], ...] | None = None  #: explicit (m × 2) centres c_lj
    widths: tuple[tuple[float, float], ...] | None = None  #: explicit (m × 2) widths b_lj > 0
    #: x^N = [y_i, y_ref_i]·input_scale_i (per DOF or scalar), 1/(controller unit)
    input_scale: float | tuple[float, ...] = 1.0
    #: û_r = output_scale_i·y_DRFNN (per DOF or scalar), N or N·m (1 = the paper)
    output_scale: float | tuple[float, ...] = 1.0
    gamma: float = 20.0  #: γ of eq. 25 (paper §5)
    sigma: float = 6.2  #: σ of eq. 25 (paper §5)
    W0: float = 0.0  #: initial output weights W_l
    WR0: float = 0.0  #: initial recurrent weights w^R_l
    alpha0: float = 0.5  #: initial rule memory α_l(−1)
    # -- dead-zone compensator (eqs. 28–29, 32) --
    #: "dof": on each DOF command τ_i (the paper) | "thruster": on each allocated thrust |
    #: "auto": where the plant's dead-zone is (plant.deadzone.level; "dof" when there is none)
    compensator_at: str = "dof"
    #: "thruster" only: the thruster-space error s = TAM⁺ z_body ("pinv") or TAMᵀ z_body
    thruster_error: str = "pinv"
    #: X(τ) of eq. 28: "crisp" (the paper) | "smooth": X₊ = (1 + tanh(τ/tau_width))/2
    membership: str = "crisp"
    #: width of the "smooth" memberships, N (N·m): a number, or one per compensator channel (6 per
    #: DOF for "dof", n_thrusters for "thruster")
    tau_width: float | tuple[float, ...] = 50.0
    #: time constant of a first-order low-pass on the memberships' argument τ (X(τ_f) instead of
    #: X(τ); the compensated command stays τ + τ_F), s; 0 = off (the paper). Keeps sensor noise
    #: in τ from flipping a narrow boundary layer (a relay driven by noise)
    membership_filter: float = 0.0
    gamma_d: float = 150.0  #: γ_d of eq. 32, N per (controller unit of z)·s
    sigma_d: float = 0.0  #: σ_d of eq. 32 (leakage), 1/(controller unit of z)
    #: initial d̂₊, N (N·m): a number, or one per compensator channel (a known dead-band)
    d_plus0: float | tuple[float, ...] = 0.0
    #: initial d̂₋, N (N·m): a number, or one per compensator channel
    d_minus0: float | tuple[float, ...] = 0.0
    #: projection bound: d̂₊ ∈ [0, d_max], d̂₋ ∈ [−d_max, 0] after every step, N (N·m); 0 = off (a
    #: channel given 0 among positive bounds: no compensation there);
    #: a number or one per compensator channel (like tau_width)
    d_max: float | tuple[float, ...] = 0.0
    #: dead-zone on the compensator's adaptation (Ioannou & Sun 1996, §8.5.4): d̂± adapt only while
    #: |s| > adapt_band, controller units of z (m/s, deg/s); a number or one per compensator
    #: channel; 0 = off (eq. 32 as written). Stops sensor noise winding the widths up.
    adapt_band: float | tuple[float, ...] = 0.0
    #: projection of the estimated total width: d̂₊ − d̂₋ ∈ [0, width_max] with the common mode
    #: (d̂₊ + d̂₋)/2 kept, N (N·m); 0 = off
    width_max: float = 0.0
    #: γ_b of the offset estimate b̂ (b̂̇ = γ_b z, added to τ), N per (unit of z)·s; 0 = off
    gamma_b: float | tuple[float, ...] = 0.0
    #: projection of the offset estimate: |b̂_i| ≤ b_limit_i after every step, N (N·m); a number
    #: or one per DOF; 0 = off (no bound)
    b_limit: float | tuple[float, ...] = 0.0
    # -- robust term (eqs. 34–35) --
    gamma_Delta: float = 0.1  #: γ_Δ of eq. 35 (paper §5)
    Delta0: float = 0.0  #: Δ̂(0), N (N·m) (paper §5)
    delta0: float = 0.5  #: δ(0) (paper §5), (controller unit of z)²
    delta_min: float = 1e-6  #: projection floor of δ (> 0)
    #: boundary layer of the robust term: δ_i projected onto [max(delta_min, delta_floor_i), ∞)
    #: (and δ(0) raised to it), (controller unit of z)²; a number or one per DOF; 0 = off (eq. 35
    #: as written). Reason: eq. 35 drives δ → 0, so u_s → Δ̂·sign(z), a relay of amplitude Δ̂; with
    #: δ ≥ δ_f its largest slope ∂u_s/∂z = (9/8)·Δ̂/√(3δ) (at |z| = √(δ/3)) stays bounded
    delta_floor: float | tuple[float, ...] = 0.0
    #: projection bound of the robust gain: Δ̂_i ∈ [0, Delta_max_i] after every step, N (N·m); a
    #: number or one per DOF (0 on a DOF: no robust term there); None = off (eq. 35 as written,
    #: Δ̂ unbounded). Reason: |u_s| ≤ Δ̂, and a term the thrusters cannot deliver only relays
    Delta_max: float | tuple[float, ...] | None = None
    #: saturation-aware adaptation: while the command saturates the allocation (the minimum-norm
    #: thrusts TAM⁺τ outside a thruster's limits, exactly the allocation's own test; with
    #: command = "thrusts" a thrust outside its limits) no adaptive law is driven: W, Wᴿ and Δ̂
    #: keep only their leakage, d̂±, b̂ and δ are held (conditional integration; Åström &
    #: Hägglund 2006, §3.5). False = the paper (every law always driven)
    freeze_on_saturation: bool = False
    robust_abs: str = "abs"  #: "abs": |z| | "tanh": z·tanh(z/eps_tanh) (the paper's remark)
    eps_tanh: float = 0.01  #: tanh width, controller units of z
    robust_variant: str = "paper"  #: "paper": Δ̂̇ = γ_Δ|z| | "leakage": γ_Δ(|z| − σ_Δ Δ̂)
    sigma_Delta: float = 0.01  #: σ_Δ of the leakage variant, (controller unit of z) per N
    #: time constant T_f of a first-order low-pass on the error rate ė inside z = ė_f + λe
    #: (every use of z: K·z, the NN, the robust term, the adaptation), s; a number or one per DOF;
    #: 0 = off (eq. 7 as written). Reason: on an estimate ė carries its noise and fix jumps, which
    #: K·z passes to the thrusters; the robust preset sets it from the declared noise
    #: (``common.derivative_filter_time``)
    rate_filter: float | tuple[float, ...] = 0.0
    # -- numerics --
    #: "exact" | "implicit" | "euler": discretisation of the leakage laws (module docstring)
    leakage_update: str = "exact"

    def __post_init__(self) -> None:
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}: must be one of {allowed}, got {getattr(self, name)!r}")
        object.__setattr__(self, "K", _per_dof("K", self.K))
        for name in ("input_scale", "output_scale"):
            v = getattr(self, name)
            if not np.isscalar(v):
                object.__setattr__(self, name, _per_dof(name, v))
        if not np.isscalar(self.gamma_b):
            object.__setattr__(self, "gamma_b", _per_dof("gamma_b", self.gamma_b))
        if not np.all(np.asarray(self.gamma_b) >= 0):
            raise ValueError(f"gamma_b: must be >= 0, got {self.gamma_b!r}")
        if not np.isscalar(self.b_limit):
            object.__setattr__(self, "b_limit", _per_dof("b_limit", self.b_limit))
        if not np.isscalar(self.rate_filter):
            object.__setattr__(self, "rate_filter", _per_dof("rate_filter", self.rate_filter))
        if not np.all(np.asarray(self.rate_filter) >= 0):
            raise ValueError(f"rate_filter: must be >= 0, got {self.rate_filter!r}")
        if not np.all(np.asarray(self.b_limit) >= 0):
            raise ValueError(f"b_limit: must be >= 0, got {self.b_limit!r}")
        tw = np.atleast_1d(np.asarray(self.tau_width, dtype=float))
        if tw.ndim != 1 or tw.size == 0 or not np.all(np.isfinite(tw)) or not np.all(tw > 0):
            raise ValueError(
                f"tau_width: must be > 0 (a number or a sequence), got {self.tau_width!r}"
            )
        if not np.isscalar(self.tau_width):
            object.__setattr__(self, "tau_width", tuple(float(v) for v in tw))
        if int(self.n_rules) != self.n_rules or self.n_rules < 1:
            raise ValueError(f"n_rules: must be a positive integer, got {self.n_rules!r}")
        for name in ("centres", "widths"):
            v = getattr(self, name)
            if v is not None:
                arr = np.asarray(v, dtype=float)
                if arr.shape != (self.n_rules, 2) or not np.all(np.isfinite(arr)):
                    raise ValueError(f"{name}: expected {self.n_rules}×2 finite numbers")
                if name == "widths" and np.any(arr <= 0):
                    raise ValueError("widths: must be > 0")
                object.__setattr__(self, name, tuple(tuple(float(c) for c in r) for r in arr))
        positive = ("lam", "mu", "gamma", "sigma", "gamma_Delta", "delta0", "delta_min")
        positive += ("eps_tanh", "centre_span")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        dm = np.atleast_1d(np.asarray(self.d_max, dtype=float))
        if dm.ndim != 1 or dm.size == 0 or not np.all(np.isfinite(dm)) or not np.all(dm >= 0):
            raise ValueError(f"d_max: must be >= 0 (a number or a sequence), got {self.d_max!r}")
        if not np.isscalar(self.d_max):
            object.__setattr__(self, "d_max", tuple(float(v) for v in dm))
        ab = np.atleast_1d(np.asarray(self.adapt_band, dtype=float))
        if ab.ndim != 1 or ab.size == 0 or not np.all(np.isfinite(ab)) or not np.all(ab >= 0):
            raise ValueError(
                f"adapt_band: must be >= 0 (a number or a sequence), got {self.adapt_band!r}"
            )
        if not np.isscalar(self.adapt_band):
            object.__setattr__(self, "adapt_band", tuple(float(v) for v in ab))
        for name in (
            "sigma_d",
            "sigma_Delta",
            "Delta0",
            "width_max",
            "membership_filter",
            "gamma_d",
        ):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        for name in ("d_plus0", "d_minus0"):
            v = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)):
                raise ValueError(f"{name}: expected a number or a sequence of finite numbers")
            if not np.isscalar(getattr(self, name)):
                object.__setattr__(self, name, tuple(float(x) for x in v))
        dp0 = np.atleast_1d(np.asarray(self.d_plus0, float))
        dm0 = np.atleast_1d(np.asarray(self.d_minus0, float))
        if self.width_max > 0 and not (
            np.all(dp0.max() - dm0.min() <= self.width_max) and np.all(dp0.min() >= dm0.max())
        ):
            raise ValueError("d_plus0 - d_minus0: must lie in [0, width_max]")
        dmin = float(dm.min())
        if dmin > 0 and not (
            np.all((0 <= dp0) & (dp0 <= dmin)) and np.all((-dmin <= dm0) & (dm0 <= 0))
        ):
            raise ValueError("d_plus0, d_minus0: must lie in [0, d_max] and [-d_max, 0]")
        if self.delta0 < self.delta_min:
            raise ValueError("delta0: must be >= delta_min")
        for name in ("delta_floor", "Delta_max"):
            v = getattr(self, name)
            if v is None:
                continue
            arr = np.atleast_1d(np.asarray(v, dtype=float))
            if arr.ndim != 1 or arr.size not in (1, 6) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: expected a number or 6 finite numbers, got {v!r}")
            if not np.all(arr >= 0):
                raise ValueError(f"{name}: must be >= 0, got {v!r}")
            if not np.isscalar(v):
                object.__setattr__(self, name, _per_dof(name, v))
        if self.n_rules == 1 and self.centres is None:
            raise ValueError("n_rules: 1 rule needs explicit centres and widths")

    def rule_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres c (m×2) and widths b (m×2) of the Gaussian memberships (defaults: docstring)."""
        m = self.n_rules
        if self.centres is None:
            c = np.linspace(-self.centre_span, self.centre_span, m)
            centres = np.stack([c, c], axis=1)
        else:
            centres = np.asarray(self.centres, dtype=float)
        if self.widths is None:
            spacing = 2.0 * self.centre_span / (m - 1) if m > 1 else self.centre_span
            widths = np.full((m, 2), spacing)
        else:
            widths = np.asarray(self.widths, dtype=float)
        return centres, widths


# ================================================================================================
# The network, layer by layer (numpy; leading axis = DOF). Readable reference for the kernel.
# ================================================================================================


def memberships(x: np.ndarray, centres: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Fuzzy layer × product rule layer (eq. 17, first line): ρ_l = Π_j exp(−((x_j − c_lj)/b_lj)²).

    x: (..., 2) inputs; centres, widths: (m, 2). Returns ρ: (..., m). Computed as exp(−Σ_j …).
    """
    d = (x[..., None, :] - centres) / widths
    return np.exp(-np.sum(d * d, axis=-1))


def rule_activations(
    rho: np.ndarray, WR: np.ndarray, alpha_prev: np.ndarray, mu: float, recurrence: str
) -> np.ndarray:
    """Recurrent rule nodes (eq. 17): α_l(k) = 1/(1 + exp(−μ(f_l + ρ_l(k) − 0.5))).

    f_l = w^R_l α_l(k−1) ("self") or Σ_j w^R_j α_j(k−1) ("global").
    """
    if recurrence == "self":
        f = WR * alpha_prev
    else:
        f = np.sum(WR * alpha_prev, axis=-1, keepdims=True)
    return 1.0 / (1.0 + np.exp(-mu * (f + rho - 0.5)))


def normalise(alpha: np.ndarray) -> np.ndarray:
    """Normalisation layer (eq. 16): ᾱ_l = α_l / Σ_j α_j (α > 0 always: a sigmoid)."""
    return alpha / np.sum(alpha, axis=-1, keepdims=True)


def drfnn_forward(
    x: np.ndarray,
    W: np.ndarray,
    WR: np.ndarray,
    alpha_prev: np.ndarray,
    centres: np.ndarray,
    widths: np.ndarray,
    mu: float,
    recurrence: str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step of the DRFNN (eqs. 14–17): returns (y_DRFNN, α(k), ᾱ(k), ρ(k))."""
    rho = memberships(x, centres, widths)
    alpha = rule_activations(rho, WR, alpha_prev, mu, recurrence)
    alpha_bar = normalise(alpha)
    y = np.sum(W * alpha_bar, axis=-1)  # eq. 15
    return y, alpha, alpha_bar, rho


def drfnn_gradient(
    W: np.ndarray, alpha_prev: np.ndarray, alpha: np.ndarray, mu: float, recurrence: str
) -> tuple[np.ndarray, np.ndarray]:
    """∂y_DRFNN/∂W and ∂y_DRFNN/∂W^R of the one-step map, α(k−1) held fixed (depth-1 truncation)."""
    S = np.sum(alpha, axis=-1, keepdims=True)
    alpha_bar = alpha / S
    y = np.sum(W * alpha_bar, axis=-1, keepdims=True)
    dy_dalpha = (W - y) / S  # through the normalisation
    g = dy_dalpha * (mu * alpha * (1.0 - alpha))  # through the sigmoid: ∂y/∂(f_l)
    dy_dW = alpha_bar
    if recurrence == "self":
        dy_dWR = g * alpha_prev
    else:
        dy_dWR = np.sum(g, axis=-1, keepdims=True) * alpha_prev
    return dy_dW, dy_dWR


def compensator_rule(
    tau: np.ndarray, d_plus: np.ndarray, d_minus: np.ndarray, width: float | np.ndarray = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fuzzy rules (eqs. 28–29): τ_F = d̂₊X₊(τ) + d̂₋X₋(τ), X₋ = 1 − X₊.

    width = 0: the paper's crisp memberships, X₊ = 1 for τ ≥ 0 (τ = 0 belongs to X₊), else 0.
    width > 0 (a number or one per channel): smooth memberships X₊ = (1 + tanh(τ/width))/2.
    """
    if np.all(np.asarray(width) > 0.0):
        X_plus = 0.5 * (1.0 + np.tanh(tau / width))
    else:
        X_plus = (tau >= 0.0).astype(float)
    X_minus = 1.0 - X_plus
    return d_plus * X_plus + d_minus * X_minus, X_plus, X_minus


#: leakage_update → the kernel's mode code
UPDATE_CODES = {"euler": 0, "implicit": 1, "exact": 2}


def leak_update(E, drive, hg, leak_rate, mode: str):
    """One control period of Ė = g(drive − λE), λ = leak_rate ≥ 0, hg = h·g (see Integration)."""
    E, drive, x = np.asarray(E, float), np.asarray(drive, float), hg * np.asarray(leak_rate, float)
    if mode == "exact":
        small = x <= 1e-12
        phi = np.where(small, 1.0, -np.expm1(-x) / np.where(small, 1.0, x))
        return E * np.exp(-x) + hg * drive * phi
    if mode == "implicit":
        return (E + hg * drive) / (1.0 + x)
    return E + hg * (drive - np.asarray(leak_rate, float) * E)


def delta_update(delta, z, a, Delta_hat, h_gain, delta_min: float, mode: str):
    """One control period of eq. 35's δ̇ = −γ_Δ a Δ̂/(z² + δ), h_gain = h·γ_Δ (see Integration)."""
    if mode == "exact":
        q2 = (delta + z * z) ** 2 - 2.0 * h_gain * (a * Delta_hat)
        new = np.sqrt(np.maximum(q2, 0.0)) - z * z
    else:
        new = delta - h_gain * a * (Delta_hat / (z * z + delta))
    return np.maximum(new, delta_min)


def t_inverse(phi: float, theta: float) -> np.ndarray:
    """T(Θ)⁻¹: Euler-angle rates → body angular velocity (Fossen 2021 eq. 2.42)."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, -sth], [0.0, cphi, cth * sphi], [0.0, -sphi, cth * cphi]])


def earth_to_body_rate(J: np.ndarray, eta: np.ndarray, v: np.ndarray) -> np.ndarray:
    """J(η)⁻¹ v = [Rᵀ v₁, T⁻¹ v₂] for an η̇-like vector v (R = J[:3, :3])."""
    return np.concatenate([J[:3, :3].T @ v[:3], t_inverse(eta[3], eta[4]) @ v[3:]])


# ================================================================================================
# Presets ([controller] preset = "NAME"; uvdp_mj.control.controller.Preset)
# ================================================================================================


def paper_preset(context: ControllerContext) -> dict:
    """§5 of the paper as specified: what ``scenarios/paper_case.toml`` writes out.

    Not scaled with the vehicle, by design: these numbers *are* the specification (K in N/m and
    N·m/deg, read on the RexROV). The paper's open choices are the DRFNNParams defaults;
    compensator_at = "auto" puts the compensator where the plant's dead-zone is.
    """
    return {
        "lam": 0.7,
        "K": (300.0, 200.0, 200.0, 300.0, 200.0, 200.0),
        "feedback": "paper",
        "frame": "body",
        "n_rules": 10,
        "gamma": 20.0,
        "sigma": 6.2,
        "membership": "crisp",
        "gamma_Delta": 0.1,
        "Delta0": 0.0,
        "delta0": 0.5,
        "compensator_at": "auto",
    }


#: the robust preset's rule constants (see robust_preset)
ROBUST = {
    "k_pos": 1.0,  # 1/s: K_i = k·m_i on x, y, z (rate bandwidth of the K·ė part)
    "k_att": 10.0,  # 1/s: K_i = k·m_i on φ, θ, ψ (N·m·s/rad, then per degree)
    "d_frac": 0.2,  # d_max = 0.2 × capacity of each DOF
    "filter_s": 0.03,  # membership_filter with noisy sensors, s (measured: see robust_preset)
    "chatter": 0.1,  # boundary-layer limit c: in-band rate gain S·K/m ≤ c/(h + τ_rotor)
    "gd_frac": 0.03,  # γ_d = 0.03 × the smallest translational capacity, N per (unit z)·s …
    "gd_frac_dof": 0.15,  # … 0.15 × it where the plant's dead-zone is on each DOF command …
    "gd_step": 3e-4,  # … at most gd_step/h × it: h·γ_d ≤ 3e-4 s × capacity per control period
    "gb_ratio": 0.75,  # γ_b = 0.75·K on the attitudes (offset estimate b̂)
    "gb_pos": 0.2,  # γ_b = 0.2·m_i on the positions (b̂: the integral of a PID, T_i ≈ 5 s)
    "gb_pos_band": 0.6,  # … 0.6·m_i (T_i ≈ 1.7 s) with a declared dead-band on each thruster
    "s_frac": 0.1,  # Δ_max = 0.1 × capacity: the robust term's bound |u_s| ≤ Δ̂ ≤ Δ_max
    "n_sigma": 3.0,  # boundary layers (√δ, tau_width) ≥ 3σ of the declared noise in z
    "gamma_Delta": 0.1,  # γ_Δ of eq. 35 (the paper's)
    "leak_T": 1000.0,  # Δ̂'s leakage time constant 1/(γ_Δσ_Δ) without a declared time scale, s
    "noise_leak": 0.1,  # with declared noise: Δ̂'s noise-driven level ≤ 0.1 × Δ_max (T_leak bound)
}


def _dead_bands(vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Each thruster's declared dead-band (deadzone_lower, deadzone_upper), N (0 when absent)."""
    lower = np.array([float(getattr(th, "deadzone_lower", 0.0)) for th in vehicle.thrusters])
    upper = np.array([float(getattr(th, "deadzone_upper", 0.0)) for th in vehicle.thrusters])
    return lower, upper


def thruster_dead_band(context: ControllerContext) -> bool:
    """Whether the plant's dead-zone is on each thruster (``context.deadzone_level ==
    "thruster"``) and the nominal thrusters declare a dead-band (deadzone_upper > deadzone_lower
    on one at least): the case ``deadband`` inverts and ``robust`` integrates faster for."""
    if context.deadzone_level != "thruster":
        return False
    lower, upper = _dead_bands(context.vehicle)
    return bool(np.any(upper - lower > 0))


def rate_filter_time(context: ControllerContext, rate_bandwidth) -> np.ndarray:
    """The robust rule's derivative filter, per DOF (s): the pole 4·b_i above the DOF's rate
    bandwidth b_i (``common.derivative_filter_time``, only with declared noise), within the lag
    budget of the rate loop:

        T_f,i = min(1/(4 b_i), max(0, 1/b_i − (h/HW_LIMIT + τ)))

    τ the thrusters' lag (``context_lag``), h the control period. Reason: ``rate_bound`` keeps
    b·(h/HW_LIMIT + τ) ≤ 1, the sampled loop's margin and the rotor pair's damping ζ ≥ ½ with
    the lags the loop has; a first-order filter is one more lag T_f in the same rate loop, so it
    gets only what that sum leaves, b·(h/HW_LIMIT + τ + T_f) ≤ 1. A DOF whose b sits at the bound
    gets no filter. Measured (harbour case: standard BlueROV2, T200 lag 76 ms, 10 ms control,
    EKF): roll and yaw at b_max with T_f = 1/(4b) = 29 ms held a 3 Hz limit cycle (truth yaw
    ±1.4°, thrust TV 56× the truth run's; T_f = 10 ms: 2.2×, 20 ms: the cycle again); with the
    budget (0 there, 0.25 s on the positions) 0.8–0.9×. A DOF with b = 0 gets 0."""
    b = np.asarray(rate_bandwidth, float)
    T4 = derivative_filter_time(context, b)
    lag = float(context.control_period) / HW_LIMIT + context_lag(context)
    with np.errstate(divide="ignore"):
        budget = np.where(b > 0, 1.0 / np.where(b > 0, b, 1.0) - lag, 0.0)
    budget = np.where(budget > 1e-12 * lag, budget, 0.0)  # at the bound: none (not round-off)
    return np.where(b > 0, np.minimum(T4, budget), 0.0)


def robust_preset(context: ControllerContext) -> dict:
    """The project's recommendation for plants nobody tuned it on (README "Presets").

    Structure (each a DRFNNParams option): K·z feedback (the K·ė of eq. 9), the per-DOF law in the
    earth frame (any heading), smooth memberships with d̂± projected on ±d_max, a low-passed
    membership argument, an offset estimate b̂ on every actuated DOF projected on the capacity,
    the leakage variant of Δ̂, and the exact discretisation. Gains with units follow the vehicle
    (``uvdp_mj.controllers.common.vehicle_scales``: m_i = diag(M_RB + M_A), the per-DOF capacity
    c_i of the allocation), with the constants ``ROBUST``:

    * b_max,i = ``uvdp_mj.controllers.common.rate_bound``: the sampled loop's bound
      b ≤ 1/(h/0.25 + τ) with τ the thrusters' lag (``context_lag``: [plant.thrusters] lag, else
      the rotor dynamics), and the noise bound 0.05·c_i/(m_i·σ_ν,i) when noise is declared
      (``ControllerContext.noise()``: [plant.sensors] or the observer's estimate std);
    * K_i = k·m_i (k = 1 1/s on positions, 10 1/s on attitudes; N·s/m, N·m·s/deg), at most
      b_max·m_i;
    * d_max = 0.2·c_i (N, N·m);
    * tau_width = d_max·K_i/(m_i·b_w) with b_w = c/(h + τ_rotor), c = 0.1: the boundary layer's
      in-band gain S ≈ d_max/w makes the in-band rate bandwidth S·K/m = b_w, held a factor
      ≥ 2.5 inside b_max (measured: b_w·h = 0.1 is the chatter limit on RexROV, module
      docstring); ∝ the control period h plus the rotor lag τ_rotor
      (``uvdp_mj.controllers.common.rotor_time_constant``; 0 for linear thrusters): on the
      BlueROV2's T200 (≈ 76 ms) the 1 ms rule let the widths relay and saturate the thrusters;
    * compensator_at = "thruster" given by hand: one channel per thruster, d_max = 0.2·u_j (the
      thrust limit) and tau_width = d_max·k_pos·(h + τ_rotor)/c (``DRFNNController.resolve``);
    * γ_d = 0.03·min(c_x, c_y, c_z), bounded per control period γ_d ≤ (3e-4 s/h)·min c
      (0.015·c at 20 ms). Each d̂± is an integral of z on its side of the dead-zone, so γ_d sets
      how fast the compensator learns the side a load has just crossed to; with 0.03 it takes
      ≈ 27 s to learn the paper case's +400 N after Δf changes sign at 63 s (y 10 cm and ψ 0.6°
      off, 1 % band at 73–81 s), and on the BlueROV2 Heavy with the T200 dead-band on each
      thruster (0.2 m/s current, 45° turn + 1 m) it rests 25 mm off after 60 s. 0.15·c was
      measured (round 4): paper case 1 % band [12.1, 8.1, 16.6, 6.2, 15.4, 68.5] s, the Heavy
      0.36 mm / 0.0005° — but at 1 ms it broke three promises held on the BlueROV2 Heavy (the
      survey ends 0.105° off in roll against 0.01°, station keeping in waves 9× the yaw IAE, the
      vehicle family's 45° heading step above 10× pid's thrust TV) and at 10 ms it made the
      harbour case's compensator a limit cycle (truth: chatter index 63.7, thrust TV 1428 N/s
      against 10.1 and 10.7 N/s with 0.03·c). It is not the default; give it as
      ``controller.params.gamma_d`` where a thruster dead-band matters more than waves.
      Where the plant's dead-zone is on each DOF command (``context.deadzone_level == "dof"``:
      the paper's case, the compensator's own structure) γ_d = 0.15·c, with the same per-period
      bound (0.03·c at 10 ms): the three broken cases have no dead-zone left to the controller
      (level "none": the loop inverts the T200's band), and on level "dof" it held every
      robustness scenario of the RexROV (final errors 0.1–9 mm, thrust TV +3–15 %; the survey's
      −31 %), the paper case's 1 % band [73.5, 81.1, 12.0, 66.1, 15.3, 72.0] s →
      [12.1, 8.0, 16.6, 6.1, 15.4, 68.5] s, and the BlueROV2s with the band on each DOF
      (−3.0/+3.9 N, 60 s): the standard one in its beam current 3.5 mm / 0.565° → 1.7 mm /
      0.0006°, the Heavy after the turn 0.21 → 0.003 mm;
      γ_b = 0.75·K_i on φ, θ, ψ and 0.2·m_i on x, y, z — with
      K·z the position loop is the PID K ė + (λK + γ_b) e + λγ_b ∫e, whose third-order
      characteristic polynomial m s³ + K s² + (λK + γ_b) s + λγ_b is Hurwitz for every γ_b once
      K > λm (Routh: K(λK + γ_b) > mλγ_b), here K = m > 0.7 m; |b̂_i| ≤ c_i (b_limit): the
      integral carries any constant load the thrusters can hold (a heavy payload, B − W, a
      current's drag) and winds up no further; zero on DOFs the thrusters do not act on;
      γ_b = 0.6·m_i on x, y, z (T_i ≈ 1.7 s) where the dead-zone is on the thrusters and they
      declare a dead-band (``thruster_dead_band``: context.deadzone_level == "thruster", the
      T200's −3.02/+3.86 N). Diagnosis (BlueROV2 Heavy, 0.2 m/s current, 45° turn + 1 m, 1 ms):
      at the equilibrium two of the eight thrusters need ≈ 0 N, one sits inside its band (command
      2.2–3.0 N, force 0) and one at its edge; the loop hunts — b̂ and d̂ carry the commands
      across the 6.9 N band with no force change, then overshoot — a decaying oscillation of
      period ≈ 50 s (x: −206 mm at 33 s, +41 mm at 54 s, 25 mm at 60 s), neither b̂ still
      converging from the start nor a sustained stick-slip cycle. A DOF-space compensator cannot
      invert it (each thruster's band side differs from the DOF command's sign); a faster
      integral crosses the band with a smaller excursion: 0.4/0.6/1.0 m_i left 12.8/4.4/1.2 mm
      at 60 s (1 ms; 10 ms: 27.4 → 4.3 mm, 20 ms: 23.2 → 0.9 mm), 1.0 m_i made the standard
      BlueROV2 chatter in its beam current (thrust TV 5236 N against 38 N). γ_d × 5 instead
      (0.15·c) left 0.36 mm but 6.7× the thrust TV (485 against 72 N); only at this level, so the
      cases without a thruster dead-band (waves, the survey, the harbour) are unchanged;
    * membership_filter = 0.03 s when noise is declared (sensors or estimate), else 0: with sensor
      noise (5 mm, 1 cm/s) K·z puts noise into τ, ≈ 3× the positions' boundary layer,
      and the in-band gain S turned it into a relay (thrust TV 40× the uncompensated run);
      filtered (T = 0.01 / 0.03 / 0.1 s): 7.8× / 3.7× / 1.9×, error 6.2 / 5.8 / 5.4 mm instead of
      14 mm (measured with the earlier k_pos = 0.1). Not without noise: with a 0.05 s thruster lag
      the filter's lag in the boundary layer makes it a limit cycle;
    * the robust term (issue 29: on the standard BlueROV2 in a Gauss–Markov current at 10 ms the
      old rule's Δ̂ grew to 19 N·m in roll and 82 N·m in yaw, 2–3× the DOFs' capacity 8.9 and
      27 N·m, and eq. 35 drove δ to delta_min, so u_s ≈ Δ̂·sign(z) relayed between the thrust
      limits: 32 % of the time at a limit, yaw 19° off on the truth, 53 % and 2.7 m on the EKF;
      with u_s off the same run held 0.047 m): Delta_max = 0.1·c_i (|u_s| ≤ Δ̂ ≤ Delta_max: a
      projection onto what the thrusters deliver, 0 on a passive DOF: whatever u_s does, it
      cannot take the thrusters from limit to limit); delta_floor = (3σ_z)², σ_z = √(σ_ν² +
      (λσ_η)²) the declared noise in z (controller units): the layer √δ stays above the noise.
      A floor sized from the sampled-loop bound instead (u_s's largest slope (9/8)Δ̂/√(3δ) ≤
      0.25·b_max·m, with K ≤ 0.75·b_max·m) was measured and dropped: it removed the small relay
      that damps the standard BlueROV2's attitude (thrust TV 51.6 → 97.6 N in the vehicle
      family's beam current, 1 ms) and the harbour case held as well without it (0.047 m truth,
      0.069–0.098 m EKF at 10 and 20 ms, no saturation);
      σ_Δ = 1/(γ_Δ·T_leak): Δ̂'s leakage time constant T_leak is the disturbance's time scale
      (``ControllerContext.disturbance_time_scale``: the Gauss–Markov correlation time, the
      waves' peak period) within [1/λ, 1000 s], 1000 s (the earlier σ_Δ = 0.01) without one —
      Δ̂ then follows the disturbance's level over its own time scale instead of integrating |z|
      for ever; with declared noise (an estimate, noisy sensors) T_leak is also at most
      0.1·Δ_max,i/(γ_Δ·√(2/π)·σ_z,i) over the actuated DOFs (not below 1/λ): Δ̂ integrates |z|,
      and noise alone holds it at γ_Δ·T_leak·E|z|, which this keeps ≤ 10 % of Δ_max. Measured on
      the grid's constant-current EKF cells (no disturbance time scale, T_leak was 1000 s): Δ̂
      sat at Δ_max in roll and yaw, δ at its floor, and u_s relayed (standard BlueROV2, 10 ms:
      thrust TV 6.4e4 N, chatter 46; truth 204 N); with T_leak = 5–17 s 0.8–0.9e3 N, chatter
      15–19; the RexROV's bound lies above 1000 s (unchanged), the harbour's at its 5 s
      correlation time (unchanged); freeze_on_saturation stays False (an option): freezing every law while the
      allocation saturates was measured and left off — it changed nothing where nothing
      saturates (the harbour case, the grid's cells), cost the paper case 3–6 s of settling in
      the positions (IAE x 30.0 → 39.5 m·s), and with a heavy payload (RexROV + 5.2 kN,
      tests/test_vehicle_family.py) it held b̂ below the load while K·e saturated the
      allocation: 1.49 m deep for good (conditional integration without a direction test
      deadlocks when the integral is what would take the loop out of saturation);
    * tau_width at least 3·K_i·σ_z (the noise the feedback puts into τ stays inside the layer);
    * rate_filter = ``rate_filter_time`` of the rate bandwidth k_i = K_i/m_i: with declared
      noise (sensors, an estimate) ė is low-passed with its pole 4·k_i (issue 29 item 3), but
      never with more lag than the rate loop's budget leaves, T_f ≤ 1/k_i − (h/0.25 + τ); 0 on
      the truth. On the harbour case's EKF the unbudgeted pole (T_f = 29 ms on roll and yaw,
      whose k sits at b_max) made the attitude loop a 3 Hz limit cycle (truth yaw ±1.4°, thrust
      TV 56× the truth's); within the budget: 0.9× (``rate_filter_time``);
    * d_max = 0 on a passive DOF: that compensator channel is off;
    * the per-thruster dead-band inverse is the preset ``deadband`` (``deadband_preset``);
    * compensator_at = "dof" at either dead-zone level: with a dead-zone on each thruster the
      thruster-space compensator ended 0.46 m off (the thrusts sit far from their dead-zone under
      the loads, so each d̂ acts as a pure integrator), the DOF-space one 4.6 mm
      (``scenarios/robustness/deadzone_thruster.toml``).
    """
    v = context.vehicle
    mass, capacity, _ = vehicle_scales(v)
    h = float(context.control_period)
    lag = context_lag(context)
    R = ROBUST
    lam = 0.7
    deg = math.pi / 180.0
    per = np.r_[np.ones(3), np.full(3, deg)]
    act = actuated_mask(v)
    b_max = rate_bound(context, mass, capacity)
    k = np.r_[np.full(3, R["k_pos"]), np.full(3, R["k_att"])]
    k = np.minimum(k, b_max)
    K_si = k * mass  # N·s/m, N·m·s/rad
    K = K_si * per  # controller units (deg)
    d_max = R["d_frac"] * capacity
    b_w = R["chatter"] / (h + lag)
    width = d_max * K_si / (mass * b_w)
    # declared noise in z = ė + λe (controller units): σ_z = √(σ_ν² + (λσ_η)²)
    pos_n, att_n, vel_n = context.noise()
    s_eta = np.r_[np.full(3, pos_n), np.full(3, att_n)]  # m, deg
    s_z = np.sqrt(vel_n**2 + (lam * s_eta) ** 2)
    width = np.maximum(width, R["n_sigma"] * K * s_z)
    gb_pos = R["gb_pos_band"] if thruster_dead_band(context) else R["gb_pos"]
    gd_frac = R["gd_frac_dof"] if context.deadzone_level == "dof" else R["gd_frac"]
    gamma_b = np.r_[gb_pos * mass[:3], R["gb_ratio"] * K[3:]]
    # robust term: |u_s| ≤ Δ̂ ≤ Δ_max; its boundary layer √δ ≥ n_σ σ_z
    Delta_max = R["s_frac"] * capacity
    root = R["n_sigma"] * s_z
    T_d = float(getattr(context, "disturbance_time_scale", 0.0))
    T_leak = min(max(T_d, 1.0 / lam), R["leak_T"]) if T_d > 0 else R["leak_T"]
    # declared noise: Δ̂'s noise-driven level γ_Δ·T_leak·E|z| (E|z| = √(2/π)·σ_z) ≤ noise_leak·Δ_max
    with np.errstate(divide="ignore", invalid="ignore"):
        T_noise = R["noise_leak"] * Delta_max / (R["gamma_Delta"] * math.sqrt(2 / math.pi) * s_z)
    T_noise = T_noise[act & (s_z > 0) & (Delta_max > 0)]
    if T_noise.size:
        T_leak = min(T_leak, max(float(T_noise.min()), 1.0 / lam))

    def t(a):
        return tuple(float(x) for x in a)

    return {
        "lam": lam,
        "K": t(np.where(act, K, 0.0)),
        "feedback": "kz",
        "frame": "earth",
        "membership": "smooth",
        "tau_width": t(width),
        "d_max": t(np.where(act, d_max, 0.0)),
        "gamma_d": float(min(gd_frac, R["gd_step"] / h) * capacity[:3][act[:3]].min()),
        "sigma_d": 0.0,
        "gamma_b": t(np.where(act, gamma_b, 0.0)),
        "b_limit": t(np.where(act, capacity, 0.0)),
        "robust_variant": "leakage",
        "gamma_Delta": R["gamma_Delta"],
        "sigma_Delta": 1.0 / (R["gamma_Delta"] * T_leak),
        "Delta_max": t(np.where(act, Delta_max, 0.0)),
        "delta_floor": t(np.where(act, root**2, 0.0)),
        "freeze_on_saturation": False,
        "leakage_update": "exact",
        "compensator_at": "dof",
        "membership_filter": R["filter_s"] if any(n > 0 for n in context.noise()) else 0.0,
        "rate_filter": t(rate_filter_time(context, np.where(act, k, 0.0))),
    }


def deadband_preset(context: ControllerContext) -> dict:
    """``robust`` with each thruster's specified dead-band inverted after the allocation (issue 29
    item 2), for a plant whose dead-zone is on the thrusters (``context.deadzone_level ==
    "thruster"``) and whose nominal thrusters declare a dead-band (deadzone_lower/upper: the T200
    curve's −3.02/+3.86 N, the RexROV model's −60/+80 N); otherwise exactly ``robust``.

    compensator_at = "thruster", d̂±(0) = the dead-band per thruster, γ_d = 0 (a known inverse, not
    adapted: adapted at the thrusters each d̂ integrates the loads, 0.46 m off in an earlier round),
    d_max = 0, smooth memberships of width w_j = max((D₊ − D₋)_j·k_pos/b_max, 3·‖TAM⁺_j·Kσ_z‖)
    (the in-band slope S ≈ (D₊ − D₋)/(2w) times the position rate gain stays ≤ b_max/2, and the
    layer above the noise the feedback puts into each thrust); the loads are b̂'s. Measured on both
    levels (60 s, 1 ms): BlueROV2 Heavy, T200 dead-band, 0.2 m/s current: 0.13 mm (thrust TV
    15.1 N) against 3.6/4.2 mm (28.4 N) with robust's DOF-space compensator; with a 30° turn
    0.06 mm (pid default 3.6 mm). Not the default of ``robust``: the controller then commands the
    thrusts itself and bypasses the loop's re-allocation after a thruster failure —
    ``scenarios/robustness/combined_survey_fault.toml`` (a failure, noise, mismatch) ends 30 mm
    off with it against 10.9 mm with robust's DOF-space compensator.
    use_robust = False: no robust term u_s. Reason: after the vehicle family's 45° heading step
    the preset relayed (thrust TV 5.5e4 N on the Heavy, 8.3e4 N on the standard BlueROV2) — not
    its narrow layer (widths of 1.5 / 3 / 6 N relayed as much) but u_s in roll: without declared
    noise δ's floor is 0, eq. 35 drives δ to delta_min and u_s = Δ̂·sign(z) switched ±Δ_max
    (3.5 N·m) every few steps, the vertical thrusters between ±11 and ±14 N. Without it (the
    loads are b̂'s, the band the known inverse's): 56.5 / 22.3 N, the errors unchanged
    (≤ 0.1 mm / 0.000°).
    """
    values = robust_preset(context)
    v = context.vehicle
    if not thruster_dead_band(context):
        return values
    lower, upper = _dead_bands(v)
    mass, capacity, _ = vehicle_scales(v)
    b_max = rate_bound(context, mass, capacity)
    act = actuated_mask(v)
    K = np.asarray(values["K"], float)
    k_pos = K[0] / mass[0]
    pos_n, att_n, vel_n = context.noise()
    s_eta = np.r_[np.full(3, pos_n), np.full(3, att_n)]
    s_z = np.sqrt(vel_n**2 + (values["lam"] * s_eta) ** 2)
    pinv = np.linalg.pinv(np.asarray(v.tam, float) * act[:, None].astype(float))
    w = (upper - lower) * k_pos / b_max[0]
    w = np.maximum(np.maximum(w, ROBUST["n_sigma"] * np.sqrt((pinv**2) @ (K * s_z) ** 2)), 1e-9)

    def t(a):
        return tuple(float(x) for x in a)

    return {
        **values,
        "compensator_at": "thruster",
        "d_plus0": t(upper),
        "d_minus0": t(lower),
        "gamma_d": 0.0,
        "tau_width": t(w),
        "d_max": 0.0,
        "use_robust": False,
    }


#: ``make retune`` (``uvdp tune scenarios/suite --controller drfnn --preset robust --trials 40 --seed 0``):
#: the best multipliers of the robust rule of this round (objective 1.26 → 0.746 on the train split)
TUNED = {
    "K_pos": 1.38125,
    "K_att": 4.1762,
    "lam": 2.6629,
    "gamma_d": 0.12664,
    "tau_width": 5.10002,
    "gamma_b_att": 4.60109,
}


tuned_preset = tuned_rule(lambda: DRFNNController, robust_preset, TUNED, "1.26 → 0.746")


# ================================================================================================
# The controller
# ================================================================================================


@dataclass
class DRFNNState:
    """Explicit adaptive state. Compensator arrays have one entry per DOF ("dof") or thruster."""

    W: np.ndarray  #: (6, m) output weights
    WR: np.ndarray  #: (6, m) recurrent weights
    alpha: np.ndarray  #: (6, m) α(k−1)
    d_plus: np.ndarray  #: (nc,) d̂₊
    d_minus: np.ndarray  #: (nc,) d̂₋
    Delta_hat: np.ndarray  #: (6,) Δ̂
    delta: np.ndarray  #: (6,) δ
    b_hat: np.ndarray  #: (6,) offset estimate b̂ (gamma_b > 0), law frame
    v_filt: np.ndarray  #: (nc,) low-passed membership argument τ_f (membership_filter > 0)
    #: (7,) low-passed error rate ė_f per DOF (rate_filter > 0), then 1 once started
    e_dot_f: np.ndarray

    def flat(self) -> np.ndarray:
        return np.concatenate([getattr(self, f.name).ravel() for f in fields(self)])

    def load(self, flat: np.ndarray) -> None:
        i = 0
        for f in fields(self):
            a = getattr(self, f.name)
            a[...] = np.asarray(flat[i : i + a.size]).reshape(a.shape)
            i += a.size


# flat params layout (header; then K, input_scale, output_scale, centres, 1/widths, S, TAM⁺,
# tau_width per compensator channel, γ_b per DOF, d_max and adapt_band per compensator channel)
P_M, P_NC, P_NT, P_H, P_LAM, P_MU, P_GAMMA, P_SIGMA = 0, 1, 2, 3, 4, 5, 6, 7
P_GAMMA_D, P_SIGMA_D, P_GAMMA_DELTA, P_SIGMA_DELTA, P_DELTA_MIN, P_EPS = 8, 9, 10, 11, 12, 13
P_USE_NN, P_USE_COMP, P_USE_ROBUST, P_RECUR, P_ABS, P_VARIANT = 14, 15, 16, 17, 18, 19
P_FEEDBACK, P_FRAME, P_COMP_AT, P_ANGLE, P_UPDATE, P_SMOOTH = 20, 21, 22, 23, 24, 25
P_D_MAX, P_WIDTH_MAX, P_OFFSET, P_VFILT, P_FREEZE = 26, 27, 28, 29, 30
P_HEADER = 31


class DRFNNController(Controller):
    """The paper's controller (eq. 36); see the module docstring for every equation and choice."""

    name: ClassVar[str] = "drfnn"
    Params: ClassVar[type] = DRFNNParams

    presets: ClassVar[dict[str, Preset]] = {
        "paper": Preset(
            "§5 of the paper as specified (K, λ, γ, σ, γ_Δ, δ(0) literal)", paper_preset
        ),
        "robust": Preset(
            "recommended for plants nobody tuned it on; gains from the vehicle", robust_preset
        ),
        "tuned": Preset("robust × multipliers tuned on the suite's train split", tuned_preset),
        "deadband": Preset(
            "robust with each thruster's specified dead-band inverted after the allocation",
            deadband_preset,
        ),
    }
    #: ``uvdp tune``: multipliers of the preset's values (uvdp_mj.control.controller.Search)
    search_space: ClassVar[dict[str, Search]] = {
        "K_pos": Search("K", 0.2, 5.0, index=(0, 1, 2)),
        "K_att": Search("K", 0.2, 5.0, index=(3, 4, 5)),
        "lam": Search("lam", 0.3, 3.0),
        "gamma_d": Search("gamma_d", 0.1, 10.0),
        "tau_width": Search("tau_width", 0.3, 10.0),
        "gamma_b_att": Search("gamma_b", 0.2, 5.0, index=(3, 4, 5)),
    }

    @classmethod
    def resolve(cls, preset, params, context: ControllerContext, scale=None):
        values = super().resolve(preset, params, context, scale)
        # the robust preset's channels are per DOF; a compensator put on the thrusters by hand
        # gets the per-thruster rule (robust_preset's docstring) unless its widths are given too
        if (
            preset == "robust"
            and params.get("compensator_at") == "thruster"
            and not {"tau_width", "d_max"} & set(params)
        ):
            _, _, thrust = vehicle_scales(context.vehicle)
            R = ROBUST
            d_max = R["d_frac"] * np.asarray(thrust, float)
            h_eff = float(context.control_period) + context_lag(context)
            width = d_max * R["k_pos"] * h_eff / R["chatter"]
            values["d_max"] = tuple(float(v) for v in d_max)
            values["tau_width"] = tuple(float(v) for v in width)
        return values

    @classmethod
    def resolve_auto(cls, values, context: ControllerContext):
        if values.get("compensator_at", DRFNNParams.compensator_at) == "auto":
            level = "thruster" if context.deadzone_level == "thruster" else "dof"
            values = {**values, "compensator_at": level}
        return values

    def __init__(self, params: DRFNNParams | None = None, **overrides) -> None:
        super().__init__(params, **overrides)
        self.command = "thrusts" if self.params.compensator_at == "thruster" else "wrench"
        self.state: DRFNNState | None = None
        self._last: dict[str, np.ndarray] = {}

    # -- protocol ---------------------------------------------------------------------------------
    def reset(self, vehicle, rng: np.random.Generator, control_period: float) -> None:
        p = self.params
        if p.compensator_at == "auto":
            raise ValueError(
                "compensator_at: 'auto' follows plant.deadzone.level and is resolved when a "
                "scenario is built; give 'dof' or 'thruster' to a controller made by hand"
            )
        self.h = float(control_period)
        self.tam = np.asarray(vehicle.tam, dtype=float)
        self.n_thrusters = int(vehicle.n_thrusters)
        if self.tam.shape != (6, self.n_thrusters):
            raise ValueError(f"vehicle.tam: expected 6×{self.n_thrusters}, got {self.tam.shape}")
        # TAM⁺ of the actuated rows (all six on a fully actuated vehicle), as the loop allocates
        act = actuated_mask(vehicle).astype(float)
        self.tam_pinv = np.linalg.pinv(self.tam * act[:, None])
        # thruster-space error map (n×6): s = S z_body
        self.s_map = self.tam_pinv if p.thruster_error == "pinv" else self.tam.T.copy()
        self.unit = angle_factors(p.angle_unit)
        self.K = np.asarray(p.K)
        self.input_scale = np.broadcast_to(np.asarray(p.input_scale, float), (6,)).copy()
        self.output_scale = np.broadcast_to(np.asarray(p.output_scale, float), (6,)).copy()
        self.gamma_b = np.broadcast_to(np.asarray(p.gamma_b, float), (6,)).copy()
        self.use_offset = bool(np.any(self.gamma_b > 0.0))
        bl = np.broadcast_to(np.asarray(p.b_limit, float), (6,))
        self.b_limit = np.where(bl > 0.0, bl, np.inf)
        # exact zero-order-hold discretisation of the membership low-pass: 1 − e^(−h/T)
        T_f = p.membership_filter
        self.filter_gain = -math.expm1(-self.h / T_f) if T_f > 0.0 else 1.0
        rf = np.broadcast_to(np.asarray(p.rate_filter, float), (6,))
        self.rate_gain = filter_gain(rf, self.h)
        self.centres, self.widths = p.rule_grid()
        self.nc = self.n_thrusters if p.compensator_at == "thruster" else 6
        for name in ("d_plus0", "d_minus0"):
            if np.atleast_1d(np.asarray(getattr(p, name))).size not in (1, self.nc):
                raise ValueError(f"{name}: expected a number or {self.nc} numbers")
        tw = np.atleast_1d(np.asarray(p.tau_width, dtype=float))
        if tw.size not in (1, self.nc):
            raise ValueError(
                f"tau_width: expected a number or {self.nc} numbers, got {p.tau_width!r}"
            )
        self.tau_width = np.broadcast_to(tw, (self.nc,)).copy()
        dmx = np.atleast_1d(np.asarray(p.d_max, dtype=float))
        if dmx.size not in (1, self.nc):
            raise ValueError(f"d_max: expected a number or {self.nc} numbers, got {p.d_max!r}")
        self.d_max = np.broadcast_to(dmx, (self.nc,)).copy()
        ab = np.atleast_1d(np.asarray(p.adapt_band, dtype=float))
        if ab.size not in (1, self.nc):
            raise ValueError(
                f"adapt_band: expected a number or {self.nc} numbers, got {p.adapt_band!r}"
            )
        self.adapt_band = np.broadcast_to(ab, (self.nc,)).copy()
        self.delta_lo = np.maximum(p.delta_min, np.broadcast_to(np.asarray(p.delta_floor), (6,)))
        dmax = np.inf if p.Delta_max is None else np.asarray(p.Delta_max, float)
        self.Delta_max = np.broadcast_to(dmax, (6,)).astype(float)
        self.thrust_lo = np.array([t.min_thrust for t in vehicle.thrusters], float)
        self.thrust_hi = np.array([t.max_thrust for t in vehicle.thrusters], float)
        m, nc = p.n_rules, self.nc
        self.state = DRFNNState(
            W=np.full((6, m), p.W0),
            WR=np.full((6, m), p.WR0),
            alpha=np.full((6, m), p.alpha0),
            d_plus=np.broadcast_to(np.asarray(p.d_plus0, float), (nc,)).copy(),
            d_minus=np.broadcast_to(np.asarray(p.d_minus0, float), (nc,)).copy(),
            Delta_hat=np.minimum(np.full(6, p.Delta0), self.Delta_max),
            delta=np.maximum(np.full(6, p.delta0), self.delta_lo),
            b_hat=np.zeros(6),
            v_filt=np.zeros(nc),
            e_dot_f=np.zeros(7),
        )
        self._last = self._exported(np.zeros(6), np.zeros(6), np.zeros(nc))

    def _abs_z(self, z: np.ndarray) -> np.ndarray:
        """|z| of eqs. 34–35, or its smooth version z·tanh(z/ε)."""
        if self.params.robust_abs == "tanh":
            return z * np.tanh(z / self.params.eps_tanh)
        return np.abs(z)

    def _leak(self, E, drive, gain, leak_rate):
        """One control period of Ė = gain·(drive − leak_rate·E), leak_rate ≥ 0 (see Integration)."""
        return leak_update(E, drive, self.h * gain, leak_rate, self.params.leakage_update)

    def step(self, obs: Observation) -> np.ndarray:
        p, s = self.params, self.state
        # eq. 7 in controller units (deg for attitudes by default)
        e, e_dot, z = error_signals(obs, self.unit, p.lam)
        if np.any(self.rate_gain < 1.0):  # z = ė_f + λe (rate_filter, common.filtered_rate)
            g = self.rate_gain
            ef = s.e_dot_f[:6] if s.e_dot_f[6] != 0.0 else e_dot
            ef = np.where(g >= 1.0, e_dot, ef + g * (e_dot - ef))
            z = np.where(g >= 1.0, z, ef + p.lam * e)
            s.e_dot_f[:6] = ef
        else:
            s.e_dot_f[:6] = e_dot
        s.e_dot_f[6] = 1.0
        abs_z = np.abs(z)

        # feedback part of eq. 36
        tau_fb = p.lam * self.K * e if p.feedback == "paper" else self.K * z

        # DRFNN û_r (eqs. 14–17) and its adaptation (eq. 25)
        u_r = np.zeros(6)
        if p.use_nn:
            x = np.stack([self.unit * obs.eta, self.unit * obs.y_ref], axis=1)
            x = x * self.input_scale[:, None]
            y_nn, alpha, _, _ = drfnn_forward(
                x, s.W, s.WR, s.alpha, self.centres, self.widths, p.mu, p.recurrence
            )
            u_r = self.output_scale * y_nn
            dW, dWR = drfnn_gradient(s.W, s.alpha, alpha, p.mu, p.recurrence)
            zc, az = z[:, None], abs_z[:, None]
            W_new = self._leak(s.W, zc * dW, p.gamma, p.sigma * az)
            WR_new = self._leak(s.WR, zc * dWR, p.gamma, p.sigma * az)
        # robust term u_s (eqs. 34–35)
        u_s = np.zeros(6)
        if p.use_robust:
            a = self._abs_z(z)
            ratio = s.Delta_hat / (z * z + s.delta)
            u_s = z * a * ratio
            leak = p.sigma_Delta if p.robust_variant == "leakage" else 0.0
            Delta_new = self._leak(s.Delta_hat, a, p.gamma_Delta, leak)
            delta_new = delta_update(
                s.delta, z, a, s.Delta_hat, self.h * p.gamma_Delta, self.delta_lo, p.leakage_update
            )
            Delta_new = np.minimum(Delta_new, self.Delta_max)

        # pre-compensation command τ = λKe + û_r + u_s (+ b̂), in the law's frame, then at the plant
        # input
        tau = tau_fb + u_r + u_s
        if self.use_offset:
            tau = tau + s.b_hat
            b_new = np.clip(s.b_hat + self.h * self.gamma_b * z, -self.b_limit, self.b_limit)
        if p.frame == "earth":
            tau_b = obs.J.T @ tau
            z_b = earth_to_body_rate(obs.J, obs.eta, z)
        else:
            tau_b, z_b = tau, z
        if p.compensator_at == "thruster":
            v = self.tam_pinv @ tau_b  # allocated thrusts u = TAM⁺ τ
            s_err = self.s_map @ z_b  # thruster-space error s = TAM⁺ z_body (or TAMᵀ z_body)
        else:
            v, s_err = tau_b, z_b

        # fuzzy dead-zone compensator (eqs. 28–29, 32)
        tau_F = np.zeros(self.nc)
        if p.use_compensator:
            width = self.tau_width if p.membership == "smooth" else 0.0
            vf = v
            if p.membership_filter > 0.0:
                vf = s.v_filt + self.filter_gain * (v - s.v_filt)
            tau_F, X_plus, X_minus = compensator_rule(vf, s.d_plus, s.d_minus, width)
            abs_s = np.abs(s_err)
            # dead-zone modification: no adaptation (drive nor leakage) while |s| ≤ adapt_band
            s_ad = np.where(abs_s > self.adapt_band, s_err, 0.0)
            abs_s = np.abs(s_ad)
            dp_new = self._leak(s.d_plus, s_ad * X_plus, p.gamma_d, p.sigma_d * abs_s)
            dm_new = self._leak(s.d_minus, s_ad * X_minus, p.gamma_d, p.sigma_d * abs_s)
            if p.width_max > 0.0:
                mid = 0.5 * (dp_new + dm_new)
                half = 0.5 * np.minimum(np.maximum(dp_new - dm_new, 0.0), p.width_max)
                dp_new, dm_new = mid + half, mid - half
            if self.d_max.max() > 0.0:  # projection on; a channel with d_max = 0 is off
                dp_new = np.clip(dp_new, 0.0, self.d_max)
                dm_new = np.clip(dm_new, -self.d_max, 0.0)
        cmd = v + tau_F

        # saturation-aware adaptation: the allocation's own test on this command
        frozen = p.freeze_on_saturation and self.saturates(cmd)
        self._last = self._exported(u_r, u_s, tau_F, frozen)
        # export the values this command used, then commit the Euler step (frozen: leakage only)
        if p.use_nn:
            s.alpha[...] = alpha
            if frozen:
                W_new = self._leak(s.W, 0.0, p.gamma, p.sigma * az)
                WR_new = self._leak(s.WR, 0.0, p.gamma, p.sigma * az)
            s.W[...] = W_new
            s.WR[...] = WR_new
        if p.use_robust:
            if frozen:
                Delta_new = np.minimum(
                    self._leak(s.Delta_hat, 0.0, p.gamma_Delta, leak), s.Delta_hat
                )
                delta_new = s.delta
            s.Delta_hat[...] = Delta_new
            s.delta[...] = delta_new
        if p.use_compensator:
            if p.membership_filter > 0.0:
                s.v_filt[...] = vf
            if not frozen:
                s.d_plus[...] = dp_new
                s.d_minus[...] = dm_new
        if self.use_offset and not frozen:
            s.b_hat[...] = b_new
        return cmd

    def saturates(self, cmd: np.ndarray) -> bool:
        """Whether ``cmd`` saturates the allocation: the minimum-norm thrusts TAM⁺τ (the nominal
        vehicle's actuated rows, as ``uvdp_mj.physics.allocation.allocate`` computes them) outside
        a thruster's [min_thrust, max_thrust]; with command = "thrusts" the thrusts themselves."""
        u = cmd if self.params.compensator_at == "thruster" else self.tam_pinv @ cmd
        return bool(np.any(u < self.thrust_lo) or np.any(u > self.thrust_hi))

    def _exported(self, u_r, u_s, tau_F, frozen=False) -> dict[str, np.ndarray]:
        s = self.state
        return {
            "u_r": np.array(u_r, dtype=float),
            "u_s": np.array(u_s, dtype=float),
            "tau_F": np.array(tau_F, dtype=float),
            "d_hat_plus": s.d_plus.copy(),
            "d_hat_minus": s.d_minus.copy(),
            "Delta_hat": s.Delta_hat.copy(),
            "delta": s.delta.copy(),
            "W_norm": np.linalg.norm(s.W, axis=1),
            "WR_norm": np.linalg.norm(s.WR, axis=1),
            "b_hat": s.b_hat.copy(),
            "frozen": np.array([float(frozen)]),
        }

    def internal_sizes(self) -> dict[str, int]:
        if self.state is None and self.params.compensator_at == "thruster":
            raise RuntimeError("internal_sizes: call reset() first (thruster count unknown)")
        nc = 6 if self.state is None else self.nc
        return {
            "u_r": 6,
            "u_s": 6,
            "tau_F": nc,
            "d_hat_plus": nc,
            "d_hat_minus": nc,
            "Delta_hat": 6,
            "delta": 6,
            "W_norm": 6,
            "WR_norm": 6,
            "b_hat": 6,
            "frozen": 1,
        }

    def internals(self) -> dict[str, np.ndarray]:
        """The values used by the last command (before reset: the initial state)."""
        return {k: v.copy() for k, v in self._last.items()}

    # -- compiled loop ----------------------------------------------------------------------------
    def fast_params(self) -> np.ndarray:
        """The flat parameter vector of drfnn_kernel (layout P_*)."""
        p = self.params
        header = np.zeros(P_HEADER)
        header[P_M], header[P_NC], header[P_NT] = p.n_rules, self.nc, self.n_thrusters
        header[P_H], header[P_LAM], header[P_MU] = self.h, p.lam, p.mu
        header[P_GAMMA], header[P_SIGMA] = p.gamma, p.sigma
        header[P_GAMMA_D], header[P_SIGMA_D] = p.gamma_d, p.sigma_d
        header[P_GAMMA_DELTA] = p.gamma_Delta
        header[P_SIGMA_DELTA] = p.sigma_Delta if p.robust_variant == "leakage" else 0.0
        header[P_DELTA_MIN], header[P_EPS] = p.delta_min, p.eps_tanh
        header[P_USE_NN], header[P_USE_COMP] = float(p.use_nn), float(p.use_compensator)
        header[P_USE_ROBUST] = float(p.use_robust)
        header[P_RECUR] = float(p.recurrence == "global")
        header[P_ABS] = float(p.robust_abs == "tanh")
        header[P_VARIANT] = float(p.robust_variant == "leakage")
        header[P_FEEDBACK] = float(p.feedback == "kz")
        header[P_FRAME] = float(p.frame == "earth")
        header[P_COMP_AT] = float(p.compensator_at == "thruster")
        header[P_ANGLE] = self.unit[3]
        header[P_UPDATE] = float(UPDATE_CODES[p.leakage_update])
        header[P_SMOOTH] = float(p.membership == "smooth")
        header[P_D_MAX], header[P_WIDTH_MAX] = float(self.d_max.max()), p.width_max
        header[P_OFFSET] = float(self.use_offset)
        header[P_VFILT] = self.filter_gain if p.membership_filter > 0.0 else 0.0
        header[P_FREEZE] = float(p.freeze_on_saturation)
        return np.concatenate(
            [
                header,
                self.K,
                self.input_scale,
                self.output_scale,
                self.centres.ravel(),
                (1.0 / self.widths).ravel(),
                self.s_map.ravel(),
                self.tam_pinv.ravel(),
                self.tau_width,
                self.gamma_b,
                self.d_max,
                self.adapt_band,
                self.b_limit,
                self.delta_lo,
                np.minimum(self.Delta_max, 1e300),
                self.thrust_lo,
                self.thrust_hi,
                self.rate_gain,
            ]
        )

    def fast_kernel(self) -> FastKernel:
        if self.state is None:
            raise RuntimeError("fast_kernel: call reset() first")
        m = self.params.n_rules
        scratch = np.zeros(24 + m + self.n_thrusters + 12 * m)
        return FastKernel(
            kind=KIND,
            params=self.fast_params(),
            state=np.concatenate([self.state.flat(), scratch]),
            n_cmd=self.nc,
            internal_sizes=self.internal_sizes(),
        )

    def load_fast_state(self, state: np.ndarray) -> None:
        self.state.load(state)


# ================================================================================================
# numba kernel: exactly step(), scalar loops, no allocation
# ================================================================================================


@njit(cache=True, error_model="numpy")
def _leak_step(E, drive, gain, leak_rate, h, mode):
    """leak_update for scalars (mode: UPDATE_CODES)."""
    hg = h * gain
    if mode == 2:  # exact
        x = hg * leak_rate
        if x > 1e-12:
            return E * math.exp(-x) - hg * drive * (math.expm1(-x) / x)
        return E + hg * drive
    if mode == 1:
        return (E + hg * drive) / (1.0 + hg * leak_rate)
    return E + hg * (drive - leak_rate * E)


@njit(cache=True, error_model="numpy")
def _delta_step(delta, z, a, Delta_hat, h_gain, delta_min, mode):
    """delta_update for scalars (mode: UPDATE_CODES)."""
    if mode == 2:
        q = delta + z * z
        q2 = q * q - 2.0 * h_gain * (a * Delta_hat)
        dnew = (math.sqrt(q2) if q2 > 0.0 else 0.0) - z * z
    else:
        dnew = delta - h_gain * a * (Delta_hat / (z * z + delta))
    return dnew if dnew > delta_min else delta_min


@njit(cache=True, error_model="numpy")
def drfnn_kernel(t, obs, J, params, state, cmd, internals):
    """The DRFNN controller step (same as DRFNNController.step) on flat arrays; mutates state."""
    m = int(params[P_M])
    nc = int(params[P_NC])
    nt = int(params[P_NT])
    h = params[P_H]
    lam = params[P_LAM]
    mu = params[P_MU]
    gamma = params[P_GAMMA]
    sigma = params[P_SIGMA]
    gamma_d = params[P_GAMMA_D]
    sigma_d = params[P_SIGMA_D]
    gamma_D = params[P_GAMMA_DELTA]
    sigma_D = params[P_SIGMA_DELTA]
    eps = params[P_EPS]
    use_nn = params[P_USE_NN] != 0.0
    use_comp = params[P_USE_COMP] != 0.0
    use_rob = params[P_USE_ROBUST] != 0.0
    glob = params[P_RECUR] != 0.0
    use_tanh = params[P_ABS] != 0.0
    kz = params[P_FEEDBACK] != 0.0
    earth = params[P_FRAME] != 0.0
    at_thr = params[P_COMP_AT] != 0.0
    ang = params[P_ANGLE]
    update = int(params[P_UPDATE])
    smooth = params[P_SMOOTH] != 0.0
    d_max = params[P_D_MAX]
    use_offset = params[P_OFFSET] != 0.0
    vfilt = params[P_VFILT]
    width_max = params[P_WIDTH_MAX]
    freeze = params[P_FREEZE] != 0.0
    # params offsets
    oK = P_HEADER
    oIS = oK + 6
    oOS = oIS + 6
    oC = oOS + 6
    oIB = oC + 2 * m
    oSMAP = oIB + 2 * m
    oPINV = oSMAP + 6 * nt
    oTW = oPINV + 6 * nt
    oGB = oTW + nc
    oDMX = oGB + 6
    oAB = oDMX + nc
    oBL = oAB + nc
    oDL = oBL + 6  # δ floor per DOF
    oDX = oDL + 6  # Δ_max per DOF
    oLO = oDX + 6  # thrust limits (saturation test)
    oHI = oLO + nt
    oRG = oHI + nt  # rate_filter gains per DOF
    # state offsets (scratch after the adaptive state)
    sW = 0
    sWR = 6 * m
    sA = 12 * m
    sDP = 18 * m
    sDM = sDP + nc
    sDEL = sDM + nc
    sdel = sDEL + 6
    sB = sdel + 6
    sVF = sB + 6
    sEF = sVF + nc  # ė_f (6), started (1)
    sTAU = sEF + 7
    sZ = sTAU + 6
    sTB = sZ + 6
    sZB = sTB + 6
    sAN = sZB + 6
    sOW = sAN + m + nt  # W, Wᴿ before this step's update (freeze_on_saturation), 12m
    # internals offsets
    iUR = 0
    iUS = 6
    iTF = 12
    iDP = 12 + nc
    iDM = 12 + 2 * nc
    iDEL = 12 + 3 * nc
    idel = 18 + 3 * nc
    iWN = 24 + 3 * nc
    iWRN = 30 + 3 * nc
    iB = 36 + 3 * nc
    iFR = 42 + 3 * nc

    for i in range(6):
        f = 1.0 if i < 3 else ang  # controller units of y, y_ref (the NN inputs)
        e, e_dot = dof_error(obs, i, ang)
        gr = params[oRG + i]
        if gr >= 1.0:
            z = e_dot + lam * e
            state[sEF + i] = e_dot
        else:
            z = filtered_rate(e_dot, state[sEF : sEF + 7], i, gr) + lam * e
        az = abs(z)
        state[sZ + i] = z
        Ki = params[oK + i]
        tau = lam * Ki * e if not kz else Ki * z

        # exported norms (values used by this command)
        wn = 0.0
        wrn = 0.0
        for l in range(m):
            wn += state[sW + i * m + l] ** 2
            wrn += state[sWR + i * m + l] ** 2
        internals[iWN + i] = math.sqrt(wn)
        internals[iWRN + i] = math.sqrt(wrn)

        u_r = 0.0
        if use_nn:
            base = i * m
            x1 = f * obs[i] * params[oIS + i]
            x2 = f * obs[18 + i] * params[oIS + i]
            fglob = 0.0
            if glob:
                for l in range(m):
                    fglob += state[sWR + base + l] * state[sA + base + l]
            S = 0.0
            for l in range(m):
                d1 = (x1 - params[oC + 2 * l]) * params[oIB + 2 * l]
                d2 = (x2 - params[oC + 2 * l + 1]) * params[oIB + 2 * l + 1]
                rho = math.exp(-(d1 * d1 + d2 * d2))
                fl = fglob if glob else state[sWR + base + l] * state[sA + base + l]
                al = 1.0 / (1.0 + math.exp(-mu * (fl + rho - 0.5)))
                state[sAN + l] = al
                S += al
            inv_S = 1.0 / S
            y = 0.0
            for l in range(m):
                y += state[sW + base + l] * (state[sAN + l] * inv_S)
            u_r = params[oOS + i] * y
            G = 0.0
            if glob:
                for l in range(m):
                    al = state[sAN + l]
                    G += (state[sW + base + l] - y) * inv_S * (mu * al * (1.0 - al))
            for l in range(m):
                al = state[sAN + l]
                Wl = state[sW + base + l]
                if glob:
                    dWR = G * state[sA + base + l]
                else:
                    dWR = (Wl - y) * inv_S * (mu * al * (1.0 - al)) * state[sA + base + l]
                dW = al * inv_S
                state[sOW + base + l] = Wl
                state[sOW + 6 * m + base + l] = state[sWR + base + l]
                state[sW + base + l] = _leak_step(Wl, z * dW, gamma, sigma * az, h, update)
                WRl = state[sWR + base + l]
                state[sWR + base + l] = _leak_step(WRl, z * dWR, gamma, sigma * az, h, update)
                state[sA + base + l] = al
        internals[iUR + i] = u_r

        u_s = 0.0
        Dh = state[sDEL + i]
        dl = state[sdel + i]
        internals[iDEL + i] = Dh
        internals[idel + i] = dl
        if use_rob:
            a = z * math.tanh(z / eps) if use_tanh else az
            ratio = Dh / (z * z + dl)
            u_s = z * a * ratio
            Dn = _leak_step(Dh, a, gamma_D, sigma_D, h, update)
            state[sDEL + i] = min(Dn, params[oDX + i])
            dlo = params[oDL + i]
            state[sdel + i] = _delta_step(dl, z, a, Dh, h * gamma_D, dlo, update)
        internals[iUS + i] = u_s
        bh = state[sB + i]
        internals[iB + i] = bh
        if use_offset:
            state[sTAU + i] = tau + u_r + u_s + bh
            bn = bh + h * params[oGB + i] * z
            bl = params[oBL + i]
            if bn > bl:
                bn = bl
            elif bn < -bl:
                bn = -bl
            state[sB + i] = bn
        else:
            state[sTAU + i] = tau + u_r + u_s

    state[sEF + 6] = 1.0
    # to the plant input: τ_body = Jᵀ τ_η and z_body = J⁻¹ z (earth) or unchanged (body)
    if earth:
        for j in range(6):
            acc = 0.0
            for i in range(6):
                acc += J[i, j] * state[sTAU + i]
            state[sTB + j] = acc
        for j in range(3):
            acc = 0.0
            for i in range(3):
                acc += J[i, j] * state[sZ + i]
            state[sZB + j] = acc
        cphi = math.cos(obs[3])
        sphi = math.sin(obs[3])
        cth = math.cos(obs[4])
        sth = math.sin(obs[4])
        z3 = state[sZ + 3]
        z4 = state[sZ + 4]
        z5 = state[sZ + 5]
        state[sZB + 3] = z3 - sth * z5
        state[sZB + 4] = cphi * z4 + cth * sphi * z5
        state[sZB + 5] = -sphi * z4 + cth * cphi * z5
    else:
        for j in range(6):
            state[sTB + j] = state[sTAU + j]
            state[sZB + j] = state[sZ + j]

    for j in range(nc):
        if at_thr:
            v = 0.0
            s_err = 0.0
            for i in range(6):
                v += params[oPINV + j * 6 + i] * state[sTB + i]
                s_err += params[oSMAP + j * 6 + i] * state[sZB + i]
        else:
            v = state[sTB + j]
            s_err = state[sZB + j]
        dp = state[sDP + j]
        dm = state[sDM + j]
        internals[iDP + j] = dp
        internals[iDM + j] = dm
        tF = 0.0
        if use_comp:
            vf = v
            if vfilt > 0.0:
                vf = state[sVF + j] + vfilt * (v - state[sVF + j])
                state[sVF + j] = vf
            if smooth:
                xp = 0.5 * (1.0 + math.tanh(vf / params[oTW + j]))
            else:
                xp = 1.0 if vf >= 0.0 else 0.0
            tF = dp * xp + dm * (1.0 - xp)
            if abs(s_err) <= params[oAB + j]:
                s_err = 0.0  # dead-zone modification of the adaptation
            leak = sigma_d * abs(s_err)
            dp = _leak_step(dp, s_err * xp, gamma_d, leak, h, update)
            dm = _leak_step(dm, s_err * (1.0 - xp), gamma_d, leak, h, update)
            if width_max > 0.0:
                mid = 0.5 * (dp + dm)
                half = 0.5 * min(max(dp - dm, 0.0), width_max)
                dp = mid + half
                dm = mid - half
            dmx = params[oDMX + j]
            if d_max > 0.0:  # projection on; a channel with d_max = 0 is off
                dp = min(max(dp, 0.0), dmx)
                dm = min(max(dm, -dmx), 0.0)
            state[sDP + j] = dp
            state[sDM + j] = dm
        internals[iTF + j] = tF
        cmd[j] = v + tF

    # saturation-aware adaptation: the allocation's test on this command; frozen: undo the drive
    # (W, Wᴿ, Δ̂ keep their leakage from the pre-step values; d̂±, b̂, δ are held)
    frozen = False
    if freeze:
        for j in range(nt):
            u = cmd[j]
            if not at_thr:
                u = 0.0
                for i in range(6):
                    u += params[oPINV + j * 6 + i] * cmd[i]
            if u < params[oLO + j] or u > params[oHI + j]:
                frozen = True
    internals[iFR] = 1.0 if frozen else 0.0
    if frozen:
        for i in range(6):
            az = abs(state[sZ + i])
            if use_nn:
                for l in range(m):
                    k = i * m + l
                    state[sW + k] = _leak_step(state[sOW + k], 0.0, gamma, sigma * az, h, update)
                    wr = state[sOW + 6 * m + k]
                    state[sWR + k] = _leak_step(wr, 0.0, gamma, sigma * az, h, update)
            if use_rob:
                Dh = internals[iDEL + i]
                state[sDEL + i] = min(_leak_step(Dh, 0.0, gamma_D, sigma_D, h, update), Dh)
                state[sdel + i] = internals[idel + i]
            if use_offset:
                state[sB + i] = internals[iB + i]
        if use_comp:
            for j in range(nc):
                state[sDP + j] = internals[iDP + j]
                state[sDM + j] = internals[iDM + j]
