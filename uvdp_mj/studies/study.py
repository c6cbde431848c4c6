"""Studies: one scenario for another controller, benchmark suites and equal-budget tuning.

``uvdp_mj.interfaces.cli`` only parses and prints; the orchestration is here.

**Deriving a scenario for a controller** (``derive``, the one rule of ``uvdp compare``, ``uvdp suite``
and ``uvdp tune``): a controller spec is ``NAME`` or ``NAME:PRESET``, and a label means what ran.
``NAME`` alone, when it is the scenario's own controller, runs the scenario's own ``[controller]``
table (preset and ``[controller.params]``) — ``uvdp compare`` labels that row ``NAME (scenario)``
(``own_label``). ``NAME:PRESET`` runs that preset and nothing else: the scenario is unchanged only
when its own table is exactly that preset (same name and preset, no parameters); otherwise — and
for any other controller — its ``[controller]`` table is replaced by ``{name, preset}`` (the
scenario's parameters belong to its own controller). The ``[expect]`` limits are the task's, not a
controller's: every controller (and every observer) of a compare or a suite is held to them, and
each row has its own ``status`` and ``passed`` (issue 30). ``output.compare`` variants are never
run by a study.

**The suite score** (``cell_score``, ``aggregate_score``): each scenario is also run with the
anchor ``ctpid:default`` (the computed-torque PID on the vehicle's Fossen model). A cell's score is

    s = geomean_i( IAE_i / IAE_anchor,i ) · max(1, TV / (10·TV_anchor))     (i over the 6 DOF)

so 1 means "as good as the model-based anchor", 0.5 "half its integrated error". A scenario that
holds station (a constant set-point, ``metrics.holds_station``) is scored on its steady state
instead, as DP practice judges it: i over the watch circle's p95 (m) and the heading band's p95
(deg) (``summary.json`` ``steady_state``), floored at STATION_FLOOR; thrust total
variation above 10× the anchor's counts against it linearly (a chattering command is not a win). A
diverged cell scores ∞. A controller's aggregate is the geometric mean of its cell scores over the
split; any divergence makes it ∞, and controllers are ranked by (divergences, aggregate). IAE_anchor,i
is floored at 1e-6 (m·s or deg·s) so that a DOF the manoeuvre does not move cannot dominate.

**Observers** (``--observers``, issue 21): ``uvdp suite``/``uvdp compare`` run every controller
spec × every observer name (``truth``, ``passive``, ``ekf``; ``parse_observers``). An observer
override sets ``navigation.observer`` and, as for a controller, drops ``[navigation.params]`` when
the observer is not the scenario's own (they belong to its own observer); the sensors and the
``[expect]`` limits are the scenario's. A scenario without ``[[navigation.sensors]]`` has nothing to estimate from:
``uvdp compare`` refuses it (exit 2, naming the file and ``navigation.sensors``), ``uvdp suite``
skips it for every pair with a printed reason (so that every pair's aggregate is over the same
scenarios) and refuses a selection where none is left. The anchor runs each scenario as written (its
own observer), so every pair of a scenario is scored against the same anchor cell; a board row's key
is ``NAME[:PRESET] @ OBSERVER`` (``pair_label``). The cells' metrics stay on the truth; the estimate's
health (the run's ``health.estimate``) is a per-cell record beside them.

**Tuning** (``tune``): Optuna's TPE sampler, seeded; the first trial is the starting parameters
(every multiplier 1: the preset as shipped). A trial samples the multipliers of the controller's
``search_space`` (``uvdp_mj.control.controller.Search``: multipliers of the preset's values, so the result is
a vehicle-aware rule again), runs every scenario of the train split and scores the aggregate above
(∞ → 1e6 for Optuna). Trials run one after another (the sampler's sequence, hence the result, does
not depend on ``workers``); the scenarios of a trial run in parallel.
"""

from __future__ import annotations

import contextlib
import math
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation.metrics import NEES_LIMIT
from uvdp_mj.simulation.result import RUN_FAILED

ANCHOR = ("ctpid", "default")
#: TV above this multiple of the anchor's counts against a cell's score
TV_ALLOWANCE = 10.0
IAE_FLOOR = 1e-6
#: the floor of a station-keeping cell's p95 (m, deg): the steady-state histogram's lowest bin
STATION_FLOOR = 1e-4
#: what Optuna is told for a diverged (∞) objective
WORST = 1e6
PER_DOF = ("final_pose_error", "iae", "rms_error", "settling_time")


# -- controller specs and the one derive rule -----------------------------------------------------
def parse_spec(spec: str) -> tuple[str, str | None]:
    """A ``--controllers`` item → (name, preset), checked against the registry or the named class
    and its presets (input errors name ``--controllers``).

    ``"pid"`` → ("pid", None); ``"drfnn:robust"`` → ("drfnn", "robust") — a registered name is
    ``NAME[:PRESET]``. Anything else with a ``:`` is a reference ``TARGET:Class[:PRESET]``
    (``uvdp_mj.control.controller``): ``"pkg.mod:PD"``, ``"pkg.mod:PD:default"``, ``"dir/pd.py:PD"``,
    ``"dir/pd.py:PD:default"``; a file is relative to the working directory and returned absolute
    (the canonical form a scenario stores), so every scenario of a study loads the same file.
    """
    from uvdp_mj.control import tuned
    from uvdp_mj.control.controller import canonical_name, get_controller_class, registry

    text = spec.strip()
    parts = text.split(":")
    if not parts[0]:
        raise UvdpInputError(f"--controllers: empty controller name in '{spec}'")
    # NAME:tuned:PATH (a best.toml of uvdp tune, relative to the working directory)
    if len(parts) >= 3 and parts[0] in registry() and parts[1] == "tuned":
        parts = [parts[0], "tuned:" + ":".join(parts[2:])]
    if len(parts) == 1 or parts[0] in registry():
        if len(parts) > 2:
            raise UvdpInputError(
                f"--controllers: '{text}': a registered controller is NAME or NAME:PRESET"
            )
        name, preset = parts[0], (parts[1] if len(parts) == 2 else "")
    else:
        if len(parts) > 3:
            raise UvdpInputError(
                f"--controllers: '{text}': a reference is TARGET:Class or TARGET:Class:PRESET"
            )
        name, preset = ":".join(parts[:2]), (parts[2] if len(parts) == 3 else "")
    try:
        name = canonical_name(name)
        cls = get_controller_class(name)
        if preset:
            preset = tuned.canonical_preset(preset)
            cls.get_preset(preset)
    except ValueError as exc:
        raise UvdpInputError(f"--controllers: controller.name: {exc}") from None
    except UvdpInputError as exc:
        raise UvdpInputError(f"--controllers: {exc}") from None
    return name, (preset or None)


