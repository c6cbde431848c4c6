"""Independent NumPy oracles of the navigation's compiled code (tests only; nothing in a run
calls them): ``measure`` (the sensors' physics, vectorised over the samples: least squares by
``numpy.linalg.lstsq`` where the kernel solves the normal equations), ``EKFReference`` (the ESKF on
a rotation matrix with dense F P Fᵀ and Python lists for the delay buffer, fusing with the kinds'
textbook models ``kinds.SensorKind.h/H/R``) and ``PassiveReference`` (the passive observer's
equations in NumPy). ``observers.make_observer(name, engine="python")`` returns the observers.
"""

from __future__ import annotations

import math

import numpy as np

from uvdp_mj.navigation.kinds import KIND, Nominal, wrap
from uvdp_mj.navigation.observers import (
    DG_ACC,
    DG_CODE,
    DG_DIM,
    DG_INIS,
    DG_NIS,
    DG_NREJ,
    DG_SY,
    DG_Y,
    EKF,
    I_NB,
    MV,
    NE,
    P_DELAY,
    P_G,
    P_RMI,
    P_SBA,
    P_SBG,
    P_SBPSI,
    P_SF,
    P_SG,
    P_TA,
    P_TG,
    P_TPSI,
    S_GATE,
    Observer,
    _pad,
    passive_gains,
)
from uvdp_mj.navigation.sensors import Errors, G, Measurements, Seabed, SensorSpec
from uvdp_mj.navigation.spec import euler_zyx, janus_directions, rot_zyx
from uvdp_mj.physics.kinematics import euler_from_rotation, tzyx


# ==================================================================================================
# the sensors' physics, vectorised
# ==================================================================================================
def _cross(a, b):
    return np.cross(a, b)


