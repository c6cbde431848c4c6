"""Mutation testing of the model core with cosmic-ray (issue 15, item 4): ``make mutate``.

    python tools/mutate/run.py [--modules reference,metrics] [--phase after|before]
                               [--survivors-of PHASE] [--in-place] [--report-only]

Each module of tools/mutate/config.toml is mutated with cosmic-ray's operators (the subset the
config keeps), one mutant at a time, and its pytest selection is run on every mutant in a fresh
process (NUMBA_DISABLE_JIT=1, the nojit_plugin). Results go to tools/mutate/results/<module>.<phase>.json
and the report to docs/MUTATION.md (equivalent mutants: tools/mutate/equivalent.toml).

Phases: ``before`` runs the selection without the tests/test_mutation_*.py files (the suite as it was
before the mutation work), ``after`` with them. ``--survivors-of before`` runs only the mutants
that survived the ``before`` phase and takes the others as killed (adding tests cannot revive a
killed mutant), which is how the recorded ``after`` numbers were produced quickly.

By default the mutants are made in a scratch clone of the committed HEAD (so nothing in your
work tree is ever edited); ``--in-place`` mutates the current tree (only in a throw-away clone!).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from datetime import UTC, datetime
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
RESULTS = HERE / "results"
REPORT = ROOT / "docs" / "MUTATION.md"


def load_config() -> dict:
    return tomllib.loads((HERE / "config.toml").read_text())


def kept_operator(name: str, ops: dict) -> bool:
    if name in ops.get("exclude", []):
        return False
    m = re.fullmatch(r"core/ReplaceBinaryOperator_(\w+)", name)
    if m:
        return m.group(1) in ops["binary"]
    m = re.fullmatch(r"core/ReplaceComparisonOperator_(\w+)", name)
    if m:
        return m.group(1) in ops["comparison"]
    return True


def enumerate_mutants(path: Path, ops: dict) -> list[dict]:
    """Every mutation of the kept operators: cosmic-ray's (operator, occurrence) plus a stable id
    (operator, the stripped source line, column, index among the mutants at that spot)."""
    import cosmic_ray.plugins
    from cosmic_ray.ast import ast_nodes, get_ast_from_path

    lines = path.read_text().splitlines()
    module_ast = get_ast_from_path(path)
    out = []
    for name in cosmic_ray.plugins.operator_names():
        if not kept_operator(name, ops):
            continue
        cls = cosmic_ray.plugins.get_operator(name)
        if cls.arguments():  # parameterised operators run only when configured (cosmic-ray's rule)
            continue
        op = cls()
        seen: dict[tuple, int] = {}
        same: dict[str, int] = {}
        occ = 0
        for node in ast_nodes(module_ast):
            for start, end in op.mutation_positions(node):
                key = (start, end)
                k = seen.get(key, 0)
                seen[key] = k + 1
                text = lines[start[0] - 1].strip()
                ident = f"{name}|{text}|{start[1]}|{k}"
                dup = same.get(ident, 0)  # identical lines elsewhere in the file
                same[ident] = dup + 1
                ident += f"|{dup}"
                out.append(
                    {
                        "id": hashlib.sha1(ident.encode()).hexdigest()[:12],
                        "operator": name,
                        "occurrence": occ,
                        "line": start[0],
                        "col": start[1],
                        "k": k,
                        "dup": dup,
                        "source": text,
                    }
                )
                occ += 1
    return out


def sampled(mutants: list[dict], fraction: float) -> list[dict]:
    if fraction >= 1.0:
        return mutants
    keep = int(fraction * 10_000)
    return [m for m in mutants if int(m["id"], 16) % 10_000 < keep]


def pytest_command(tests: list[str]) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
            "-p", "nojit_plugin", "-m", "not slow", *tests]  # fmt: skip


def test_env(root: Path) -> dict:
    env = dict(os.environ)
    env["NUMBA_DISABLE_JIT"] = "1"
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["OPENBLAS_NUM_THREADS"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(root), str(HERE)])
    return env


FAILED_RE = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.M)


def killer(output: str) -> str | None:
    m = FAILED_RE.search(output or "")
    return m.group(1) if m else None


def mutated_line(diff: str) -> str | None:
    for ln in (diff or "").splitlines():
        if ln.startswith("+") and not ln.startswith("+++"):
            return ln[1:].strip()
    return None


def git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                          check=True).stdout.strip()  # fmt: skip


def run_module(name: str, spec: dict, cfg: dict, root: Path, phase: str, prev: dict | None) -> dict:
    from importlib.metadata import version

    from cosmic_ray.mutating import mutate_and_test
    from cosmic_ray.work_item import MutationSpec, TestOutcome, WorkerOutcome

    carried = {m["id"]: m for m in prev["mutants"]} if prev else {}
    only = {i for i, m in carried.items() if m["outcome"] == "survived"} if prev else None
    path = root / spec["path"]
    tests = list(spec["tests"])
    if phase == "before":
        tests = [t for t in tests if not Path(t.split("::")[0]).name.startswith("test_mutation_")]
    cmd = pytest_command(tests)
    env = test_env(root)
    for pyc in (path.parent / "__pycache__").glob(f"{path.stem}.*.pyc"):
        pyc.unlink()
    t0 = time.perf_counter()
    base = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True)
    t_base = time.perf_counter() - t0
    if base.returncode != 0:
        sys.exit(f"{name}: the unmutated test selection fails:\n{base.stdout[-3000:]}")
    timeout = max(cfg["run"]["min_timeout"], cfg["run"]["timeout_factor"] * t_base)
    mutants = sampled(enumerate_mutants(path, cfg["operators"]), spec.get("sample", 1.0))
    print(f"{name}: {len(mutants)} mutants, baseline {t_base:.1f} s, timeout {timeout:.0f} s",
          flush=True)  # fmt: skip
    old_env = dict(os.environ)
    os.environ.clear()
    os.environ.update(env)
    # cosmic-ray runs the command through shlex.split
    import shlex

    command = shlex.join(cmd)
    results = []
    t_start = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(root)
    try:
        for i, m in enumerate(mutants):
            if only is not None and m["id"] not in only and m["id"] in carried:
                old = carried.get(m["id"], {"outcome": "killed", "killed_by": None})
                results.append({**m, "outcome": old["outcome"], "killed_by": old["killed_by"],
                                "mutant": old.get("mutant"), "carried": True})  # fmt: skip
                continue
            t1 = time.perf_counter()
            r = mutate_and_test(
                [
                    MutationSpec(
                        module_path=str(path),
                        operator_name=m["operator"],
                        occurrence=m["occurrence"],
                        start_pos=(m["line"], m["col"]),
                        end_pos=(m["line"], m["col"] + 1),
                    )
                ],  # fmt: skip
                command,
                timeout,
            )
            dt = time.perf_counter() - t1
            if r.worker_outcome == WorkerOutcome.NO_TEST:
                outcome = "no-test"
            elif r.worker_outcome != WorkerOutcome.NORMAL:
                outcome = "incompetent"
            elif r.test_outcome == TestOutcome.SURVIVED:
                outcome = "survived"
            elif r.output == "timeout":
                outcome = "timeout"
            elif r.test_outcome == TestOutcome.INCOMPETENT:
                outcome = "incompetent"
            else:
                outcome = "killed"
            results.append({**m, "outcome": outcome, "killed_by": killer(r.output)
                            if outcome == "killed" else None, "mutant": mutated_line(r.diff),
                            "seconds": round(dt, 2)})  # fmt: skip
            if (i + 1) % 10 == 0:  # a partial record, in case the run is stopped
                part = RESULTS / f"{name}.{phase}.partial.json"
                part.write_text(json.dumps({"mutants": results}) + "\n")
            if (i + 1) % 25 == 0 or i + 1 == len(mutants):
                done = sum(1 for x in results if not x.get("carried"))
                print(f"  {name}: {i + 1}/{len(mutants)} ({done} run) "
                      f"{time.perf_counter() - t_start:.0f} s", flush=True)  # fmt: skip
    finally:
        os.chdir(cwd)
        os.environ.clear()
        os.environ.update(old_env)
    (RESULTS / f"{name}.{phase}.partial.json").unlink(missing_ok=True)
    return {
        "module": spec["path"],
        "phase": phase,
        "tool": f"cosmic-ray {version('cosmic-ray')}",
        "commit": git(root, "rev-parse", "--short", "HEAD"),
        "module_commit": git(root, "log", "-1", "--format=%h", "--", spec["path"]),
        "module_sha1": hashlib.sha1(path.read_bytes()).hexdigest()[:12],
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "tests": tests,
        "sample": spec.get("sample", 1.0),
        "baseline_seconds": round(t_base, 1),
        "timeout_seconds": round(timeout, 1),
        "wall_seconds": round(time.perf_counter() - t_start, 1),
        "survivors_only": prev is not None,
        "mutants": results,
    }


# -- report -------------------------------------------------------------------------------------
def load_equivalents() -> list[dict]:
    p = HERE / "equivalent.toml"
    return tomllib.loads(p.read_text()).get("equivalent", []) if p.exists() else []


def classify(res: dict, equiv: list[dict]) -> dict:
    mod = res["module"]
    eq = {(e["operator"], e["source"], e["col"], e.get("k", 0), e.get("nth")): e["reason"]
          for e in equiv if e["module"] in (mod, "*")}  # fmt: skip
    c = {"total": 0, "killed": 0, "timeout": 0, "survived": 0, "equivalent": 0,
         "incompetent": 0, "no-test": 0}  # fmt: skip
    eq_rows, surv_rows = [], []
    for m in res["mutants"]:
        c["total"] += 1
        key = (m["operator"], m["source"], m["col"], m["k"])
        why = eq.get((*key, m.get("dup", 0)), eq.get((*key, None)))
        if m["outcome"] == "survived" and why:
            c["equivalent"] += 1
            eq_rows.append((m, why))
        else:
            c[m["outcome"]] += 1
            if m["outcome"] == "survived":
                surv_rows.append(m)
    detected = c["killed"] + c["timeout"]
    denom = detected + c["survived"]
    c["score"] = 100.0 * detected / denom if denom else 100.0
    return {"counts": c, "equivalent": eq_rows, "survived": surv_rows}


def _md(s: str) -> str:
    return (s or "").replace("|", "\\|")


def write_report(cfg: dict) -> None:
    equiv = load_equivalents()
    out = [
        "# Mutation testing of the model core",
        "",
        "Generated by `tools/mutate/run.py` (`make mutate`; not part of `make test`/CI). Issue 15, item 4.",
        "Do not edit by hand: rerun `python tools/mutate/run.py --report-only` after changing",
        "`tools/mutate/equivalent.toml`, or `make mutate` after changing a module or its tests.",
        "",
        "## How it is measured",
        "",
        "- **Tool**: cosmic-ray (version per module below): its operators and its mutate-and-test worker, one mutant",
        "  at a time, the mutated file written on disk and restored, in a scratch clone of the committed HEAD.",
        "- **Test command per mutant**: `pytest -x -q -p no:cacheprovider -p nojit_plugin -m 'not slow' <selection>`",
        "  with `NUMBA_DISABLE_JIT=1` (the `@njit` kernels run as Python, so a mutant costs no 25 s",
        "  recompilation; `tools/mutate/nojit_plugin.py` sends every simulation to the Python engine, which",
        "  calls the same stage functions as the compiled loop). The selection per module is in",
        "  `tools/mutate/config.toml`: the unit tests of the module and short simulations that exercise it.",
        "  A mutant whose selection fails (or errors, or exceeds the timeout) is killed.",
        "- **Operators**: cosmic-ray's, restricted (reason in `config.toml`) to one arithmetic counterpart per",
        "  binary operator (+ → −, − → +, × → ÷, ÷ → ×, ** → ×, // → /, % → //, + → ×, − → ×, × → +, ÷ → −,",
        "  bitwise ↔ bitwise) and, for comparisons, the boundary shift and the negation (< → ≤ and ≥, …,",
        "  == ↔ !=, is ↔ is not); `RemoveDecorator` is left out (removing `@njit` is a no-op without the",
        "  JIT). All other operators (numbers ±1, unary, `not`, and/or, True/False, break/continue,",
        "  exceptions, zero-iteration loops) are used in full.",
        "- **before** = the selection without `tests/test_mutation_*.py`; **after** = with them. An after",
        "  pass either runs every mutant or (`--survivors-of`) only the survivors of the previous pass and",
        "  the mutants it has no result for (new code, a larger sample), carrying the rest: killed mutants",
        "  stay killed when tests are only added and the mutated line is unchanged. Each module's section",
        "  gives the commit of each pass; a before pass may be older than its after pass (notes).",
        "- **score** = (killed + timeout) / (killed + timeout + survived), equivalent mutants excluded;",
        "  incompetent (the mutated file does not import/compile) and no-test mutants are counted apart.",
        "",
        "## Summary",
        "",
        "| module | tool | commit (module) | mutants | killed | timeout | survived | equivalent | incompetent | score before | score after | run time |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    details = []
    for name, spec in cfg["modules"].items():
        fa = RESULTS / f"{name}.after.json"
        fb = RESULTS / f"{name}.before.json"
        if not fa.exists() and not fb.exists():
            out.append(f"| `{spec['path']}` | — | — | not measured yet | | | | | | | | |")
            continue
        ra = json.loads(fa.read_text()) if fa.exists() else None
        rb = json.loads(fb.read_text()) if fb.exists() else None
        r = ra or rb
        ca = classify(r, equiv)
        cb = classify(rb, equiv) if rb else None
        c = ca["counts"]
        before = f"{cb['counts']['score']:.1f} %" if cb else "—"
        after = f"{c['score']:.1f} %" if ra else "—"
        # run time: every pass that made these numbers (a survivors-only pass carries the rest)
        secs = sum(x["wall_seconds"] for x in (rb, ra) if x)
        sample = "" if r["sample"] >= 1.0 else f" (sample {r['sample']:.0%})"
        out.append(
            f"| `{spec['path']}` | {r['tool']} | {r['commit']} ({r['module_commit']}) | "
            f"{c['total']}{sample} | {c['killed']} | {c['timeout']} | {c['survived']} | "
            f"{c['equivalent']} | {c['incompetent'] + c['no-test']} | {before} | {after} | "
            f"{secs / 60:.0f} min |"
        )
        d = [f"## `{spec['path']}`", ""]
        d.append(f"Measured at commit {r['commit']} (module last changed in {r['module_commit']}, "
                 f"sha1 {r['module_sha1']}), {r['date']}, {r['tool']}. Baseline selection "
                 f"{r['baseline_seconds']} s, per-mutant timeout {r['timeout_seconds']} s.")  # fmt: skip
        d.append("")
        d.append("Selection: " + ", ".join(f"`{t}`" for t in r["tests"]) + ".")
        d.append("")
        if cb:
            k = cb["counts"]
            d.append(f"- before (commit {rb['commit']}, module {rb['module_commit']}): {k['total']} "
                     f"mutants, {k['killed']} killed, {k['timeout']} timeout, "
                     f"{k['survived']} survived, {k['equivalent']} equivalent, "
                     f"{k['incompetent'] + k['no-test']} incompetent → **{k['score']:.1f} %**")  # fmt: skip
        if ra:
            how = "survivors of the previous pass and new mutants run, the rest carried"
            how = how if ra.get("survivors_only") else "every mutant run"
            d.append(f"- after (commit {ra['commit']}, {how}): {c['total']} "
                     f"mutants, {c['killed']} killed, {c['timeout']} timeout, "
                     f"{c['survived']} survived, {c['equivalent']} equivalent, "
                     f"{c['incompetent'] + c['no-test']} incompetent → **{c['score']:.1f} %**")  # fmt: skip
        d.append("")
        if ra and rb:
            before_surv = {m["id"] for m in rb["mutants"] if m["outcome"] == "survived"}
            by: dict[str, list] = {}
            for m in ra["mutants"]:
                if m["id"] in before_surv and m["outcome"] in ("killed", "timeout"):
                    by.setdefault(m["killed_by"] or "(timeout)", []).append(m)
            if by:
                d += ["New tests and the before-survivors they kill (first failing test under -x):", "",
                      "| test | mutants killed | examples (line: mutant) |", "|---|---|---|"]  # fmt: skip
                for t, ms in sorted(by.items(), key=lambda kv: -len(kv[1])):
                    ex = "; ".join(f"{m['line']}: `{_md(m['mutant'])}`" for m in ms[:3])
                    d.append(f"| `{t}` | {len(ms)} | {ex} |")
                d.append("")
        if ca["equivalent"]:
            d += ["Equivalent mutants:", "", "| line | operator | mutant | why it is equivalent |",
                  "|---|---|---|---|"]  # fmt: skip
            for m, why in ca["equivalent"]:
                d.append(f"| {m['line']} | {m['operator'].removeprefix('core/')} | "
                         f"`{_md(m['mutant'])}` | {_md(why)} |")  # fmt: skip
            d.append("")
        if ca["survived"]:
            d += ["Still surviving (not equivalent; not killed yet):", "",
                  "| line | operator | mutant |", "|---|---|---|"]  # fmt: skip
            for m in ca["survived"]:
                d.append(
                    f"| {m['line']} | {m['operator'].removeprefix('core/')} | `{_md(m['mutant'])}` |"
                )
            d.append("")
        details += d
    notes = HERE / "notes.md"  # findings and caveats written by whoever triaged the survivors
    extra = ["", notes.read_text().rstrip(), ""] if notes.exists() else [""]
    REPORT.parent.mkdir(exist_ok=True)
    REPORT.write_text("\n".join(out + extra + details).rstrip() + "\n")
    print(f"wrote {REPORT}")


def scratch_clone() -> Path:
    dest = Path(tempfile.mkdtemp(prefix="uvdp-mutate-"))
    subprocess.run(["git", "clone", "-q", str(ROOT), str(dest / "src")], check=True)
    return dest / "src"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modules", help="comma-separated module keys of config.toml (default: all)")
    ap.add_argument("--phase", choices=("after", "before"), default="after")
    ap.add_argument("--survivors-of", choices=("before", "after"),
                    help="run only that phase's survivors, carry the rest")  # fmt: skip
    ap.add_argument("--in-place", action="store_true", help="mutate this tree (a throw-away clone)")
    ap.add_argument("--report-only", action="store_true")
    a = ap.parse_args(argv)
    cfg = load_config()
    if not a.report_only:
        names = a.modules.split(",") if a.modules else list(cfg["modules"])
        root = ROOT if a.in_place else scratch_clone()
        RESULTS.mkdir(exist_ok=True)
        try:
            for name in names:
                prev = None
                if a.survivors_of:
                    prev = json.loads((RESULTS / f"{name}.{a.survivors_of}.json").read_text())
                res = run_module(name, cfg["modules"][name], cfg, root, a.phase, prev)
                (RESULTS / f"{name}.{a.phase}.json").write_text(json.dumps(res, indent=1) + "\n")
                write_report(cfg)
        finally:
            if not a.in_place:
                shutil.rmtree(root.parent, ignore_errors=True)
    write_report(cfg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
