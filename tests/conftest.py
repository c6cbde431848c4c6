"""Shared fixtures: synthetic Results with analytic signals, scenario files, a dummy controller."""

from __future__ import annotations

import dataclasses
import sys
import textwrap
import types
from pathlib import Path

import numpy as np
import pytest

from uvdp_mj.control.controller import Controller
from uvdp_mj.simulation.result import Result

REPO = Path(__file__).resolve().parents[1]
THRUSTERS = tuple(f"thr{i}" for i in range(8))


# -- the command line in a subprocess, and its one-line input errors -----------------------------
def uvdp(*args, cwd=None, timeout=300):
    """``python -m uvdp_mj.interfaces.cli ARGS`` in ``cwd`` (default: the repository); a CompletedProcess."""
    import subprocess

    return subprocess.run(
        [sys.executable, "-m", "uvdp_mj.interfaces.cli", *map(str, args)],
        capture_output=True, text=True, cwd=cwd or REPO, timeout=timeout,
    )  # fmt: skip


def assert_input_error(proc, *needles) -> str:
    """Exit 2, no traceback, one line ``uvdp: error: …`` containing every needle; that line.
    Load-time warnings (``uvdp: warning: …``, e.g. [expect] limits under an overridden duration)
    may precede it: they are about valid input, the error line is the one that counts."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if not ln.startswith("uvdp: warning: ")]
    err = "\n".join(lines)
    assert len(err.splitlines()) == 1, err
    assert err.startswith("uvdp: error: "), err
    for n in needles:
        assert n in err, (n, err)
    return err


# -- the one scenario factory (tests/_factory.py) -------------------------------------------------
@pytest.fixture
def make_scenario():
    """``make_scenario(base=None, **dotted_keys)`` → a validated Scenario (tests/_factory.py)."""
    from _factory import make_scenario as factory

    return factory


# -- a dummy controller, registered only for the tests that ask for it ---------------------------
@dataclasses.dataclass(frozen=True)
class DummyParams:
    gain: float = 1.0
    lam: float = 0.7

    def __post_init__(self):
        if not isinstance(self.gain, int | float) or self.gain <= 0:
            raise ValueError(f"gain must be > 0 (got {self.gain!r})")


class DummyController(Controller):
    name = "dummy"
    Params = DummyParams


@pytest.fixture
def dummy_controller(monkeypatch):
    """Register ``dummy`` (tests only) in the controller registry."""
    import uvdp_mj.control.controller as ctl

    mod = types.ModuleType("uvdp_test_dummy_controllers")
    mod.DummyController = DummyController
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setitem(ctl._BUILTINS, "dummy", f"{mod.__name__}:DummyController")
    return DummyController


# -- scenario files -------------------------------------------------------------------------------
BASE_TOML = """\
[scenario]
name = "unit_case"
duration = 10.0
seed = 3
description = "a test scenario"

[sim]
timestep = 0.001
control_period = 0.002

[vehicle]
model = "dummy_model.xml"
initial_pose = [0, 0, 0, 0, 0, 10]

[vehicle.overrides]
mass_scale = 1.1

[plant.deadzone]
level = "dof"
lower = -300.0
upper = 400.0

[plant.disturbance]
amplitude = [200, 200, 100, 100, 100, 200]
omega = 0.05

[[plant.faults]]
thruster = 2
at = 3.0
kind = "off"

[[plant.faults]]
thruster = "thr5"
at = 4
kind = "efficiency"
value = 0.5

[reference]
setpoint = [5, 2, 5, 5, 5, 5]
prefilter = { zeta = 3.0, omega = 2.0 }

[controller]
name = "dummy"
[controller.params]
gain = 2.0

[expect]
final_pose_error_max = [0.01, 0.01, 0.01, 0.1, 0.1, 0.1]

