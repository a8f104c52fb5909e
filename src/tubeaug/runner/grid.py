"""One resumable grid of jobs in a folder: what sweeps and studies run on.

A grid definition (:class:`GridDefinition`) says what the jobs are and what they decide; the
grid (:func:`run_grid`) does the rest, the same for every definition:

1. **One run per folder.** :func:`folder_lock` holds an ``flock`` on ``<out>/.grid.lock`` while
   the grid runs; a second run into the same folder is refused with a
   :class:`~tubeaug.errors.ConfigError` naming the folder and the holder (kind, host, pid). The
   kernel releases the lock when its holder dies, however it dies; the holder's name, left in
   the file by a process that never released it, marks the lock stale, and the new run takes
   it over (and says so).
2. **One protocol per folder.** The folder's manifest (:mod:`tubeaug.runner.manifest`) names
   the definition's :attr:`GridDefinition.kind`; the definition's protocol (the fields that
   decide results, as JSON) is compared with the one stored in the folder; a difference is
   refused with a ConfigError naming the folder and each differing field
   ("run.train.epochs (2 there, 3 now)"). Fields that only say how it runs (workers, backend)
   are not part of the protocol (:func:`protocol_of` leaves them out); mappings named in
   :attr:`GridDefinition.growable` may gain keys (more conditions) but not change the ones
   they have.
3. **Finished jobs are skipped** (the definition reads its record); the others run on the
   definition's backend (:mod:`tubeaug.runner.backends`: a process pool or Ray), stage by
   stage (a later stage may read what an earlier one wrote).
4. **Failures are records.** A job function that raises, or a worker that dies, leaves a typed
   failure (:class:`JobError`: type, message, traceback) through
   :meth:`GridDefinition.record_failure` (by default ``<out>/<job id>/failure.json``, a
   :class:`JobFailure`); the other jobs go on, and a rerun retries the job.
5. **Progress lines**: one per job as it ends, ``[sweep 3/16, 1 failed, 412 s] ...``.

Every record is written through :mod:`tubeaug.io` (atomic); the lock file alone is written in
place (an ``flock`` needs a file that stays where it is). Job functions must be importable,
picklable top-level functions, and their tasks picklable: they run in spawned processes or on
Ray nodes.
"""

from __future__ import annotations

import fcntl
import os
import socket
import time
import traceback
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

from tubeaug.errors import ConfigError
from tubeaug.io import read_json, to_jsonable, write_json
from tubeaug.machine import MachineInfo, available_cores
from tubeaug.runner.backends import Backend, LocalBackend
from tubeaug.runner.manifest import claim_folder

T = TypeVar("T")
R = TypeVar("R")
LOCK_FILE = ".grid.lock"
FAILURE_FILE = "failure.json"
RECORD_FILE = "record.json"  # a job's record in its folder (grids of one record file per job)
FAILURE_FORMAT = "tubeaug-grid-failure"
DEAD_WORKER = ("the worker process died (killed, out of memory or crashed, or its node was "
               "lost) while this job ran or waited{retries}; rerun the command to retry")
MAX_LISTED = 6  # differing fields named in a refusal


@dataclass(frozen=True)
class JobError:
    """Why a job failed: exception type, message and traceback (as Python formats them)."""

    type: str
    message: str
    traceback: str

    @classmethod
    def of(cls, error: BaseException, note: str = "") -> JobError:
        """The error of ``error``, with ``note`` appended to its message in parentheses."""
        return cls(type(error).__name__, f"{error} ({note})" if note else str(error),
                   "".join(traceback.format_exception(error)))


@dataclass(frozen=True)
class JobFailure:
    """``failure.json``: a job that raised or whose worker died (a rerun retries it).

    Attributes:
        job: the job's id (its folder relative to the grid's).
        error: what went wrong.
        wall_time_s: wall time of the failed attempt [s] (NaN when its worker died).
        host, pid: where it ran (the driver's, when the worker died).
        machine: the CPU, its ISA and the library versions of that host.
    """

    job: str
    error: JobError
    wall_time_s: float
    host: str
    pid: int
    machine: MachineInfo
    format: str = FAILURE_FORMAT
    version: int = 1


