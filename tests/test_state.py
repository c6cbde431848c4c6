"""The loop state's one declaration (uvdp_mj.simulation.state): every layout is derived from RECORD,
every slot lies inside its array and no two overlap, the kernel writes what RECORD says, and
nothing outside the simulation layer indexes the loop's arrays."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario

from uvdp_mj.physics.thruster_models import MODEL_T200
from uvdp_mj.simulation import output_size, result, sim, store
from uvdp_mj.simulation import state as S

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper_case.toml"
NAV = REPO / "scenarios" / "navigation" / "bluerov2_tank_ekf.toml"
TETHER = REPO / "scenarios" / "tether" / "bluerov2_tether_pid.toml"
#: a file without figures, its [expect] kept: make_scenario(path, **QUIET, scenario__duration=T)
QUIET = {"keep_expect": True, "output.rerun": False, "output.plots": False}


# -- the slots ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(S.BLOCKS))
def test_every_slot_of_a_block_is_inside_it_and_none_overlap(name):
    blk = S.BLOCKS[name]
    taken = np.zeros(blk.size, int)
    for slot, span in blk.spans().items():
        assert span.start >= 0 and span.stop <= blk.size, f"{name}.{slot} outside [0, {blk.size})"
        taken[span.start : span.stop] += 1
    assert (taken == 1).all(), f"{name}: indices {np.flatnonzero(taken != 1)} taken ≠ once"


def test_the_hand_numbers_the_blocks_replace_are_kept():
    # the offsets numba folded in before (the kernel cache, the station and tether blocks)
    assert (S.SB_SSE, S.SB_MAX, S.SB_DMAX, S.SB_PMAX, S.SB_FAULTS) == (7, 13, 19, 20, 21)
    assert (S.FR_SSE, S.FR_SIZE) == (5, 11)
    assert (S.T_RA, S.T_CUR0, S.T_TENSION) == (S.P_SIZE, S.P_SIZE + 21, S.P_SIZE + 25)
    assert (S.FT_DETECTED, S.FT_INDEX, S.FT_SIZE) == (5, 6, 7)


def test_the_blocks_of_a_built_run_tile_its_arrays():
    """F = the scalars, the ocean block at I[I_OCEAN], the station block at I[I_STATION], back to
    back to its end (numba checks no bounds: a block past another corrupts it silently)."""
    scn = make_scenario(
        PAPER,
        **QUIET,
        scenario__duration=0.2,
        plant__faults=[{"at": 0.1, "thruster": 0, "kind": "off"}],
    )
    Ld = sim.build(scn).loop
    n = Ld.VN.shape[1]
    assert Ld.I.shape == (S.I_SIZE,) and Ld.V6.shape == (S.V_SIZE, 6)
    assert Ld.VN.shape == (S.N_SIZE, n) and Ld.faults.shape == (1, S.FT_SIZE)
    o, st = int(Ld.I[S.I_OCEAN]), int(Ld.I[S.I_STATION])
    assert o == S.F_SIZE  # the ocean block right after the scalars
    assert st > o and st - o == 6 * int(Ld.I[S.I_WAVES]) + 12 + 2
    nf = int(Ld.F[st + S.SB_NF])
    assert nf == 1 and len(Ld.F) == st + S.SB_FAULTS + nf * S.FR_SIZE + 2 * S.HIST_BINS


# -- every layout from RECORD ---------------------------------------------------------------------------
def _hand_columns(n_thr, n_int, nodes, nav):
    # counted by hand: t, 13 six-vectors, 3 per-thruster arrays, fluid velocity (3), wave
    # elevation (1); the tether's tension (3), wrench (6), nodes (3 each); η̂, ν̂, 12 σ, NEES
    base = 1 + 13 * 6 + 3 * n_thr + 4
    return base + (9 + 3 * nodes if nodes else 0) + (25 if nav else 0) + n_int


@pytest.mark.parametrize(
    "n_thr, n_int, nodes, nav",
    [(8, 0, 0, False), (6, 12, 0, True), (8, 3, 11, False), (4, 1, 5, True)],
)
def test_record_layout_is_record_in_order(n_thr, n_int, nodes, nav):
    lay = S.record_layout(n_thr, n_int, nodes, nav)
    active = {"", *(["tether"] if nodes else []), *(["navigation"] if nav else [])}
    cols = [c for c in S.RECORD if c.when in active]
    assert list(lay) == [c.name for c in cols] + ["internals"]
    c0 = 0
    for c in cols:
        assert lay[c.name] == slice(c0, c0 + c.columns(n_thr, nodes))
        c0 += c.columns(n_thr, nodes)
    assert lay["internals"] == slice(c0, c0 + n_int)
    assert S.record_columns(n_thr, n_int, nodes, nav) == c0 + n_int
    assert c0 + n_int == _hand_columns(n_thr, n_int, nodes, nav)


def test_the_results_arrays_and_the_store_are_record():
    assert list(result.ARRAYS) == [c.name for c in S.RECORD if c.when == ""]
    assert list(result.TETHER_ARRAYS) == [c.name for c in S.RECORD if c.when == "tether"]
    assert list(result.NAV_ARRAYS) == [c.name for c in S.RECORD if c.when == "navigation"]
    for c in S.RECORD:
        assert result.COLUMNS[c.name] == c.width
        assert result.OPTIONAL_ARRAYS.get(c.name, result.ARRAYS.get(c.name)) == (c.unit, c.meaning)
    fields = {f.name for f in dataclasses.fields(result.Result)}
    assert {c.name for c in S.RECORD} <= fields  # every recorded array is a Result attribute
    assert store.SCALAR_KEYS == tuple(c.name for c in S.RECORD if c.width == 1)
    assert set(store.SCALAR_KEYS) == {"t", "wave_elevation", "nees"}


def test_the_reference_page_lists_record():
    page = (REPO / "docs" / "reference" / "timeseries.md").read_text(encoding="utf-8")
    keys = re.findall(r"^\| `([a-z_]+)` \|", page, re.M)
    assert keys[: len(S.RECORD)] == [c.name for c in S.RECORD]


def test_the_accumulators_are_accum():
    Ld = sim.build(make_scenario(PAPER, **QUIET, scenario__duration=0.01)).loop
    acc = S.accum(Ld)
    assert [k for k in acc if not k.startswith("station_")] == [
        a.key for a in S.ACCUM if a.when == ""
    ]
    assert {f"station_{k}" for k, *_ in S.STATION} <= set(acc)
    assert {f"station_fault_{k}" for k, *_ in S.STATION_FAULT} <= set(acc)


# -- the output estimate ---------------------------------------------------------------------------------
@pytest.mark.parametrize("path, nav", [(PAPER, False), (NAV, True), (TETHER, False)])
def test_output_bytes_counts_every_column_a_build_allocates(path, nav):
    """The estimate is the record a build allocates: its navigation columns (25) included (the
    estimate of before left them out) and the tether's."""
    scn = make_scenario(path, **QUIET, scenario__duration=0.05, output__decimation=7)
    nodes = scn.plant.tether.segments + 1 if scn.plant.tether is not None else 0
    assert (nodes > 0) == (path == TETHER)
    built = sim.build(scn)
    n_thr = built.vehicle.n_thrusters
    n_int = sum(built.internal_sizes.values())
    rec = built.loop.rec
    assert rec.shape[1] == _hand_columns(n_thr, n_int, nodes, nav)
    assert output_size.output_bytes(scn, n_thr, n_int) == rec.nbytes
    assert output_size.tether_columns(scn) == (9 + 3 * nodes if nodes else 0)


