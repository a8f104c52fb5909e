"""The configuration of an evaluation sweep and of its jobs (one (method, seed) each)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tubeaug.envs.task import TaskConfig
from tubeaug.errors import require
from tubeaug.experiments.rounds import RunConfig
from tubeaug.learning.imitation.methods import Method
from tubeaug.machine import available_cores
from tubeaug.runner.grid import protocol_of
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.worlds.world import WorldConfig

BACKENDS = ("local", "ray")
# Fields that change how a sweep runs, not what it computes: they may differ on a rerun.
EXECUTION_FIELDS = ("methods", "seeds", "out", "backend", "ray_address", "ray_max_retries",
                    "workers", "cpus_per_task", "gpus_per_task", "device")
EXECUTION_TRAIN_FIELDS = ("device", "threads", "num_workers", "progress", "tensorboard")


@dataclass(frozen=True)
class RoundSchedule:
    """Rounds of one method family (paper: VSA/SA M = 2, K = 1; the others M = 15, K = 10).

    Attributes:
        rounds: M, rounds of collection + training + evaluation.
        demos_per_round: K, demonstrations collected per round.
    """

    rounds: int = 2
    demos_per_round: int = 1

    def __post_init__(self) -> None:
        require(self.rounds >= 1, "schedule.rounds", f"must be >= 1, got {self.rounds}")
        require(self.demos_per_round >= 1, "schedule.demos_per_round",
                f"must be >= 1, got {self.demos_per_round}")


@dataclass(frozen=True)
class SweepConfig:
    """An evaluation sweep over methods and seeds.

    Attributes:
        preset: name of the preset these values came from (recorded in the results).
        methods: method names (see :mod:`tubeaug.learning.imitation.methods`), e.g. bc,
            vsa-100+dagger.
        seeds: method seeds; each (method, seed) is one job.
        augmented: rounds of the tube-augmented methods (VSA-S, SA-S), trained incrementally.
        baselines: rounds of all other methods, trained from scratch on all data so far.
        schedules: rounds of single methods, replacing their family's schedule, by method
            name (e.g. ``{"dr+dagger": {rounds: 12, demos_per_round: 10}}``: DR+DAgger to
            its paper 90 % point while the other baselines stop at 50 demonstrations). A
            method named here need not be among ``methods`` (a rerun may run a subset).
        run: the per-job template: evaluation episodes, training and architecture (its rounds
            and demos_per_round are replaced by the family's schedule).
        task: the task (reference, environment, expert) of collection and evaluation.
        world: the world the camera sees (the deployment world).
        camera: the onboard camera.
        augment_world: render the tube samples of VSA from this world instead (e.g. a
            reconstructed mesh); demonstrations and evaluations stay in ``world``.
        out: results folder.
        backend: "local" (a process pool on this machine) or "ray" (Ray tasks).
        ray_address: an existing Ray cluster ("host:port", "ray://host:port", "auto"); None
            starts a local Ray with ``workers`` CPUs.
        ray_max_retries: how often Ray reruns a job whose worker process or node died (the
            rerun resumes the job from its last finished round and epoch); a job's own errors
            are recorded, never retried.
        workers: concurrent jobs of the local pool, or CPUs of a local Ray (None: all cores).
        cpus_per_task: CPUs each Ray task reserves.
        gpus_per_task: GPUs each Ray task reserves (fractions share a GPU).
        device: where jobs train ("cpu" or "cuda"; checked inside the job, on its machine).
    """

    preset: str = "custom"
    methods: tuple[str, ...] = ("sa-20+bc", "state+bc")
    seeds: tuple[int, ...] = (0,)
    augmented: RoundSchedule = field(default_factory=lambda: RoundSchedule(2, 1))
    baselines: RoundSchedule = field(default_factory=lambda: RoundSchedule(15, 10))
    schedules: dict[str, RoundSchedule] = field(default_factory=dict)
    run: RunConfig = field(default_factory=RunConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    augment_world: WorldConfig | None = None
    out: Path = Path("runs/sweep")
    backend: str = "local"
    ray_address: str | None = None
    ray_max_retries: int = 3
    workers: int | None = None
    cpus_per_task: float = 1.0
    gpus_per_task: float = 0.0
    device: str = "cpu"

    def __post_init__(self) -> None:
        require(len(self.methods) > 0, "methods", "need at least one method")
        names = tuple(Method.parse(m).name for m in self.methods)
        require(len(set(names)) == len(names), "methods", f"listed twice: {names}")
        object.__setattr__(self, "methods", names)
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        schedules = {Method.parse(m).name: s for m, s in dict(self.schedules).items()}
        require(len(schedules) == len(self.schedules), "schedules",
                f"names one method twice: {sorted(self.schedules)}")
        require(all(isinstance(s, RoundSchedule) for s in schedules.values()), "schedules",
                "each value must be a schedule {rounds: M, demos_per_round: K}")
        object.__setattr__(self, "schedules", schedules)
        require(len(self.seeds) > 0, "seeds", "need at least one seed")
        require(all(s >= 0 for s in self.seeds), "seeds", "must be non-negative integers")
        require(len(set(self.seeds)) == len(self.seeds), "seeds", f"listed twice: {self.seeds}")
        require(self.run.test_episodes == 0, "run.test_episodes",
                "a sweep flies the validation seed block only (the test block is the main "
                "job's)")
        require(self.backend in BACKENDS, "backend",
                f"must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        require(self.ray_address is None or self.backend == "ray", "ray_address",
                "is only used with --backend ray")
        require(self.ray_max_retries >= 0, "ray_max_retries",
                f"must be >= 0, got {self.ray_max_retries}")
        require(self.workers is None or self.workers >= 1, "workers",
                f"must be >= 1, got {self.workers}")
        require(self.cpus_per_task > 0, "cpus_per_task", "must be positive")
        require(self.gpus_per_task >= 0, "gpus_per_task", "must be >= 0")
        require(self.gpus_per_task == 0 or self.backend == "ray", "gpus_per_task",
                "GPU reservations need --backend ray (the local pool trains on --device)")
        require(self.device in ("cpu", "cuda"), "device",
                f"must be 'cpu' or 'cuda', got {self.device!r}")

    def schedule(self, method: str) -> RoundSchedule:
        """The rounds of ``method``: its own (``schedules``), else its family's."""
        parsed = Method.parse(method)
        if parsed.name in self.schedules:
            return self.schedules[parsed.name]
        return self.augmented if parsed.augments else self.baselines

    def job_dir(self, method: str, seed: int) -> Path:
        return Path(self.out) / Method.parse(method).name / f"seed_{seed}"

    @property
    def n_workers(self) -> int:
        return self.workers if self.workers is not None else available_cores()


@dataclass(frozen=True)
class JobTask:
    """What a worker needs to run one job (picklable; the config travels with it)."""

    config: SweepConfig
    method: str
    seed: int


def fingerprint(cfg: SweepConfig) -> dict[str, Any]:
    """The fields that decide a sweep's results (everything but :data:`EXECUTION_FIELDS`)."""
    data = protocol_of(cfg, run_only=EXECUTION_FIELDS)
    for key in EXECUTION_TRAIN_FIELDS:
        data["run"]["train"].pop(key, None)
    for key in ("rounds", "demos_per_round", "tensorboard"):  # schedules; how it runs
        data["run"].pop(key)
    return data
