"""Dispatch of the controllers' compiled kernels by kind number.

numba cannot take a compiled function as an argument of a cached function (a dispatcher argument
is a new type per function: the cached loop would be recompiled every process), so the compiled
loop calls this one function with the controller's ``FastKernel.kind``:

* a built-in kind (each controller module's ``KIND``) calls that kernel directly;
* ``KIND_PLUGIN`` (a third-party kernel, docs/WRITING_A_CONTROLLER.md §3) calls through a C
  function pointer ``addr``: ``plugin_cfunc`` wraps the author's ``@njit`` kernel in a
  ``numba.cfunc`` of the fixed C signature ``PLUGIN_SIG`` (the arrays rebuilt with
  ``numba.carray`` from their sizes), and ``call_plugin`` (an intrinsic: ``inttoptr`` + ``call``)
  calls its address. The address is data (``loop.I[I_KADDR]``), so the loop's type and code, and
  its on-disk cache, do not depend on the plug-in.
"""

import numpy as np
from llvmlite import ir
from numba import carray, cfunc, njit, types
from numba.core.registry import CPUDispatcher
from numba.extending import intrinsic
from uvdp_mj.controllers.ctpid import KIND as CTPID
from uvdp_mj.controllers.ctpid import ctpid_kernel
from uvdp_mj.controllers.drfnn import KIND as DRFNN
from uvdp_mj.controllers.drfnn import drfnn_kernel
from uvdp_mj.controllers.open_loop import KIND as OPEN_LOOP
from uvdp_mj.controllers.open_loop import open_loop_kernel
from uvdp_mj.controllers.pid import KIND as PID
from uvdp_mj.controllers.pid import pid_kernel
from uvdp_mj.controllers.smc import KIND as SMC
from uvdp_mj.controllers.smc import smc_kernel

from uvdp_mj.control.controller import KIND_PLUGIN, OBS_SIZE

_P = types.CPointer(types.float64)
#: void kernel(double t, double* obs (36), double* J (6×6, row-major), double* params, int64 n_params,
#:             double* state, int64 n_state, double* cmd, int64 n_cmd, double* internals, int64 n_int)
PLUGIN_SIG = types.void(
    types.float64, _P, _P, _P, types.int64, _P, types.int64, _P, types.int64, _P, types.int64
)


@intrinsic
def call_plugin(typingctx, addr, t, obs, J, params, state, cmd, internals):
    """Call the C function at ``addr`` (of signature ``PLUGIN_SIG``) on these float64 arrays."""
    sig = types.void(addr, t, obs, J, params, state, cmd, internals)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        ptr = dbl.as_pointer()
        i64 = ir.IntType(64)
        fnty = ir.FunctionType(
            ir.VoidType(), [dbl, ptr, ptr, ptr, i64, ptr, i64, ptr, i64, ptr, i64]
        )
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        values = [context.cast(builder, args[1], signature.args[1], types.float64)]
        for pos, (val, ty) in enumerate(zip(args[2:], signature.args[2:], strict=True)):
            arr = context.make_array(ty)(context, builder, val)
            values.append(builder.bitcast(arr.data, ptr))
            if pos >= 2:  # params, state, cmd, internals carry their sizes
                values.append(arr.nitems)
        builder.call(fn, values)
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def controller_step(kind, addr, t, obs, J, params, state, cmd, internals):
    """Run the kernel registered under ``kind`` (see each controller module's KIND); a plug-in's
    (``KIND_PLUGIN``) through the C function at ``addr`` (``plugin_cfunc``; 0: none)."""
    if kind == DRFNN:
        drfnn_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == PID:
        pid_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == SMC:
        smc_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == CTPID:
        ctpid_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == OPEN_LOOP:
        open_loop_kernel(t, obs, J, params, state, cmd, internals)
    elif kind == KIND_PLUGIN and addr != 0:
        call_plugin(addr, t, obs, J, params, state, cmd, internals)


_CFUNCS: dict = {}


def plugin_cfunc(function):
    """The ``numba.cfunc`` (signature ``PLUGIN_SIG``) that calls the author's ``@njit`` kernel
    ``function(t, obs, J, params, state, cmd, internals)`` on ``carray`` views; compiled once per
    process and function (≈ 0.5–2 s), kept alive here. Its ``.address`` goes to ``I[I_KADDR]``.

    An exception raised by the kernel is caught and ``cmd`` filled with NaN, which the loop's
    finiteness check reports as a divergence. Raises TypeError if ``function`` is not a numba
    ``@njit`` function, and numba's typing error if it does not compile for these arrays.
    """
    if not isinstance(function, CPUDispatcher):
        raise TypeError(
            f"FastKernel.function must be a numba @njit function (got {type(function).__name__})"
        )
    key = id(function)
    hit = _CFUNCS.get(key)
    if hit is not None and hit[0] is function:
        return hit[1]
    fn = function

    @cfunc(PLUGIN_SIG)
    def wrapper(t, obs, J, params, n_params, state, n_state, cmd, n_cmd, internals, n_int):
        try:
            fn(
                t, carray(obs, OBS_SIZE), carray(J, (6, 6)), carray(params, n_params),
                carray(state, n_state), carray(cmd, n_cmd), carray(internals, n_int),
            )  # fmt: skip
        except Exception:  # noqa: BLE001 (nopython: report through the loop's finiteness check)
            for j in range(n_cmd):
                cmd[j] = np.nan

    _CFUNCS[key] = (function, wrapper)
    return wrapper
