"""Compiled kernels of the navigation observers (numba, flat arrays): the ESKF and the passive
observer. The maths and the sources are in ``uvdp_mj.navigation.observers``' docstring; this module
holds only ``@njit`` code and its layout constants, so the Python glue in ``observers`` can change
without recompiling (numba caches per source file) and the closed loop can import the kernels alone.
"""

import math

import numpy as np
from numba import njit

# the sensor kinds' codes (kinds.py is their one definition) and the rows' allocator
from uvdp_mj.navigation.kinds import (  # noqa: F401 (re-exported)
    K_AHRS,
    K_DEPTH,
    K_DVL,
    K_GPS,
    K_IMU,
    K_USBL,
    KIND_CODE,
)
from uvdp_mj.navigation.layout import Columns
from uvdp_mj.physics.kinematics import euler_from_rotation, rotation_from_quat, rzyx, skew, tzyx

NX, NE, MV = 17, 16, 8
# sensor table columns (one row per sensor, ``observers.sensor_table``)
S = Columns("EKF sensor row")
S_KIND, S_POS, S_RM, S_N0, S_N1, S_N2, S_BEAM, S_GATE, S_TX = S.take(
    "kind pos:3 rm:9 n0 n1 n2 beam gate tx:3"
)
S_SIZE = S.size
# EKF parameters (``observers.ekf_params``)
P = Columns("EKF parameters")
P_G, P_SF, P_SG, P_SBA, P_TA, P_SBG, P_TG, P_SBPSI, P_TPSI, P_RMI, P_DELAY = P.take(
    "g sf sg sba:3 ta sbg:3 tg sbpsi tpsi rmi:9 delay"
)
P_SIZE = P.size
# integer state
II = Columns("EKF integer state")
I_NSNAP, I_NLOG, I_NFUSED, I_NREJ, I_NOLD, I_NREPLAY, I_NB, I_NL = II.take(
    "nsnap nlog nfused nrej nold nreplay nb nl"
)
I_ISIZE = II.size
# EKF diagnostics, one row per sensor (``diag``, ns × DG_SIZE): the last fuse's NIS, −, whether it
# was accepted, the count of rejections (replays included); then the latest *new* measurement of
# the sensor as ``ekf_measure`` processed it (its first fuse at its time of validity, not a replay):
# its code (1 fused, 0 rejected by the χ² gate, −1 nothing to fuse, −2 older than the buffer), its
# dimension m, its NIS, its innovation y = z − h(x̂⁻) (MV, the sensor's units; NaN beyond m) and the
# innovation's 1σ √diag S (MV)
DG = Columns("EKF diagnostics row")
DG_NIS, _DG_SPARE, DG_ACC, DG_NREJ, DG_CODE, DG_DIM, DG_INIS, DG_Y, DG_SY = DG.take(
    f"nis spare acc nrej code dim inis y:{MV} sy:{MV}"
)
DG_SIZE = DG.size


# ==================================================================================================
# small numba helpers
# ==================================================================================================
_skew = skew  # S(a) b = a × b (uvdp_mj.physics.kinematics, Fossen 2021 eq. 2.10)


