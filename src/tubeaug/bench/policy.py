"""Policy cost: batch-1 latency in torch and in ONNX Runtime (the paper's Table III), and
training throughput at batch 32, measured in one process.

- ``policy_torch_ms_*``: :class:`TorchPolicy.act` of the default visuomotor policy (~0.48 M
  parameters) on a 64x64 image, wall time per call including the input copies [ms];
- ``policy_onnx_ms_*``: the same through :class:`OnnxPolicy.act` (single-threaded session);
- ``onnx_speedup_vs_torch``: ratio of the medians;
- ``train_samples_per_s``: training steps (forward, backward, Adam) of the same network at
  batch 32 through :func:`tubeaug.learning.trainer.train` on an in-memory synthetic dataset,
  the second epoch (the first warms up), validation excluded;
- context: ``threads`` (torch intra-op threads used everywhere here), ``load_avg_1min`` (the
  machine's load when the run started: on a shared machine the numbers depend on it).

The lead's ``tubeaug bench policy`` adds the expert's time per action and augmentation rates.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import torch

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.learning.augment import AugmentConfig, TubeLaw, tube_augment
from tubeaug.learning.collect import collect
from tubeaug.learning.inference import OnnxPolicy, TorchPolicy, export_onnx
from tubeaug.learning.policy import VisuomotorPolicy
from tubeaug.learning.store import write_dataset
from tubeaug.learning.synthetic import regression_samples
from tubeaug.learning.trainer import TrainConfig, train
from tubeaug.trajectories.config import LemniscateParams, TrajectoryConfig
from tubeaug.vision.renderer import Renderer


def _summary(prefix: str, seconds: np.ndarray) -> dict[str, float]:
    ms = seconds * 1e3
    return {f"{prefix}_median": float(np.median(ms)), f"{prefix}_mean": float(ms.mean()),
            f"{prefix}_std": float(ms.std()), f"{prefix}_min": float(ms.min()),
            f"{prefix}_max": float(ms.max()), f"{prefix}_p99": float(np.percentile(ms, 99))}


def _time_calls(act: Callable[[Mapping[str, np.ndarray]], np.ndarray],
                obs: Mapping[str, np.ndarray], repeats: int, warmup: int) -> np.ndarray:
    for _ in range(warmup):
        act(obs)
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        act(obs)
        out[i] = time.perf_counter() - t0
    return out


def run(threads: int = 1, repeats: int = 3000, warmup: int = 300, train_samples: int = 3200,
        seed: int = 0) -> dict[str, float]:
    """Measure policy latency and training throughput; returns a flat dict of numbers.

    Args:
        threads: torch intra-op threads and ONNX Runtime intra-op threads.
        repeats: timed batch-1 calls per backend (after ``warmup`` untimed ones).
        train_samples: synthetic training samples per epoch (two epochs are run).
        seed: seeds the network's initialisation and the synthetic data.
    """
    load = os.getloadavg()[0]
    old_threads = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with tempfile.TemporaryDirectory(prefix="tubeaug-bench-") as tmp:
            root = Path(tmp)
            data = write_dataset(root / "train.h5", samples=[
                regression_samples(train_samples, seed, image_size=64)])
            torch.manual_seed(seed)
            policy = VisuomotorPolicy()
            cfg = TrainConfig(epochs=2, batch_size=32, val_fraction=0.0, threads=threads,
                              progress=False, seed=seed)
            result = train(policy, data, cfg, root / "run")
            onnx_policy = OnnxPolicy(export_onnx(result.policy, root / "policy.onnx"), threads)
            torch_policy = TorchPolicy(result.policy)
            sample = regression_samples(1, seed + 1, image_size=64)
            assert sample.image is not None
            obs = {"other": sample.other[0], "reference": sample.reference[0],
                   "image": sample.image[0]}
            t_onnx = _time_calls(onnx_policy.predict, obs, repeats, warmup)
            t_torch = _time_calls(torch_policy.predict, obs, repeats, warmup)
    finally:
        torch.set_num_threads(old_threads)
    out: dict[str, float] = {}
    out.update(_summary("policy_torch_ms", t_torch))
    out.update(_summary("policy_onnx_ms", t_onnx))
    out["onnx_speedup_vs_torch"] = out["policy_torch_ms_median"] / out["policy_onnx_ms_median"]
    out["train_samples_per_s"] = float(result.history[-1].samples_per_s)
    out["policy_params"] = float(result.policy.num_parameters())
    out.update(_expert_and_augmentation())
    out["policy_speedup_vs_expert"] = (out["expert_ms_median"]
                                       / out["policy_onnx_ms_median"])
    out["threads"] = float(threads)
    out["load_avg_1min"] = float(load)
    return out


def _expert_and_augmentation(duration_s: float = 30.0, samples_per_step: int = 50
                             ) -> dict[str, float]:
    """The expert's time per action on one noise episode (Table III's other row), and the
    throughput of tube augmentation with and without rendering, in this same process."""
    trajectory = TrajectoryConfig(lemniscate=LemniscateParams(duration=duration_s))
    task = build_task(TaskConfig(trajectory=trajectory))
    demos, _ = collect(task, "noise", [0])
    demo = demos[0]
    out = _summary("expert_ms", demo.timing_ms / 1e3)
    law = TubeLaw.of_design(task.design)
    cfg = AugmentConfig(samples_per_step=samples_per_step)
    t0 = time.perf_counter()
    n = len(tube_augment(demo, law, cfg))
    out["augment_sa_samples_per_s"] = n / (time.perf_counter() - t0)
    with Renderer() as renderer:
        t0 = time.perf_counter()
        n = len(tube_augment(demo, law, cfg, render=renderer.render_states))
        out["augment_vsa_samples_per_s"] = n / (time.perf_counter() - t0)
    return out
