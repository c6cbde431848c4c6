"""The leaderboard as it is shown: markdown tables, the health and estimate notes, the heat map
(``leaderboard.md``, ``leaderboard.png``) and the lines of the cells whose health warns."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from uvdp_mj.simulation.metrics import NEES_LIMIT
from uvdp_mj.studies.specs import row_label, spec_label


def format_leaderboard(board: dict) -> str:
    """Markdown: the ranking per split, then the cells (score, final error, IAE, TV, max thrust).

    With observers (``board["observers"]``) the ranking has an observer column and its rows are
    controller × observer pairs; with navigation cells both tables show the estimate's health."""

    def f(v, fmt="{:.3g}"):
        return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)

    def score(v):
        return "∞ (diverged)" if v == math.inf else f(v)

    paired = "observers" in board
    nav = any(r.get("estimate") for r in board["rows"])
    out = [f"Score: {board['definition']}", ""]
    for split, table in board["ranking"].items():
        head = "| rank | controller | " + ("observer | " if paired else "")
        head += "aggregate score | diverged | passed [expect] |"
        if nav:
            head += " estimate unhealthy | max est. pos RMS (m) | max NEES mean |"
        out += [f"**{split} split**", "", head, "|---" * (head.count("|") - 1) + "|"]
        for k, t in enumerate(table, 1):
            line = f"| {k} | {t['controller']} | "
            if paired:
                line += f"{t.get('observer') or OWN_OBSERVER} | "
            line += (f"{score(t['aggregate_score'])} | {t['diverged']}/{t['scenarios']} | "
                     + ("— |" if t.get("passed") is None else f"{t['passed']}/{t['scenarios']} |"))  # fmt: skip
            if nav:
                line += _estimate_rank_md(t)
            out.append(line)
        out.append("")
    for s in board.get("skipped", []):
        out.append(f"Skipped: `{Path(s['file']).name}`: {s['reason']}.")
    if board.get("skipped"):
        out.append("")
    head = "| scenario | split | controller | " + ("observer | " if paired else "")
    head += (
        "status | passed | score | watch circle p95 (m) | heading band p95 (deg) "
        "| final \\|e_pos\\| last sample (m) | IAE pos (m·s) | IAE att, actuated (deg·s) "
        "| thrust TV (N) | max \\|u\\| (N) | chatter index | saturated (%) | within tolerance |"
    )
    if nav:
        head += " est. pos RMS x, y, z (m) | NEES mean | sensors: rejected by the gate |"
    out += [head, "|---" * (head.count("|") - head.count("\\|") - 1) + "|"]
    for r in sorted(board["rows"], key=lambda r: (str(r["split"]), r["scenario"])):
        fe = [math.nan if v is None else v for v in r["final_pose_error"]]
        iae = [math.nan if v is None else v for v in r["iae"]]
        obs = f"{r.get('observer') or OWN_OBSERVER} | " if paired else ""
        ss = r.get("steady_state") or {}
        wc = (ss.get("watch_circle") or {}).get("p95")
        hb = (ss.get("heading_band") or {}).get("p95")
        passive = set(ss.get("passive_dofs") or [])
        att = [
            v for v, n in zip(iae[3:], ("roll", "pitch", "yaw"), strict=True) if n not in passive
        ]
        passed = "—" if r.get("passed") is None else ("yes" if r["passed"] else "**NO**")
        line = (
            f"| {r['scenario']} | {r['split']} | {spec_label(r['controller'], r['preset'])} "
            f"| {obs}{r['status']} | {passed} | {score(r['score'])} | {f(wc)} | {f(hb)} "
            f"| {f(math.hypot(*fe[:3]))} | {f(sum(iae[:3]))} | {f(sum(att))} "
            f"| {f(r['thrust_tv'])} | {f(r['max_abs_thrust'], '{:.0f}')} | {_health_md(r)} |"
        )
        if nav:
            line += _estimate_cell_md(r.get("estimate"))
        out.append(line)
    out += ["", HEALTH_NOTE]
    if nav:
        out += ["", ESTIMATE_NOTE]
    return "\n".join(out) + "\n"


#: how a board shows the anchor's observer (it runs each scenario as written)
OWN_OBSERVER = "(scenario's)"
ESTIMATE_NOTE = (
    "Estimate (navigation cells: each run's health.estimate, the observer's, not the controller's; "
    "the scores stay on the truth): est. pos RMS = RMS of η̂ − η per axis over the run's control "
    "steps; NEES mean = the mean of the EKF's 9-state NEES over the same steps (≈ 9 when "
    f"consistent; **bold** above {NEES_LIMIT:g}, the χ²(9) 99.9 % quantile: overconfident, the "
    "estimate is unhealthy); — for truth and passive (no NEES); sensors: samples refused by the "
    "observer's χ² gate / received, per sensor (health.estimate.sensors; **bold** above 10 %)."
)


def _estimate_cell_md(e: dict | None) -> str:
    if not e:
        return " — | — | — |"
    rms = ", ".join("—" if v is None else f"{v:.3g}" for v in e["position_rms"])
    n = e.get("nees_mean")
    nees = "—" if n is None else f"{n:.3g}"
    if e.get("unhealthy"):
        nees = f"**{nees}**"
    return f" {rms} | {nees} | {rejected_cell(e.get('sensors'), bold='**')} |"


