"""The next training step's batch made while the current one trains (``train.prefetch``).

A step of the main job's network at batch 32 is mostly fixed costs: on two torch threads it is
only 1.05-1.07x faster than on one (``docs/learning.md``, "Prefetching the next batch"), so the
second core idles. Half of a step's time is not the network's trained layers but its batch's
preparation (:meth:`~tubeaug.learning.training.step.StepEngine.prepare`: the gather, the
random cameras, the consistency copies and the fixed band-pass of the input), which no
gradient goes through. :func:`ahead` runs that preparation for step i + 1 in one background
thread, on one torch thread, while the caller trains step i.

What a run computes does not change: every batch's draws come from streams seeded by (seed,
epoch, step), not from the order in which threads run, and the preparation reads nothing a
step writes (the dataset's tensors, the policy's fixed layers and its normalisation buffers,
which training does not change). A run with ``threads: 1`` gives the same weights bit for bit
with and without it (``tests/test_prefetch.py``); with more threads the serial run's
preparation computes on those threads, whose float rounding may differ from one thread's.
"""

from __future__ import annotations

from collections.abc import Generator, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

import torch

T = TypeVar("T")

_END = object()


def _one_thread() -> None:
    # the worker's own OpenMP and MKL thread counts (thread-local); the caller's stay as set
    torch.set_num_threads(1)


def ahead(items: Iterator[T], enabled: bool = True) -> Generator[T, None, None]:
    """``items`` in order, each computed in a background thread (one torch thread) while the
    caller works on the one before; ``enabled`` False: ``items`` itself.

    ``items`` is advanced only by the background thread. An exception raised while making an
    item is raised here, at that item. When the caller stops early (an exception, a break),
    the item already under way is finished and dropped, and nothing more is made."""
    if not enabled:
        yield from items
        return
    with ThreadPoolExecutor(max_workers=1, initializer=_one_thread,
                            thread_name_prefix="tubeaug-prefetch") as pool:
        pending = pool.submit(next, items, _END)
        while True:
            item = pending.result()
            if item is _END:
                return
            pending = pool.submit(next, items, _END)
            yield item  # type: ignore[misc]
