"""Rounds of (collect K demonstrations, augment, train, evaluate) for one method and seed.

Workflow above the library: it strings :mod:`tubeaug.learning` (collection, augmentation, the
store, training, ONNX export) and :mod:`tubeaug.eval` (the shared-seed evaluation) into a job.
This is the unit of work of the main job (``tubeaug learn``), the sweeps and the study. Each
round's stages leave files behind (dataset, training checkpoints, a ``round.json`` written
atomically last), so a run that is killed resumes from the last finished stage: a finished
round is read back, a half-written dataset is redone, an interrupted training resumes from its
last finished epoch.

Per round ``m`` of method seed ``s`` (paper Sec. V-C): the K collection seeds are
:func:`collection_seeds`; augmentation, training and initialisation are seeded by
``s * 1000 + m``. What differs between methods is asked of the method's hooks
(:class:`~tubeaug.learning.imitation.methods.Method`): who flies, where, what the policy sees,
which samples are added, and whether training is incremental (VSA/SA: on the new round's data
from the previous round's policy) or from scratch on all data so far (baselines).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tubeaug.agent import Agent
from tubeaug.envs.task import Task
from tubeaug.errors import require
from tubeaug.eval.evaluate import SEED_BLOCKS, ExpertBaseline, evaluate_policy
from tubeaug.eval.pair import EpisodePair
from tubeaug.eval.records import PolicyEvaluation
from tubeaug.io import read_json, to_jsonable, write_json
from tubeaug.learning.data.records import Demonstration
from tubeaug.learning.data.store import DatasetWriter
from tubeaug.learning.deployment.agents import PolicyAgent
from tubeaug.learning.deployment.inference import OnnxPolicy, TorchPolicy, export_onnx
from tubeaug.learning.imitation.augment import TUBE_LABELS, AugmentConfig, TubeLaw
from tubeaug.learning.imitation.collect import collect
from tubeaug.learning.imitation.expert_labels import ExpertLabeller, LabelStats
from tubeaug.learning.imitation.methods import Method
from tubeaug.learning.networks.policy import (
    PolicyConfig,
    PolicyNet,
    StatePolicy,
    VisuomotorPolicy,
    load_policy,
)
from tubeaug.learning.training.board import Board
from tubeaug.learning.training.trainer import TrainConfig, TrainResult, train
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.camera.formation import constant_velocity_states
from tubeaug.vision.camera.look import CameraLook, LookConfig
from tubeaug.vision.camera.pinhole import ImageSource
from tubeaug.vision.onboard.camera import OnboardCamera
from tubeaug.vision.textures.unseen import fill_unseen

ROUND_FILE = "round.json"
DATA_FILE = "data.h5"
PAIR_FILE = "trajectory_wind.npz"


@dataclass(frozen=True)
class RunConfig:
    """One method's rounds.

    Attributes:
        rounds: M, rounds of collection + training + evaluation.
        demos_per_round: K, demonstrations collected per round.
        eval_episodes: episodes per deployment domain on the validation seed block (paper:
            20; :data:`tubeaug.eval.evaluate.SEED_BLOCKS`).
        test_episodes: episodes per deployment domain on the test seed block, flown by the
            main job's policy once it is trained (0: none; the sweeps fly the validation block
            only, the study the one its ``seed_block`` names).
        steps_per_block: demonstration steps per augmentation block (memory bound).
        train: training hyperparameters.
        policy: network architecture (its U and window are replaced by the task's).
        evaluate_every_round: evaluate after each round (the sweeps' learning curves) or only
            after the last one.
        min_train_samples: train for at least this many samples (epochs are raised to reach
            it), so that a method with little data (plain BC: 300 rows per demonstration) is
            not under-trained compared with an augmented one; 0 keeps ``train.epochs``.
        fill_unseen: fill the tube samples' pixels without a surface with random texture
            (:func:`tubeaug.vision.textures.unseen.fill_unseen`), for meshes with holes.
        camera_look: with a real camera (``render`` an
            :class:`~tubeaug.vision.onboard.camera.OnboardCamera`), give the tube samples
            rendered from another world (the reconstruction) the calibrated camera's look,
            drawn around it per image (:mod:`tubeaug.vision.camera.look`); None: ideal renders.
        tube_scale: VSA/SA sample a box of the sampling tube's section scaled by this factor
            about x_bar (None: the tube itself; see ``AugmentConfig.tube_scale``).
        tube_label: who labels VSA/SA's tube samples: "ancillary" (the ancillary law about the
            demonstration's tube centre) or "expert" (the expert's own QP from each sample;
            see ``AugmentConfig.label``).
        tensorboard: write per-round scalars (success, expert gap, MSE, times; step: the
            demonstrations so far) as TensorBoard events into the run's ``tensorboard/``.
    """

    rounds: int = 1
    demos_per_round: int = 1
    eval_episodes: int = 20
    test_episodes: int = 0
    steps_per_block: int = 20
    train: TrainConfig = field(default_factory=TrainConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    evaluate_every_round: bool = True
    min_train_samples: int = 0
    fill_unseen: bool = False
    tensorboard: bool = True
    tube_scale: float | None = None
    tube_label: str = "ancillary"
    camera_look: LookConfig | None = None

    def __post_init__(self) -> None:
        require(self.rounds >= 1, "run.rounds", f"must be >= 1, got {self.rounds}")
        require(self.demos_per_round >= 1, "run.demos_per_round",
                f"must be >= 1, got {self.demos_per_round}")
        require(self.eval_episodes >= 1, "run.eval_episodes",
                f"must be >= 1, got {self.eval_episodes}")
        require(self.test_episodes >= 0, "run.test_episodes",
                f"must be >= 0 (0: no test episodes), got {self.test_episodes}")
        require(self.steps_per_block >= 1, "run.steps_per_block", "must be >= 1")
        require(self.min_train_samples >= 0, "run.min_train_samples", "must be >= 0")
        require(self.tube_scale is None or self.tube_scale > 0, "run.tube_scale",
                f"must be a positive factor (or null), got {self.tube_scale}")
        require(self.tube_label in TUBE_LABELS, "run.tube_label",
                f"must be one of {TUBE_LABELS}, got {self.tube_label!r}")


@dataclass(frozen=True)
class RoundRecord:
    """What one round did and measured (``round.json``).

    Attributes:
        method, seed, round: which round of which run.
        demonstrations: demonstrations collected up to and including this round.
        samples: tube-augmented samples of this round.
        new_rows: training rows added this round (demonstration steps + samples).
        train_rows: rows the policy was trained on this round.
        epochs: epochs trained.
        collection_violations: collected episodes that left X (the "safe" column).
        collect_time_s, train_time_s: wall times of the stages [s].
        round_time_s: collection + training [s] (the paper's T_iter).
        cumulative_time_s: sum of round times up to this one [s].
        final_train_loss, final_val_loss: last epoch's losses (None without epochs).
        evaluation: the policy's metrics in both deployment domains (None when not evaluated).
    """

    method: str
    seed: int
    round: int
    demonstrations: int
    samples: int
    new_rows: int
    train_rows: int
    epochs: int
    collection_violations: int
    collect_time_s: float
    train_time_s: float
    round_time_s: float
    cumulative_time_s: float
    final_train_loss: float | None
    final_val_loss: float | None
    evaluation: PolicyEvaluation | None = None


def collection_seeds(method_seed: int, round_index: int, k: int) -> list[int]:
    """Seeds of the K demonstrations of a round (disjoint across rounds and method seeds, and
    below every evaluation seed block).

    Raises:
        ConfigError: a method seed whose collection seeds would reach the evaluation seeds.
    """
    seeds = [method_seed * 10_000 + round_index * 100 + i for i in range(k)]
    first_eval = min(SEED_BLOCKS.values())
    require(method_seed >= 0 and all(s < first_eval for s in seeds), "seed",
            f"method seed {method_seed} gives collection seeds that reach the evaluation seeds "
            f"(from {first_eval}); use a method seed in 0..{first_eval // 10_000 - 1}")
    return seeds


def round_dir(out: Path, round_index: int) -> Path:
    """The folder of round ``round_index`` of a run in ``out``."""
    return Path(out) / f"round_{round_index:02d}"


def make_agent_factory(method: Method, policy: PolicyNet, task: Task, onnx_path: Path | None
                       ) -> Callable[[], Agent]:
    """Agents flying ``policy`` (through ONNX Runtime when an exported file is given); the
    state-input policy gets its own observer of the task's expert design."""
    runner = OnnxPolicy(onnx_path) if onnx_path is not None else TorchPolicy(policy)
    if method.uses_images:
        return lambda: PolicyAgent(runner)
    return lambda: PolicyAgent(runner, task.design.observer())


def final_agent_factory(method: Method, task: Task, out: Path, rounds: int
                        ) -> Callable[[], Agent]:
    """Agents flying the final policy (round ``rounds - 1``, its ONNX file) of the run in
    ``out``."""
    final = round_dir(out, rounds - 1)
    return make_agent_factory(method, load_policy(final / "train" / "policy.pt"), task,
                              final / "policy.onnx")


def evaluate_run(method: Method, task: Task, out: Path, rounds: int, baseline: ExpertBaseline,
                 render: ImageSource | None) -> PolicyEvaluation:
    """The final policy of the finished run in ``out`` against the expert on ``baseline``'s seed
    block in both deployment domains, kept as ``evaluation_<block>.json`` in ``out``: a rerun
    reads it back instead of flying again (unless it holds another number of episodes)."""
    path = Path(out) / f"evaluation_{baseline.block}.json"
    if path.exists():
        stored = read_json(path, PolicyEvaluation)
        if all(m.policy.episodes == baseline.n_episodes for m in stored.domains.values()):
            return stored
    factory = final_agent_factory(method, task, out, rounds)
    metrics = evaluate_policy(task, factory, baseline,
                              render if method.uses_images else None).metrics
    write_json(path, metrics)
    return metrics


def run_method(method: Method, seed: int, task: Task, cfg: RunConfig, out: Path,
               baseline: ExpertBaseline, render: ImageSource | None,
               log: Callable[[str], None] = print,
               augment_render: ImageSource | None = None,
               given: Sequence[Demonstration] | None = None) -> list[RoundRecord]:
    """Run (or resume) the rounds of one method and seed into ``out``; one record per round.

    Args:
        method: the method.
        seed: the method seed (collection seeds, network initialisation, sample order).
        task: the task (reference, environment, expert design).
        cfg: rounds, K, training and architecture.
        out: this run's folder.
        baseline: the expert's episodes on the evaluation seeds.
        render: state renderer (B, 8) -> (B, H, W) uint8 of the deployment world, for
            visuomotor methods: the demonstrations' images and every evaluation.
        log: progress messages.
        augment_render: renderer of the tube samples' images (default ``render``), e.g. of a
            mesh reconstructed from the demonstration's images.
        given: round 0's demonstrations instead of collecting them (an imported flight log,
            :mod:`tubeaug.flight.imported`); later rounds collect as the method does.
    """
    out.mkdir(parents=True, exist_ok=True)
    render = render if method.uses_images else None
    augment_render = (augment_render if augment_render is not None else render) \
        if method.uses_images else None
    records: list[RoundRecord] = []
    policy: PolicyNet | None = None
    for m in range(cfg.rounds):
        rdir = round_dir(out, m)
        if (rdir / ROUND_FILE).exists():
            records.append(read_json(rdir / ROUND_FILE, RoundRecord))
            policy = load_policy(rdir / "train" / "policy.pt")
            log(f"[{method.name} seed {seed}] round {m}: done earlier{_summary(records[-1])}")
            continue
        rdir.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        if m == 0 and given is not None:
            demos, violations = _given(given, method), 0
        else:
            demos, violations = _collect(method, seed, m, task, cfg, policy, render)
        tube_source, fills = _tube_source(augment_render, render, cfg, seed, m)
        n_samples, labels = _augment_and_store(method, seed, m, task, cfg, demos,
                                               rdir / DATA_FILE, tube_source,
                                               fill=cfg.fill_unseen and not fills)
        t_collect = time.perf_counter() - t0
        new_rows = n_samples + sum(len(d) for d in demos)
        rows = new_rows if method.incremental else new_rows + sum(r.new_rows for r in records)
        log(f"[{method.name} seed {seed}] round {m}: {len(demos)} demonstrations "
            f"({sum(len(d) for d in demos)} steps, {violations} with violations), "
            f"{n_samples} augmented samples, {t_collect:.1f} s"
            + ("" if labels is None else f" ({labels.summary()})"))
        t1 = time.perf_counter()
        result = _train(method, seed, m, task, cfg, out, rows,
                        render.spec() if isinstance(render, OnboardCamera) else None)
        policy, t_train = result.policy, time.perf_counter() - t1
        evaluation = None
        if cfg.evaluate_every_round or m == cfg.rounds - 1:
            evaluation = _evaluate(method, policy, task, baseline, render, rdir)
        last = result.history[-1] if result.history else None
        record = RoundRecord(
            method=method.name, seed=seed, round=m,
            demonstrations=(m + 1) * cfg.demos_per_round, samples=n_samples, new_rows=new_rows,
            train_rows=rows, epochs=_epochs(cfg, rows), collection_violations=violations,
            collect_time_s=t_collect, train_time_s=t_train, round_time_s=t_collect + t_train,
            cumulative_time_s=(records[-1].cumulative_time_s if records else 0.0)
            + t_collect + t_train,
            final_train_loss=None if last is None else last.train_loss,
            final_val_loss=None if last is None else last.val_loss, evaluation=evaluation)
        write_json(rdir / ROUND_FILE, record)
        records.append(record)
        _board_round(out, record, cfg.tensorboard)
        log(f"[{method.name} seed {seed}] round {m}:{_summary(record)}")
    return records


def _board_round(out: Path, record: RoundRecord, enabled: bool) -> None:
    """The round's scalars as TensorBoard events, at step = demonstrations so far."""
    values: dict[str, float | None] = {
        "round/train_rows": record.train_rows, "round/round_time_s": record.round_time_s,
        "round/cumulative_time_s": record.cumulative_time_s,
        "round/collection_violations": record.collection_violations}
    if record.evaluation is not None:
        for domain, m in record.evaluation.domains.items():
            values.update({f"{domain}/success_rate": m.policy.success_rate,
                           f"{domain}/expert_gap": m.expert_gap,
                           f"{domain}/pos_mse": m.policy.pos_mse,
                           f"{domain}/vel_mse": m.policy.vel_mse})
    with Board(out / "tensorboard", enabled, purge_step=record.demonstrations) as board:
        board.scalars(record.demonstrations, values)


def _summary(record: RoundRecord) -> str:
    ev = record.evaluation
    if ev is None:
        return " (not evaluated)"
    noise, wind = ev[Domain.NOISE], ev[Domain.NOISE_WIND]
    return (f" success noise {noise.policy.success_rate:.2f}, wind "
            f"{wind.policy.success_rate:.2f}, expert gap {noise.expert_gap:.1f} % / "
            f"{wind.expert_gap:.1f} %")


def _collect(method: Method, seed: int, m: int, task: Task, cfg: RunConfig,
             policy: PolicyNet | None, render: ImageSource | None
             ) -> tuple[list[Demonstration], int]:
    """(i) K demonstrations in the source (or randomised) domain; DAgger's learner flies after
    the first round. Returns them and how many episodes left X."""
    seeds = collection_seeds(seed, m, cfg.demos_per_round)
    learners = None
    if method.learner_flies(m) and policy is not None:
        factory = make_agent_factory(method, policy, task, None)
        learners = [factory() for _ in seeds]
    demos, episodes = collect(task, method.collection_domain, seeds, learners, render)
    return demos, sum(not e.success for e in episodes)


def _given(demos: Sequence[Demonstration], method: Method) -> list[Demonstration]:
    """Given demonstrations as the method trains on them (a state-input method's without
    images)."""
    if method.uses_images:
        return list(demos)
    return [dataclasses.replace(d, image=None) for d in demos]


def _augment_and_store(method: Method, seed: int, m: int, task: Task, cfg: RunConfig,
                       demos: Sequence[Demonstration], path: Path,
                       render: ImageSource | None, fill: bool
                       ) -> tuple[int, LabelStats | None]:
    """(ii) Augment the demonstrations as the robustifier does (tube samples for VSA/SA, none
    for the others) and store everything in the round's dataset, written whole or not at all.
    ``fill``: fill the images' pixels without a surface after rendering (:func:`_tube_source`).
    Returns the number of augmented samples and, with expert labels, their statistics (the QP
    fallbacks among them, their cost; None otherwise)."""
    labeller = ExpertLabeller(task.new_expert()) if cfg.tube_label == "expert" else None
    law = TubeLaw.of_design(task.design, labeller)
    aug = AugmentConfig(samples_per_step=max(method.samples_per_step, 1), seed=seed * 1000 + m,
                        steps_per_block=cfg.steps_per_block, fill_unseen=fill,
                        tube_scale=1.0 if cfg.tube_scale is None else cfg.tube_scale,
                        label=cfg.tube_label)
    partial = path.with_name("partial-" + path.name)
    partial.unlink(missing_ok=True)
    n_samples = 0
    config = {"method": method.name, "seed": seed, "round": m,
              "trajectory": to_jsonable(task.config.trajectory),
              "samples_per_step": method.samples_per_step, "tube_z": task.design.tube.z.upper}
    if cfg.tube_scale is not None:
        config["tube_scale"] = cfg.tube_scale
    if cfg.tube_label != "ancillary":  # absent: the ancillary labels of every earlier dataset
        config["tube_label"] = cfg.tube_label
    with DatasetWriter(partial, config=config,
                       seeds=collection_seeds(seed, m, cfg.demos_per_round)) as w:
        for d in demos:
            gid = w.add_demonstration(d)
            for block in method.robustifier.augment(d, law, aug, render):
                w.add_samples(block, demo=gid)
                n_samples += len(block)
    partial.replace(path)
    return n_samples, None if labeller is None else labeller.stats


#: the random stream of the tube samples' camera look (with the method seed and the round)
STREAM_LOOK = 0x100C


def _tube_source(augment: ImageSource | None, render: ImageSource | None, cfg: RunConfig,
                 seed: int, m: int) -> tuple[ImageSource | None, bool]:
    """The tube samples' image source and whether it fills the pixels without a surface itself
    (then the augmentation must not fill its images again).

    With a real camera (``render`` an :class:`~tubeaug.vision.onboard.camera.OnboardCamera`):
    an augmentation world seen through its camera model fills its renders before the lens
    (``run.fill_unseen``: the sensor turns white into other grey levels and saturates bright
    surfaces to white, so the images could not be filled after it); ideal pinhole renders get
    the fill and then the calibrated camera's look (``run.camera_look``: its vignetting,
    exposure error and noise, and its latency as a shift of the state back along the
    velocity); the deployment camera itself (kind ``true``) is not filled (the true room has
    no holes; white in its frames is saturation). Otherwise ``augment`` as it is, filled
    after rendering as before.
    """
    if augment is None or not isinstance(render, OnboardCamera):
        return augment, False
    rng = np.random.default_rng([seed, m, STREAM_LOOK])
    if isinstance(augment, OnboardCamera):
        if augment is render or not cfg.fill_unseen:
            return augment, True
        camera = augment
        return (lambda x: camera(x, fill=rng)), True
    if cfg.camera_look is None:
        return augment, False
    look = CameraLook(render.model, render.policy, cfg.camera_look, render.view.scale)
    source, latency, fill = augment, render.model.sensor.latency_s, cfg.fill_unseen

    def seen(x: np.ndarray) -> np.ndarray:
        # as in flight, the image a tube sample's label acts on shows the room the camera's
        # latency before: its state moved back along its velocity
        x = np.asarray(x, dtype=float)
        back = constant_velocity_states(x, np.full((len(x), 1), -latency))[:, 0]
        images = source(back)
        return look(fill_unseen(images, rng) if fill else images, rng)

    return seen, True


def _epochs(cfg: RunConfig, rows: int) -> int:
    """The configured epochs, raised so that training sees at least ``min_train_samples``."""
    return max(cfg.train.epochs, -(-cfg.min_train_samples // max(rows, 1)))


def _train(method: Method, seed: int, m: int, task: Task, cfg: RunConfig, out: Path,
           rows: int, camera: dict[str, Any] | None) -> TrainResult:
    """(iii) Train: from scratch on all data so far (baselines) or incrementally on the new
    round's data from the previous round's policy (VSA/SA); ``camera``: the camera its images
    came from (:attr:`~tubeaug.learning.networks.policy.PolicyNet.camera`)."""
    pcfg = dataclasses.replace(cfg.policy, u_lower=task.plant.input_lower,
                               u_upper=task.plant.input_upper, window=task.horizon + 1)
    torch.manual_seed(seed * 1000 + m)
    fresh = VisuomotorPolicy(pcfg) if method.uses_images else StatePolicy(pcfg)
    fresh.camera = camera
    data = [round_dir(out, k) / DATA_FILE for k in range(m + 1)]
    init = None
    if method.incremental:
        data = data[-1:]
        init = round_dir(out, m - 1) / "train" / "policy.pt" if m > 0 else None
    tcfg: TrainConfig = dataclasses.replace(cfg.train, seed=seed * 1000 + m,
                                            epochs=_epochs(cfg, rows))
    return train(fresh, data, tcfg, round_dir(out, m) / "train", resume=True, init_from=init)


def _evaluate(method: Method, policy: PolicyNet, task: Task, baseline: ExpertBaseline,
              render: ImageSource | None, rdir: Path) -> PolicyEvaluation:
    """(iv) Export to ONNX, fly both deployment domains on the shared seeds, and keep the first
    noise+wind episode beside the expert's (Fig. 6)."""
    onnx = export_onnx(policy, rdir / "policy.onnx")
    result = evaluate_policy(task, make_agent_factory(method, policy, task, onnx), baseline,
                             render)
    lo, hi = task.flight.constraints.as_box()
    EpisodePair.of(result.episodes[Domain.NOISE_WIND][0],
                   baseline.episodes(Domain.NOISE_WIND)[0].episode, task.flight.dt, lo,
                   hi).save(rdir / PAIR_FILE)
    return result.metrics
