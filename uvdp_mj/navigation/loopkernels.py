"""Compiled navigation for the closed loop: one sensor sample (``measure_one``), and the two calls
the loop makes (``nav_sample`` after the physics step's acceleration is known, ``nav_deliver`` on
a control step before the controller's observation is built), on two flat arrays ``nf``
(float64) and ``ni`` (int64) whose layout ``loopstate.NavBlock`` builds. Only ``@njit`` code and
layout constants live here (numba caches per source file).

Layout: ``ni[:H_SIZE]`` is a header of counts and offsets (H_*); the regions it points to:

nf: spec rows (ns × SP_SIZE, ``sensors.spec_row``), seabed (3), error windows (Σ cap_s rows ×
ER_SIZE, ``sensors.error_rows``), pending queues (Σ qcap_s rows × QR_SIZE: per sensor a FIFO
ring), measurement logs (Σ cap_s rows × LR_SIZE), scratch (MV), the estimate state (ψ̂ of the
previous estimate), then the observer's arrays (EKF: x, P, prm, sens, diag, bx, bP, bt, bu, lt,
lval, u; passive: z, y, vm, att, t_last, M⁻¹, D_l, K₂, K₄, K₃, K_v, T_b, W, B, r_g, r_b, max_step).
ni: the header, the per-sensor integer table (ns × SI_SIZE), scratch (MV), the observer's
integer arrays (EKF: ist, lsnap, ls, lvld; passive: hy, hv).
"""

import math

import numpy as np
from numba import njit

from uvdp_mj.navigation.kernels import (
    DG_CODE,
    DG_DIM,
    DG_INIS,
    DG_SIZE,
    DG_SY,
    DG_Y,
    I_ISIZE,
    MV,
    NE,
    NX,
    P_SIZE,
    S_SIZE,
    _wrap,
    ekf_estimate,
    ekf_imu,
    ekf_measure,
    passive_step,
)
from uvdp_mj.navigation.kinds import K_AHRS, K_DEPTH, K_DVL, K_GPS, K_IMU, K_USBL  # noqa: F401
from uvdp_mj.navigation.layout import Columns, Regions
from uvdp_mj.navigation.spec import (
    ER_BIAS,
    ER_DROP,
    ER_NORMAL,
    ER_OUTVEC,
    ER_SIZE,
    OUTAGE_EPS,
    SP_C,
    SP_D,
    SP_KIND,
    SP_LAT,
    SP_MAXR,
    SP_MINR,
    SP_NOISE,
    SP_NOUT,
    SP_OUT,
    SP_POS,
    SP_RM,
    SP_SIZE,
    SP_SURF,
    SP_TX,
    G,
)
from uvdp_mj.physics.kinematics import euler_from_rotation, rotation_from_quat, rzyx

OBS_TRUTH, OBS_EKF, OBS_PASSIVE = 0, 1, 2
# status (ni[H_STATUS]): 0 ok; a sample found no drawn error row (a missing refill); a queue full
NAV_OK, NAV_WINDOW, NAV_QUEUE = 0, 1, 2

