"""A study condition: its tube images and its dotted overrides of the study's method and run,
resolved by the loader presets use; the layout before overrides converted on read, so that the
committed studies and an older run folder read as the same protocol."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest
import yaml

from tubeaug.configs import PRESET_DIR, apply_overrides, load_config, nest_dotted
from tubeaug.errors import ConfigError
from tubeaug.experiments.rounds import RunConfig
from tubeaug.experiments.study import (
    STUDY_FILE,
    Condition,
    StudyConfig,
    StudyGrid,
    condition_from_old_fields,
)
from tubeaug.experiments.tube_images import TubeImages
from tubeaug.io import from_dict, read_json
from tubeaug.learning.training.jitter import PhotometricJitter
from tubeaug.runner.grid import check_protocol
from tubeaug.vision.camera.photometric import Photometric

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"


def _study(*conditions: Condition) -> StudyConfig:
    return StudyConfig(method="vsa-2+bc", conditions=conditions)


def test_overrides_lay_dotted_paths_over_the_study_and_keep_the_rest() -> None:
    cfg = _study(Condition("c", "f", overrides={
        "method": "vsa-3+bc", "run.train.epochs": 7, "run.train.photometric": {"p": 0.5},
        "run.policy": {"conv_channels": [4, 8, 8, 4]}, "run.policy.input_blur_px": 2}))
    s = cfg.settings(cfg.conditions[0])
    assert s.method == "vsa-3+bc" and s.run.train.epochs == 7
    assert s.run.train.photometric == PhotometricJitter(p=0.5)
    assert s.run.policy.conv_channels == (4, 8, 8, 4) and s.run.policy.input_blur_px == 2.0
    # the rest is the study's
    assert s.run.train.batch_size == cfg.run.train.batch_size
    assert s.run.policy.conv_kernels == cfg.run.policy.conv_kernels
    assert dataclasses.replace(s.run, train=cfg.run.train, policy=cfg.run.policy) == cfg.run
    assert nest_dotted({"a": {"x": 1}, "a.b": 2}) == {"a": {"x": 1, "b": 2}}


@pytest.mark.parametrize(("path", "message"), [
    ("run.train.epochz", r"condition c\.overrides\.run\.train\.epochz: unknown field 'epochz'; "
                         r"valid fields of run\.train: .*epochs"),
    ("runs", r"condition c\.overrides\.runs: a condition overrides the study's method and run"),
    ("run.rounds.x", r"condition c\.overrides\.run\.rounds\.x: run\.rounds is a value"),
])
def test_an_override_that_names_no_field_is_refused_naming_condition_and_path(
        path: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        _study(Condition("c", "f", overrides={path: 1}))


def test_an_override_of_the_wrong_kind_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"condition c\.overrides\.run\.train\.epochs:"):
        _study(Condition("c", "f", overrides={"run.train.epochs": 0}))
    with pytest.raises(ConfigError, match="valid fields"):
        apply_overrides(RunConfig(), {"nope": 1}, "x")


OLD = {"name": "holes", "family": "holes", "level": 0.3, "series": "remedy",
       "augment": "degraded", "degrade": {"holes": 0.3}, "augment_views": "mesh",
       "deploy_in_reconstruction": False, "fill_unseen": True, "input_blur_px": 1.5,
       "photometric": {"p": 0.8}, "deploy_camera": None, "trained_as": None, "policy": None,
       "method": "vsa-3+bc", "epochs": 4, "lr_schedule": None, "tube_scale": 1.5}


def test_the_old_layout_converts_to_tube_images_and_overrides() -> None:
    new = condition_from_old_fields(OLD)
    assert new == {"name": "holes", "family": "holes", "level": 0.3, "series": "remedy",
                   "tube_images": {"kind": "degraded", "degrade": {"holes": 0.3}},
                   "deploy_in_reconstruction": False, "deploy_camera": None,
                   "trained_as": None,
                   "overrides": {"run.fill_unseen": True, "run.train.photometric": {"p": 0.8},
                                 "run.policy.input_blur_px": 1.5, "method": "vsa-3+bc",
                                 "run.train.epochs": 4, "run.tube_scale": 1.5}}
    # unset remedies give no override; one equal to the study's run neither
    plain = condition_from_old_fields({"name": "p", "family": "f", "fill_unseen": True,
                                       "augment": "reconstruction", "augment_views": "frames"},
                                      run={"fill_unseen": True})
    assert plain == {"name": "p", "family": "f",
                     "tube_images": {"kind": "reconstruction", "views": "frames"}}
    # today's layout passes through; a record's condition converts on read as well
    assert condition_from_old_fields(new) == new
    assert from_dict(Condition, OLD) == from_dict(Condition, new)


def _old_preset(text: str) -> StudyConfig:
    return from_dict(StudyConfig, yaml.safe_load(text))


def test_a_study_preset_in_the_old_layout_resolves_as_the_new_one() -> None:
    new = load_config(StudyConfig, "study", "reconstruction_quick")
    old = _old_preset("""
