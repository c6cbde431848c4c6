"""tools/harbour.py (issue 29, "Done when"): the harbour case holds with every recommended preset on
3 seeds. The bars are checked against hand-built rows (fast); the whole case — 4 presets × 3
seeds, 120 s each on the EKF — is a slow test (≈ 2 min), and ``make harbour`` writes its table."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("harbour", ROOT / "tools" / "harbour.py")
harbour = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(harbour)


def _row(**kw):
    r = dict(preset="pid:default", seed=0, observer="ekf", status="ok", hrms=0.05, watch_p95=0.1,
             final_h=0.02, depth=0.001, yaw=0.5, saturation=0.0, chatter=3.0, thrust_tv=100.0,
             max_u=5.0)  # fmt: skip
    r.update(kw)
    return r


@pytest.mark.parametrize(
    "kw, word",
    [
        (dict(hrms=0.151), "RMS"),
        (dict(final_h=0.26), "final"),
        (dict(depth=-0.11), "depth"),
        (dict(yaw=-3.1), "yaw"),
        (dict(saturation=0.051), "saturation"),
        (dict(chatter=30.5), "chatter"),
    ],
)
def test_each_bar_by_hand(kw, word):
    assert harbour.misses(_row()) == []
    m = harbour.misses(_row(**kw))
    assert len(m) == 1 and m[0].startswith(word)
    edge = {k: (0.15, 0.25, 0.1, 3.0, 0.05, 30.0)[i] for i, k in enumerate(
        ("hrms", "final_h", "depth", "yaw", "saturation", "chatter"))}  # fmt: skip
    assert harbour.misses(_row(**edge)) == []  # the bars are inclusive


def test_the_table_reports_the_tv_ratio():
    rows = [_row(thrust_tv=1500.0), _row(observer="truth", thrust_tv=100.0)]
    text = harbour.table(rows, "python tools/harbour.py")
    assert "15.0×" in text and "Thrust TV above 10× the truth's: pid:default seed 0 (15×)" in text
    assert "**1 of 1 rows hold every bar.**" in text


@pytest.mark.slow
@pytest.mark.parametrize("preset", harbour.PRESETS)
def test_the_harbour_case_holds_on_three_seeds(preset):
    for seed in (0, 1, 2):
        r = harbour.run_one(preset, seed, "ekf", 120.0)
        assert r["status"] in ("ok", "finished"), r
        assert harbour.misses(r) == [], (preset, seed, harbour.misses(r))
