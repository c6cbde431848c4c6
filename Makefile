# Idempotent bootstrap: `make run` and `make test` work on a fresh clone.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test test-slow test-all test-soak test-ros2 lint bench results retune grid harbour network clean mutate docs

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)  ## the paper case: summary, figures and a rerun recording in runs/paper_case
	$(BIN)/uvdp run scenarios/paper_case.toml --out runs/paper_case

# the kernels are compiled once, before the workers start (they share the on-disk cache): the
# compiled loop, then the step functions the Python engine and the environments call one by one
WARM := $(BIN)/uvdp run paper_case_projected --set scenario.duration=0.01 --set 'expect={}' --no-plots --no-rerun --out .pytest_warm >/dev/null 2>&1 \
	&& $(BIN)/python -W ignore -c "import uvdp_mj; from uvdp_mj.simulation.sim import run; run(uvdp_mj.load_scenario('scenarios/navigation/bluerov2_tank_ekf.toml', ['scenario.duration=0.05', 'expect={}']), engine='python')"

# -n 2 --dist loadgroup: tests are dealt out one by one to both cores, except those sharing a
# module-scoped fixture, which stay in one worker (tests/conftest.py groups them); `--dist
# loadfile` pinned whole long files to one worker. Markers: `slow` (minutes; CI runs them after
# the default suite), `soak` (hours; never in CI: `make test-soak`).
PYTEST := $(BIN)/python -m pytest -q -n 2 --dist loadgroup

test: $(STAMP)  ## default suite, both cores (budget < 5 min): 4 min 35 s of pytest with the kernels cached, 5 min 10 s on a fresh clone (README)
	$(WARM)
	$(PYTEST) -m "not slow and not soak and not ros2"

test-slow: $(STAMP)  ## the tests marked slow (.ci/run runs them after make test): 7 min 29 s here
	$(WARM)
	$(PYTEST) -m "slow and not soak and not ros2"

test-all: $(STAMP)  ## default + slow (not soak)
	$(WARM)
	$(PYTEST) -m "not soak and not ros2"

test-soak: $(STAMP)  ## the soak tests (hours; not in CI; none yet: pytest's exit 5, "no tests", is not a failure)
	$(WARM)
	$(PYTEST) -m soak || test $$? -eq 5

ROS2_STAMP := $(VENV)/.installed-ros2

$(ROS2_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install -q -e '.[dev,ros2]'
	touch $(ROS2_STAMP)

# each test picks its own ROS domain and namespace; discovery stays on this machine
test-ros2: $(ROS2_STAMP)  ## the ROS 2 bridge and bags: installs the ros2 extra into .venv, runs the tests marked ros2
	$(WARM)
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(PYTEST) -m "ros2 and not soak"

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/uvdp bench scenarios/paper_case.toml

mutate: $(STAMP)  ## mutation testing of the model core → docs/MUTATION.md (not in CI; see that file for the time)
	$(BIN)/python -c "import cosmic_ray" 2>/dev/null || $(BIN)/python -m pip install -q -e '.[dev,mutation]'
	$(BIN)/python tools/mutate/run.py $(MUTATE_ARGS)

results: $(STAMP)  ## the benchmark suite for every preset → docs/RESULTS.md (≈ 10 min), then the preset grid → docs/results/preset_grid.md (432 runs)
	$(BIN)/python tools/results.py --workers 2
	$(MAKE) grid

retune: $(STAMP)  ## the equal-budget re-tune of every tuned preset on the suite's train split (TRIALS=40 per controller, the full budget) → runs/retune/; paste its TUNED dicts, then make results
	nice -n 10 $(BIN)/python tools/retune.py --trials $(or $(TRIALS),40)

grid: $(STAMP)  ## where each preset holds (issue 29): 3 vehicles × 3 disturbances × 1/10/20 ms × truth/EKF × 4 presets (+ pid tuned) × 2 seeds, 120 s → docs/results/preset_grid.md; resumable (cached per cell, GRID_ARGS to select)
	nice -n 10 $(BIN)/python tools/preset_grid.py $(GRID_ARGS)

harbour: $(STAMP)  ## the harbour case (standard BlueROV2, Gauss–Markov current, tether, 10 ms, EKF) with every recommended preset on 3 seeds → docs/results/harbour.md (≈ 5 min); exit 1 when a row misses a bar
	nice -n 10 $(BIN)/python tools/harbour.py $(HARBOUR_ARGS)

network: $(STAMP)  ## what the DRFNN contributes: drfnn robust with / without the network → docs/results/network_contribution.md
	nice -n 10 $(BIN)/python tools/network_contribution.py $(NETWORK_ARGS)

docs: $(STAMP)  ## the documentation site → site/ (reference pages regenerated; --strict: a warning fails; then every internal link checked)
	$(BIN)/python tools/gen_reference.py
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site
	$(BIN)/python tools/check_site.py site

clean:
	rm -rf $(VENV) runs .pytest_cache .pytest_warm site
