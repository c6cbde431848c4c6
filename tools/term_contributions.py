"""What carries the convergence: each term of eq. 36 on the paper case, at every control step.

    .venv/bin/python tools/term_contributions.py [--out docs/term_contributions]   (≈ 1 min)

Runs ``scenarios/paper_case.toml`` with drfnn ``paper`` and with drfnn ``robust``, recorded at every
physics step (decimation 1, control period = physics step), and splits the command into its terms:
the feedback (λK·e for the paper's law, K·z for ``feedback = "kz"``), the DRFNN output û_r, the
robust term u_s, the compensator τ_F and (robust) the offset b̂. For each term and DOF it reports
the mean |term| over the whole run (N, N·m) and over the last 20 s (the steady state, where the
dead-zone and Δf are all that is left to fight). The law's terms are in the frame the law runs in
(body for ``paper``, earth for ``robust``: at ≤ 5° attitudes the two differ by < 0.4 %); τ_F is
at the plant input. An ablation, each term off in turn, gives its effect on the final error and
IAE. Writes ``OUT.json`` and ``OUT.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import uvdp_mj  # noqa: E402
from uvdp_mj.simulation.metrics import summarize  # noqa: E402

PAPER = ROOT / "scenarios" / "paper_case.toml"
PRESETS = {
    "paper": ['controller.preset="paper"', "controller.params={}"],
    "robust": ['controller.preset="robust"', "controller.params={}"],
}
QUIET = ["output.compare={}", "output.rerun=false", "output.plots=false"]
ABLATION = {
    "NN off": "controller.params.use_nn=false",
    "compensator off": "controller.params.use_compensator=false",
    "u_s off": "controller.params.use_robust=false",
}
DOFS = ("x", "y", "z", "φ", "θ", "ψ")


def _load(sets):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return uvdp_mj.load_scenario(PAPER, sets + QUIET)


def _terms(preset: str) -> dict:
    scn = _load(PRESETS[preset] + ["output.decimation=1"])
    r = uvdp_mj.run(scn)
    p = r.controller_params
    unit = np.r_[np.ones(3), np.full(3, 180.0 / math.pi)]  # controller units: m and deg
    K = np.asarray(p["K"], float)
    lam = float(p["lam"])
    e = r.e * unit
    fb = K * (r.z * unit) if p["feedback"] == "kz" else lam * K * e
    I = r.internals
    terms = {"feedback": fb, "u_r (NN)": I["u_r"], "u_s (robust)": I["u_s"], "τ_F": I["tau_F"]}
    if np.any(np.asarray(p.get("gamma_b", 0.0)) > 0):
        terms["b̂ (offset)"] = I["b_hat"]
    tail = r.t >= r.t[-1] - 20.0
    out = {}
    for name, v in terms.items():
        out[name] = {
            "mean_abs": np.abs(v).mean(axis=0).tolist(),
            "mean_abs_last20s": np.abs(v[tail]).mean(axis=0).tolist(),
            "mean_last20s": v[tail].mean(axis=0).tolist(),
        }
    s = summarize(r, scn)
    base = {"final_pose_error": s["final_pose_error"], "iae": s["iae"]}
    abl = {}
    for label, key in ABLATION.items():
        sa = summarize(uvdp_mj.run(sc := _load(PRESETS[preset] + [key])), sc)
        abl[label] = {
            "status": sa["status"],
            "final_pose_error": sa["final_pose_error"],
            "iae": sa["iae"],
        }
    return {"terms": out, "base": base, "ablation": abl}


def _md(res: dict) -> str:
    lines = []
    for preset, d in res.items():
        lines.append(
            f"**drfnn `{preset}`** — mean |term| over 100 s / over the last 20 s (N, N·m)\n"
        )
        lines.append("| term | " + " | ".join(DOFS) + " |")
        lines.append("|---|" + "---|" * 6)
        for name, t in d["terms"].items():
            cells = [
                f"{a:.3g} / {b:.3g}"
                for a, b in zip(t["mean_abs"], t["mean_abs_last20s"], strict=True)
            ]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines.append("")
        lines.append("| ablation | final error (m, deg) | IAE (m·s, deg·s) |")
        lines.append("|---|---|---|")

        def fmt(v):
            return "[" + ", ".join("—" if x is None else f"{x:.2g}" for x in v) + "]"

        lines.append(
            f"| all terms | {fmt(d['base']['final_pose_error'])} | {fmt(d['base']['iae'])} |"
        )
        for label, a in d["ablation"].items():
            st = "" if a["status"] == "ok" else f" ({a['status']})"
            lines.append(f"| {label}{st} | {fmt(a['final_pose_error'])} | {fmt(a['iae'])} |")
        lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "term_contributions"), help="output stem")
    args = ap.parse_args(argv)
    res = {}
    for preset in PRESETS:
        print(f"drfnn {preset} …", file=sys.stderr, flush=True)
        res[preset] = _terms(preset)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    out.with_suffix(".md").write_text(_md(res))
    print(_md(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
