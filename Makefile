# coopws: `make help` lists the targets. Everything installs itself into .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
SCALE ?= paper
DATASETS ?= datasets
# make site: SCALE=paper (the default: both studies at the paper's scale, about 5 minutes on 2 cores)
# uses precompute/*.toml; SCALE=small uses precompute/small/*.toml for a quick look
# and the pose fault-tolerance study (kind = "pose-failure"): its small twin at both scales (the paper-scale
# precompute/science/ur5-pose-failure.toml is a cluster run: POSE_STUDIES=that file to include it)
POSE_STUDIES ?= precompute/small/ur5-pose-failure.toml
SITE_CONFIGS := $(if $(filter small,$(SCALE)),$(filter-out $(POSE_STUDIES),$(wildcard precompute/small/*.toml)),$(wildcard precompute/*.toml)) $(POSE_STUDIES)
# and the reachability maps of two pose arms: voxel edge (m) and poses per voxel
REACH_ROBOTS ?= ur5-pose irb120-pose
REACH_ARGS ?= $(if $(filter small,$(SCALE)),--voxel 0.25 --orientations 8,--voxel 0.1 --orientations 50)

.PHONY: help install lint test test-fast bench site view chromium clean

help:  ## this list
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,arms]'
	@# the trackers every arm shares and the position arms' shared kernels, compiled once here
	@# rather than in a first solve
	$(BIN)/python -c 'from coopws.numerics.first_use import compile_at_install; compile_at_install()'
	touch $(STAMP)

install: $(STAMP)  ## create .venv and install coopws with its test tools

lint: $(STAMP)  ## ruff's lint and format check (part of make test)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

# a process per core, a test file per process: a new system's kernels compile on one core, so the
# suite's cold start is mostly compilation that the cores can share
test: $(STAMP) lint chromium  ## the whole suite (what CI runs): lint, then every test
	$(BIN)/python -m pytest -q -ra -n auto --dist loadfile --no-loadscope-reorder --durations=30

test-fast: $(STAMP)  ## the quick loop: everything not marked slow or browser
	$(BIN)/python -m pytest -q -ra -n auto --dist loadfile --no-loadscope-reorder -m "not slow and not browser"

bench: $(STAMP)  ## benchmark figures (µs per path, samples/s, study times, peak memory); FULL=1 adds the PUMA study
	FULL=$(FULL) $(BIN)/python -m benchmarks.run

ROBOT ?= puma3
view: $(STAMP)  ## live 3D view at a point: make view POINT="X Y Z" [ROBOT=puma3] [ARGS="--delta 0.9 --a 0.5 --segment 3"]
	@test -n "$(POINT)" || { echo 'make view: give the point, e.g. make view POINT="0.4 0.2 0.3"' >&2; exit 2; }
	$(BIN)/coopws view $(ROBOT) $(POINT) $(ARGS)

site: $(STAMP)  ## the offline report in public/ (paper scale; SCALE=small for a quick look); open public/index.html
	@set -e; dirs=""; for cfg in $(SITE_CONFIGS); do \
	  out=$$($(BIN)/coopws precompute $$cfg --out $(DATASETS)); d=$$(echo "$$out" | tail -n 1); \
	  dirs="$$dirs $$d"; done; \
	for robot in $(REACH_ROBOTS); do \
	  out=$$($(BIN)/coopws reach $$robot $(REACH_ARGS) --out $(DATASETS)); d=$$(echo "$$out" | tail -n 1); \
	  dirs="$$dirs $$d"; done; \
	$(BIN)/coopws site --datasets $$dirs --out public

chromium:  ## install Debian's chromium for the browser tests when it is missing
	@command -v chromium >/dev/null 2>&1 || { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

clean:  ## remove the virtual environment and build output
	rm -rf $(VENV) public build *.egg-info
