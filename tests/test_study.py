"""The reconstruction study's machinery on a tiny study: trained and evaluation-only conditions,
degraded augmentation worlds, a failing job recorded while the others finish, resumable
records, the table from the records."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import torch
from helpers import record_flights, seeds_flown, short

from tubeaug.cli import main
from tubeaug.errors import ConfigError
from tubeaug.eval.evaluate import eval_seeds
from tubeaug.experiments.rounds import ROUND_FILE, RunConfig, round_dir
from tubeaug.experiments.study import (
    Condition,
    StudyConfig,
    StudyGrid,
    StudyRecord,
    StudyTask,
    run_study,
    run_study_task,
)
from tubeaug.experiments.study_report import archive_study, make_study_report
from tubeaug.experiments.tube_images import TubeImages
from tubeaug.io import read_json, write_json
from tubeaug.learning.data.store import dataset_info
from tubeaug.learning.networks.policy import load_policy
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.runner.grid import FAILURE_FILE, JobFailure, read_records
from tubeaug.sim.disturbances import Domain
from tubeaug.vision.camera.photometric import Photometric
from tubeaug.vision.worlds.world import Degradation


def test_a_tiny_study_trains_re_evaluates_resumes_and_reports(tmp_path: Path) -> None:
    cfg = StudyConfig(
        out=tmp_path / "study", method="vsa-2+bc", seeds=(0,), task=short(2.0), workers=1,
        run=RunConfig(eval_episodes=2, train=TrainConfig(epochs=1, progress=False)),
        conditions=(
            Condition("true room", "reference"),
            Condition("holes 30%", "holes", 0.3,
                      tube_images=TubeImages(kind="degraded",
                                             degrade=Degradation(holes=0.3, max_edge_m=1.0)),
                      overrides={"run.policy.input_blur_px": 1.5,
                                 "run.train.photometric": {"p": 1.0},
                                 "run.train.lr_schedule": "cosine", "method": "vsa-3+bc",
                                 "run.tube_scale": 1.5}),
            Condition("dark camera", "camera gain", 0.5, deploy_camera=Photometric(gain=0.5),
                      trained_as="true room"),
        ))
    # a corrupt round file of one condition (e.g. a disk error): resuming that job raises
    holes = tmp_path / "study" / "holes-30" / "seed_0"
    bad = round_dir(holes, 0) / ROUND_FILE
    bad.parent.mkdir(parents=True)
    bad.write_text("{not json")
    first = {r.condition.name: r for r in run_study(cfg, say=lambda _m: None)}
    assert set(first) == {"true room", "dark camera"}  # the others finished
    failure = read_json(holes / FAILURE_FILE, JobFailure)
    assert failure.job == "holes-30/seed_0" and failure.error.type == "ConfigError"
    assert "is not readable JSON" in failure.error.message
    assert "run_method" in failure.error.traceback
    assert "**FAILED** `holes-30/seed_0`: ConfigError" in make_study_report(
        tmp_path / "study").read_text()
    # fixed and rerun: the failed job is retried, the finished ones are read, not redone
    bad.unlink()
    stamp = (tmp_path / "study" / "true-room" / "seed_0" / "record.json").stat().st_mtime_ns
    records = {r.condition.name: r for r in run_study(cfg, say=lambda _m: None)}
    assert (tmp_path / "study" / "true-room" / "seed_0" / "record.json").stat(
        ).st_mtime_ns == stamp
    assert not (holes / FAILURE_FILE).exists()
    assert set(records) == {"true room", "holes 30%", "dark camera"}
    assert records["holes 30%"].augment_world == "true room, holes 30%"
    assert records["dark camera"].training is None  # it evaluated the true room's policy
    assert records["true room"].training is not None
    # the remedies reach the trained network (its input low-pass) and the trainer (its jitter)
    blurred = load_policy(tmp_path / "study" / "holes-30" / "seed_0" / "round_00" / "train"
                          / "policy.pt")
    assert blurred.config.input_blur_px == 1.5
    plain = load_policy(tmp_path / "study" / "true-room" / "seed_0" / "round_00" / "train"
                        / "policy.pt")
    assert plain.config.input_blur_px == 0.0
    # the condition's learning-rate schedule reaches its trainer; the others keep the study's
    for slug, schedule in (("holes-30", "cosine"), ("true-room", "constant")):
        ckpt = torch.load(tmp_path / "study" / slug / "seed_0" / "round_00" / "train"
                          / "checkpoint.pt", weights_only=False)
        assert json.loads(ckpt["fingerprint"])["train"]["lr_schedule"] == schedule
    # the condition's own method (3 tube samples per step) against the study's (2)
    holes_run, plain_run = records["holes 30%"].training, records["true room"].training
    assert holes_run is not None and plain_run is not None
    assert holes_run.method == "vsa-3+bc" and plain_run.method == "vsa-2+bc"
    assert 2 * holes_run.samples == 3 * plain_run.samples > 0
    # its sampling box (1.5 x the tube) reaches its dataset; the study's stays the tube's
    scales = {slug: dataset_info(tmp_path / "study" / slug / "seed_0" / "round_00"
                                 / "data.h5").config.get("tube_scale")
              for slug in ("holes-30", "true-room")}
    assert scales == {"holes-30": 1.5, "true-room": None}
    for r in records.values():
        assert r.evaluation[Domain.NOISE].policy.episodes == 2
        assert r.evaluation.seed_block == "validation"
    report = make_study_report(tmp_path / "study")
    assert ("2 evaluation episodes per domain on the validation seed block (seeds "
            "1000000–1000001) shared with the expert") in report.read_text()
    table = (tmp_path / "study" / "table.csv").read_text().splitlines()
    assert len(table) == 4 and table[1].startswith("true room,reference")
    assert "dark camera" in report.read_text()
    assert (tmp_path / "study" / "figure.png").stat().st_size > 1000
    assert len(read_records(cfg.record_paths(), StudyRecord)) == 3
    # the archive holds the records only, and `tubeaug report` regenerates the same table
    archive_study(tmp_path / "study", tmp_path / "archive")
    kept = {p.suffix for p in (tmp_path / "archive").rglob("*") if p.is_file()}
    assert kept <= {".json", ".md", ".csv", ".png", ".svg"}, kept
    (tmp_path / "archive" / "table.csv").unlink()
    assert main(["report", str(tmp_path / "archive")]) == 0
    assert ((tmp_path / "archive" / "table.csv").read_text()
            == (tmp_path / "study" / "table.csv").read_text())


@pytest.mark.parametrize("remedy", [{"run.policy.input_blur_px": 1.0},
                                    {"run.train.lr_schedule": "cosine"},
                                    {"method": "vsa-3+bc"}, {"run.tube_scale": 1.5}],
                         ids=lambda r: next(iter(r)))
def test_an_evaluation_only_condition_cannot_carry_remedies(remedy: dict[str, Any]) -> None:
    with pytest.raises(ConfigError, match="evaluation-only condition trains nothing"):
        Condition("dark", "camera gain", 0.5, deploy_camera=Photometric(gain=0.5),
                  trained_as="true room", overrides=remedy)


def _one(condition: Condition) -> StudyConfig:
    return StudyConfig(method="vsa-2+bc", conditions=(condition,))


def test_a_condition_names_a_known_schedule() -> None:
    with pytest.raises(ConfigError, match=r"condition fast\.overrides\.run\.train\.lr_schedule: "
                                          r"must be one of"):
        _one(Condition("fast", "reference", overrides={"run.train.lr_schedule": "linear"}))


def test_a_condition_method_is_an_augmented_visuomotor_one() -> None:
    with pytest.raises(ConfigError, match=r"fast\.overrides\.method"):
        _one(Condition("fast", "reference", overrides={"method": "bc"}))


def test_a_study_on_the_test_block_flies_its_seeds_and_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = StudyConfig(
        out=tmp_path / "study", method="vsa-2+bc", seeds=(0,), task=short(2.0), workers=1,
        seed_block="test", conditions=(Condition("true room", "reference"),),
        run=RunConfig(eval_episodes=2, train=TrainConfig(epochs=1, progress=False)))
    flights = record_flights(monkeypatch)
    record = run_study_task(StudyTask(cfg, "true room", 0, None))  # in this process: spied on
    assert record.training is not None and record.training.evaluation is not None
    assert record.evaluation.seed_block == record.training.evaluation.seed_block == "test"
    test = set(eval_seeds(2, "test"))
    assert seeds_flown(flights, "PolicyAgent") == seeds_flown(flights, "RTMPCExpert") == test
    StudyGrid(cfg).write_protocol()
    write_json(cfg.record_paths()[0], record)
    assert ("2 evaluation episodes per domain on the test seed block (seeds 3000000–3000001) "
            "shared with the expert") in make_study_report(cfg.out).read_text()


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"seed_block": "tset"}, "seed_block"),
    ({"run": RunConfig(test_episodes=5)}, "run.test_episodes"),
    ({"conditions": (Condition("a", "b", overrides={"run.test_episodes": 5}),)},
     "condition a.overrides.run.test_episodes"),
])
def test_a_study_flies_one_named_seed_block(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError) as err:
        StudyConfig(**kwargs)
    assert err.value.field == field
