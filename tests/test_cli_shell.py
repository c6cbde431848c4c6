"""The command line as a shell (issue 28 item 4): ``build_parser`` is the registry of commands
(``uvdp_mj.interfaces.commands.COMMANDS``, one ``register(subparsers)`` each), every registered
command is in ``uvdp --help`` and in the generated CLI reference page, and the sweep's library
function (``uvdp_mj.studies.sweep.run_campaign``) runs a campaign without argparse."""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import BASE_TOML, REPO, Analytic, make_result

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import cli
from uvdp_mj.interfaces.commands import COMMANDS
from uvdp_mj.studies import sweep as campaigns


def _subcommands(parser) -> dict:
    import argparse

    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sub.choices


# -- the registry of commands --------------------------------------------------------------------
def test_every_registered_command_is_in_the_help_and_the_reference_page(capsys):
    names = [c.NAME for c in COMMANDS]
    assert len(set(names)) == len(names) and {"run", "sweep", "suite", "tune"} <= set(names)
    # the parser is the registry, in its order, and each command dispatches to its module's cmd
    subs = _subcommands(cli.build_parser())
    assert list(subs) == names
    for c in COMMANDS:
        assert subs[c.NAME].get_default("func") is c.cmd, c.NAME
    with pytest.raises(SystemExit) as exc:
        cli.main(["--help"])
    assert exc.value.code == 0
    listed = re.search(r"\{([a-z,]+)\}", capsys.readouterr().out).group(1).split(",")
    assert listed == names
    page = (REPO / "docs" / "reference" / "cli.md").read_text(encoding="utf-8")
    for n in names:
        assert f"## `uvdp {n}` {{#uvdp-{n}}}" in page, n
        assert f"| [`uvdp {n}`](#uvdp-{n}) |" in page, n


def test_a_new_command_is_one_registry_entry(monkeypatch, capsys):
    """A module with NAME, register and cmd added to the registry is a command of ``uvdp``: its
    parser, its dispatch and its exit code (no if-chain to extend)."""
    seen = []

    def register(sub):
        p = sub.add_parser("hello", help="say hello")
        p.add_argument("who")
        p.set_defaults(func=cmd)

    def cmd(args):
        seen.append(args.who)
        return 1

    extra = SimpleNamespace(NAME="hello", register=register, cmd=cmd)
    monkeypatch.setattr(cli, "COMMANDS", (*COMMANDS, extra))
    assert cli.main(["hello", "world"]) == 1 and seen == ["world"]
    assert "hello" in _subcommands(cli.build_parser())
    # and an unknown command is still bad usage: exit 2, one line
    monkeypatch.setattr(cli, "COMMANDS", COMMANDS)
    assert cli.main(["hello", "world"]) == 2
    assert capsys.readouterr().err.startswith("uvdp: error: argument command: invalid choice")


# -- the sweep's library function ----------------------------------------------------------------
@pytest.fixture
def fake_physics(monkeypatch):
    """sim.run → an analytic first-order response with τ = the sampled mass_scale (s); sim.build
    does nothing (the up-front build check). Counts the runs; ``stop_at``: raise Ctrl-C there."""
    from uvdp_mj.simulation import sim

    state = {"runs": 0, "stop_at": None}

    def fake_run(scn, progress=None):
        if state["runs"] == state["stop_at"]:
            raise KeyboardInterrupt
        state["runs"] += 1
        tau = scn.vehicle.overrides.mass_scale
        r = make_result(Analytic(duration=scn.scenario.duration, tau=tau))
        r.controller = scn.controller.name
        return r

    monkeypatch.setattr(sim, "run", fake_run)
    monkeypatch.setattr(sim, "build", lambda scn: None)
    return state


def _sweep(tmp_path: Path, samples: int = 5) -> Path:
    (tmp_path / "dummy_model.xml").write_text("<mujoco/>\n")
    text = BASE_TOML.replace('name = "dummy"\n[controller.params]\ngain = 2.0', 'name = "pid"')
    (tmp_path / "scn.toml").write_text(text)
    p = tmp_path / "sw.toml"
    p.write_text(
        f'base = "scn.toml"\nsamples = {samples}\nseed = 4\n[parameters]\n'
        '"vehicle.overrides.mass_scale" = { uniform = [0.5, 4.0] }\n'
    )
    return p


