"""Check the presets on a vehicle family (issue 20 item 2): write the family, run every case.

    python tools/vehicle_family.py                       # the default family, every preset
    python tools/vehicle_family.py --out fam --write-only  # only write the MJCFs
    python tools/vehicle_family.py --model my_rov.xml --scales 0.5,1,2   # your own vehicle, scaled
    python tools/vehicle_family.py --members hex10 --presets pid:default,smc:default

For each member × case × preset it prints the final position / attitude error, the thrust total
variation against pid ``default``'s on the same case (TV ratio) and the share of the second half
of the run that any thruster sits at a limit, and the verdict against the bar (2 cm, 0.5°,
TV ratio ≤ 10, saturation ≤ 5 %). ``--json PATH`` writes the rows. The family and its scaling
rules: ``uvdp_mj/studies/vehicle_family.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from uvdp_mj.studies.vehicle_family import CASES, PRESETS, SCALES, SHIPPED, family, run_case


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", help="folder for the generated MJCFs (default: a temporary one)")
    ap.add_argument("--model", help="an MJCF written like models/rov6dof.xml, scaled instead")
    ap.add_argument("--scales", default=",".join(f"{s:g}" for s in SCALES))
    ap.add_argument("--members", help="comma-separated member names (default: all)")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--presets", default=",".join(f"{c}:{p}" for c, p in PRESETS))
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--deadzone", default="none", choices=("none", "thruster"))
    ap.add_argument("--write-only", action="store_true")
    ap.add_argument("--json", help="write the rows to this file")
    a = ap.parse_args(argv)
    out = Path(a.out) if a.out else Path(tempfile.mkdtemp(prefix="uvdp_family_"))
    scales = [float(s) for s in a.scales.split(",") if s]
    shipped = () if a.model else tuple(SHIPPED)
    members = family(out, scales, shipped, hex10=not a.model, source=a.model)
    if a.members:
        keep = set(a.members.split(","))
        members = [m for m in members if m.name in keep]
    for m in members:
        print(f"{m.name:16s} {m.model}  (timestep {m.timestep:g} s)")
    if a.write_only:
        return 0
    presets = [tuple(p.split(":")) for p in a.presets.split(",")]
    if ("pid", "default") not in presets:
        presets.insert(0, ("pid", "default"))  # the TV reference
    rows, failed = [], 0
    hdr = f"{'member':16s} {'case':15s} {'preset':15s} {'pos cm':>8s} {'att deg':>8s}"
    print(hdr + f" {'TV ratio':>9s} {'sat %':>6s}  verdict")
    for m in members:
        for case in a.cases.split(","):
            res = {f"{c}:{p}": run_case(m, case, c, p, out, a.duration, deadzone=a.deadzone)
                   for c, p in presets}  # fmt: skip
            ref = res["pid:default"]["tv"]
            for label, r in res.items():
                r["tv_ratio"] = r["tv"] / ref if ref > 0 else float("nan")
                ok = (
                    r["status"] == "ok"
                    and r["pos_err"] < 0.02
                    and r["att_err"] < 0.5
                    and r["tv_ratio"] <= 10.0
                    and r["sat_share"] <= 0.05
                )
                failed += not ok
                r["ok"] = ok
                print(
                    f"{m.name:16s} {case:15s} {label:15s} {100 * r['pos_err']:8.3f} "
                    f"{r['att_err']:8.3f} {r['tv_ratio']:9.2f} {100 * r['sat_share']:6.1f}  "
                    f"{'ok' if ok else 'FAIL'}",
                    flush=True,
                )
                rows.append(r)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    print(f"{len(rows) - failed}/{len(rows)} within the bar")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
