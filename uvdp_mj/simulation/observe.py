"""What an agent observes of a loop, read from its state (``uvdp_mj.envs.agent`` calls these).

Compiled, so that N environments fill their rows in one call each without the GIL
(``uvdp_mj.envs.vector``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from uvdp_mj.physics.kinematics import wrap_angle
from uvdp_mj.physics.plant import body_state
from uvdp_mj.simulation.state import F_PSI_PREV, I_QPOS, I_QVEL, V_REF, V_REF_DOT


@njit(cache=True, nogil=True)
def true_state_row(qpos, qvel, I, F, V6, R, out):
    """The true state of one loop into ``out`` (36, the order of agent.OBS_KEYS; unclipped): η and
    y_ref with wrapped angles, η̇, ν, ẏ_ref, error = y_ref − η wrapped (η with the loop's
    continuous ψ). ``R``: a (3, 3) scratch array."""
    eta = np.zeros(6)
    nu = np.zeros(6)
    eta_dot = np.zeros(6)
    body_state(qpos, qvel, I[I_QPOS], I[I_QVEL], F[F_PSI_PREV], R, eta, nu, eta_dot)
    for i in range(6):
        e = eta[i]
        r = V6[V_REF, i]
        err = r - e
        if i >= 3:
            e = wrap_angle(e)
            r = wrap_angle(r)
            err = wrap_angle(err)
        out[i] = e
        out[6 + i] = eta_dot[i]
        out[12 + i] = nu[i]
        out[18 + i] = r
        out[24 + i] = V6[V_REF_DOT, i]
        out[30 + i] = err
