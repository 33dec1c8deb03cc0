# The suite's front door. `make setup` builds .venv from nothing (idempotent: a re-run with nothing
# changed returns at once); `make test`, `make demo` and `make bench` set up first when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.wais-setup
INTERFACES := ./rf_msgs ./third_party/tf2_msgs
INTERFACE_SOURCES := $(wildcard rf_msgs/msg/*.msg third_party/tf2_msgs/msg/*.msg) \
	rf_msgs/CMakeLists.txt rf_msgs/cmake/pypi_ros.cmake rf_msgs/build-requirements.txt \
	third_party/tf2_msgs/CMakeLists.txt
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: setup test lint typecheck demo bench clean

setup: $(STAMP)

$(VENV)/.interfaces: $(INTERFACE_SOURCES)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade "pip>=24" "setuptools>=70" wheel
	$(BIN)/python -m pip install -q -r rf_msgs/build-requirements.txt
	$(BIN)/python -m pip install -q --no-build-isolation $(INTERFACES)
	touch $@

$(STAMP): $(VENV)/.interfaces pyproject.toml setup.py
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $@

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: setup
	$(BIN)/mypy

test: setup lint typecheck
	$(BIN)/python -m pytest -q

demo: setup
	$(BIN)/wais demo

bench: setup
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) .mypy_cache build rf_msgs/build third_party/tf2_msgs/build
