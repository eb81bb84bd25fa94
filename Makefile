# parakin: `make run` (main job) and `make test` (whole test suite) set everything up.
# `make test-fast` is the quick tier (no derivations, pip installs, docs build or long CLI runs).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
OUT    ?= results

.DEFAULT_GOAL := help
.PHONY: help venv run test test-suite test-fast regenerate check-generated bench docs lint clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | expand -t 18

# --no-compile: pip would byte-compile all ~7000 modules of the dev extra (about 45 s of CPU on the
# 2-core machine, two thirds of the install); Python compiles those imported on first use instead
# (and caches them: PYTHONDONTWRITEBYTECODE is not passed on, below)
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=24"
	$(PY) -m pip install --quiet --no-compile -e ".[dev]"
	@touch $(STAMP)

venv: $(STAMP)  ## create .venv and install parakin with its dev extras

run: $(STAMP)  ## the main job: Sprint Z3 simulation (CSV, Fig. 4 plots, peaks, verification) in results/
	$(VENV)/bin/parakin simulate --preset sprint-z3 --out $(OUT)

# pytest: the tiers and the session-wide kernel cache (~/.cache/parakin-test/) are set in tests/conftest.py,
# the per-test timeout in [tool.pytest.ini_options] of pyproject.toml.  The tests run in one worker
# process per CPU (pytest-xdist, the dev extra); loadgroup keeps the tests that share an expensive
# module-scoped fixture in one worker (tests/conftest.py).  Bytecode is cached (the suite starts
# about 150 Python processes, each importing parakin from src/, and pytest rewrites every test
# module's asserts): an environment's PYTHONDONTWRITEBYTECODE would make each compile it all again.
PYTEST  = $(PY) -m pytest --durations=15 -n auto --dist loadgroup
unexport PYTHONDONTWRITEBYTECODE

# check-generated and pytest are independent (the first writes only to a temporary folder), so they run at
# the same time: both are CPU-bound, and together they keep both cores busy to the end (alone, each leaves
# one core idle for a while: the last derivation, the last slow tests)
test: $(STAMP) lint  ## everything, as CI runs it: ruff, then check-generated and the whole suite at once
	@echo "test: check-generated and pytest (the whole suite; tests/conftest.py marks the slow ones) at the same time"
	@$(MAKE) --no-print-directory -j2 check-generated test-suite

test-suite: $(STAMP)  ## the whole suite, without lint and check-generated
	@echo "pytest: the whole suite (tests/conftest.py marks the slow ones)"
	$(PYTEST)

test-fast: $(STAMP)  ## the quick tier: every test not marked slow (minutes; no SymPy, pip, Sphinx, cc runs)
	$(PYTEST) -m "not slow"

# under PYTHONHASHSEED=0; check-generated derives under other seeds, so that its byte comparison with
# generated/ is also a comparison of two hash seeds (derive/check.py)
regenerate: $(STAMP)  ## rebuild generated/ from derive/ (SymPy -> NumPy, CasADi, C)
	PYTHONHASHSEED=0 $(PY) -m parakin.derive --out generated

check-generated: $(STAMP)  ## fail if generated/ is stale or hash-dependent: regenerate (in parallel) and diff
	@echo "check-generated: is generated/ what derive/ writes now, under other PYTHONHASHSEED values?"
	$(PY) -m parakin.derive.check

bench: $(STAMP)  ## throughput, op counts, memory, regeneration time (prints, never asserts)
	$(PY) benchmarks/run.py

docs: $(STAMP)  ## the documentation site (Sphinx) into docs/_build/html, warnings as errors
	$(PY) -m sphinx -W --keep-going -b html docs docs/_build/html

lint: $(STAMP)  ## ruff (part of make test)
	$(VENV)/bin/ruff check src derive tests benchmarks

clean:  ## remove the venv, caches and results (the tests' kernel cache only if it is .cache-test/)
	rm -rf $(VENV) $(OUT) docs/_build docs/api/generated .pytest_cache .ruff_cache .cache-test build *.egg-info src/*.egg-info
