"""The run's time series as a streamed, chunked, compressed store: ``timeseries.parquet``.

Why Parquet (pyarrow): a run appends one *row group* per buffer of the loop's record while it
runs (``TimeseriesWriter``, fed by ``uvdp_mj.simulation.sim.execute(sink=…)``), so memory stays flat in the
duration; each column is compressed on its own (zstd with byte-stream-split, ≈ 1.7× smaller than
raw float64 on the paper case) and can be read alone, so a reader of a 24 h run loads only what it
plots; and pandas, polars, DuckDB or Arrow in any language read it without this package.

**Columns** (one float64 column per component, SI, angles in radians, ψ continuous):
``t``; ``wave_elevation``; ``<key>[i]`` for every other key of ``uvdp_mj.simulation.result.ARRAYS``
(``eta[0]`` … ``eta[5]``, ``thrust[0]`` … ``thrust[n−1]``, ``fluid_velocity[0..2]``, …) and
``ctrl_<name>[i]`` for each exported controller state. The file's key-value metadata holds JSON:
``uvdp.units`` {key: unit}, ``uvdp.shapes`` {key: columns}, ``uvdp.thruster_names`` [names] and,
written when the run ends, ``uvdp.meta`` (scenario, controller, timestep, control_period,
record_every, lam, status, status_reason, n_steps, n_rows, angles).

``load_timeseries(run_dir)`` returns the mapping that ``timeseries.npz`` held before streaming:
``t`` (N,), the (N, 6) / (N, n) / (N, 3) arrays, ``ctrl_<name>`` (N, k), ``thruster_names``
(n,) str, and ``units`` and ``meta`` as dicts (the npz held them as JSON strings).
"""

from __future__ import annotations

import json
import queue
import threading
from pathlib import Path
from typing import Any

import numpy as np

from uvdp_mj.simulation.result import ARRAYS, OPTIONAL_ARRAYS, Result
from uvdp_mj.simulation.state import SCALAR_KEYS  # scalar keys: one column, no ``[i]``

TIMESERIES = "timeseries.parquet"
#: figures and the rerun recording show at most this many rows of a run (evenly strided, the
#: first and the last row always kept; the paper case's 10 001 rows are all shown); the store
#: itself keeps every recorded row. 12 000 points per curve are more than a figure's pixels, and
#: the drawing's memory (≈ 10 kB per row for the recording and the figures) stays < 150 MB.
MAX_VIEW_ROWS = 12_000
#: record buffers the writer thread may hold while it compresses (bounds the memory)
_QUEUE = 2


def column_names(key: str, width: int) -> list[str]:
    """The Parquet columns of one key: ``[key]`` for a scalar, else ``key[0]`` … ``key[width−1]``."""
    return [key] if key in SCALAR_KEYS else [f"{key}[{i}]" for i in range(width)]


def _schema_metadata(shapes: dict[str, int], thruster_names) -> dict[str, str]:
    units = {k: u for k, (u, _) in ARRAYS.items()}
    units.update({k: u for k, (u, _) in OPTIONAL_ARRAYS.items() if k in shapes})
    units.update({k: "controller-defined" for k in shapes if k.startswith("ctrl_")})
    return {
        "uvdp.units": json.dumps(units),
        "uvdp.shapes": json.dumps(shapes),
        "uvdp.thruster_names": json.dumps(list(thruster_names)),
    }


