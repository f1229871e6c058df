# ddpg-uav: every target builds .venv/ from nothing on first use.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
TASK ?= position
ARGS ?=
RUN ?=
PORT ?= 6006
# sweeps: make sweep TASK=position SEEDS=5 ARGS="agent.actor_lr=1e-4,1e-3" [JOBS=N] [LAUNCHER=ray_cluster] [DIR=...]
# [SIDE_BY_SIDE=0]: each job (one per swept value) trains its SEEDS seeds side by side in one process
# (train.num_seeds, seeds 0..SEEDS-1); SIDE_BY_SIDE=0 runs one job per seed instead
SEEDS ?= 3
SIDE_BY_SIDE ?= 1
SWEEP_SEEDS := $(if $(filter 0,$(SIDE_BY_SIDE)),'seed=range($(SEEDS))',seed=0 train.num_seeds=$(SEEDS))
NPROC := $(shell nproc 2>/dev/null || echo 1)
JOBS ?= $(NPROC)
THREADS ?= $(shell echo $$(( $(NPROC) / $(JOBS) > 0 ? $(NPROC) / $(JOBS) : 1 )))
# make test: one pytest-xdist worker per core (at most 8), a test file's tests on one worker (tests/conftest.py)
TEST_JOBS ?= $(shell echo $$(( $(NPROC) < 8 ? $(NPROC) : 8 )))
LAUNCHER ?= joblib
DIR ?=
SWEEP_DIR := $(if $(DIR),$(abspath $(DIR)),$(CURDIR)/outputs/multirun/$(TASK)/$(shell date +%Y-%m-%d_%H-%M-%S))
SWEEP_STAMP := $(VENV)/.installed-sweep
CLUSTER_STAMP := $(VENV)/.installed-cluster
BENCH_STAMP := $(VENV)/.installed-bench
EXPORT_STAMP := $(VENV)/.installed-export
VIDEO_STAMP := $(VENV)/.installed-video
JSBSIM_STAMP := $(VENV)/.installed-jsbsim
REFERENCE_STAMP := $(VENV)/.installed-reference
LAUNCH_ARGS := $(if $(filter joblib,$(LAUNCHER)),hydra/launcher=joblib hydra.launcher.n_jobs=$(JOBS),hydra/launcher=$(LAUNCHER))

.DEFAULT_GOAL := help
.PHONY: help setup lint test test-fast train eval seeds jsbsim export robustness tensorboard bench bench-quick bench-env bench-agent clean sweep aggregate reproduce reproduce-quick docs

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/' | expand -t 16

