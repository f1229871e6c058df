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

.DEFAULT_GOAL := help
.PHONY: help setup test train eval tensorboard bench bench-env bench-agent clean

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/' | expand -t 16

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP) ## build .venv/ (torch CPU build pinned by constraints.txt)

test: $(STAMP) ## run the test suite
	$(PY) -m pytest -q

train: $(STAMP) ## train: make train TASK=position ARGS="seed=1 train.total_steps=50000"
	$(PY) -m ddpg_uav.train task=$(TASK) $(ARGS)

eval: $(STAMP) ## evaluate: make eval TASK=position [RUN=run dir or checkpoint] [ARGS=...]
	$(PY) -m ddpg_uav.evaluate task=$(TASK) $(if $(RUN),run=$(RUN)) $(ARGS)

tensorboard: $(STAMP) ## serve outputs/ on 127.0.0.1:$(PORT)
	$(VENV)/bin/tensorboard --logdir outputs --host 127.0.0.1 --port $(PORT)

bench-env: $(STAMP) ## env steps per second, native vector env vs a per-aircraft loop
	$(PY) -m ddpg_uav.bench.env

bench-agent: $(STAMP) ## gradient updates per second and replay-buffer memory
	$(PY) -m ddpg_uav.bench.agent

bench: bench-env bench-agent ## all benchmarks

clean: ## remove .venv/ and caches (outputs/ is kept)
	rm -rf $(VENV) .pytest_cache .hypothesis build *.egg-info