@dataclass(frozen=True)
class Job(Generic[T]):
    """One job: a stable id, which is also its folder relative to the grid's (e.g.
    ``bc/seed_0``), and the picklable task its job function gets."""

    id: str
    task: T


@dataclass(frozen=True)
class GridSummary(Generic[T]):
    """What a grid run did: jobs skipped (finished earlier), finished and failed now, and its
    wall time [s]."""

    out: Path
    skipped: tuple[Job[T], ...]
    finished: tuple[Job[T], ...]
    failed: tuple[Job[T], ...]
    wall_time_s: float


class GridDefinition(ABC, Generic[T]):
    """What a grid runs: its protocol, its jobs, their function and records.

    Attributes:
        kind: what it is called in messages ("sweep", "study").
        growable: dotted paths of protocol mappings that may gain keys on a rerun.
        out: the results folder.
        workers: the processes of the default :meth:`backend` (None: all available cores).
    """

    kind: ClassVar[str] = "grid"
    growable: ClassVar[tuple[str, ...]] = ()
    out: Path
    workers: int | None = None

    @abstractmethod
    def protocol(self) -> dict[str, Any]:
        """The fields of this run that decide results, as JSON."""

    @abstractmethod
    def stored_protocol(self) -> dict[str, Any] | None:
        """The protocol stored in :attr:`out` (None: no results there yet)."""

    @abstractmethod
    def write_protocol(self) -> None:
        """Store the protocol in :attr:`out` (called once it has been checked)."""

    def refusal_hint(self) -> str:
        """What to do instead, appended to the refusal of a changed protocol."""
        return (f"Pass a new folder with --out (or delete this one) to start a new {self.kind}; "
                "only how it runs may change")

    def prepare(self, say: Callable[[str], None]) -> None:  # noqa: B027 - optional hook
        """Work the jobs need before they start, in the driver, under the lock."""

    @abstractmethod
    def stages(self) -> Sequence[Sequence[Job[T]]]:
        """The jobs, in stages run one after another (after :meth:`prepare`)."""

    @abstractmethod
    def function(self) -> Callable[[T], Any]:
        """The job function: an importable top-level function of a task."""

    @abstractmethod
    def is_finished(self, job: Job[T]) -> bool:
        """Whether the folder holds the job's finished record."""

    @abstractmethod
    def store(self, job: Job[T], result: Any) -> bool:
        """Write what the job function returned (in the driver); whether the job finished."""

    @abstractmethod
    def describe(self, job: Job[T], result: Any) -> str:
        """A line on what the job function returned."""

    def record_failure(self, job: Job[T], failure: JobFailure) -> None:
        """Record a job that raised or whose worker died (default: its ``failure.json``)."""
        write_json(Path(self.out) / job.id / FAILURE_FILE, failure)

    def clear_failure(self, job: Job[T]) -> None:
        """Forget an earlier failure of a job that has now finished."""
        (Path(self.out) / job.id / FAILURE_FILE).unlink(missing_ok=True)

    def backend(self, n_tasks: int) -> Backend:
        """Where the jobs run (default: a local process pool of :attr:`workers` processes, at
        most one per task)."""
        workers = self.workers if self.workers is not None else available_cores()
        return LocalBackend(min(workers, max(1, n_tasks)))


class RecordFileGrid(GridDefinition[T]):
    """A grid whose every job writes one JSON record file: finished = the file reads back as a
    ``record_type``; storing writes it atomically (through :func:`tubeaug.io.write_json`)."""

    record_type: ClassVar[type]

    @abstractmethod
    def record_path(self, job: Job[T]) -> Path:
        """Where the job's record lies."""

    def is_finished(self, job: Job[T]) -> bool:
        try:
            read_json(self.record_path(job), self.record_type)
        except ConfigError:  # missing or unreadable: run it (again)
            return False
        return True

    def store(self, job: Job[T], result: Any) -> bool:
        write_json(self.record_path(job), result)
        return True


def read_records(paths: Iterable[Path], record_type: type[R]) -> list[R]:
    """The records at ``paths`` that exist, in that order, each read as ``record_type``.

    A job not finished yet, or failed (its folder holds a ``failure.json`` instead), has no
    record and is skipped.

    Raises:
        ConfigError: a record that exists but does not read as ``record_type``.
    """
    return [read_json(path, record_type) for path in paths if Path(path).is_file()]


