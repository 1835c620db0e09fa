# Every install goes through uv.lock (docs/dependencies.md). The uv that reads it is bootstrapped
# with pip from deploy/uv-requirements.txt (pinned, hashed) into .uv/.
PYTHON ?= python3
VENV ?= .venv
UV_HOME := .uv
UV := $(UV_HOME)/bin/uv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

export UV_PROJECT_ENVIRONMENT := $(VENV)
export UV_PYTHON_DOWNLOADS := never
# Bytecode compiled at install, and for the project before the tests: a machine that sets
# PYTHONDONTWRITEBYTECODE would otherwise compile numba, numpy and Rerun from source in every
# process a test starts (docs/dependencies.md).
export UV_COMPILE_BYTECODE := 1
PACKAGES := tidemark schemas scenario compiled vehicle_agent sim_world base_station deploy radio_bridge analysis benchmarks

.PHONY: demo test test-fast lint bench upgrade clean

$(UV): deploy/uv-requirements.txt
	$(PYTHON) -m venv $(UV_HOME)
	$(UV_HOME)/bin/python -m pip install --quiet --no-deps --require-hashes \
		-r deploy/uv-requirements.txt
	touch $(UV)

$(STAMP): pyproject.toml uv.lock $(UV)
	$(UV) sync --locked --extra test --python $(PYTHON) --quiet
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m compileall -q $(PACKAGES)
	$(VENV)/bin/tidemark run deploy/scenarios/convoy3.toml --out runs/demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The realtime tests one at a time, the in-process tests beside them over TEST_WORKERS
# processes (pytest-xdist, a whole file to a worker) in Linux's idle scheduling class, which
# takes only the CPU the realtime fleets leave; then the tests that start processes
# (docs/testing.md, "Tiers at once"). TEST_TIERS=serial: the rest, then the realtime alone.
TEST_WORKERS ?= 2
TEST_TIERS ?= together

test: lint
	$(PY) -m compileall -q $(PACKAGES)
	$(PY) tests/run_suite.py --workers $(TEST_WORKERS) $(if $(filter serial,$(TEST_TIERS)),--serial)

# The in-process tier for the edit-test loop; `make test` (what CI runs) runs every tier.
test-fast: lint
	$(PY) -m compileall -q $(PACKAGES)
	$(PY) -m pytest -m "not process and not realtime and not slow"

bench: $(STAMP)
	$(PY) -m benchmarks

upgrade: $(UV)
	UV=$(UV) PYTHON=$(PYTHON) bash deploy/upgrade.sh

clean:
	rm -rf $(VENV) $(UV_HOME) runs
