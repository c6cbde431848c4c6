"""Controller plug-ins: drfnn (the paper), pid, smc, open_loop."""

from uvdp_mj.core import _jit_cache  # noqa: F401  (configures the numba cache before any kernel is defined)
