"""The navigation block of the closed loop: the flat arrays ``nf`` (float64) and ``ni`` (int64)
that ``loopkernels.nav_sample`` / ``nav_deliver`` read, their error windows and measurement logs.

Usage (what the loop's wiring calls)::

    blk = NavBlock.build(specs, "ekf", params, vehicle, h, duration, rng_nav,
                         seabed=seabed, control_period=Tc, chunk_steps=CHUNK)
    for blk.notes: print each (a rounded sampling period)
    per chunk [k0, k_end]:   blk.refill(k0, k_end)          (flushes the logs of the last chunk)
    per physics step k:      nav_sample(k, k*h, η, ν, ν̇, blk.nf, blk.ni)       (after ν̇ is known)
    per control step:        ok = nav_deliver(t, η, ν, τ_applied, blk.nf, blk.ni, η̂, ν̂, σ12)
    at the end:              blk.flush(); blk.tables() → one Measurements per sensor

Rules (one line each, naming the key, ``UvdpInputError``):

- at most ``MAX_SENSORS`` (16) sensors (``navigation.sensors``);
- a sensor is sampled every p = round(1 / (rate · h)) physics steps, at steps 0, p, 2p, …
  (t_valid = k·h). A rate above 1/h (p < 1) is an error (``navigation.sensors[i].rate``); a
  period that is not a whole number of steps (|1/(rate·h) − p| > 1e-9·p) is rounded to p and the
  sensor runs at 1/(p·h) Hz (its bias process too), with a note in ``notes`` saying so;
- the observer is ``truth`` | ``ekf`` | ``passive`` (``navigation.observer``).

A sample taken at step k (after ν̇(t_k)) reaches the observer at the first ``nav_deliver`` after
it whose t ≥ t_avail: with the loop's order (deliver before the controller, sample after the
physics) a zero-latency sample at a control step waits for the next control step.

Draws: ``rng`` → ``rng.spawn(2)`` = (sensors, observer); the sensors' child → one
``sensors.ErrorStream`` per sensor (``sensors.error_streams``), so the errors are identical
whether the windows are refilled per chunk or drawn at once (``sensors.generate_streamed`` with
the same child gives the offline tables of the same run).

Queues: per sensor a FIFO ring of ceil(rate · (latency + acoustic + control period + h)) + 2
items, the acoustic time of a USBL bounded by 2 · ``USBL_MAX_RANGE`` / c (4000 m); a full queue
drops the sample and sets ni[H_STATUS] = NAV_QUEUE (the wiring reports it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.navigation import loopkernels as lk
from uvdp_mj.navigation.kernels import DG_SIZE, I_NB, I_NL, MV
from uvdp_mj.navigation.kinds import (  # noqa: F401 (re-exported: their former home)
    GATE_NOT_PROCESSED,
    INNOVATION_DIM,
    KIND,
    innovation_columns,
)
from uvdp_mj.navigation.layout import Regions
from uvdp_mj.navigation.observers import EKF, Passive
from uvdp_mj.navigation.sensors import (
    ER_SIZE,
    SP_SIZE,
    Measurements,
    _replace,
    error_rows,
    error_streams,
    seabed_row,
    spec_row,
)

MAX_SENSORS = 16
USBL_MAX_RANGE = 4000.0  # m: bounds the acoustic delay when sizing the USBL's queue
OBSERVER_CODES = {"truth": lk.OBS_TRUTH, "ekf": lk.OBS_EKF, "passive": lk.OBS_PASSIVE}


def sensor_geometry(s) -> dict:
    """What a drawing needs of a sensor's mounting (body FRD): position (m), R_m (3 × 3, row-major),
    and for a DVL its beam angle (rad) and the largest range of a lock (m); for a USBL its
    transceiver (m, world NED)."""
    g = {"position": [float(v) for v in s.position],
         "R_m": [float(v) for v in np.asarray(s.R_m, float).ravel()]}  # fmt: skip
    if s.kind == "dvl":
        g["beam_angle"] = float(s.beam_angle)
        g["max_range"] = float(s.max_range)
    if s.kind == "usbl":
        g["transceiver"] = [float(v) for v in s.transceiver]
    return g


def sampling_period(rate: float, h: float, key: str) -> tuple[int, str | None]:
    """(p, note): the period in physics steps by the rule of the module docstring."""
    exact = 1.0 / (rate * h)
    if not exact < 2.0**62:  # a rate too low for any run (the schema's floor is 1e-4 Hz)
        raise UvdpInputError(f"{key}: {rate:g} Hz is too slow to sample (at least 1e-4 Hz)")
    if exact < 1.0 - 1e-9:
        raise UvdpInputError(
            f"{key}: {rate:g} Hz is faster than the physics step (at most 1/h = {1.0 / h:g} Hz)"
        )
    p = max(1, int(round(exact)))
    if abs(exact - p) > 1e-9 * p:
        return p, (
            f"{key}: {rate:g} Hz is {exact:.6g} physics steps of {h:g} s; sampled every {p} "
            f"steps ({1.0 / (p * h):.6g} Hz)"
        )
    return p, None


@dataclass
class _ObsBlock:
    """An observer's part of the block: its floats and integers, and the EKF's buffer sizes."""

    nf: np.ndarray
    ni: np.ndarray
    nb: int = 0
    nl: int = 0


def _sampled_specs(specs, h, path):
    """(specs at their effective rates, periods in physics steps, notes) by ``sampling_period``."""
    periods, notes, eff = [], [], []
    for i, s in enumerate(specs):
        p, note = sampling_period(s.rate, h, f"{path}.sensors[{i}].rate")
        periods.append(p)
        if note:
            notes.append(note)
            s = _replace(s, rate=1.0 / (p * h))
        eff.append(s)
    return tuple(eff), periods, notes


def _capacities(specs, periods, h, duration, control_period, chunk_steps):
    """Per sensor: its error window / log rows (one chunk's samples, at most the run's: steps
    k0 … k_end inclusive) and its pending queue (latency + acoustic time + a control period)."""
    n_steps = int(round(float(duration) / h))
    caps = [min(chunk_steps, n_steps) // p + 2 for p in periods]
    qcaps = []
    for s in specs:
        wait = s.latency + control_period + h
        if s.kind == "usbl":
            wait += 2.0 * USBL_MAX_RANGE / s.sound_speed
        qcaps.append(int(math.ceil(wait * s.rate)) + 2)
    return caps, qcaps


def _observer_block(observer, vehicle, specs, params, rng_obs) -> _ObsBlock:
    """The observer's arrays, built by its Python class (the same one the offline replay uses)."""
    if observer == "truth":
        return _ObsBlock(np.zeros(0), np.zeros(0, dtype=np.int64))
    try:
        obs = (EKF if observer == "ekf" else Passive)().reset(vehicle, specs, params, rng_obs)
    except ValueError as e:
        raise UvdpInputError(str(e)) from None
    if observer == "passive":
        o = int(obs.ni[lk.H_IOBS])
        return _ObsBlock(obs.floats.copy(), obs.ni[o : o + lk.PI_SIZE].copy())
    nb, nl = int(obs.ist[I_NB]), int(obs.ist[I_NL])
    fo, fsize = lk.ekf_float_offsets(len(specs), nb, nl)
    io, isize = lk.ekf_int_offsets(nl)
    nf = np.zeros(fsize)
    ni = np.zeros(isize, dtype=np.int64)
    for name, _ in lk.EKF_FLOATS:
        a = np.ravel(getattr(obs, name))
        nf[fo[name] : fo[name] + a.size] = a
    for name, _ in lk.EKF_INTS:
        a = np.ravel(getattr(obs, name)).astype(np.int64)
        ni[io[name] : io[name] + a.size] = a
    return _ObsBlock(nf, ni, nb, nl)


