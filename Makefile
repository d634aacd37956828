# Two entry points, each doing all set-up on a fresh machine:
#   make demo   -- install into .venv and run `bayes-sfc demo` on the embedded corpus
#   make test   -- install into .venv (with test extras) and run the whole test suite
PYTHON ?= python3.12
VENV   ?= .venv
BIN     = $(VENV)/bin
STAMP   = $(VENV)/.installed

.PHONY: demo test bench notebooks clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/bayes-sfc demo --out demo_out --force

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_all.py

# run the three notebooks and write them back with small, commit-ready outputs (notebooks/README.md); FAST=1 for the tiny settings
notebooks: $(STAMP)
	$(BIN)/python notebooks/run_all.py $(if $(FAST),--fast,)

clean:
	rm -rf $(VENV) demo_out .pytest_cache
