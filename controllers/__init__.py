"""Controller plug-ins: drfnn (the paper), pid, smc, open_loop."""

import uvdp_mj  # noqa: F401  (configures the numba cache before any kernel is defined)
