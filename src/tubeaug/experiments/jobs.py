"""The job function of the sweeps: one (method, seed), run in a worker process or a Ray task
(by :func:`tubeaug.runner.grid.run_grid`).

Each worker process builds, once, what all its jobs share (:class:`_Shared`): the task, the
expert's episodes on the evaluation seeds and, for visuomotor methods, its own renderer (an EGL
context belongs to the process that made it, so it is created here and never passed between
processes). The Fig. 6 data of a job is its final round's first noise+wind evaluation episode,
written by the round itself (:data:`tubeaug.experiments.rounds.PAIR_FILE`), copied beside the job
record.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from tubeaug.envs.task import Task, build_task
from tubeaug.eval.evaluate import ExpertBaseline
from tubeaug.experiments.records import JOB_FILE, TRAJECTORY_FILE, JobRecord
from tubeaug.experiments.rounds import (
    PAIR_FILE,
    ROUND_FILE,
    RoundRecord,
    RunConfig,
    round_dir,
    run_method,
)
from tubeaug.experiments.sweep_config import JobTask, SweepConfig
from tubeaug.io import atomic_write_bytes, read_json, write_json
from tubeaug.learning.imitation.methods import Method
from tubeaug.machine import MachineInfo
from tubeaug.runner.grid import JobError
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import WorldConfig


@dataclass
class _Shared:
    """What the jobs of one worker process share, per configuration."""

    tasks: dict[object, Task]
    baselines: dict[object, ExpertBaseline]
    renderers: dict[object, Renderer]

    def task(self, cfg: SweepConfig) -> Task:
        if cfg.task not in self.tasks:
            self.tasks[cfg.task] = build_task(cfg.task)
        return self.tasks[cfg.task]

    def baseline(self, cfg: SweepConfig) -> ExpertBaseline:
        key = (cfg.task, cfg.run.eval_episodes)
        if key not in self.baselines:
            self.baselines[key] = ExpertBaseline(self.task(cfg), cfg.run.eval_episodes)
        return self.baselines[key]

    def renderer(self, world: WorldConfig, camera: CameraConfig) -> Renderer:
        key = (world, camera)
        if key not in self.renderers:
            r = Renderer(world, camera)
            atexit.register(r.close)
            self.renderers[key] = r
        return self.renderers[key]


_SHARED = _Shared({}, {}, {})


@dataclass(frozen=True, eq=False)
class JobOutput:
    """What a job returns to the driver: its record and the bytes of its Fig. 6 file (so that
    results land where the driver runs even without a file system shared with the workers)."""

    record: JobRecord
    trajectory: bytes | None


def job_run_config(cfg: SweepConfig, method: str) -> RunConfig:
    """The job's RunConfig: the template with its family's rounds and K, training on the
    sweep's device, quiet, one thread."""
    schedule = cfg.schedule(method)
    train = dataclasses.replace(cfg.run.train, device=cfg.device, progress=False, threads=1)
    return dataclasses.replace(cfg.run, rounds=schedule.rounds,
                               demos_per_round=schedule.demos_per_round, train=train)


def finished_rounds(job_dir: Path) -> tuple[RoundRecord, ...]:
    """The readable round records of a job folder, in order, up to the first unreadable one."""
    out = []
    for path in sorted(Path(job_dir).glob(f"round_*/{ROUND_FILE}")):
        try:
            out.append(read_json(path, RoundRecord))
        except Exception:  # noqa: BLE001 - a damaged round ends the list
            break
    return tuple(out)


def job_record(task: JobTask, rounds: tuple[RoundRecord, ...], wall_time_s: float,
               error: JobError | None = None) -> JobRecord:
    """The ``job.json`` of a finished job (``error`` None) or of one that failed."""
    return JobRecord(method=task.method, seed=task.seed,
                     schedule=task.config.schedule(task.method),
                     status="failed" if error is not None else "finished", rounds=rounds,
                     error=error, trajectory=None if error is not None else TRAJECTORY_FILE,
                     wall_time_s=wall_time_s, host=socket.gethostname(), pid=os.getpid(),
                     machine=MachineInfo.here())


def run_job(task: JobTask) -> JobOutput:
    """Run (or resume) one job; write and return its record and Fig. 6 file.

    Never raises for an error of the job itself: the record then has status "failed", with
    the rounds finished before the error.
    """
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    cfg = task.config
    job_dir = cfg.job_dir(task.method, task.seed)
    job_dir.mkdir(parents=True, exist_ok=True)
    try:
        parsed = Method.parse(task.method)
        render = augment = None
        if parsed.uses_images:
            render = _SHARED.renderer(cfg.world, cfg.camera).render_states
            if cfg.augment_world is not None:
                augment = _SHARED.renderer(cfg.augment_world, cfg.camera).render_states
        records = run_method(parsed, task.seed, _SHARED.task(cfg), job_run_config(cfg, task.method),
                             job_dir, _SHARED.baseline(cfg), render,
                             log=lambda msg: print(msg, flush=True), augment_render=augment)
        trajectory = (round_dir(job_dir, len(records) - 1) / PAIR_FILE).read_bytes()
        output = JobOutput(job_record(task, tuple(records), time.perf_counter() - t0),
                           trajectory)
    except Exception as err:  # noqa: BLE001 - recorded, the sweep goes on
        output = JobOutput(job_record(task, finished_rounds(job_dir),
                                      time.perf_counter() - t0, JobError.of(err)), None)
    write_job(job_dir, output)
    return output


def write_job(job_dir: Path, output: JobOutput) -> None:
    """Write the Fig. 6 file, then ``job.json`` (last: it marks the job finished), each
    atomically. The driver calls it too with what the task returned."""
    if output.trajectory is not None:
        atomic_write_bytes(Path(job_dir) / TRAJECTORY_FILE, output.trajectory)
    write_json(Path(job_dir) / JOB_FILE, output.record)
