# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv when missing.
# `make demo` installs what flying needs (the core dependencies); `make test` adds the `dev` and
# `rl` extras (pytest, MAVSDK, torch, gymnasium, ...). Either order works in one checkout.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
CORE := $(VENV)/.installed-core
FULL := $(VENV)/.installed-full

.PHONY: demo test env clean

env: $(FULL)

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(CORE): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $(CORE)

$(FULL): pyproject.toml | $(BIN)/python
	# the CPU build from the machine's local file; an unpinned torch would pull a CUDA build
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev,rl]'
	# MAVProxy, the GCS and router the tests fly beside: without its wheel's map and 3-D
	# dependencies (vtk, opencv: hundreds of MB); its console and router need none of them
	$(BIN)/pip install --quiet --no-deps 'mavproxy>=1.8.70,<2'
	touch $(CORE) $(FULL)

# the full environment has everything flying needs: no second install after `make test`
demo: $(if $(wildcard $(FULL)),$(FULL),$(CORE))
	$(BIN)/gasswarm demo

# the layers first (.importlinter: an upward import fails the run), then the suite on two
# workers (the machine's two cores); tests on fixed ports share one (xdist_group)
test: $(FULL)
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -n 2 --dist loadgroup

clean:
	rm -rf $(VENV) runs .pytest_cache
