"""``tubeaug sweep``: the paper's evaluation protocol (SV-C) over methods and seeds, one job
definition on the job grid (:mod:`tubeaug.runner.grid`).

A job is one (method, seed), id ``<method>/seed_<s>``: M rounds of (collect K demonstrations,
augment, train, evaluate in both deployment domains on the evaluation seeds shared with the
expert), run by :func:`tubeaug.experiments.jobs.run_job` into ``out/<method>/seed_<s>/`` and
summarised in its ``job.json`` (:class:`~tubeaug.experiments.records.JobRecord`, written
atomically). A job that raises leaves a ``job.json`` with status "failed" and its error; the
sweep goes on.

Resume: rerunning the same command skips jobs whose ``job.json`` says "finished" and reruns the
others (failed ones included), which resume from their last finished round (and an interrupted
training from its last finished epoch). A sweep killed at any moment therefore loses nothing
and redoes nothing finished.

The protocol is ``sweep.json`` (:class:`~tubeaug.experiments.records.SweepRecord`): the
configuration that decides the results. A rerun in the same folder may add (or leave out)
methods and seeds, and may change how it runs (backend, workers, resources, device); any other
difference is refused with a :class:`ConfigError`, because it would mix results of two
protocols.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tubeaug.experiments.jobs import JobOutput, finished_rounds, job_record, run_job, write_job
from tubeaug.experiments.records import (
    JOB_FILE,
    SWEEP_FILE,
    JobRecord,
    SweepRecord,
    read_job,
    read_sweep,
)
from tubeaug.experiments.sweep_config import JobTask, SweepConfig, fingerprint
from tubeaug.io import write_json
from tubeaug.runner.backends import LocalBackend, RayBackend, check_ray_address
from tubeaug.runner.grid import GridDefinition, Job, JobFailure, check_protocol, run_grid
from tubeaug.sim.disturbances import Domain


def make_backend(cfg: SweepConfig, n_tasks: int) -> LocalBackend | RayBackend:
    """The backend ``cfg`` asks for."""
    if cfg.backend == "ray":
        return RayBackend(cfg.ray_address, cfg.n_workers, cfg.cpus_per_task, cfg.gpus_per_task,
                          cfg.ray_max_retries)
    return LocalBackend(min(cfg.n_workers, max(1, n_tasks)))


def _result_line(job: JobRecord) -> str:
    name = f"{job.method} seed {job.seed}"
    if not job.finished:
        err = job.error
        return f"FAILED {name}: {err.type if err else '?'}: {err.message if err else ''}"
    last = job.rounds[-1]
    ev = last.evaluation
    if ev is None:
        return f"finished {name}: {last.demonstrations} demonstrations"
    noise, wind = ev[Domain.NOISE], ev[Domain.NOISE_WIND]
    return (f"finished {name}: {last.demonstrations} demonstrations, success noise "
            f"{noise.policy.success_rate:.2f} wind {wind.policy.success_rate:.2f}, expert gap "
            f"{noise.expert_gap:.1f} % / {wind.expert_gap:.1f} %, {job.wall_time_s:.0f} s")


class SweepGrid(GridDefinition[JobTask]):
    """The sweep as a job definition: protocol ``sweep.json``, one job per (method, seed) with
    id ``<method>/seed_<s>``, job function :func:`~tubeaug.experiments.jobs.run_job`, record
    ``job.json`` (which also records failures)."""

    kind = "sweep"

    def __init__(self, cfg: SweepConfig) -> None:
        self.cfg = cfg
        self.out = Path(cfg.out)

    def protocol(self) -> dict[str, Any]:
        return fingerprint(self.cfg)

    def stored_protocol(self) -> dict[str, Any] | None:
        if not (self.out / SWEEP_FILE).exists():
            return None
        return fingerprint(read_sweep(self.out).config)

    def refusal_hint(self) -> str:
        return ("Pass a new folder with --out (or delete this one) to start a new sweep; only "
                "methods, seeds and how it runs may change")

    def write_protocol(self) -> None:
        """``sweep.json``: the first run's configuration, the union of every run's methods and
        seeds."""
        cfg, methods, seeds = self.cfg, list(self.cfg.methods), list(self.cfg.seeds)
        config = cfg
        if (self.out / SWEEP_FILE).exists():
            stored = read_sweep(self.out)
            methods = list(stored.methods) + [m for m in methods if m not in stored.methods]
            seeds = list(stored.seeds) + [s for s in seeds if s not in stored.seeds]
            config = stored.config  # the record keeps the first run's execution fields
        write_json(self.out / SWEEP_FILE,
                   SweepRecord(config=dataclasses.replace(config, out=Path(".")),
                               methods=tuple(methods), seeds=tuple(seeds),
                               schedules={m: cfg.schedule(m) for m in methods}))

    def stages(self) -> Sequence[Sequence[Job[JobTask]]]:
        return [[Job(f"{m}/seed_{s}", JobTask(self.cfg, m, s))
                 for m in self.cfg.methods for s in self.cfg.seeds]]

    def function(self) -> Callable[[JobTask], JobOutput]:
        return run_job

    def _dir(self, job: Job[JobTask]) -> Path:
        return self.cfg.job_dir(job.task.method, job.task.seed)

    def is_finished(self, job: Job[JobTask]) -> bool:
        record = read_job(self._dir(job) / JOB_FILE)
        return record is not None and record.finished

    def store(self, job: Job[JobTask], result: JobOutput) -> bool:
        write_job(self._dir(job), result)
        return result.record.finished

    def describe(self, job: Job[JobTask], result: JobOutput) -> str:
        return _result_line(result.record)

    def record_failure(self, job: Job[JobTask], failure: JobFailure) -> None:
        """A failed ``job.json`` with the rounds finished before the failure."""
        rounds = finished_rounds(self._dir(job))
        write_job(self._dir(job), JobOutput(job_record(job.task, rounds, failure.wall_time_s,
                                                       failure.error), None))

    def backend(self, n_tasks: int) -> LocalBackend | RayBackend:
        return make_backend(self.cfg, n_tasks)


def claim_results_folder(cfg: SweepConfig) -> SweepRecord:
    """Create or check ``cfg.out``; write ``sweep.json`` (methods and seeds: the union of all
    runs in this folder). ConfigError if the folder holds results of another configuration."""
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    check_protocol(SweepGrid(cfg))
    return read_sweep(cfg.out)


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did: jobs (method, seed) skipped (finished earlier), finished and failed
    now, and its wall time [s]."""

    out: Path
    skipped: tuple[tuple[str, int], ...]
    finished: tuple[tuple[str, int], ...]
    failed: tuple[tuple[str, int], ...]
    wall_time_s: float


