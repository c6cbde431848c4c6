"""Hand mutations: apply each ``[[mutant]]`` of a TOML file in a scratch copy, run its tests, record.

    .venv/bin/python tools/mutate/hand.py tools/mutate/round4b.toml [--only ID ...]

Each mutant names a ``file``, an ``old`` text that must occur exactly once in it (or ``nth``), its
``new`` text and the ``tests`` (pytest node ids) that own the code. The mutants run one at a time in
a scratch copy of this work tree (``/tmp/uvdp_hand_mutate``, never the tree itself: an edited source
would also invalidate numba's on-disk cache), with ``NUMBA_DISABLE_JIT=1`` and ``hand_plugin``
(``uvdp_mj.controllers`` from the copy, then the ``nojit_plugin``: the kernels run as Python, every
simulation on the Python engine; see notes.md). The tests are first run unmutated: a test that
fails there (the compiled loop's callers, with the JIT off) would 'catch' every mutant, so it is
deselected (and listed). A mutant is *caught* when a test
fails, *survived* when all pass. The results are printed as a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
SCRATCH = Path(os.environ.get("UVDP_HAND_SCRATCH", "/tmp/uvdp_hand_mutate"))
SKIP = {".venv", ".git", "runs", ".pytest_warm", "__pycache__", ".pytest_cache", "site"}
FAILED_RE = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.M)


def copy_tree() -> Path:
    if SCRATCH.exists():
        shutil.rmtree(SCRATCH)
    shutil.copytree(ROOT, SCRATCH, ignore=lambda d, names: [n for n in names if n in SKIP])
    return SCRATCH


def run_one(root: Path, m: dict, timeout: float, deselect=(), first=True) -> dict:
    path = root / m["file"]
    text = path.read_text()
    n = text.count(m["old"])
    nth = m.get("nth")
    if (nth is None and n != 1) or (nth is not None and n <= nth):
        return {"id": m["id"], "outcome": "not-applied", "detail": f"'old' occurs {n}×"}
    i = -1
    for _ in range((nth or 0) + 1):
        i = text.index(m["old"], i + 1)
    path.write_text(text[:i] + m["new"] + text[i + len(m["old"]) :])
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONDONTWRITEBYTECODE="1",
               OPENBLAS_NUM_THREADS="1", UVDP_HAND_ROOT=str(root), PYTHONPATH=os.pathsep.join([str(root), str(HERE)]))  # fmt: skip
    cmd = [sys.executable, "-m", "pytest", *(["-x"] if first else []), "-q", "-p", "no:cacheprovider", "-p",
           "hand_plugin", "-m", "not slow", *m["tests"]]  # fmt: skip
    for d in deselect:
        cmd += ["--deselect", d]
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=timeout)
        out = p.stdout + p.stderr
        if p.returncode == 0:
            outcome, detail = "survived", ""
        elif p.returncode == 1:
            k = FAILED_RE.findall(out)
            outcome, detail = "caught", (k[0] if first else " ".join(k)) if k else "?"
        else:
            outcome, detail = "error", out.strip().splitlines()[-1][:120] if out.strip() else "?"
    except subprocess.TimeoutExpired:
        outcome, detail = "caught", f"timeout {timeout:g} s"
    finally:
        path.write_text(text)
    return {"id": m["id"], "outcome": outcome, "detail": detail, "s": time.monotonic() - t0}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("spec")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--timeout", type=float, default=600.0)
    a = ap.parse_args()
    mutants = tomllib.loads(Path(a.spec).read_text())["mutant"]
    if a.only:
        mutants = [m for m in mutants if m["id"] in a.only]
    root = copy_tree()
    rows = []
    # one baseline per test selection (``tests`` may carry pytest options: "-k", "not energy")
    groups: dict[tuple, list[dict]] = {}
    for m in mutants:
        groups.setdefault(tuple(m["tests"]), []).append(m)
    for tests, group in groups.items():
        nop = {"id": "baseline", "file": "README.md", "old": "", "new": "", "nth": 0,
               "tests": list(tests)}  # fmt: skip
        base = run_one(root, nop, a.timeout, first=False)
        # the tests that cannot run with the JIT off (the compiled loop's callers) are left out
        deselect = base["detail"].split() if base["outcome"] == "caught" else []
        if base["outcome"] not in ("caught", "survived") or not all("::" in d for d in deselect):
            print(f"the unmutated tests do not run: {tests}: {base}", file=sys.stderr)
            return 1
        print(f"baseline of {' '.join(tests)} ({base['s']:.0f} s): {len(deselect)} fail unmutated,"
              f" left out: {' '.join(deselect) or 'none'}", flush=True)  # fmt: skip
        for m in group:
            r = run_one(root, m, a.timeout, deselect)
            rows.append((m, r))
            print(f"{r['id']}: {r['outcome']} {r.get('detail', '')} ({r.get('s', 0):.0f} s)",
                  flush=True)  # fmt: skip
    print("\n| id | file | mutation | outcome | caught by |\n|---|---|---|---|---|")
    for m, r in rows:
        mut = f"`{m['old'].strip()}` → `{m['new'].strip()}`".replace("|", "\\|")
        print(f"| {m['id']} | `{m['file']}` | {mut} | {r['outcome']} | {r.get('detail', '')} |")
    caught = sum(r["outcome"] == "caught" for _, r in rows)
    print(f"\ncaught {caught} of {len(rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
