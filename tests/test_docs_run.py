"""The tutorials' commands work after ``pip install 'uvdp-mj[plots]'``, from an empty directory.

Convention (docs/explanation/outputs.md has none of this; it is the pages' own): a fenced ``sh``
or ``python`` block preceded by ``<!-- runnable -->`` is run by this test; ``<!-- runnable: ARGS
-->`` appends ARGS to every ``uvdp run`` / ``uvdp compare`` line of the block (short durations:
``--set scenario.duration=1 --set expect={}``: a shortened run is not held to the limits written
for the whole one), so the page shows the command a user types and the test stays short.
``<!-- runnable (slow): ARGS -->`` marks a block that compiles or runs for minutes (the harbour
compare: a navigation + tether loop, six rows): it runs in its own test, marked ``slow``. A page's runnable blocks run in order in one fresh temporary directory (a page is one
session: ``uvdp init`` then ``cp`` then ``uvdp run``), with the installed package's ``uvdp`` and
``python`` (the environment of this interpreter) first on PATH; ``pip install`` lines are skipped
(the package is installed). Every ``sh`` block of a page in PAGES is either runnable or marked
``<!-- not runnable: why -->`` (e.g. it needs a checkout or a cluster): a new command cannot
escape the test silently.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: the pages whose commands a new user runs after pip install (tutorials and the vehicle pages)
PAGES = sorted(
    [
        DOCS / "getting-started.md",
        DOCS / "BLUEROV2.md",
        DOCS / "BLUEROV2_STANDARD.md",
        *(DOCS / "tutorials").glob("*.md"),
    ]  # fmt: skip
)
MARK = re.compile(r"<!--\s*(runnable \(slow\)|runnable|not runnable)\s*(?::\s*(.*?))?\s*-->")
FENCE = re.compile(r"^```(\w*)\s*$")


def blocks(text: str) -> list[dict]:
    """The fenced blocks of a page: {lang, code, mark ("runnable", "not runnable" or None),
    args (the marker's text), line (1-based line of the opening fence)}."""
    out, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m or not m.group(1):
            i += 1
            continue
        start, lang, body = i, m.group(1), []
        i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        prev = next((ln for ln in reversed(lines[:start]) if ln.strip()), "")
        mk = MARK.search(prev)
        out.append({"lang": lang, "code": "\n".join(body), "line": start + 1,
                    "mark": mk.group(1) if mk else None,
                    "args": (mk.group(2) or "") if mk else ""})  # fmt: skip
        i += 1
    return out


def shell_script(code: str, args: str) -> str:
    """A runnable sh block as a bash script: continuation lines joined, ``pip install`` lines
    dropped, ``args`` appended to each ``uvdp run`` / ``uvdp compare`` (before any comment)."""
    joined = re.sub(r"\s*\\\n\s*", " ", code)
    out = []
    for line in joined.splitlines():
        cmd, hash_, comment = line.partition("  #")
        if re.match(r"\s*pip install\b", cmd):
            continue
        if args and re.match(r"\s*uvdp (run|compare)\b", cmd):
            cmd = f"{cmd.rstrip()} {args}"
        out.append(cmd)
    return "\n".join(out) + "\n"


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)  # the installed package, not this checkout's folders
    return env


def test_blocks_reads_marks_and_arguments():
    page = (
        "text\n\n<!-- runnable: --set scenario.duration=1 -->\n```sh\nuvdp run x  # c\n"
        "pip install y\nuvdp init \\\n    d\n```\n\n```sh\nmake run\n```\n"
        "<!-- not runnable: a checkout -->\n```sh\nmake test\n```\n"
    )
    b = blocks(page)
    assert [(x["lang"], x["mark"]) for x in b] == [
        ("sh", "runnable"),
        ("sh", None),
        ("sh", "not runnable"),
    ]
    assert b[0]["args"] == "--set scenario.duration=1" and b[0]["line"] == 4
    assert shell_script(b[0]["code"], b[0]["args"]) == (
        "uvdp run x --set scenario.duration=1\nuvdp init d\n"
    )


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_shell_block_is_runnable_or_says_why_not(page):
    unmarked = [b["line"] for b in blocks(page.read_text(encoding="utf-8"))
                if b["lang"] == "sh" and b["mark"] is None]  # fmt: skip
    assert not unmarked, (
        f"{page.relative_to(ROOT)}: sh blocks at lines {unmarked} are neither <!-- runnable --> "
        "nor <!-- not runnable: why -->"
    )


def _pages_with(mark: str) -> list[Path]:
    return [p for p in PAGES if any(b["mark"] == mark for b in blocks(p.read_text("utf-8")))]


def _run_blocks(page: Path, tmp_path: Path, marks: tuple[str, ...]) -> None:
    """Each block of the page with one of ``marks``, in order, in one empty directory (a later
    block may use what an earlier one wrote); a failing command names the page, the block's
    line and the command's output."""
    for b in blocks(page.read_text(encoding="utf-8")):
        if b["mark"] not in marks:
            continue
        if b["lang"] == "sh":
            cmd = ["bash", "-e", "-o", "pipefail", "-c", shell_script(b["code"], b["args"])]
        elif b["lang"] == "python":
            cmd = [sys.executable, "-c", b["code"]]
        else:
            pytest.fail(f"{page.name}:{b['line']}: a runnable block must be sh or python")
        proc = subprocess.run(cmd, cwd=tmp_path, env=_env(), capture_output=True, text=True,
                              timeout=1800)  # fmt: skip
        assert proc.returncode == 0, (
            f"{page.relative_to(ROOT)}:{b['line']}: exit {proc.returncode}\n{b['code']}\n"
            f"--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}"
        )
        assert "Traceback" not in proc.stderr, proc.stderr[-3000:]


@pytest.mark.parametrize("page", _pages_with("runnable"), ids=lambda p: p.name)
def test_runnable_blocks_run_from_an_empty_directory(page, tmp_path):
    _run_blocks(page, tmp_path, ("runnable",))


@pytest.mark.slow
@pytest.mark.parametrize("page", _pages_with("runnable (slow)"), ids=lambda p: p.name)
def test_slow_runnable_blocks_run_from_an_empty_directory(page, tmp_path):
    """The long blocks, after the page's other runnable blocks (the same session)."""
    _run_blocks(page, tmp_path, ("runnable", "runnable (slow)"))
