"""Dispatch of the built-in controllers' compiled kernels by kind number.

numba cannot take a compiled function as an argument of a cached function (it recompiles every
process), so the compiled loop calls this one function with the controller's ``FastKernel.kind``.
A plug-in (a registered package, ``pkg.mod:Class`` or ``file.py:Class``) runs in the Python loop
instead (``uvdp_mj.loop.run_python``); a compiled-kernel protocol for plug-ins is designed in
docs/WRITING_A_CONTROLLER.md, not built yet.
"""

from numba import njit

from controllers.drfnn import KIND as DRFNN
from controllers.drfnn import drfnn_kernel
from controllers.open_loop import KIND as OPEN_LOOP
from controllers.open_loop import open_loop_kernel
from controllers.pid import KIND as PID
from controllers.pid import pid_kernel
from controllers.smc import KIND as SMC
from controllers.smc import smc_kernel


@njit(cache=True)
def controller_step(kind, t, obs, J, params, state, cmd, internals):
    """Run the kernel registered under ``kind`` (see each controller module's KIND)."""
    if kind == DRFNN:
        drfnn_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == PID:
        pid_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == SMC:
        smc_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == OPEN_LOOP:
        open_loop_kernel(t, obs, J, params, state, cmd, internals)
