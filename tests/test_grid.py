"""The job grid under sweeps and studies, on a tiny fake job definition (jobs that add numbers):
finished jobs skipped on resume, failures recorded while the other jobs finish, a changed
protocol refused, a locked folder refused and a dead holder's lock taken over; and the study's
protocol check (another config in the same folder is refused, more seeds and conditions are
not)."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tubeaug.errors import ConfigError
from tubeaug.experiments.rounds import RunConfig
from tubeaug.experiments.study import STUDY_FILE, Condition, StudyConfig, StudyGrid
from tubeaug.io import read_json, write_json
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.runner.backends import LocalBackend
from tubeaug.runner.grid import (
    FAILURE_FILE,
    LOCK_FILE,
    GridDefinition,
    Job,
    JobFailure,
    check_protocol,
    differences,
    folder_lock,
    run_grid,
)
from tubeaug.vision.camera.photometric import Photometric

PROTOCOL_FILE = "fake.json"


@dataclass(frozen=True)
class FakeTask:
    """Add ``offset`` to ``value``; ``fail``: raise instead; ``die``: kill the worker."""

    value: int
    offset: int
    fail: bool = False
    die: bool = False


@dataclass(frozen=True)
class FakeRecord:
    value: int
    pid: int


def fake_job(task: FakeTask) -> FakeRecord:
    """The fake job function (top level: the spawned workers import it)."""
    if task.die:
        os._exit(3)
    if task.fail:
        raise ValueError(f"job {task.value} was told to fail")
    return FakeRecord(task.value + task.offset, os.getpid())


class FakeGrid(GridDefinition[FakeTask]):
    kind = "fake"

    def __init__(self, out: Path, offset: int = 10, n: int = 3, fail: tuple[int, ...] = (),
                 die: tuple[int, ...] = (), workers: int = 1) -> None:
        self.out, self.offset, self.n, self.workers = out, offset, n, workers
        self.fail, self.die = fail, die

    def protocol(self) -> dict[str, Any]:
        return {"offset": self.offset}

    def stored_protocol(self) -> dict[str, Any] | None:
        path = self.out / PROTOCOL_FILE
        return json.loads(path.read_text()) if path.exists() else None

    def write_protocol(self) -> None:
        write_json(self.out / PROTOCOL_FILE, self.protocol())

    def stages(self) -> Sequence[Sequence[Job[FakeTask]]]:
        return [[Job(f"job_{i}", FakeTask(i, self.offset, i in self.fail, i in self.die))
                 for i in range(self.n)]]

    def function(self) -> Callable[[FakeTask], FakeRecord]:
        return fake_job

    def path(self, i: int) -> Path:
        return self.out / f"job_{i}" / "record.json"

    def is_finished(self, job: Job[FakeTask]) -> bool:
        return self.path(job.task.value).is_file()

    def store(self, job: Job[FakeTask], result: FakeRecord) -> bool:
        write_json(self.path(job.task.value), result)
        return True

    def describe(self, job: Job[FakeTask], result: FakeRecord) -> str:
        return f"{job.id}: {result.value}"

    def backend(self, n_tasks: int) -> LocalBackend:
        return LocalBackend(min(self.workers, n_tasks))


def folder(path: Path) -> str:
    """``path`` as a pattern (refusals name the folder)."""
    return re.escape(str(path))


def ids(jobs: tuple[Job[FakeTask], ...]) -> set[str]:
    return {j.id for j in jobs}


def test_resume_skips_finished_jobs_and_runs_the_others(tmp_path: Path) -> None:
    lines: list[str] = []
    first = run_grid(FakeGrid(tmp_path, workers=2), lines.append)
    assert ids(first.finished) == {"job_0", "job_1", "job_2"} and not first.skipped
    assert [read_json(FakeGrid(tmp_path).path(i), FakeRecord).value for i in range(3)] == [
        10, 11, 12]
    assert sum(line.startswith("[fake ") and "/3, 0 failed, " in line for line in lines) == 3
    stamps = {i: FakeGrid(tmp_path).path(i).stat().st_mtime_ns for i in range(3)}
    FakeGrid(tmp_path).path(1).unlink()
    again = run_grid(FakeGrid(tmp_path, n=4), lambda _m: None)  # one job lost, one new
    assert ids(again.skipped) == {"job_0", "job_2"} and ids(again.finished) == {"job_1", "job_3"}
    for i in (0, 2):
        assert FakeGrid(tmp_path).path(i).stat().st_mtime_ns == stamps[i]
    assert not (tmp_path / LOCK_FILE).read_text()  # released: no holder named


def test_a_failing_job_is_recorded_with_its_error_and_the_others_finish(tmp_path: Path) -> None:
    summary = run_grid(FakeGrid(tmp_path, n=4, fail=(1,), workers=2), lambda _m: None)
    assert ids(summary.failed) == {"job_1"}
    assert ids(summary.finished) == {"job_0", "job_2", "job_3"}
    failure = read_json(tmp_path / "job_1" / FAILURE_FILE, JobFailure)
    assert failure.job == "job_1" and failure.error.type == "ValueError"
    assert failure.error.message == "job 1 was told to fail"
    assert "Traceback" in failure.error.traceback and "fake_job" in failure.error.traceback
    assert failure.pid != os.getpid()  # recorded from the worker that ran it
    assert not (tmp_path / "job_1" / "record.json").exists()
    # a rerun retries it (and only it); its failure record goes once it has finished
    again = run_grid(FakeGrid(tmp_path, n=4), lambda _m: None)
    assert ids(again.finished) == {"job_1"} and len(again.skipped) == 3
    assert not (tmp_path / "job_1" / FAILURE_FILE).exists()


def test_a_worker_that_dies_is_recorded_as_such(tmp_path: Path) -> None:
    summary = run_grid(FakeGrid(tmp_path, n=1, die=(0,)), lambda _m: None)
    assert ids(summary.failed) == {"job_0"}
    failure = read_json(tmp_path / "job_0" / FAILURE_FILE, JobFailure)
    assert "worker process died" in failure.error.message and failure.pid == os.getpid()


def test_a_changed_protocol_is_refused_naming_the_folder_and_the_field(tmp_path: Path) -> None:
    run_grid(FakeGrid(tmp_path, n=1), lambda _m: None)
    with pytest.raises(ConfigError, match=rf"{folder(tmp_path)}.*another fake configuration.*"
                                          r"offset \(10 there, 11 now\)"):
        run_grid(FakeGrid(tmp_path, n=2, offset=11), lambda _m: None)
    assert not (tmp_path / "job_1").exists()  # refused before any job ran
    # how it runs is not part of the protocol
    assert len(run_grid(FakeGrid(tmp_path, n=2, workers=2), lambda _m: None).finished) == 1


def test_differences_name_each_path_and_growable_mappings_may_gain_keys() -> None:
    a = {"run": {"epochs": 2, "lr": 1e-3}, "conditions": {"x": {"blur": 0}}}
    b = {"run": {"epochs": 3, "lr": 1e-3}, "conditions": {"x": {"blur": 0}, "y": {"blur": 1}}}
    assert differences(a, b) == ["conditions.y (None there, {'blur': 1} now)",
                                 "run.epochs (2 there, 3 now)"]
    assert differences(a, b, ("conditions",)) == ["run.epochs (2 there, 3 now)"]


def test_an_option_added_later_and_off_is_not_a_difference() -> None:
    stored = {"run": {"photometric": {"p": 0.8}}}
    assert differences(stored, {"run": {"photometric": {"p": 0.8, "regions": None}}}) == []
    on = {"run": {"photometric": {"p": 0.8, "regions": {"cells": 3}}}}
    assert differences(stored, on) == [
        "run.photometric.regions (None there, {'cells': 3} now)"]


def test_progress_display_is_not_a_difference_but_what_it_trains_is() -> None:
    stored = {"run": {"train": {"epochs": 16, "progress": True}}}
    assert differences(stored, {"run": {"train": {"epochs": 16, "progress": False}}}) == []
    assert differences(stored, {"run": {"train": {"epochs": 48, "progress": False}}}) == [
        "run.train.epochs (16 there, 48 now)"]


HOLDER = """\
import sys, time
from pathlib import Path
from tubeaug.runner.grid import folder_lock
with folder_lock(Path(sys.argv[1]), "fake"):
    print("locked", flush=True)
    time.sleep(600)
