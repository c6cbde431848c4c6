"""Equal-budget tuning of a controller's search space on the train split (``uvdp tune``).

**Tuning** (``tune``): Optuna's TPE sampler, seeded; the first trial is the starting parameters
(every multiplier 1: the preset as shipped). A trial samples the multipliers of the controller's
``search_space`` (``uvdp_mj.control.controller.Search``: multipliers of the preset's values, so
the result is a vehicle-aware rule again), runs every scenario of the train split and scores the
suite aggregate (``uvdp_mj.studies.scores``; ∞ → 1e6 for Optuna). Trials run one after another
(the sampler's sequence, hence the result, does not depend on ``workers``); the scenarios of a
trial run in parallel.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from uvdp_mj.core.errors import UvdpInputError
from uvdp_mj.studies import cells
from uvdp_mj.studies.jobs import map_jobs, process_pool
from uvdp_mj.studies.scores import SCORE_DEFINITION, aggregate_score, cell_score
from uvdp_mj.studies.specs import derive, spec_label

#: what Optuna is told for a diverged (∞) objective
WORST = 1e6


def tune(
    files: list[Path],
    name: str,
    preset: str | None,
    *,
    trials: int,
    seed: int,
    workers: int = 1,
    scheduler: str | None = None,
    sets=None,
    progress: Callable[[int, int, float, float], None] | None = None,
    cache: bool = True,
) -> dict:
    """Equal-budget tuning (module docstring): trials, the best point, and the anchor rows.

    preset: the starting preset (trial 0); None: the controller's ``default`` preset if it has
    one (``default_preset``), else its Params defaults."""
    try:
        import optuna  # noqa: F401  (checked here, used in _tune)
    except ImportError:
        raise UvdpInputError("uvdp tune needs Optuna: pip install 'uvdp-mj[tune]'") from None
    from uvdp_mj.control.controller import get_controller_class

    cls = get_controller_class(name)
    if preset is None:
        preset = default_preset(name)
    space = cls.search_space
    if not space:
        raise UvdpInputError(f"--controller: '{name}' declares no search_space")
    if trials < 1:
        raise UvdpInputError("--trials: must be >= 1")
    for f in files:
        derive(f, name, preset, sets)
    # one pool for every trial: its workers keep the compiled kernels between jobs
    pool = None if scheduler else process_pool(workers)
    try:
        return _tune(files, name, preset, space, trials, seed, workers, scheduler, sets, progress,
                     pool, cache)  # fmt: skip
    finally:
        if pool is not None:
            pool.shutdown()


def _tune(files, name, preset, space, trials, seed, workers, scheduler, sets, progress, pool,
          cache=True):  # fmt: skip
    import optuna

    # the anchor once per scenario (cached across calls: cells.run_anchor_cells)
    anchors = cells.run_anchor_cells(files, sets, workers, scheduler, pool, cache)
    dists = {
        label: optuna.distributions.FloatDistribution(sp.low, sp.high, log=sp.log)
        for label, sp in space.items()
    }
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial({label: 1.0 for label in space})  # the starting parameters
    records, best = [], (math.inf, None)
    for k in range(trials):
        t0 = time.perf_counter()
        trial = study.ask(dists)
        scale = {label: float(trial.params[label]) for label in space}
        jobs = [(str(f), name, preset, sets, scale) for f in files]
        rows = [None] * len(jobs)
        for i, row in map_jobs(cells._run_cell_job, jobs, workers, scheduler, pool):
            rows[i] = row
        scores = [cell_score(r, anchors[r["file"]]) for r in rows]
        obj = aggregate_score(scores)
        study.tell(trial, obj if math.isfinite(obj) else WORST)
        div = sum(r["run_status"] == "diverged" for r in rows)
        records.append(
            {
                "trial": k,
                **{f"scale_{lb}": v for lb, v in scale.items()},
                "objective": obj,
                "status": "ok" if div == 0 else f"diverged {div}/{len(rows)}",
                "wall_time": time.perf_counter() - t0,
            }  # fmt: skip
        )
        if obj < best[0]:
            best = (obj, {"scale": scale, "rows": rows})
        if progress is not None:
            progress(k + 1, trials, obj, best[0])
    return {
        "controller": name,
        "preset": preset,
        "seed": seed,
        "trials": records,
        "best_objective": best[0],
        "start_objective": records[0]["objective"],
        "best": best[1],
        "anchors": anchors,
        "definition": SCORE_DEFINITION,
    }


def default_preset(name: str) -> str | None:
    """The preset ``uvdp tune`` starts from when none is given: the controller's ``default``
    preset if it has one (pid, smc, ctpid), else None (its Params defaults)."""
    from uvdp_mj.control.controller import get_controller_class

    return "default" if "default" in get_controller_class(name).presets else None


def best_toml(result: dict) -> str:
    """``best.toml``: the best multipliers of the preset's vehicle rule (``uvdp_mj.control.tuned``), run
    with ``preset = "tuned:PATH"`` on any vehicle; the gains they resolved to on the first train
    scenario's vehicle are a comment (they hold for that vehicle only)."""
    from uvdp_mj.control import tuned

    best = result["best"]
    params = best["rows"][0]["controller_params"] or {}
    name, base = result["controller"], result["preset"]
    header = [
        f"uvdp tune {spec_label(name, base)}: best of {len(result['trials'])} trials (seed "
        f"{result['seed']}), objective {result['best_objective']:.6g} (start "
        f"{result['start_objective']:.6g}; lower is better, see uvdp_mj/studies/study.py)",
        "",
        f"The result is a vehicle rule: {base or 'the Params defaults'} × the multipliers below",
        "(labels of the controller's search_space). Run it on any vehicle, in a scenario:",
        "  [controller]",
        f'  name = "{name}"',
        '  preset = "tuned:PATH/TO/best.toml"      # relative to the scenario file',
        "or from the command line (absolute or relative to the scenario file):",
        f"  uvdp run SCENARIO --set 'controller.name=\"{name}\"' "
        "--set 'controller.preset=\"tuned:/abs/path/best.toml\"' --set 'controller.params={}'",
        f"  uvdp compare SCENARIO --controllers {spec_label(name, None)}:tuned:PATH,...",
        "",
        f"For information only, on {best['rows'][0].get('scenario', 'the first scenario')}'s "
        "vehicle these resolve to (not to be pasted onto another vehicle):",
    ]
    for k, v in params.items():
        if v is not None:
            header.append(f"  {k} = {_toml_value(v)}")
    return tuned.write_text(name, base, best["scale"], header)


def _toml_value(v: Any) -> str:
    """A parameter as TOML (the one writer, ``uvdp_mj.config.tomlio.toml_value``: strings escaped)."""
    from uvdp_mj.config.tomlio import toml_value

    return toml_value(v, "best.toml: a parameter")


def tune_figure(result: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obj = np.array([t["objective"] for t in result["trials"]], float)
    shown = np.where(np.isfinite(obj), obj, np.nan)
    best = np.minimum.accumulate(np.where(np.isfinite(obj), obj, np.inf))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(np.arange(len(obj)), shown, "o", ms=3, label="trial")
    ax.step(np.arange(len(obj)), np.where(np.isfinite(best), best, np.nan), where="post",
            label="best so far")  # fmt: skip
    ax.set_xlabel("trial")
    ax.set_ylabel("suite score (train split)")
    ax.set_yscale("log")
    ax.set_title(f"uvdp tune {spec_label(result['controller'], result['preset'])}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
