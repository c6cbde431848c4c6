"""What the DRFNN contributes (issue 29 item 7): drfnn ``robust`` with and without its network.

    make network                                    # = python tools/network_contribution.py
    python tools/network_contribution.py --hardest 3 --grid docs/results/preset_grid.json

Runs drfnn ``robust`` as it is and with ``controller.params.use_nn = false`` (û_r = 0, the switch of
``scenarios/paper_case_no_nn.toml``; everything else equal) on

- the scenario files given (default: ``scenarios/robustness/unmodelled_damping.toml`` — plant
  damping ×2, linear and quadratic, unknown to the controller — and ``scenarios/paper_case.toml``
  with ``controller.preset = "robust"``), and
- the ``--hardest`` cells of the preset grid (``tools/preset_grid.py``): drfnn robust's rows with
  the largest IAE ratio to pid tuned (else the largest horizontal RMS) in ``--grid``.

Per case: IAE per DOF with and without the network and their ratio (without / with: > 1 means
the network lowers the IAE), horizontal RMS after the transient for the grid cells. Writes
``--out``.md and .json.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
FILES = (
    ("scenarios/robustness/unmodelled_damping.toml", []),
    (
        "scenarios/paper_case.toml",
        ["controller.preset=robust", "controller.params={}", "expect={}"],
    ),
)
NO_NN = "controller.params.use_nn=false"


def _grid():
    spec = importlib.util.spec_from_file_location("preset_grid", ROOT / "tools" / "preset_grid.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_file(path: str, sets: list[str]) -> dict:
    """IAE (per DOF), status, final error of one scenario file with ``sets``."""
    import uvdp_mj
    from uvdp_mj.simulation.metrics import summarize

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = uvdp_mj.load_scenario(ROOT / path, sets + ["output.compare={}"])
        r = uvdp_mj.run(scn)
        s = summarize(r, scn)
    return {"status": s["status"], "iae": [float(x) for x in s["iae"]],
            "final": [float(x) for x in s["final_pose_error"]], "hrms": None}  # fmt: skip


def hardest(grid_json: Path, n: int) -> list[tuple]:
    """The n drfnn robust cells of the grid that are hardest for it (IAE ratio, else RMS)."""
    try:
        rows = json.loads(grid_json.read_text())
    except (OSError, ValueError):
        return []
    d = [r for r in rows if r["preset"] == "drfnn:robust"]
    d.sort(key=lambda r: (-(r.get("iae_ratio") or 0.0), -r["hrms"]))
    keys = ("vehicle", "disturbance", "period", "observer", "preset", "seed", "duration")
    return [tuple(r.get(k, 120.0) for k in keys) for r in d[:n]]


def ratio(without: list[float], with_: list[float]) -> list[float]:
    return [a / b if b > 0 else math.nan for a, b in zip(without, with_, strict=True)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--files", default=None, help="comma-separated scenario files (default above)")
    ap.add_argument("--hardest", type=int, default=3)
    ap.add_argument("--grid", default=str(ROOT / "docs" / "results" / "preset_grid.json"))
    ap.add_argument("--out", default=str(ROOT / "docs" / "results" / "network_contribution"))
    a = ap.parse_args(argv)
    files = FILES if a.files is None else [(f, []) for f in a.files.split(",") if f]
    cases = []
    for path, sets in files:
        w = run_file(path, sets)
        wo = run_file(path, sets + [NO_NN])
        cases.append(
            {"case": path + (f" ({', '.join(sets)})" if sets else ""), "with": w, "without": wo}
        )
        print(f"{path}: without/with IAE {[round(x, 3) for x in ratio(wo['iae'], w['iae'])]}",
              file=sys.stderr, flush=True)  # fmt: skip
    g = _grid()
    for c in hardest(Path(a.grid), a.hardest):
        w = g.run_cell(*c)
        wo = g.run_cell(*c, params="use_nn = false")
        name = f"grid: {c[0]} {c[1]} {c[2] * 1000:g} ms {c[3]} seed {c[5]}, {c[6]:g} s"
        cases.append({"case": name, "with": w, "without": wo})
        print(f"{name}: without/with IAE {[round(x, 3) for x in ratio(wo['iae'], w['iae'])]}",
              file=sys.stderr, flush=True)  # fmt: skip
    out = Path(a.out)
    out.with_suffix(".json").write_text(json.dumps(cases, indent=1))
    cmd = "python tools/network_contribution.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    lines = [
        "# What the DRFNN contributes (issue 29 item 7)\n",
        f"`{cmd.strip()}` (`make network`). drfnn `robust` as shipped and with "
        "`controller.params.use_nn = false` (û_r = 0; everything else equal). Ratio = IAE without "
        "the network / IAE with it: above 1 the network helps, 1.00 it changes nothing.\n",
        "| case | status with / without | IAE with (x y z m·s, roll pitch yaw deg·s) | IAE without | "
        "ratio without / with | horiz. RMS with / without (m) |",
        "|---|---|---|---|---|---|",
    ]
    for c in cases:
        w, wo = c["with"], c["without"]
        hr = "—" if w.get("hrms") is None else f"{w['hrms']:.4f} / {wo['hrms']:.4f}"
        lines.append(
            f"| {c['case']} | {w['status']} / {wo['status']} | "
            f"{' '.join(f'{x:.3g}' for x in w['iae'])} | {' '.join(f'{x:.3g}' for x in wo['iae'])} | "
            f"{' '.join(f'{x:.5f}' for x in ratio(wo['iae'], w['iae']))} | {hr} |"
        )
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out.with_suffix('.md')}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
