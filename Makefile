# Two entry points, each alone from a fresh clone: `make demo` (the main job) and `make test`.
# `make demo DEMO_ARGS=--quick` is the short form CI runs on a clone of its own.
PYTHON ?= python3.11
DEMO_ARGS ?=
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test lint typecheck browser bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e .
	touch $@

# The main job compares against Storm, so it installs the [storm] extra (a plain
# `pip install save-odd` runs the demo too, and says in one line that it skipped Storm).
$(VENV)/.installed-storm: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[storm]'
	touch $@ $(VENV)/.installed

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[test]'
	touch $@ $(VENV)/.installed $(VENV)/.installed-storm

demo: $(VENV)/.installed-storm
	$(BIN)/save-odd demo --out runs/demo $(DEMO_ARGS)

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: $(VENV)/.installed-test
	$(BIN)/mypy

# Debian's chromium, for the test that opens a report in a headless browser.
browser:
	@command -v chromium >/dev/null 2>&1 || (apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) || \
	  echo "chromium could not be installed: the headless-browser test will be skipped"

test: lint typecheck browser
	$(BIN)/pytest

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/learn.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache

# The driving case study (docs/driving.md), alone from a fresh clone: highway-env and Storm
# installed, then the main job on the driving domain (8 designs x 32 episodes, each also in the
# domain's 3 held-out stress worlds, a 20-ship deployment under examples/driving/deployment.yaml's
# out-of-ODD drift, RQ1, RQ3, the report). Its design study alone took 14 min 53 s here beside
# a test run (Protocol V4's, the same study); `make demo-driving DEMO_ARGS=--quick` 1 min 45 s,
# also beside one.
.PHONY: demo-driving
$(VENV)/.installed-driving: pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[driving,storm]'
	touch $@ $(VENV)/.installed $(VENV)/.installed-storm

demo-driving: $(VENV)/.installed-driving
	$(BIN)/save-odd demo --domain driving --out runs/demo-driving $(DEMO_ARGS)

# The independent COLREGs judge (save_odd.maritime.judge_commonocean, docs/trials.md). Its
# packages pin numpy~=1.24 and matplotlib~=3.6 (commonocean-io, commonroad-io) though they run
# on numpy 2, so they go in with --no-deps and their unpinned dependencies beside them; no
# extra of pyproject.toml lists them, so `pip install -e '.[test]'` never downgrades numpy and
# the judge's tests skip, saying why, where they are absent.
.PHONY: judge-deps
judge-deps: $(VENV)/.installed
	$(BIN)/pip install -q --no-deps commonocean-rules==1.0.3 commonocean-io==2025.1 \
	  commonroad-io==2023.1 commonocean-vessel-models==1.0.0 commonroad-vehicle-models==3.0.2
	$(BIN)/pip install -q python-monitors metric-temporal-logic bezier antlr4-python3-runtime \
	  ruamel.yaml iso3166 lxml networkx omegaconf rtree 'shapely>=2.0.1' tqdm imageio protobuf