class TimeseriesWriter:
    """Appends record rows to ``timeseries.parquet`` as they come, compressing in a thread.

    ``layout`` (key → column slice of the record matrix, ``uvdp_mj.simulation.loop.record_layout``) and
    ``internal_sizes`` (controller state name → size) fix the columns. ``append(rows)`` copies
    the rows and returns (the loop's buffer can be reused at once); a thread writes them as one
    row group while the loop — which releases the GIL — runs on. ``close(meta)`` waits for the
    writes and adds the run's metadata; ``abort()`` stops without it (the caller removes the file).
    """

    def __init__(self, path, layout: dict[str, slice], internal_sizes: dict[str, int],
                 thruster_names, *, threaded: bool = True):  # fmt: skip
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.path = Path(path)
        self._pa = pa
        self._cols: list[tuple[str, int]] = []  # (column name, column of the record matrix)
        shapes: dict[str, int] = {}
        for key in [*ARRAYS, *(k for k in OPTIONAL_ARRAYS if k in layout)]:
            sl = layout[key]
            shapes[key] = sl.stop - sl.start
            self._cols += zip(column_names(key, shapes[key]), range(sl.start, sl.stop), strict=True)
        c = layout["internals"].start
        for name, size in internal_sizes.items():
            shapes[f"ctrl_{name}"] = size
            self._cols += zip(column_names(f"ctrl_{name}", size), range(c, c + size), strict=True)
            c += size
        self.rows = 0
        schema = pa.schema(
            [(name, pa.float64()) for name, _ in self._cols],
            metadata=_schema_metadata(shapes, thruster_names),
        )
        self._writer = pq.ParquetWriter(
            self.path, schema, compression="zstd", compression_level=1,
            use_byte_stream_split=True, use_dictionary=False, write_statistics=["t"],
        )  # fmt: skip
        self._index = np.array([j for _, j in self._cols], dtype=np.intp)
        self._error: BaseException | None = None
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        if threaded:
            self._queue = queue.Queue(maxsize=_QUEUE)
            self._thread = threading.Thread(target=self._work, name="uvdp-store", daemon=True)
            self._thread.start()

    # -- writing ------------------------------------------------------------------------------
    def _write(self, block: np.ndarray) -> None:
        pa = self._pa
        arrays = [pa.array(block[i]) for i in range(block.shape[0])]
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self._writer.schema))

    def _work(self) -> None:
        while True:
            block = self._queue.get()
            if block is None:
                return
            if self._error is None:
                try:
                    self._write(block)
                except BaseException as exc:  # reported by the next append/close
                    self._error = exc

    def _raise(self) -> None:
        if self._error is not None:
            raise OSError(f"{self.path}: writing the time series failed: {self._error}")

    def append(self, rows: np.ndarray) -> None:
        """Append record rows ((m, record columns) float64); copied before returning."""
        self._raise()
        if len(rows) == 0:
            return
        block = rows.T[self._index]  # a copy: one contiguous row per column
        self.rows += len(rows)
        if self._queue is None:
            self._write(block)
        else:
            self._queue.put(block)

    def append_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Append named arrays (``Result.arrays()``: the keys of ARRAYS and ``ctrl_<name>``)."""
        cols = []
        for name, _ in self._cols:
            key, _, i = name.partition("[")
            a = np.asarray(arrays[key], float)
            cols.append(a if key in SCALAR_KEYS else a[:, int(i[:-1])])
        n = len(cols[0]) if cols else 0
        if n:
            block = np.ascontiguousarray(np.stack(cols))
            self.rows += n
            if self._queue is None:
                self._write(block)
            else:
                self._queue.put(block)

    def _join(self) -> None:
        if self._thread is not None and self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    def close(self, meta: dict[str, Any]) -> None:
        """Finish the writes and record the run's metadata (``uvdp.meta``)."""
        self._join()
        try:
            self._raise()
            self._writer.add_key_value_metadata(
                {"uvdp.meta": json.dumps({**meta, "n_rows": self.rows})}
            )
        finally:
            self._writer.close()

    def abort(self) -> None:
        """Stop writing (after an error or Ctrl-C); the file is incomplete."""
        self._error = self._error or RuntimeError("aborted")
        self._join()
        try:
            self._writer.close()
        except Exception:  # noqa: S110 - the incomplete file is removed by the caller
            pass


def release_memory() -> None:
    """Give freed memory back to the OS between the stages of a long run (Arrow's pool, glibc's
    heap): the peak RSS is then the largest stage's, not their sum."""
    import gc

    gc.collect()
    try:
        import pyarrow as pa

        pa.default_memory_pool().release_unused()
    except Exception:  # noqa: S110 - best effort
        pass
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


