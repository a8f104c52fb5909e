"""Rounds of (collect K demonstrations, augment, train, evaluate) for one method and seed.

This is the unit of work of the main job (``tubeaug learn``) and of the evaluation sweeps. Each
round's stages leave files behind (dataset, training checkpoints, a ``round.json`` written
atomically last), so a run that is killed resumes from the last finished stage: a finished
round is read back, a half-written dataset is redone, an interrupted training resumes from its
last finished epoch.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tubeaug.control.expert import RTMPCExpert
from tubeaug.errors import require
from tubeaug.eval.evaluate import ExpertBaseline, evaluate_policy
from tubeaug.eval.rollout import Agent
from tubeaug.eval.setup import Setup
from tubeaug.learning.augment import AugmentConfig, TubeLaw, iter_tube_samples
from tubeaug.learning.collect import collect
from tubeaug.learning.methods import MethodSpec
from tubeaug.learning.policy import PolicyConfig, PolicyNet, load_policy
from tubeaug.learning.trainer import TrainConfig, train

ROUND_FILE = "round.json"


@dataclass(frozen=True)
class RunConfig:
    """One method's rounds.

    Attributes:
        rounds: M, rounds of collection + training + evaluation.
        demos_per_round: K, demonstrations collected per round.
        eval_episodes: episodes per deployment domain (paper: 20).
        steps_per_block: demonstration steps per augmentation block (memory bound).
        train: training hyperparameters.
        policy: network architecture (its U is replaced by the expert's).
        evaluate_every_round: evaluate after each round (the sweeps' learning curves) or only
            after the last one.
        min_train_samples: train for at least this many samples (epochs are raised to reach
            it), so that a method with little data (plain BC: 300 rows per demonstration) is
            not under-trained compared with an augmented one; 0 keeps ``train.epochs``.
    """

    rounds: int = 1
    demos_per_round: int = 1
    eval_episodes: int = 20
    steps_per_block: int = 20
    train: TrainConfig = field(default_factory=TrainConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    evaluate_every_round: bool = True
    min_train_samples: int = 0

    def __post_init__(self) -> None:
        require(self.rounds >= 1, "run.rounds", f"must be >= 1, got {self.rounds}")
        require(self.demos_per_round >= 1, "run.demos_per_round",
                f"must be >= 1, got {self.demos_per_round}")
        require(self.eval_episodes >= 1, "run.eval_episodes",
                f"must be >= 1, got {self.eval_episodes}")
        require(self.steps_per_block >= 1, "run.steps_per_block", "must be >= 1")
        require(self.min_train_samples >= 0, "run.min_train_samples", "must be >= 0")


def _atomic_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + f".tmp-{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True, default=float))
    tmp.replace(path)


def collection_seeds(method_seed: int, round_index: int, k: int) -> list[int]:
    """Seeds of the K demonstrations of a round (disjoint across rounds and method seeds)."""
    return [method_seed * 10_000 + round_index * 100 + i for i in range(k)]


def make_agent_factory(spec: MethodSpec, policy: PolicyNet, setup: Setup, onnx_path: Path | None
                       ) -> Callable[[], Agent]:
    """Agents flying ``policy`` (through ONNX Runtime when an exported file is given)."""
    from tubeaug.control.design import design_expert
    from tubeaug.learning.agents import StateAgent, VisuomotorAgent
    from tubeaug.learning.inference import OnnxPolicy, TorchPolicy

    runner = OnnxPolicy(onnx_path) if onnx_path is not None else TorchPolicy(policy)
    if spec.uses_images:
        return lambda: VisuomotorAgent(runner)
    design = design_expert(setup.expert)
    return lambda: StateAgent(runner, design, setup.expert.observer_form)


def run_method(spec: MethodSpec, seed: int, setup: Setup, cfg: RunConfig, out: Path,
               baseline: ExpertBaseline, render: Callable[[np.ndarray], np.ndarray] | None,
               log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    """Run (or resume) the rounds of one method and seed into ``out``; one record per round.

    Args:
        spec: the method.
        seed: the method seed (collection seeds, network initialisation, sample order).
        setup: the shared set-up (reference, environment, expert).
        cfg: rounds, K, training and architecture.
        out: this run's folder.
        baseline: the expert's episodes on the evaluation seeds.
        render: state renderer (B, 8) -> (B, H, W) uint8 for visuomotor methods.
        log: progress messages.
    """
    from tubeaug.learning.data import DatasetWriter
    from tubeaug.learning.inference import export_onnx
    from tubeaug.learning.policy import StatePolicy, VisuomotorPolicy

    out.mkdir(parents=True, exist_ok=True)
    law = TubeLaw.of_expert(RTMPCExpert(setup.expert))
    pcfg = dataclasses.replace(cfg.policy, u_lower=tuple(map(float, law.u_lower)),
                               u_upper=tuple(map(float, law.u_upper)),
                               window=setup.expert.horizon + 1)
    image_render = render if spec.uses_images else None
    records: list[dict[str, Any]] = []
    files: list[Path] = []
    policy: PolicyNet | None = None
    total_time = 0.0
    for m in range(cfg.rounds):
        rdir = out / f"round_{m:02d}"
        rdir.mkdir(exist_ok=True)
        data = rdir / "data.h5"
        done = rdir / ROUND_FILE
        if done.exists():
            rec = json.loads(done.read_text())
            records.append(rec)
            files.append(data)
            total_time = rec["cumulative_time_s"]
            policy = load_policy(rdir / "train" / "policy.pt")
            log(f"[{spec.name} seed {seed}] round {m}: done earlier, "
                f"success noise {rec.get('success_rate_noise', float('nan')):.2f} "
                f"wind {rec.get('success_rate_wind', float('nan')):.2f}")
            continue
        t0 = time.perf_counter()
        # (i) collect K demonstrations in the source (or randomised) domain
        seeds = collection_seeds(seed, m, cfg.demos_per_round)
        learners = None
        if spec.learner_flies(m) and policy is not None:
            factory = make_agent_factory(spec, policy, setup, None)
            learners = [factory() for _ in seeds]
        demos, episodes = collect(setup, spec.collection_domain, seeds, learners, image_render)
        violations = sum(not e.success for e in episodes)
        # (ii) augment them (VSA/SA) and store everything in this round's dataset
        n_samples = 0
        tmp = data.with_name("partial-" + data.name)
        tmp.unlink(missing_ok=True)
        aug_cfg = AugmentConfig(samples_per_step=max(spec.samples_per_step, 1),
                                seed=seed * 1000 + m, steps_per_block=cfg.steps_per_block)
        with DatasetWriter(tmp, config={"method": spec.name, "seed": seed, "round": m},
                           seeds=seeds) as w:
            for d in demos:
                gid = w.add_demonstration(d)
                if spec.augments:
                    for block in iter_tube_samples(d, law, aug_cfg, image_render):
                        w.add_samples(block, demo=gid)
                        n_samples += len(block)
        tmp.replace(data)
        t_collect = time.perf_counter() - t0
        log(f"[{spec.name} seed {seed}] round {m}: {len(demos)} demonstrations "
            f"({sum(len(d) for d in demos)} steps, {violations} with violations), "
            f"{n_samples} augmented samples, {t_collect:.1f} s")
        # (iii) train: from scratch on all data (baselines) or incrementally on the new data
        files.append(data)
        torch.manual_seed(seed * 1000 + m)
        fresh = VisuomotorPolicy(pcfg) if spec.uses_images else StatePolicy(pcfg)
        init = rdir.parent / f"round_{m - 1:02d}" / "train" / "policy.pt" if (
            spec.incremental and m > 0) else None
        new_rows = n_samples + sum(len(d) for d in demos)
        rows = new_rows if spec.incremental else new_rows + sum(r["new_rows"] for r in records)
        epochs = max(cfg.train.epochs, -(-cfg.min_train_samples // max(rows, 1)))
        tcfg = dataclasses.replace(cfg.train, seed=seed * 1000 + m, epochs=epochs)
        t1 = time.perf_counter()
        result = train(fresh, [data] if spec.incremental else list(files), tcfg, rdir / "train",
                       resume=True, init_from=init)
        policy = result.policy
        t_train = time.perf_counter() - t1
        total_time += t_collect + t_train
        rec: dict[str, Any] = {
            "method": spec.name, "seed": seed, "round": m,
            "demonstrations": (m + 1) * cfg.demos_per_round, "samples": n_samples,
            "new_rows": new_rows, "train_rows": rows, "epochs": epochs,
            "collection_violations": violations, "collect_time_s": t_collect,
            "train_time_s": t_train, "round_time_s": t_collect + t_train,
            "cumulative_time_s": total_time,
            "final_train_loss": result.history[-1].train_loss if result.history else None,
            "final_val_loss": result.history[-1].val_loss if result.history else None,
        }
        # (iv) evaluate in both deployment domains on the shared seeds
        if cfg.evaluate_every_round or m == cfg.rounds - 1:
            onnx = export_onnx(policy, rdir / "policy.onnx")
            metrics, _ = evaluate_policy(setup, make_agent_factory(spec, policy, setup, onnx),
                                         baseline, render if spec.uses_images else None)
            rec.update(metrics)
            log(f"[{spec.name} seed {seed}] round {m}: success noise "
                f"{metrics['success_rate_noise']:.2f}, wind {metrics['success_rate_wind']:.2f}, "
                f"expert gap {metrics['expert_gap_noise']:.1f} % / "
                f"{metrics['expert_gap_wind']:.1f} %")
        _atomic_json(done, rec)
        records.append(rec)
    return records
