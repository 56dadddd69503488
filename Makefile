# The two commands of README.md. Each creates .venv from pyproject.toml when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Small dense matrices everywhere: multi-threaded BLAS only adds contention (an SVD of
# 50x47 took 150 ms instead of 1 ms on 2 shared cores).
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

# Browser tests drive Debian's chromium (never a downloaded browser build).
CHROMIUM := /usr/bin/chromium
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: serve test test-quick lint bench clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	# constraints.txt pins the versions the suite was run with (pip freeze of that venv)
	$(BIN)/python -m pip install -c constraints.txt -e ".[dev]"
	touch $(STAMP)

$(CHROMIUM):
	@command -v apt-get >/dev/null || { echo "browser tests need Debian's chromium at $(CHROMIUM)"; exit 1; }
	$(SUDO) apt-get update -qq
	$(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium

serve: $(STAMP)
	$(BIN)/wbc-studio serve

# everything, the browser and slow tests included
test: $(STAMP) $(CHROMIUM) lint
	$(BIN)/python -m pytest -q tests

# the minutes-long tests and the browser left out (markers in pyproject.toml)
test-quick: $(STAMP) lint
	$(BIN)/python -m pytest -q -m "not slow and not browser" tests

lint: $(STAMP)
	$(BIN)/ruff check server wbc learning robots web sessions experiments tests
	$(BIN)/ruff format --check server wbc learning robots web sessions experiments tests

bench: $(STAMP)
	$(BIN)/wbc-studio bench wbc

clean:
	rm -rf $(VENV) build *.egg-info