@njit(cache=True)
def _qmul(a, b):
    q = np.empty(4)
    q[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    q[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    q[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    q[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    return q


@njit(cache=True)
def _qexp(th):
    """Quaternion of the rotation vector th (Solà 2017 eq. 101)."""
    n = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    q = np.empty(4)
    if n < 1e-12:
        q[0] = 1.0
        q[1] = 0.5 * th[0]
        q[2] = 0.5 * th[1]
        q[3] = 0.5 * th[2]
    else:
        s = math.sin(0.5 * n) / n
        q[0] = math.cos(0.5 * n)
        q[1] = s * th[0]
        q[2] = s * th[1]
        q[3] = s * th[2]
    n2 = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q / n2


@njit(cache=True)
def _rexp(th):
    """Rotation matrix Exp(th) (Rodrigues)."""
    n = math.sqrt(th[0] * th[0] + th[1] * th[1] + th[2] * th[2])
    K = _skew(th)
    if n < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(n) / n * K + (1.0 - math.cos(n)) / (n * n) * (K @ K)


@njit(cache=True)
def _wrap(a):
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


@njit(cache=True)
def _bias_q(sig, tau, dt):
    if math.isinf(tau):
        return sig * sig * dt, 1.0
    e = math.exp(-dt / tau)
    return sig * sig * (1.0 - e * e), e


# ==================================================================================================
# EKF kernel
# ==================================================================================================
@njit(cache=True)
def ekf_propagate(x, P, u, dt, prm):
    """One IMU step of the nominal state and covariance (in place): x ← f(x, u) over dt, and
    P ← F P Fᵀ + Q with F and Q of the error state (Solà 2017 §7.2, the second-order position
    terms kept). Written as scalar loops on F's block structure (``_propagate_cov``): at 100 Hz
    this is the EKF's largest cost, and small-matrix products through BLAS plus temporaries cost
    more than the arithmetic (the dense F P Fᵀ of ``_sandwich`` gives the same P to ≈ 1e-16)."""
    R = rotation_from_quat(x[6:10])  # attitude at the start of the step
    f = np.empty(3)
    w = np.empty(3)
    a = np.empty(3)
    for i in range(3):
        o = P_RMI + 3 * i
        f[i] = (prm[o] * u[0] + prm[o + 1] * u[1] + prm[o + 2] * u[2]) - x[10 + i]
        w[i] = (prm[o] * u[3] + prm[o + 1] * u[4] + prm[o + 2] * u[5]) - x[13 + i]
    for i in range(3):
        a[i] = R[i, 0] * f[0] + R[i, 1] * f[1] + R[i, 2] * f[2]
    a[2] += prm[P_G]
    for i in range(3):
        x[i] += x[3 + i] * dt + 0.5 * a[i] * dt * dt
        x[3 + i] += a[i] * dt
    th = np.empty(3)
    for i in range(3):
        th[i] = w[i] * dt
    q = _qmul(x[6:10], _qexp(th))
    nq = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    for i in range(4):
        x[6 + i] = q[i] / nq
    # F's blocks: RS = R S(f); Ew = Exp(ω dt) by Rodrigues, I + s K + c K² with K² = θθᵀ − |θ|² I
    RS = np.empty((3, 3))
    for i in range(3):
        RS[i, 0] = R[i, 1] * f[2] - R[i, 2] * f[1]
        RS[i, 1] = R[i, 2] * f[0] - R[i, 0] * f[2]
        RS[i, 2] = R[i, 0] * f[1] - R[i, 1] * f[0]
    n2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
    n = math.sqrt(n2)
    if n < 1e-12:
        sk, ck = 1.0, 0.0
    else:
        sk, ck = math.sin(n) / n, (1.0 - math.cos(n)) / n2
    Ew = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Ew[i, j] = ck * th[i] * th[j]
        Ew[i, i] += 1.0 - ck * n2
    Ew[0, 1] -= sk * th[2]
    Ew[0, 2] += sk * th[1]
    Ew[1, 0] += sk * th[2]
    Ew[1, 2] -= sk * th[0]
    Ew[2, 0] -= sk * th[1]
    Ew[2, 1] += sk * th[0]
    # bias decay (diagonal of F) and the process noise Q (diagonal but for the p–v blocks)
    eb = np.empty(7)
    qd = np.empty(NE)
    sf2 = prm[P_SF] ** 2
    sg2 = prm[P_SG] ** 2
    for i in range(3):
        qd[i] = 0.25 * dt**4 * sf2
        qd[3 + i] = dt * dt * sf2
        qd[6 + i] = dt * dt * sg2
        qa, ea = _bias_q(prm[P_SBA + i], prm[P_TA], dt)
        qg, eg = _bias_q(prm[P_SBG + i], prm[P_TG], dt)
        eb[i] = ea
        eb[3 + i] = eg
        qd[9 + i] = qa
        qd[12 + i] = qg
        x[10 + i] *= ea
        x[13 + i] *= eg
    qp, ep = _bias_q(prm[P_SBPSI], prm[P_TPSI], dt)
    eb[6] = ep
    qd[15] = qp
    x[16] *= ep
    _propagate_cov(P, R, RS, Ew, eb, dt, qd, 0.5 * dt**3 * sf2)


@njit(cache=True, inline="always")
def _f_times(r, c, S, R, RS, Ew, eb, dt):
    """(F S)[r, c] for the error-state F of ``ekf_propagate`` (rows: δp, δv, δθ, δb_a, δb_g, δb_ψ):

    δp: [I, dt I, −½RS dt², −½R dt², 0, 0]   δv: [0, I, −RS dt, −R dt, 0, 0]
    δθ: [0, 0, Ewᵀ, 0, −dt I, 0]             biases: diag(e_a, e_g, e_ψ)."""
    if r < 3:
        acc = S[r, c] + dt * S[3 + r, c]
        h = -0.5 * dt * dt
        for k in range(3):
            acc += h * RS[r, k] * S[6 + k, c] + h * R[r, k] * S[9 + k, c]
        return acc
    if r < 6:
        i = r - 3
        acc = S[r, c]
        for k in range(3):
            acc += -RS[i, k] * dt * S[6 + k, c] - R[i, k] * dt * S[9 + k, c]
        return acc
    if r < 9:
        i = r - 6
        acc = Ew[0, i] * S[6, c] + Ew[1, i] * S[7, c] + Ew[2, i] * S[8, c]
        return acc - dt * S[12 + i, c]
    return eb[r - 9] * S[r, c]


@njit(cache=True)
def _propagate_cov(P, R, RS, Ew, eb, dt, qd, qpv):
    """P ← F P Fᵀ + Q in place: G = (F P)ᵀ (= P Fᵀ, P symmetric), then the upper triangle of F G,
    mirrored (P stays exactly symmetric); Q = diag(qd) plus qpv on the p–v cross terms."""
    G = np.empty((NE, NE))
    for r in range(NE):
        for c in range(NE):
            G[c, r] = _f_times(r, c, P, R, RS, Ew, eb, dt)
    for r in range(NE):
        for c in range(r, NE):
            v = _f_times(r, c, G, R, RS, Ew, eb, dt)
            P[r, c] = v
            P[c, r] = v
    for i in range(NE):
        P[i, i] += qd[i]
    for i in range(3):
        P[i, 3 + i] += qpv
        P[3 + i, i] += qpv


@njit(cache=True)
def _sandwich(F, P, Q):
    """P ← F P Fᵀ + Q in place, using F's sparsity (≈ 4 non-zeros per row of 16) and symmetry
    (a general F; ``ekf_propagate`` uses the structured ``_propagate_cov``)."""
    n = F.shape[0]
    cols = np.empty((n, n), dtype=np.int64)
    cnt = np.zeros(n, dtype=np.int64)
    for i in range(n):
        for k in range(n):
            if F[i, k] != 0.0:
                cols[i, cnt[i]] = k
                cnt[i] += 1
    FP = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for c in range(cnt[i]):
                k = cols[i, c]
                acc += F[i, k] * P[k, j]
            FP[i, j] = acc
    for i in range(n):
        for j in range(i, n):
            acc = Q[i, j]
            for c in range(cnt[j]):
                k = cols[j, c]
                acc += FP[i, k] * F[j, k]
            P[i, j] = acc
            P[j, i] = acc


@njit(cache=True)
def ekf_model(s, val, vld, x, u, prm, sens, y, H, Rn):
    """Residual y, Jacobian H, noise Rn of sensor s's measurement; returns its dimension m (0: none)."""
    kind = int(sens[s, S_KIND])
    R = rotation_from_quat(x[6:10])
    r = sens[s, S_POS : S_POS + 3].copy()
    Rm = sens[s, S_RM : S_RM + 9].copy().reshape(3, 3)
    H[:, :] = 0.0
    Rn[:, :] = 0.0
    Rr = R @ r
    RSr = R @ _skew(r)
    if kind == K_USBL or kind == K_GPS or kind == K_DEPTH:
        if kind == K_USBL:
            rows = (0, 1, 2)
            m = 3
        elif kind == K_GPS:
            rows = (0, 1, -1)
            m = 2
        else:
            rows = (2, -1, -1)
            m = 1
        if not vld[0]:
            return 0
        if kind == K_USBL:
            d2 = 0.0
            for i in range(3):
                d2 += (x[i] + Rr[i] - sens[s, S_TX + i]) ** 2
            sig = sens[s, S_N0] * math.sqrt(d2)
        else:
            sig = sens[s, S_N0]
        for k in range(m):
            i = rows[k]
            y[k] = val[k] - (x[i] + Rr[i])
            H[k, i] = 1.0
            for j in range(3):
                H[k, 6 + j] = -RSr[i, j]
            Rn[k, k] = sig * sig
        return m
    if kind == K_AHRS:
        if not vld[0]:
            return 0
        Rs = R @ Rm
        phi, theta, psi = euler_from_rotation(Rs)
        T = tzyx(phi, theta)
        TR = T @ Rm.T
        y[0] = _wrap(val[0] - phi)
        y[1] = _wrap(val[1] - theta)
        y[2] = _wrap(val[2] - psi - x[16])
        for k in range(3):
            for j in range(3):
                H[k, 6 + j] = TR[k, j]
        H[2, 15] = 1.0
        Rn[0, 0] = sens[s, S_N0] ** 2
        Rn[1, 1] = sens[s, S_N1] ** 2
        Rn[2, 2] = sens[s, S_N2] ** 2
        return 3
    if kind == K_DVL:
        if not vld[0]:
            return 0
        Dm = np.empty((4, 3))
        a = sens[s, S_BEAM]
        sa, ca = math.sin(a), math.cos(a)
        for b in range(4):
            az = math.pi / 4.0 + b * math.pi / 2.0
            Dm[b, 0] = sa * math.cos(az)
            Dm[b, 1] = sa * math.sin(az)
            Dm[b, 2] = ca
        AtA = np.zeros((3, 3))
        for b in range(4):
            if vld[4 + b]:
                for i in range(3):
                    for j in range(3):
                        AtA[i, j] += Dm[b, i] * Dm[b, j]
        Rmi = prm[P_RMI : P_RMI + 9].copy().reshape(3, 3)
        w = Rmi @ u[3:6] - x[13:16]
        vb = R.T @ x[3:6]
        wr = np.empty(3)
        wr[0] = w[1] * r[2] - w[2] * r[1]
        wr[1] = w[2] * r[0] - w[0] * r[2]
        wr[2] = w[0] * r[1] - w[1] * r[0]
        h = Rm.T @ (vb + wr)
        Hv = Rm.T @ R.T
        Hth = Rm.T @ _skew(vb)
        Hg = Rm.T @ _skew(r)
        sig = sens[s, S_N0] * math.sqrt(np.sum(vb * vb)) + sens[s, S_N1]
        Cv = np.linalg.inv(AtA) * sig * sig
        for k in range(3):
            y[k] = val[k] - h[k]
            for j in range(3):
                H[k, 3 + j] = Hv[k, j]
                H[k, 6 + j] = Hth[k, j]
                H[k, 12 + j] = Hg[k, j]
                Rn[k, j] = Cv[k, j]
        return 3
    return 0


@njit(cache=True)
def ekf_fuse(s, val, vld, x, P, u, prm, sens, diag):
    """Gate and fuse one measurement into (x, P); returns 1 fused, 0 rejected, −1 nothing to fuse.
    Writes its NIS, innovation and innovation 1σ into diag[s] (DG_*)."""
    y = np.zeros(MV)
    H = np.zeros((MV, NE))
    Rn = np.zeros((MV, MV))
    m = ekf_model(s, val, vld, x, u, prm, sens, y, H, Rn)
    diag[s, DG_DIM] = m
    for k in range(MV):
        diag[s, DG_Y + k] = np.nan
        diag[s, DG_SY + k] = np.nan
    if m == 0:
        diag[s, DG_INIS] = np.nan
        return -1
    Hm = H[:m]
    ym = y[:m]
    S = Hm @ P @ Hm.T + Rn[:m, :m]
    Si = np.linalg.inv(S)
    nis = ym @ Si @ ym
    diag[s, DG_NIS] = nis
    diag[s, DG_INIS] = nis
    for k in range(m):
        diag[s, DG_Y + k] = ym[k]
        diag[s, DG_SY + k] = math.sqrt(max(S[k, k], 0.0))
    if nis > sens[s, S_GATE]:
        diag[s, DG_ACC] = 0.0
        diag[s, DG_NREJ] += 1.0
        return 0
    diag[s, DG_ACC] = 1.0
    PH = P @ Hm.T  # 16 × m
    K = PH @ Si
    dx = K @ ym
    # Joseph form (I − KH)P(I − KH)ᵀ + KRKᵀ = P − KHP − PHᵀKᵀ + K(HPHᵀ + R)Kᵀ, evaluated with the
    # 16 × m products only (the same matrix; ≈ 5× fewer operations than the 16 × 16 products)
    KS = K @ S
    for i in range(NE):
        for j in range(i, NE):
            acc = P[i, j]
            for a in range(m):
                acc += -K[i, a] * PH[j, a] - PH[i, a] * K[j, a] + KS[i, a] * K[j, a]
            P[i, j] = acc
            P[j, i] = acc
    for i in range(6):
        x[i] += dx[i]
    x[6:10] = _qmul(x[6:10], _qexp(dx[6:9]))
    x[6:10] /= math.sqrt(np.sum(x[6:10] * x[6:10]))
    for i in range(7):
        x[10 + i] += dx[9 + i]
    # reset Jacobian G = I − [½δθ]× on the attitude block only: P ← G P Gᵀ (Solà 2017 §7.2)
    G3 = np.eye(3) - _skew(0.5 * dx[6:9])
    # contiguous copies: '@' on the strided views copied them anyway, with a performance warning
    rows = G3 @ np.ascontiguousarray(P[6:9, :])
    for i in range(3):
        for j in range(NE):
            P[6 + i, j] = rows[i, j]
    cols = np.ascontiguousarray(P[:, 6:9]) @ G3.T
    for i in range(NE):
        for j in range(3):
            P[i, 6 + j] = cols[i, j]
    for i in range(NE):  # keep P exactly symmetric
        for j in range(i + 1, NE):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v
    return 1


@njit(cache=True)
def ekf_imu(t, u, x, P, prm, bx, bP, bt, bu, ist):
    """An IMU sample at t: propagate to t with the previous sample, keep the prior as a snapshot."""
    NB = ist[I_NB]
    n = ist[I_NSNAP]
    if n > 0:
        Lp = (n - 1) % NB
        ekf_propagate(x, P, bu[Lp], t - bt[Lp], prm)
    k = n % NB
    bx[k] = x
    bP[k] = P
    bt[k] = t
    bu[k] = u
    ist[I_NSNAP] = n + 1


@njit(cache=True)
def _fuse_logged(snap, x, P, u, prm, sens, diag, ist, lsnap, ls, lval, lvld):
    NL = ist[I_NL]
    nlog = ist[I_NLOG]
    for e in range(max(0, nlog - NL), nlog):
        k = e % NL
        if lsnap[k] == snap:
            ekf_fuse(ls[k], lval[k], lvld[k], x, P, u, prm, sens, diag)


@njit(cache=True)
def ekf_measure(
    s, tv, val, vld, x, P, prm, sens, diag, bx, bP, bt, bu, ist, lt, lsnap, ls, lval, lvld
):
    """A measurement of sensor s valid at tv (its value/valid rows padded to MV); fuses it at its
    time of validity (replay) or now (``delay = ignore``). Returns ekf_fuse's code (−2: too old);
    diag[s, DG_CODE:] then holds this measurement's code, NIS and innovation (not a replay's)."""
    n = ist[I_NSNAP]
    NB = ist[I_NB]
    NL = ist[I_NL]
    if n == 0:
        code = ekf_fuse(s, val, vld, x, P, np.zeros(6), prm, sens, diag)
        diag[s, DG_CODE] = code
        return code
    L = n - 1
    j = L
    if prm[P_DELAY] > 0.5:
        while j > 0 and j > L - NB + 1 and bt[j % NB] > tv + 1e-9:
            j -= 1
        if bt[j % NB] > tv + 1e-9:
            ist[I_NOLD] += 1
            diag[s, DG_CODE] = -2.0
            diag[s, DG_DIM] = 0.0
            for c in range(DG_INIS, DG_SIZE):
                diag[s, c] = np.nan
            return -2
    k = ist[I_NLOG] % NL
    lt[k] = tv
    lsnap[k] = j
    ls[k] = s
    lval[k] = val
    lvld[k] = vld
    if j == L:
        ist[I_NLOG] += 1
        code = ekf_fuse(s, val, vld, x, P, bu[L % NB], prm, sens, diag)
        diag[s, DG_CODE] = code
        return code
    # replay from snapshot j: its prior, its measurements (the new one last), then forward
    ist[I_NREPLAY] += 1
    lsnap[k] = -1  # excluded from the scan of snapshot j; fused explicitly after the old ones
    ist[I_NLOG] += 1
    x[:] = bx[j % NB]
    P[:, :] = bP[j % NB]
    _fuse_logged(j, x, P, bu[j % NB], prm, sens, diag, ist, lsnap, ls, lval, lvld)
    code = ekf_fuse(s, val, vld, x, P, bu[j % NB], prm, sens, diag)
    mine = diag[s, DG_DIM:DG_SIZE].copy()  # this measurement's innovation, before the re-fuses
    lsnap[k] = j
    for i in range(j + 1, L + 1):
        a = (i - 1) % NB
        b = i % NB
        ekf_propagate(x, P, bu[a], bt[b] - bt[a], prm)
        bx[b] = x
        bP[b] = P
        _fuse_logged(i, x, P, bu[b], prm, sens, diag, ist, lsnap, ls, lval, lvld)
    diag[s, DG_DIM:DG_SIZE] = mine
    diag[s, DG_CODE] = code
    return code


@njit(cache=True)
def ekf_estimate(x, P, u, prm, eta, nu, std):
    """η̂, ν̂ (ν̂₂ = ω − b̂_g of the latest IMU sample) and the 1σ of both (12): the diagonal of
    G P Gᵀ, G the Jacobian of (η, ν) in the error state (rows: δp; T δθ; Rᵀ δv + S(v_b) δθ; −δb_g),
    each row with ≤ 6 non-zeros (called every control step: only the 12 diagonal entries)."""
    R = rotation_from_quat(x[6:10])
    phi, theta, psi = euler_from_rotation(R)
    for i in range(3):
        eta[i] = x[i]
    eta[3] = phi
    eta[4] = theta
    eta[5] = psi
    vb = np.empty(3)
    for i in range(3):
        vb[i] = R[0, i] * x[3] + R[1, i] * x[4] + R[2, i] * x[5]
    for i in range(3):
        o = P_RMI + 3 * i
        nu[i] = vb[i]
        nu[3 + i] = (prm[o] * u[3] + prm[o + 1] * u[4] + prm[o + 2] * u[5]) - x[13 + i]
    T = tzyx(phi, theta)
    Sv = _skew(vb)
    g = np.empty(6)
    sg2 = prm[P_SG] ** 2
    for i in range(3):
        std[i] = math.sqrt(max(P[i, i], 0.0))
        c = 0.0  # T_i P_θθ T_iᵀ
        for j in range(3):
            for k in range(3):
                c += T[i, j] * T[i, k] * P[6 + j, 6 + k]
        std[3 + i] = math.sqrt(max(c, 0.0))
        for j in range(3):  # ν₁ row i over (δv, δθ): [R[:, i]ᵀ, S(v_b)[i, :]]
            g[j] = R[j, i]
            g[3 + j] = Sv[i, j]
        c = 0.0
        for j in range(6):
            for k in range(6):
                c += g[j] * g[k] * P[3 + j, 3 + k]
        std[6 + i] = math.sqrt(max(c, 0.0))
        std[9 + i] = math.sqrt(max(P[12 + i, 12 + i] + sg2, 0.0))


# ==================================================================================================
# restoring forces and the passive observer kernel
# ==================================================================================================
@njit(cache=True)
def restoring(eta, W, B, r_g, r_b, out):
    """g(η) of a submerged body (Fossen 2021 eq. 4.6): −[f_g + f_b; r_g × f_g + r_b × f_b] with
    f_g = Rᵀ[0, 0, W], f_b = −Rᵀ[0, 0, B]."""
    R = rzyx(eta[3], eta[4], eta[5])
    fg = np.empty(3)
    fb = np.empty(3)
    for i in range(3):
        fg[i] = R[2, i] * W
        fb[i] = -R[2, i] * B
    mg = np.cross(r_g, fg)
    mb = np.cross(r_b, fb)
    for i in range(3):
        out[i] = -(fg[i] + fb[i])
        out[3 + i] = -(mg[i] + mb[i])


@njit(cache=True)
def _passive_rhs(z, tau, y, hy, vm, hv, M_inv, Dl, K2, K4, K3, Kv, Tb, W, B, r_g, r_b):
    eta = z[:6]
    nu = z[6:12]
    b = z[12:18]
    J = np.zeros((6, 6))
    J[:3, :3] = rzyx(eta[3], eta[4], eta[5])
    J[3:, 3:] = tzyx(eta[3], eta[4])
    Ji = np.linalg.inv(J)
    yt = np.zeros(6)
    for i in range(6):
        if hy[i]:
            yt[i] = y[i] - eta[i]
            if i >= 3:
                yt[i] = _wrap(yt[i])
    zeta = Ji @ yt
    g = np.empty(6)
    restoring(eta, W, B, r_g, r_b, g)
    vt = np.zeros(6)
    for i in range(6):
        if hv[i]:
            vt[i] = vm[i] - nu[i]
    force = -Dl * nu - g + tau + J.T @ b + K4 @ zeta + Kv @ vt
    dz = np.empty(18)
    dz[:6] = J @ nu + J @ (K2 @ zeta)
    dz[6:12] = M_inv @ force
    dz[12:18] = -b / Tb + Ji.T @ (K3 @ zeta)
    return dz


@njit(cache=True)
def passive_step(z, dt, tau, y, hy, vm, hv, M_inv, Dl, K2, K4, K3, Kv, Tb, W, B, r_g, r_b):
    """One RK4 step of the passive observer's state z = [η̂, ν̂, b̂] (in place)."""
    a = (tau, y, hy, vm, hv, M_inv, Dl, K2, K4, K3, Kv, Tb, W, B, r_g, r_b)
    k1 = _passive_rhs(z, *a)
    k2 = _passive_rhs(z + 0.5 * dt * k1, *a)
    k3 = _passive_rhs(z + 0.5 * dt * k2, *a)
    k4 = _passive_rhs(z + dt * k3, *a)
    z += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