def parse_specs(text: str) -> list[tuple[str, str | None]]:
    specs = [parse_spec(s) for s in text.split(",") if s.strip()]
    if not specs:
        raise UvdpInputError("--controllers: give at least one controller (NAME or NAME:PRESET)")
    return specs


def parse_observers(text: str | None) -> list[str] | None:
    """An ``--observers`` list → observer names (None: the option was not given), each checked
    against the observers the compiled loop runs (``uvdp_mj.config.scenario.OBSERVERS``)."""
    from uvdp_mj.config.scenario import OBSERVERS

    if text is None:
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise UvdpInputError(f"--observers: give at least one observer ({', '.join(OBSERVERS)})")
    for n in names:
        if n not in OBSERVERS:
            why = "a plug-in observer is not supported yet; " if ":" in n else ""
            raise UvdpInputError(
                f"--observers: unknown observer '{n}' ({why}one of {', '.join(OBSERVERS)})"
            )
    if len(set(names)) != len(names):
        raise UvdpInputError("--observers: an observer is given twice")
    return names


def pair_label(name: str, preset: str | None, observer: str | None = None) -> str:
    """A board row's key: ``NAME[:PRESET]``, with `` @ OBSERVER`` when an observer was given."""
    label = spec_label(name, preset)
    return label if observer is None else f"{label} @ {observer}"


def row_label(row: dict) -> str:
    return pair_label(row["controller"], row["preset"], row.get("observer"))


def spec_label(name: str, preset: str | None) -> str:
    """``NAME[:PRESET]``; a file reference shows its file name only (``pd.py:PD:default``), so a
    label never holds a path separator (``uvdp compare`` names a run directory after it)."""
    from uvdp_mj.control.controller import is_reference
    from uvdp_mj.control.tuned import PREFIX, is_file_preset

    if is_reference(name):
        target, _, attr = name.rpartition(":")
        if target.endswith(".py") or "/" in target:
            name = f"{Path(target).name}:{attr}"
    if is_file_preset(preset):  # tuned:PATH → tuned:<its folder> (a best.toml) or <its file name>
        f = Path(preset[len(PREFIX) :])
        preset = PREFIX + (f.parent.name if f.name == "best.toml" and f.parent.name else f.name)
    return name if preset is None else f"{name}:{preset}"


#: the label suffix of the scenario's own [controller] table (``own_label``)
OWN_SUFFIX = " (scenario)"


def own_label(name: str) -> str:
    """The label of a row that ran the scenario's own ``[controller]`` table: ``NAME (scenario)``
    (its preset, if any, and its parameters are the scenario file's, not a named preset's)."""
    return spec_label(name, None) + OWN_SUFFIX


def is_own(data: dict, name: str, preset: str | None) -> bool:
    """Whether spec ``name[:preset]`` runs a scenario's own ``[controller]`` table unchanged (the
    derive rule of the module docstring): ``NAME`` alone naming its controller, or ``NAME:PRESET``
    when the table is exactly that preset (no parameters)."""
    own = data.get("controller", {})
    if not isinstance(own, dict) or own.get("name") != name:
        return False
    if preset is None:
        return True
    return own.get("preset") == preset and not own.get("params")


def derive_data(data: dict, name: str, preset: str | None) -> dict:
    """The derive rule (module docstring) on a TOML document (mutated and returned)."""
    same = is_own(data, name, preset)
    if not same:  # [expect] stays: the task's limits hold for every controller
        data["controller"] = {"name": name} | ({"preset": preset} if preset else {})
    data.setdefault("output", {})["compare"] = {}
    return data


def derive_overrides(own: dict, overrides: dict) -> dict:
    """The derive rule for a sweep sample's overrides (``uvdp sweep``): a sample that switches to
    another controller (``controller.name`` or ``controller.preset``) starts from that controller's
    own parameters and is held only to not diverging; sampled ``controller.params.*`` keys still
    apply (they come after). ``own``: the base file's ``[controller]`` table."""
    name = overrides.get("controller.name", own.get("name"))
    preset = overrides.get("controller.preset", own.get("preset"))
    same = name == own.get("name") and preset == own.get("preset")
    if same or "controller.params" in overrides:
        return overrides
    return {"controller.params": {}, "expect": {}, **overrides}


def has_nav_sensors(data: dict) -> bool:
    """Whether a TOML document declares ``[[navigation.sensors]]`` (an observer has inputs)."""
    nav = data.get("navigation")
    return isinstance(nav, dict) and bool(nav.get("sensors"))


def observe_data(data: dict, observer: str, source) -> dict:
    """The observer override (module docstring) on a TOML document (mutated and returned)."""
    if not has_nav_sensors(data):
        raise UvdpInputError(
            f"{source}: navigation.sensors: none, so --observers {observer} has nothing to "
            "estimate from (give the scenario [[navigation.sensors]] tables)"
        )
    nav = data["navigation"]
    if nav.get("observer", "truth") != observer:
        # the scenario's parameters belong to its own observer (as for a controller); its
        # [expect] limits are the task's and stay
        nav.pop("params", None)
    nav["observer"] = observer
    return data