def test_run_campaign_without_argparse(tmp_path, fake_physics):
    sw = _sweep(tmp_path)
    calls, notes = [], []
    c = campaigns.run_campaign(
        sw, sets=["samples=4"], out=tmp_path / "out", progress=lambda *a: calls.append(a),
        log=notes.append,
    )  # fmt: skip
    assert isinstance(c, campaigns.Campaign) and c.out == (tmp_path / "out").resolve()
    assert c.name == "sw" and c.base == (tmp_path / "scn.toml").resolve()
    # the --set of the sweep file applies: 4 samples, each run once, progress up to 4/4
    assert [r["index"] for r in c.rows] == [0, 1, 2, 3] and fake_physics["runs"] == 4
    assert calls[0] == (0, 4, "sw") and calls[-1] == (4, 4, "sw") and not notes
    # the analytic response: the final x error is 5 m · exp(−T/τ) with τ the sampled mass_scale
    dur = 10.0
    for r in c.rows:
        tau = r["vehicle.overrides.mass_scale"]
        assert 0.5 <= tau <= 4.0
        assert abs(r["final_pose_error_x"]) == pytest.approx(5.0 * np.exp(-dur / tau), rel=2e-2)
    # the aggregate against an independent count and percentile of the rows
    agg = c.aggregate
    assert agg["samples"] == 4 and agg["pass_rate"] == sum(r["passed"] for r in c.rows) / 4
    x = np.abs([r["final_pose_error_x"] for r in c.rows])
    assert agg["metrics"]["final_pose_error_x"]["p50"] == pytest.approx(np.median(x))
    assert agg["metrics"]["final_pose_error_x"]["max"] == pytest.approx(x.max())
    assert c.passed == (agg["pass_rate"] == 1.0)
    # what it returns is what it wrote
    on_disk = json.loads((c.out / "aggregate.json").read_text())
    assert on_disk["samples"] == 4 and on_disk["pass_rate"] == agg["pass_rate"]
    assert set(on_disk["files"]) >= {"results.parquet", "aggregate.json", "ecdf.json"}
    assert not campaigns.journal_path(c.out).exists()


def test_run_campaign_resumes_from_its_journal(tmp_path, fake_physics):
    sw = _sweep(tmp_path, samples=5)
    out = tmp_path / "out"
    notes = []
    fake_physics["stop_at"] = 3  # Ctrl-C while the 4th sample runs
    with pytest.raises(KeyboardInterrupt):
        campaigns.run_campaign(sw, out=out, log=notes.append)
    assert not out.exists()  # nothing half-written
    assert "3 of 5 samples saved" in notes[-1] and "uvdp sweep" in notes[-1]
    assert len(campaigns.read_journal(campaigns.journal_path(out))) == 3
    fake_physics["stop_at"] = None
    c = campaigns.run_campaign(sw, out=out, log=notes.append)
    assert fake_physics["runs"] == 5  # 3 before, only the 2 left now
    assert "resuming: 3 of 5 samples already done" in notes[-1]
    ref = campaigns.run_campaign(sw, out=tmp_path / "ref", log=notes.append)
    drop = ("wall_time",)
    strip = lambda rows: [{k: v for k, v in r.items() if k not in drop} for r in rows]  # noqa: E731
    assert strip(c.rows) == strip(ref.rows)


def test_run_campaign_bad_input_writes_nothing(tmp_path, fake_physics):
    sw = _sweep(tmp_path)
    with pytest.raises(UvdpInputError, match="--workers"):
        campaigns.run_campaign(sw, out=tmp_path / "o", workers=0)
    with pytest.raises(UvdpInputError, match="plant.bogus"):
        campaigns.run_campaign(sw, out=tmp_path / "o", sets=['set."plant.bogus"=1'])
    assert fake_physics["runs"] == 0 and not (tmp_path / "o").exists()


# -- a command module is above the kernels -------------------------------------------------------
def test_an_edit_of_a_command_module_leaves_the_jit_folder(tmp_path):
    """interfaces/commands/ is a sub-package of the interfaces layer: editing a command must not
    recompile the loop (the cache folder is keyed on the sources a kernel can reach)."""
    import shutil

    from uvdp_mj.core import _jit_cache

    pkg_src = Path(_jit_cache.__file__).resolve().parents[1]
    pkg = tmp_path / "tree" / "uvdp_mj"
    shutil.copytree(pkg_src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    ctrl = pkg_src.parent / "controllers"
    if not (pkg / "controllers").is_dir():
        shutil.copytree(ctrl, tmp_path / "tree" / "controllers",
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    before = _jit_cache.source_hash(pkg)
    for rel in ("interfaces/commands/sweep.py", "interfaces/commands/common.py"):
        f = pkg / rel
        f.write_text(f.read_text() + "\n# edited\n")
        assert _jit_cache.source_hash(pkg) == before, rel
    f = pkg / "simulation" / "sim.py"  # the check is not vacuous: a loop source counts
    f.write_text(f.read_text() + "\n# edited\n")
    assert _jit_cache.source_hash(pkg) != before