# -- header of ni -----------------------------------------------------------------------------------
(
    H_OBS, H_NS, H_IMU, H_STATUS, H_NEXT, H_HAS_DEPTH, H_NB, H_NL,
    H_FSP, H_FSB, H_FEW, H_FQ, H_FLOG, H_FSC, H_FEST, H_FOBS,
    H_ISEN, H_ISC, H_IOBS, H_NOVER, H_FILOG, H_IIL, H_SIZE,
) = range(23)  # fmt: skip
# -- per-sensor integer table (ni[H_ISEN] + s·SI_SIZE) ---------------------------------------------
(
    SI_KIND, SI_PERIOD, SI_NEXTK, SI_NEXTJ, SI_EWOFF, SI_CAP, SI_EWBASE, SI_EWCNT,
    SI_QOFF, SI_QCAP, SI_QHEAD, SI_QCNT, SI_LOGCNT, SI_SIZE,
) = range(14)  # fmt: skip
# -- queue rows: t_avail, t_valid, sample index j, value (MV), valid (MV, 0/1) ----------------------
QR = Columns("queue row")
QR_TA, QR_TV, QR_J, QR_VAL, QR_VLD = QR.take(f"ta tv j val:{MV} vld:{MV}")
QR_SIZE = QR.size
# -- log rows: t_valid, t_avail, value (MV, NaN where invalid), valid (MV, 0/1) ---------------------
LR = Columns("log row")
LR_TV, LR_TA, LR_VAL, LR_VLD = LR.take(f"tv ta val:{MV} vld:{MV}")
LR_SIZE = LR.size
# -- innovation log (EKF): per sensor (ni[H_IIL] + IL_SIZE·s) its first row, capacity and count;
#    rows at nf[H_FILOG]: sample index j, code (kernels.DG_CODE), dimension m, NIS, y (MV),
#    √diag S (MV) -----------------------------------------------------------------------------------
IL = Columns("innovation log entry")
IL_OFF, IL_CAP, IL_CNT = IL.take("off cap cnt")
IL_SIZE = IL.size
IR = Columns("innovation log row")
IR_J, IR_CODE, IR_DIM, IR_NIS, IR_Y, IR_SY = IR.take(f"j code dim nis y:{MV} sy:{MV}")
IR_SIZE = IR.size
# -- estimate state (nf[H_FEST]): ψ̂ of the previous estimate (unwrapping) --------------------------
E_PSI, E_SIZE = 0, 1
# -- passive observer floats (nf[H_FOBS] + …): its state z = [η̂, ν̂, b̂], the held measurements
#    y, ν_m, the AHRS attitude, the time of the last predict, then its constants -------------------
PS = Columns("passive observer block")
PS_Z, PS_Y, PS_VM, PS_ATT, PS_T = PS.take("z:18 y:6 vm:6 att:3 t")
PS_MINV, PS_DL, PS_K2, PS_K4, PS_K3, PS_KV = PS.take("minv:36 dl:6 k2:36 k4:36 k3:36 kv:36")
PS_TB, PS_W, PS_B, PS_RG, PS_RB, PS_MAXSTEP = PS.take("tb w b rg:3 rb:3 maxstep")
PS_SIZE = PS.size
# passive integers (ni[H_IOBS] + …): hy (6), hv (6)
PI = Columns("passive observer integers")
PI_HY, PI_HV = PI.take("hy:6 hv:6")
PI_SIZE = PI.size
#: the EKF's float arrays (relative to nf[H_FOBS]; sizes for ns sensors, nb snapshots, nl log
#: entries) in the order ``_ekf_views`` reads them, and its integer arrays (ni[H_IOBS])
EKF_FLOATS = (
    ("x", lambda ns, nb, nl: NX), ("P", lambda ns, nb, nl: NE * NE),
    ("prm", lambda ns, nb, nl: P_SIZE), ("sens", lambda ns, nb, nl: ns * S_SIZE),
    ("diag", lambda ns, nb, nl: ns * DG_SIZE), ("bx", lambda ns, nb, nl: nb * NX),
    ("bP", lambda ns, nb, nl: nb * NE * NE), ("bt", lambda ns, nb, nl: nb),
    ("bu", lambda ns, nb, nl: nb * 6), ("lt", lambda ns, nb, nl: nl),
    ("lval", lambda ns, nb, nl: nl * MV), ("u", lambda ns, nb, nl: 6),
)  # fmt: skip
EKF_INTS = (
    ("ist", lambda nl: I_ISIZE), ("lsnap", lambda nl: nl), ("ls", lambda nl: nl),
    ("lvld", lambda nl: nl * MV),
)  # fmt: skip


def ekf_float_offsets(ns, nb, nl):
    """Offsets (relative to nf[H_FOBS]) of the EKF's float arrays, and the total."""
    o = Regions()
    for name, size in EKF_FLOATS:
        o.add(name, size(ns, nb, nl))
    return o.offset, o.size


def ekf_int_offsets(nl):
    """Offsets (relative to ni[H_IOBS]) of the EKF's integer arrays, and the total."""
    o = Regions()
    for name, size in EKF_INTS:
        o.add(name, size(nl))
    return o.offset, o.size


# ==================================================================================================
# one sample of one sensor
# ==================================================================================================
@njit(cache=True)
def in_outage(sp, t):
    """Whether t (s) is inside one of the spec row's outage windows [t_start, t_end)
    (``sensors.SensorSpec.in_outage``)."""
    for i in range(int(sp[SP_NOUT])):
        if t >= sp[SP_OUT + 2 * i] - OUTAGE_EPS and t < sp[SP_OUT + 2 * i + 1] - OUTAGE_EPS:
            return True
    return False


