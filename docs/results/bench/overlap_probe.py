"""Where the main job's training step goes when its preparation overlaps it (stop 41).

A one-off probe, not a benchmark of the package: the main job's training (`--preset quick`:
its network, random cameras, consistency copies, batch 32, fp32, one torch thread) on
`regression_samples` images, 200 steps per block, blocks interleaved, medians of the blocks
after the first. Measures the step's two halves alone (the preparation: gather, random cameras,
copies, the fixed band-pass; the trained layers: forward, backward, Adam), the serial step,
the preparation in one background thread (`train.prefetch`'s own `ahead`) and in one forked
process (its batches sent back as numpy arrays). Run from the repository root:

    python docs/results/bench/overlap_probe.py > docs/results/bench/overlap-probe-amd-1.json
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from tubeaug.bench.training import preset_training
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import VisuomotorPolicy
from tubeaug.learning.training.prefetch import ahead
from tubeaug.learning.training.step import Prepared
from tubeaug.learning.training.trainer import (
    StepEngine,
    TrainConfig,
    epoch_batches,
    prepare_dataset,
    resolve_precision,
    runtime,
)
from tubeaug.machine import cpu_isa, cpu_model

STEPS, BLOCKS = 200, 4

overrides, network = preset_training("quick", {"prefetch": False})
cfg = TrainConfig(epochs=1, val_fraction=0.0, progress=False, seed=0, **overrides)
torch.set_num_threads(1)
tmp = Path(tempfile.mkdtemp())
path = write_dataset(tmp / "train.h5", samples=[regression_samples(8192, 0, image_size=64)])
torch.manual_seed(0)
policy = VisuomotorPolicy(network)
dataset = prepare_dataset(path, policy, cfg)
rows = np.arange(len(dataset))
policy.fit_normalization(dataset.statistics(rows))
engine = StepEngine(policy, dataset, cfg, resolve_precision(cfg.precision, cfg.device))
batches = epoch_batches(dataset, rows, cfg, 0)[:STEPS]
policy.train()


def prepare(i: int) -> Prepared:
    return engine.prepare(engine.gather(batches[i]), 0, i)


def train_step(p: Prepared) -> None:
    total, _, _ = engine.forward(p)
    engine.backward(total)
    engine.step()


def prepare_only() -> None:
    for i in range(STEPS):
        prepare(i)


PREPARED = [prepare(i) for i in range(STEPS)]


def layers_only() -> None:
    for p in PREPARED:
        train_step(p)


def serial() -> None:
    for i in range(STEPS):
        train_step(prepare(i))


def thread() -> None:  # the trainer's own prefetch
    for p in ahead(prepare(i) for i in range(STEPS)):
        train_step(p)


def _worker(queue: mp.Queue) -> None:
    torch.set_num_threads(1)
    for i in range(STEPS):
        p = prepare(i)
        queue.put(({k: v.numpy() for k, v in p.batch.items()}, p.copies))
    queue.put(None)


def process() -> None:
    ctx = mp.get_context("fork")
    queue = ctx.Queue(maxsize=2)
    proc = ctx.Process(target=_worker, args=(queue,), daemon=True)
    proc.start()
    while (item := queue.get()) is not None:
        batch, copies = item
        train_step(Prepared({k: torch.from_numpy(v) for k, v in batch.items()}, copies))
    proc.join()


WAYS = {"preparation_alone": prepare_only, "trained_layers_alone": layers_only,
        "serial": serial, "prefetch_thread": thread, "prefetch_process": process}
ms: dict[str, list[float]] = {k: [] for k in WAYS}
load = os.getloadavg()[0]
with runtime(cfg):
    for _ in range(BLOCKS):
        for name, run in WAYS.items():
            t0 = time.perf_counter()
            run()
            ms[name].append(1e3 * (time.perf_counter() - t0) / STEPS)
print(json.dumps({
    "ms_per_step_median": {k: float(np.median(v[1:])) for k, v in ms.items()},
    "ms_per_step_blocks": ms, "steps_per_block": STEPS, "batch_size": cfg.batch_size,
    "threads": 1, "cpu_model": cpu_model(), "cpu_isa": cpu_isa(),
    "load_avg_1min_start": load, "load_avg_1min_end": os.getloadavg()[0],
    "torch_version": torch.__version__}, indent=2))
