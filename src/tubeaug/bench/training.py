"""Training throughput: the fast path against the baseline path (fp32, batch 32), in one run.

Every configuration trains the default visuomotor policy (~0.29 M parameters, 64x64 images)
through :func:`tubeaug.learning.training.trainer.train` on the same HDF5 file (written with
:func:`tubeaug.learning.data.store.write_dataset` from :func:`~tubeaug.learning.data.synthetic.
regression_samples`), one epoch per timed block, so the numbers include the real data path.
Each configuration runs in its own worker process (the CPU tuning of the fast path changes
process-wide state that the baseline must not inherit); the parent lets one worker at a time
run a block, alternating the configurations ``repeats`` times, and reports medians, so a
neighbour's load shifts every configuration alike. Results:

- ``train_samples_per_s``: the fast path (``TrainConfig`` defaults, ``batch_size``);
- ``train_samples_per_s_fp32_b32``: the baseline path: fp32, batch 32, contiguous layout,
  torch's default Adam, no runtime tuning (a plain PyTorch loop; its batches come from the same
  in-memory gather, a small share of a step: ``docs/learning.md``);
- ``train_speedup``: their ratio (``train_speedup_paired``: the median of the ratios within
  each repetition, less sensitive to load that drifts during the run);
- ``train_speedup_per_core``: the same per core: each block's samples/s divided by its CPU
  share (CPU seconds per wall second, ``*_cpu_share``), the median over blocks, fast over
  baseline (a path on 2 threads that keeps 1.6 cores busy is charged 1.6 cores);
  ``<name>_samples_per_s_per_core`` and ``<name>_speedup_per_core`` for every configuration;
- optional ``train_samples_per_s_<name>`` for the extra configurations of :data:`EXTRA`
  (``fast_b<B>``: the fast path at batch B, ``fast_2threads``, ``fast_lazy``: chunk-cached
  HDF5 reads instead of in-memory tensors, ``fast_bf16``: bf16 forced, ``fast_fp32`` and
  ``fast_fp32_b32``: fp32 forced (at batch 32: the main job's), ``fast_fp32_b<B>``: fp32 at
  batch B; ``main_job``: the training settings of the main job before stop 40, on the
  default network (fp32, batch 32, ``PhotometricJitter(p=0.8)``; a cosine rate costs
  nothing); ``consistency_job``: that with the paired light-step loss on the state head;
  ``learn_quick``, ``learn_quick_serial``, ``learn_fast``: a learn preset's own training on
  its own network exactly (:data:`PRESET_JOBS`: the main job, it without the prefetch on 2
  threads, ``--preset fast``); ``no_tune``, ``no_channels_last``, ``no_fused``: the fast path
  without that part);
- ``*_cpu_share``: CPU seconds per wall second of a block (< 1: the core was shared);
- ``profile_*``: where a fast-path step's time goes (data: the gather and
  :meth:`StepEngine.prepare`, with the policy's fixed input layers; forward, backward,
  optimiser step; fractions of wall time, measured on the same engine ``train()`` uses) and
  the top
  operators by self CPU time;
- context: ``precision`` (resolved), ``threads``, ``batch_size``, the machine (``cpu_model``,
  ``cpus``, ``cpu_flags``, ``cpu_native_bf16``), ``load_avg_1min_start`` / ``_end``,
  ``torch_version``.

:func:`learning_quality` measures what a batch size and learning rate learn for a fixed number of
samples (validation loss through ``train()``) on the regression task and on
:func:`tube_like_samples`, a dataset with the structure of tube-augmented data.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import tempfile
import time
from collections.abc import Iterable
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from tubeaug.errors import require
from tubeaug.experiments.learn import learn_preset
from tubeaug.learning.data.records import AugmentedSamples
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import fake_demonstration, regression_samples, spot_images
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy
from tubeaug.learning.training.consistency import Consistency
from tubeaug.learning.training.jitter import PhotometricJitter
from tubeaug.learning.training.trainer import (
    StepEngine,
    TrainConfig,
    epoch_batches,
    prepare_dataset,
    resolve_precision,
    runtime,
    train,
)
from tubeaug.machine import REPORTED_ISA, cpu_isa, cpu_model, native_bf16

DEFAULT_BATCH = 128  # the recommended batch (docs/learning.md)


class Overrides(TypedDict, total=False):
    """The :class:`TrainConfig` fields a benchmarked configuration sets (the rest: defaults)."""

    batch_size: int
    threads: int
    precision: str
    channels_last: bool
    fused_optimizer: bool
    in_memory: bool | None
    tune_runtime: bool
    photometric: PhotometricJitter | None
    consistency: Consistency | None
    prefetch: bool


#: the main job's training before stop 40 on the default network: fp32, batch 32, random cameras
MAIN_JOB: Overrides = {"precision": "fp32", "batch_size": 32,
                       "photometric": PhotometricJitter(p=0.8)}
BASELINE: Overrides = {"precision": "fp32", "batch_size": 32, "channels_last": False,
                       "fused_optimizer": False, "tune_runtime": False}
EXTRA: dict[str, Overrides] = {
    "fast_b32": {"batch_size": 32},
    "fast_b64": {"batch_size": 64},
    "fast_b128": {"batch_size": 128},
    "fast_b256": {"batch_size": 256},
    "fast_b512": {"batch_size": 512},
    "fast_2threads": {"threads": 2},
    "fast_lazy": {"in_memory": False},
    "fast_bf16": {"precision": "bf16"},  # forced: emulated (slow) on CPUs without native bf16
    "fast_fp32": {"precision": "fp32"},  # beside the default on a CPU with native bf16
    "fast_fp32_b32": {"precision": "fp32", "batch_size": 32},  # the main job's batch in fp32
    "fast_fp32_b64": {"precision": "fp32", "batch_size": 64},
    "fast_fp32_b128": {"precision": "fp32", "batch_size": 128},
    "fast_fp32_b256": {"precision": "fp32", "batch_size": 256},
    "main_job": MAIN_JOB,
    # that with the paired light-step loss of the main job (the state head, half of each batch
    # copied under a light step): its cost per sample beside main_job's
    "consistency_job": {**MAIN_JOB, "consistency": Consistency(weight=1.0, u=False)},
    # a learn preset's training exactly (PRESET_JOBS: its run.train on its run.policy network)
    "learn_quick": {},
    "learn_quick_serial": {"prefetch": False, "threads": 2},
    "learn_fast": {},
    # the fast path without one of its parts (an ablation)
    "no_tune": {"tune_runtime": False},
    "no_channels_last": {"channels_last": False},
    "no_fused": {"fused_optimizer": False},
}


#: the configurations that train a learn preset's own network (its ``run.policy``) with its own
#: ``run.train`` (precision, batch, threads, random cameras, consistency, prefetch) under
#: their :data:`EXTRA` overrides: the main job (``learn_quick.yaml``), it without the
#: prefetch on 2 threads, and ``--preset fast`` (the main job's design before the consistency
#: loss); the other configurations train the default network
PRESET_JOBS = {"learn_quick": "quick", "learn_quick_serial": "quick", "learn_fast": "fast"}


def preset_training(preset: str, overrides: Overrides) -> tuple[Overrides, PolicyConfig]:
    """The training of the learn preset ``preset`` as overrides, updated by ``overrides``, and
    its network."""
    run = learn_preset(preset).run
    t = run.train
    own: Overrides = {"precision": t.precision, "batch_size": t.batch_size,
                      "threads": t.threads, "photometric": t.photometric,
                      "consistency": t.consistency, "prefetch": t.prefetch}
    return {**own, **overrides}, run.policy


def _worker(conn: Connection, path: str, overrides: Overrides, seed: int,
            network: PolicyConfig | None) -> None:
    """Serve "block" (one timed epoch through train()) and "profile" requests until "stop"."""
    import torch

    cfg = TrainConfig(epochs=1, val_fraction=0.0, progress=False, seed=seed, **overrides)
    torch.set_num_threads(cfg.threads)
    with tempfile.TemporaryDirectory(prefix="tubeaug-bench-train-") as tmp:
        n = 0
        while True:
            cmd = conn.recv()
            if cmd == "stop":
                break
            if isinstance(cmd, tuple) and cmd[0] == "profile":
                conn.send(_profile(path, cfg, seed, steps=cmd[1]))
                continue
            torch.manual_seed(seed)
            policy = VisuomotorPolicy(network)
            n += 1
            c0, w0 = time.process_time(), time.perf_counter()
            result = train(policy, path, cfg, Path(tmp) / f"run{n}")
            share = (time.process_time() - c0) / (time.perf_counter() - w0)
            conn.send({"samples_per_s": result.history[-1].samples_per_s, "cpu_share": share,
                       "precision": resolve_precision(cfg.precision, cfg.device)})


def _profile(path: str, cfg: Any, seed: int, steps: int) -> dict[str, Any]:
    """Phase fractions of ``steps`` fast-path steps and the top operators of 10 more."""
    import torch
    from torch.profiler import ProfilerActivity, profile

    torch.manual_seed(seed)
    policy = VisuomotorPolicy()
    dataset = prepare_dataset(path, policy, cfg)
    rows = np.arange(len(dataset))
    policy.fit_normalization(dataset.statistics(rows))
    engine = StepEngine(policy, dataset, cfg, resolve_precision(cfg.precision, cfg.device))
    batches = epoch_batches(dataset, rows, cfg, 0)
    batches = [batches[i % len(batches)] for i in range(steps + 15)]
    times = np.zeros(4)
    policy.train()
    with runtime(cfg):
        for i, b in enumerate(batches[:steps + 5]):
            t = [time.perf_counter()]
            batch = engine.prepare(engine.gather(b), 0, i)
            t.append(time.perf_counter())
            total, _, _ = engine.forward(batch)
            t.append(time.perf_counter())
            engine.backward(total)
            t.append(time.perf_counter())
            engine.step()
            t.append(time.perf_counter())
            if i >= 5:  # warm-up steps excluded
                times += np.diff(t)
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            for i, b in enumerate(batches[steps + 5:]):
                total, _, _ = engine.forward(engine.prepare(engine.gather(b), 0, i))
                engine.backward(total)
                engine.step()
    frac = times / times.sum()
    ops = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    all_us = sum(e.self_cpu_time_total for e in ops)
    top = "; ".join(f"{e.key} {100 * e.self_cpu_time_total / all_us:.1f}%" for e in ops[:10])
    return {"profile_data_frac": float(frac[0]), "profile_forward_frac": float(frac[1]),
            "profile_backward_frac": float(frac[2]), "profile_optimizer_frac": float(frac[3]),
            "profile_ms_per_step": float(1e3 * times.sum() / steps), "profile_top_ops": top}


LR_RULES = ("const", "sqrt", "linear")


def scaled_lr(batch_size: int, rule: str, base_lr: float = 1e-3, base_batch: int = 32) -> float:
    """Learning rate for ``batch_size``: ``base_lr`` (const), scaled by sqrt(B / 32) or B / 32."""
    ratio = batch_size / base_batch
    return base_lr * {"const": 1.0, "sqrt": ratio**0.5, "linear": ratio}[rule]


def tube_like_samples(steps: int, per_step: int, seed: int, image_size: int = 64,
                      window: int = 31) -> Any:
    """Samples shaped like tube-augmented data: ``per_step`` states drawn in a box around each
    step of a smooth trajectory, sharing that step's reference window; the label is a fixed
    feedback/feedforward law of the state and the window, clipped to U.

    The image shows the state's horizontal position (a spot); o_other is the velocity, roll and
    pitch; the height is not observed, so part of the label is not predictable (as with real
    data, the validation loss has a floor). Validation splits by steps hold out whole clusters.
    """
    demo = fake_demonstration(steps, seed, image_size=image_size, window=window, images=False)
    rng = np.random.default_rng([seed, 0x70BE])
    step = np.repeat(np.arange(steps), per_step)
    half = np.array([0.25, 0.25, 0.1, 0.3, 0.3, 0.1, 0.1, 0.1])
    x = demo.x_bar[step] + half * rng.uniform(-1.0, 1.0, (len(step), len(half)))
    ref = demo.reference[step]
    err = ref[:, 0] - x
    ahead = ref[:, min(10, window - 1)] - ref[:, 0]
    u = np.stack([0.4 * err[:, 0] + 0.3 * err[:, 3] + 0.5 * ahead[:, 3],
                  0.4 * err[:, 1] + 0.3 * err[:, 4] + 0.5 * ahead[:, 4],
                  1.0 * err[:, 2] + 0.5 * err[:, 5] + 0.5 * ahead[:, 5]], axis=1)
    cfg = PolicyConfig()
    u = np.clip(u, cfg.u_lower, cfg.u_upper)
    image = spot_images(0.5 + 0.3 * np.tanh(x[:, :2]), image_size)
    return AugmentedSamples(other=x[:, 3:], reference=ref, u=u, x_target=x, source_step=step,
                            image=image, seed=seed)


def learning_quality(batch_sizes: tuple[int, ...] = (32, 64, 128, 256, 512),
                     rules: tuple[str, ...] = ("sqrt",), datasets: tuple[str, ...] = (
                         "regression", "tube"), epochs: int = 8, samples: int = 16384,
                     seed: int = 0, base_lr: float = 1e-3, **train_overrides: Any
                     ) -> list[dict[str, Any]]:
    """Train the default visuomotor policy for ``epochs`` epochs of ``samples`` rows per
    (dataset, batch size, learning-rate rule scaling ``base_lr`` from batch 32) and return one
    record per run: validation losses (normalised MSE, whole steps held out) after every epoch,
    the final one and the best, and the median training throughput over the epochs after the
    first (not comparable between runs on a shared machine: use :func:`run` for that)."""
    import torch

    require(set(rules) <= set(LR_RULES), "bench.rules", f"must be among {LR_RULES}")
    require(set(datasets) <= {"regression", "tube"}, "bench.datasets",
            "must be among ('regression', 'tube')")
    out: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="tubeaug-bench-quality-") as tmp:
        for name in datasets:
            if name == "regression":
                data = regression_samples(samples, seed, image_size=64)
            else:
                data = tube_like_samples(max(1, samples // 50), 50, seed)
            path = write_dataset(Path(tmp) / f"{name}.h5", samples=[data])
            for batch in batch_sizes:
                for rule in rules:
                    lr = scaled_lr(batch, rule, base_lr)
                    cfg = TrainConfig(epochs=epochs, batch_size=batch, lr=lr, val_fraction=0.1,
                                      progress=False, seed=seed, **train_overrides)
                    torch.manual_seed(seed)
                    t0 = time.perf_counter()
                    res = train(VisuomotorPolicy(), path, cfg, Path(tmp) / f"{name}-{batch}-{rule}")
                    hist = res.history
                    out.append({
                        "dataset": name, "batch_size": batch, "rule": rule, "lr": cfg.lr,
                        "val_loss": hist[-1].val_loss, "val_u_loss": hist[-1].val_u_loss,
                        "best_val_loss": min(r.val_loss for r in hist),
                        "train_loss": hist[-1].train_loss,
                        "val_curve": [round(r.val_loss, 5) for r in hist],
                        "samples_per_s": float(np.median([r.samples_per_s for r in hist[1:]]
                                                         or [hist[0].samples_per_s])),
                        "seconds": time.perf_counter() - t0,
                        "load_avg_1min": os.getloadavg()[0],
                    })
    return out


def _ask(proc: Any, conn: Connection, request: Any) -> Any:
    """Send ``request`` to a worker and wait for its answer; fail if the worker died."""
    conn.send(request)
    while not conn.poll(1.0):
        if not proc.is_alive():
            raise RuntimeError(f"benchmark worker exited with code {proc.exitcode}")
    return conn.recv()


def run(samples: int = 8192, repeats: int = 5, batch_size: int = DEFAULT_BATCH,
        threads: int = 1, extra: tuple[str, ...] = ("fast_b32", "fast_2threads"),
        profile: bool = True, profile_steps: int = 40, seed: int = 0,
        baseline_threads: int | None = None) -> dict[str, Any]:
    """Measure the fast and the baseline training path in one run; returns a flat dict.

    Args:
        samples: rows of the synthetic HDF5 file (one epoch per timed block).
        repeats: timed blocks per configuration, interleaved (after one untimed warm-up each).
        batch_size: batch of the fast path.
        threads: torch threads of the fast path (and of the baseline unless
            ``baseline_threads`` is given).
        extra: more configurations to interleave, names of :data:`EXTRA`.
        profile: add the phase profile of the fast path (``profile_steps`` timed steps).
        seed: seeds the data and the initialisation.
        baseline_threads: torch threads of the baseline path (default ``threads``): 1 compares
            a fast path that uses all cores with a single-threaded baseline.
    """
    require(repeats >= 1, "bench.repeats", "must be >= 1")
    require(profile_steps >= 1, "bench.profile_steps", "must be >= 1")
    require(samples >= batch_size, "bench.samples", "must be at least one batch")
    unknown = set(extra) - set(EXTRA)
    require(not unknown, "bench.extra", f"unknown {sorted(unknown)}; known: {sorted(EXTRA)}")
    base_threads = threads if baseline_threads is None else baseline_threads
    configs = _configs(batch_size, threads, base_threads, extra)
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="tubeaug-bench-train-") as tmp:
        path = write_dataset(Path(tmp) / "train.h5",
                             samples=[regression_samples(samples, seed, image_size=64)])
        results, profiled = _measure(configs, path, seed, repeats,
                                     profile_steps if profile else None)
    return {**profiled, **_throughputs(results, extra),
            "precision": results["fast"][0]["precision"], "threads": threads,
            "baseline_threads": base_threads, "batch_size": batch_size, "samples": samples,
            "repeats": repeats, **_context(load_start),
            "config_fast": dataclasses.asdict(TrainConfig(**configs["fast"]))}


def _configs(batch_size: int, threads: int, base_threads: int, extra: tuple[str, ...]
             ) -> dict[str, Overrides]:
    """The configurations to measure, by name: "fast", "fp32_b32" (the baseline path) and
    ``extra``; each checked here (a bad value fails now, not inside a worker)."""
    fast: Overrides = {"batch_size": batch_size, "threads": threads}
    configs: dict[str, Overrides] = {"fast": fast,
                                     "fp32_b32": {**BASELINE, "threads": base_threads}}
    configs.update({name: (preset_training(PRESET_JOBS[name], EXTRA[name])[0]
                           if name in PRESET_JOBS else {**fast, **EXTRA[name]})
                    for name in extra})
    for overrides in configs.values():
        TrainConfig(**overrides)
    return configs


def _measure(configs: dict[str, Overrides], path: Path, seed: int, repeats: int,
             profile_steps: int | None) -> tuple[dict[str, list[dict[str, Any]]], dict[str, Any]]:
    """One worker process per configuration; ``repeats`` timed blocks of each, interleaved,
    after one untimed warm-up round; then the fast path's profile (unless ``profile_steps`` is
    None). Returns each configuration's block results and the profile's entries."""
    ctx = mp.get_context("spawn")
    results: dict[str, list[dict[str, Any]]] = {name: [] for name in configs}
    profiled: dict[str, Any] = {}
    workers: dict[str, tuple[Any, Connection]] = {}
    try:
        for name, overrides in configs.items():
            parent, child = ctx.Pipe()
            network = learn_preset(PRESET_JOBS[name]).run.policy if name in PRESET_JOBS else None
            proc = ctx.Process(target=_worker,
                               args=(child, str(path), overrides, seed, network),
                               daemon=True)
            proc.start()
            workers[name] = (proc, parent)
        for rep in range(repeats + 1):
            for name, (proc, conn) in workers.items():
                got = _ask(proc, conn, "block")
                if rep > 0:
                    results[name].append(got)
        if profile_steps is not None:
            profiled = _ask(*workers["fast"], ("profile", profile_steps))
    finally:
        _stop(workers.values())
    return results, profiled


def _stop(workers: Iterable[tuple[Any, Connection]]) -> None:
    """Ask every worker to stop; terminate those still alive after 30 s."""
    for proc, conn in workers:
        try:
            conn.send("stop")
        except (BrokenPipeError, OSError):
            pass
        proc.join(timeout=30)
        if proc.is_alive():
            proc.terminate()


def _throughputs(results: dict[str, list[dict[str, Any]]], extra: tuple[str, ...]
                 ) -> dict[str, Any]:
    """Median samples/s of each configuration, the speed-ups, every block's samples/s and the
    CPU share of each configuration."""
    med = {name: float(np.median([r["samples_per_s"] for r in rs]))
           for name, rs in results.items()}
    out: dict[str, Any] = {
        "train_samples_per_s": med["fast"],
        "train_samples_per_s_fp32_b32": med["fp32_b32"],
        "train_speedup": med["fast"] / med["fp32_b32"],
        # the ratio within each repetition (neighbouring blocks see similar load), the median
        "train_speedup_paired": float(np.median(
            [f["samples_per_s"] / b["samples_per_s"]
             for f, b in zip(results["fast"], results["fp32_b32"], strict=True)])),
    }
    for name in extra:
        out[f"train_samples_per_s_{name}"] = med[name]
    # per core: each block's rate over the CPU it used (a neighbour's load lowers the share of
    # a one-thread path; a two-thread path is charged for both cores it keeps busy)
    per_core = {name: float(np.median([r["samples_per_s"] / max(r["cpu_share"], 1e-9)
                                       for r in rs])) for name, rs in results.items()}
    out["train_speedup_per_core"] = per_core["fast"] / per_core["fp32_b32"]
    for name, rs in results.items():
        out[f"{name}_samples_per_s_all"] = [round(r["samples_per_s"], 1) for r in rs]
        out[f"{name}_cpu_share"] = float(np.median([r["cpu_share"] for r in rs]))
        out[f"{name}_samples_per_s_per_core"] = per_core[name]
        out[f"{name}_speedup_per_core"] = per_core[name] / per_core["fp32_b32"]
    return out


def _context(load_start: float) -> dict[str, Any]:
    """The machine and its load around the run (:mod:`tubeaug.machine`)."""
    import torch

    return {"cpu_model": cpu_model(), "cpus": os.cpu_count() or 1,
            "cpu_flags": " ".join(cpu_isa(REPORTED_ISA, with_torch=True)),
            "cpu_native_bf16": native_bf16(),
            "load_avg_1min_start": float(load_start),
            "load_avg_1min_end": float(os.getloadavg()[0]),
            "torch_version": torch.__version__}


if __name__ == "__main__":  # pragma: no cover - manual use
    import json
    import sys

    kwargs = json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}
    print(json.dumps(run(**kwargs), indent=1))
