"""One cell of a study (a scenario run with a controller spec: a leaderboard row), and the
anchor's cells, cached across calls while the resolved scenario and the code are unchanged."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.studies.jobs import map_jobs
from uvdp_mj.studies.scores import ANCHOR
from uvdp_mj.studies.specs import derive

PER_DOF = ("final_pose_error", "iae", "rms_error", "settling_time")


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
#: controller name → ``code_version(controller)`` (the narrowed hash)
_CODE_VERSIONS: dict[str, str] = {}
#: the controllers' modules every controller's numbers depend on
_SHARED_CONTROLLER_FILES = ("__init__.py", "common.py", "kernels.py")


def _code_hash(controller: str | None) -> str:
    import hashlib
    from importlib.metadata import PackageNotFoundError, version

    import uvdp_mj.controllers

    h = hashlib.sha256()
    package = Path(__file__).resolve().parents[1]  # uvdp_mj/ (this file is uvdp_mj/studies/)
    ctrl = Path(uvdp_mj.controllers.__file__).parent
    # a fixed order (the package, then the controllers — one root in a wheel), not the paths'
    # order: the same sources hash alike wherever the checkout lies
    roots = [package] + ([ctrl] if ctrl != package / "controllers" else [])
    keep = None if controller is None else {*_SHARED_CONTROLLER_FILES, f"{controller}.py"}
    for root in roots:
        for f in sorted(root.rglob("*.py")):
            if keep is not None and f.parent == ctrl and f.name not in keep:
                continue  # another controller's module: not this controller's numbers
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    for dist in ("mujoco", "numpy", "numba"):
        try:
            h.update(f"{dist}={version(dist)}".encode())
        except PackageNotFoundError:
            h.update(f"{dist}=?".encode())
    return h.hexdigest()


def code_version(controller: str | None = None) -> str:
    """sha256 of the code a cell's numbers depend on: every source file of ``uvdp_mj`` (the
    controllers included) and the versions of MuJoCo, NumPy and numba. Any edit changes it.

    ``controller``: the same without the other controllers' modules (the shared ones,
    ``_SHARED_CONTROLLER_FILES``, kept): a cell of that controller — an edit of ``drfnn.py``
    leaves pid's cells cached (the preset grid uses it)."""
    global _CODE_VERSION
    if controller is not None:
        if controller not in _CODE_VERSIONS:
            _CODE_VERSIONS[controller] = _code_hash(controller)
        return _CODE_VERSIONS[controller]
    if _CODE_VERSION is None:
        _CODE_VERSION = _code_hash(None)
    return _CODE_VERSION


def cell_key(scn, scale=None, per_controller: bool = False) -> str:
    """The identity of a cell: sha256 of its resolved scenario (defaults filled in, overrides
    applied; the file's own path left out and the vehicle model by its content, so a copied
    suite folder finds the same key), the multipliers and ``code_version()`` (with
    ``per_controller``: ``code_version(<the scenario's controller>)``)."""
    import hashlib
    import json

    from uvdp_mj.config.scenario import scenario_to_dict
    from uvdp_mj.simulation.metrics import clean

    d = scenario_to_dict(scn)
    d.pop("source", None)
    model = Path(d["vehicle"]["model"])
    d["vehicle"]["model"] = hashlib.sha256(model.read_bytes()).hexdigest()
    text = json.dumps(
        {"scenario": clean(d), "scale": scale or {}, "code": code_version(scn.controller.name if per_controller else None)},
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


def _cell(row: dict) -> tuple:
    return row["controller"], row["preset"], row.get("observer")


def _is_anchor(row: dict) -> bool:
    return _cell(row) == (*ANCHOR, None)