def protocol_of(config: Any, run_only: Iterable[str] = (),
                by_name: Iterable[str] = ()) -> dict[str, Any]:
    """The fields of a (frozen dataclass) configuration that decide results, as JSON.

    Args:
        config: the configuration.
        run_only: top-level fields left out: those that say only how it runs (``out``,
            ``workers``) and those the caller enters again in a form of its own.
        by_name: top-level list fields whose items are keyed by their ``name`` (so that a rerun
            may add items: name such a field in :attr:`GridDefinition.growable`).
    """
    data: dict[str, Any] = to_jsonable(config)
    for key in run_only:
        data.pop(key)
    for key in by_name:
        data[key] = {item["name"]: item for item in data[key]}
    return data


def _holder(kind: str) -> str:
    return f"{kind}, pid {os.getpid()} on {socket.gethostname()}"


@contextmanager
def folder_lock(out: Path, kind: str = "grid") -> Iterator[str | None]:
    """Hold the exclusive lock of the results folder ``out`` (created if needed).

    Yields:
        The holder named in a stale lock that was taken over (a run that died holding it), or
        None.

    Raises:
        ConfigError: another live process holds the lock (naming the folder and the holder).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / LOCK_FILE, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            raise ConfigError(str(out), f"another {kind} is writing into this folder "
                                        f"({fh.read().strip() or 'holder unknown'}); wait for it "
                                        "or pass another --out") from None
        fh.seek(0)
        stale = fh.read().strip() or None  # a holder that released would have cleared it
        fh.seek(0)
        fh.truncate()
        fh.write(_holder(kind))
        fh.flush()
        try:
            yield stale
        finally:
            fh.seek(0)
            fh.truncate()
            fh.flush()
            fcntl.flock(fh, fcntl.LOCK_UN)


# Settings that change what a run shows while it works, never what it writes: a folder made
# with progress bars may be resumed without them (and the reverse).
DISPLAY_KEYS = frozenset({"progress"})


def differences(stored: Any, now: Any, growable: tuple[str, ...] = (), where: str = ""
                ) -> list[str]:
    """The dotted paths where two JSON values differ, each as "path (stored there, now)";
    under a path in ``growable``, keys present on one side only are not differences, nor
    anywhere is a key on one side only whose value is null (an option added later, off: the
    stored results were made without it), nor a key of :data:`DISPLAY_KEYS`."""
    if isinstance(stored, dict) and isinstance(now, dict):
        keys = set(stored) & set(now) if where in growable else set(stored) | set(now)
        keys -= {k for k in set(stored) ^ set(now) if stored.get(k, now.get(k)) is None}
        keys -= DISPLAY_KEYS
        out = []
        for k in sorted(keys):
            out += differences(stored.get(k), now.get(k), growable,
                               f"{where}.{k}" if where else k)
        return out
    return [] if stored == now else [f"{where} ({stored!r} there, {now!r} now)"]


def check_protocol(grid: GridDefinition[Any]) -> None:
    """Refuse a folder whose stored protocol differs from ``grid``'s, then store it.

    Raises:
        ConfigError: naming the folder and the differing fields.
    """
    stored = grid.stored_protocol()
    if stored is not None:
        diff = differences(stored, grid.protocol(), grid.growable)
        if diff:
            listed = "; ".join(diff[:MAX_LISTED]) + (" ..." if len(diff) > MAX_LISTED else "")
            raise ConfigError(str(grid.out), f"holds results of another {grid.kind} "
                                             f"configuration, which differs in {listed}. "
                                             f"{grid.refusal_hint()}")
    claim_folder(grid.out, grid.kind)
    grid.write_protocol()


@dataclass(frozen=True)
class _Call:
    """A job function and its task, sent to a worker."""

    fn: Callable[[Any], Any]
    job: str
    task: Any


@dataclass(frozen=True)
class _Raised:
    """What a worker sends back when the job function raised."""

    error: JobError
    wall_time_s: float
    host: str
    pid: int


def _run_guarded(call: _Call) -> Any:
    """Run the job function in the worker; an exception becomes a :class:`_Raised`."""
    t0 = time.perf_counter()
    try:
        return call.fn(call.task)
    except Exception as err:  # noqa: BLE001 - recorded, the other jobs go on
        return _Raised(JobError.of(err), time.perf_counter() - t0, socket.gethostname(),
                       os.getpid())


def _failure(job: str, result: _Raised | BaseException, retries: int | None) -> JobFailure:
    if isinstance(result, _Raised):
        return JobFailure(job, result.error, result.wall_time_s, result.host, result.pid,
                          MachineInfo.here())
    note = DEAD_WORKER.format(retries="" if retries is None else
                              f" (Ray reruns such a job up to {retries} times)")
    return JobFailure(job, JobError.of(result, note), float("nan"), socket.gethostname(),
                      os.getpid(), MachineInfo.here())


@dataclass
class _Progress(Generic[T]):
    """Jobs finished and failed so far, for the progress lines."""

    kind: str
    total: int
    say: Callable[[str], None]
    t0: float
    finished: list[Job[T]]
    failed: list[Job[T]]

    def done(self, job: Job[T], ok: bool, line: str) -> None:
        (self.finished if ok else self.failed).append(job)
        self.say(f"[{self.kind} {len(self.finished) + len(self.failed)}/{self.total}, "
                 f"{len(self.failed)} failed, {time.perf_counter() - self.t0:.0f} s] {line}")


def _run_stage(grid: GridDefinition[T], pending: list[Job[T]], progress: _Progress[T]) -> None:
    """Run ``pending`` on the grid's backend; record each job as it ends."""
    by_id = {j.id: j for j in pending}
    calls = [_Call(grid.function(), j.id, j.task) for j in pending]
    with grid.backend(len(pending)) as backend:
        retries = getattr(backend, "max_retries", None)
        for call, result in backend.imap_unordered(_run_guarded, calls):
            job = by_id[call.job]
            if isinstance(result, _Raised | BaseException):
                failure = _failure(job.id, result, retries)
                grid.record_failure(job, failure)
                ok, line = False, f"FAILED {job.id}: {failure.error.type}: {failure.error.message}"
            else:
                ok, line = grid.store(job, result), grid.describe(job, result)
            if ok:
                grid.clear_failure(job)
            progress.done(job, ok, line)