@njit(cache=True)
def measure_one(sp, err, sb, t, eta, nu, nu_dot, value, valid):
    """The physics of one sensor (spec row ``sp``) at time t from (η, ν, ν̇) with the error row
    ``err`` (``sensors.error_rows``) and the seabed row ``sb`` ([depth, tan slope_n, tan slope_e]).

    Writes ``value`` (MV: the kind's columns, NaN where invalid, 0 beyond) and ``valid`` (MV, 1.0 /
    0.0); returns t_avail. Equal to the vectorised ``sensors.measure`` (to 1e-12; the DVL's
    least squares by the normal equations).
    """
    kind = int(sp[SP_KIND])
    R = rzyx(eta[3], eta[4], eta[5])
    Rm = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Rm[i, j] = sp[SP_RM + 3 * i + j]
    r = sp[SP_POS : SP_POS + 3]
    ps = np.empty(3)
    for i in range(3):
        ps[i] = eta[i] + (R[i, 0] * r[0] + R[i, 1] * r[1] + R[i, 2] * r[2])
    for i in range(MV):
        value[i] = 0.0
        valid[i] = 0.0
    ta = t + sp[SP_LAT]
    n0 = sp[SP_NOISE]
    out = in_outage(sp, t)  # an outage loses every channel, like a dropout (no random draw)
    ok = err[ER_DROP] == 0.0 and not out
    if kind == K_USBL:
        d0 = ps[0] - sp[SP_TX]
        d1 = ps[1] - sp[SP_TX + 1]
        d2 = ps[2] - sp[SP_TX + 2]
        rng = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        for i in range(3):
            value[i] = ps[i] + n0 * rng * err[ER_NORMAL + i] + err[ER_BIAS + i] + err[ER_OUTVEC + i]
            valid[i] = 1.0 if ok else 0.0
        ta = t + 2.0 * rng / sp[SP_C] + sp[SP_LAT]
        m = 3
    elif kind == K_DEPTH:
        value[0] = ps[2] + n0 * err[ER_NORMAL] + err[ER_BIAS] + err[ER_OUTVEC]
        valid[0] = 1.0 if ok else 0.0
        m = 1
    elif kind == K_GPS:
        g = ok and ps[2] <= sp[SP_SURF]
        for i in range(2):
            value[i] = ps[i] + n0 * err[ER_NORMAL + i] + err[ER_BIAS + i] + err[ER_OUTVEC + i]
            valid[i] = 1.0 if g else 0.0
        m = 2
    elif kind == K_AHRS:
        Rs = R @ Rm
        phi, theta, psi = euler_from_rotation(Rs)
        ang = (phi, theta, psi)
        for i in range(3):
            a = ang[i] + sp[SP_NOISE + i] * err[ER_NORMAL + i] + err[ER_BIAS + i]
            a = a + err[ER_OUTVEC + i]
            value[i] = a - 2.0 * np.pi * math.ceil((a - np.pi) / (2.0 * np.pi))
            valid[i] = 1.0 if ok else 0.0
        m = 3
    elif kind == K_IMU:
        v = nu[:3]
        w = nu[3:]
        wd = nu_dot[3:]
        a = np.empty(3)
        wr = np.empty(3)
        wr[0] = w[1] * r[2] - w[2] * r[1]
        wr[1] = w[2] * r[0] - w[0] * r[2]
        wr[2] = w[0] * r[1] - w[1] * r[0]
        a[0] = nu_dot[0] + (w[1] * v[2] - w[2] * v[1])
        a[1] = nu_dot[1] + (w[2] * v[0] - w[0] * v[2])
        a[2] = nu_dot[2] + (w[0] * v[1] - w[1] * v[0])
        a[0] = a[0] + (wd[1] * r[2] - wd[2] * r[1]) + (w[1] * wr[2] - w[2] * wr[1])
        a[1] = a[1] + (wd[2] * r[0] - wd[0] * r[2]) + (w[2] * wr[0] - w[0] * wr[2])
        a[2] = a[2] + (wd[0] * r[1] - wd[1] * r[0]) + (w[0] * wr[1] - w[1] * wr[0])
        for i in range(3):
            a[i] -= R[2, i] * G
        for i in range(3):
            f = Rm[0, i] * a[0] + Rm[1, i] * a[1] + Rm[2, i] * a[2]
            om = Rm[0, i] * w[0] + Rm[1, i] * w[1] + Rm[2, i] * w[2]
            value[i] = f + n0 * err[ER_NORMAL + i] + err[ER_BIAS + i] + err[ER_OUTVEC + i]
            value[3 + i] = (
                om + sp[SP_NOISE + 1] * err[ER_NORMAL + 3 + i] + err[ER_BIAS + 3 + i]
            ) + err[ER_OUTVEC + 3 + i]
        for i in range(6):
            valid[i] = 1.0 if ok else 0.0
        m = 6
    else:  # DVL
        wr = np.empty(3)
        wr[0] = nu[4] * r[2] - nu[5] * r[1]
        wr[1] = nu[5] * r[0] - nu[3] * r[2]
        wr[2] = nu[3] * r[1] - nu[4] * r[0]
        vs = np.empty(3)
        for i in range(3):
            vs[i] = (
                Rm[0, i] * (nu[0] + wr[0]) + Rm[1, i] * (nu[1] + wr[1]) + Rm[2, i] * (nu[2] + wr[2])
            )
        D = sp[SP_D : SP_D + 12].reshape((4, 3))
        RRm = R @ Rm
        zb = sb[0] + ps[0] * sb[1] + ps[1] * sb[2]
        num = zb - ps[2]
        speed = math.sqrt(vs[0] * vs[0] + vs[1] * vs[1] + vs[2] * vs[2])
        sig = n0 * speed + sp[SP_NOISE + 1]
        lock = np.zeros(4, dtype=np.bool_)
        srange = np.empty(4)
        dz = np.empty(4)
        bvel = np.empty(4)
        nlock = 0
        for b in range(4):
            dn = np.empty(3)
            for i in range(3):
                dn[i] = RRm[i, 0] * D[b, 0] + RRm[i, 1] * D[b, 1] + RRm[i, 2] * D[b, 2]
            den = dn[2] - sb[1] * dn[0] - sb[2] * dn[1]
            srange[b] = num / den if den > 1e-12 else np.inf
            dz[b] = dn[2]
            geom = srange[b] >= sp[SP_MINR] and srange[b] <= sp[SP_MAXR] and num > 0.0
            lock[b] = geom and err[ER_DROP + b] == 0.0 and not out
            if lock[b]:
                nlock += 1
            bvel[b] = (D[b, 0] * vs[0] + D[b, 1] * vs[1] + D[b, 2] * vs[2]) + sig * err[
                ER_NORMAL + b
            ]
        if nlock >= 3:
            AtA = np.zeros((3, 3))
            Atb = np.zeros(3)
            for b in range(4):
                if lock[b]:
                    for i in range(3):
                        Atb[i] += D[b, i] * bvel[b]
                        for j in range(3):
                            AtA[i, j] += D[b, i] * D[b, j]
            vel = np.linalg.solve(AtA, Atb)
            for i in range(3):
                value[i] = vel[i] + err[ER_BIAS + i] + err[ER_OUTVEC + i]
                valid[i] = 1.0
        if nlock >= 1:
            s = 0.0
            for b in range(4):
                if lock[b]:
                    s += srange[b] * dz[b]
            value[3] = s / nlock
            valid[3] = 1.0
        for b in range(4):
            if lock[b]:
                value[4 + b] = srange[b]
                valid[4 + b] = 1.0
        m = 8
    for i in range(m):
        if valid[i] == 0.0:
            value[i] = np.nan
    return ta


