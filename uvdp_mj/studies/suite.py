"""The benchmark suite: the scenario files of a split, every (scenario, controller[, observer])
cell plus the anchor, and the leaderboard's scores and ranking (``uvdp suite``)."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation.result import RUN_FAILED
from uvdp_mj.studies import cells
from uvdp_mj.studies.jobs import map_jobs
from uvdp_mj.studies.scores import (
    ANCHOR,
    SCORE_DEFINITION,
    aggregate_score,
    cell_score,
    estimate_summary,
)
from uvdp_mj.studies.specs import derive, has_nav_sensors, row_label, spec_label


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

    observers: every spec × every observer (the rule of uvdp_mj.studies.specs); the scenarios without
    ``[[navigation.sensors]]`` are skipped (the board's ``skipped``), an input error if none is
    left. cache: reuse the anchor's cells from earlier calls when nothing changed (``cell_key``:
    the resolved scenario and the code); its rows then say ``"cached": true``."""
    skipped: list[dict] = []
    anchor = (*ANCHOR, None)
    if observers is None:
        pairs = [(name, preset, None) for name, preset in specs]
    else:
        files, skipped = observer_files(files, sets)
        if not files:
            raise UvdpInputError(
                f"--observers: no selected scenario has navigation.sensors "
                f"({len(skipped)} without; give [[navigation.sensors]] or drop --observers)"
            )
        pairs = [(name, preset, obs) for name, preset in specs for obs in observers]
    if anchor not in pairs:
        pairs.append(anchor)
    # every scenario is derived (validated) for every cell before anything runs
    for f in files:
        for name, preset, obs in pairs:
            derive(f, name, preset, sets, obs)
    hits, jobs, keys = cells.anchor_lookup(files, sets, cache)
    jobs += [(str(f), name, preset, sets) + (() if obs is None else (None, obs))
             for f in files for name, preset, obs in pairs if (name, preset, obs) != anchor]  # fmt: skip
    total = len(jobs) + len(hits)
    rows: list[dict] = []

    def done(row):
        rows.append(row)
        if progress is not None:
            progress(len(rows), total, row)

    for row in hits.values():
        done(row)
    for _, row in map_jobs(cells._run_cell_job, jobs, workers, scheduler):
        cells.keep_anchor(row, keys, cache)
        done(row)
    order = {(str(f), c): k for k, (f, c) in enumerate((f, c) for f in files for c in pairs)}
    rows.sort(key=lambda r: order.get((r["file"], cells._cell(r)), len(order)))
    board = leaderboard(rows)
    if observers is not None:
        board["observers"] = list(observers)
        board["skipped"] = skipped
    return board


def leaderboard(rows: list[dict]) -> dict:
    """Scores for rows (which include the anchor's), and the per-split ranking (by
    ``row_label``: controller × observer pairs when the rows have an observer)."""
    anchors = {r["file"]: r for r in rows if cells._is_anchor(r)}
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