def run_grid(grid: GridDefinition[T], say: Callable[[str], None] = print) -> GridSummary[T]:
    """Run (or resume) every job of ``grid`` not finished in its folder.

    Returns:
        Which jobs were skipped, finished and failed. Failed jobs do not raise: each is
        recorded with its error (rerun to retry them).

    Raises:
        ConfigError: the folder is in use or holds results of another protocol.
    """
    t0 = time.perf_counter()
    out = Path(grid.out)
    with folder_lock(out, grid.kind) as stale:
        if stale is not None:
            say(f"{grid.kind}: took over the lock of a run that died ({stale})")
        check_protocol(grid)
        grid.prepare(say)
        stages = [list(s) for s in grid.stages()]
        ids = [j.id for s in stages for j in s]
        if len(set(ids)) != len(ids):  # a definition's bug: two jobs would share a folder
            raise ConfigError(f"{grid.kind} jobs", f"ids repeat: {sorted(ids)}")
        todo = [[j for j in s if not grid.is_finished(j)] for s in stages]
        left = {j.id for t in todo for j in t}
        skipped = [j for s in stages for j in s if j.id not in left]
        progress = _Progress[T](grid.kind, len(left), say, t0, [], [])
        say(f"{grid.kind}: {len(left)} job(s) to run, {len(skipped)} finished earlier; results "
            f"in {out}")
        for pending in todo:
            if pending:
                _run_stage(grid, pending, progress)
    summary = GridSummary(out, tuple(skipped), tuple(progress.finished), tuple(progress.failed),
                          time.perf_counter() - t0)
    say(f"{grid.kind} done in {summary.wall_time_s:.0f} s: {len(summary.finished)} finished, "
        f"{len(summary.failed)} failed, {len(skipped)} skipped")
    return summary
