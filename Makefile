# drillstring_sim developer commands. GNU make; Python 3.11 or newer.
#   make run    live ROS 2 node on the default case (bag under bags/, Ctrl-C stops it)
#   make test   default test suite (not slow)
# PYTHON=python3.12 make ... picks the interpreter used to create .venv.

SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3.12 2>/dev/null \
                  || command -v python3 2>/dev/null)
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.drillstring_sim-installed
CONFIG ?= config/default.yaml
PYTEST_ARGS ?=
# both suites run on this many pytest-xdist workers, a test file per worker (its module
# fixtures shared; every worker leases its own DDS domain, tests/conftest.py); 0: in-process
TEST_WORKERS ?= 2
ARGS ?=

.PHONY: help venv run offline test test-slow lint format bench validate docs hil-docs clean

help:
	@echo "make run        live ROS 2 node sim_node on the default case (bag in bags/), dashboard"
	@echo "make offline    drillstring-sim run $(CONFIG) --out runs/default"
	@echo "make test       default test suite (not slow)"
	@echo "make test-slow  slow tests only"
	@echo "make lint       ruff check + ruff format --check"
	@echo "make format     ruff format (and ruff check --fix)"
	@echo "make bench      drillstring-sim bench --element-length 10 --dt 0.001"
	@echo "make validate   drillstring-sim validate"
	@echo "make docs       regenerate docs/config.md and config/sim_node.params.yaml"
	@echo "make hil-docs   run every shipped HIL scenario, rewrite docs/controllers.md's results"
	@echo "make clean      remove build output and caches (keeps .venv, runs/ and bags/)"

# The virtual environment, created with a checked Python >= 3.11.
$(VPY):
	@if [ -z "$(PYTHON)" ]; then \
	    echo "error: no python3.11, python3.12 or python3 found on PATH;" \
	         "install Python >= 3.11 or run: make PYTHON=/path/to/python3.11 ..." >&2; exit 1; fi
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' || { \
	    echo "error: $(PYTHON) is Python $$($(PYTHON) -c 'import platform; \
	        print(platform.python_version())'); drillstring_sim needs Python >= 3.11" \
	         "(run: make PYTHON=/path/to/python3.11 ...)" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)

# (Re)install the package with its dev, sweep (Dask), view (dashboard, Foxglove) and gym
# (Gymnasium) extras whenever the packaging files change, and compile the model's kernels into
# the cache.
$(STAMP): setup.py setup.cfg package.xml | $(VPY)
	@$(VPY) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' || { \
	    echo "error: $(VENV) uses Python < 3.11; remove it (rm -rf $(VENV)) and re-run" >&2; \
	    exit 1; }
	$(VPY) -m pip install -e '.[dev,sweep,view,gym]'
	@# the model's numba kernels, compiled once here (with a progress line) so that the first
	@# `make run` starts from the cache instead of compiling for half a minute
	$(VENV)/bin/drillstring-sim compile
	@touch $@

venv: $(STAMP)

# The node and its dashboard (drillstring-sim dashboard --with-node); DASHBOARD_PORT=0: any free.
DASHBOARD_PORT ?= 5006
run: $(STAMP)
	@echo "Starting the live node sim_node on the embedded default (config/default.yaml)."
	@echo "Recording a bag under bags/<timestamp>/ (rosbag2 layout: metadata.yaml + .mcap)."
	@echo "The dashboard address follows (127.0.0.1 only). Ctrl-C stops both: the node finalises the bag."
	$(VENV)/bin/drillstring-sim dashboard --with-node --port $(DASHBOARD_PORT) --node-args "$(ARGS)"

offline: $(STAMP)
	$(VENV)/bin/drillstring-sim run $(CONFIG) --out runs/default

test: $(STAMP)
	$(VPY) -m pytest -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

test-slow: $(STAMP)
	$(VPY) -m pytest -m slow -n $(TEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

bench: $(STAMP)
	$(VENV)/bin/drillstring-sim bench --element-length 10 --dt 0.001

validate: $(STAMP)
	$(VENV)/bin/drillstring-sim validate

docs: $(STAMP)
	$(VPY) -m drillstring_sim.config --markdown > docs/config.md
	$(VPY) -m drillstring_sim.node.params --yaml > config/sim_node.params.yaml

# Every shipped HIL scenario (lockstep, about 40 min on 2 cores), its results written into
# docs/controllers.md with the command, commit and date; the runs stay in runs/hil-<UTC time>.
hil-docs: $(STAMP)
	$(VENV)/bin/drillstring-sim hil --all --out runs/hil-$$(date -u +%Y%m%d_%H%M%S) --write-docs

# Recordings (bags/) and run output (runs/) are results, not build output: clean keeps them.
clean:
	rm -rf build install log dist .pytest_cache .ruff_cache *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