@njit(cache=True)
def measure_rows(sp, ew, sb, t, eta, nu, nu_dot, value, valid, t_avail):
    """``measure_one`` on n rows (``sensors.measure``: the offline tables by the loop's kernel)."""
    for j in range(t.shape[0]):
        t_avail[j] = measure_one(sp, ew[j], sb, t[j], eta[j], nu[j], nu_dot[j], value[j], valid[j])


# ==================================================================================================
# the loop's calls
# ==================================================================================================
@njit(cache=True)
def nav_sample(k, t, eta, nu, nu_dot, nf, ni):
    """Physics step k (t = k·h), once ν̇(t_k) is known: every sensor whose next sample falls on
    step k measures (η, ν, ν̇) with its next error row, pushes (t_avail, t_valid, value, valid) to
    its pending queue and logs it. O(1) when no sensor is due (ni[H_NEXT])."""
    ns = ni[H_NS]
    if ns == 0 or k < ni[H_NEXT]:
        return
    nxt = np.iinfo(np.int64).max
    fsp = ni[H_FSP]
    few = ni[H_FEW]
    fq = ni[H_FQ]
    flog = ni[H_FLOG]
    sb = nf[ni[H_FSB] : ni[H_FSB] + 3]
    for s in range(ns):
        b = ni[H_ISEN] + s * SI_SIZE
        if ni[b + SI_NEXTK] == k:
            j = ni[b + SI_NEXTJ]
            row = j - ni[b + SI_EWBASE]
            ni[b + SI_NEXTJ] = j + 1
            ni[b + SI_NEXTK] = k + ni[b + SI_PERIOD]
            if row < 0 or row >= ni[b + SI_EWCNT]:
                ni[H_STATUS] = NAV_WINDOW
            else:
                e0 = few + (ni[b + SI_EWOFF] + row) * ER_SIZE
                err = nf[e0 : e0 + ER_SIZE]
                sp = nf[fsp + s * SP_SIZE : fsp + (s + 1) * SP_SIZE]
                qc = ni[b + SI_QCNT]
                qcap = ni[b + SI_QCAP]
                lc = ni[b + SI_LOGCNT]
                l0 = flog + (ni[b + SI_EWOFF] + lc) * LR_SIZE
                lg = nf[l0 : l0 + LR_SIZE]
                ta = measure_one(
                    sp, err, sb, t, eta, nu, nu_dot, lg[LR_VAL : LR_VAL + MV],
                    lg[LR_VLD : LR_VLD + MV],
                )  # fmt: skip
                lg[LR_TV] = t
                lg[LR_TA] = ta
                ni[b + SI_LOGCNT] = lc + 1
                if qc >= qcap:
                    ni[H_STATUS] = NAV_QUEUE
                    ni[H_NOVER] += 1
                else:
                    slot = (ni[b + SI_QHEAD] + qc) % qcap
                    q0 = fq + (ni[b + SI_QOFF] + slot) * QR_SIZE
                    q = nf[q0 : q0 + QR_SIZE]
                    q[QR_TA] = ta
                    q[QR_TV] = t
                    q[QR_J] = j
                    for i in range(MV):
                        q[QR_VAL + i] = lg[LR_VAL + i]
                        q[QR_VLD + i] = lg[LR_VLD + i]
                    ni[b + SI_QCNT] = qc + 1
        if ni[b + SI_NEXTK] < nxt:
            nxt = ni[b + SI_NEXTK]
    ni[H_NEXT] = nxt


