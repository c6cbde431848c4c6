"""pytest plugin for the mutation runs (``-p nojit_plugin``, with NUMBA_DISABLE_JIT=1).

With numba's JIT disabled the njit kernels run as plain Python, so a mutant costs no
recompilation; the compiled closed loop (which calls MuJoCo through its C symbols) cannot run
then, so every simulation is sent to the Python engine, which calls the same stage functions.
"""

import os

if os.environ.get("NUMBA_DISABLE_JIT") == "1":
    import uvdp_mj.simulation.sim as _sim

    _execute = _sim.execute

    def execute(sim, *, progress=None, engine="auto", **kwargs):
        # kwargs: the rest of execute's keywords (sink, since the streamed output) go through
        return _execute(sim, progress=progress, engine="python", **kwargs)

    _sim.execute = execute
