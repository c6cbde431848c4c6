"""A third-party compiled kernel (FastKernel(kind=KIND_PLUGIN, function=…)): kernel == step(),
the compiled loop == the Python engine, the loop's numba cache untouched, NaN → a divergence."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario
from conftest import REPO

from uvdp_mj.control.controller import get_controller_class
from uvdp_mj.core._jit_cache import CACHE_DIR
from uvdp_mj.interfaces import cli
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import sim
from uvdp_mj.simulation.testing import assert_kernel_matches_step

EXAMPLE = REPO / "examples" / "pd_controller"
SCENARIO = EXAMPLE / "station_keeping.toml"


#: the example, short and without figures: make_scenario(SCENARIO, **QUIET, scenario__duration=T)
QUIET = {"keep_expect": True, "output.rerun": False, "output.plots": False}


def test_example_kernel_matches_step():
    PD = get_controller_class(f"{EXAMPLE / 'pd.py'}:PD")
    out = assert_kernel_matches_step(PD, SCENARIO, preset="default", steps=2000)
    assert out["control_steps"] == 2000

    class WrongKernel(PD):  # the kernel gets twice the step()'s Kp in x: a mismatch is caught
        def fast_kernel(self):
            fk = super().fast_kernel()
            return dataclasses.replace(fk, params=fk.params * np.r_[2.0, np.ones(15)])

    with pytest.raises(AssertionError, match="commands"):
        assert_kernel_matches_step(WrongKernel, SCENARIO, preset="default", steps=50)


def test_compiled_plugin_equals_python_engine():
    s = sim.build(make_scenario(SCENARIO, **QUIET, scenario__duration=1.0))
    assert s.fast_kernel is not None and s.loop.I[L.I_KIND] == 100  # KIND_PLUGIN
    rc = sim.execute(s)  # engine "auto": the compiled loop, the kernel through its address
    assert s.kernel_cfunc is not None and s.loop.I[L.I_KADDR] == s.kernel_cfunc.address
    rp = sim.run(
        make_scenario(SCENARIO, **QUIET, scenario__duration=1.0), engine="python"
    )  # step(), the reference
    assert rc.status == rp.status == "ok" and rc.n_steps == rp.n_steps == 1000
    for name in ("eta", "nu", "tau_cmd", "tau_applied", "thrust"):
        np.testing.assert_allclose(getattr(rc, name), getattr(rp, name), rtol=1e-9, atol=1e-9)
    assert rc.accum["thrust_energy"] == pytest.approx(rp.accum["thrust_energy"], rel=1e-9)


_PROBE = """
import json, sys
import uvdp_mj
from uvdp_mj.simulation import loop as L, sim
from uvdp_mj.core._jit_cache import CACHE_DIR
scn = uvdp_mj.load_scenario(sys.argv[1], ["scenario.duration=0.2"])
r = sim.run(scn)
st = L._compiled_chunk.stats
print(json.dumps({"dir": str(CACHE_DIR), "status": r.status,
                  "hits": sum(st.cache_hits.values()), "misses": sum(st.cache_misses.values())}))
"""


def test_plugin_kernel_does_not_rebuild_the_loop_cache():
    # in this process: the built-in PID and the plug-in share one compiled loop (same types)
    sim.run(make_scenario(SCENARIO, **QUIET, scenario__duration=0.2, controller__name="pid"))
    n_sig = len(L._compiled_chunk.signatures)
    misses = sum(L._compiled_chunk.stats.cache_misses.values())
    assert L.compiled_loop_cached()
    assert sim.run(make_scenario(SCENARIO, **QUIET, scenario__duration=0.2)).status == "ok"
    # no new specialisation (one per feature set: a [navigation] run earlier in the process has its own)
    assert len(L._compiled_chunk.signatures) == n_sig
    assert sum(L._compiled_chunk.stats.cache_misses.values()) == misses
    assert L.compiled_loop_cached()
    # a fresh process running only the plug-in loads the loop from the on-disk cache
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, str(SCENARIO)], capture_output=True, text=True, cwd=REPO
    )
    assert out.returncode == 0, out.stderr
    probe = json.loads(out.stdout.strip().splitlines()[-1])
    if probe["dir"] != str(CACHE_DIR):
        pytest.skip("the sources changed while the test ran (another cache folder)")
    assert probe["status"] == "ok"
    assert probe["misses"] == 0 and probe["hits"] == 1, probe


_BAD = """
from dataclasses import dataclass

import numpy as np
from numba import njit

from uvdp_mj.control.controller import KIND_PLUGIN, Controller, FastKernel


@njit
def nan_kernel(t, obs, J, params, state, cmd, internals):
    for j in range(6):
        cmd[j] = np.nan if t >= params[0] else 0.0


@njit
def raising_kernel(t, obs, J, params, state, cmd, internals):
    if t >= params[0]:
        raise ValueError("boom")
    for j in range(6):
        cmd[j] = 0.0


def python_kernel(t, obs, J, params, state, cmd, internals):
    pass


@dataclass(frozen=True)
class P:
    after: float = 0.3  # s


class NaNKernel(Controller):
    name = "nan_kernel"
    Params = P
    function = nan_kernel

    def reset(self, vehicle, rng, control_period):
        pass

    def step(self, obs):
        return np.full(6, np.nan) if obs.t >= self.params.after else np.zeros(6)

    def fast_kernel(self):
        p = np.array([self.params.after])
        return FastKernel(KIND_PLUGIN, p, np.zeros(0), 6, {}, function=type(self).function)


class Raising(NaNKernel):
    function = raising_kernel


class NotNumba(NaNKernel):
    function = python_kernel
"""


def _scenario(folder: Path, name: str) -> Path:
    text = SCENARIO.read_text().replace('name = "pd.py:PD"', f'name = "{name}"')
    text = text.replace('"../../models/rov6dof.xml"', f'"{REPO / "models" / "rov6dof.xml"}"')
    text = text.replace('preset = "default"', "").replace("duration = 60.0", "duration = 1.0")
    p = folder / f"{name.split(':')[-1]}.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("cls", ["NaNKernel", "Raising"])
def test_kernel_writing_nan_is_a_divergence(tmp_path, capsys, cls):
    (tmp_path / "bad.py").write_text(textwrap.dedent(_BAD))
    scn = _scenario(tmp_path, f"bad.py:{cls}")
    code = cli.main(["run", str(scn), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Traceback" not in err
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert s["status"] == "diverged" and s["diverged_at"] == pytest.approx(0.3, abs=2e-3)


def test_kernel_that_is_not_numba_is_bad_input(tmp_path, capsys):
    (tmp_path / "bad.py").write_text(textwrap.dedent(_BAD))
    code = cli.main(
        ["run", str(_scenario(tmp_path, "bad.py:NotNumba")), "--out", str(tmp_path / "run")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "numba @njit kernel" in err[0], err
