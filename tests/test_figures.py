"""Compare figures that answer the question (issue 30 item 6): every run under its row's label,
Figs. 10, 11 and 13 overlaid, the thrust panel scaled to the thrusts, faults and waypoint
switches marked on every time axis. Synthetic Results (tests/conftest.make_result): no loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import Analytic, make_result

pytest.importorskip("matplotlib")

from uvdp_mj.interfaces import figures  # noqa: E402

LABELS = ("pid:default", "smc:default", "drfnn:robust")
FAULT_AT, DETECT_AFTER, SWITCH_AT = 8.0, 2.0, 12.0


def _run(i: int):
    r = make_result(Analytic(tau=(2.0, 4.0, 1.0)[i], duration=20.0))
    n = len(r.t)
    r.controller = LABELS[i].split(":")[0]
    r.thrust[:] = 5.0 * np.sin(0.5 * r.t[:, None] + np.arange(r.thrust.shape[1])) * (i + 1) / 3
    r.setpoint[r.t >= SWITCH_AT, 0] += 1.0  # a waypoint switch at 12 s
    r.eta_hat = r.eta + 0.01 * (i + 1) * np.sin(r.t)[:, None]
    r.nu_hat = r.nu.copy()
    r.estimate_std = np.full((n, 12), 0.02 * (i + 1))
    r.nees = np.full(n, 9.0)
    r.tether_shape = np.tile(np.linspace(0.0, 1.0, 15), (n, 1)) * (i + 1)
    r.tether_tension = np.c_[np.sin(r.t), np.cos(r.t), np.full(n, i + 1.0)]
    return r


VEHICLE = {"thrust_limits": [(-40.2, 51.5)] * 8,
           "faults": [(FAULT_AT, "thruster_4", "off", DETECT_AFTER)]}  # fmt: skip


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """The Figures write_figures draws for a three-run compare, by file name (nothing saved;
    drawn once for the module)."""
    out = {}

    def keep(fig, path):
        out[Path(path).name] = fig
        return Path(path)

    orig, figures._save = figures._save, keep
    try:
        runs = [_run(i) for i in range(3)]
        figures.write_figures(runs[0], tmp_path_factory.mktemp("figs"),
                              compare=dict(zip(LABELS[1:], runs[1:], strict=True)),
                              vehicle=VEHICLE, label=LABELS[0])  # fmt: skip
    finally:
        figures._save = orig
    return out


def test_run_events_are_the_faults_their_detection_and_the_waypoint_switches():
    r = _run(0)
    h = r.t[1] - r.t[0]
    ev = figures.run_events(r, VEHICLE)
    assert [(k, round(t, 9)) for t, k, _ in ev] == [
        ("fault", FAULT_AT), ("detected", FAULT_AT + DETECT_AFTER), ("waypoint", SWITCH_AT)
    ]  # fmt: skip
    # the switch is the first recorded row holding the new y_d: within one record interval
    assert SWITCH_AT <= ev[2][0] < SWITCH_AT + h + 1e-12
    # no detection line for an instant (0) or never (inf) detected fault; none after the run
    faults = [(3.0, "t1", "off", 0.0), (4.0, "t2", "stuck", np.inf), (30.0, "t3", "off"),
              (5.0, "t4", "off")]  # fmt: skip
    kinds = [(k, t) for t, k, _ in figures.run_events(r, {"faults": faults}) if k != "waypoint"]
    assert kinds == [("fault", 3.0), ("fault", 4.0), ("fault", 5.0)]


def test_thrust_axis_is_scaled_to_the_thrusts_not_the_limit():
    five = [5.0 * np.sin(np.linspace(0, 6, 100))]
    (lo, hi), drawn, off = figures.thrust_axis_limits(five, [-40.2, 51.5])
    assert drawn == [] and off == [-40.2, 51.5]
    assert -6.0 < lo < -5.0 and 5.0 < hi < 6.0  # 8 % of the 10 N range either side
    # thrusts near the limit: the limits are drawn and the axis reaches them
    near = [45.0 * np.sin(np.linspace(0, 6, 100))]
    (lo, hi), drawn, off = figures.thrust_axis_limits(near, [-40.2, 51.5])
    assert drawn == [-40.2, 51.5] and off == [] and lo < -40.2 and hi > 51.5


def test_fig8_thrust_panel_of_5_newton_thrusts_is_not_flat(drawn):
    ax = drawn["fig8_inputs.png"].axes[6]
    lo, hi = ax.get_ylim()
    assert hi - lo < 12.0, (lo, hi)  # the thrusts (±5 N) fill the panel; ±50 N would be 100+
    assert any("off this scale" in t.get_text() for t in ax.texts)


@pytest.mark.parametrize("name", ["fig6_pose.png", "fig7_z.png", "fig8_inputs.png",
                                  "fig5_trajectory3d.png"])  # fmt: skip
def test_every_run_is_named_by_its_row_label(drawn, name):
    labels = {ln.get_label() for ax in drawn[name].axes for ln in ax.get_lines()}
    for lab in LABELS:
        assert any(lab in x for x in labels), (name, lab, labels)
    assert not any("(pid)" in x or x == "pid" for x in labels), labels


@pytest.mark.parametrize("name", ["fig10_tether.png", "fig11_estimation_error.png",
                                  "fig13_control_error.png"])  # fmt: skip
def test_figs_10_11_13_overlay_every_controller(drawn, name):
    fig = drawn[name]
    labels = [ln.get_label() for ax in fig.axes for ln in ax.get_lines()]
    for lab in LABELS:
        assert any(f"({lab})" in x or x.startswith(lab) for x in labels), (name, lab)
    assert all(lab in fig._suptitle.get_text() for lab in LABELS), fig._suptitle.get_text()
    # each run's own data: the third run's η̂ − η (3 × 0.01 sin t) is drawn in Fig. 11
    if name == "fig11_estimation_error.png":
        ln = next(x for x in fig.axes[0].get_lines() if x.get_label() == "η̂ − η (drfnn:robust)")
        np.testing.assert_allclose(ln.get_ydata(), 0.03 * np.sin(ln.get_xdata()), atol=1e-12)


def _vertical_lines_at(ax) -> set[float]:
    return {round(float(ln.get_xdata()[0]), 6) for ln in ax.get_lines()
            if len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]}  # fmt: skip


@pytest.mark.parametrize("name", ["fig4_reference.png", "fig6_pose.png", "fig7_z.png",
                                  "fig8_inputs.png", "fig10_tether.png",
                                  "fig11_estimation_error.png", "fig13_control_error.png"])  # fmt: skip
def test_faults_and_switches_are_marked_on_every_time_axis(drawn, name):
    fig = drawn[name]
    time_axes = [ax for ax in fig.axes if ax.get_xlim()[1] > 15.0 and ax.name == "rectilinear"]
    if name == "fig10_tether.png":  # the shape panels are space, not time
        time_axes = [fig.axes[2]]
    assert time_axes
    for ax in time_axes:
        at = _vertical_lines_at(ax)
        assert {FAULT_AT, FAULT_AT + DETECT_AFTER} <= at, (name, at)
        assert any(SWITCH_AT <= x < SWITCH_AT + 0.02 for x in at), (name, at)


def test_a_single_run_keeps_its_look():
    """One run: Fig. 11's band and error in C0/C3 with the plain labels, the title naming the
    controller (it did not say which before)."""
    got = {}
    orig = figures._save
    try:
        figures._save = lambda f, p: got.setdefault(Path(p).name, f) and Path(p)
        figures.fig_estimation_error(_run(0), Path("fig11.png"))
    finally:
        figures._save = orig
    fig = got["fig11.png"]
    assert [ln.get_label() for ln in fig.axes[0].get_lines()][0] == "η̂ − η"
    assert "pid" in fig._suptitle.get_text()