"""


def test_a_locked_folder_is_refused_and_a_dead_holders_lock_taken_over(tmp_path: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(tmp_path)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "locked"
        with pytest.raises(ConfigError, match=rf"{folder(tmp_path)}.*another fake is writing into "
                                              rf"this folder \(fake, pid {proc.pid} on "):
            run_grid(FakeGrid(tmp_path, n=1), lambda _m: None)
        assert not (tmp_path / "job_0").exists()
        with pytest.raises(ConfigError, match="another grid is writing"), folder_lock(tmp_path):
            pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    lines: list[str] = []
    assert len(run_grid(FakeGrid(tmp_path, n=1), lines.append).finished) == 1
    assert f"took over the lock of a run that died (fake, pid {proc.pid} on " in lines[0]
    with folder_lock(tmp_path) as stale:  # released normally: nothing stale
        assert stale is None


def _study(out: Path, **changes: Any) -> StudyConfig:
    cfg = StudyConfig(out=out, method="vsa-2+bc", seeds=(0,), workers=1,
                      run=RunConfig(eval_episodes=2, train=TrainConfig(epochs=1)),
                      conditions=(Condition("true room", "reference"),
                                  Condition("blur", "camera blur", 1.0,
                                            overrides={"run.policy.input_blur_px": 1.0})))
    return dataclasses.replace(cfg, **changes)


def test_a_study_rerun_with_another_config_in_the_same_folder_is_refused(tmp_path: Path) -> None:
    cfg = _study(tmp_path)
    check_protocol(StudyGrid(cfg))
    stamp = (tmp_path / STUDY_FILE).read_bytes()
    epochs = dataclasses.replace(cfg, run=RunConfig(eval_episodes=2, train=TrainConfig(epochs=3)))
    with pytest.raises(ConfigError, match=rf"{folder(tmp_path)}.*another study configuration.*"
                                          r"run\.train\.epochs \(1 there, 3 now\)"):
        check_protocol(StudyGrid(epochs))
    changed = dataclasses.replace(cfg, conditions=(
        Condition("true room", "reference"), Condition("blur", "camera blur", 1.0, overrides={
            "run.policy.input_blur_px": 2.0})))
    with pytest.raises(ConfigError, match=r"conditions\.blur\.settings\.run\.policy\."
                                          r"input_blur_px \(1\.0 there, 2\.0 now\)"):
        check_protocol(StudyGrid(changed))
    assert (tmp_path / STUDY_FILE).read_bytes() == stamp  # refusals write nothing
    with pytest.raises(ConfigError, match="another study is writing"), \
            folder_lock(tmp_path, "study"):
        run_grid(StudyGrid(cfg), lambda _m: None)
    # more seeds and conditions, other workers: the same study, continued; study.json the union
    more = dataclasses.replace(cfg, seeds=(1,), workers=2, out=tmp_path, conditions=(
        Condition("true room", "reference"),
        Condition("dark", "camera gain", 0.5, deploy_camera=Photometric(gain=0.5),
                  trained_as="true room")))
    check_protocol(StudyGrid(more))
    stored = read_json(tmp_path / STUDY_FILE, StudyConfig)
    assert stored.seeds == (0, 1) and stored.workers == 1
    assert [c.name for c in stored.conditions] == ["true room", "blur", "dark"]