def derive(
    path: str | Path, name: str, preset: str | None = None, sets=None, observer: str | None = None
):
    """The scenario at ``path`` (with ``--set`` overrides) for controller ``name[:preset]`` (and,
    if given, ``observer``: ``observe_data``)."""
    from uvdp_mj.config.scenario import apply_overrides, read_toml, validate_scenario
    from uvdp_mj.control.controller import canonical_name
    from uvdp_mj.control.tuned import canonical_preset

    data = read_toml(path)
    try:
        apply_overrides(data, sets)
    except UvdpInputError as exc:
        raise UvdpInputError(f"{path}: {exc}") from None
    own = data.get("controller")
    if isinstance(own, dict) and isinstance(own.get("name"), str):
        # the file's own plug-in reference (and tuned:PATH preset) in the canonical form a spec
        # has (parse_spec)
        with contextlib.suppress(ValueError):
            own["name"] = canonical_name(own["name"], Path(path).resolve().parent)
        if isinstance(own.get("preset"), str):
            with contextlib.suppress(ValueError):
                own["preset"] = canonical_preset(own["preset"], Path(path).resolve().parent)
    if observer is not None:
        observe_data(data, observer, path)
    return validate_scenario(derive_data(data, name, preset), source=path)


# -- one cell ---------------------------------------------------------------------------------------
def run_cell(
    path: str, name: str, preset: str | None, sets=None, scale=None, observer: str | None = None
) -> dict:
    """Run scenario ``path`` with ``name[:preset]`` (and multipliers ``scale``, and observer
    ``observer``): a leaderboard row.

    The row's metrics are ``summary.json``'s for the same run, so a row equals ``uvdp run`` of the
    derived scenario exactly.
    """
    from uvdp_mj.simulation import sim
    from uvdp_mj.simulation.metrics import summarize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a board row is its metrics; `uvdp run` shows warnings
        scn = derive(path, name, preset, sets, observer)
        try:
            result = sim.run(scn, scale=scale)
        except UvdpInputError as exc:
            raise UvdpInputError(f"{path}: {exc}") from None
        s = summarize(result, scn)
    row: dict[str, Any] = {
        "scenario": scn.scenario.name,
        "file": str(path),
        "controller": name,
        "preset": preset,
        "split": scn.scenario.split,
        "status": s["status"],
        "passed": s["passed"],
        "run_status": s["run_status"],
        "diverged_at": s["diverged_at"],
        "holds_station": s.get("holds_station"),
        "steady_state": s.get("steady_state"),
    }
    if s.get("faults"):
        row["faults"] = s["faults"]
    for key in PER_DOF:
        row[key] = s[key]
    row["z_settle_time"] = s["z_settle_time"]
    for key in ("thrust_energy", "max_abs_thrust", "thrust_tv", "tau_tv", "wall_time"):
        row[key] = s.get(key)
    row["health"] = s["health"]
    if observer is not None:
        row["observer"] = observer
    if s["health"].get("estimate") is not None:  # a [navigation] run: how good the estimate was
        row["estimate"] = s["health"]["estimate"]
    row["controller_params"] = result.controller_params
    if scale:
        row["scale"] = dict(scale)
    return row


def _run_cell_job(job: tuple) -> dict:
    return run_cell(*job)


#: environment variables that size the BLAS/OpenMP thread pools of a worker process
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def process_pool(workers: int):
    """A spawn process pool of ``workers`` (None for 1): reused across calls of ``map_jobs``, its
    workers keep the imported modules and the loaded compiled kernels between jobs.

    The workers get single-threaded BLAS (``OPENBLAS_NUM_THREADS`` etc. = 1 unless already set,
    as Dask's nanny does): the compiled loop's small linear algebra goes through OpenBLAS, whose
    helper thread spins between calls and took ≈ 15 % of a core per run — with one worker per
    core, two workers then ran at 0.78 of one's speed each instead of 0.9–0.95.
    """
    if workers <= 1:
        return None
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    for var in BLAS_THREAD_VARS:  # inherited by the spawned workers (this process is unaffected)
        os.environ.setdefault(var, "1")
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))


