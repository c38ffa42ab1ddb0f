# Fresh machine with Python 3.11 and pip:
#   make reproduce   -> venv, install, run `timebound reproduce` (all papers) into out/
#   make test        -> venv, install with test extras, run the default (fast) test suite
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: venv reproduce test test-slow bench clean

$(BIN)/timebound: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(BIN)/timebound

venv: $(BIN)/timebound

reproduce: venv
	$(BIN)/timebound reproduce --out out

test: venv
	$(BIN)/python -m pytest -q

test-slow: venv
	$(BIN)/python -m pytest -q -m slow

bench: venv
	-$(BIN)/pip install --quiet -e '.[bench]'
	$(BIN)/python benchmarks/run.py --out out/bench

clean:
	rm -rf $(VENV) out
