"""``tubeaug study``: how a policy trained from ONE demonstration depends on the mesh its tube
samples were rendered from and on the camera it is deployed with (the reconstruction study).

A condition says where the tube samples' images come from — the deployment world itself, the
mesh reconstructed from the seed's own demonstration, or the true room degraded in one way
(:class:`~tubeaug.vision.degradation.Degradation`) — which remedies training uses, and which
camera the policy is deployed with (:class:`~tubeaug.vision.photometric.Photometric`; such a
condition evaluates the policies of another condition again, it trains nothing). Every trained
condition runs the rounds of ``method`` per seed (:func:`tubeaug.learning.pipeline.run_method`):
the demonstration and every evaluation fly in the deployment world (the complete room, as for a
real robot) unless the condition deploys in the reconstruction (the paper's setting, where the
simulator itself rendered from the reconstructed mesh).

Each (condition, seed) leaves ``out/<condition>/seed_<s>/record.json`` (atomically; a rerun
skips finished ones); each seed's reconstruction is made once, in ``out/reconstructions/seed_<s>``.
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import require
from tubeaug.eval.evaluate import ExpertBaseline, evaluate_policy
from tubeaug.eval.records import PolicyEvaluation
from tubeaug.experiments.backends import LocalBackend
from tubeaug.experiments.sweep_config import available_cores
from tubeaug.io import read_json, write_json
from tubeaug.learning.jitter import PhotometricJitter
from tubeaug.learning.methods import MethodSpec
from tubeaug.learning.pipeline import (
    RoundRecord,
    RunConfig,
    collection_seeds,
    make_agent_factory,
    round_dir,
    run_method,
)
from tubeaug.learning.policy import load_policy
from tubeaug.machine import MachineInfo
from tubeaug.reconstruction.config import ReconstructionSetup
from tubeaug.reconstruction.demo import DemoConfig, reconstruct_demonstration
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.camera import CameraConfig
from tubeaug.vision.degradation import Degradation
from tubeaug.vision.photometric import Photometric, photometric_source
from tubeaug.vision.renderer import Renderer
from tubeaug.vision.world import WorldConfig

RECORD_FILE = "record.json"
STUDY_FILE = "study.json"
MESH_DIR = "reconstructions"  # out/reconstructions/seed_<s>: each seed's reconstruction
AUGMENT_SOURCES = ("true", "reconstruction", "degraded")


@dataclass(frozen=True)
class Condition:
    """One condition of the study.

    Attributes:
        name: its label (tables, folders).
        family: what it varies (groups the figure's panels), e.g. "holes", "camera gain".
        level: the variation's size in the family's unit (the figure's x).
        series: the line within a family's panel, e.g. "plain" or "remedy".
        augment: the tube samples' world: "true" (the deployment world), "reconstruction"
            (the seed's own reconstruction) or "degraded" (the true room with ``degrade``).
        degrade: the degradation of the true room for ``augment = "degraded"``.
        deploy_in_reconstruction: fly the demonstration and evaluate in the reconstruction
            too (the paper's setting) instead of the true room.
        fill_unseen: remedy: random texture where the augmentation world has no surface.
        input_blur_px: remedy: the policy's fixed Gaussian low-pass of its input image [px]
            (``policy.input_blur_px``; 0: none), which removes the fine detail a
            reconstruction gets wrong.
        photometric: remedy: random cameras during training (``train.photometric``).
        deploy_camera: evaluate the policies of condition ``trained_as`` with this camera.
        trained_as: for an evaluation-only condition, whose policies it evaluates.
    """

    name: str
    family: str
    level: float = 0.0
    series: str = "plain"
    augment: str = "true"
    degrade: Degradation | None = None
    deploy_in_reconstruction: bool = False
    fill_unseen: bool = False
    input_blur_px: float = 0.0
    photometric: PhotometricJitter | None = None
    deploy_camera: Photometric | None = None
    trained_as: str | None = None

    def __post_init__(self) -> None:
        require(self.augment in AUGMENT_SOURCES, f"condition {self.name}.augment",
                f"must be one of {AUGMENT_SOURCES}, got {self.augment!r}")
        require((self.augment == "degraded") == (self.degrade is not None),
                f"condition {self.name}.degrade", "is needed with augment = degraded, and only "
                                                  "then")
        require((self.deploy_camera is None) == (self.trained_as is None),
                f"condition {self.name}.trained_as",
                "an evaluation-only condition needs both deploy_camera and trained_as")
        require(self.trained_as is None or (not self.fill_unseen and self.input_blur_px == 0
                                            and self.photometric is None),
                f"condition {self.name}.trained_as",
                "an evaluation-only condition trains nothing: its remedies are those of the "
                "condition it evaluates")

    @property
    def slug(self) -> str:
        return re.sub(r"[^a-z0-9]+", "-", self.name.lower()).strip("-")

    @property
    def trains(self) -> bool:
        return self.trained_as is None


@dataclass(frozen=True)
class StudyConfig:
    """The study: conditions, seeds and the shared run settings.

    Attributes:
        preset: the preset's name.
        out: results folder.
        method: the trained method (a tube-augmented visuomotor one, e.g. vsa-100+bc).
        seeds: method seeds; each has its own demonstration and reconstruction.
        run: rounds, evaluation episodes, training (as the main job's).
        task: the task.
        world: the deployment world (the true room).
        camera: the onboard camera.
        reconstruct: how each seed's demonstration is reconstructed.
        conditions: the conditions (see :class:`Condition`).
        workers: jobs at once (None: all cores).
    """

    preset: str = "custom"
    out: Path = Path("runs/study-reconstruction")
    method: str = "vsa-100+bc"
    seeds: tuple[int, ...] = (0, 1)
    run: RunConfig = field(default_factory=RunConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    reconstruct: ReconstructionSetup = field(default_factory=ReconstructionSetup)
    conditions: tuple[Condition, ...] = ()
    workers: int | None = None

    def __post_init__(self) -> None:
        spec = MethodSpec.parse(self.method)
        require(spec.uses_images and spec.augments, "method",
                f"must be a tube-augmented visuomotor method (vsa-S+...), got {self.method!r}")
        names = [c.name for c in self.conditions]
        require(len(set(names)) == len(names), "conditions", f"names repeat: {names}")
        slugs = [c.slug for c in self.conditions]
        require(len(set(slugs)) == len(slugs) and MESH_DIR not in slugs, "conditions",
                f"names must give distinct folders other than {MESH_DIR!r}: {slugs}")
        trained = {c.name for c in self.conditions if c.trains}
        for c in self.conditions:
            require(c.trained_as is None or c.trained_as in trained,
                    f"condition {c.name}.trained_as",
                    f"names no trained condition ({sorted(trained)})")

    def condition(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)


@dataclass(frozen=True)
class StudyRecord:
    """The result of one (condition, seed).

    Attributes:
        condition: the condition.
        seed: the method seed.
        evaluation: the policy's metrics in both deployment domains.
        training: the final round's record (None for an evaluation-only condition).
        augment_world: the mesh the tube samples came from (None: the deployment world).
        wall_time_s: wall time of this (condition, seed) [s].
        machine: where it ran.
    """

    condition: Condition
    seed: int
    evaluation: PolicyEvaluation
    training: RoundRecord | None
    augment_world: str | None
    wall_time_s: float
    machine: MachineInfo


@dataclass(frozen=True)
class StudyTask:
    """One (condition, seed) for a worker (picklable)."""

    config: StudyConfig
    condition: str
    seed: int
    reconstruction: str | None  # the seed's mesh


def _record_path(cfg: StudyConfig, condition: Condition, seed: int) -> Path:
    return Path(cfg.out) / condition.slug / f"seed_{seed}" / RECORD_FILE


def _worlds(cfg: StudyConfig, c: Condition, mesh: str | None
            ) -> tuple[WorldConfig, WorldConfig | None]:
    """(deployment world, augmentation world or None for the deployment world itself)."""
    recon = None if mesh is None else WorldConfig(source=mesh)
    deploy = recon if c.deploy_in_reconstruction and recon is not None else cfg.world
    if c.augment == "reconstruction":
        return deploy, recon
    if c.augment == "degraded":
        return deploy, dataclasses.replace(cfg.world, degrade=c.degrade)
    return deploy, None


def run_study_task(task: StudyTask) -> StudyRecord:
    """Train (or re-evaluate) one (condition, seed) and write its record."""
    t0 = time.perf_counter()
    cfg, c = task.config, task.config.condition(task.condition)
    spec = MethodSpec.parse(cfg.method)
    tsk = build_task(cfg.task)
    baseline = ExpertBaseline(tsk, cfg.run.eval_episodes)
    source = cfg.condition(c.trained_as) if c.trained_as is not None else c
    deploy_world, augment_world = _worlds(cfg, source, task.reconstruction)
    run_dir = Path(cfg.out) / source.slug / f"seed_{task.seed}"
    with Renderer(deploy_world, cfg.camera) as deploy:
        training = None
        if c.trains:
            run = dataclasses.replace(
                cfg.run, fill_unseen=c.fill_unseen,
                policy=dataclasses.replace(cfg.run.policy, input_blur_px=c.input_blur_px),
                train=dataclasses.replace(cfg.run.train, photometric=c.photometric))
            augment = Renderer(augment_world, cfg.camera) if augment_world is not None else None
            try:
                training = run_method(
                    spec, task.seed, tsk, run, run_dir, baseline, deploy.render_states,
                    log=lambda msg: print(msg, flush=True),
                    augment_render=None if augment is None else augment.render_states)[-1]
            finally:
                if augment is not None:
                    augment.close()
            assert training.evaluation is not None
            evaluation = training.evaluation
        else:
            assert c.deploy_camera is not None
            final = round_dir(run_dir, cfg.run.rounds - 1)
            factory = make_agent_factory(spec, load_policy(final / "train" / "policy.pt"), tsk,
                                         final / "policy.onnx")
            render = photometric_source(deploy.render_states, c.deploy_camera)
            evaluation = evaluate_policy(tsk, factory, baseline, render).metrics
    record = StudyRecord(c, task.seed, evaluation, training,
                         None if augment_world is None else augment_world.source
                         if augment_world.degrade is None else f"true room, {c.name}",
                         time.perf_counter() - t0, MachineInfo.here())
    write_json(_record_path(cfg, c, task.seed), record)
    return record


def read_records(cfg: StudyConfig) -> list[StudyRecord]:
    """Every finished (condition, seed) record of the study's folder."""
    out = []
    for c in cfg.conditions:
        for seed in cfg.seeds:
            path = _record_path(cfg, c, seed)
            if path.is_file():
                out.append(read_json(path, StudyRecord))
    return out


def run_study(cfg: StudyConfig, say: Callable[[str], None] = print) -> list[StudyRecord]:
    """Reconstruct each seed's demonstration (once), then run every (condition, seed) not
    finished earlier, trained conditions first; returns every record."""
    out = Path(cfg.out)
    write_json(out / STUDY_FILE, cfg)
    meshes: dict[int, str] = {}
    needs_mesh = any(c.augment == "reconstruction" or c.deploy_in_reconstruction
                     for c in cfg.conditions)
    for seed in cfg.seeds if needs_mesh else ():
        demo = DemoConfig(task=cfg.task, domain=Domain.NOISE, world=cfg.world,
                          policy_camera=cfg.camera,
                          seed=collection_seeds(seed, 0, cfg.run.demos_per_round)[0])
        report = reconstruct_demonstration(cfg.reconstruct, demo,
                                           out / MESH_DIR / f"seed_{seed}")
        meshes[seed] = report.mesh
        say(f"[study] seed {seed}: reconstruction {report.mesh}, coverage {report.coverage:.3f}")
    workers = cfg.workers if cfg.workers is not None else available_cores()
    for phase in (True, False):  # trained conditions, then the evaluation-only ones
        tasks = [StudyTask(cfg, c.name, s, meshes.get(s)) for c in cfg.conditions
                 if c.trains == phase for s in cfg.seeds
                 if not _record_path(cfg, c, s).is_file()]
        if not tasks:
            continue
        say(f"[study] {len(tasks)} (condition, seed) to run on {workers} worker(s)")
        with LocalBackend(min(workers, len(tasks))) as backend:
            for task, result in backend.imap_unordered(run_study_task, tasks):
                if isinstance(result, BaseException):
                    say(f"[study] FAILED {task.condition} seed {task.seed}: {result}")
                    continue
                ev = result.evaluation
                say(f"[study] {task.condition} seed {task.seed}: success noise "
                    f"{ev[Domain.NOISE].policy.success_rate:.2f}, wind "
                    f"{ev[Domain.NOISE_WIND].policy.success_rate:.2f}")
    return read_records(cfg)
