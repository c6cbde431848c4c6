"""uvdp-mj: a MuJoCo testbed for dynamic positioning of a 6-DOF underwater vehicle.

Python entry points (DESIGN.md §6)::

    scn = uvdp_mj.load_scenario("scenarios/paper_case.toml", overrides=["controller.params.gamma=30"])
    result = uvdp_mj.run(scn)          # -> uvdp_mj.simulation.result.Result (named arrays)
    env = uvdp_mj.envs.env.load("scenarios/paper_case.toml", action="wrench")   # a dm_env environment
    ts = uvdp_mj.load_timeseries("runs/paper_case", ["t", "eta"])  # a run's timeseries.parquet
"""

__version__ = "0.1.0"

import os as _os

# Single-threaded OpenBLAS unless the user chose otherwise (before numpy/scipy load it): the
# loop's small matrices (numba's linalg → scipy's OpenBLAS) gain nothing from threads, and the
# idle helper thread spun at ≈ 15 % of a core per run — a 100 s paper case's loop 0.71–0.85 s
# wall with it, 0.63–0.73 s without; two sweep workers on two cores 0.78 of one's speed each.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import importlib as _importlib  # noqa: E402

from uvdp_mj.core import _jit_cache  # noqa: E402,F401  (before any numba kernel is defined)

# the two module names the design contract writes under the package (DESIGN.md §6, §8):
# ``uvdp_mj.env.load(...)`` (dm_env) and ``uvdp_mj.gym`` (Gymnasium ids), as attributes
_FACADE_MODULES = {"env": "uvdp_mj.envs.env", "gym": "uvdp_mj.envs.gym"}

__all__ = ["load_scenario", "load_timeseries", "run", "__version__"]


def load_scenario(path, overrides=None):
    """Read and validate a scenario file (see uvdp_mj.config.scenario)."""
    from uvdp_mj.config.scenario import load_scenario as _load

    return _load(path, overrides)


def run(scenario, **kwargs):
    """Run a scenario (a Scenario or a path) and return its Result (see uvdp_mj.simulation.sim.run)."""
    from uvdp_mj.simulation.sim import run as _run

    if not hasattr(scenario, "sim"):
        scenario = load_scenario(scenario)
    return _run(scenario, **kwargs)


def load_timeseries(run_dir, keys=None, **kwargs):
    """A run directory's recorded time series as {key: array} (see uvdp_mj.simulation.store)."""
    from uvdp_mj.simulation.store import load_timeseries as _load

    return _load(run_dir, keys, **kwargs)


def __getattr__(name):
    """``uvdp_mj.env`` and ``uvdp_mj.gym`` (the contract's names) as attributes, imported on first
    use; every other module is imported at its place (``uvdp_mj.simulation.sim`` …)."""
    if name in _FACADE_MODULES:
        return _importlib.import_module(_FACADE_MODULES[name])
    raise AttributeError(f"module 'uvdp_mj' has no attribute {name!r}")