def run_sweep(cfg: SweepConfig, progress: bool = True) -> SweepSummary:
    """Run (or resume) every (method, seed) job of ``cfg`` on its backend.

    Returns:
        Which jobs were skipped, finished and failed. Failed jobs do not raise: each has a
        ``job.json`` with its error (rerun the command to retry them).

    Raises:
        ConfigError: the folder holds another configuration, is in use, or the Ray cluster
            does not answer.
    """
    if cfg.backend == "ray" and cfg.ray_address is not None:
        check_ray_address(cfg.ray_address)  # before anything is written, even with no jobs left
    # workers (Ray's in particular) need not share the driver's working directory
    cfg = dataclasses.replace(cfg, out=Path(cfg.out).resolve())
    say: Callable[[str], None] = (lambda m: print(m, flush=True)) if progress else (
        lambda _m: None)
    say(f"sweep {cfg.preset}: backend {cfg.backend}")
    done = run_grid(SweepGrid(cfg), say)
    def pairs(jobs: tuple[Job[JobTask], ...]) -> tuple[tuple[str, int], ...]:
        return tuple((j.task.method, j.task.seed) for j in jobs)

    summary = SweepSummary(done.out, pairs(done.skipped), pairs(done.finished),
                           pairs(done.failed), done.wall_time_s)
    say(f"`tubeaug report {done.out}` for the tables")
    return summary
