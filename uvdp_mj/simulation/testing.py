"""Test helpers for controller authors (docs/WRITING_A_CONTROLLER.md §3).

``assert_kernel_matches_step(PD, "station_keeping.toml")`` checks a controller's compiled kernel
(``fast_kernel()``) against its Python ``step()``, the reference, on the observations of a real
closed-loop run::

    from uvdp_mj.simulation.testing import assert_kernel_matches_step

    def test_kernel():
        assert_kernel_matches_step(PD, "station_keeping.toml", preset="default")
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
from numba import njit

from uvdp_mj.control.controller import (
    KIND_PLUGIN,
    Controller,
    get_controller_class,
)
from uvdp_mj.controllers.kernels import call_plugin, controller_step, plugin_cfunc
from uvdp_mj.simulation import loop as L


@njit(cache=True)
def _replay_plugin(addr, ts, obs, Js, params, state, cmds, internals):
    """A plug-in's kernel on each recorded observation, called as the compiled loop calls it:
    through its C wrapper at ``addr`` (``call_plugin``, the ``KIND_PLUGIN`` branch)."""
    for r in range(ts.shape[0]):
        call_plugin(addr, ts[r], obs[r], Js[r], params, state, cmds[r], internals[r])


@njit(cache=True)
def _replay_builtin(kind, ts, obs, Js, params, state, cmds, internals):
    """A built-in's kernel on each recorded observation (``controller_step`` by kind)."""
    for r in range(ts.shape[0]):
        controller_step(kind, 0, ts[r], obs[r], Js[r], params, state, cmds[r], internals[r])


class _Recorder:
    """Wraps the controller in the Python loop: records each observation, command, internals."""

    def __init__(self, controller: Controller, names: list[str]) -> None:
        self.controller, self.names = controller, names
        self.t, self.obs, self.J, self.cmd, self.internals_ = [], [], [], [], []

    def step(self, obs):
        out = np.array(self.controller.step(obs), dtype=float)
        self.t.append(obs.t)
        self.obs.append(obs.flat())
        self.J.append(np.array(obs.J, dtype=float))
        self.cmd.append(out.copy())
        vals = self.controller.internals() if self.names else {}
        self.internals_.append(
            np.concatenate([np.ravel(vals[n]) for n in self.names]) if self.names else np.zeros(0)
        )
        return out

    def internals(self):
        return self.controller.internals()


def _make(cls_or_instance, scn, preset: str | None) -> Controller:
    """The controller to test: a copy of an instance, or the class with ``preset`` (None: the
    scenario's preset and ``[controller.params]`` when the scenario names this class, else the
    class defaults) resolved for the scenario's nominal vehicle, as ``sim.build`` does."""
    if isinstance(cls_or_instance, Controller):
        return copy.deepcopy(cls_or_instance)
    cls = cls_or_instance
    from uvdp_mj.physics.vehicle import describe, load_model

    params: dict = {}
    try:
        same = get_controller_class(scn.controller.name) is cls
    except Exception:  # noqa: BLE001 (the scenario names something else)
        same = False
    if preset is None and same:
        preset, params = scn.controller.preset, dict(scn.controller.params)
    nominal = describe(load_model(scn.vehicle.model), str(scn.vehicle.model))
    from uvdp_mj.simulation.assembly import controller_context

    context = controller_context(scn, nominal)
    controller = cls.from_config(cls.resolve(preset, params, context))
    controller.preset = preset
    return controller


def assert_kernel_matches_step(
    cls_or_instance,
    scenario_path: str | Path,
    preset: str | None = None,
    steps: int = 2000,
    tol: float = 1e-12,
) -> dict:
    """Assert that a controller's kernel computes what its ``step()`` computes.

    Runs the first ``steps`` physics steps of the scenario in the Python loop with ``step()``
    (``engine="python"``: the reference), recording every observation, command and internals;
    then replays the recorded observations through the kernel of ``fast_kernel()`` — called as the
    compiled loop calls it (``uvdp_mj.controllers.kernels.controller_step``; a ``KIND_PLUGIN`` kernel
    through its C wrapper) — from the state ``fast_kernel()`` gave before the run, and asserts,
    to ``tol`` (relative and absolute):

    * the commands and the internals of every control step;
    * the final state: the kernel's against ``fast_kernel().state`` of the stepped Python
      controller (through ``load_fast_state`` when the class defines it, so scratch entries of
      the state do not count);
    * the kernel left ``params`` unchanged.

    ``cls_or_instance``: a Controller class (made with ``preset``: None means the scenario's preset
    and parameters if the scenario names this class, else the class defaults) or an instance
    (copied). Returns {"control_steps", "max_abs_cmd_diff", "max_abs_internals_diff"}.
    """
    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation.sim import build

    scn = load_scenario(scenario_path, ["output.rerun=false", "output.plots=false"])
    controller = _make(cls_or_instance, scn, preset)
    sim = build(scn, controller)
    fk = sim.fast_kernel
    assert fk is not None, f"controller '{controller.name}' has no fast_kernel()"
    Ld = sim.loop
    params0, state = Ld.cparams.copy(), Ld.cstate.copy()
    names = list(sim.internal_sizes)
    rec = _Recorder(controller, names)
    L.run_python(sim.model, sim.data, Ld, min(int(steps), sim.n_steps), rec, names)
    m = len(rec.t)
    assert m > 0, "the Python loop ran no control step"
    ts = np.array(rec.t, dtype=float)
    obs = np.ascontiguousarray(np.array(rec.obs, dtype=float))
    Js = np.ascontiguousarray(np.array(rec.J, dtype=float))
    cmd_py = np.array(rec.cmd, dtype=float)
    int_py = np.array(rec.internals_, dtype=float).reshape(m, -1)
    assert cmd_py.shape == (m, fk.n_cmd), f"step() returned {cmd_py.shape[1:]}, n_cmd {fk.n_cmd}"

    params = params0.copy()
    cmd_k = np.zeros((m, fk.n_cmd))
    int_k = np.zeros((m, int_py.shape[1]))
    if fk.kind == KIND_PLUGIN:
        wrapper = plugin_cfunc(fk.function)  # kept alive by the name until the replay is done
        _replay_plugin(wrapper.address, ts, obs, Js, params, state, cmd_k, int_k)
    else:
        _replay_builtin(int(fk.kind), ts, obs, Js, params, state, cmd_k, int_k)

    what = f"{controller.name}: kernel vs step() over {m} control steps"
    np.testing.assert_allclose(cmd_k, cmd_py, rtol=tol, atol=tol, err_msg=f"{what}: commands")
    np.testing.assert_allclose(int_k, int_py, rtol=tol, atol=tol, err_msg=f"{what}: internals")
    np.testing.assert_array_equal(params, params0, err_msg=f"{what}: the kernel wrote params")
    py_state = np.asarray(controller.fast_kernel().state, dtype=float)
    k_state = state
    if type(controller).load_fast_state is not Controller.load_fast_state:
        probe = copy.deepcopy(controller)
        probe.load_fast_state(state.copy())
        k_state = np.asarray(probe.fast_kernel().state, dtype=float)
    np.testing.assert_allclose(k_state, py_state, rtol=tol, atol=tol, err_msg=f"{what}: state")
    return {
        "control_steps": m,
        "max_abs_cmd_diff": float(np.max(np.abs(cmd_k - cmd_py))),
        "max_abs_internals_diff": float(np.max(np.abs(int_k - int_py), initial=0.0)),
    }
