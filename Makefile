# Fresh machine with Python 3.11 and pip:
#   make reproduce   -> venv, install, run `timebound reproduce` (all papers, two at a time) into out/
#   make test        -> venv, install with test extras, run the default (fast) test suite
#   make docs        -> venv, install the docs extra, build the documentation site into site/
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: venv reproduce test test-slow bench docs clean

$(BIN)/timebound: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(BIN)/timebound

venv: $(BIN)/timebound

reproduce: venv
	$(BIN)/timebound reproduce --jobs 2 --out out

test: venv
	$(BIN)/python -m pytest -q -n 2

test-slow: venv
	$(BIN)/python -m pytest -q -n 2 -m slow

bench: venv
	-$(BIN)/pip install --quiet -e '.[bench]'
	$(BIN)/python benchmarks/run.py --out out/bench

docs: venv
	$(BIN)/pip install --quiet -e '.[docs]'
	$(BIN)/mkdocs build --strict

clean:
	rm -rf $(VENV) out site
