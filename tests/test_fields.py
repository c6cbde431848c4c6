"""config.fields: the scenario bounds at their documented edges (found unchecked by the round-4b
hand mutants, tools/mutate/results/round4b.md): ``plant.waves.tp`` ≥ 1 s, ``plant.waves.spreading``
> 0, ``plant.sensors.position_std`` ≤ 100 m."""

from __future__ import annotations

import pytest
from _factory import make_scenario

from uvdp_mj.core.errors import UvdpInputError


@pytest.mark.parametrize(
    ("key", "ok", "bad"),
    [("plant.waves", {"hs": 0.5, "tp": 1.0}, {"hs": 0.5, "tp": 0.99}),
     ("plant.waves", {"hs": 0.5, "tp": 9.0, "spreading": 1e-6}, {"hs": 0.5, "tp": 9.0, "spreading": 0.0}),
     ("plant.sensors", {"position_std": 100.0}, {"position_std": 100.01})],
    ids=["tp", "spreading", "position_std"],
)  # fmt: skip
def test_scenario_bounds_at_their_edges(key, ok, bad):
    make_scenario(**{key: ok})
    with pytest.raises(UvdpInputError, match=key.replace(".", r"\.")):
        make_scenario(**{key: bad})
