"""The t200 stage of the closed loop (uvdp_mj.simulation.loop.t200_thrusters) on the BlueROV2 Heavy, against
computations made here by hand: the T200 curve and its inverse, the rotor dynamics, the asymmetric
limits of the allocation and the wrench TAM·thrust from the published thruster table."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from _factory import make_scenario
from scipy import signal

from uvdp_mj.config.scenario import load_scenario
from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.simulation import loop as L
from uvdp_mj.simulation import sim as simmod

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "bluerov2_heavy.xml"
H = 0.0005
F_FWD, F_REV, D = 51.5, 40.2, 0.075  # T200 at 16 V (reference/bluerov2_heavy.md §3)
K_FWD, K_REV = F_FWD / (1 - D) ** 2, F_REV / (1 - D) ** 2
# von Benzon 2022: K(s) = (6136 s + 108700) / (s³ + 89 s² + 9258 s + 108700)
KS = ([6136.0, 108700.0], [1.0, 89.0, 9258.0, 108700.0])
# reference/bluerov2_heavy.md §2: positions (m) and directions of T1–T8, NED/FRD
POS = [(0.156, 0.111, 0.085), (0.156, -0.111, 0.085), (-0.156, 0.111, 0.085),
       (-0.156, -0.111, 0.085), (0.12, 0.218, 0), (0.12, -0.218, 0), (-0.12, 0.218, 0),
       (-0.12, -0.218, 0)]  # fmt: skip
S = math.sqrt(0.5)
DIR = [(S, -S, 0), (S, S, 0), (-S, -S, 0), (-S, S, 0)] + [(0, 0, -1)] * 4


def _scenario(tmp_path, body: str, name: str = "t"):
    text = (
        f'[scenario]\nname = "{name}"\n{body}\n[sim]\ntimestep = {H}\ncontrol_period = 0.001\n'
        f'[vehicle]\nmodel = "{MODEL}"\ninitial_pose = [0, 0, 5, 0, 0, 0]\n'
        "[output]\nrerun = false\nplots = false\ndecimation = 1\n"
    )
    return make_scenario(text, keep_expect=True)


def _open_loop(thrusts, extra: str = "", duration: float = 1.0) -> str:
    rows = ", ".join(f"{v!r}" for v in thrusts)
    return (
        f"duration = {duration}\n{extra}\n[reference]\nsetpoint = [0, 0, 5, 0, 0, 0]\n"
        f'[controller]\nname = "open_loop"\n[controller.params]\nthrust = [[0, {rows}]]\n'
    )


def hand_curve(u: float) -> float:
    """F(u) = k₊(u − d)² / −k₋(u + d)², 0 in the dead-band (datasheet end points)."""
    if u > D:
        return K_FWD * (u - D) ** 2
    if u < -D:
        return -K_REV * (u + D) ** 2
    return 0.0


def hand_inverse(f: float) -> float:
    if f > 0:
        return D + math.sqrt(f / K_FWD)
    if f < 0:
        return -D - math.sqrt(-f / K_REV)
    return 0.0


HELD = [2.0, -3.0, 0.5, -0.02, 10.0, -40.2, 51.5, 0.0]


def test_held_command_steady_thrust_is_the_curve_of_the_inverse(tmp_path):
    """Thrusts held for 2 s through K(s) (unity DC gain): the delivered thrust is F(u) of the command
    u = F⁻¹(F*) computed here, i.e. F* itself (the inverse curve compensates the dead-band)."""
    scn = _scenario(tmp_path, _open_loop(HELD, duration=2.0))
    sim = simmod.build(scn)
    assert sim.loop.I[L.I_T200] == 1
    res = simmod.execute(sim)
    want_u = [hand_inverse(f) for f in HELD]
    np.testing.assert_allclose(sim.loop.VN[L.N_UCMD], want_u, rtol=0, atol=1e-12)
    assert all(abs(u) > D for u, f in zip(want_u, HELD, strict=True) if f != 0.0)
    want_f = [hand_curve(u) for u in want_u]
    np.testing.assert_allclose(want_f, HELD, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sim.loop.VN[L.N_FSTATIC], want_f, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.thrust[-1], want_f, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(res.thrust_cmd[-1], HELD)
    np.testing.assert_allclose(res.thruster_command[-1], want_u, rtol=0, atol=1e-12)


def test_dead_band_left_to_the_controller_is_eq26_with_the_dead_band_thrust(tmp_path):
    """plant.deadzone.level = "thruster": a thrust command F* meets eq. 26 with D± = d·F_max±
    (−3.015 / +3.8625 N), then the limits; commands inside the band give no thrust."""
    lo, hi = -D * F_REV, D * F_FWD
    cmds = [2.0, -3.0, 3.9, -3.1, 20.0, -60.0, 60.0, 0.0]

    def eq26(x):
        v = x - lo if x < lo else (0.0 if x < hi else x - hi)
        return min(max(v, -F_REV), F_FWD)

    extra = '[plant.deadzone]\nlevel = "thruster"'
    res = simmod.run(_scenario(tmp_path, _open_loop(cmds, extra, duration=2.0)))
    np.testing.assert_allclose(res.thrust[-1], [eq26(x) for x in cmds], rtol=1e-9, atol=1e-9)
    with pytest.raises(UvdpInputError, match="dead-band is its curve"):
        simmod.build(_scenario(tmp_path, _open_loop(cmds, extra + "\nlower = -1.0"), name="u"))


def test_first_order_lag_reaches_63_percent_at_tau(tmp_path):
    tau = 0.1
    extra = f"[plant.thrusters]\nlag = true\ntime_constant = {tau}"
    res = simmod.run(_scenario(tmp_path, _open_loop([10.0] * 8, extra, duration=0.5)))
    # row k holds the thrust applied over [t_k, t_k+1]: the lag's state after k + 1 held steps,
    # i.e. the value it reaches at t_k+1 (plant.thruster_update's convention)
    k = round(tau / H)
    assert res.t[k] == pytest.approx(tau)
    np.testing.assert_allclose(res.thrust[k - 1], 10.0 * (1 - math.exp(-1.0)), rtol=1e-9)
    steps = np.arange(res.t.size)
    want = 10.0 * (1 - np.exp(-(steps + 1) * H / tau))
    np.testing.assert_allclose(res.thrust[:-1], np.outer(want[:-1], np.ones(8)), rtol=1e-9)


def test_third_order_rotor_dynamics_follow_von_benzon_step_response(tmp_path):
    """The model's default dynamics K(s): the delivered thrust after a step is scipy's exact ZOH
    step response of K(s) (63 % at ≈ 20 ms, 96 % at 50 ms; models/README.md)."""
    res = simmod.run(_scenario(tmp_path, _open_loop([10.0] * 8, duration=0.2)))
    n = res.t.size - 1
    sysd = signal.cont2discrete(signal.tf2ss(*KS), H, method="zoh")
    _, y = signal.dstep(sysd, n=n + 1)
    y = np.ravel(y[0])[1:]  # response after 1 … n+1 held steps
    np.testing.assert_allclose(res.thrust[:n, 3], 10.0 * y[:n], rtol=1e-7, atol=1e-9)
    i63 = int(np.argmax(res.thrust[:, 0] >= 10.0 * (1 - math.exp(-1.0))))
    assert 0.015 < res.t[i63] < 0.025


def test_allocation_uses_the_asymmetric_limits_and_wrench_is_tam_thrust(tmp_path):
    """A large surge demand: forward thrusts reach +51.5 N (beyond the reverse limit 40.2 N), no
    thrust leaves [−40.2, 51.5]; the applied wrench is TAM·thrust with the TAM built here from the
    published thruster table, [d; r × d]."""
    body = (
        "duration = 0.5\n[reference]\nsetpoint = [0, 0, 5, 0, 0, 0]\n"
        '[controller]\nname = "open_loop"\n[controller.params]\n'
        "wrench = [[0, 300, 0, 0, 0, 0, 0]]\n"
    )
    res = simmod.run(_scenario(tmp_path, body))
    cmd = res.thrust_cmd[5:]
    assert cmd.max() == pytest.approx(F_FWD, abs=1e-9)
    assert cmd.min() >= -F_REV - 1e-9 and cmd.max() <= F_FWD + 1e-9
    assert np.all(res.thrust >= -F_REV - 1e-9) and np.all(res.thrust <= F_FWD + 1e-9)
    tam = np.array([np.r_[d, np.cross(p, d)] for p, d in zip(POS, DIR, strict=True)]).T
    np.testing.assert_allclose(res.tau_applied, res.thrust @ tam.T, rtol=0, atol=2e-3 * F_FWD)
    # to the table's rounding (4 digits); the model's own TAM to round-off:
    sim = simmod.build(_scenario(tmp_path, body, name="u"))
    np.testing.assert_allclose(sim.loop.tam, tam, atol=6e-4)
    np.testing.assert_allclose(
        res.tau_applied, res.thrust @ sim.loop.tam.T, rtol=0, atol=1e-12 * F_FWD
    )


def test_failed_t200_delivers_nothing_and_the_rest_reallocate(tmp_path):
    body = (
        'duration = 1.0\n[[plant.faults]]\nthruster = "thruster_2"\nat = 0.3\nkind = "off"\n'
        '[[plant.faults]]\nthruster = 5\nat = 0.3\nkind = "efficiency"\nvalue = 0.5\n'
        "[reference]\nsetpoint = [0, 0, 5, 0, 0, 0]\n"
        '[controller]\nname = "open_loop"\n[controller.params]\n'
        "wrench = [[0, 20, 10, -5, 0, 0, 1]]\n"
    )
    res = simmod.run(_scenario(tmp_path, body))
    after = res.t > 0.3 + 1e-9
    assert np.all(res.thrust[after, 1] == 0.0)
    # re-allocated with thruster_2 gone and thruster_6 at half efficiency: once K(s) has settled
    # the wrench is the requested one again
    np.testing.assert_allclose(res.tau_applied[-1], [20, 10, -5, 0, 0, 1], atol=1e-3)


def test_compiled_and_python_engines_agree_on_the_t200_loop(tmp_path):
    """(Without a fault: after one, the allocation's box QP solves a system of condition ≈ 1e12 and
    the two engines' thrusts differ in the TAM's null space, ≈ 1e-4 relative, on either vehicle.)"""
    body = (
        "duration = 2.0\nseed = 3\n[plant.current]\nvelocity = [-0.1414, -0.1414, 0.0]\n"
        "[plant.sensors]\nposition_std = 0.001\n"
        "[reference]\nsetpoint = [0.3, -0.2, 5.2, 0, 0, 20]\n"
        '[controller]\nname = "pid"\npreset = "default"\n'
    )
    scn = _scenario(tmp_path, body)
    a = simmod.run(scn, engine="compiled")
    b = simmod.run(scn, engine="python")
    assert a.status == b.status == "ok"
    for name, arr in a.arrays().items():
        np.testing.assert_allclose(arr, b.arrays()[name], rtol=0, atol=1e-12, err_msg=name)


def test_linear_thrusters_do_not_take_the_t200_path():
    scn = load_scenario(ROOT / "scenarios" / "paper_case.toml", ["output.compare={}"])
    sim = simmod.build(scn)
    assert sim.loop.I[L.I_T200] == 0
    assert not sim.loop.VN[L.N_MODEL].any()
