"""The suite score: a cell against the anchor, a controller's aggregate, the estimate's
health over a pair's cells.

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
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from uvdp_mj.simulation.result import RUN_FAILED

ANCHOR = ("ctpid", "default")
#: TV above this multiple of the anchor's counts against a cell's score
TV_ALLOWANCE = 10.0
IAE_FLOOR = 1e-6
#: the floor of a station-keeping cell's p95 (m, deg): the steady-state histogram's lowest bin
STATION_FLOOR = 1e-4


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