def peak_rss_bytes() -> int | None:
    """This process's peak resident set size so far (bytes; Linux VmHWM), or None."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource

    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024  # Linux: kB


def result_meta(result) -> dict[str, Any]:
    """The run's metadata stored with its time series."""
    from uvdp_mj.simulation.metrics import clean

    return clean({
        "scenario": result.scenario,
        "controller": result.controller,
        "timestep": result.timestep,
        "control_period": result.control_period,
        "record_every": result.record_every,
        "lam": result.lam,
        "status": result.status,
        "status_reason": result.status_reason,
        "n_steps": result.n_steps,
        "angles": "rad",
    })  # fmt: skip


def layout_of(result) -> tuple[dict[str, slice], dict[str, int]]:
    """A record layout and the internals' sizes matching an in-memory Result's arrays."""
    keys = [*ARRAYS, *(k for k in OPTIONAL_ARRAYS if getattr(result, k, None) is not None)]
    shapes = {k: getattr(result, k).shape[1] if getattr(result, k).ndim > 1 else 1 for k in keys}
    layout, c = {}, 0
    for k in keys:
        layout[k] = slice(c, c + shapes[k])
        c += shapes[k]
    sizes = {k: v.shape[1] for k, v in result.internals.items()}
    layout["internals"] = slice(c, c + sum(sizes.values()))
    return layout, sizes


def write_result(result, path) -> None:
    """Write an in-memory Result's arrays as ``timeseries.parquet`` (one writer, one format)."""
    layout, sizes = layout_of(result)
    w = TimeseriesWriter(path, layout, sizes, result.thruster_names, threaded=False)
    try:
        w.append_arrays(result.arrays())
    except BaseException:
        w.abort()
        raise
    w.close(result_meta(result))


# -- reading ----------------------------------------------------------------------------------
def _path(run_dir) -> Path:
    p = Path(run_dir)
    return p / TIMESERIES if p.is_dir() else p


def _file_meta(pf) -> dict[str, Any]:
    kv = pf.schema_arrow.metadata or {}
    kv = {**kv, **(pf.metadata.metadata or {})}
    out = {}
    for key in ("uvdp.units", "uvdp.shapes", "uvdp.thruster_names", "uvdp.meta"):
        raw = kv.get(key.encode())
        out[key.split(".", 1)[1]] = json.loads(raw) if raw is not None else None
    return out


