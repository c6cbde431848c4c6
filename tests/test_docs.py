"""The documentation site: generated reference pages that cannot drift, the include hook, and (slow)
``mkdocs build --strict`` with every internal link of the built site checked, plus a headless
browser's screenshot of the front page when Chromium is installed."""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


gen = _load(ROOT / "tools" / "gen_reference.py", "uvdp_gen_reference")
check_site = _load(ROOT / "tools" / "check_site.py", "uvdp_check_site")
hooks = _load(DOCS / "_hooks.py", "uvdp_mkdocs_hooks")


# -- generated reference pages -----------------------------------------------------------------
@pytest.mark.parametrize("page", sorted(gen.PAGES, key=str), ids=lambda p: p.name)
def test_generated_page_is_current(page):
    """A parser option or a time-series key changed without `make docs`: this fails."""
    assert page.exists(), f"{page.relative_to(ROOT)} missing: run `make docs`"
    assert page.read_text(encoding="utf-8") == gen.PAGES[page](), (
        f"{page.relative_to(ROOT)} is stale: run `make docs` (tools/gen_reference.py) and commit it"
    )


def test_cli_page_has_every_subcommand_and_option():
    from uvdp_mj.interfaces.cli import build_parser

    text = gen.cli_reference()
    for name, _, sub in gen._subparsers(build_parser()):
        assert f"## `uvdp {name}`" in text
        for a in sub._actions:
            if a.help != argparse.SUPPRESS:
                for opt in a.option_strings:
                    if opt not in ("-h", "--help"):
                        assert f"`{opt}" in text, (name, opt)


def test_cli_page_follows_the_parser(monkeypatch):
    """The check above is not vacuous: a new option changes the generated page."""
    import uvdp_mj.interfaces.cli as cli

    before = gen.cli_reference()
    real = cli.build_parser

    def patched():
        p = real()
        sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
        sub.choices["run"].add_argument("--brand-new", help="a new option")
        return p

    monkeypatch.setattr(cli, "build_parser", patched)
    after = gen.cli_reference()
    assert after != before and "`--brand-new BRAND_NEW`" in after


def test_timeseries_page_has_every_key_with_its_unit(monkeypatch):
    from uvdp_mj.simulation import result

    text = gen.timeseries_reference()
    for key, (unit, _) in result.ARRAYS.items():
        row = next(line for line in text.splitlines() if line.startswith(f"| `{key}` |"))
        assert gen._md(unit) in row
    from uvdp_mj.simulation import state  # the page's source: a new RECORD line is a new row

    new = state.Column("new_key", "V6", 0, 2, "kg", "a new key")
    monkeypatch.setattr(state, "RECORD", (*state.RECORD, new))
    assert "| `new_key` | (N, 2) | kg |" in gen.timeseries_reference()


def test_markdown_escaping_keeps_code_spans():
    assert gen._md("runs/<name> a*b `x_y*` c_d") == r"runs/&lt;name&gt; a\*b `x_y*` c\_d"


# -- the include hook --------------------------------------------------------------------------
def _page(src_uri: str):
    return SimpleNamespace(file=SimpleNamespace(src_uri=src_uri))


def test_include_rebases_links_and_maps_included_files(tmp_path, monkeypatch):
    (tmp_path / "docs" / "reference").mkdir(parents=True)
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "README.md").write_text(
        "# Models\n[own](#models) [b](../docs/OCEAN.md)\n"
    )
    monkeypatch.setattr(hooks, "ROOT", tmp_path)
    md = hooks.on_page_markdown(
        "<!-- include: ../../models/README.md -->\n", _page("reference/models.md"), None, None
    )
    assert "[own](#models)" in md and "[b](../OCEAN.md)" in md
    # a page linking the repository file gets the page that shows it
    md = hooks.on_page_markdown("[m](../models/README.md#x)", _page("BLUEROV2.md"), None, None)
    assert md == "[m](reference/models.md#x)"