def _fill_header(ni, fr, ir, observer, specs, obs):
    """ni's header (lk.H_*): the observer, the counts and every region's offset."""
    H = {
        lk.H_OBS: OBSERVER_CODES[observer], lk.H_NS: len(specs), lk.H_NB: obs.nb,
        lk.H_NL: obs.nl, lk.H_FSP: fr["sp"], lk.H_FSB: fr["sb"], lk.H_FEW: fr["ew"],
        lk.H_FQ: fr["q"], lk.H_FLOG: fr["log"], lk.H_FSC: fr["sc"], lk.H_FEST: fr["est"],
        lk.H_FOBS: fr["obs"], lk.H_ISEN: ir["sen"], lk.H_ISC: ir["sc"], lk.H_IOBS: ir["obs"],
        lk.H_NEXT: 0, lk.H_FILOG: fr["ilog"], lk.H_IIL: ir["il"],
        lk.H_HAS_DEPTH: int(any(s.kind == "depth" for s in specs)),
    }  # fmt: skip
    for k, v in H.items():
        ni[k] = v
    imu = [i for i, s in enumerate(specs) if s.kind == "imu"]
    ni[lk.H_IMU] = imu[0] if imu else -1


def _fill_sensors(nf, ni, fr, ir, specs, periods, caps, qcaps, icaps, seabed):
    """The sensors' spec rows, the seabed row, and each sensor's integer entry (its kind code,
    period, window, queue) and innovation-log entry."""
    for i, s in enumerate(specs):
        nf[fr["sp"] + i * SP_SIZE : fr["sp"] + (i + 1) * SP_SIZE] = spec_row(s)
    nf[fr["sb"] : fr["sb"] + 3] = seabed_row(seabed)
    ew0 = q0 = il0 = 0
    for i, s in enumerate(specs):
        b = ir["sen"] + i * lk.SI_SIZE
        ni[b + lk.SI_KIND] = KIND[s.kind].code
        ni[b + lk.SI_PERIOD] = periods[i]
        ni[b + lk.SI_EWOFF] = ew0
        ni[b + lk.SI_CAP] = caps[i]
        ni[b + lk.SI_QOFF] = q0
        ni[b + lk.SI_QCAP] = qcaps[i]
        ew0 += caps[i]
        q0 += qcaps[i]
        b = ir["il"] + i * lk.IL_SIZE
        ni[b + lk.IL_OFF] = il0
        ni[b + lk.IL_CAP] = icaps[i]
        il0 += icaps[i]


