"""Issue 21 item 4: ``uvdp suite``/``uvdp compare --observers`` — the controller × observer board.

The override is checked against independent paths: the truth observer through the override equals
the same scenario with its ``[navigation]`` removed (the controller sees the true state either
way), and the EKF's noisy estimate reaches the thrusters (more thrust total variation than on the
truth, as the navigation tutorial measured on the RexROV at 100 m).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.interfaces import cli
from uvdp_mj.studies import cells as study_cells
from uvdp_mj.studies import study

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "scenarios" / "suite"
NAV = SUITE / "nav_rexrov_usbl.toml"
TANK = SUITE / "nav_bluerov2_tank.toml"
CALM = SUITE / "calm_station_keeping.toml"
SHORT = ["scenario.duration=5.0"]


def test_parse_observers():
    assert study.parse_observers(None) is None
    assert study.parse_observers(" truth, ekf ,passive") == ["truth", "ekf", "passive"]
    for text, words in [
        ("", "at least one"),
        ("truth,kalman", "unknown observer 'kalman'"),
        ("pkg.mod:Obs", "plug-in"),
        ("ekf,ekf", "given twice"),
    ]:
        with pytest.raises(UvdpInputError, match="--observers") as exc:
            study.parse_observers(text)
        assert words in str(exc.value), text


def test_pair_label_is_the_board_key():
    assert study.pair_label("pid", "tuned", "ekf") == "pid:tuned @ ekf"
    assert study.pair_label("pid", None) == "pid"
    row = {"controller": "drfnn", "preset": "robust", "observer": "truth"}
    assert study.row_label(row) == "drfnn:robust @ truth"
    assert study.row_label({"controller": "ctpid", "preset": "default"}) == "ctpid:default"


def test_the_override_sets_the_observer_and_drops_the_others_params():
    own = study.derive(TANK, "pid", "default", SHORT, "ekf")  # the file's own observer
    assert own.navigation.observer == "ekf" and own.navigation.params  # its initial_std kept
    other = study.derive(TANK, "pid", "default", SHORT, "truth")
    assert other.navigation.observer == "truth" and other.navigation.params == {}
    assert len(other.navigation.sensors) == len(own.navigation.sensors) == 4
    assert study.derive(NAV, "pid", "default", SHORT, "passive").navigation.observer == "passive"
    # the observer's own checks still apply: the tank has no position fix for the passive one
    with pytest.raises(UvdpInputError, match="passive needs a pose measurement"):
        study.derive(TANK, "pid", "default", SHORT, "passive")
    with pytest.raises(UvdpInputError) as exc:
        study.derive(CALM, "pid", "default", SHORT, "ekf")
    assert str(CALM) in str(exc.value) and "navigation.sensors" in str(exc.value)


def _fake_cell(path, name, preset, sets=None, scale=None, observer=None):
    """A leaderboard row without a simulation: IAE from a fixed table (the board's arithmetic)."""
    iae = {"ctpid": 1.0, "pid": 2.0, "smc": 4.0}[name] * (1.5 if observer == "ekf" else 1.0)
    # the estimate as run_cell gives it: the summary's health.estimate, also in the row's health
    est = {"position_rms": [0.1 if observer == "ekf" else 0.0] * 3,
           "nees_mean": 40.0 if observer == "ekf" else None,
           "unhealthy": observer == "ekf", "reason": "NEES mean 40 > 27.9"}  # fmt: skip
    row = {
        "scenario": Path(path).stem,
        "file": str(path),
        "controller": name,
        "preset": preset,
        "split": "test",
        "status": "finished",
        "run_status": "ok",
        "diverged_at": None,
        "final_pose_error": [0.0] * 6,
        "iae": [iae] * 6,
        "rms_error": [0.0] * 6,
        "settling_time": [0.0] * 6,
        "thrust_tv": 1.0,
        "max_abs_thrust": 1.0,
        "health": {"estimate": est},
        "estimate": est,
    }  # fmt: skip (as run_cell: the summary's)
    if observer is not None:
        row["observer"] = observer
    return row


def test_the_board_is_every_spec_times_every_observer(monkeypatch, tmp_path):
    """specs × observers cells plus one anchor per scenario (as written), ranked by pair; a
    scenario without sensors is skipped for every pair, with its reason on the board."""
    import shutil

    for f in (NAV, TANK, CALM):
        shutil.copy(f, tmp_path)
    files = sorted(tmp_path.glob("*.toml"))
    monkeypatch.setattr(study_cells, "_run_cell_job", lambda job: _fake_cell(*job))
    monkeypatch.setenv(study.CACHE_ENV, str(tmp_path / "cache"))
    specs = [("pid", "default"), ("smc", "default")]
    board = study.run_suite(files, specs, observers=["truth", "ekf"], sets=SHORT, cache=False)
    cells = {(Path(r["file"]).stem, r["controller"], r.get("observer")) for r in board["rows"]}
    nav = {"nav_rexrov_usbl", "nav_bluerov2_tank"}
    assert cells == {(s, c, o) for s in nav for c in ("pid", "smc") for o in ("truth", "ekf")} | {
        (s, "ctpid", None) for s in nav
    }
    assert [Path(s["file"]).stem for s in board["skipped"]] == ["calm_station_keeping"]
    assert "navigation.sensors" in board["skipped"][0]["reason"]
    table = board["ranking"]["test"]
    labels = [t["controller"] for t in table]
    # the geometric means of the fake IAE ratios: 1 (anchor), 2, 3, 4, 6
    assert labels == ["ctpid:default", "pid:default @ truth", "pid:default @ ekf",
                      "smc:default @ truth", "smc:default @ ekf"]  # fmt: skip
    scores = [t["aggregate_score"] for t in table]
    assert scores == pytest.approx([1.0, 2.0, 3.0, 4.0, 6.0], rel=1e-12)
    by = {t["controller"]: t for t in table}
    assert by["pid:default @ ekf"]["observer"] == "ekf" and by["ctpid:default"]["observer"] is None
    assert by["pid:default @ ekf"]["estimate_unhealthy"] == 2
    assert by["pid:default @ truth"]["estimate_unhealthy"] == 0
    md = study.format_leaderboard(board)
    assert "| rank | controller | observer | aggregate score |" in md
    assert "| 3 | pid:default @ ekf | ekf | 3 | 0/2 | — | **2/2** |" in md  # no verdict: —
    assert "Skipped: `calm_station_keeping.toml`" in md
    # one line per unhealthy cell (the four ekf cells), in the run's own warning words
    lines = [ln for ln in study.unhealthy_lines(board)
             if "observer's estimate is unhealthy" in ln and "NEES mean" in ln]  # fmt: skip
    assert len(lines) == 4 and sum("pid:default @ ekf" in ln for ln in lines) == 2
    assert sum("smc:default @ ekf" in ln for ln in lines) == 2
    # without observers: the controller board as before (no observer key, no pair labels)
    plain = study.run_suite(files[:1], specs, sets=SHORT, cache=False)
    assert all("observer" not in r for r in plain["rows"]) and "skipped" not in plain
    assert "@" not in " ".join(t["controller"] for t in plain["ranking"]["test"])


def _without_navigation(src: Path, dst: Path) -> Path:
    """A copy of a suite file with its [navigation] tables cut (they sit before [reference])."""
    text = src.read_text()
    a, b = text.index("[navigation]"), text.index("[reference]")
    dst.write_text(text[:a] + text[b:])
    return dst


def test_the_observer_reaches_the_controller(tmp_path):
    """truth via the override = the scenario without [navigation] (same metrics to round-off);
    the EKF's estimate makes the same controller's thrust TV several times larger (the tutorial's
    RexROV at 100 m: 6.96e4 against 1.51e3 N over 60 s; here 1.12e4 against 439 N over 5 s)."""
    # on station from the start: the recovery's thrust activity would be the same on either
    sets = [*SHORT, "vehicle.initial_pose=[0, 0, 100, 0, 0, 0]"]
    truth = study.run_cell(str(NAV), "pid", "default", sets, None, "truth")
    plain = study.run_cell(str(_without_navigation(NAV, tmp_path / "plain.toml")), "pid",
                           "default", sets)  # fmt: skip
    for key in ("iae", "final_pose_error", "rms_error"):
        assert truth[key] == pytest.approx(plain[key], rel=1e-9, abs=1e-12), key
    assert truth["thrust_tv"] == pytest.approx(plain["thrust_tv"], rel=1e-9)
    assert truth["estimate"]["position_rms"] == [0.0, 0.0, 0.0]
    ekf = study.run_cell(str(NAV), "pid", "default", sets, None, "ekf")
    assert ekf["observer"] == "ekf" and ekf["run_status"] == "ok"
    assert ekf["thrust_tv"] > 3.0 * truth["thrust_tv"], (ekf["thrust_tv"], truth["thrust_tv"])
    # the EKF's estimate is off by centimetres to decimetres (USBL 0.5 m at 1 Hz), and consistent
    rms = ekf["estimate"]["position_rms"]
    assert all(1e-4 < v < 0.5 for v in rms), rms
    assert 0.0 < ekf["estimate"]["nees_mean"] < study.NEES_LIMIT


def test_observers_on_a_scenario_without_sensors_is_an_input_error(tmp_path, capsys):
    """compare: exit 2, one line naming the file and navigation.sensors, nothing written; suite:
    the same when no selected scenario has sensors."""
    out = tmp_path / "cmp"
    argv = ["compare", str(CALM), "--controllers", "pid:default", "--observers", "truth,ekf",
            "--out", str(out), "--no-rerun", "--no-plots"]  # fmt: skip
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(CALM) in err[0] and "navigation.sensors" in err[0], err
    assert not out.exists()
    out = tmp_path / "board"
    argv = ["suite", str(SUITE), "--scenarios", "calm_station_keeping", "--controllers",
            "pid:default", "--observers", "ekf", "--out", str(out)]  # fmt: skip
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "navigation.sensors" in err[0] and not out.exists(), err
    assert cli.main(["suite", "--controllers", "pid", "--observers", "kalman"]) == 2
    assert "--observers: unknown observer 'kalman'" in capsys.readouterr().err


def test_uvdp_compare_with_observers(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["compare", str(NAV), "--controllers", "pid:default", "--observers", "truth,ekf",
            "--out", str(out), "--no-rerun", "--no-plots", "--set", "scenario.duration=3.0"]  # fmt: skip
    assert cli.main(argv) in (0, 1)
    doc = json.loads((out / "compare.json").read_text())
    assert doc["controllers"] == ["pid:default @ truth", "pid:default @ ekf"]
    rows = {r["controller"]: r for r in doc["rows"]}
    assert rows["pid:default @ ekf"]["observer"] == "ekf"
    assert rows["pid:default @ ekf"]["estimate"]["nees_mean"] > 0
    assert rows["pid:default @ truth"]["estimate"]["position_rms"] == [0.0, 0.0, 0.0]
    assert (out / "pid_default@ekf" / "summary.json").is_file()
    assert math.isfinite(rows["pid:default @ ekf"]["thrust_tv"])
    assert "NEES mean" in capsys.readouterr().out


def test_uvdp_suite_with_observers_skips_the_scenarios_without_sensors(tmp_path, capsys):
    import shutil

    folder = tmp_path / "suite"
    folder.mkdir()
    for f in (NAV, CALM):
        shutil.copy(f, folder)  # models by name: a copied folder runs as it is
    out = tmp_path / "board"
    argv = ["suite", str(folder), "--controllers", "pid:default", "--observers", "truth,ekf",
            "--out", str(out), "--no-cache", "--set", "scenario.duration=2.0"]  # fmt: skip
    assert cli.main(argv) == 0
    io = capsys.readouterr()
    assert f"uvdp: skipped {folder / CALM.name}: no navigation.sensors" in io.err
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["observers"] == ["truth", "ekf"]
    assert {r["scenario"] for r in board["rows"]} == {"suite_nav_rexrov_usbl"}
    assert {t["controller"] for t in board["ranking"]["test"]} == {
        "pid:default @ truth", "pid:default @ ekf", "ctpid:default"
    }  # fmt: skip
    assert "pid:default @ ekf" in io.out
    md = (out / "leaderboard.md").read_text()
    assert "| suite_nav_rexrov_usbl | test | pid:default | ekf | finished |" in md


def test_estimate_health_against_a_known_error():
    """A constant offset (3, 4, 0) cm and a sinusoid of amplitude a (RMS a/√2) at the control
    steps of a synthetic run, summed as the loop sums them (``loop.estimate_accumulate``) into
    what the board's cells carry (the summary's ``health.estimate``); NEES 9 (consistent) or 40
    (overconfident); the truth observer has no NEES."""
    import numpy as np

    from uvdp_mj.simulation.metrics import estimate_health

    t = np.arange(1000) * 0.01  # 10 s of control steps at 100 Hz: 10 whole periods of 1 Hz
    err = np.zeros((t.size, 6))
    err[:, 0], err[:, 1] = 0.03, 0.04
    err[:, 2] = 0.1 * np.sin(2 * np.pi * t)

    def acc(nees):
        ekf = bool(np.any(nees != 0.0))  # only the EKF's NEES is accumulated
        return {"estimate_steps": t.size, "estimate_sse": np.sum(err**2, axis=0).tolist(),
                "nees_sum": float(np.sum(nees)) if ekf else 0.0,
                "nees_steps": t.size if ekf else 0, "nees_not_finite": 0}  # fmt: skip

    e = estimate_health(acc(np.full(t.size, 9.0)))
    assert e["position_rms"] == pytest.approx([0.03, 0.04, 0.1 / math.sqrt(2)], rel=1e-3)
    assert e["nees_mean"] == pytest.approx(9.0) and not e["unhealthy"] and e["steps"] == t.size
    bad = estimate_health(acc(np.full(t.size, 40.0)))
    assert bad["unhealthy"] and "NEES mean 40" in bad["reason"]
    assert estimate_health(acc(np.zeros(t.size)))["nees_mean"] is None  # truth: NEES ≡ 0


def test_a_paired_anchor_is_not_cached_as_the_anchor(monkeypatch, tmp_path):
    """``ctpid:default @ truth`` is a cell like any other: only the scenario-as-written anchor
    row is kept in the anchor cache."""
    monkeypatch.setenv(study.CACHE_ENV, str(tmp_path))
    row = {"controller": "ctpid", "preset": "default", "run_status": "ok", "file": "f"}
    study.keep_anchor({**row, "observer": "truth"}, {"f": "k1"})
    assert not (tmp_path / "cells" / "k1.json").exists()
    study.keep_anchor(row, {"f": "k1"})
    assert (tmp_path / "cells" / "k1.json").exists()
