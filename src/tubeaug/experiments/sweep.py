"""``tubeaug sweep``: the paper's evaluation protocol (SV-C) over methods and seeds.

A job is one (method, seed): M rounds of (collect K demonstrations, augment, train, evaluate in
both deployment domains on the evaluation seeds shared with the expert), run by
:func:`tubeaug.experiments.jobs.run_job` into ``out/<method>/seed_<s>/`` and summarised in its
``job.json`` (written atomically). A job that raises leaves a ``job.json`` with status "failed"
and its error; the sweep goes on.

Resume: rerunning the same command skips jobs whose ``job.json`` says "finished" and reruns the
others (failed ones included), which resume from their last finished round (and an interrupted
training from its last finished epoch). A sweep killed at any moment therefore loses nothing
and redoes nothing finished.

The results folder holds ``sweep.json``: the configuration that decides the results. A rerun
in the same folder may add (or leave out) methods and seeds, and may change how it runs (backend,
workers, resources, device); any other difference is refused with a :class:`ConfigError`,
because it would mix results of two protocols.
"""

from __future__ import annotations

import dataclasses
import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from tubeaug.errors import ConfigError
from tubeaug.experiments.backends import LocalBackend, RayBackend, check_ray_address
from tubeaug.experiments.jobs import (
    JobOutput,
    finished_rounds,
    job_record,
    run_job,
    write_job,
)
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
from tubeaug.sim.disturbances import Domain


def _differences(a: Any, b: Any, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _differences(a.get(k), b.get(k), f"{where}.{k}" if where else k)
        return out
    return [] if a == b else [f"{where} ({a!r} there, {b!r} now)"]


def claim_results_folder(cfg: SweepConfig) -> SweepRecord:
    """Create or check ``cfg.out``; write ``sweep.json`` (methods and seeds: the union of all
    runs in this folder). ConfigError if the folder holds results of another configuration."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    methods, seeds = list(cfg.methods), list(cfg.seeds)
    config = cfg
    if (out / SWEEP_FILE).exists():
        stored = read_sweep(out)
        diff = _differences(fingerprint(stored.config), fingerprint(cfg))
        if diff:
            raise ConfigError(str(out), "holds results of another sweep configuration, which "
                              "differs in " + "; ".join(diff[:6]) + (" ..." if len(diff) > 6
                                                                    else "")
                              + ". Pass a new folder with --out (or delete this one) to start "
                                "a new sweep; only methods, seeds and how it runs may change")
        methods = list(stored.methods) + [m for m in methods if m not in stored.methods]
        seeds = list(stored.seeds) + [s for s in seeds if s not in stored.seeds]
        config = stored.config  # the record keeps the first run's execution fields
    record = SweepRecord(config=dataclasses.replace(config, out=Path(".")),
                         methods=tuple(methods), seeds=tuple(seeds),
                         schedules={m: cfg.schedule(m) for m in methods})
    write_json(out / SWEEP_FILE, record)
    return record


@contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on the results folder (one sweep at a time writes into it)."""
    path = Path(out) / ".sweep.lock"
    with open(path, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            raise ConfigError(str(out), "another sweep is writing into this folder "
                                        f"({fh.read().strip() or 'pid unknown'}); wait for it "
                                        "or pass another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}")
        fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did: jobs skipped (finished earlier), finished and failed now."""

    out: Path
    skipped: tuple[tuple[str, int], ...]
    finished: tuple[tuple[str, int], ...]
    failed: tuple[tuple[str, int], ...]
    wall_time_s: float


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


def run_sweep(cfg: SweepConfig, progress: bool = True) -> SweepSummary:
    """Run (or resume) every (method, seed) job of ``cfg`` on its backend.

    Returns:
        Which jobs were skipped, finished and failed. Failed jobs do not raise: each has a
        ``job.json`` with its error (rerun the command to retry them).

    Raises:
        ConfigError: the folder holds another configuration, is in use, or the Ray cluster
            does not answer.
    """
    t0 = time.perf_counter()
    if cfg.backend == "ray" and cfg.ray_address is not None:
        check_ray_address(cfg.ray_address)  # before anything is written, even with no jobs left
    # workers (Ray's in particular) need not share the driver's working directory
    cfg = dataclasses.replace(cfg, out=Path(cfg.out).resolve())
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        claim_results_folder(cfg)
        tasks, skipped = [], []
        for method in cfg.methods:
            for seed in cfg.seeds:
                job = read_job(cfg.job_dir(method, seed) / JOB_FILE)
                if job is not None and job.finished:
                    skipped.append((method, seed))
                else:
                    tasks.append(JobTask(cfg, method, seed))
        say = tqdm.write if progress else (lambda _m: None)
        say(f"sweep {cfg.preset}: {len(tasks)} job(s) to run, {len(skipped)} finished earlier; "
            f"backend {cfg.backend}, results in {out}")
        finished: list[tuple[str, int]] = []
        failed: list[tuple[str, int]] = []
        if tasks:
            with make_backend(cfg, n_tasks=len(tasks)) as backend:
                bar = tqdm(total=len(tasks), desc="jobs", unit="job", disable=not progress)
                for task, result in backend.imap_unordered(run_job, tasks):
                    if isinstance(result, BaseException):  # the worker itself died
                        retries = (f" (Ray reruns such a job up to {cfg.ray_max_retries} "
                                   "times)" if cfg.backend == "ray" else "")
                        note = ("the worker process died (killed, out of memory or crashed, "
                                f"or its node was lost) while this job ran or waited{retries}; "
                                "rerun the command to retry")
                        rounds = finished_rounds(cfg.job_dir(task.method, task.seed))
                        result = JobOutput(job_record(task, rounds, float("nan"), result,
                                                      note), None)
                    write_job(cfg.job_dir(task.method, task.seed), result)
                    job = result.record
                    (finished if job.finished else failed).append((task.method, task.seed))
                    say(_result_line(job))
                    bar.update(1)
                bar.close()
    summary = SweepSummary(out, tuple(skipped), tuple(finished), tuple(failed),
                           time.perf_counter() - t0)
    say(f"sweep done in {summary.wall_time_s:.0f} s: {len(finished)} finished, "
        f"{len(failed)} failed, {len(skipped)} skipped; `tubeaug report {out}` for the tables")
    return summary