preset: reconstruction_quick
out: runs/study-reconstruction-quick
seeds: [0]
run: {rounds: 1, demos_per_round: 1, eval_episodes: 20, train: {epochs: 10, batch_size: 32}}
conditions:
  - {name: true room + jitter, family: reference, series: remedy, photometric: {p: 0.8}}
  - {name: reconstruction + input blur 1.5 px, family: reconstruction, level: 0,
     series: remedy, augment: reconstruction, input_blur_px: 1.5}
  - {name: holes 30% + fill, family: "holes [area fraction]", level: 0.3, series: remedy,
     augment: degraded, degrade: {holes: 0.3, max_edge_m: 0.5}, fill_unseen: true}
""")
    for c in old.conditions:
        assert c == new.condition(c.name)
        assert old.settings(c) == new.settings(new.condition(c.name))
    assert new.condition("holes 30% + fill").tube_images.kind == "degraded"


def test_the_study_presets_are_written_in_todays_layout() -> None:
    for path in PRESET_DIR.glob("study_*.yaml"):
        for c in yaml.safe_load(path.read_text())["conditions"]:
            assert not set(c) & {"augment", "degrade", "fill_unseen", "policy", "epochs",
                                 "method", "photometric", "input_blur_px", "tube_scale",
                                 "lr_schedule", "augment_views"}, (path.name, c["name"])


def test_the_committed_study_folder_resumes_with_the_rewritten_preset(tmp_path: Path) -> None:
    """docs/results/reconstruction/study.json holds its 21 conditions in the old layout; the
    preset that made it, rewritten with tube images and overrides, is the same protocol."""
    shutil.copy(RESULTS / "reconstruction" / STUDY_FILE, tmp_path / STUDY_FILE)
    stamp = (tmp_path / STUDY_FILE).read_bytes()
    cfg = dataclasses.replace(load_config(StudyConfig, "study", "reconstruction"), out=tmp_path)
    check_protocol(StudyGrid(cfg))  # not refused
    assert (tmp_path / STUDY_FILE).read_bytes() == stamp  # nothing to add
    stored = read_json(tmp_path / STUDY_FILE, StudyConfig)
    for c in stored.conditions:
        assert stored.settings(c) == cfg.settings(cfg.condition(c.name)), c.name
        assert c.tube_images == cfg.condition(c.name).tube_images
    # one remedy changed: refused, naming the condition's resolved setting
    chosen = cfg.conditions[0]
    other = dataclasses.replace(chosen, overrides={**chosen.overrides, "run.tube_scale": 2.0})
    changed = dataclasses.replace(cfg, conditions=(other, *cfg.conditions[1:]))
    with pytest.raises(ConfigError, match=r"settings\.run\.tube_scale \(1\.5 there, 2\.0 now\)"):
        check_protocol(StudyGrid(changed))


def test_an_evaluation_only_condition_evaluates_with_its_sources_settings() -> None:
    cfg = _study(Condition("a", "f", tube_images=TubeImages(kind="reconstruction"),
                           overrides={"run.train.epochs": 3}),
                 Condition("b", "g", deploy_camera=Photometric(gain=0.5), trained_as="a"))
    assert cfg.settings(cfg.condition("b")).run.train.epochs == 3