def _rows(n: int, every: int | None, max_rows: int | None) -> np.ndarray | slice:
    if max_rows is not None and n > max_rows:
        every = max(every or 1, -(-(n - 1) // max(max_rows - 1, 1)))
    if not every or every == 1:
        return slice(None)
    idx = np.arange(0, n, every)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)  # the final state always


def load_timeseries(
    run_dir, keys=None, *, every: int | None = None, max_rows: int | None = None
) -> dict[str, Any]:
    """The recorded time series of a run directory (or a ``timeseries.parquet`` path).

    keys: the array keys to read (default all: those of ``uvdp_mj.simulation.result.ARRAYS`` and
    ``ctrl_<name>``), e.g. ``["t", "eta"]`` for a long run; every: keep every k-th row;
    max_rows: stride so that at most this many rows are kept. The first and the last row are
    always kept. Also returns ``thruster_names`` (ndarray of str), ``units`` and ``meta`` (dicts).
    """
    import pyarrow.parquet as pq

    path = _path(run_dir)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no time series (is this a uvdp run directory?)")
    pf = pq.ParquetFile(path, pre_buffer=False)
    meta = _file_meta(pf)
    shapes: dict[str, int] = meta["shapes"]
    wanted = list(shapes) if keys is None else list(keys)
    unknown = [k for k in wanted if k not in shapes]
    if unknown:
        raise KeyError(f"{path}: no key {unknown[0]!r}; the keys are {', '.join(shapes)}")
    sel = _rows(pf.metadata.num_rows, every, max_rows)
    out: dict[str, Any] = {}
    for key in wanted:
        # one column at a time: a 24 h run's column is 7 MB, a 10-column key's table 70 MB;
        # no Arrow pool threads (+50 MB RSS). A strided column keeps only its selected rows.
        parts = [
            pf.read(columns=[c], use_threads=False).column(0).to_numpy()[sel]
            for c in column_names(key, shapes[key])
        ]
        # a copy: Arrow's zero-copy view of a whole column is read-only
        out[key] = parts[0].copy() if key in SCALAR_KEYS else np.stack(parts, axis=1)
    out["thruster_names"] = np.array(meta["thruster_names"] or [], dtype=str)
    out["units"] = meta["units"]
    out["meta"] = meta["meta"] or {}
    return out


def read_result(run_dir, like: Result | None = None, max_rows: int = MAX_VIEW_ROWS) -> Result:
    """A Result whose arrays are read from the store, strided to at most ``max_rows`` rows.

    For the figures and the recording of a streamed run. ``like``: the run's own Result, whose
    metadata, accumulators and status are kept (default: from the file's ``uvdp.meta``).
    """
    ts = load_timeseries(run_dir, max_rows=max_rows)
    meta = ts["meta"]
    names = tuple(str(s) for s in ts["thruster_names"])
    if like is None:
        res = Result.allocate(
            0, len(names), {},
            scenario=meta.get("scenario", ""), controller=meta.get("controller", ""),
            timestep=meta.get("timestep") or 0.0, control_period=meta.get("control_period") or 0.0,
            record_every=meta.get("record_every") or 1, thruster_names=names,
        )  # fmt: skip
        res.status = meta.get("status", "ok")
        res.n_steps = int(meta.get("n_steps") or 0)
        res.lam = float(meta.get("lam") or 1.0)
    else:
        from copy import copy

        res = copy(like)
    for key in ARRAYS:
        setattr(res, key, ts[key])
    for key in OPTIONAL_ARRAYS:
        setattr(res, key, ts.get(key))
    res.internals = {k[5:]: ts[k] for k in ts if k.startswith("ctrl_")}
    res.n_rows = int(meta.get("n_rows") or len(ts["t"]))
    return res


# -- navigation measurement tables ---------------------------------------------------------
MEASUREMENTS = "measurements"  #: the run directory's folder of one Parquet file per sensor


#: the innovation columns of a measurement table (``navigation.loopstate.innovation_columns``):
#: name → (unit, meaning); ``innovation[i]`` and ``innovation_std[i]`` per component i
INNOVATION_COLUMNS = {
    "innovation": ("the sensor's units (m, m/s, rad)", "z − h(x̂⁻): the measurement minus the "
                   "observer's prediction at its time of validity, before the update"),
    "innovation_std": ("as innovation", "√diag S, S = H P⁻ Hᵀ + R: the innovation's 1σ"),
    "nis": ("−", "normalised innovation squared yᵀS⁻¹y (χ²_m for a consistent filter)"),
    "gate": ("code", "1 fused, 0 rejected by the χ² gate, −1 nothing to fuse (invalid), −2 older "
             "than the replay buffer, −3 not processed (pending at the end, the IMU, truth or "
             "passive observer)"),
}  # fmt: skip


def write_measurements(tables, run_dir) -> list[str]:
    """One ``measurements/<sensor name>.parquet`` per sensor table (``navigation.Measurements``):
    columns ``t_valid``, ``t_avail`` (s), ``value[i]`` (SI, NaN where invalid), ``valid[i]``
    (bool) and, when the table has them, the observer's ``innovation[i]``, ``innovation_std[i]``,
    ``nis`` and ``gate`` (INNOVATION_COLUMNS; NaN / −3 where the observer formed none); metadata
    ``uvdp.kind``, ``uvdp.name`` and ``uvdp.geometry`` (JSON: the sensor's mounting, for drawing).
    Returns the files written (relative)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not tables:
        return []
    d = Path(run_dir) / MEASUREMENTS
    d.mkdir(exist_ok=True)
    out = []
    for m in tables:
        cols = {"t_valid": pa.array(m.t_valid), "t_avail": pa.array(m.t_avail)}
        for i in range(m.value.shape[1]):
            cols[f"value[{i}]"] = pa.array(m.value[:, i])
        for i in range(m.valid.shape[1]):
            cols[f"valid[{i}]"] = pa.array(m.valid[:, i])
        extra = getattr(m, "extra", None) or {}
        for key in ("innovation", "innovation_std"):
            if key in extra:
                for i in range(extra[key].shape[1]):
                    cols[f"{key}[{i}]"] = pa.array(np.asarray(extra[key][:, i], np.float64))
        if "nis" in extra:
            cols["nis"] = pa.array(np.asarray(extra["nis"], np.float64))
        if "gate" in extra:
            cols["gate"] = pa.array(np.asarray(extra["gate"], np.int8))
        meta = {"uvdp.kind": m.kind, "uvdp.name": m.name, "uvdp.units": "SI, angles in rad"}
        if "geometry" in extra:
            meta["uvdp.geometry"] = json.dumps(extra["geometry"])
        table = pa.table(cols).replace_schema_metadata(meta)
        pq.write_table(table, d / f"{m.name}.parquet", compression="zstd")
        out.append(f"{MEASUREMENTS}/{m.name}.parquet")
    return out


def read_measurement_tables(run_dir) -> dict[str, dict[str, Any]]:
    """The measurement tables as plain dicts, without importing ``uvdp_mj.navigation`` (numba):
    {name: {"name", "kind", "t_valid", "t_avail", "value" (n × dim), "valid" (n × dim bool),
    "extra": {innovation (n × m), innovation_std, nis, gate (when recorded), geometry (dict)}}};
    {} without a [navigation]. What the drawing process reads."""
    import pyarrow.parquet as pq

    d = Path(run_dir) / MEASUREMENTS
    out: dict[str, dict[str, Any]] = {}
    for f in sorted(d.glob("*.parquet")) if d.is_dir() else []:
        t = pq.read_table(f)
        kv = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
        names = t.column_names
        n = t.num_rows

        def stack(prefix, cast=None, names=names, t=t, n=n):
            cs = [c for c in names if c.startswith(prefix + "[")]
            cs.sort(key=lambda c: int(c[len(prefix) + 1 : -1]))
            if not cs:
                return np.zeros((n, 0), cast or np.float64)
            return np.stack([t.column(c).to_numpy(zero_copy_only=False) for c in cs], axis=1)

        extra: dict[str, Any] = {}
        if any(c.startswith("innovation[") for c in names) or "nis" in names:
            extra["innovation"] = stack("innovation")
            extra["innovation_std"] = stack("innovation_std")
        if "nis" in names:
            extra["nis"] = t.column("nis").to_numpy().copy()
        if "gate" in names:
            extra["gate"] = t.column("gate").to_numpy().astype(np.int8)
        if "uvdp.geometry" in kv:
            extra["geometry"] = json.loads(kv["uvdp.geometry"])
        name = kv.get("uvdp.name", f.stem)
        out[name] = {
            "name": name, "kind": kv.get("uvdp.kind", ""),
            "t_valid": t.column("t_valid").to_numpy().copy(),
            "t_avail": t.column("t_avail").to_numpy().copy(),
            "value": stack("value"), "valid": stack("valid", bool).astype(bool), "extra": extra,
        }  # fmt: skip
    return out


def load_measurements(run_dir) -> dict[str, Any]:
    """The per-sensor measurement tables of a run directory: {name: navigation.Measurements}
    (t_valid, t_avail (n,), value (n, dim), valid (n, dim) bool; ``extra``: the innovation columns
    and the geometry, see ``read_measurement_tables``); {} without a [navigation]."""
    from uvdp_mj.navigation.sensors import Measurements

    return {
        name: Measurements(
            d["name"], d["kind"], d["t_valid"], d["t_avail"], d["value"], d["valid"], d["extra"]
        )  # fmt: skip
        for name, d in read_measurement_tables(run_dir).items()
    }


__all__ = [
    "INNOVATION_COLUMNS", "TIMESERIES", "TimeseriesWriter", "load_measurements", "load_timeseries",
    "read_measurement_tables", "read_result", "write_measurements",
]  # fmt: skip