@njit(cache=True)
def _ekf_views(nf, ni):
    ns = ni[H_NS]
    nb = ni[H_NB]
    nl = ni[H_NL]
    o = ni[H_FOBS]
    x = nf[o : o + NX]
    o += NX
    P = nf[o : o + NE * NE].reshape((NE, NE))
    o += NE * NE
    prm = nf[o : o + P_SIZE]
    o += P_SIZE
    sens = nf[o : o + ns * S_SIZE].reshape((ns, S_SIZE))
    o += ns * S_SIZE
    diag = nf[o : o + ns * DG_SIZE].reshape((ns, DG_SIZE))
    o += ns * DG_SIZE
    bx = nf[o : o + nb * NX].reshape((nb, NX))
    o += nb * NX
    bP = nf[o : o + nb * NE * NE].reshape((nb, NE, NE))
    o += nb * NE * NE
    bt = nf[o : o + nb]
    o += nb
    bu = nf[o : o + nb * 6].reshape((nb, 6))
    o += nb * 6
    lt = nf[o : o + nl]
    o += nl
    lval = nf[o : o + nl * MV].reshape((nl, MV))
    o += nl * MV
    u = nf[o : o + 6]
    oi = ni[H_IOBS]
    ist = ni[oi : oi + I_ISIZE]
    oi += I_ISIZE
    lsnap = ni[oi : oi + nl]
    oi += nl
    ls = ni[oi : oi + nl]
    oi += nl
    lvld = ni[oi : oi + nl * MV].reshape((nl, MV))
    return x, P, prm, sens, diag, bx, bP, bt, bu, lt, lval, u, ist, lsnap, ls, lvld


