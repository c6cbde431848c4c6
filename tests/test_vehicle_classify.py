"""Passive DOFs need a strictly positive righting stiffness (physics.vehicle.classify_dofs).

A roll or pitch left to the righting moment is passively stable only when G_ii = z_g W − z_b B > 0;
G_ii = 0 exactly (CG at the centre of buoyancy: neutral, no restoring moment) is refused as G < 0
is, and the smallest positive stiffness is accepted.
"""

from __future__ import annotations

import numpy as np
import pytest

from uvdp_mj.core.errors import ModelError
from uvdp_mj.physics.vehicle import classify_dofs


@pytest.mark.parametrize("dof, name", [(3, "roll"), (4, "pitch")])
def test_zero_righting_stiffness_is_not_passive(dof, name):
    tam = np.eye(6)[:, [i for i in range(6) if i != dof]]  # nothing makes this moment
    stiffness = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 0.0])
    stiffness[dof] = 0.0
    with pytest.raises(ModelError, match=f"direction {name} is not actuated and not passively"):
        classify_dofs(tam, stiffness, "v.xml")


@pytest.mark.parametrize("dof", [3, 4])
def test_the_smallest_positive_stiffness_is_passive(dof):
    tam = np.eye(6)[:, [i for i in range(6) if i != dof]]
    stiffness = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 0.0])
    stiffness[dof] = 1e-300
    mask = classify_dofs(tam, stiffness, "v.xml")
    assert mask == tuple(i != dof for i in range(6))


def test_two_missing_moments_with_one_neutral_are_refused():
    tam = np.eye(6)[:, [0, 1, 2, 5]]  # roll and pitch both missing, pitch neutral
    with pytest.raises(ModelError):
        classify_dofs(tam, np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]), "v.xml")
