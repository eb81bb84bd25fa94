# parakin: `make run` (main job) and `make test` (whole test suite) set everything up.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
OUT    ?= results

.DEFAULT_GOAL := help
.PHONY: help venv run test regenerate check-generated bench docs lint clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 18

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $(STAMP)

venv: $(STAMP)  ## create .venv and install parakin with its dev extras

run: $(STAMP)  ## the main job: Sprint Z3 simulation (CSV, Fig. 4 plots, peaks, verification) in results/
	$(VENV)/bin/parakin simulate --preset sprint-z3 --out $(OUT)

test: $(STAMP) check-generated  ## the whole test suite (includes check-generated)
	$(PY) -m pytest

regenerate: $(STAMP)  ## rebuild generated/ from derive/ (SymPy -> NumPy, CasADi, C)
	$(PY) -m parakin.derive --out generated

check-generated: $(STAMP)  ## fail if generated/ is stale: regenerate (two hash seeds) and diff
	$(PY) -m parakin.derive.check

bench: $(STAMP)  ## throughput, op counts, memory, regeneration time (prints, never asserts)
	$(PY) benchmarks/run.py

docs: $(STAMP)  ## the documentation site (Sphinx) into docs/_build/html, warnings as errors
	$(PY) -m sphinx -W --keep-going -b html docs docs/_build/html

lint: $(STAMP)  ## ruff
	$(VENV)/bin/ruff check src derive tests benchmarks

clean:  ## remove the venv, caches and results
	rm -rf $(VENV) $(OUT) docs/_build docs/api/generated .pytest_cache .ruff_cache build *.egg-info src/*.egg-info
