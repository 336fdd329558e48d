# coopsearch: the two commands are `make demo` and `make test`.
SHELL := /bin/bash
PY ?= python3
VENV := $(CURDIR)/.venv
STAMP_REQ := $(VENV)/.requirements.stamp
STAMP_BUILD := install/.build.stamp
SRC := $(shell find src -type f \( -name '*.py' -o -name '*.msg' -o -name '*.xml' -o -name '*.txt' -o -name '*.cfg' -o -name '*.yaml' \) -not -path '*/__pycache__/*')
# The environment every command runs in: the venv's ROS prefix plus the workspace overlay.
ENV := source scripts/env.sh &&

.PHONY: setup build demo test test-fast lint bench bench-peers clean distclean

setup: $(STAMP_BUILD)

$(STAMP_REQ): requirements.txt constraints.txt
	@test -x $(VENV)/bin/python || $(PY) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q -r requirements.txt -c constraints.txt
	$(VENV)/bin/python scripts/fix_wheel_cmake.py
	@touch $@

$(STAMP_BUILD): $(STAMP_REQ) $(SRC)
	source scripts/env.sh --no-overlay && colcon --log-base build/log build \
	    --build-base build --install-base install --symlink-install \
	    --event-handlers console_cohesion- console_direct- console_stderr+ \
	    --cmake-args -DPython3_EXECUTABLE=$(VENV)/bin/python -DBUILD_TESTING=OFF
	ln -sf ../../scripts/coopsearch $(VENV)/bin/coopsearch
	@# compile the planner's kernel into numba's disk cache once, not in the first agent
	$(ENV) python -c 'from coopsearch_agent.core.search import tree_kernel as k; k.warm_up()'
	@touch $@

build: $(STAMP_BUILD)

demo: setup
	$(ENV) coopsearch launch missions/demo.yaml --out runs/demo
	$(ENV) coopsearch render runs/demo/bag --out runs/demo/mission.gif

# ruff (ruff.toml: 99 columns, pyflakes, pycodestyle, import order) before the tests
lint: $(STAMP_REQ)
	$(VENV)/bin/ruff check .

test: setup lint
	$(ENV) python -m pytest test

test-fast: setup
	$(ENV) python -m pytest test -m "not system"

bench: setup
	$(ENV) coopsearch bench belief --json runs/bench/belief.json
	$(ENV) coopsearch bench planner --json runs/bench/planner.json

# The benchmark-only venv of the coverage peer (CoverageControl: GPL, pulls torch), never a
# dependency of the project: `coopsearch bench coverage --peer coveragecontrol` uses it.
bench-peers:
	bash scripts/peers/setup_peers.sh

clean:
	rm -rf build install log runs

distclean: clean
	rm -rf $(VENV) .venv-peers
