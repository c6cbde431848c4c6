"""Run every robustness case with drfnn `robust`, without its compensator, and with pid `default`.

    .venv/bin/python tools/robustness_report.py [--out docs/robustness]   (≈ 3 min on 2 cores)

Writes ``OUT.json`` (every number) and ``OUT.md`` (the README table). All metrics are the
summary's, accumulated at every physics step in the loop (README "Metrics from the motion"):
final pose error, IAE, thrust total variation (TV) and max |thrust|. "TV ratio" is robust's TV over
the same run with ``use_compensator = false`` (the issue's smoothness bar: ≤ 3). "IAE vs PID" is
Σ IAE(positions) of robust over that of pid `default` (< 1: robust is better), and likewise for the
attitudes.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import uvdp_mj  # noqa: E402
from uvdp_mj.simulation.metrics import summarize  # noqa: E402

CASES = sorted((ROOT / "scenarios" / "robustness").glob("*.toml"))
PAPER = ROOT / "scenarios" / "paper_case.toml"
ROBUST = ['controller.name="drfnn"', 'controller.preset="robust"', "controller.params={}"]
PID = ['controller.name="pid"', 'controller.preset="default"', "controller.params={}"]
QUIET = ["output.compare={}", "output.decimation=100", "output.rerun=false", "output.plots=false"]


def _run(path: Path, sets: list[str]) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = uvdp_mj.load_scenario(path, sets + QUIET)
        return summarize(uvdp_mj.run(scn), scn)


def _row(name: str, path: Path, base: list[str]) -> dict:
    rob = _run(path, base)
    off = _run(path, base + ["controller.params.use_compensator=false"])
    pid = _run(path, PID)

    def err(s):
        e = np.asarray([np.nan if v is None else v for v in s["final_pose_error"]], float)
        return float(np.linalg.norm(e[:3])), float(np.nanmax(np.abs(e[3:])))

    def iae(s):
        a = np.asarray([np.nan if v is None else v for v in s["iae"]], float)
        return float(a[:3].sum()), float(a[3:].sum())

    (rp, ra), (pp, pa) = err(rob), err(pid)
    (ri, rai), (pi, pai) = iae(rob), iae(pid)
    return {
        "case": name,
        "robust": {
            "status": rob["status"],
            "final_pos_m": rp,
            "final_att_deg": ra,
            "iae_pos": ri,
            "iae_att": rai,
            "thrust_tv": rob["thrust_tv"],
            "max_abs_thrust": rob["max_abs_thrust"],
            "passed": rob["passed"],
            "z_settle_time": rob["z_settle_time"],
        },
        "no_compensator": {"status": off["status"], "thrust_tv": off["thrust_tv"]},
        "pid": {
            "status": pid["status"],
            "final_pos_m": pp,
            "final_att_deg": pa,
            "iae_pos": pi,
            "iae_att": pai,
            "thrust_tv": pid["thrust_tv"],
            "max_abs_thrust": pid["max_abs_thrust"],
        },
        "tv_ratio": rob["thrust_tv"] / off["thrust_tv"] if off["thrust_tv"] else None,
        "iae_vs_pid_pos": ri / pi if pi else None,
        "iae_vs_pid_att": rai / pai if pai else None,
    }


def _md(rows: list[dict]) -> str:
    head = (
        "| case | robust: final \\|e_pos\\| / \\|e_att\\| | TV ratio | max \\|u\\| (N) "
        "| pid: final \\|e_pos\\| / \\|e_att\\| | IAE robust / pid (pos, att) |\n"
        "|---|---|---|---|---|---|\n"
    )
    out = []
    for r in rows:
        a, p = r["robust"], r["pid"]
        bar = a["final_pos_m"] <= 0.02 and a["final_att_deg"] <= 0.2 and a["status"] != "diverged"
        mark = "" if bar else " **✗**"
        tv = r["tv_ratio"]
        tvs = f"{tv:.2f}" if tv is not None and tv <= 3 else f"**{tv:.1f}**"
        out.append(
            f"| {r['case']} | {a['final_pos_m'] * 1e3:.1f} mm / {a['final_att_deg']:.3f}°{mark} "
            f"| {tvs} | {a['max_abs_thrust']:.0f} "
            f"| {p['final_pos_m'] * 1e3:.1f} mm / {p['final_att_deg']:.3f}° "
            f"| {r['iae_vs_pid_pos']:.2f}, {r['iae_vs_pid_att']:.2f} |"
        )
    return head + "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "robustness"), help="output stem")
    args = ap.parse_args(argv)
    jobs = [(c.stem, c, []) for c in CASES] + [("paper_case (robust preset)", PAPER, ROBUST)]
    rows = []
    for i, (name, path, base) in enumerate(jobs, 1):
        print(f"[{i}/{len(jobs)}] {name}", file=sys.stderr, flush=True)
        rows.append(_row(name, path, base))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(rows, indent=1) + "\n")
    out.with_suffix(".md").write_text(_md(rows))
    print(_md(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
