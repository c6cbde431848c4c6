"""The "controller" of an RL environment on the compiled loop: it holds the agent's action.

``ActionHold(command)`` is what ``uvdp_mj.envs.vector`` builds each Simulation with: its kernel
(``action_hold_kernel``, a third-party kernel of the plug-in protocol, ``KIND_PLUGIN``, called by
the compiled loop through its ``numba.cfunc`` address) copies ``params`` — the agent's action in
physical units, written there by the environment before each chunk — into ``cmd`` on every control
step. ``step`` does the same for the Python loop (the reference the kernel is tested against).

Not a registered controller: a scenario cannot name it (it has no law); it exists so that an
environment's step is one ``run_compiled`` call of ``steps_per_action`` physics steps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uvdp_mj.control.controller import KIND_PLUGIN, Controller, FastKernel


@njit(cache=True, nogil=True)
def action_hold_kernel(t, obs, J, params, state, cmd, internals):
    """cmd ← params (the held action: τ in N, N·m, or thrusts in N)."""
    for i in range(cmd.shape[0]):
        cmd[i] = params[i]


class ActionHold(Controller):
    """Returns the action in ``action`` (a wrench, 6, or one thrust per thruster), unchanged."""

    name = "action_hold"
    Params = object

    def __init__(self, command: str = "wrench"):
        if command not in ("wrench", "thrusts"):
            raise ValueError("command must be 'wrench' or 'thrusts'")
        self.params = None
        self.command = command
        self.action = np.zeros(6)

    def reset(self, vehicle, rng, control_period):
        n = 6 if self.command == "wrench" else vehicle.n_thrusters
        self.action = np.zeros(n)

    def step(self, obs):
        return self.action.copy()

    def fast_kernel(self) -> FastKernel:
        n = self.action.shape[0]
        return FastKernel(KIND_PLUGIN, self.action.copy(), np.zeros(0), n, {}, action_hold_kernel)
