"""``envs.agent``: ``to_command`` clips a normalised action to [−1, 1] before mapping it (round 4b g02):
an agent's 3.0 is the upper bound, not three times it; −2.0 the lower bound (asymmetric limits); the
error observation's bound is twice the pose's."""

from __future__ import annotations

import numpy as np

from uvdp_mj.envs import agent


def test_actions_beyond_one_are_clipped_to_the_bounds():
    lo, hi = np.array([-3.0, -40.0, -1.0]), np.array([5.0, 50.0, 2.0])
    cmd = agent.to_command(np.array([3.0, -2.0, 0.5]), (lo, hi))
    np.testing.assert_array_equal(cmd, [5.0, -40.0, 1.0])
    np.testing.assert_array_equal(agent.to_command(np.array([-1.0, 1.0, -0.25]), (lo, hi)),
                                  [-3.0, 50.0, -0.25])  # fmt: skip


def test_the_error_bound_is_twice_the_pose_bound():
    """y_ref − η of two positions each within ±P (the loop's divergence limit) lies within ±2P; the
    attitude error is wrapped to ±π (round 4b g05)."""
    b = agent.observation_bounds()
    lo, hi = b["error"]
    P = b["eta"][1][:3]
    assert P.min() > 1e3  # the divergence limit, 1e4 m
    np.testing.assert_array_equal(hi[:3], 2.0 * P)
    np.testing.assert_array_equal(lo, -hi)
    np.testing.assert_array_equal(hi[3:], [np.pi] * 3)
