"""The records a sweep leaves behind, typed: ``sweep.json`` (the configuration that decides the
results) and one ``job.json`` per (method, seed) with its round records (or its error, a
:class:`~tubeaug.runner.grid.JobError`). JSON in and out through
:mod:`tubeaug.io`, which refuses unknown keys."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from tubeaug.errors import ConfigError
from tubeaug.experiments.rounds import RoundRecord
from tubeaug.experiments.sweep_config import RoundSchedule, SweepConfig
from tubeaug.io import read_json, to_jsonable
from tubeaug.machine import MachineInfo
from tubeaug.runner.grid import JobError

SWEEP_FILE = "sweep.json"
JOB_FILE = "job.json"
TRAJECTORY_FILE = "trajectory_wind.npz"  # the Fig. 6 data beside a job record
SWEEP_FORMAT = "tubeaug-sweep"
JOB_FORMAT = "tubeaug-sweep-job"
VERSION = 2


@dataclass(frozen=True)
class SweepRecord:
    """``sweep.json``: the configuration (its result-deciding part is compared on reruns) and
    the union of the methods and seeds run in the folder, with each method's schedule."""

    config: SweepConfig
    methods: tuple[str, ...]
    seeds: tuple[int, ...]
    schedules: dict[str, RoundSchedule]
    format: str = SWEEP_FORMAT
    version: int = VERSION


@dataclass(frozen=True)
class JobRecord:
    """``job.json``: one (method, seed) job.

    Attributes:
        method, seed, schedule: the job.
        status: "finished" or "failed".
        rounds: the records of its finished rounds (all of them when finished).
        error: what went wrong (failed jobs).
        trajectory: the Fig. 6 file beside it (finished jobs), relative to the job folder.
        wall_time_s: wall time of this run of the job [s] (NaN when unknown).
        host, pid: where it ran.
        machine: the CPU, its ISA and the library versions of that host.
    """

    method: str
    seed: int
    schedule: RoundSchedule
    status: Literal["finished", "failed"]
    rounds: tuple[RoundRecord, ...]
    error: JobError | None
    trajectory: str | None
    wall_time_s: float
    host: str
    pid: int
    machine: MachineInfo
    format: str = JOB_FORMAT
    version: int = VERSION

    @property
    def finished(self) -> bool:
        return self.status == "finished"


def read_sweep(results_dir: Path) -> SweepRecord:
    """The ``sweep.json`` of a results folder (ConfigError if it is not one)."""
    path = Path(results_dir) / SWEEP_FILE
    if not path.is_file():
        raise ConfigError(str(results_dir), f"is not a sweep results folder (no {SWEEP_FILE})")
    return read_json(path, SweepRecord)


def read_job(path: Path) -> JobRecord | None:
    """A job's ``job.json``, or None when it is missing or unreadable (then the job reruns)."""
    try:
        return read_json(path, JobRecord)
    except ConfigError:
        return None


def comparable(job: JobRecord | None) -> Any:
    """A job record as JSON without timing, host and process fields: equal for equal results."""
    if job is None:
        return None
    rounds = [dataclasses.replace(r, collect_time_s=0.0, train_time_s=0.0, round_time_s=0.0,
                                  cumulative_time_s=0.0) for r in job.rounds]
    data = to_jsonable(dataclasses.replace(job, rounds=tuple(rounds), wall_time_s=0.0,
                                           host="", pid=0))
    data.pop("machine")
    for r in data["rounds"]:
        for m in (r.get("evaluation") or {}).get("domains", {}).values():
            for who in ("policy", "expert"):
                m[who].pop("ms_per_action")
    return data
