"""Open-loop plug-in: a tabulated body wrench or thrust schedule (identification, physics tests).

``wrench = [[t, X, Y, Z, K, M, N], …]`` (body frame, N and N·m) or ``thrust = [[t, u1, …, un], …]``
(N); each row is held from its time t until the next row (zero-order hold); before the first row
the command is zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from uvdp_mj.control.controller import Controller, FastKernel

KIND = 4


@dataclass(frozen=True)
class OpenLoopParams:
    """wrench: rows [t (s), X, Y, Z (N), K, M, N (N·m)]; thrust: rows [t (s), u_1 … u_n (N)].

    Neither given: a zero wrench (the vehicle drifts under buoyancy, current and disturbance).
    """

    wrench: tuple[tuple[float, ...], ...] | None = None
    thrust: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self):
        if self.wrench is not None and self.thrust is not None:
            raise ValueError("give only one of 'wrench' or 'thrust'")
        if self.wrench is None and self.thrust is None:
            object.__setattr__(self, "wrench", ((0.0,) * 7,))
        table = np.asarray(self.wrench if self.wrench is not None else self.thrust, float)
        if table.ndim != 2 or table.shape[0] == 0:
            raise ValueError("the schedule must be a non-empty list of rows [t, values…]")
        if np.any(np.diff(table[:, 0]) <= 0):
            raise ValueError("schedule times must be strictly increasing")
        if self.wrench is not None and table.shape[1] != 7:
            raise ValueError("wrench rows are [t, X, Y, Z, K, M, N] (7 numbers)")


@njit(cache=True)
def open_loop_kernel(t, obs, J, params, state, cmd, internals):
    """params = [n_rows, n_cols, table…] (row-major, first column t); state = [current row]."""
    n_rows = int(params[0])
    n_cols = int(params[1])
    r = int(state[0])
    while r + 1 < n_rows and params[2 + (r + 1) * n_cols] <= t + 1e-12:
        r += 1
    state[0] = r
    if params[2 + r * n_cols] > t + 1e-12:
        for i in range(cmd.shape[0]):
            cmd[i] = 0.0
        return
    for i in range(cmd.shape[0]):
        cmd[i] = params[2 + r * n_cols + 1 + i]


class OpenLoopController(Controller):
    """Plays back a wrench or thrust schedule, no feedback."""

    name = "open_loop"
    Params = OpenLoopParams

    def __init__(self, params=None, **overrides):
        super().__init__(params, **overrides)
        self.command = "wrench" if self.params.wrench is not None else "thrusts"
        self._table = np.asarray(
            self.params.wrench if self.params.wrench is not None else self.params.thrust, float
        )
        self._row = 0.0

    def reset(self, vehicle, rng, control_period):
        n = vehicle.n_thrusters
        if self.command == "thrusts" and self._table.shape[1] != n + 1:
            raise ValueError(f"thrust rows are [t, u_1 … u_{n}] ({n + 1} numbers)")
        self._row = 0.0

    def step(self, obs):
        state = np.array([self._row])
        cmd = np.zeros(self._table.shape[1] - 1)
        open_loop_kernel(obs.t, None, None, self._packed(), state, cmd, None)
        self._row = state[0]
        return cmd

    def _packed(self):
        tb = self._table
        return np.concatenate([[tb.shape[0], tb.shape[1]], tb.ravel()])

    def fast_kernel(self):
        return FastKernel(KIND, self._packed(), np.array([self._row]), self._table.shape[1] - 1, {})

    def load_fast_state(self, state):
        self._row = float(state[0])
