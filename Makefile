# Two commands: `make fly` and `make test`. Both create .venv on first use and reinstall
# only when pyproject.toml changes (the stamp file .venv/.installed records it).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
MISSION ?= missions/paper_dense_cubes.toml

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
	$(BIN)/python -m pytest -q -n 2

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

fuzz: $(STAMP)
	FUZZ_FULL=1 $(BIN)/python -m pytest -q -n 2 tests/test_fuzz_parsers.py

mutation: $(STAMP)
	$(BIN)/python -m tests.mutation $(MUTATION_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info