def measure(
    spec: SensorSpec,
    t: np.ndarray,
    eta: np.ndarray,
    nu: np.ndarray,
    nu_dot: np.ndarray,
    err: Errors,
    seabed: Seabed | None = None,
) -> Measurements:
    """The physics of one sensor at its n sample instants (rows of t, η, ν, ν̇) with errors ``err``."""
    n = len(t)
    R = rot_zyx(eta[:, 3], eta[:, 4], eta[:, 5])  # (n,3,3) body → NED
    Rm = spec.R_m
    r = spec.position
    v_b = nu[:, :3]
    w_b = nu[:, 3:]
    # NED position of the sensor
    p_s = eta[:, :3] + np.einsum("nij,j->ni", R, r)
    extra: dict = {"outlier": err.outlier.copy(), "dropout": err.dropped.copy(), "bias": err.bias}
    # an outage loses the sample like a dropout of every channel (no random draw)
    outage = spec.in_outage(t)
    lost = err.dropped | outage[:, None]
    extra["outage"] = outage
    t_avail = t + spec.latency
    if spec.kind == "usbl":
        rel = p_s - spec.transceiver
        rng_ = np.linalg.norm(rel, axis=1)
        value = p_s + spec.noise[0] * rng_[:, None] * err.normals + err.bias + err.outlier_vec
        valid = np.repeat(~lost[:, :1], 3, axis=1)
        t_avail = t + 2.0 * rng_ / spec.sound_speed + spec.latency
        extra["slant_range"] = rng_
    elif spec.kind == "depth":
        value = p_s[:, 2:3] + spec.noise[0] * err.normals + err.bias + err.outlier_vec
        valid = ~lost[:, :1]
    elif spec.kind == "gps":
        value = p_s[:, :2] + spec.noise[0] * err.normals + err.bias + err.outlier_vec
        ok = (p_s[:, 2] <= spec.surface_depth) & ~lost[:, 0]
        valid = np.repeat(ok[:, None], 2, axis=1)
    elif spec.kind == "ahrs":
        Rs = R @ Rm
        ang = euler_zyx(Rs) + spec.noise * err.normals + err.bias + err.outlier_vec
        ang = ang - 2.0 * np.pi * np.ceil((ang - np.pi) / (2.0 * np.pi))  # wrap to (−π, π]
        value = ang
        valid = np.repeat(~lost[:, :1], 3, axis=1)
    elif spec.kind == "imu":
        a_b = nu_dot[:, :3] + _cross(w_b, v_b)  # body-frame components of the origin's acceleration
        wd = nu_dot[:, 3:]
        a_b = (
            a_b
            + _cross(wd, np.broadcast_to(r, wd.shape))
            + _cross(w_b, _cross(w_b, np.broadcast_to(r, w_b.shape)))
        )
        g_b = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, G]))  # Rᵀ g
        f = (a_b - g_b) @ Rm  # R_mᵀ (·) as row vectors
        w = w_b @ Rm
        value = np.hstack([f, w])
        value = value + np.repeat(spec.noise, 3) * err.normals + err.bias + err.outlier_vec
        valid = np.repeat(~lost[:, :1], 6, axis=1)
    elif spec.kind == "dvl":
        assert seabed is not None
        v_s = (v_b + _cross(w_b, np.broadcast_to(r, w_b.shape))) @ Rm  # sensor frame
        D = janus_directions(spec.beam_angle)  # (4,3) sensor frame
        dirs_ned = np.einsum("nij,jk,bk->nbi", R, Rm, D)  # (n,4,3)
        gx, gy = seabed.gradient()
        zb = seabed.z_at(p_s[:, 0], p_s[:, 1])
        # ray p + s d meets z = depth + gx x + gy y  ⇒  s = (z_b(p) − p_z) / (d_z − gx d_x − gy d_y)
        den = dirs_ned[:, :, 2] - gx * dirs_ned[:, :, 0] - gy * dirs_ned[:, :, 1]
        num = (zb - p_s[:, 2])[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            srange = np.where(den > 1e-12, num / den, np.inf)
        geom = (srange >= spec.min_range) & (srange <= spec.max_range) & (num > 0)
        lock = geom & ~lost
        speed = np.linalg.norm(v_s, axis=1)
        sig_b = spec.noise[0] * speed + spec.noise[1]
        b = v_s @ D.T + sig_b[:, None] * err.normals  # (n,4) beam velocities
        vel = np.full((n, 3), np.nan)
        nlock = lock.sum(axis=1)
        for j in np.nonzero(nlock >= 3)[0]:
            A = D[lock[j]]
            vel[j] = np.linalg.lstsq(A, b[j, lock[j]], rcond=None)[0]
        vel = vel + err.bias + err.outlier_vec
        alt = np.full(n, np.nan)
        vert = np.where(lock, srange * dirs_ned[:, :, 2], 0.0)
        has = nlock >= 1
        alt[has] = vert[has].sum(axis=1) / nlock[has]
        rr = np.where(lock, srange, np.nan)
        value = np.hstack([vel, alt[:, None], rr])
        valid = np.hstack([np.repeat((nlock >= 3)[:, None], 3, axis=1), has[:, None], lock])
        extra["lock"] = lock
        extra["slant_range_true"] = srange
        extra["beam_sigma"] = sig_b
    else:  # pragma: no cover - parse_sensor rejects it
        raise ValueError(spec.kind)
    value = np.where(valid, value, np.nan)
    return Measurements(spec.name, spec.kind, t.copy(), t_avail, value, valid, extra)


# ==================================================================================================
# the observers
# ==================================================================================================
class EKFReference(EKF):
    """The EKF in plain NumPy (rotation matrix, Python lists for the buffer): the reference the
    kernel is held equal to. Same parameters and tables as ``EKF``."""

    def reset(self, vehicle, sensors, params=None, rng=None):
        super().reset(vehicle, sensors, params, rng)
        from uvdp_mj.physics.kinematics import rotation_from_quat as rq

        self.p = self.x[:3].copy()
        self.v = self.x[3:6].copy()
        self.R = np.asarray(rq.py_func(self.x[6:10]))
        self.ba = self.x[10:13].copy()
        self.bg = self.x[13:16].copy()
        self.bpsi = float(self.x[16])
        self.snaps = []  # list of dicts: t, state, P, u, meas (list of (s, value, valid))
        self.window = self.ist[I_NB]
        self.n_replays = 0
        return self

    # -- state packing --
    def _state(self):
        return (
            self.p.copy(),
            self.v.copy(),
            self.R.copy(),
            self.ba.copy(),
            self.bg.copy(),
            self.bpsi,
        )

    def _set(self, st):
        self.p, self.v, self.R, self.ba, self.bg, self.bpsi = (
            st[0].copy(), st[1].copy(), st[2].copy(), st[3].copy(), st[4].copy(), st[5],
        )  # fmt: skip

    @staticmethod
    def _S(a):
        return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])

    def _Exp(self, th):
        n = np.linalg.norm(th)
        K = self._S(th)
        if n < 1e-12:
            return np.eye(3) + K
        return np.eye(3) + np.sin(n) / n * K + (1 - np.cos(n)) / n**2 * (K @ K)

    def _prop(self, u, dt):
        prm = self.prm
        Rmi = prm[P_RMI : P_RMI + 9].copy().reshape(3, 3)
        f = Rmi @ u[:3] - self.ba
        w = Rmi @ u[3:] - self.bg
        R = self.R
        a = R @ f + np.array([0.0, 0.0, prm[P_G]])
        self.p = self.p + self.v * dt + 0.5 * a * dt * dt
        self.v = self.v + a * dt
        E = self._Exp(w * dt)
        self.R = R @ E
        Z, I3 = np.zeros((3, 3)), np.eye(3)

        def bq(sig, tau):
            if np.isinf(tau):
                return sig**2 * dt, 1.0
            e = np.exp(-dt / tau)
            return sig**2 * (1 - e * e), e

        qa, ea = zip(*[bq(prm[P_SBA + i], prm[P_TA]) for i in range(3)], strict=True)
        qg, eg = zip(*[bq(prm[P_SBG + i], prm[P_TG]) for i in range(3)], strict=True)
        qp, ep = bq(prm[P_SBPSI], prm[P_TPSI])
        RS = R @ self._S(f)
        F = np.block(
            [
                [I3, I3 * dt, -0.5 * RS * dt**2, -0.5 * R * dt**2, Z, np.zeros((3, 1))],
                [Z, I3, -RS * dt, -R * dt, Z, np.zeros((3, 1))],
                [Z, Z, self._Exp(w * dt).T, Z, -I3 * dt, np.zeros((3, 1))],
                [Z, Z, Z, np.diag(ea), Z, np.zeros((3, 1))],
                [Z, Z, Z, Z, np.diag(eg), np.zeros((3, 1))],
                [np.zeros((1, 15)), np.array([[ep]])],
            ]
        )
        sf2, sg2 = prm[P_SF] ** 2, prm[P_SG] ** 2
        Gn = np.vstack([-0.5 * dt * dt * I3, -dt * I3])  # position/velocity from the accel noise
        Q = np.zeros((NE, NE))
        Q[:6, :6] = Gn @ Gn.T * sf2
        Q[6:9, 6:9] = I3 * dt * dt * sg2
        Q[9:12, 9:12] = np.diag(qa)
        Q[12:15, 12:15] = np.diag(qg)
        Q[15, 15] = qp
        self.ba = self.ba * np.array(ea)
        self.bg = self.bg * np.array(eg)
        self.bpsi = self.bpsi * ep
        Pn = F @ self.P @ F.T + Q
        self.P = 0.5 * (Pn + Pn.T)

    def _model(self, s, value, valid, u):
        """(y, H, R) of sensor s's sample by its kind's textbook model (``kinds.SensorKind``:
        h, H, R on the rotation-matrix state); None when there is nothing to fuse."""
        sn = self.sensors[s]
        kind = KIND[sn.kind]
        if kind.h is None or not valid[0]:
            return None
        X = Nominal(self.p, self.v, self.R, self.ba, self.bg, self.bpsi)
        Rmi = self.prm[P_RMI : P_RMI + 9].reshape(3, 3)
        w = Rmi @ u[3:]  # the IMU's body rate (before the gyro bias)
        m = kind.innovation_dim
        y = value[:m] - kind.h(sn, X, w)
        if sn.kind == "ahrs":
            y = wrap(y)
        return y, kind.H(sn, X, w), kind.R(sn, X, w, np.asarray(valid[4:8], bool))

    def _fuse(self, s, value, valid, u):
        mod = self._model(s, value, valid, u)
        if mod is None:
            self.diag[s, DG_DIM] = 0
            self.diag[s, DG_INIS:] = np.nan
            return -1
        y, H, Rn = mod
        S = H @ self.P @ H.T + Rn
        nis = float(y @ np.linalg.solve(S, y))
        m = len(y)
        d = self.diag[s]
        d[DG_NIS] = nis
        d[DG_DIM], d[DG_INIS] = m, nis
        d[DG_Y : DG_Y + MV] = np.nan
        d[DG_SY : DG_SY + MV] = np.nan
        d[DG_Y : DG_Y + m] = y
        d[DG_SY : DG_SY + m] = np.sqrt(np.maximum(np.diag(S), 0.0))
        if nis > self.sens[s, S_GATE]:
            d[DG_ACC] = 0.0
            d[DG_NREJ] += 1
            return 0
        d[DG_ACC] = 1.0
        K = np.linalg.solve(S, H @ self.P).T  # P Hᵀ S⁻¹ (S, P symmetric)
        dx = K @ y
        A = np.eye(NE) - K @ H
        Pn = A @ self.P @ A.T + K @ Rn @ K.T
        self.p = self.p + dx[:3]
        self.v = self.v + dx[3:6]
        self.R = self.R @ self._Exp(dx[6:9])
        self.ba = self.ba + dx[9:12]
        self.bg = self.bg + dx[12:15]
        self.bpsi = self.bpsi + dx[15]
        Gr = np.eye(NE)
        Gr[6:9, 6:9] -= self._S(0.5 * dx[6:9])
        Pn = Gr @ Pn @ Gr.T
        self.P = 0.5 * (Pn + Pn.T)
        return 1

    def update(self, sensor_index, measurement):
        tv, value, valid = measurement
        tv = float(tv)
        if sensor_index == self.imu_index:
            valid = np.asarray(valid, bool)
            if not valid.all():
                return -1
            u = np.asarray(value, float).copy()
            if self.snaps:
                last = self.snaps[-1]
                self._prop(last["u"], tv - last["t"])
            self.snaps.append(
                {"t": tv, "state": self._state(), "P": self.P.copy(), "u": u, "meas": []}
            )
            if len(self.snaps) > self.window:
                self.snaps.pop(0)
            self.u = u
            return 1
        if self.sensors[sensor_index].kind == "imu":
            return -1
        value, valid = _pad(value, valid)
        code = self._measure(sensor_index, tv, value, valid)
        self.diag[sensor_index, DG_CODE] = code
        return code

    def _measure(self, sensor_index, tv, value, valid):
        if not self.snaps:
            return self._fuse(sensor_index, value, valid, np.zeros(6))
        j = len(self.snaps) - 1
        if self.prm[P_DELAY] > 0.5:
            while j > 0 and self.snaps[j]["t"] > tv + 1e-9:
                j -= 1
            if self.snaps[j]["t"] > tv + 1e-9:
                self.diag[sensor_index, DG_DIM] = 0
                self.diag[sensor_index, DG_INIS:] = np.nan
                return -2
        item = (sensor_index, value, valid)
        if j == len(self.snaps) - 1:
            self.snaps[j]["meas"].append(item)
            return self._fuse(sensor_index, value, valid, self.snaps[j]["u"])
        self.n_replays += 1
        sn = self.snaps[j]
        self._set(sn["state"])
        self.P = sn["P"].copy()
        for m in sn["meas"]:
            self._fuse(m[0], m[1], m[2], sn["u"])
        code = self._fuse(sensor_index, value, valid, sn["u"])
        mine = self.diag[sensor_index, DG_DIM:].copy()  # its innovation, not a re-fuse's
        sn["meas"].append(item)
        for i in range(j + 1, len(self.snaps)):
            prev, cur = self.snaps[i - 1], self.snaps[i]
            self._prop(prev["u"], cur["t"] - prev["t"])
            cur["state"] = self._state()
            cur["P"] = self.P.copy()
            for m in cur["meas"]:
                self._fuse(m[0], m[1], m[2], cur["u"])
        self.diag[sensor_index, DG_DIM:] = mine
        return code

    def estimate(self):
        R = self.R
        th = np.array(euler_from_rotation.py_func(R))
        vb = R.T @ self.v
        Rmi = self.prm[P_RMI : P_RMI + 9].reshape(3, 3)
        w = Rmi @ self.u[3:] - self.bg
        T = np.asarray(tzyx.py_func(th[0], th[1]))
        Gm = np.zeros((12, NE))
        Gm[:3, :3] = np.eye(3)
        Gm[3:6, 6:9] = T
        Gm[6:9, 3:6] = R.T
        Gm[6:9, 6:9] = self._S(vb)
        Gm[9:12, 12:15] = -np.eye(3)
        C = Gm @ self.P @ Gm.T
        var = np.diag(C).copy()
        var[9:] += self.prm[P_SG] ** 2
        return np.concatenate([self.p, th]), np.concatenate([vb, w]), np.sqrt(np.maximum(var, 0.0))

    def error_state(self, eta, nu):
        from uvdp_mj.physics.kinematics import quat_from_euler

        self.x[:3], self.x[3:6] = self.p, self.v
        th = euler_from_rotation.py_func(self.R)
        self.x[6:10] = quat_from_euler.py_func(*th)
        self.P = np.asarray(self.P)
        return super().error_state(eta, nu)


