# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv when missing.
# `make demo` installs what flying needs (the core dependencies); `make test` adds the `dev`, `rl`
# and `cluster` extras (pytest, MAVSDK, torch, gymnasium, Ray, ...). Either order works in one checkout.
PYTHON ?= python3
# the two environments of `make test` install side by side (pompy's 25 s beside the main one's);
# a recipe's own lines still run in order
MAKEFLAGS += --jobs=2
VENV ?= .venv
BIN := $(VENV)/bin
CORE := $(VENV)/.installed-core
FULL := $(VENV)/.installed-full

POMPY_VENV ?= .venv-pompy
POMPY := $(POMPY_VENV)/.installed

.PHONY: demo test env clean pompy-env

env: $(FULL)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(CORE): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $(CORE)

# torch before the project, pinned: plain PyPI serves Linux a CUDA build of several GB. The
# machines this project is built on hold the CPU build of 2.13.0 as a local file, which the plain
# pin takes; elsewhere, take the CPU build from PyTorch's index:
#   make test TORCH_INDEX=https://download.pytorch.org/whl/cpu
TORCH_INDEX ?=

# the example plugin (examples/plugin_controller): installed as a user installs theirs, so the
# suite flies it by its entry points
PLUGIN := examples/plugin_controller

$(FULL): pyproject.toml $(PLUGIN)/pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet torch==2.13.0 $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(BIN)/pip install --quiet -e '.[dev,rl,cluster]'
	# MAVProxy, the GCS and router the tests fly beside: without its wheel's map and 3-D
	# dependencies (vtk, opencv: hundreds of MB); its console and router need none of them
	$(BIN)/pip install --quiet --no-deps 'mavproxy>=1.8.70,<2'
	$(BIN)/pip install --quiet -e $(PLUGIN)
	touch $(CORE) $(FULL)

# pompy, the puff-plume model tests/fields/test_puff_plume_vs_pompy.py checks ours against, in its
# own environment: its wind model fails on numpy >= 1.25 (float() of a one-element array)
pompy-env: $(POMPY)

$(POMPY):
	$(PYTHON) -m venv $(POMPY_VENV)
	$(POMPY_VENV)/bin/pip install --quiet 'numpy<1.25' 'scipy<1.12'
	$(POMPY_VENV)/bin/pip install --quiet --no-deps pompy==0.1.1
	touch $(POMPY)

# the full environment has everything flying needs: no second install after `make test`
demo: $(if $(wildcard $(FULL)),$(FULL),$(CORE))
	$(BIN)/gasswarm demo

# the layers first (.importlinter: an upward import fails the run), then the suite on two
# workers (the machine's two cores); tests on fixed ports share one (xdist_group)
test: $(FULL) $(POMPY)
	$(BIN)/lint-imports
	GASSWARM_POMPY_PYTHON=$(abspath $(POMPY_VENV))/bin/python $(BIN)/python -m pytest -n 2 --dist loadgroup

clean:
	rm -rf $(VENV) $(POMPY_VENV) runs .pytest_cache
