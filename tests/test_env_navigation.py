"""The environments refuse a scenario with [navigation] sensors (one line naming the key) until
they run its observer: their own chunking would otherwise starve the navigation block."""

from __future__ import annotations

import pytest
from conftest import REPO

from uvdp_mj.core.errors import UvdpInputError

NAV = REPO / "scenarios" / "navigation" / "bluerov2_tank_ekf.toml"


def test_dm_env_refuses_a_navigation_scenario():
    import uvdp_mj.envs.env

    with pytest.raises(UvdpInputError, match=r"^navigation\.sensors: the dm_env/Gymnasium"):
        uvdp_mj.envs.env.load(NAV)


def test_vector_env_refuses_a_navigation_scenario():
    pytest.importorskip("gymnasium")
    from uvdp_mj.envs.vector import StationKeepingVectorEnv

    with pytest.raises(UvdpInputError, match=r"^navigation\.sensors: the vector environment"):
        StationKeepingVectorEnv(NAV, num_envs=1)
