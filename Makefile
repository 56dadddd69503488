# The two commands of README.md. Each creates .venv from pyproject.toml when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Small dense matrices everywhere: multi-threaded BLAS only adds contention (an SVD of
# 50x47 took 150 ms instead of 1 ms on 2 shared cores).
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

.PHONY: serve test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e ".[test]"
	touch $(STAMP)

serve: $(STAMP)
	$(BIN)/wbc-studio serve

test: $(STAMP)
	$(BIN)/python -m pytest -q tests

lint: $(STAMP)
	$(BIN)/ruff check server wbc learning robots web sessions tests

bench: $(STAMP)
	$(BIN)/wbc-studio bench wbc

clean:
	rm -rf $(VENV) build *.egg-info
