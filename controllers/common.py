"""Helpers shared by the built-in controllers (parameter checks, kernel error signals)."""

from numba import njit

from uvdp_mj.kinematics import wrap_angle


@njit(cache=True)
def dof_error(obs, i, angle_factor):
    """(e_i, ė_i) of DOF i in controller units from the flat observation (uvdp_mj.controller OBS_*).

    e = y_ref − y (attitudes wrapped to (−π, π]), ė = ẏ_ref − η̇; attitudes (i ≥ 3) are multiplied
    by angle_factor (180/π when the controller works in degrees).
    """
    f = 1.0 if i < 3 else angle_factor
    e = obs[18 + i] - obs[i]
    if i >= 3:
        e = wrap_angle(e)
    return f * e, f * (obs[24 + i] - obs[6 + i])


def check_frame_and_unit(frame: str, angle_unit: str) -> None:
    """The two options every built-in η-space controller has (Params.__post_init__)."""
    if frame not in ("earth", "body"):
        raise ValueError(f"frame: must be 'earth' or 'body', got {frame!r}")
    if angle_unit not in ("deg", "rad"):
        raise ValueError(f"angle_unit: must be 'deg' or 'rad', got {angle_unit!r}")