# -- the kernel writes what RECORD says ------------------------------------------------------------------
def _expected(c, Ld, n):
    if c.block == "t":
        return S.LoopView(Ld).t
    if c.block == "V6":
        return Ld.V6[c.slot, : c.width]
    if c.block == "VN":
        return Ld.VN[c.slot]
    if c.block == "U":  # a t200: its u; a linear thruster: its thrust command
        return np.where(Ld.VN[S.N_MODEL] == MODEL_T200, Ld.VN[c.slot], Ld.VN[S.N_THRUST_CMD])
    if c.block == "F":
        return Ld.F[c.slot]
    if c.block == "nstd":
        return Ld.nstd[c.slot : c.slot + c.width]
    return Ld.TN[0].ravel()  # "TN": the tether's nodes


@pytest.mark.parametrize("path", [PAPER, NAV, TETHER])
def test_the_last_record_row_holds_the_final_state_of_each_slot(path):
    """Row −1 is recorded at the final evaluation (k = n_steps), after which nothing changes:
    each RECORD column must hold its block's slot — so the kernel's writes follow RECORD."""
    s = sim.build(make_scenario(path, **QUIET, scenario__duration=0.1))
    res = sim.execute(s)
    assert res.status == "ok"
    Ld, view = s.loop, S.LoopView(s.loop)
    assert view.k == res.n_steps == s.n_steps and view.ok
    written = [c for c in S.RECORD if getattr(res, c.name) is not None]
    # the base 19, + η̂, ν̂, σ, NEES with the navigation, + tension, wrench, nodes with a tether
    assert len(written) == 19 + 4 * (path == NAV) + 3 * (path == TETHER)
    for c in written:
        got = np.asarray(getattr(res, c.name))[-1]
        np.testing.assert_array_equal(got, _expected(c, Ld, Ld.VN.shape[1]), err_msg=c.name)
    eta, nu, _ = view.pose(s.data.qpos, s.data.qvel)
    np.testing.assert_allclose(eta, res.eta[-1], atol=1e-12)
    np.testing.assert_allclose(nu, res.nu[-1], atol=1e-12)
    acc = view.accum()
    assert all(acc[k] == res.accum[k] for k in acc)


# -- nothing above the simulation layer indexes the arrays -----------------------------------------------
def test_no_raw_slot_index_outside_the_simulation_layer():
    raw = re.compile(r"\b(?:L|loop)\.[IFVN]_[A-Z]")
    hits = [
        f"{p.relative_to(REPO)}:{i}"
        for p in sorted((REPO / "uvdp_mj").rglob("*.py"))
        if "simulation" not in p.parts
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if raw.search(line)
    ]
    assert not hits, f"raw loop slots outside uvdp_mj/simulation/: {hits}"
