"""Load-time warnings: inputs that are valid but probably not what was meant.

Each is one line ``<file>: <key>: <message>`` on stderr (``warnings.warn``) and in
``Scenario.warnings``; the run goes on.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uvdp_mj.config.sections import Scenario

__all__ = ["scenario_warnings"]


def scenario_warnings(scn: Scenario, file: str, override_keys: list[str] = ()) -> list[str]:
    """Inputs that are valid but probably not what was meant (each ``<file>: <key>: <message>``;
    the relations' own warnings, a waypoint never reached or a set-point at the surface, are in
    ``relations.RELATIONS``):

    * ``[plant.deadzone]`` bounds without a ``level``: the level defaults to "none", which
      ignores them;
    * ``[expect]`` limits measured for another duration: ``expect.duration`` differs from
      ``scenario.duration``; or ``scenario.duration`` was set by an override (``--set``, a
      sweep's ``[set]``/parameters) while ``expect.duration`` is not given and no ``expect`` key
      is overridden alongside.
    """
    out = []
    dz = scn.plant.deadzone
    if "level" not in dz.model_fields_set and (dz.lower is not None or dz.upper is not None):
        given = " and ".join(k for k in ("lower", "upper") if getattr(dz, k) is not None)
        out.append(
            f'{file}: plant.deadzone.level: not given, so it is "none" and the {given} '
            'bound(s) are ignored; set level = "dof" (per DOF) or "thruster" (per thruster)'
        )
    nav, sn = scn.navigation, scn.plant.sensors
    if nav is not None and nav.observer != "truth":
        given = [k for k in ("position_std", "attitude_std", "velocity_std") if getattr(sn, k) > 0]
        if given:
            out.append(
                f"{file}: plant.sensors.{given[0]}: ignored with navigation.observer = "
                f'"{nav.observer}" (the controller sees the estimate; [plant.sensors] is the '
                'shorthand of the "truth" observer)'
            )
    ex, duration = scn.expect, scn.scenario.duration
    if ex.has_limits():
        if ex.duration is not None and not math.isclose(ex.duration, duration, rel_tol=1e-9):
            out.append(
                f"{file}: expect.duration: the [expect] limits were measured for "
                f"{ex.duration:g} s but scenario.duration = {duration:g} s: they may not apply"
            )
        elif ex.duration is None:
            durs = [k for k in override_keys if k in ("scenario.duration", "scenario")]
            exps = [k for k in override_keys if k == "expect" or k.startswith("expect.")]
            if durs and not exps:
                out.append(
                    f"{file}: expect.duration: scenario.duration is overridden "
                    f"({duration:g} s) but the [expect] limits were written for the file's "
                    "duration: they may not apply (say expect.duration in the file, or set the "
                    "limits alongside)"
                )
    return out