class PassiveReference(Observer):
    """The passive observer in plain NumPy, written from ``observers``' docstring (the oracle the
    loop's kernels are held equal to): its own RK4 of the observer equations with J, J⁻¹ by a
    linear solve and g(η) written out, its own held measurements and lever-arm compensation. The
    gains are the same rule's (``observers.passive_gains``: a design input, not the filter)."""

    name = "passive"

    def reset(self, vehicle, sensors, params=None, rng=None):
        params = dict(params or {})
        self.sensors = tuple(sensors)
        self.K2, self.K4, self.K3, self.Kv, self.omega = passive_gains(vehicle, sensors, params)
        self.M_inv = np.linalg.inv(vehicle.M_RB + vehicle.M_A)
        self.Dl = np.asarray(vehicle.D_l, float).copy()
        self.Tb = float(params.get("bias_time_constant", 1000.0))
        self.max_step = float(params.get("max_step", 0.01))
        self.W, self.B = float(vehicle.weight), float(vehicle.buoyancy)
        self.r_g = np.asarray(vehicle.r_g, float).copy()
        self.r_b = np.asarray(vehicle.r_b, float).copy()
        self.z = np.zeros(18)
        self.z[:6] = np.asarray(params.get("initial_eta", np.zeros(6)), float)
        self.z[6:12] = np.asarray(params.get("initial_nu", np.zeros(6)), float)
        self.y = np.zeros(6)  # the held pose measurement and which DOFs have one
        self.hy = np.zeros(6, dtype=bool)
        self.vm = np.zeros(6)  # the held velocity measurement (DVL linear, gyro angular)
        self.hv = np.zeros(6, dtype=bool)
        self.att = np.zeros(3)  # the latest AHRS attitude of the body (for the lever arms)
        self.depth_sensor = any(s.kind == "depth" for s in self.sensors)
        self.t = None
        return self

    def predict(self, t, tau=None):
        """RK4 from the last time to t in ⌈T / max_step⌉ equal sub-steps, τ and the held
        measurements constant (the first call only sets the time)."""
        tau = np.zeros(6) if tau is None else np.asarray(tau, float)
        if self.t is None:
            self.t = float(t)
            return
        T = float(t) - self.t
        if T <= 0:
            return
        n = max(1, int(math.ceil(T / self.max_step - 1e-9)))
        for _ in range(n):
            self._step(T / n, tau)
        self.t = float(t)

    def update(self, sensor_index, measurement):
        """Hold the body's pose / velocity implied by one sample (the sensor's lever arm r and
        mounting R_m removed with the latest attitude: the AHRS's once all three angles are held,
        else the estimate's)."""
        _, value, valid = measurement
        s = self.sensors[sensor_index]
        value = np.asarray(value, float)
        valid = np.asarray(valid, bool)
        att = self.att if self.hy[3:].all() else self.z[3:6]
        lever = rot_zyx(*att) @ s.position  # NED offset of the sensor from the body origin
        if s.kind in ("usbl", "gps", "depth"):
            if not valid[0]:
                return
            axes = {"usbl": (0, 1, 2), "gps": (0, 1), "depth": (2,)}[s.kind]
            for j, ax in enumerate(axes):
                if s.kind == "usbl" and ax == 2 and self.depth_sensor:
                    continue  # z from the depth sensor when there is one
                self.y[ax] = value[j] - lever[ax]
                self.hy[ax] = True
        elif s.kind == "ahrs":
            if not valid[0]:
                return
            th = euler_zyx(rot_zyx(*value[:3]) @ s.R_m.T)  # body attitude: R_s R_mᵀ
            th[2] = self.z[5] + wrap(th[2] - self.z[5])  # heading continuous with the estimate
            self.y[3:] = th
            self.hy[3:] = True
            self.att = th.copy()
        elif s.kind == "dvl":
            if not valid[0]:
                self.hv[:3] = False  # no bottom lock: the velocity is no longer held
                return
            w = self.vm[3:] if self.hv[3:].all() else self.z[9:12]
            self.vm[:3] = s.R_m @ value[:3] - np.cross(w, s.position)
            self.hv[:3] = True
        elif s.kind == "imu":
            if not valid[3]:
                return
            self.vm[3:] = s.R_m @ value[3:6]
            self.hv[3:] = True

    def estimate(self):
        return self.z[:6].copy(), self.z[6:12].copy(), np.full(12, np.nan)

    def _rhs(self, z, tau):
        eta, nu, b = z[:6], z[6:12], z[12:]
        J = np.zeros((6, 6))
        J[:3, :3] = rot_zyx(*eta[3:6])
        ph, th = eta[3], eta[4]
        J[3:, 3:] = [
            [1, np.sin(ph) * np.tan(th), np.cos(ph) * np.tan(th)],
            [0, np.cos(ph), -np.sin(ph)],
            [0, np.sin(ph) / np.cos(th), np.cos(ph) / np.cos(th)],
        ]
        yt = np.where(self.hy, self.y - eta, 0.0)
        yt[3:] = np.where(self.hy[3:], (yt[3:] + np.pi) % (2 * np.pi) - np.pi, 0.0)
        zeta = np.linalg.solve(J, yt)
        R = J[:3, :3]
        fg = R.T @ np.array([0, 0, self.W])
        fb = -R.T @ np.array([0, 0, self.B])
        g = -np.concatenate([fg + fb, np.cross(self.r_g, fg) + np.cross(self.r_b, fb)])
        vt = np.where(self.hv, self.vm - nu, 0.0)
        force = -self.Dl * nu - g + tau + J.T @ b + self.K4 @ zeta + self.Kv @ vt
        return np.concatenate(
            [
                J @ nu + J @ self.K2 @ zeta,
                self.M_inv @ force,
                -b / self.Tb + np.linalg.solve(J.T, self.K3 @ zeta),
            ]
        )

    def _step(self, dt, tau):
        z = self.z
        k1 = self._rhs(z, tau)
        k2 = self._rhs(z + 0.5 * dt * k1, tau)
        k3 = self._rhs(z + 0.5 * dt * k2, tau)
        k4 = self._rhs(z + dt * k3, tau)
        self.z = z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
