# The two commands of README.md. Each creates .venv from pyproject.toml when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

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
