# All set-up is done by scripts/setup.sh (Debian packages for EGL, a venv, the package).
VENV ?= .venv
PY := $(VENV)/bin/python
export OMP_NUM_THREADS ?= 1
# pytest on one worker process per core (pytest-xdist; PYTEST_WORKERS=0: all in one process),
# handed whole files, the slowest first (tests/conftest.py)
PYTEST_WORKERS ?= auto
XDIST := -n $(PYTEST_WORKERS) --dist loadfile --no-loadscope-reorder

.PHONY: setup run test test-slow lint bench lock clean

setup:
	@VENV=$(VENV) bash scripts/setup.sh

run: setup
	$(VENV)/bin/tubeaug learn --preset quick --out runs/learn

test: setup
	$(VENV)/bin/ruff check src tests examples
	$(VENV)/bin/mypy
	$(PY) -m pytest -q $(XDIST)

# the slow tests (benchmark smoke runs, long closed loops, the two-node Ray cluster, ...);
# exit status 5 (no test collected, e.g. every slow test deselected) is not a failure
test-slow: setup
	$(PY) -m pytest -q -m slow $(XDIST) || [ $$? -eq 5 ]

lint: setup
	$(VENV)/bin/ruff check src tests examples
	$(VENV)/bin/mypy

bench: setup
	$(VENV)/bin/tubeaug bench expert
	$(VENV)/bin/tubeaug bench render
	$(VENV)/bin/tubeaug bench policy

# constraints.txt (the versions scripts/setup.sh installs) from the venv: every package but the
# editable tubeaug and robomimic (pinned in setup.sh), local labels dropped (torch 2.13.0+cpu
# -> 2.13.0); the file's leading comment is kept
lock:
	@test -x $(PY) || { echo "no $(VENV): run make setup first" >&2; exit 1; }
	@{ sed -n '/^#/!q;p' constraints.txt 2>/dev/null; \
	  $(PY) -m pip freeze --exclude-editable --exclude robomimic \
	    | sed -E 's/^([^=]+==[^+]+)\+.*$$/\1/'; } > constraints.txt.new
	@if grep -v '^#' constraints.txt.new | grep -qv '=='; then \
	  echo "a package not pinned by version (installed from a path or URL?):" >&2; \
	  grep -v '^#' constraints.txt.new | grep -v '==' >&2; rm constraints.txt.new; exit 1; fi
	@mv constraints.txt.new constraints.txt
	@echo "constraints.txt: $$(grep -vc '^#' constraints.txt) packages"