@njit(cache=True)
def _passive_predict(t, tau, nf, ni):
    o = ni[H_FOBS]
    oi = ni[H_IOBS]
    tl = nf[o + PS_T]
    if math.isnan(tl):
        nf[o + PS_T] = t
        return
    T = t - tl
    if T <= 0.0:
        return
    n = max(1, int(math.ceil(T / nf[o + PS_MAXSTEP] - 1e-9)))
    z = nf[o + PS_Z : o + PS_Z + 18]
    y = nf[o + PS_Y : o + PS_Y + 6]
    vm = nf[o + PS_VM : o + PS_VM + 6]
    Minv = nf[o + PS_MINV : o + PS_MINV + 36].reshape((6, 6))
    Dl = nf[o + PS_DL : o + PS_DL + 6]
    K2 = nf[o + PS_K2 : o + PS_K2 + 36].reshape((6, 6))
    K4 = nf[o + PS_K4 : o + PS_K4 + 36].reshape((6, 6))
    K3 = nf[o + PS_K3 : o + PS_K3 + 36].reshape((6, 6))
    Kv = nf[o + PS_KV : o + PS_KV + 36].reshape((6, 6))
    hy = ni[oi + PI_HY : oi + PI_HY + 6]
    hv = ni[oi + PI_HV : oi + PI_HV + 6]
    rg = nf[o + PS_RG : o + PS_RG + 3]
    rb = nf[o + PS_RB : o + PS_RB + 3]
    for _ in range(n):
        passive_step(
            z, T / n, tau, y, hy, vm, hv, Minv, Dl, K2, K4, K3, Kv, nf[o + PS_TB], nf[o + PS_W],
            nf[o + PS_B], rg, rb,
        )  # fmt: skip
    nf[o + PS_T] = t


@njit(cache=True)
def _passive_update(s, val, vld, nf, ni):
    """The passive observer's update on the flat arrays: hold the pose / velocity one sample of
    sensor s implies (``observers.Passive.update`` calls it; ``reference.PassiveReference`` is its
    NumPy oracle)."""
    o = ni[H_FOBS]
    oi = ni[H_IOBS]
    sp = nf[ni[H_FSP] + s * SP_SIZE : ni[H_FSP] + (s + 1) * SP_SIZE]
    kind = int(sp[SP_KIND])
    z = nf[o + PS_Z : o + PS_Z + 18]
    y = nf[o + PS_Y : o + PS_Y + 6]
    vm = nf[o + PS_VM : o + PS_VM + 6]
    att = nf[o + PS_ATT : o + PS_ATT + 3]
    hy = ni[oi + PI_HY : oi + PI_HY + 6]
    hv = ni[oi + PI_HV : oi + PI_HV + 6]
    Rm = sp[SP_RM : SP_RM + 9].copy().reshape((3, 3))
    r = sp[SP_POS : SP_POS + 3]
    if kind == K_USBL or kind == K_GPS or kind == K_DEPTH:
        if vld[0] == 0:
            return
        if hy[3] != 0 and hy[4] != 0 and hy[5] != 0:
            R = rzyx(att[0], att[1], att[2])
        else:
            R = rzyx(z[3], z[4], z[5])
        off = R @ r
        if kind == K_USBL:
            for i in range(3):
                if ni[H_HAS_DEPTH] == 0 or i < 2:
                    y[i] = val[i] - off[i]
                    hy[i] = 1
        elif kind == K_GPS:
            for i in range(2):
                y[i] = val[i] - off[i]
                hy[i] = 1
        else:
            y[2] = val[0] - off[2]
            hy[2] = 1
    elif kind == K_AHRS:
        if vld[0] == 0:
            return
        Rb = rzyx(val[0], val[1], val[2]) @ np.ascontiguousarray(Rm.T)
        phi, theta, psi = euler_from_rotation(Rb)
        psi = z[5] + _wrap(psi - z[5])
        y[3] = phi
        y[4] = theta
        y[5] = psi
        att[0] = phi
        att[1] = theta
        att[2] = psi
        for i in range(3, 6):
            hy[i] = 1
    elif kind == K_DVL:
        if vld[0] == 0:
            for i in range(3):
                hv[i] = 0
            return
        if hv[3] != 0 and hv[4] != 0 and hv[5] != 0:
            w = vm[3:6].copy()
        else:
            w = z[9:12].copy()
        v = Rm @ val[:3]
        vm[0] = v[0] - (w[1] * r[2] - w[2] * r[1])
        vm[1] = v[1] - (w[2] * r[0] - w[0] * r[2])
        vm[2] = v[2] - (w[0] * r[1] - w[1] * r[0])
        for i in range(3):
            hv[i] = 1
    elif kind == K_IMU:
        if vld[3] == 0:
            return
        w = Rm @ val[3:6]
        for i in range(3):
            vm[3 + i] = w[i]
            hv[3 + i] = 1