def map_jobs(
    fn: Callable[[Any], dict],
    jobs: list,
    workers: int = 1,
    scheduler: str | None = None,
    pool=None,
) -> Iterator[tuple[int, dict]]:
    """(index, fn(job)) as jobs finish: in-process (1 worker), a spawn process pool (``pool``, or
    one made for this call) or a Dask scheduler at ``scheduler``. ``fn`` must be importable (a
    module-level function)."""
    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise UvdpInputError("--scheduler: needs Dask: pip install 'uvdp-mj[dask]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TimeoutError) as exc:
            raise UvdpInputError(f"--scheduler: cannot connect to {scheduler}: {exc}") from None
        with client:
            futures = client.map(fn, jobs, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        return
    if pool is None and workers <= 1:
        for i, job in enumerate(jobs):
            yield i, fn(job)
        return
    from concurrent.futures import as_completed

    own = pool is None
    pool = process_pool(workers) if own else pool
    try:
        futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    finally:
        if own:
            pool.shutdown()


# -- scores -----------------------------------------------------------------------------------------
def station_measures(row: dict) -> list[float] | None:
    """[watch circle p95 (m), heading band p95 (deg)] of a station-keeping cell (``holds_station``,
    a steady state with samples), else None (the cell is scored on its IAE)."""
    ss = row.get("steady_state") or {}
    if not row.get("holds_station") or not ss.get("samples"):
        return None
    v = [(ss.get("watch_circle") or {}).get("p95"), (ss.get("heading_band") or {}).get("p95")]
    return None if any(x is None for x in v) else [float(x) for x in v]


def cell_score(row: dict, anchor: dict | None) -> float:
    """The cell score of the module docstring (∞ for a divergence or a diverged anchor): on a
    scenario that holds station the watch circle's and the heading band's p95 against the
    anchor's, else the IAE per DOF against the anchor's."""
    if row["run_status"] in RUN_FAILED or anchor is None or anchor["run_status"] in RUN_FAILED:
        return math.inf
    mine, ref_ss = station_measures(row), station_measures(anchor)
    if mine is not None and ref_ss is not None:
        iae, ref, floor = np.array(mine), np.array(ref_ss), STATION_FLOOR
    else:
        iae = np.array([np.nan if v is None else v for v in row["iae"]], float)
        ref = np.array([np.nan if v is None else v for v in anchor["iae"]], float)
        floor = IAE_FLOOR
    if not (np.all(np.isfinite(iae)) and np.all(np.isfinite(ref))):
        return math.inf
    ratio = np.maximum(iae, floor) / np.maximum(ref, floor)
    score = float(np.exp(np.mean(np.log(ratio))))
    tv, tv_ref = row.get("thrust_tv"), anchor.get("thrust_tv")
    if tv is not None and tv_ref:
        score *= max(1.0, tv / (TV_ALLOWANCE * tv_ref))
    return score


def aggregate_score(scores: Iterable[float]) -> float:
    s = np.asarray(list(scores), float)
    if s.size == 0:
        return math.nan
    if not np.all(np.isfinite(s)):
        return math.inf
    return float(np.exp(np.mean(np.log(s))))


SCORE_DEFINITION = (
    "score per cell = on a scenario that holds station (a constant set-point): the geometric mean "
    "of the steady state's watch circle p95 and heading band p95 over those of ctpid:default on "
    "the same scenario; on a tracking scenario: the geometric mean over the 6 DOF of IAE / IAE of "
    f"ctpid:default; × max(1, thrust TV / ({TV_ALLOWANCE:g} × anchor TV)); diverged = ∞. "
    "Aggregate = geometric mean over the split's scenarios; ranked by (divergences, aggregate); "
    "lower is better."
)


# -- the anchor's cells, cached ------------------------------------------------------------------------
#: where cached anchor cells live: $UVDP_CACHE_DIR, else $XDG_CACHE_HOME/uvdp-mj, else ~/.cache/uvdp-mj
CACHE_ENV = "UVDP_CACHE_DIR"


def cache_dir() -> Path:
    import os

    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "uvdp-mj"


_CODE_VERSION: str | None = None


def code_version() -> str:
    """sha256 of the code a cell's numbers depend on: every source file of ``uvdp_mj`` (the
    controllers included) and the versions of MuJoCo, NumPy and numba. Any edit changes it."""
    global _CODE_VERSION
    if _CODE_VERSION is None:
        import hashlib
        from importlib.metadata import PackageNotFoundError, version

        import uvdp_mj.controllers

        h = hashlib.sha256()
        package = Path(__file__).resolve().parents[1]  # uvdp_mj/ (this file is uvdp_mj/studies/)
        ctrl = Path(uvdp_mj.controllers.__file__).parent
        # a fixed order (the package, then the controllers — one root in a wheel), not the paths'
        # order: the same sources hash alike wherever the checkout lies
        roots = [package] + ([ctrl] if ctrl != package / "controllers" else [])
        for root in roots:
            for f in sorted(root.rglob("*.py")):
                h.update(str(f.relative_to(root)).encode())
                h.update(f.read_bytes())
        for dist in ("mujoco", "numpy", "numba"):
            try:
                h.update(f"{dist}={version(dist)}".encode())
            except PackageNotFoundError:
                h.update(f"{dist}=?".encode())
        _CODE_VERSION = h.hexdigest()
    return _CODE_VERSION


def cell_key(scn, scale=None) -> str:
    """The identity of a cell: sha256 of its resolved scenario (defaults filled in, overrides
    applied; the file's own path left out and the vehicle model by its content, so a copied
    suite folder finds the same key), the multipliers and ``code_version()``."""
    import hashlib
    import json

    from uvdp_mj.config.scenario import scenario_to_dict
    from uvdp_mj.simulation.metrics import clean

    d = scenario_to_dict(scn)
    d.pop("source", None)
    model = Path(d["vehicle"]["model"])
    d["vehicle"]["model"] = hashlib.sha256(model.read_bytes()).hexdigest()
    text = json.dumps(
        {"scenario": clean(d), "scale": scale or {}, "code": code_version()},
        sort_keys=True, separators=(",", ":"),
    )  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()


def _cache_path(key: str) -> Path:
    return cache_dir() / "cells" / f"{key}.json"


def cached_row(key: str, path: str) -> dict | None:
    """The cached row of cell ``key`` (labelled with ``path``, the scenario file of this call),
    or None."""
    import json

    try:
        row = json.loads(_cache_path(key).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    row["file"] = str(path)
    row["cached"] = True
    return row


def store_row(key: str, row: dict) -> None:
    """Keep a cell's row for the next call (best effort: an unwritable cache is skipped)."""
    import json
    import os

    from uvdp_mj.simulation.metrics import clean

    p = _cache_path(key)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps(clean({k: v for k, v in row.items() if k != "cached"})))
        os.replace(tmp, p)
    except OSError:
        pass


def anchor_lookup(files, sets, cache: bool = True) -> tuple[dict[str, dict], list, dict]:
    """The anchor's cached rows (file → row), the jobs of the others and every file's key."""
    hits: dict[str, dict] = {}
    keys: dict[str, str] = {}
    todo = []
    for f in files:
        k = keys[str(f)] = cell_key(derive(f, *ANCHOR, sets))
        row = cached_row(k, str(f)) if cache else None
        if row is None:
            todo.append((str(f), *ANCHOR, sets))
        else:
            hits[str(f)] = row
    return hits, todo, keys


def keep_anchor(row: dict, keys: dict[str, str], cache: bool = True) -> None:
    """Cache a freshly run anchor row (not a diverged one: it is cheap to see again)."""
    if cache and _is_anchor(row) and "cached" not in row:
        if row["run_status"] != "diverged" and row["file"] in keys:
            store_row(keys[row["file"]], row)


def run_anchor_cells(files, sets, workers=1, scheduler=None, pool=None, cache=True):
    """file → the anchor's row on it: from the cache (``cell_key``) when nothing changed, else run
    (and cached)."""
    rows, todo, keys = anchor_lookup(files, sets, cache)
    for _, row in map_jobs(_run_cell_job, todo, workers, scheduler, pool):
        rows[row["file"]] = row
        keep_anchor(row, keys, cache)
    return rows


# -- suite ------------------------------------------------------------------------------------------
def suite_files(
    folder: str | Path, split: str | None = None, names: Iterable[str] | None = None
) -> list[Path]:
    """The scenario files of a suite folder (each must say its split); only ``split``'s if given,
    only those of ``names`` (a file's stem or its ``scenario.name``) if given."""
    from uvdp_mj.config.scenario import read_toml

    d = Path(folder)
    if not d.is_dir():
        raise UvdpInputError(f"{d}: not a directory")
    files = sorted(d.glob("*.toml"))
    if not files:
        raise UvdpInputError(f"{d}: no scenario files (*.toml)")
    if split is not None and split not in ("train", "test"):
        raise UvdpInputError(f"--split: 'train' or 'test' (got '{split}')")
    wanted = None if names is None else [n.strip() for n in names if n.strip()]
    chosen, known = [], {}
    for f in files:
        doc = read_toml(f).get("scenario", {})
        own = doc.get("split")
        if own not in ("train", "test"):
            raise UvdpInputError(f"{f}: scenario.split: a suite scenario says 'train' or 'test'")
        known[f.stem] = f
        if isinstance(doc.get("name"), str):
            known.setdefault(doc["name"], f)
        if split is None or own == split:
            chosen.append(f)
    if wanted is not None:
        missing = [n for n in wanted if n not in known]
        if missing:
            raise UvdpInputError(
                f"--scenarios: no scenario '{missing[0]}' in {d} "
                f"(have {', '.join(sorted(f.stem for f in files))})"
            )
        picked = {known[n] for n in wanted}
        chosen = [f for f in chosen if f in picked]
        if not chosen:
            raise UvdpInputError(
                f"--scenarios: none of {', '.join(wanted)} is in the {split} split"
            )
    return chosen


def observer_files(files, sets=None) -> tuple[list[Path], list[dict]]:
    """The files an observer override applies to (``[[navigation.sensors]]`` after ``sets``), and
    the others as {file, reason} (``uvdp suite --observers`` skips them for every pair)."""
    from uvdp_mj.config.scenario import apply_overrides, read_toml

    kept, skipped = [], []
    for f in files:
        data = read_toml(f)
        try:
            apply_overrides(data, sets)
        except UvdpInputError as exc:
            raise UvdpInputError(f"{f}: {exc}") from None
        if has_nav_sensors(data):
            kept.append(f)
        else:
            skipped.append({"file": str(f), "reason": "no navigation.sensors: an observer "
                            "override has nothing to estimate from"})  # fmt: skip
    return kept, skipped


def run_suite(
    files: list[Path],
    specs: list[tuple[str, str | None]],
    *,
    observers: list[str] | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    sets=None,
    progress: Callable[[int, int, dict], None] | None = None,
    cache: bool = True,
) -> dict:
    """Every (scenario, controller[, observer]) cell plus the anchor; rows with scores, and the
    ranking.

    observers: every spec × every observer (module docstring); the scenarios without
    ``[[navigation.sensors]]`` are skipped (the board's ``skipped``), an input error if none is
    left. cache: reuse the anchor's cells from earlier calls when nothing changed (``cell_key``:
    the resolved scenario and the code); its rows then say ``"cached": true``."""
    skipped: list[dict] = []
    anchor = (*ANCHOR, None)
    if observers is None:
        cells = [(name, preset, None) for name, preset in specs]
    else:
        files, skipped = observer_files(files, sets)
        if not files:
            raise UvdpInputError(
                f"--observers: no selected scenario has navigation.sensors "
                f"({len(skipped)} without; give [[navigation.sensors]] or drop --observers)"
            )
        cells = [(name, preset, obs) for name, preset in specs for obs in observers]
    if anchor not in cells:
        cells.append(anchor)
    # every scenario is derived (validated) for every cell before anything runs
    for f in files:
        for name, preset, obs in cells:
            derive(f, name, preset, sets, obs)
    hits, jobs, keys = anchor_lookup(files, sets, cache)
    jobs += [(str(f), name, preset, sets) + (() if obs is None else (None, obs))
             for f in files for name, preset, obs in cells if (name, preset, obs) != anchor]  # fmt: skip
    total = len(jobs) + len(hits)
    rows: list[dict] = []

    def done(row):
        rows.append(row)
        if progress is not None:
            progress(len(rows), total, row)

    for row in hits.values():
        done(row)
    for _, row in map_jobs(_run_cell_job, jobs, workers, scheduler):
        keep_anchor(row, keys, cache)
        done(row)
    order = {(str(f), c): k for k, (f, c) in enumerate((f, c) for f in files for c in cells)}
    rows.sort(key=lambda r: order.get((r["file"], _cell(r)), len(order)))
    board = leaderboard(rows)
    if observers is not None:
        board["observers"] = list(observers)
        board["skipped"] = skipped
    return board


def _cell(row: dict) -> tuple:
    return row["controller"], row["preset"], row.get("observer")


def _is_anchor(row: dict) -> bool:
    return _cell(row) == (*ANCHOR, None)


def leaderboard(rows: list[dict]) -> dict:
    """Scores for rows (which include the anchor's), and the per-split ranking (by
    ``row_label``: controller × observer pairs when the rows have an observer)."""
    anchors = {r["file"]: r for r in rows if _is_anchor(r)}
    for r in rows:
        r["score"] = cell_score(r, anchors.get(r["file"]))
    paired = any("observer" in r for r in rows)
    ranking: dict[str, list[dict]] = {}
    for split in sorted({r["split"] for r in rows}, key=str):
        by: dict[str, list[dict]] = {}
        for r in rows:
            if r["split"] == split:
                by.setdefault(row_label(r), []).append(r)
        table = []
        for label, rs in by.items():
            div = sum(r["run_status"] in RUN_FAILED for r in rs)
            entry = {
                "controller": label,
                "scenarios": len(rs),
                "diverged": div,
                # rows without a verdict (a cache of an older version): None
                "passed": (
                    sum(bool(r["passed"]) for r in rs) if all("passed" in r for r in rs) else None
                ),  # fmt: skip
                "aggregate_score": aggregate_score(r["score"] for r in rs),
            }
            if paired:
                entry["observer"] = rs[0].get("observer")
            est = [r["estimate"] for r in rs if r.get("estimate")]
            if est:
                entry.update(estimate_summary(est))
            table.append(entry)
        table.sort(key=lambda t: (t["diverged"], t["aggregate_score"]))
        ranking[str(split)] = table
    return {"definition": SCORE_DEFINITION, "anchor": spec_label(*ANCHOR), "rows": rows,
            "ranking": ranking}  # fmt: skip


def estimate_summary(est: list[dict]) -> dict:
    """A pair's estimate health over its navigation cells: how many were unhealthy, the worst
    position RMS (m, any axis) and the worst NEES mean (None: no cell has one)."""
    rms = [v for e in est for v in e["position_rms"] if v is not None]
    nees = [e["nees_mean"] for e in est if e.get("nees_mean") is not None]
    return {
        "estimate_cells": len(est),
        "estimate_unhealthy": sum(bool(e.get("unhealthy")) for e in est),
        "estimate_position_rms_max": max(rms) if rms else None,
        "nees_mean_max": max(nees) if nees else None,
    }


def format_leaderboard(board: dict) -> str:
    """Markdown: the ranking per split, then the cells (score, final error, IAE, TV, max thrust).

    With observers (``board["observers"]``) the ranking has an observer column and its rows are
    controller × observer pairs; with navigation cells both tables show the estimate's health."""

    def f(v, fmt="{:.3g}"):
        return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)

    def score(v):
        return "∞ (diverged)" if v == math.inf else f(v)

    paired = "observers" in board
    nav = any(r.get("estimate") for r in board["rows"])
    out = [f"Score: {board['definition']}", ""]
    for split, table in board["ranking"].items():
        head = "| rank | controller | " + ("observer | " if paired else "")
        head += "aggregate score | diverged | passed [expect] |"
        if nav:
            head += " estimate unhealthy | max est. pos RMS (m) | max NEES mean |"
        out += [f"**{split} split**", "", head, "|---" * (head.count("|") - 1) + "|"]
        for k, t in enumerate(table, 1):
            line = f"| {k} | {t['controller']} | "
            if paired:
                line += f"{t.get('observer') or OWN_OBSERVER} | "
            line += (f"{score(t['aggregate_score'])} | {t['diverged']}/{t['scenarios']} | "
                     + ("— |" if t.get("passed") is None else f"{t['passed']}/{t['scenarios']} |"))  # fmt: skip
            if nav:
                line += _estimate_rank_md(t)
            out.append(line)
        out.append("")
    for s in board.get("skipped", []):
        out.append(f"Skipped: `{Path(s['file']).name}`: {s['reason']}.")
    if board.get("skipped"):
        out.append("")
    head = "| scenario | split | controller | " + ("observer | " if paired else "")
    head += (
        "status | passed | score | watch circle p95 (m) | heading band p95 (deg) "
        "| final \\|e_pos\\| last sample (m) | IAE pos (m·s) | IAE att, actuated (deg·s) "
        "| thrust TV (N) | max \\|u\\| (N) | chatter index | saturated (%) | within tolerance |"
    )
    if nav:
        head += " est. pos RMS x, y, z (m) | NEES mean | sensors: rejected by the gate |"
    out += [head, "|---" * (head.count("|") - head.count("\\|") - 1) + "|"]
    for r in sorted(board["rows"], key=lambda r: (str(r["split"]), r["scenario"])):
        fe = [math.nan if v is None else v for v in r["final_pose_error"]]
        iae = [math.nan if v is None else v for v in r["iae"]]
        obs = f"{r.get('observer') or OWN_OBSERVER} | " if paired else ""
        ss = r.get("steady_state") or {}
        wc = (ss.get("watch_circle") or {}).get("p95")
        hb = (ss.get("heading_band") or {}).get("p95")
        passive = set(ss.get("passive_dofs") or [])
        att = [
            v for v, n in zip(iae[3:], ("roll", "pitch", "yaw"), strict=True) if n not in passive
        ]
        passed = "—" if r.get("passed") is None else ("yes" if r["passed"] else "**NO**")
        line = (
            f"| {r['scenario']} | {r['split']} | {spec_label(r['controller'], r['preset'])} "
            f"| {obs}{r['status']} | {passed} | {score(r['score'])} | {f(wc)} | {f(hb)} "
            f"| {f(math.hypot(*fe[:3]))} | {f(sum(iae[:3]))} | {f(sum(att))} "
            f"| {f(r['thrust_tv'])} | {f(r['max_abs_thrust'], '{:.0f}')} | {_health_md(r)} |"
        )
        if nav:
            line += _estimate_cell_md(r.get("estimate"))
        out.append(line)
    out += ["", HEALTH_NOTE]
    if nav:
        out += ["", ESTIMATE_NOTE]
    return "\n".join(out) + "\n"


#: how a board shows the anchor's observer (it runs each scenario as written)
OWN_OBSERVER = "(scenario's)"
ESTIMATE_NOTE = (
    "Estimate (navigation cells: each run's health.estimate, the observer's, not the controller's; "
    "the scores stay on the truth): est. pos RMS = RMS of η̂ − η per axis over the run's control "
    "steps; NEES mean = the mean of the EKF's 9-state NEES over the same steps (≈ 9 when "
    f"consistent; **bold** above {NEES_LIMIT:g}, the χ²(9) 99.9 % quantile: overconfident, the "
    "estimate is unhealthy); — for truth and passive (no NEES); sensors: samples refused by the "
    "observer's χ² gate / received, per sensor (health.estimate.sensors; **bold** above 10 %)."
)


def _estimate_cell_md(e: dict | None) -> str:
    if not e:
        return " — | — | — |"
    rms = ", ".join("—" if v is None else f"{v:.3g}" for v in e["position_rms"])
    n = e.get("nees_mean")
    nees = "—" if n is None else f"{n:.3g}"
    if e.get("unhealthy"):
        nees = f"**{nees}**"
    return f" {rms} | {nees} | {rejected_cell(e.get('sensors'), bold='**')} |"


def rejected_cell(sensors: dict | None, bold: str = "") -> str:
    """``dvl 484/901 (54 %), ahrs 3/1001`` (rejected / received per sensor with a rejection; a
    share above metrics.REJECTED_WARN_SHARE between ``bold`` marks); ``none`` or —."""
    from uvdp_mj.simulation.metrics import REJECTED_WARN_SHARE

    if not sensors:
        return "—"
    parts = []
    for name, v in sensors.items():
        if not v.get("rejected"):
            continue
        sh = v.get("rejected_share") or 0.0
        t = f"{name} {v['rejected']}/{v['received']} ({100 * sh:.0f} %)"
        parts.append(f"{bold}{t}{bold}" if sh > REJECTED_WARN_SHARE else t)
    return ", ".join(parts) or "none"


def _estimate_rank_md(t: dict) -> str:
    if "estimate_cells" not in t:
        return " — | — | — |"
    r, n = t.get("estimate_position_rms_max"), t.get("nees_mean_max")
    bad = f"{t['estimate_unhealthy']}/{t['estimate_cells']}"
    if t["estimate_unhealthy"]:
        bad = f"**{bad}**"
    return (f" {bad} | {'—' if r is None else f'{r:.3g}'} "
            f"| {'—' if n is None else f'{n:.3g}'} |")  # fmt: skip


HEALTH_NOTE = (
    "passed: the scenario's [expect] limits, held to every controller and observer (a passive DOF "
    "is never judged). Watch circle p95 / heading band p95: the 95th percentile of the horizontal "
    "distance from the set-point and of |heading error| over the steady state (after the "
    "transient, every physics step). Health (uvdp_mj.simulation.metrics): chatter index = thrust "
    "total variation over that of its low-passed copy (**bold**: chatter); saturated = share of "
    "the time after the transient with a thruster at a limit (**bold**: sustained); within "
    "tolerance = final error of the actuated DOFs within the vehicle- and step-derived tolerance "
    "(+ 3σ of the estimate on an observer)."
)


def _health_md(row: dict) -> str:
    """The three health cells of a leaderboard row (markdown; — when the row has no health)."""
    from uvdp_mj.simulation.metrics import SATURATION_WARN_SHARE

    h = row.get("health") or {}
    if not h:
        return "— | — | —"
    idx = h.get("chatter_index")
    chat = "—" if idx is None else f"{idx:.3g}"
    if h.get("chatter"):
        chat = f"**{chat}**"
    sh = h.get("saturation_share")
    sat = "—" if sh is None else f"{100 * sh:.1f}"
    if sh is not None and sh > SATURATION_WARN_SHARE:
        sat = f"**{sat}**"
    return f"{chat} | {sat} | {'yes' if h.get('within_tolerance') else 'no'}"


def unhealthy_lines(board: dict) -> list[str]:
    """One line per leaderboard cell whose health warns (chatter, sustained saturation, an
    unhealthy estimate)."""
    from uvdp_mj.simulation.metrics import health_warnings

    out = []
    for r in sorted(board["rows"], key=lambda r: (str(r["split"]), r["scenario"])):
        for w in health_warnings(r.get("health") or {}):  # an unhealthy estimate among them
            out.append(f"{r['scenario']} {row_label(r)}: {w}")
    return out


def leaderboard_figure(board: dict, path: Path) -> Path:
    """A scenario × controller heat map of log₂(cell score) (0 = the anchor; ✗ = diverged)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = board["rows"]
    scen = sorted({(str(r["split"]), r["scenario"]) for r in rows})
    ctrls = sorted({row_label(r) for r in rows})
    Z = np.full((len(scen), len(ctrls)), np.nan)
    for r in rows:
        i = scen.index((str(r["split"]), r["scenario"]))
        j = ctrls.index(row_label(r))
        Z[i, j] = math.log2(r["score"]) if math.isfinite(r["score"]) else np.nan
    ylabels = [f"{s} ({sp})" for sp, s in scen]
    # sized by its rows, columns and label lengths (inches; ≈ 0.075 in per character at 9 pt), with
    # a floor so that a 1 × 2 board still has room for its title, labels and colour bar
    char = 0.075
    label_w = char * max(len(t) for t in ylabels)
    longest = char * max(len(c) for c in ctrls)
    label_h = longest * 0.72 + 0.35  # the column labels, at 45°
    col_w = max(1.1, longest * 0.72 + 0.2)  # a column at least as wide as its slanted label
    width = max(7.0, label_w + col_w * len(ctrls) + 2.2)
    height = max(3.6, 0.45 * len(scen) + label_h + 1.3)
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
    lim = max(1.0, float(np.nanmax(np.abs(Z)))) if np.any(np.isfinite(Z)) else 1.0
    im = ax.imshow(Z, cmap="RdYlGn_r", vmin=-lim, vmax=lim, aspect="auto")
    for i in range(len(scen)):
        for j in range(len(ctrls)):
            txt = "✗ diverged" if np.isnan(Z[i, j]) else f"{2 ** Z[i, j]:.2f}"
            dark = np.isfinite(Z[i, j]) and abs(Z[i, j]) > 0.6 * lim  # the colour map's ends
            ax.text(j, i, txt, ha="center", va="center", fontsize=9,
                    color="white" if dark else "black")  # fmt: skip
    ax.set_xticks(range(len(ctrls)), ctrls, rotation=45, ha="right", fontsize=9)
    ax.set_yticks(range(len(scen)), ylabels, fontsize=9)
    fig.colorbar(im, ax=ax, label="log₂ score", shrink=min(1.0, 0.35 + 0.15 * len(scen)))
    ax.set_title(
        "Score per cell relative to ctpid:default\n(watch circle p95 when holding station, "
        "IAE when tracking;\nlower is better; 1 = the anchor)",
        fontsize=10,
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- tune -------------------------------------------------------------------------------------------
def tune(
    files: list[Path],
    name: str,
    preset: str | None,
    *,
    trials: int,
    seed: int,
    workers: int = 1,
    scheduler: str | None = None,
    sets=None,
    progress: Callable[[int, int, float, float], None] | None = None,
    cache: bool = True,
) -> dict:
    """Equal-budget tuning (module docstring): trials, the best point, and the anchor rows.

    preset: the starting preset (trial 0); None: the controller's ``default`` preset if it has
    one (``default_preset``), else its Params defaults."""
    try:
        import optuna  # noqa: F401  (checked here, used in _tune)
    except ImportError:
        raise UvdpInputError("uvdp tune needs Optuna: pip install 'uvdp-mj[tune]'") from None
    from uvdp_mj.control.controller import get_controller_class

    cls = get_controller_class(name)
    if preset is None:
        preset = default_preset(name)
    space = cls.search_space
    if not space:
        raise UvdpInputError(f"--controller: '{name}' declares no search_space")
    if trials < 1:
        raise UvdpInputError("--trials: must be >= 1")
    for f in files:
        derive(f, name, preset, sets)
    # one pool for every trial: its workers keep the compiled kernels between jobs
    pool = None if scheduler else process_pool(workers)
    try:
        return _tune(files, name, preset, space, trials, seed, workers, scheduler, sets, progress,
                     pool, cache)  # fmt: skip
    finally:
        if pool is not None:
            pool.shutdown()


def _tune(files, name, preset, space, trials, seed, workers, scheduler, sets, progress, pool,
          cache=True):  # fmt: skip
    import optuna

    # the anchor once per scenario (cached across calls: run_anchor_cells)
    anchors = run_anchor_cells(files, sets, workers, scheduler, pool, cache)
    dists = {
        label: optuna.distributions.FloatDistribution(sp.low, sp.high, log=sp.log)
        for label, sp in space.items()
    }
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial({label: 1.0 for label in space})  # the starting parameters
    records, best = [], (math.inf, None)
    for k in range(trials):
        t0 = time.perf_counter()
        trial = study.ask(dists)
        scale = {label: float(trial.params[label]) for label in space}
        jobs = [(str(f), name, preset, sets, scale) for f in files]
        rows = [None] * len(jobs)
        for i, row in map_jobs(_run_cell_job, jobs, workers, scheduler, pool):
            rows[i] = row
        scores = [cell_score(r, anchors[r["file"]]) for r in rows]
        obj = aggregate_score(scores)
        study.tell(trial, obj if math.isfinite(obj) else WORST)
        div = sum(r["run_status"] == "diverged" for r in rows)
        records.append(
            {
                "trial": k,
                **{f"scale_{lb}": v for lb, v in scale.items()},
                "objective": obj,
                "status": "ok" if div == 0 else f"diverged {div}/{len(rows)}",
                "wall_time": time.perf_counter() - t0,
            }  # fmt: skip
        )
        if obj < best[0]:
            best = (obj, {"scale": scale, "rows": rows})
        if progress is not None:
            progress(k + 1, trials, obj, best[0])
    return {
        "controller": name,
        "preset": preset,
        "seed": seed,
        "trials": records,
        "best_objective": best[0],
        "start_objective": records[0]["objective"],
        "best": best[1],
        "anchors": anchors,
        "definition": SCORE_DEFINITION,
    }


def default_preset(name: str) -> str | None:
    """The preset ``uvdp tune`` starts from when none is given: the controller's ``default``
    preset if it has one (pid, smc, ctpid), else None (its Params defaults)."""
    from uvdp_mj.control.controller import get_controller_class

    return "default" if "default" in get_controller_class(name).presets else None


def best_toml(result: dict) -> str:
    """``best.toml``: the best multipliers of the preset's vehicle rule (``uvdp_mj.control.tuned``), run
    with ``preset = "tuned:PATH"`` on any vehicle; the gains they resolved to on the first train
    scenario's vehicle are a comment (they hold for that vehicle only)."""
    from uvdp_mj.control import tuned

    best = result["best"]
    params = best["rows"][0]["controller_params"] or {}
    name, base = result["controller"], result["preset"]
    header = [
        f"uvdp tune {spec_label(name, base)}: best of {len(result['trials'])} trials (seed "
        f"{result['seed']}), objective {result['best_objective']:.6g} (start "
        f"{result['start_objective']:.6g}; lower is better, see uvdp_mj/studies/study.py)",
        "",
        f"The result is a vehicle rule: {base or 'the Params defaults'} × the multipliers below",
        "(labels of the controller's search_space). Run it on any vehicle, in a scenario:",
        "  [controller]",
        f'  name = "{name}"',
        '  preset = "tuned:PATH/TO/best.toml"      # relative to the scenario file',
        "or from the command line (absolute or relative to the scenario file):",
        f"  uvdp run SCENARIO --set 'controller.name=\"{name}\"' "
        "--set 'controller.preset=\"tuned:/abs/path/best.toml\"' --set 'controller.params={}'",
        f"  uvdp compare SCENARIO --controllers {spec_label(name, None)}:tuned:PATH,...",
        "",
        f"For information only, on {best['rows'][0].get('scenario', 'the first scenario')}'s "
        "vehicle these resolve to (not to be pasted onto another vehicle):",
    ]
    for k, v in params.items():
        if v is not None:
            header.append(f"  {k} = {_toml_value(v)}")
    return tuned.write_text(name, base, best["scale"], header)


def _toml_value(v: Any) -> str:
    """A parameter as TOML (the one writer, ``uvdp_mj.config.tomlio.toml_value``: strings escaped)."""
    from uvdp_mj.config.tomlio import toml_value

    return toml_value(v, "best.toml: a parameter")


def tune_figure(result: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obj = np.array([t["objective"] for t in result["trials"]], float)
    shown = np.where(np.isfinite(obj), obj, np.nan)
    best = np.minimum.accumulate(np.where(np.isfinite(obj), obj, np.inf))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(np.arange(len(obj)), shown, "o", ms=3, label="trial")
    ax.step(np.arange(len(obj)), np.where(np.isfinite(best), best, np.nan), where="post",
            label="best so far")  # fmt: skip
    ax.set_xlabel("trial")
    ax.set_ylabel("suite score (train split)")
    ax.set_yscale("log")
    ax.set_title(f"uvdp tune {spec_label(result['controller'], result['preset'])}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