# flock: two make targets started at once on a fresh clone must not run two pips into one venv
$(STAMP): pyproject.toml constraints.txt
	flock .venv.lock $(PYTHON) -m venv $(VENV)
	flock .venv.lock $(PY) -m pip install --quiet --upgrade pip
	flock .venv.lock $(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

# an optional extra on top of the base venv: .venv/.installed-<extra> installs '.[dev,<extra>]' (the cluster
# extra, which needs sweep's too, has its own rule below)
$(VENV)/.installed-%: $(STAMP)
	flock .venv.lock $(PY) -m pip install --quiet -c constraints.txt -e '.[dev,$*]'
	touch $@

setup: $(STAMP) ## build .venv/ (torch CPU build pinned by constraints.txt)

lint: $(STAMP) ## ruff (lint, format check, complexity <= 15) and mypy (typed defs) over the package and tests
	$(VENV)/bin/ruff check ddpg_uav tests
	$(VENV)/bin/ruff format --check ddpg_uav tests
	$(VENV)/bin/mypy

test: lint $(CLUSTER_STAMP) $(BENCH_STAMP) $(EXPORT_STAMP) $(VIDEO_STAMP) $(JSBSIM_STAMP) $(REFERENCE_STAMP) ## make lint, then the whole test suite, every extra installed (incl. the documented commands)
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup --no-loadscope-reorder

test-fast: $(STAMP) ## the suite without the tests marked slow (learning runs, the documented commands): a few minutes
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadgroup --no-loadscope-reorder -m "not slow"

train: $(STAMP) ## train: make train TASK=position ARGS="seed=1 train.total_steps=50000"
	$(PY) -m ddpg_uav.cli.train task=$(TASK) $(ARGS)

# TASK given on the command line (or in the environment) is passed on; otherwise RUN's checkpoint names the task,
# and with neither the evaluation takes the default task's newest run (else its shipped policy).
TASK_GIVEN := $(filter command line environment environment override,$(origin TASK))
eval: $(STAMP) ## evaluate: make eval [TASK=position] [RUN=run dir or checkpoint] [ARGS=...]
	$(PY) -m ddpg_uav.cli.evaluate $(if $(TASK_GIVEN),task=$(TASK)) $(if $(RUN),'eval.run=$(RUN)') $(ARGS)

jsbsim: $(JSBSIM_STAMP) ## a policy on JSBSim's F-16 and the point mass, same starts: make jsbsim [TASK=position] [RUN=...] [ARGS=...]
	$(PY) -m ddpg_uav.cli.evaluate eval.flight_model=jsbsim $(if $(TASK_GIVEN),task=$(TASK)) $(if $(RUN),'eval.run=$(RUN)') $(ARGS)

export: $(EXPORT_STAMP) ## ONNX + torch.export + policy.json: make export [TASK=position] [RUN=run dir or checkpoint] [ARGS=...]
	$(PY) -m ddpg_uav.cli.export $(if $(TASK_GIVEN),task=$(TASK)) $(if $(RUN),'export.run=$(RUN)') $(ARGS)

tensorboard: $(STAMP) ## serve outputs/ on 127.0.0.1:6006 (PORT=... to change)
	$(VENV)/bin/tensorboard --logdir outputs --host 127.0.0.1 --port $(PORT)

$(CLUSTER_STAMP): $(SWEEP_STAMP)
	flock .venv.lock $(PY) -m pip install --quiet -c constraints.txt -e '.[dev,sweep,cluster]'
	touch $(CLUSTER_STAMP)

sweep: $(if $(filter ray%,$(LAUNCHER)),$(CLUSTER_STAMP),$(SWEEP_STAMP)) ## seeds x swept keys: make sweep TASK=position SEEDS=5 ARGS="agent.actor_lr=1e-4,1e-3"
	$(PY) -m ddpg_uav.cli.sweep -m task=$(TASK) $(SWEEP_SEEDS) train.torch_threads=$(THREADS) \
		$(LAUNCH_ARGS) hydra.sweep.dir=$(SWEEP_DIR) $(ARGS); status=$$?; \
	$(PY) -m ddpg_uav.cli.aggregate $(SWEEP_DIR); exit $$status

aggregate: $(STAMP) ## table and curves across seeds of a sweep: make aggregate DIR=outputs/multirun/<task>/<time>
	@test -n "$(DIR)" || { echo "make aggregate: DIR=<multirun dir> is required" >&2; exit 2; }
	$(PY) -m ddpg_uav.cli.aggregate '$(DIR)'

# make seeds: the task's default on N fresh seeds FIRST.. (never used by tuning), JOBS at a time, then the
# learning success rate across them (ddpg_uav/cli/seeds.py). With neither ARGS nor DIR it is the published
# figure (runs in results/runs/seeds/<task>/, a rerun skips the finished ones; the numbers in results/seeds/<task>.json
# and .md and docs/seeds.md's table); otherwise the runs go to DIR (default outputs/seeds/<task>/<time>/) and the
# report to <that dir>/report/.
N ?= 20
FIRST ?= 1000
SEEDS_PUBLISH := $(if $(ARGS)$(DIR),,yes)
SEEDS_DIR := $(if $(DIR),$(abspath $(DIR)),$(if $(SEEDS_PUBLISH),$(CURDIR)/results/runs/seeds/$(TASK),$(CURDIR)/outputs/seeds/$(TASK)/$(shell date +%Y-%m-%d_%H-%M-%S)))
SEEDS_REPORT := $(if $(SEEDS_PUBLISH),--out results/seeds --docs docs/seeds.md,--out $(SEEDS_DIR)/report)
seeds: $(SWEEP_STAMP) ## the default on fresh seeds and its learning success rate: make seeds TASK=position N=20 [FIRST=1000] [JOBS=2]
	$(PY) -m ddpg_uav.cli.sweep -m task=$(TASK) "seed=range($(FIRST),$$(( $(FIRST) + $(N) )))" train.torch_threads=$(THREADS) \
		train.progress=false $(LAUNCH_ARGS) hydra.sweep.dir=$(SEEDS_DIR) $(ARGS); status=$$?; \
	$(PY) -m ddpg_uav.cli.seeds $(SEEDS_DIR) --task $(TASK) $(SEEDS_REPORT) \
		--command "make seeds TASK=$(TASK) N=$(N) FIRST=$(FIRST)$(if $(ARGS), ARGS=\"$(ARGS)\")" || status=$$?; exit $$status

reproduce: $(SWEEP_STAMP) ## the three tasks, 5 seeds, best + paper presets, baselines: regenerates results/ (ARGS="--tasks endpoint ...")
	$(PY) -m ddpg_uav.cli.reproduce --out results $(ARGS)

robustness: $(STAMP) ## shipped policies and baselines in wind (0-20 m/s) and Dryden turbulence: results/robustness.md
	$(PY) -m ddpg_uav.cli.robustness --out results $(ARGS)

# make docs: the tables of README.md and docs/ between <!-- table:<name> --> markers, written afresh from the JSON
# each names (ddpg_uav/cli/docs.py); ARGS=--check compares only, and exits 1 where a page is stale
docs: $(STAMP) ## rewrite every results table of README.md and docs/ from the JSON under results/ and bench/
	$(PY) -m ddpg_uav.cli.docs $(ARGS)

reproduce-quick: $(SWEEP_STAMP) ## the same pipeline in a few minutes (2 seeds, small budgets) into results-quick/ (ARGS="--seeds 1 ...")
	$(PY) -m ddpg_uav.cli.reproduce --quick --out results-quick $(ARGS)

bench-env: $(STAMP) ## env steps per second, native vector env vs a per-aircraft loop
	$(PY) -m ddpg_uav.bench.env

bench-agent: $(STAMP) ## gradient updates per second and replay-buffer memory
	$(PY) -m ddpg_uav.bench.agent

bench: $(BENCH_STAMP) ## every comparison side by side (incl. Stable-Baselines3): bench/results.json, bench/scaling.png
	$(PY) -m ddpg_uav.bench $(ARGS)

bench-quick: $(BENCH_STAMP) ## a short smoke run of make bench, into outputs/bench-quick/ (the published bench/ files stay)
	$(PY) -m ddpg_uav.bench --quick $(ARGS)

clean: ## remove .venv/ and caches (outputs/ is kept)
	rm -rf $(VENV) .pytest_cache .hypothesis build *.egg-info