@njit(cache=True)
def _log_innovation(s, j, diag, nf, ni):
    """Append sensor s's latest processed measurement (sample j; diag[s, DG_CODE:]) to its
    innovation log (flushed by ``NavBlock.flush``); a full log sets NAV_WINDOW."""
    b = ni[H_IIL] + s * IL_SIZE
    c = ni[b + IL_CNT]
    if c >= ni[b + IL_CAP]:
        ni[H_STATUS] = NAV_WINDOW
        return
    r = nf[
        ni[H_FILOG] + (ni[b + IL_OFF] + c) * IR_SIZE : ni[H_FILOG]
        + (ni[b + IL_OFF] + c + 1) * IR_SIZE
    ]
    r[IR_J] = j
    r[IR_CODE] = diag[s, DG_CODE]
    r[IR_DIM] = diag[s, DG_DIM]
    r[IR_NIS] = diag[s, DG_INIS]
    for i in range(MV):
        r[IR_Y + i] = diag[s, DG_Y + i]
        r[IR_SY + i] = diag[s, DG_SY + i]
    ni[b + IL_CNT] = c + 1


@njit(cache=True)
def nav_deliver(t, eta, nu, tau, nf, ni, eta_hat, nu_hat, std):
    """A control step at t, before the controller's observation is built: the pending
    measurements with t_avail ≤ t (+1e-9) go to the observer in (t_avail, sensor index, sample)
    order (EKF: its IMU → ``ekf_imu``, the others → ``ekf_measure``; passive: predicted to each
    t_avail with the last applied τ, then updated; truth: nothing); then the estimate at t:
    η̂ (ψ̂ unwrapped against the previous estimate), ν̂ and the 12 1σ (truth: η, ν and zeros;
    passive: NaN std). Returns False if η̂ or ν̂ is not finite (a divergence)."""
    obs = ni[H_OBS]
    ns = ni[H_NS]
    fq = ni[H_FQ]
    sc = nf[ni[H_FSC] : ni[H_FSC] + MV]
    vi = ni[ni[H_ISC] : ni[H_ISC] + MV]
    if obs == OBS_EKF:
        x, P, prm, sens, diag, bx, bP, bt, bu, lt, lval, u, ist, lsnap, ls, lvld = _ekf_views(
            nf, ni
        )
    while True:
        # np.intp: a literal −1 would have numba compile every callee of `best` twice (for the
        # type Literal[int](−1) first, then int64): ≈ 8 s of the first run's compile
        best = np.intp(-1)
        bta = np.inf
        for s in range(ns):
            b = ni[H_ISEN] + s * SI_SIZE
            if ni[b + SI_QCNT] > 0:
                q0 = fq + (ni[b + SI_QOFF] + ni[b + SI_QHEAD]) * QR_SIZE
                ta = nf[q0 + QR_TA]
                if ta <= t + 1e-9 and ta < bta:
                    best = s
                    bta = ta
        if best < 0:
            break
        b = ni[H_ISEN] + best * SI_SIZE
        q0 = fq + (ni[b + SI_QOFF] + ni[b + SI_QHEAD]) * QR_SIZE
        ni[b + SI_QHEAD] = (ni[b + SI_QHEAD] + 1) % ni[b + SI_QCAP]
        ni[b + SI_QCNT] -= 1
        tv = nf[q0 + QR_TV]
        for i in range(MV):
            ok = nf[q0 + QR_VLD + i] != 0.0
            vi[i] = 1 if ok else 0
            sc[i] = nf[q0 + QR_VAL + i] if ok else 0.0
        if obs == OBS_EKF:
            if best == ni[H_IMU]:
                allv = True
                for i in range(6):
                    if vi[i] == 0:
                        allv = False
                if allv:
                    for i in range(6):
                        u[i] = sc[i]
                    ekf_imu(tv, u, x, P, prm, bx, bP, bt, bu, ist)
            elif ni[ni[H_ISEN] + best * SI_SIZE + SI_KIND] != K_IMU:
                j = nf[q0 + QR_J]
                ekf_measure(
                    best, tv, sc, vi, x, P, prm, sens, diag, bx, bP, bt, bu, ist, lt, lsnap, ls,
                    lval, lvld,
                )  # fmt: skip
                _log_innovation(best, j, diag, nf, ni)
        elif obs == OBS_PASSIVE:
            _passive_predict(bta, tau, nf, ni)
            _passive_update(best, sc, vi, nf, ni)
    if obs == OBS_EKF:
        ekf_estimate(x, P, u, prm, eta_hat, nu_hat, std)
    elif obs == OBS_PASSIVE:
        _passive_predict(t, tau, nf, ni)
        o = ni[H_FOBS]
        for i in range(6):
            eta_hat[i] = nf[o + PS_Z + i]
            nu_hat[i] = nf[o + PS_Z + 6 + i]
        for i in range(12):
            std[i] = np.nan
    else:
        for i in range(6):
            eta_hat[i] = eta[i]
            nu_hat[i] = nu[i]
        for i in range(12):
            std[i] = 0.0
    if obs != OBS_TRUTH:
        fe = ni[H_FEST]
        pp = nf[fe + E_PSI]
        eta_hat[5] = pp + _wrap(eta_hat[5] - pp)
        nf[fe + E_PSI] = eta_hat[5]
    for i in range(6):
        if not (math.isfinite(eta_hat[i]) and math.isfinite(nu_hat[i])):
            return False
    return True


