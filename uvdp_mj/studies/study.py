"""Studies: one scenario for another controller, benchmark suites and equal-budget tuning.

``uvdp_mj.interfaces.cli`` only parses and prints; the orchestration is in this package, one module
per concern, and this module keeps every public name of them (importers use ``study.NAME``):

- ``specs``: controller and observer specs, labels, the derive rule (``derive``);
- ``scores``: the derived quantities — a cell's score, the aggregate, the estimate summary;
- ``jobs``: the one runner of independent jobs (in-process, process pool, Dask);
- ``cells``: one cell (``run_cell``) and the anchor's cells, cached (``code_version``, ``cell_key``);
- ``suite``: the suite's files and cells, the leaderboard's scores and ranking (``run_suite``);
- ``board``: the leaderboard shown (markdown, heat map, health lines);
- ``tune``: equal-budget tuning (``tune``, ``best.toml``, the convergence figure).

**The rules**, each written out where it lives: the derive rule (``specs``: a label means what
ran; the scenario's parameters belong to its own controller, its ``[expect]`` limits to the task,
so every row of a compare or a suite is held to them), the observers (``specs``: every spec ×
every observer; a scenario without ``[[navigation.sensors]]`` is refused or skipped), the suite
score (``scores``: against the anchor ``ctpid:default``,

    s = geomean_i( IAE_i / IAE_anchor,i ) · max(1, TV / (10·TV_anchor))     (i over the 6 DOF)

or, on a scenario that holds station, over the watch circle's and the heading band's p95; the
aggregate is the geometric mean over the split, ∞ with any divergence) and the tuning (``tune``:
Optuna's TPE, seeded, trial 0 the preset as shipped, the aggregate above as the objective).
"""

from __future__ import annotations

from uvdp_mj.simulation.metrics import NEES_LIMIT
from uvdp_mj.studies.board import (
    ESTIMATE_NOTE,
    HEALTH_NOTE,
    OWN_OBSERVER,
    _health_md,
    format_leaderboard,
    leaderboard_figure,
    rejected_cell,
    unhealthy_lines,
)
from uvdp_mj.studies.cells import (
    CACHE_ENV,
    PER_DOF,
    _run_cell_job,
    anchor_lookup,
    cache_dir,
    cached_row,
    cell_key,
    code_version,
    keep_anchor,
    run_anchor_cells,
    run_cell,
    store_row,
)
from uvdp_mj.studies.jobs import (
    BLAS_THREAD_VARS,
    map_jobs,
    process_pool,
)
from uvdp_mj.studies.scores import (
    ANCHOR,
    IAE_FLOOR,
    SCORE_DEFINITION,
    STATION_FLOOR,
    TV_ALLOWANCE,
    aggregate_score,
    cell_score,
    estimate_summary,
    station_measures,
)
from uvdp_mj.studies.specs import (
    OWN_SUFFIX,
    derive,
    derive_data,
    derive_overrides,
    has_nav_sensors,
    is_own,
    observe_data,
    own_label,
    pair_label,
    parse_observers,
    parse_spec,
    parse_specs,
    row_label,
    spec_label,
)
from uvdp_mj.studies.suite import (
    leaderboard,
    observer_files,
    run_suite,
    suite_files,
)
from uvdp_mj.studies.tune import (
    WORST,
    _toml_value,
    best_toml,
    default_preset,
    tune,
    tune_figure,
)

# the names above are this module's: `from uvdp_mj.studies.study import X` keeps working
__all__ = [
    "ANCHOR",
    "BLAS_THREAD_VARS",
    "CACHE_ENV",
    "ESTIMATE_NOTE",
    "HEALTH_NOTE",
    "IAE_FLOOR",
    "NEES_LIMIT",
    "OWN_OBSERVER",
    "OWN_SUFFIX",
    "PER_DOF",
    "SCORE_DEFINITION",
    "STATION_FLOOR",
    "TV_ALLOWANCE",
    "WORST",
    "_health_md",
    "_run_cell_job",
    "_toml_value",
    "aggregate_score",
    "anchor_lookup",
    "best_toml",
    "cache_dir",
    "cached_row",
    "cell_key",
    "cell_score",
    "code_version",
    "default_preset",
    "derive",
    "derive_data",
    "derive_overrides",
    "estimate_summary",
    "format_leaderboard",
    "has_nav_sensors",
    "is_own",
    "keep_anchor",
    "leaderboard",
    "leaderboard_figure",
    "map_jobs",
    "observe_data",
    "observer_files",
    "own_label",
    "pair_label",
    "parse_observers",
    "parse_spec",
    "parse_specs",
    "process_pool",
    "rejected_cell",
    "row_label",
    "run_anchor_cells",
    "run_cell",
    "run_suite",
    "spec_label",
    "station_measures",
    "store_row",
    "suite_files",
    "tune",
    "tune_figure",
    "unhealthy_lines",
]
