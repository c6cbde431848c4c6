"""``make retune``: the equal-budget re-tune of every ``tuned`` preset (issue 29 item 6).

    .venv/bin/python tools/retune.py [--trials 40]     (the full budget: 40 trials per controller)

Runs ``uvdp tune scenarios/suite`` (its train split) for pid (from ``default``), smc (from
``default``) and drfnn (from ``robust``) with the same number of trials and seed 0, one after the
other, into ``runs/retune/NAME/``, and prints for each the ``TUNED`` multipliers and the objective
text ``"start → best"`` to paste into ``controllers/NAME.py`` (``TUNED`` and its ``tuned_rule``
call; the budget's text is ``controllers/common.py`` ``TUNE_BUDGET``). Then ``make results``
regenerates docs/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: controller → the preset its ``tuned`` preset multiplies
BASES = {"pid": "default", "smc": "default", "drfnn": "robust"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--controllers", default=",".join(BASES))
    ap.add_argument("--out", default=str(ROOT / "runs" / "retune"))
    a = ap.parse_args(argv)
    uvdp = str(Path(sys.executable).with_name("uvdp"))
    for name in a.controllers.split(","):
        out = Path(a.out) / name
        cmd = [uvdp, "tune", str(ROOT / "scenarios" / "suite"), "--controller", name, "--preset",
               BASES[name], "--trials", str(a.trials), "--seed", "0", "--out", str(out)]  # fmt: skip
        print(" ".join(cmd), file=sys.stderr, flush=True)
        rc = subprocess.call(cmd)
        if rc != 0:
            return rc
        d = json.loads((out / "tune.json").read_text())
        body = ",\n".join(f'    "{k}": {v:.6g}' for k, v in d["scale"].items())
        print(f"# controllers/{name}.py ({a.trials} trials, {d['wall_time']:.0f} s)\n"
              f"TUNED = {{\n{body},\n}}\n"
              f"objective: \"{d['start_objective']:.3g} → {d['best_objective']:.3g}\"\n", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
