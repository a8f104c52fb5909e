# All set-up is done by scripts/setup.sh (Debian packages for EGL, a venv, the package).
VENV ?= .venv
PY := $(VENV)/bin/python
export OMP_NUM_THREADS ?= 1

.PHONY: setup run test test-slow lint bench clean

setup:
	@VENV=$(VENV) bash scripts/setup.sh

run: setup
	$(VENV)/bin/tubeaug learn --preset quick --out runs/learn

test: setup
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/mypy
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

lint: setup
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/mypy

bench: setup
	$(VENV)/bin/tubeaug bench expert
	$(VENV)/bin/tubeaug bench render
	$(VENV)/bin/tubeaug bench policy
