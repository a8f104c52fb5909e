"""``tubeaug study``: how a policy trained from ONE demonstration depends on the mesh its tube
samples were rendered from and on the camera it is deployed with (the reconstruction study).

A condition says where the tube samples' images come from — the deployment world itself, the
mesh reconstructed from the seed's own demonstration, or the true room degraded in one way
(:class:`~tubeaug.vision.worlds.world.Degradation`) — which remedies training uses, and which
camera the policy is deployed with (:class:`~tubeaug.vision.camera.photometric.Photometric`; such a
condition evaluates the policies of another condition again, it trains nothing). Every trained
condition runs the rounds of ``method`` per seed (:func:`tubeaug.experiments.rounds.run_method`):
the demonstration and every evaluation fly in the deployment world (the complete room, as for a
real robot) unless the condition deploys in the reconstruction (the paper's setting, where the
simulator itself rendered from the reconstructed mesh).

The study is one job definition on the job grid (:mod:`tubeaug.runner.grid`): its
protocol is ``study.json`` (the :class:`StudyConfig`; a rerun in the folder may add seeds and
conditions and change ``workers``, anything else is refused), a job is one (condition, seed)
with id ``<condition>/seed_<s>``, run by :func:`run_study_task` (trained conditions in a first
stage, evaluation-only ones in a second), and leaves ``out/<condition>/seed_<s>/record.json``
(a :class:`StudyRecord`; a rerun skips finished ones) or, when it fails, ``failure.json`` (a
:class:`~tubeaug.runner.grid.JobFailure`; a rerun retries it). Each seed's reconstruction
is made once, before the jobs, in ``out/reconstructions/seed_<s>``.
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tubeaug.configs import apply_overrides
from tubeaug.envs.task import TaskConfig, build_task
from tubeaug.errors import require
from tubeaug.eval.evaluate import ExpertBaseline, SeedBlock, check_seed_block, evaluate_policy
from tubeaug.eval.records import PolicyEvaluation
from tubeaug.experiments.demo_flight import DemoConfig, reconstruct_demonstration
from tubeaug.experiments.rounds import (
    RoundRecord,
    RunConfig,
    collection_seeds,
    final_agent_factory,
    run_method,
)
from tubeaug.experiments.tube_images import (
    TubeImages,
    augmentation_camera,
    from_old_keys,
    image_source,
)
from tubeaug.io import read_json, to_jsonable, write_json
from tubeaug.learning.imitation.methods import Method
from tubeaug.machine import MachineInfo
from tubeaug.reconstruction.config import ReconstructionSetup
from tubeaug.reconstruction.frames.folder import load_frame_renderer
from tubeaug.runner.grid import (
    RECORD_FILE,
    Job,
    RecordFileGrid,
    protocol_of,
    read_records,
    run_grid,
)
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.camera.photometric import Photometric, photometric_source
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.onboard.camera import CameraSession
from tubeaug.vision.onboard.config import CameraModelConfig
from tubeaug.vision.render.base import ViewRenderer
from tubeaug.vision.worlds.world import WorldConfig

STUDY_FILE = "study.json"
MESH_DIR = "reconstructions"  # out/reconstructions/seed_<s>: each seed's reconstruction
AUGMENT_SOURCES = ("true", "reconstruction", "degraded")


def _require_augmented_visuomotor(method: str, where: str) -> None:
    parsed = Method.parse(method)
    require(parsed.uses_images and parsed.augments, where,
            f"must be a tube-augmented visuomotor method (vsa-S+...), got {method!r}")


#: The fields of the study a condition may override (:attr:`Condition.overrides`).
OVERRIDABLE = ("method", "run")
#: The fields a condition had before its remedies became overrides, and where each one lies now.
OLD_CONDITION_FIELDS = {"fill_unseen": "run.fill_unseen", "photometric": "run.train.photometric",
                        "policy": "run.policy", "input_blur_px": "run.policy.input_blur_px",
                        "method": "method", "epochs": "run.train.epochs",
                        "lr_schedule": "run.train.lr_schedule", "tube_scale": "run.tube_scale"}
OLD_IMAGE_FIELDS = ("augment", "degrade", "augment_views")


@dataclass(frozen=True)
class ConditionSettings:
    """What a condition trains with: the study's method and run settings with the condition's
    overrides laid over them (:meth:`StudyConfig.settings`).

    Attributes:
        method: the trained method.
        run: rounds, evaluation episodes, training and the policy's architecture.
    """

    method: str
    run: RunConfig


@dataclass(frozen=True)
class Condition:
    """One condition of the study.

    A condition holds what only a condition has; everything it trains differently is a dotted
    override of the study's ``method`` and ``run`` (resolved by :meth:`StudyConfig.settings`
    through :func:`tubeaug.configs.apply_overrides`, the loader presets use), e.g.::

        {name: "reconstruction, unseen filled", family: reconstruction,
         tube_images: {kind: reconstruction},
         overrides: {method: vsa-300+bc, run.fill_unseen: true, run.tube_scale: 1.5,
                     run.train.photometric: {p: 0.8}, run.train.lr_schedule: cosine}}

    Attributes:
        name: its label (tables, folders).
        family: what it varies (groups the figure's panels), e.g. "holes", "camera gain".
        level: the variation's size in the family's unit (the figure's x).
        series: the line within a family's panel, e.g. "plain" or "remedy".
        tube_images: where the tube samples' images come from
            (:class:`~tubeaug.experiments.tube_images.TubeImages`: the deployment world, a
            mesh, the seed's own reconstruction with baked or frame views, or the true room
            degraded).
        deploy_in_reconstruction: fly the demonstration and evaluate in the reconstruction
            too (the paper's setting) instead of the true room.
        deploy_camera: evaluate the policies of condition ``trained_as`` with this camera.
        trained_as: for an evaluation-only condition, whose policies it evaluates.
        overrides: dotted paths of the study's ``method`` and ``run`` and their values, e.g.
            ``run.train.epochs``, ``run.policy`` (a mapping merges into the study's policy),
            ``run.policy.input_blur_px`` (a fixed input low-pass), ``run.fill_unseen`` (random
            texture where the augmentation world has no surface), ``run.train.photometric``
            (random cameras during training), ``run.tube_scale``; an evaluation-only condition
            has none (its remedies are those of the condition it evaluates).

    Layout before overrides (``study.json`` and records written so): the fields ``augment``,
    ``degrade``, ``augment_views`` and the remedies ``fill_unseen``, ``input_blur_px``,
    ``photometric``, ``policy``, ``method``, ``epochs``, ``lr_schedule``, ``tube_scale``; they
    are converted on read (:func:`condition_from_old_fields`).
    """

    name: str
    family: str
    level: float = 0.0
    series: str = "plain"
    tube_images: TubeImages = field(default_factory=TubeImages)
    deploy_in_reconstruction: bool = False
    deploy_camera: Photometric | None = None
    trained_as: str | None = None
    overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        require((self.deploy_camera is None) == (self.trained_as is None),
                f"condition {self.name}.trained_as",
                "an evaluation-only condition needs both deploy_camera and trained_as")
        require(self.trained_as is None or not self.overrides,
                f"condition {self.name}.trained_as",
                "an evaluation-only condition trains nothing: its remedies are those of the "
                "condition it evaluates")
        for path in self.overrides:
            require(isinstance(path, str) and path.split(".")[0] in OVERRIDABLE,
                    f"condition {self.name}.overrides.{path}",
                    f"a condition overrides the study's {' and '.join(OVERRIDABLE)} only "
                    "(e.g. run.train.epochs)")

    @property
    def slug(self) -> str:
        return re.sub(r"[^a-z0-9]+", "-", self.name.lower()).strip("-")

    @property
    def trains(self) -> bool:
        return self.trained_as is None

    @staticmethod
    def upgrade_fields(data: Mapping[str, Any]) -> dict[str, Any]:
        """A condition stored before overrides (a record's) in today's layout; see
        :func:`condition_from_old_fields`."""
        return condition_from_old_fields(data)


def condition_from_old_fields(data: Mapping[str, Any], run: Mapping[str, Any] | None = None
                              ) -> dict[str, Any]:
    """A condition mapping of the layout before overrides in today's one (else unchanged).

    ``augment``/``degrade``/``augment_views`` become ``tube_images``
    (:func:`~tubeaug.experiments.tube_images.from_old_keys`); each remedy becomes the override
    that gives the run it gave (:data:`OLD_CONDITION_FIELDS`): ``method``, ``epochs``,
    ``lr_schedule``, ``tube_scale`` and a non-zero ``input_blur_px`` when set (they applied only
    then), ``policy`` when set (it replaced the study's policy: all its fields), and
    ``fill_unseen`` and ``photometric`` when they differ from the study's ``run`` (they always
    replaced it; ``run`` None: the defaults).

    Args:
        data: the stored condition.
        run: the study's stored ``run`` mapping, when known.
    """
    out = dict(data)
    if not any(k in out for k in (*OLD_CONDITION_FIELDS, *OLD_IMAGE_FIELDS)):
        return out
    images = {k: out.pop(k) for k in OLD_IMAGE_FIELDS if k in out}
    out["tube_images"] = from_old_keys(images, "augment", f"condition {out.get('name')}")
    old = {k: out.pop(k) for k in OLD_CONDITION_FIELDS if k in out}
    run = run or {}
    study = {"fill_unseen": run.get("fill_unseen", False),
             "photometric": run.get("train", {}).get("photometric")}
    overrides: dict[str, Any] = dict(out.pop("overrides", None) or {})
    for key, path in OLD_CONDITION_FIELDS.items():
        value = old.get(key)
        if key in study:
            if key in old and value != study[key]:
                overrides[path] = value
        elif value is not None and not (key == "input_blur_px" and value == 0):
            overrides[path] = value
    if overrides:
        out["overrides"] = overrides
    return out


@dataclass(frozen=True)
class StudyConfig:
    """The study: conditions, seeds and the shared run settings.

    Attributes:
        preset: the preset's name.
        out: results folder.
        method: the trained method (a tube-augmented visuomotor one, e.g. vsa-100+bc).
        seeds: method seeds; each has its own demonstration and reconstruction.
        run: rounds, evaluation episodes, training (as the main job's; ``run.eval_episodes``
            episodes per domain on ``seed_block``, and no ``run.test_episodes``).
        seed_block: the seed block every evaluation flies (:data:`SEED_BLOCKS
            <tubeaug.eval.evaluate.SEED_BLOCKS>`): the validation block design choices are made
            on, or the test block none sees (a study of its own, to confirm a choice).
        task: the task.
        world: the deployment world (the true room).
        camera: the policy's camera (its pinhole view).
        camera_model: the camera the vehicle carries (none: the policy's ideal pinhole): the
            demonstrations' frames, the reconstruction's input and every evaluation come
            through it (:class:`~tubeaug.vision.onboard.config.CameraModelConfig`).
        reconstruct: how each seed's demonstration is reconstructed.
        conditions: the conditions (see :class:`Condition`).
        workers: jobs at once (None: all cores).
    """

    preset: str = "custom"
    out: Path = Path("runs/study-reconstruction")
    method: str = "vsa-100+bc"
    seeds: tuple[int, ...] = (0, 1)
    run: RunConfig = field(default_factory=RunConfig)
    seed_block: SeedBlock = "validation"
    task: TaskConfig = field(default_factory=TaskConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    camera_model: CameraModelConfig = field(default_factory=CameraModelConfig)
    reconstruct: ReconstructionSetup = field(default_factory=ReconstructionSetup)
    conditions: tuple[Condition, ...] = ()
    workers: int | None = None

    def __post_init__(self) -> None:
        _require_augmented_visuomotor(self.method, "method")
        check_seed_block(self.seed_block)
        require(self.run.test_episodes == 0, "run.test_episodes",
                "the study flies one seed block, run.eval_episodes per domain: set seed_block: "
                "test instead")
        names = [c.name for c in self.conditions]
        require(len(set(names)) == len(names), "conditions", f"names repeat: {names}")
        slugs = [c.slug for c in self.conditions]
        require(len(set(slugs)) == len(slugs) and MESH_DIR not in slugs, "conditions",
                f"names must give distinct folders other than {MESH_DIR!r}: {slugs}")
        trained = {c.name for c in self.conditions if c.trains}
        self.camera_model.check(self.camera)
        for c in self.conditions:
            require(c.deploy_camera is None or self.camera_model.ideal,
                    f"conditions.{c.name}.deploy_camera",
                    "photometric deployment cameras re-grade the ideal pinhole's images; with a "
                    "real camera (camera_model.file) fly its settings in the envelope instead")
            require(c.trained_as is None or c.trained_as in trained,
                    f"condition {c.name}.trained_as",
                    f"names no trained condition ({sorted(trained)})")
            if c.trains:
                _require_augmented_visuomotor(self.settings(c).method,
                                              f"condition {c.name}.overrides.method")
                require(self.settings(c).run.test_episodes == 0,
                        f"condition {c.name}.overrides.run.test_episodes",
                        "the study flies one seed block: set the study's seed_block instead")

    def condition(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)

    def settings(self, condition: Condition) -> ConditionSettings:
        """The method and run settings ``condition`` trains with: the study's, with the
        condition's overrides laid over them by :func:`tubeaug.configs.apply_overrides` (for an
        evaluation-only condition: those of the condition it evaluates)."""
        c = self.condition(condition.trained_as) if condition.trained_as else condition
        return apply_overrides(ConditionSettings(self.method, self.run), c.overrides,
                               f"condition {c.name}.overrides")

    @staticmethod
    def upgrade_fields(data: Mapping[str, Any]) -> dict[str, Any]:
        """A ``study.json`` whose conditions are in the layout before overrides, in today's
        (:func:`condition_from_old_fields`, with the study's own ``run`` as the reference)."""
        out = dict(data)
        if isinstance(out.get("conditions"), list):
            run = out.get("run") if isinstance(out.get("run"), Mapping) else None
            out["conditions"] = [condition_from_old_fields(c, run) if isinstance(c, Mapping)
                                 else c for c in out["conditions"]]
        return out

    def record_paths(self) -> list[Path]:
        """Where each (condition, seed) record lies, conditions first."""
        return [_record_path(self, c, seed) for c in self.conditions for seed in self.seeds]


@dataclass(frozen=True)
class StudyRecord:
    """The result of one (condition, seed).

    Attributes:
        condition: the condition.
        seed: the method seed.
        evaluation: the policy's metrics in both deployment domains (on the study's seed
            block, which it names).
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
    return deploy, c.tube_images.augment_world(cfg.world, mesh)


def _augment_renderer(cfg: StudyConfig, c: Condition, world: WorldConfig | None,
                      mesh: str | None) -> ViewRenderer | CameraSession | None:
    """The tube samples' renderer: the deployment world's (None), the augmentation mesh's, or
    the demonstration's own frames warped through the reconstruction (``tube_images.views``)."""
    if c.tube_images.views == "frames":
        require(mesh is not None, f"condition {c.name}.tube_images.views",
                "'frames' needs the seed's reconstruction")
        assert mesh is not None
        return load_frame_renderer(Path(mesh).parents[1], cfg.camera)
    if world is None:
        return None
    return augmentation_camera(world, c.tube_images, cfg.camera_model, cfg.camera,
                               build_task(cfg.task).flight.dt)


def run_study_task(task: StudyTask) -> StudyRecord:
    """Train (or re-evaluate) one (condition, seed); returns its record (the grid writes it)."""
    t0 = time.perf_counter()
    cfg, c = task.config, task.config.condition(task.condition)
    tsk = build_task(cfg.task)
    baseline = ExpertBaseline(tsk, cfg.run.eval_episodes, cfg.seed_block)
    source = cfg.condition(c.trained_as) if c.trained_as is not None else c
    settings = cfg.settings(source)
    parsed = Method.parse(settings.method)
    deploy_world, augment_world = _worlds(cfg, source, task.reconstruction)
    run_dir = Path(cfg.out) / source.slug / f"seed_{task.seed}"
    with CameraSession(deploy_world, cfg.camera_model, cfg.camera, tsk.flight.dt) as deploy:
        training = None
        if c.trains:
            run = settings.run
            augment = _augment_renderer(cfg, c, augment_world, task.reconstruction)
            try:
                training = run_method(
                    parsed, task.seed, tsk, run, run_dir, baseline, deploy.source,
                    log=lambda msg: print(msg, flush=True),
                    augment_render=None if augment is None else image_source(augment))[-1]
            finally:
                if augment is not None:
                    augment.close()
            assert training.evaluation is not None
            evaluation = training.evaluation
        else:
            assert c.deploy_camera is not None
            factory = final_agent_factory(parsed, tsk, run_dir, cfg.run.rounds)
            render = photometric_source(deploy.source, c.deploy_camera)
            evaluation = evaluate_policy(tsk, factory, baseline, render).metrics
    record = StudyRecord(c, task.seed, evaluation, training,
                         None if augment_world is None else augment_world.source
                         if augment_world.degrade is None else f"true room, {c.name}",
                         time.perf_counter() - t0, MachineInfo.here())
    return record


def _protocol(cfg: StudyConfig) -> dict[str, Any]:
    """The fields of ``cfg`` that decide results: all but ``out``, ``workers`` and ``seeds``,
    with the conditions keyed by name (so that conditions can be added), each with the method
    and run settings its overrides resolve to in place of the overrides themselves (so that a
    study stored in an older layout, converted on read, is the same protocol)."""
    data = protocol_of(cfg, run_only=("out", "workers", "seeds"), by_name=("conditions",))
    for c in cfg.conditions:
        entry = data["conditions"][c.name]
        del entry["overrides"]
        if c.trains:
            entry["settings"] = to_jsonable(cfg.settings(c))
    return data


class StudyGrid(RecordFileGrid[StudyTask]):
    """The study as a job definition (see the module docstring)."""

    record_type = StudyRecord
    kind = "study"
    growable = ("conditions",)

    def __init__(self, cfg: StudyConfig) -> None:
        self.cfg = cfg
        self.out = Path(cfg.out)
        self.workers = cfg.workers
        self.meshes: dict[int, str] = {}

    def protocol(self) -> dict[str, Any]:
        return _protocol(self.cfg)

    def stored_protocol(self) -> dict[str, Any] | None:
        path = self.out / STUDY_FILE
        return _protocol(read_json(path, StudyConfig)) if path.exists() else None

    def refusal_hint(self) -> str:
        return ("Pass a new folder with --out (or delete this one) to start a new study; only "
                "more seeds, more conditions and workers may change")

    def write_protocol(self) -> None:
        """``study.json``: written by the first run; later runs add their new seeds and
        conditions to it."""
        path = self.out / STUDY_FILE
        if not path.exists():
            write_json(path, self.cfg)
            return
        stored = read_json(path, StudyConfig)
        names = {c.name for c in stored.conditions}
        merged = dataclasses.replace(
            stored, seeds=stored.seeds + tuple(s for s in self.cfg.seeds if s not in stored.seeds),
            conditions=stored.conditions + tuple(c for c in self.cfg.conditions
                                                 if c.name not in names))
        if merged != stored:
            write_json(path, merged)

    def prepare(self, say: Callable[[str], None]) -> None:
        """Reconstruct each seed's demonstration (resumed when made earlier)."""
        cfg = self.cfg
        if not any(c.tube_images.from_reconstruction or c.deploy_in_reconstruction
                   for c in cfg.conditions):
            return
        for seed in cfg.seeds:
            demo = DemoConfig(task=cfg.task, domain=Domain.NOISE, world=cfg.world,
                              policy_camera=cfg.camera, camera_model=cfg.camera_model,
                              seed=collection_seeds(seed, 0, cfg.run.demos_per_round)[0])
            report = reconstruct_demonstration(cfg.reconstruct, demo,
                                               self.out / MESH_DIR / f"seed_{seed}")
            self.meshes[seed] = report.mesh
            say(f"[study] seed {seed}: reconstruction {report.mesh}, coverage "
                f"{report.coverage:.3f}")

    def stages(self) -> Sequence[Sequence[Job[StudyTask]]]:
        """Trained conditions, then the evaluation-only ones (which load their policies)."""
        return [[Job(f"{c.slug}/seed_{s}", StudyTask(self.cfg, c.name, s, self.meshes.get(s)))
                 for c in self.cfg.conditions if c.trains == trains for s in self.cfg.seeds]
                for trains in (True, False)]

    def function(self) -> Callable[[StudyTask], StudyRecord]:
        return run_study_task

    def record_path(self, job: Job[StudyTask]) -> Path:
        return _record_path(self.cfg, self.cfg.condition(job.task.condition), job.task.seed)

    def describe(self, job: Job[StudyTask], result: StudyRecord) -> str:
        ev = result.evaluation
        return (f"{job.task.condition} seed {job.task.seed}: success noise "
                f"{ev[Domain.NOISE].policy.success_rate:.2f}, wind "
                f"{ev[Domain.NOISE_WIND].policy.success_rate:.2f}")


def run_study(cfg: StudyConfig, say: Callable[[str], None] = print) -> list[StudyRecord]:
    """Reconstruct each seed's demonstration (once), then run every (condition, seed) not
    finished earlier, trained conditions first; returns every finished record.

    Raises:
        ConfigError: the folder is in use or holds a study of another protocol.
    """
    run_grid(StudyGrid(cfg), say)
    return read_records(cfg.record_paths(), StudyRecord)