[output]
decimation = 5
"""


@pytest.fixture
def scenario_file(tmp_path, dummy_controller):
    """Write a scenario (BASE_TOML, or a variant) into tmp_path with a dummy model file."""
    (tmp_path / "dummy_model.xml").write_text("<mujoco/>\n")

    def write(text: str = BASE_TOML, name: str = "scn.toml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text))
        return p

    return write


# -- synthetic Results ----------------------------------------------------------------------------
@dataclasses.dataclass
class Analytic:
    """First-order approach η(t) = s(1 − e^(−t/τ)) to a constant setpoint s (rad for angles).

    y_ref = s (a step), so e = s·e^(−t/τ), ė = −e/τ, z = ė + λe = e(λ − 1/τ).
    """

    tau: float = 2.0
    lam: float = 0.7
    duration: float = 20.0
    dt: float = 0.001  # physics step
    record_every: int = 10
    setpoint: tuple = (5.0, 2.0, 5.0, np.deg2rad(5), np.deg2rad(5), np.deg2rad(5))


def make_result(spec: Analytic | None = None, n_thrusters: int = 8, internals=None) -> Result:
    spec = spec or Analytic()
    h = spec.dt * spec.record_every
    n = int(round(spec.duration / h)) + 1
    ints = internals if internals is not None else {"d_hat_plus": 6, "delta": 1}
    r = Result.allocate(
        n,
        n_thrusters,
        ints,
        scenario="unit_case",
        controller="dummy",
        timestep=spec.dt,
        control_period=spec.dt,
        record_every=spec.record_every,
        thruster_names=THRUSTERS[:n_thrusters],
    )
    t = np.arange(n) * h
    s = np.asarray(spec.setpoint)
    decay = np.exp(-t / spec.tau)[:, None]
    r.t[:] = t
    r.eta[:] = s * (1.0 - decay)
    r.eta_dot[:] = s * decay / spec.tau
    r.nu[:] = r.eta_dot
    r.eta_meas[:] = r.eta
    r.eta_ref[:] = s
    r.eta_ref_dot[:] = 0.0
    r.eta_ref_ddot[:] = 0.0
    r.setpoint[:] = s
    r.e[:] = s * decay
    r.z[:] = s * decay * (spec.lam - 1.0 / spec.tau)
    r.tau_cmd[:] = 300.0 * s * decay
    r.tau_applied[:] = 0.9 * r.tau_cmd
    r.tau_dist[:] = np.array([200, 200, 100, 100, 100, 200]) * np.sin(0.05 * t)[:, None]
    k = np.arange(n_thrusters)
    r.thrust_cmd[:] = 500.0 * np.sin(0.3 * t[:, None] + k) * decay
    r.thrust[:] = r.thrust_cmd
    for arr in r.internals.values():
        arr[:] = np.cos(t)[:, None] * np.arange(1, arr.shape[1] + 1)
    r.n_steps = (n - 1) * spec.record_every
    r.wall_time = 0.25
    r.lam = spec.lam
    return r


@pytest.fixture
def analytic():
    return Analytic()


@pytest.fixture
def result_factory():
    return make_result


@pytest.fixture
def geometry():
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    pos = np.c_[np.cos(ang), np.sin(ang), np.full(8, 0.3)]
    dirs = np.c_[np.cos(ang + 0.5), np.sin(ang + 0.5), np.zeros(8)]
    return {"thruster_positions": pos, "thruster_directions": dirs}


# -- parallel runs: which tests must share a worker -----------------------------------------------
#: fixture scopes built once per module (or class): the tests using one must run in one worker,
#: else each worker builds it again (a module's simulated scenario, a built wheel, the site)
_SHARED_SCOPES = frozenset({"module", "class", "package"})


def pytest_collection_modifyitems(config, items):
    """Under ``--dist loadgroup`` (``make test``): a test that uses a module- or class-scoped
    fixture joins its module's group, so the fixture is built once; every other test is dealt out
    on its own. (``--dist loadfile`` pinned a whole long file to one worker while the other
    idled; grouping every test of a file only where a fixture asks for it keeps both busy.)"""
    # a worker sees dist = "no" and loadgroup = True (xdist's setup_config); the controller "loadgroup"
    if not (
        getattr(config.option, "loadgroup", False)
        or getattr(config.option, "dist", "no") == "loadgroup"
    ):
        return
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None or item.get_closest_marker("xdist_group"):
            continue
        scopes = {
            defs[-1].scope
            for name in info.names_closure
            if (defs := info.name2fixturedefs.get(name))
        }
        if scopes & _SHARED_SCOPES:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
