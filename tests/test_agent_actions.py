"""``envs.agent.to_command`` clips a normalised action to [−1, 1] before mapping it (round 4b g02):
an agent's 3.0 is the upper bound, not three times it; −2.0 the lower bound (asymmetric limits)."""

from __future__ import annotations

import numpy as np

from uvdp_mj.envs import agent


def test_actions_beyond_one_are_clipped_to_the_bounds():
    lo, hi = np.array([-3.0, -40.0, -1.0]), np.array([5.0, 50.0, 2.0])
    cmd = agent.to_command(np.array([3.0, -2.0, 0.5]), (lo, hi))
    np.testing.assert_array_equal(cmd, [5.0, -40.0, 1.0])
    np.testing.assert_array_equal(agent.to_command(np.array([-1.0, 1.0, -0.25]), (lo, hi)),
                                  [-3.0, 50.0, -0.25])  # fmt: skip
