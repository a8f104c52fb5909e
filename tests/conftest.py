"""Settings for every test process: one torch/OpenMP/BLAS thread each.

`make test` runs the suite on one pytest-xdist worker per core, and several tests start process
pools or subprocesses of their own; a thread pool per core in each of them would oversubscribe
the cores (and make the timing-sensitive tests flaky). The Makefile exports OMP_NUM_THREADS=1;
this covers a plain ``pytest`` too. It runs before any test module imports numpy or torch, in
the xdist controller before it starts the workers (which inherit its environment), and in
each worker; a value set by hand is kept.
"""

from __future__ import annotations

import os

import pytest

for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

# The slowest files first (6-60 s each with two workers on the 2-core machine: process pools,
# sweeps, closed-loop flights, reconstructions): `make test` hands whole files to its workers in
# collection order (`--dist loadfile --no-loadscope-reorder`; a file's module fixtures are then
# built once), so that none of them starts last while the other worker sits idle. A file that
# grows past a few seconds (`pytest --durations=0`) belongs here.
FIRST = ("test_sweep.py", "test_study.py", "test_grid.py", "test_reconstruction.py",
         "test_committed_results.py", "test_tube_coverage.py", "test_lighting.py",
         "test_methods_pipeline.py", "test_fast_training.py", "test_envelope.py")


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The files of FIRST first, in that order; every other file after them as collected (a
    stable sort: each file's tests stay together and in their order)."""
    rank = {name: i for i, name in enumerate(FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(FIRST)))