def test_include_of_a_missing_file_leaves_a_note(tmp_path, monkeypatch):
    monkeypatch.setattr(hooks, "ROOT", tmp_path)
    md = hooks.on_page_markdown(
        "# Scenario keys\n<!-- include: ../SCENARIO.md -->\n",
        _page("reference/scenario.md"),
        None,
        None,
    )
    assert "Not generated yet" in md and "docs/SCENARIO.md" in md


def test_scenario_reference_is_included():
    """docs/reference/scenario.md shows docs/SCENARIO.md (generated from the schema elsewhere)."""
    src = DOCS / "SCENARIO.md"
    if not src.exists():
        pytest.skip("docs/SCENARIO.md not generated yet")
    page = (DOCS / "reference" / "scenario.md").read_text(encoding="utf-8")
    md = hooks.on_page_markdown(page, _page("reference/scenario.md"), None, None)
    assert "Not generated yet" not in md
    sections = [ln for ln in src.read_text(encoding="utf-8").splitlines() if ln.startswith("## ")]
    assert sections and all(s in md for s in sections)
    assert md.count("\n# ") + md.startswith("# ") == 1  # one title: the page's


def test_link_walker_finds_missing_files_and_anchors(tmp_path):
    (tmp_path / "index.html").write_text(
        '<a href="a.html#here">ok</a><a href="a.html#gone">x</a><a href="nope.html">y</a>'
        '<img src="/img.png"><a href="https://example.org/x">ext</a><h2 id="top"></h2>'
        '<a href="#top">t</a>'
    )
    (tmp_path / "a.html").write_text('<h1 id="here">A</h1>')
    problems = check_site.internal_link_problems(tmp_path)
    assert sorted(problems) == [
        "index.html: /img.png: no such file",
        "index.html: a.html#gone: no anchor #gone",
        "index.html: nope.html: no such file",
    ]


# -- the built site (slow: ≈ 15 s to build, ≈ 10 s for linkchecker) ------------------------------
@pytest.fixture(scope="module")
def site():
    mkdocs = Path(sys.executable).with_name("mkdocs")
    if not mkdocs.exists():
        pytest.skip("mkdocs not installed (the docs extra)")
    out = Path(tempfile.mkdtemp(prefix="uvdp-docs-"))
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    proc = subprocess.run(
        [str(mkdocs), "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    yield out
    shutil.rmtree(out, ignore_errors=True)


@pytest.mark.slow
def test_site_builds_strictly_with_every_page(site):
    for page in ("index", "getting-started", "reference/cli", "reference/timeseries"):
        assert (site / f"{page}.html").exists(), page
    api = (site / "reference" / "api" / "index.html").read_text(encoding="utf-8")
    assert "load_timeseries" in api  # mkdocstrings rendered the docstrings
    models = (site / "reference" / "models.html").read_text(encoding="utf-8")
    assert "Bring your own vehicle" in models  # models/README.md included


@pytest.mark.slow
def test_every_internal_link_of_the_site_resolves(site):
    problems = check_site.check(site)
    assert not problems, "\n".join(problems)


@pytest.mark.slow
def test_front_page_in_a_headless_browser(site, tmp_path):
    """Chromium (Debian's package) renders the built front page with the theme's stylesheet."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("no chromium (apt-get install chromium)")
    shot = tmp_path / "index.png"
    subprocess.run(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
         "--window-size=1280,1000", f"--screenshot={shot}", (site / "index.html").as_uri()],
        capture_output=True, timeout=120, check=False,
    )  # fmt: skip
    assert shot.exists() and shot.stat().st_size > 10_000
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[:2] == (1000, 1280)
    r, g, b = img[10, 640, :3]  # the header bar: Material's indigo, so the stylesheet loaded
    assert b > 0.55 and r < 0.4 and g < 0.45, (r, g, b)
    assert img[:, :, :3].std() > 0.1  # not a blank page


def test_included_text_keeps_angle_bracket_words():
    text = "runs/<name> `a <b>` <br> <sup>2</sup>\n```\n<x>\n```\n"
    assert (
        hooks._escape_text_tags(text) == "runs/&lt;name> `a <b>` <br> <sup>2</sup>\n```\n<x>\n```\n"
    )