@njit(cache=True)
def nav_nees(eta, nu, nf, ni):
    """The EKF's 9-state NEES of the truth (η, ν): δxᵀ P₉⁻¹ δx with δx = [p − p̂, R v − v̂ (NED),
    Log(R̂ᵀR)] (observers.EKF.error_state); NaN for other observers."""
    if ni[H_OBS] != OBS_EKF:
        return np.nan
    x, P, prm, sens, diag, bx, bP, bt, bu, lt, lval, u, ist, lsnap, ls, lvld = _ekf_views(nf, ni)
    from_q = rotation_from_quat(x[6:10])
    Rt = rzyx(eta[3], eta[4], eta[5])
    dR = from_q.T @ Rt
    c = 0.5 * (dR[0, 0] + dR[1, 1] + dR[2, 2] - 1.0)
    ang = math.acos(max(-1.0, min(1.0, c)))
    f = 0.5 if ang < 1e-8 else ang / (2.0 * math.sin(ang))
    e = np.empty(9)
    v = Rt @ nu[:3]
    for i in range(3):
        e[i] = eta[i] - x[i]
        e[3 + i] = v[i] - x[3 + i]
    e[6] = (dR[2, 1] - dR[1, 2]) * f
    e[7] = (dR[0, 2] - dR[2, 0]) * f
    e[8] = (dR[1, 0] - dR[0, 1]) * f
    # δxᵀ P₉⁻¹ δx = |L⁻¹ δx|² with P₉ = L Lᵀ (Cholesky, scalar loops: every control step, where a
    # LAPACK solve on a copy cost ≈ 2 µs); NaN if P₉ is not positive definite
    Lc = np.empty((9, 9))
    acc = 0.0
    for i in range(9):
        for j in range(i + 1):
            s = P[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            if i == j:
                if not s > 0.0:
                    return np.nan
                Lc[i, i] = math.sqrt(s)
            else:
                Lc[i, j] = s / Lc[j, j]
        y = e[i]
        for k in range(i):
            y -= Lc[i, k] * e[k]
        e[i] = y / Lc[i, i]  # forward substitution in place: e ← L⁻¹ δx
        acc += e[i] * e[i]
    return acc
