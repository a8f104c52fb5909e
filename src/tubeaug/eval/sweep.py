"""``tubeaug sweep``: the paper's evaluation protocol (SV-C) over methods and seeds.

A job is one (method, seed): M rounds of (collect K demonstrations, augment, train, evaluate in
both deployment domains on the evaluation seeds shared with the expert), run by
:func:`tubeaug.learning.pipeline.run_method` into ``out/<method>/seed_<s>/``, then summarised in
``out/<method>/seed_<s>/job.json`` (written atomically: temporary file, then rename). A job that
raises leaves a ``job.json`` with status "failed" and its error; the sweep goes on.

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
import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tubeaug.envs.flight import FlightConfig
from tubeaug.errors import ConfigError, require
from tubeaug.learning.methods import MethodSpec
from tubeaug.learning.pipeline import RunConfig
from tubeaug.vision.camera import CameraConfig
from tubeaug.vision.world import WorldConfig

SWEEP_FILE = "sweep.json"
JOB_FILE = "job.json"
TRAJECTORY_FILE = "trajectory_wind.npz"
BACKENDS = ("local", "ray")
# Fields that change how a sweep runs, not what it computes: they may differ on a rerun.
EXECUTION_FIELDS = ("methods", "seeds", "out", "backend", "ray_address", "workers",
                    "cpus_per_task", "gpus_per_task", "device")
EXECUTION_TRAIN_FIELDS = ("device", "threads", "num_workers", "progress")


@dataclass(frozen=True)
class Protocol:
    """Rounds of one method family (paper: VSA/SA M = 2, K = 1; the others M = 15, K = 10).

    Attributes:
        rounds: M, rounds of collection + training + evaluation.
        demos_per_round: K, demonstrations collected per round.
    """

    rounds: int = 2
    demos_per_round: int = 1

    def __post_init__(self) -> None:
        require(self.rounds >= 1, "protocol.rounds", f"must be >= 1, got {self.rounds}")
        require(self.demos_per_round >= 1, "protocol.demos_per_round",
                f"must be >= 1, got {self.demos_per_round}")


@dataclass(frozen=True)
class SweepConfig:
    """An evaluation sweep over methods and seeds.

    Attributes:
        preset: name of the preset these values came from (recorded in the results).
        methods: method names (see :mod:`tubeaug.learning.methods`), e.g. bc, vsa-100+dagger.
        seeds: method seeds; each (method, seed) is one job.
        augmented: rounds of the tube-augmented methods (VSA-S, SA-S), trained incrementally.
        baselines: rounds of all other methods, trained from scratch on all data so far.
        run: the per-job template: evaluation episodes, training and architecture (its rounds
            and demos_per_round are replaced by the family's protocol).
        flight: the environment of collection and evaluation (episode length, domains).
        world: the world the camera sees.
        camera: the onboard camera.
        out: results folder.
        backend: "local" (a process pool on this machine) or "ray" (Ray tasks).
        ray_address: an existing Ray cluster ("host:port", "ray://host:port", "auto"); None
            starts a local Ray with ``workers`` CPUs.
        workers: concurrent jobs of the local pool, or CPUs of a local Ray (None: all cores).
        cpus_per_task: CPUs each Ray task reserves.
        gpus_per_task: GPUs each Ray task reserves (fractions share a GPU).
        device: where jobs train ("cpu" or "cuda"; checked inside the job, on its machine).
    """

    preset: str = "custom"
    methods: tuple[str, ...] = ("sa-20+bc", "state+bc")
    seeds: tuple[int, ...] = (0,)
    augmented: Protocol = field(default_factory=lambda: Protocol(2, 1))
    baselines: Protocol = field(default_factory=lambda: Protocol(15, 10))
    run: RunConfig = field(default_factory=RunConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    out: Path = Path("runs/sweep")
    backend: str = "local"
    ray_address: str | None = None
    workers: int | None = None
    cpus_per_task: float = 1.0
    gpus_per_task: float = 0.0
    device: str = "cpu"

    def __post_init__(self) -> None:
        require(len(self.methods) > 0, "methods", "need at least one method")
        names = tuple(MethodSpec.parse(m).name for m in self.methods)
        require(len(set(names)) == len(names), "methods", f"listed twice: {names}")
        object.__setattr__(self, "methods", names)
        object.__setattr__(self, "seeds", tuple(int(s) for s in self.seeds))
        require(len(self.seeds) > 0, "seeds", "need at least one seed")
        require(all(s >= 0 for s in self.seeds), "seeds", "must be non-negative integers")
        require(len(set(self.seeds)) == len(self.seeds), "seeds", f"listed twice: {self.seeds}")
        require(self.backend in BACKENDS, "backend",
                f"must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        require(self.ray_address is None or self.backend == "ray", "ray_address",
                "is only used with --backend ray")
        require(self.workers is None or self.workers >= 1, "workers",
                f"must be >= 1, got {self.workers}")
        require(self.cpus_per_task > 0, "cpus_per_task", "must be positive")
        require(self.gpus_per_task >= 0, "gpus_per_task", "must be >= 0")
        require(self.gpus_per_task == 0 or self.backend == "ray", "gpus_per_task",
                "GPU reservations need --backend ray (the local pool trains on --device)")
        require(self.device in ("cpu", "cuda"), "device",
                f"must be 'cpu' or 'cuda', got {self.device!r}")

    def protocol(self, method: str) -> Protocol:
        """The rounds of ``method``'s family."""
        return self.augmented if MethodSpec.parse(method).augments else self.baselines

    def job_dir(self, method: str, seed: int) -> Path:
        return Path(self.out) / MethodSpec.parse(method).name / f"seed_{seed}"

    @property
    def n_workers(self) -> int:
        return self.workers if self.workers is not None else available_cores()


@dataclass(frozen=True)
class JobTask:
    """What a worker needs to run one job (picklable; the config travels with it)."""

    config: SweepConfig
    method: str
    seed: int


def available_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def to_json(obj: Any) -> Any:
    """JSON-compatible copy of a (nested) config dataclass."""
    return json.loads(json.dumps(dataclasses.asdict(obj), default=str))


def fingerprint(cfg: SweepConfig) -> dict[str, Any]:
    """The fields that decide a sweep's results (everything but :data:`EXECUTION_FIELDS`)."""
    data = to_json(cfg)
    for key in EXECUTION_FIELDS:
        data.pop(key)
    for key in EXECUTION_TRAIN_FIELDS:
        data["run"]["train"].pop(key, None)
    for key in ("rounds", "demos_per_round"):  # replaced by the protocols
        data["run"].pop(key)
    return data


def _differences(a: Any, b: Any, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            out += _differences(a.get(k), b.get(k), f"{where}.{k}" if where else k)
        return out
    return [] if a == b else [f"{where} ({a!r} there, {b!r} now)"]


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    tmp.replace(path)


def read_sweep(results_dir: Path) -> dict[str, Any]:
    """The ``sweep.json`` of a results folder (ConfigError if it is not one)."""
    path = Path(results_dir) / SWEEP_FILE
    if not path.is_file():
        raise ConfigError(str(results_dir), f"is not a sweep results folder (no {SWEEP_FILE})")
    return json.loads(path.read_text())


def claim_results_folder(cfg: SweepConfig) -> dict[str, Any]:
    """Create or check ``cfg.out``; write ``sweep.json`` (methods and seeds: the union of all
    runs in this folder). ConfigError if the folder holds results of another configuration."""
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    mine = fingerprint(cfg)
    methods, seeds = list(cfg.methods), list(cfg.seeds)
    if (out / SWEEP_FILE).exists():
        stored = read_sweep(out)
        diff = _differences(stored["config"], mine)
        if diff:
            raise ConfigError(str(out), "holds results of another sweep configuration, which "
                              "differs in " + "; ".join(diff[:6]) + (" ..." if len(diff) > 6
                                                                    else "")
                              + ". Pass a new folder with --out (or delete this one) to start "
                                "a new sweep; only methods, seeds and how it runs may change")
        methods = stored["methods"] + [m for m in methods if m not in stored["methods"]]
        seeds = stored["seeds"] + [s for s in seeds if s not in stored["seeds"]]
    record = {"format": "tubeaug-sweep", "version": 1, "config": mine, "methods": methods,
              "seeds": seeds,
              "protocols": {m: dataclasses.asdict(cfg.protocol(m)) for m in methods}}
    atomic_write_text(out / SWEEP_FILE, json.dumps(record, indent=2))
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


def is_timing_key(key: str) -> bool:
    """Record keys that hold wall-clock measurements (they differ between identical runs)."""
    return key.endswith("_time_s") or "ms_per_action" in key


def comparable(job: dict[str, Any]) -> dict[str, Any]:
    """A job record without timing, host and process fields: equal for equal results."""
    skip = ("host", "pid", "wall_time_s")
    out = {k: v for k, v in job.items() if k not in skip}
    out["rounds"] = [{k: v for k, v in r.items() if not is_timing_key(k)}
                     for r in job.get("rounds") or []]
    return out


def read_job(path: Path) -> dict[str, Any] | None:
    """A job's ``job.json``, or None when it is missing or unreadable."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did: jobs skipped (finished earlier), finished and failed now."""

    out: Path
    skipped: tuple[tuple[str, int], ...]
    finished: tuple[tuple[str, int], ...]
    failed: tuple[tuple[str, int], ...]
    wall_time_s: float


def _result_line(job: dict[str, Any]) -> str:
    name = f"{job['method']} seed {job['seed']}"
    if job["status"] != "finished":
        err = job.get("error") or {}
        return f"FAILED {name}: {err.get('type')}: {err.get('message')}"
    last = job["rounds"][-1]
    return (f"finished {name}: {last['demonstrations']} demonstrations, success noise "
            f"{last.get('success_rate_noise', float('nan')):.2f} wind "
            f"{last.get('success_rate_wind', float('nan')):.2f}, expert gap "
            f"{last.get('expert_gap_noise', float('nan')):.1f} % / "
            f"{last.get('expert_gap_wind', float('nan')):.1f} %, {job['wall_time_s']:.0f} s")


def run_sweep(cfg: SweepConfig, progress: bool = True) -> SweepSummary:
    """Run (or resume) every (method, seed) job of ``cfg`` on its backend.

    Returns:
        Which jobs were skipped, finished and failed. Failed jobs do not raise: each has a
        ``job.json`` with its error (rerun the command to retry them).

    Raises:
        ConfigError: the folder holds another configuration, is in use, or the Ray cluster
            does not answer.
    """
    from tqdm.auto import tqdm

    from tubeaug.eval.backends import check_ray_address, make_backend
    from tubeaug.eval.sweep_job import failed_record, run_job, write_job_files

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
                if job is not None and job.get("status") == "finished":
                    skipped.append((method, seed))
                else:
                    tasks.append(JobTask(cfg, method, seed))
        say = tqdm.write if progress else (lambda _m: None)
        say(f"sweep {cfg.preset}: {len(tasks)} job(s) to run, {len(skipped)} finished earlier; "
            f"backend {cfg.backend}, results in {out}")
        finished, failed = [], []
        if tasks:
            with make_backend(cfg, n_tasks=len(tasks)) as backend:
                bar = tqdm(total=len(tasks), desc="jobs", unit="job", disable=not progress)
                for task, result in backend.imap_unordered(run_job, tasks):
                    if isinstance(result, BaseException):  # the worker itself died
                        note = ("the worker process died (killed, out of memory or crashed) "
                                "while this job ran or waited; rerun the command to retry")
                        result = {"job": failed_record(task, result, note=note),
                                  "trajectory": None}
                    job = result["job"]
                    write_job_files(cfg.job_dir(task.method, task.seed), job,
                                    result.get("trajectory"))
                    (finished if job["status"] == "finished" else failed).append(
                        (task.method, task.seed))
                    say(_result_line(job))
                    bar.update(1)
            bar.close()
    summary = SweepSummary(out, tuple(skipped), tuple(finished), tuple(failed),
                           time.perf_counter() - t0)
    say(f"sweep done in {summary.wall_time_s:.0f} s: {len(finished)} finished, "
        f"{len(failed)} failed, {len(skipped)} skipped; `tubeaug report {out}` for the tables")
    return summary


def load_sweep_config(preset: str | None = None, config: Path | None = None,
                      **overrides: Any) -> SweepConfig:
    """The preset ``sweep_<preset>.yaml`` (default "quick"), or the YAML file ``config`` with
    the same fields, with the given non-None ``overrides`` applied (each a SweepConfig field);
    validated."""
    import yaml

    from tubeaug.configs import from_dict, load_preset

    require(preset is None or config is None, "config", "give a preset or a config file, "
                                                        "not both")
    if config is not None:
        path = Path(config)
        require(path.is_file(), "config", f"no such file: {path}")
        try:
            data = yaml.safe_load(path.read_text()) or {}
        except yaml.YAMLError as err:
            raise ConfigError("config", f"{path} is not valid YAML: {err}") from err
        base = from_dict(SweepConfig, data, "")
    else:
        base = load_preset(SweepConfig, "sweep", preset or "quick")
    given = {k: v for k, v in overrides.items() if v is not None}
    unknown = sorted(set(given) - {f.name for f in dataclasses.fields(SweepConfig)})
    require(not unknown, "options", f"not SweepConfig fields: {unknown}")
    return dataclasses.replace(base, **given)
