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

**Deriving a scenario for a controller** (``derive``, the one rule of ``uvdp compare``, ``uvdp suite``
and ``uvdp tune``): a controller spec is ``NAME`` or ``NAME:PRESET``, and a label means what ran.
``NAME`` alone, when it is the scenario's own controller, runs the scenario's own ``[controller]``
table (preset and ``[controller.params]``) — ``uvdp compare`` labels that row ``NAME (scenario)``
(``own_label``). ``NAME:PRESET`` runs that preset and nothing else: the scenario is unchanged only
when its own table is exactly that preset (same name and preset, no parameters); otherwise — and
for any other controller — its ``[controller]`` table is replaced by ``{name, preset}`` (the
scenario's parameters belong to its own controller). The ``[expect]`` limits are the task's, not a
controller's: every controller (and every observer) of a compare or a suite is held to them, and
each row has its own ``status`` and ``passed`` (issue 30). ``output.compare`` variants are never
run by a study.

**The suite score** (``cell_score``, ``aggregate_score``): each scenario is also run with the
anchor ``ctpid:default`` (the computed-torque PID on the vehicle's Fossen model). A cell's score is

    s = geomean_i( IAE_i / IAE_anchor,i ) · max(1, TV / (10·TV_anchor))     (i over the 6 DOF)

so 1 means "as good as the model-based anchor", 0.5 "half its integrated error". A scenario that
holds station (a constant set-point, ``metrics.holds_station``) is scored on its steady state
instead, as DP practice judges it: i over the watch circle's p95 (m) and the heading band's p95
(deg) (``summary.json`` ``steady_state``), floored at STATION_FLOOR; thrust total
variation above 10× the anchor's counts against it linearly (a chattering command is not a win). A
diverged cell scores ∞. A controller's aggregate is the geometric mean of its cell scores over the
split; any divergence makes it ∞, and controllers are ranked by (divergences, aggregate). IAE_anchor,i
is floored at 1e-6 (m·s or deg·s) so that a DOF the manoeuvre does not move cannot dominate.

**Observers** (``--observers``, issue 21): ``uvdp suite``/``uvdp compare`` run every controller
spec × every observer name (``truth``, ``passive``, ``ekf``; ``parse_observers``). An observer
override sets ``navigation.observer`` and, as for a controller, drops ``[navigation.params]`` when
the observer is not the scenario's own (they belong to its own observer); the sensors and the
``[expect]`` limits are the scenario's. A scenario without ``[[navigation.sensors]]`` has nothing to estimate from:
``uvdp compare`` refuses it (exit 2, naming the file and ``navigation.sensors``), ``uvdp suite``
skips it for every pair with a printed reason (so that every pair's aggregate is over the same
scenarios) and refuses a selection where none is left. The anchor runs each scenario as written (its
own observer), so every pair of a scenario is scored against the same anchor cell; a board row's key
is ``NAME[:PRESET] @ OBSERVER`` (``pair_label``). The cells' metrics stay on the truth; the estimate's
health (the run's ``health.estimate``) is a per-cell record beside them.

**Tuning** (``tune``): Optuna's TPE sampler, seeded; the first trial is the starting parameters
(every multiplier 1: the preset as shipped). A trial samples the multipliers of the controller's
``search_space`` (``uvdp_mj.control.controller.Search``: multipliers of the preset's values, so the result is
a vehicle-aware rule again), runs every scenario of the train split and scores the aggregate above
(∞ → 1e6 for Optuna). Trials run one after another (the sampler's sequence, hence the result, does
not depend on ``workers``); the scenarios of a trial run in parallel.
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
