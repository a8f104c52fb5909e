"""Policy cost: batch-1 latency of the inference options and of the expert (the paper's Table
III), and training throughput at batch 32, measured in one process.

- ``inference``: :func:`tubeaug.bench.inference.measure` of the main job's network
  (:func:`main_job_network`: the ``run.policy`` of ``learn_quick.yaml``, ~0.18 M parameters,
  64x64 images, its band-pass input in the graph), trained briefly on synthetic samples: every
  candidate runner's latency (median, p99, ...)
  and max action error against torch, timed interleaved with the expert replaying a recorded
  flight; the flight's rendered observations are the timed inputs, and with synthetic samples
  the inputs of the error check;
- ``policy_torch_ms_*`` / ``policy_onnx_ms_*``: median, p99, mean, min of the torch runner and of
  the deployment default (:class:`OnnxPolicy` on the folded graph) from that table [ms];
- ``onnx_speedup_vs_torch``: ratio of the medians;
- ``policy_speedup_vs_expert``: the expert's median time per action (interleaved replay) over
  the default's median; ``agent_speedup_vs_expert`` the same with the whole agent step;
  ``policy_speedup_vs_expert_flight`` uses the expert's median in its own flight instead
  (``expert_ms_*``: measured earlier in the run, with the simulator between its steps, so under
  other load and colder caches than the policy's calls);
- ``loop_{expert,default,explicit}_ms_*``: time per step in the closed loop, the expert flying
  three rendered episodes and agents with the default ONNX runner and the explicit one (explicit
  normalisation nodes, ``session.run``) acting in shadow on the same observations
  (:func:`tubeaug.bench.inference.in_loop`), and
  ``agent_speedup_vs_expert_loop``, the ratio of the expert's and the default agent's medians;
- ``train_samples_per_s`` (the fast path: batch 128, channels-last, fused Adam, in-memory
  uint8 batches, bf16 where the CPU has it, ``train_threads`` threads),
  ``train_samples_per_s_fp32_b32`` (the baseline path: fp32, batch 32, one thread) and their
  ratio ``train_speedup``: :func:`tubeaug.bench.training.run` through the real data path (an
  HDF5 file read by :func:`tubeaug.learning.training.trainer.train`'s loader), interleaved in one
  run (``train_*`` keys: all of its numbers, the phase profile included);
- ``network_{default,16_32_32}_train_samples_per_s`` and
  ``network_{default,16_32_32}_onnx_ms_median``: the shipped network against the reference
  16-32-32 network (:data:`REFERENCE_16_32_32`) in the same run, interleaved (training at
  batch 32 on ``threads`` threads; batch-1 ONNX latency on the flight's observations), with
  ``network_train_speedup_vs_16_32_32`` and
  ``network_latency_speedup_vs_16_32_32``;
- context: ``threads`` (torch intra-op threads used everywhere here), ``load_avg_1min`` (the
  machine's load when the run started: on a shared machine the numbers depend on it).

The lead's ``tubeaug bench policy`` adds the expert's time per action and augmentation rates.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tubeaug.agent import Observation
from tubeaug.bench import inference, training
from tubeaug.dynamics.state import OTHER_INDEX
from tubeaug.envs.task import Task, TaskConfig, build_task
from tubeaug.experiments.learn import main_job_config
from tubeaug.learning.data.records import Demonstration
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.deployment.inference import OnnxPolicy, export_onnx
from tubeaug.learning.imitation.augment import AugmentConfig, TubeLaw, tube_augment
from tubeaug.learning.imitation.collect import collect
from tubeaug.learning.networks.policy import PolicyConfig, PolicyNet, VisuomotorPolicy
from tubeaug.learning.training.trainer import TrainConfig, train
from tubeaug.trajectories.config import LemniscateParams, TrajectoryConfig
from tubeaug.vision.render.renderer import Renderer


def _summary(prefix: str, seconds: np.ndarray) -> dict[str, float]:
    ms = seconds * 1e3
    return {f"{prefix}_median": float(np.median(ms)), f"{prefix}_mean": float(ms.mean()),
            f"{prefix}_std": float(ms.std()), f"{prefix}_min": float(ms.min()),
            f"{prefix}_max": float(ms.max()), f"{prefix}_p99": float(np.percentile(ms, 99))}


def run(threads: int = 1, repeats: int = 3000, warmup: int = 300, train_samples: int = 3200,
        seed: int = 0, error_samples: int = 200, torch_compile: bool = False,
        train_threads: int | None = None, train_repeats: int = 3) -> dict[str, Any]:
    """Measure policy latency and training throughput; returns a dict of numbers (the
    ``inference`` entry nested).

    Args:
        threads: torch intra-op threads and ONNX Runtime intra-op threads.
        repeats: timed batch-1 calls per candidate (after ``warmup`` untimed ones).
        train_samples: synthetic training samples per epoch of the network whose inference is
            timed (two epochs).
        seed: seeds the network's initialisation and the synthetic data.
        error_samples: synthetic samples in the error check (besides the flight's steps).
        torch_compile: also measure ``torch.compile`` (about a minute of compilation).
        train_threads: torch threads of the fast training path (default: all cores); the
            baseline path (fp32, batch 32) keeps its one thread.
        train_repeats: timed epochs per training configuration.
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
            policy = VisuomotorPolicy(main_job_network())
            cfg = TrainConfig(epochs=2, batch_size=32, val_fraction=0.0, threads=threads,
                              progress=False, seed=seed)
            result = train(policy, data, cfg, root / "run")
    finally:
        torch.set_num_threads(old_threads)
    out: dict[str, Any] = {}
    fast_threads = train_threads if train_threads is not None else (os.cpu_count() or 1)
    speed = training.run(threads=fast_threads, baseline_threads=1, repeats=train_repeats,
                         extra=("fast_b32",), seed=seed)
    out.update({k if k.startswith("train_") else f"train_{k}": v for k, v in speed.items()})
    out["policy_params"] = float(result.policy.num_parameters())
    expert, task, demo = _expert_and_augmentation()
    out.update(expert)
    synthetic = regression_samples(error_samples, seed + 1, image_size=64)
    assert synthetic.image is not None
    observations = _flight_observations(demo)
    error_inputs = [{"other": synthetic.other[i], "reference": synthetic.reference[i],
                     "image": synthetic.image[i]} for i in range(error_samples)]
    error_inputs += [inference._inputs_of(o) for o in observations]
    lat = inference.measure(result.policy, error_inputs, observations, task.new_expert,
                            repeats=repeats, warmup=warmup, threads=threads, seed=seed,
                            torch_compile=torch_compile)
    out["inference"] = lat
    table = lat["candidates"]
    for prefix, name in (("policy_torch_ms", "torch_eager"), ("policy_onnx_ms", lat["default"])):
        for key in ("median", "p99", "mean", "min"):
            out[f"{prefix}_{key}"] = table[name][f"{key}_ms"]
    out["onnx_speedup_vs_torch"] = out["policy_torch_ms_median"] / out["policy_onnx_ms_median"]
    out["policy_speedup_vs_expert"] = lat["policy_speedup_vs_expert"]
    out["agent_speedup_vs_expert"] = lat["agent_speedup_vs_expert"]
    out["policy_speedup_vs_expert_flight"] = (out["expert_ms_median"]
                                              / out["policy_onnx_ms_median"])
    with tempfile.TemporaryDirectory(prefix="tubeaug-bench-") as tmp:
        runners = {
            "default": OnnxPolicy(export_onnx(result.policy, Path(tmp) / "folded.onnx")),
            "explicit": OnnxPolicy(export_onnx(result.policy, Path(tmp) / "explicit.onnx",
                                               fold_normalization=False), io_binding=False)}
        with Renderer() as renderer:
            def fly(agents: list[Any], seeds: list[int]) -> None:
                task.fly(agents, seeds, "noise", render=renderer.render_states)

            out.update(inference.in_loop(fly, task.new_expert, runners))
    out["agent_speedup_vs_expert_loop"] = (out["loop_expert_ms_median"]
                                           / out["loop_default_ms_median"])
    out.update(_networks(result.policy, train_samples, observations, threads, seed))
    out["threads"] = float(threads)
    out["load_avg_1min"] = float(load)
    return out


def main_job_network() -> PolicyConfig:
    """The network the main job trains and ships (``run.policy`` of ``learn_quick.yaml``): the
    one whose speed against the expert the benchmark reports."""
    return main_job_config().run.policy


#: The reference network of the comparison: each image standardised by its own statistics, conv
#: channels 16-32-32 (kernels 5-3-3, strides 2-2-2) without a 1 x 1 bottleneck, the whole
#: 32 x 8 x 8 map flattened into the first dense layer; benchmarked beside the shipped default
#: in every run (its place among the candidates: docs/results/network-candidates/README.md).
REFERENCE_16_32_32 = PolicyConfig(conv_channels=(16, 32, 32), conv_kernels=(5, 3, 3),
                                conv_strides=(2, 2, 2), encoder="dense", image_norm="per_image")


def _networks(default: PolicyNet, samples: int, observations: list[Observation], threads: int,
              seed: int, repeats: int = 3, calls: int = 1000) -> dict[str, float]:
    """The shipped network against :data:`REFERENCE_16_32_32` in the same process, interleaved:
    training samples/s (one epoch of the same data, batch 32, ``threads`` threads, ``repeats``
    times each; median) and the batch-1 ONNX latency on the flight's observations (median of
    ``repeats`` blocks of ``calls`` calls) [ms]; with their ratios. Training reads ``samples``
    synthetic rows from an HDF5 file, as the other training benchmarks do."""
    inputs = [inference._inputs_of(o) for o in observations]
    rates: dict[str, list[float]] = {"default": [], "16_32_32": []}
    latency: dict[str, list[float]] = {"default": [], "16_32_32": []}
    with tempfile.TemporaryDirectory(prefix="tubeaug-bench-") as tmp:
        root = Path(tmp)
        data = write_dataset(root / "train.h5", samples=[
            regression_samples(samples, seed, image_size=64)])
        torch.manual_seed(seed)
        reference = VisuomotorPolicy(REFERENCE_16_32_32)  # untrained: latency needs no weights
        reference.normalizer.load_state_dict(default.normalizer.state_dict())
        runners = {name: OnnxPolicy(export_onnx(p, root / f"{name}.onnx"))
                   for name, p in (("default", default), ("16_32_32", reference))}
        old_threads = torch.get_num_threads()
        torch.set_num_threads(threads)
        try:
            for r in range(repeats):
                for name, config in (("default", default.config),
                                     ("16_32_32", REFERENCE_16_32_32)):
                    torch.manual_seed(seed)
                    cfg = TrainConfig(epochs=1, batch_size=32, val_fraction=0.0,
                                      threads=threads, progress=False, seed=seed,
                                      tensorboard=False)
                    res = train(VisuomotorPolicy(config), data, cfg, root / f"{name}{r}")
                    rates[name].append(res.history[-1].samples_per_s)
                    runner = runners[name]
                    for i in range(100):
                        runner.predict(inputs[i % len(inputs)])
                    t0 = time.perf_counter()
                    for i in range(calls):
                        runner.predict(inputs[i % len(inputs)])
                    latency[name].append((time.perf_counter() - t0) / calls * 1e3)
        finally:
            torch.set_num_threads(old_threads)
    out = {f"network_{k}_train_samples_per_s": float(np.median(v)) for k, v in rates.items()}
    out.update({f"network_{k}_onnx_ms_median": float(np.median(v))
                for k, v in latency.items()})
    out["network_train_speedup_vs_16_32_32"] = (out["network_default_train_samples_per_s"]
                                                / out["network_16_32_32_train_samples_per_s"])
    out["network_latency_speedup_vs_16_32_32"] = (out["network_16_32_32_onnx_ms_median"]
                                                  / out["network_default_onnx_ms_median"])
    return out



def _expert_and_augmentation(duration_s: float = 30.0, samples_per_step: int = 50
                             ) -> tuple[dict[str, float], Task, Demonstration]:
    """The expert's time per action on one noise episode (Table III's other row), and the
    throughput of tube augmentation with and without rendering, in this same process; with the
    task and the episode's demonstration."""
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
    return out, task, demo


def _flight_observations(demo: Demonstration) -> list[Observation]:
    """The observations of a recorded flight, with images rendered at its true states."""
    with Renderer() as renderer:
        images = renderer.render_states(demo.x)[:, None]
    o = demo.x.copy()
    o[:, OTHER_INDEX] = demo.other
    return [Observation(t_index=i, o=o[i], reference=demo.reference[i], image=images[i],
                        state=demo.x[i]) for i in range(len(o))]