def rejected_cell(sensors: dict | None, bold: str = "") -> str:
    """``dvl 484/901 (54 %), ahrs 3/1001`` (rejected / received per sensor with a rejection; a
    share above metrics.REJECTED_WARN_SHARE between ``bold`` marks); ``none`` or —."""
    from uvdp_mj.simulation.metrics import REJECTED_WARN_SHARE

    if not sensors:
        return "—"
    parts = []
    for name, v in sensors.items():
        if not v.get("rejected"):
            continue
        sh = v.get("rejected_share") or 0.0
        t = f"{name} {v['rejected']}/{v['received']} ({100 * sh:.0f} %)"
        parts.append(f"{bold}{t}{bold}" if sh > REJECTED_WARN_SHARE else t)
    return ", ".join(parts) or "none"


def _estimate_rank_md(t: dict) -> str:
    if "estimate_cells" not in t:
        return " — | — | — |"
    r, n = t.get("estimate_position_rms_max"), t.get("nees_mean_max")
    bad = f"{t['estimate_unhealthy']}/{t['estimate_cells']}"
    if t["estimate_unhealthy"]:
        bad = f"**{bad}**"
    return (f" {bad} | {'—' if r is None else f'{r:.3g}'} "
            f"| {'—' if n is None else f'{n:.3g}'} |")  # fmt: skip


HEALTH_NOTE = (
    "passed: the scenario's [expect] limits, held to every controller and observer (a passive DOF "
    "is never judged). Watch circle p95 / heading band p95: the 95th percentile of the horizontal "
    "distance from the set-point and of |heading error| over the steady state (after the "
    "transient, every physics step). Health (uvdp_mj.simulation.metrics): chatter index = thrust "
    "total variation over that of its low-passed copy (**bold**: chatter); saturated = share of "
    "the time after the transient with a thruster at a limit (**bold**: sustained); within "
    "tolerance = final error of the actuated DOFs within the vehicle- and step-derived tolerance "
    "(+ 3σ of the estimate on an observer)."
)


def _health_md(row: dict) -> str:
    """The three health cells of a leaderboard row (markdown; — when the row has no health)."""
    from uvdp_mj.simulation.metrics import SATURATION_WARN_SHARE

    h = row.get("health") or {}
    if not h:
        return "— | — | —"
    idx = h.get("chatter_index")
    chat = "—" if idx is None else f"{idx:.3g}"
    if h.get("chatter"):
        chat = f"**{chat}**"
    sh = h.get("saturation_share")
    sat = "—" if sh is None else f"{100 * sh:.1f}"
    if sh is not None and sh > SATURATION_WARN_SHARE:
        sat = f"**{sat}**"
    return f"{chat} | {sat} | {'yes' if h.get('within_tolerance') else 'no'}"


def unhealthy_lines(board: dict) -> list[str]:
    """One line per leaderboard cell whose health warns (chatter, sustained saturation, an
    unhealthy estimate)."""
    from uvdp_mj.simulation.metrics import health_warnings

    out = []
    for r in sorted(board["rows"], key=lambda r: (str(r["split"]), r["scenario"])):
        for w in health_warnings(r.get("health") or {}):  # an unhealthy estimate among them
            out.append(f"{r['scenario']} {row_label(r)}: {w}")
    return out


def leaderboard_figure(board: dict, path: Path) -> Path:
    """A scenario × controller heat map of log₂(cell score) (0 = the anchor; ✗ = diverged)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = board["rows"]
    scen = sorted({(str(r["split"]), r["scenario"]) for r in rows})
    ctrls = sorted({row_label(r) for r in rows})
    Z = np.full((len(scen), len(ctrls)), np.nan)
    for r in rows:
        i = scen.index((str(r["split"]), r["scenario"]))
        j = ctrls.index(row_label(r))
        Z[i, j] = math.log2(r["score"]) if math.isfinite(r["score"]) else np.nan
    ylabels = [f"{s} ({sp})" for sp, s in scen]
    # sized by its rows, columns and label lengths (inches; ≈ 0.075 in per character at 9 pt), with
    # a floor so that a 1 × 2 board still has room for its title, labels and colour bar
    char = 0.075
    label_w = char * max(len(t) for t in ylabels)
    longest = char * max(len(c) for c in ctrls)
    label_h = longest * 0.72 + 0.35  # the column labels, at 45°
    col_w = max(1.1, longest * 0.72 + 0.2)  # a column at least as wide as its slanted label
    width = max(7.0, label_w + col_w * len(ctrls) + 2.2)
    height = max(3.6, 0.45 * len(scen) + label_h + 1.3)
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")
    lim = max(1.0, float(np.nanmax(np.abs(Z)))) if np.any(np.isfinite(Z)) else 1.0
    im = ax.imshow(Z, cmap="RdYlGn_r", vmin=-lim, vmax=lim, aspect="auto")
    for i in range(len(scen)):
        for j in range(len(ctrls)):
            txt = "✗ diverged" if np.isnan(Z[i, j]) else f"{2 ** Z[i, j]:.2f}"
            dark = np.isfinite(Z[i, j]) and abs(Z[i, j]) > 0.6 * lim  # the colour map's ends
            ax.text(j, i, txt, ha="center", va="center", fontsize=9,
                    color="white" if dark else "black")  # fmt: skip
    ax.set_xticks(range(len(ctrls)), ctrls, rotation=45, ha="right", fontsize=9)
    ax.set_yticks(range(len(scen)), ylabels, fontsize=9)
    fig.colorbar(im, ax=ax, label="log₂ score", shrink=min(1.0, 0.35 + 0.15 * len(scen)))
    ax.set_title(
        "Score per cell relative to ctpid:default\n(watch circle p95 when holding station, "
        "IAE when tracking;\nlower is better; 1 = the anchor)",
        fontsize=10,
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
