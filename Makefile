# One-command set-up: every target creates .venv and installs what it needs when missing.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PACKAGES := ca3p_msgs_py ca3p_planner ca3p_sim ca3p_perception ca3p_controller bringup
STAMP := $(VENV)/.installed
SETUPS := $(foreach p,$(PACKAGES),$(p)/setup.py)
# upstream interface packages (tf2_msgs, nav2_msgs) built into .venv when it lacks them
INTERFACES := $(shell find ca3p_msgs_py/interfaces -type f)
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: all venv warm test lint unit demo bench clean

all: test

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt $(SETUPS) $(INTERFACES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=23" "setuptools==79.0.1" "wheel==0.48.0"
	$(PY) -m pip install --quiet -r requirements.txt -c constraints.txt
	sh ca3p_msgs_py/interfaces/build.sh $(VENV) build/interfaces
	$(PY) -m pip install --quiet --no-deps --no-build-isolation --config-settings editable_mode=compat $(foreach p,$(PACKAGES),-e ./$(p))
	touch $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check $(PACKAGES) tests

## compile the planner's kernels into numba's cache (or load them), so that no test pays it inside a timeout
warm: $(STAMP)
	$(PY) -m ca3p_planner.jit

## the whole test suite (lint first); the README's test command
test: lint warm
	$(PY) -m pytest tests --durations=25

## fast tests only (no ROS graph, no closed loop)
unit: warm
	$(PY) -m pytest tests -m "not ros and not slow"

## the main job: see README
demo: $(STAMP)
	$(VENV)/bin/ca3p-bringup --scene ur5_tabletop --headless --time-limit 120

clean:
	rm -rf $(VENV) build install log runs .pytest_cache
