# Two commands: `make fly` and `make test`. Both create .venv on first use and reinstall
# only when pyproject.toml changes (the stamp file .venv/.installed records it).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
MISSION ?= missions/paper_dense_cubes.toml
# The suite starts Python processes for every CLI and SITL test (three a flight): let them write and reuse the
# project's bytecode even where the environment sets PYTHONDONTWRITEBYTECODE (an empty value unsets it), else each
# compiles every project module it imports (measured: 9 % of a CLI-heavy part of the suite).
SUITE_ENV := PYTHONDONTWRITEBYTECODE=

.PHONY: fly test test-slow fuzz mutation clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

fly: $(STAMP)
	$(BIN)/ground-station fly $(MISSION)

test: $(STAMP)
	$(SUITE_ENV) $(BIN)/python -m pytest -q -n 2

test-slow: $(STAMP)
	$(SUITE_ENV) $(BIN)/python -m pytest -q -m slow

fuzz: $(STAMP)
	$(SUITE_ENV) FUZZ_FULL=1 $(BIN)/python -m pytest -q -n 2 tests/test_fuzz_parsers.py

mutation: $(STAMP)
	$(BIN)/python -m tests.mutation $(MUTATION_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info