@dataclass
class NavBlock:
    """The loop's navigation arrays (module docstring) and their Python side."""

    nf: np.ndarray
    ni: np.ndarray
    specs: tuple
    observer: str
    h: float
    streams: list
    notes: list = field(default_factory=list)
    logs: list = field(default_factory=list)  # per sensor: list of (n, LR_SIZE) arrays
    ilogs: list = field(default_factory=list)  # per sensor: list of (n, IR_SIZE) arrays (EKF)

    # ---------------------------------------------------------------------------------------
    @classmethod
    def empty(cls, h: float = 1.0) -> NavBlock:
        """No navigation: the truth observer, no sensors (size-1 float placeholder)."""
        ni = np.zeros(lk.H_SIZE + 1, dtype=np.int64)
        ni[lk.H_OBS] = lk.OBS_TRUTH
        ni[lk.H_NEXT] = np.iinfo(np.int64).max
        ni[lk.H_IMU] = -1
        return cls(nf=np.zeros(1), ni=ni, specs=(), observer="truth", h=h, streams=[])

    @classmethod
    def build(
        cls, specs, observer, params, vehicle, h, duration, rng, *, seabed=None,
        control_period=None, chunk_steps=5000, path="navigation",
    ):  # fmt: skip
        """Allocate and fill the block (module docstring); bad input → UvdpInputError.

        specs: parsed ``SensorSpec`` tuple; observer: ``truth`` | ``ekf`` | ``passive``; params:
        ``[navigation.params]`` plus ``initial_eta`` / ``initial_nu`` (the observer's start);
        vehicle: the nominal ``VehicleDescription`` (passive); h: physics step (s); duration (s);
        rng: the run's navigation Generator; control_period (s, sizes the queues); chunk_steps:
        the most physics steps between two ``refill`` calls."""
        specs = tuple(specs)
        params = dict(params or {})
        if observer not in OBSERVER_CODES:
            raise UvdpInputError(
                f"{path}.observer: {observer!r} has no compiled kernel "
                f"(one of {', '.join(OBSERVER_CODES)})"
            )
        if len(specs) > MAX_SENSORS:
            raise UvdpInputError(
                f"{path}.sensors: at most {MAX_SENSORS} sensors in the loop, got {len(specs)}"
            )
        if not specs and observer == "truth":
            return cls.empty(h)
        control_period = h if control_period is None else float(control_period)
        specs, periods, notes = _sampled_specs(specs, h, path)
        rng_sensors, rng_obs = rng.spawn(2)
        caps, qcaps = _capacities(specs, periods, h, duration, control_period, chunk_steps)
        params.setdefault("initial_eta", np.zeros(6))
        params.setdefault("initial_nu", np.zeros(6))
        obs = _observer_block(observer, vehicle, specs, params, rng_obs)
        # the EKF's innovation log: a chunk delivers at most its own samples and those queued
        icaps = [
            (c + q) if observer == "ekf" and KIND[s.kind].innovation_dim else 0
            for c, q, s in zip(caps, qcaps, specs, strict=True)
        ]
        ns = len(specs)
        fr = Regions()
        for name, size in (
            ("sp", ns * SP_SIZE), ("sb", 3), ("ew", sum(caps) * ER_SIZE),
            ("q", sum(qcaps) * lk.QR_SIZE), ("log", sum(caps) * lk.LR_SIZE), ("sc", MV),
            ("est", lk.E_SIZE), ("obs", obs.nf.size), ("ilog", sum(icaps) * lk.IR_SIZE),
        ):  # fmt: skip
            fr.add(name, size)
        ir = Regions(lk.H_SIZE)
        for name, size in (
            ("sen", ns * lk.SI_SIZE), ("sc", MV), ("obs", obs.ni.size), ("il", ns * lk.IL_SIZE),
        ):  # fmt: skip
            ir.add(name, size)
        nf = np.zeros(max(fr.size, 1))
        ni = np.zeros(ir.size, dtype=np.int64)
        _fill_header(ni, fr, ir, observer, specs, obs)
        _fill_sensors(nf, ni, fr, ir, specs, periods, caps, qcaps, icaps, seabed)
        nf[fr["est"] + lk.E_PSI] = float(np.asarray(params["initial_eta"], float)[5])
        nf[fr["obs"] : fr["obs"] + obs.nf.size] = obs.nf
        ni[ir["obs"] : ir["obs"] + obs.ni.size] = obs.ni
        blk = cls(
            nf=nf, ni=ni, specs=specs, observer=observer, h=h,
            streams=error_streams(specs, rng_sensors), notes=notes,
            logs=[[] for _ in specs], ilogs=[[] for _ in specs],
        )  # fmt: skip
        blk._off = fr.offset
        return blk

    # ---------------------------------------------------------------------------------------
    def _sen(self, i: int) -> int:
        return int(self.ni[lk.H_ISEN]) + i * lk.SI_SIZE

    def refill(self, k0: int, k_end: int) -> None:
        """Before the chunk of steps k0 … k_end: flush the logs, then make the error windows hold
        every sample of steps up to k_end (inclusive) not consumed yet; the samples are drawn
        once each, in order, from each sensor's ErrorStream."""
        self.flush()
        ni, nf = self.ni, self.nf
        few = int(ni[lk.H_FEW])
        for i, s in enumerate(self.specs):
            b = self._sen(i)
            p = int(ni[b + lk.SI_PERIOD])
            nxt = int(ni[b + lk.SI_NEXTJ])
            base = int(ni[b + lk.SI_EWBASE])
            cnt = int(ni[b + lk.SI_EWCNT])
            cap = int(ni[b + lk.SI_CAP])
            r0 = few + int(ni[b + lk.SI_EWOFF]) * ER_SIZE
            win = nf[r0 : r0 + cap * ER_SIZE].reshape(cap, ER_SIZE)
            keep = max(0, cnt - (nxt - base))
            if keep:
                win[:keep] = win[nxt - base : cnt].copy()
            drawn = nxt + keep  # the first j not drawn yet
            last = k_end // p
            new = max(0, last - drawn + 1)
            if keep + new > cap:
                raise ValueError(
                    f"navigation window: steps {k0}…{k_end} need {keep + new} samples of sensor "
                    f"{s.name!r}, the window holds {cap} (chunk_steps too small)"
                )
            if new:
                win[keep : keep + new] = error_rows(s, self.streams[i].draw(new))
            ni[b + lk.SI_EWBASE] = nxt
            ni[b + lk.SI_EWCNT] = keep + new

    def flush(self) -> None:
        """Move the logged samples out of the block (into ``logs``) and empty the logs."""
        ni, nf = self.ni, self.nf
        flog = int(ni[lk.H_FLOG])
        for i in range(len(self.specs)):
            b = self._sen(i)
            n = int(ni[b + lk.SI_LOGCNT])
            if n:
                r0 = flog + int(ni[b + lk.SI_EWOFF]) * lk.LR_SIZE
                self.logs[i].append(nf[r0 : r0 + n * lk.LR_SIZE].reshape(n, lk.LR_SIZE).copy())
            ni[b + lk.SI_LOGCNT] = 0
        if self.observer != "ekf":
            return
        filog = int(ni[lk.H_FILOG])
        for i in range(len(self.specs)):
            b = int(ni[lk.H_IIL]) + i * lk.IL_SIZE
            n = int(ni[b + lk.IL_CNT])
            if n:
                r0 = filog + int(ni[b + lk.IL_OFF]) * lk.IR_SIZE
                rows = nf[r0 : r0 + n * lk.IR_SIZE].reshape(n, lk.IR_SIZE)
                m = INNOVATION_DIM[self.specs[i].kind]
                # kept compact (j, code, NIS, y[:m], σ[:m]): a long run holds every sample's
                self.ilogs[i].append(
                    np.concatenate(
                        [
                            rows[:, [lk.IR_J, lk.IR_CODE, lk.IR_NIS]],
                            rows[:, lk.IR_Y : lk.IR_Y + m],
                            rows[:, lk.IR_SY : lk.IR_SY + m],
                        ],
                        axis=1,
                    )  # fmt: skip
                )
            ni[b + lk.IL_CNT] = 0

    def tables(self) -> list[Measurements]:
        """One Measurements per sensor (the samples logged so far, flushed), with the observer's
        innovations in ``extra`` (``innovation_columns``) and the sensor's mounting in
        ``extra["geometry"]`` (for drawing)."""
        out = []
        for i, s in enumerate(self.specs):
            rows = np.concatenate(self.logs[i]) if self.logs[i] else np.zeros((0, lk.LR_SIZE))
            d = s.DIM
            m = INNOVATION_DIM[s.kind]
            inn = np.concatenate(self.ilogs[i]) if self.ilogs[i] else np.zeros((0, 3 + 2 * m))
            extra = innovation_columns(s.kind, len(rows), inn)
            extra["geometry"] = sensor_geometry(s)
            out.append(
                Measurements(
                    s.name,
                    s.kind,
                    rows[:, lk.LR_TV].copy(),
                    rows[:, lk.LR_TA].copy(),
                    rows[:, lk.LR_VAL : lk.LR_VAL + d].copy(),
                    rows[:, lk.LR_VLD : lk.LR_VLD + d] != 0.0,
                    extra,
                )  # fmt: skip
            )
        return out

    @property
    def status(self) -> int:
        return int(self.ni[lk.H_STATUS])

    def diag(self) -> np.ndarray | None:
        """EKF gate diagnostics (ns × DG_SIZE: last NIS, −, last accepted, rejected count, then the
        latest measurement's code, m, NIS, innovation, its 1σ; kernels.DG_*) or None."""
        if self.observer != "ekf":
            return None
        fo, _ = lk.ekf_float_offsets(len(self.specs), int(self.ni[lk.H_NB]), int(self.ni[lk.H_NL]))
        o = self._off["obs"] + fo["diag"]
        return self.nf[o : o + DG_SIZE * len(self.specs)].reshape(-1, DG_SIZE)
