"""Methods as objects: every registered name round-trips, registration refuses duplicates and
overlaps, and a robustifier registered from one file (``toy_method``) runs a round whose
collection domain, dataset and record show its hooks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import short_task
from toy_method import WindReplay

from tubeaug.errors import ConfigError
from tubeaug.eval.evaluate import ExpertBaseline
from tubeaug.experiments.rounds import DATA_FILE, RunConfig, collection_seeds, round_dir, run_method
from tubeaug.learning.data.store import dataset_info, read_demonstrations, read_samples
from tubeaug.learning.imitation.collect import collect
from tubeaug.learning.imitation.imitators import BehaviourCloning, DAgger
from tubeaug.learning.imitation.methods import (
    Method,
    compose_name,
    register_robustifier,
    registered_imitators,
    registered_robustifiers,
)
from tubeaug.learning.imitation.robustifiers import (
    DomainRandomisation,
    NoRobustifier,
    Robustifier,
    StateInput,
    TubeAugmentation,
    VisualTubeAugmentation,
)
from tubeaug.learning.networks.policy import StatePolicy, load_policy
from tubeaug.learning.training.trainer import TrainConfig
from tubeaug.sim.disturbances import Domain


def test_every_registered_name_round_trips() -> None:
    robustifiers = registered_robustifiers()
    assert robustifiers[:5] == (NoRobustifier, DomainRandomisation, StateInput, TubeAugmentation,
                                VisualTubeAugmentation)
    assert WindReplay in robustifiers
    assert registered_imitators() == (BehaviourCloning, DAgger)
    for rob in robustifiers:
        for imi in registered_imitators():
            name = compose_name(rob.example, imi.example)
            method = Method.parse(name)
            assert method.name == name
            assert type(method.robustifier) is rob and type(method.imitator) is imi
            assert Method.parse(name.upper()) == method
    assert Method.parse("vsa-200+bc") == Method(BehaviourCloning(), VisualTubeAugmentation(200))
    assert Method.parse("sa-7+dagger").samples_per_step == 7


def test_hooks_of_the_built_in_parts() -> None:
    vsa, sa, dr = (Method.parse(n) for n in ("vsa-100+dagger", "sa-50+bc", "dr+bc"))
    assert (vsa.uses_images, vsa.augments, vsa.incremental, vsa.showcase_rank) == (
        True, True, True, 0)
    assert (sa.uses_images, sa.augments, sa.incremental, sa.showcase_rank) == (
        False, True, True, 1)
    assert dr.collection_domain == Domain.DR and not dr.easy and not dr.augments
    assert Method.parse("state+bc").easy and not Method.parse("state+bc").uses_images
    assert [vsa.learner_flies(m) for m in range(3)] == [False, True, True]
    assert not any(sa.learner_flies(m) for m in range(3))


def test_a_duplicate_or_overlapping_registration_is_refused() -> None:
    before = registered_robustifiers()
    with pytest.raises(ConfigError, match="kind 'toy' is registered already, by WindReplay"):
        register_robustifier("toy", WindReplay)

    class Overlap(Robustifier):
        kind = "overlap"
        example = "overlap"

    with pytest.raises(ConfigError, match="overlaps VisualTubeAugmentation"):
        register_robustifier(r"overlap|vsa-\d+", Overlap)

    class BadExample(Robustifier):
        kind = "bad"
        example = "bad-1"

    with pytest.raises(ConfigError, match="example 'bad-1' must match"):
        register_robustifier("bad", BadExample)
    assert registered_robustifiers() == before


def test_unknown_names_list_the_registered_forms() -> None:
    for bad in ("vsa+bc", "vsa-0+bc", "toy+gail", "+bc", "toy+vsa-1+bc", "none+bc"):
        with pytest.raises(ConfigError, match="method"):
            Method.parse(bad)
    with pytest.raises(ConfigError, match=r"use one of bc, dagger, .*, toy\+bc$"):
        Method.parse("gail")


def test_a_toy_method_registered_from_one_file_runs_a_round(tmp_path: Path) -> None:
    task = short_task(2.0)
    method = Method.parse("toy+bc")
    assert method == Method(BehaviourCloning(), WindReplay())
    cfg = RunConfig(rounds=1, eval_episodes=1,
                    train=TrainConfig(epochs=1, progress=False, val_fraction=0.0))
    (record,) = run_method(method, 3, task, cfg, tmp_path, ExpertBaseline(task, 1), None,
                           log=lambda _m: None)
    data = round_dir(tmp_path, 0) / DATA_FILE
    (demo,) = read_demonstrations(data)
    (block,) = read_samples(data)
    # collected where the hook says: identical to a collection under wind on the same seed
    assert demo.domain == "noise+wind"
    (expected,), _ = collect(task, Domain.NOISE_WIND, collection_seeds(3, 0, 1))
    np.testing.assert_array_equal(demo.x, expected.x)
    # the hook's samples: every step once more, labelled by the expert's command
    np.testing.assert_array_equal(block.source_step, np.arange(len(demo)))
    np.testing.assert_array_equal(block.u, demo.u.astype(np.float32))
    np.testing.assert_array_equal(block.x_target, demo.x_hat.astype(np.float32))
    assert (record.method, record.samples, record.new_rows, record.train_rows) == (
        "toy+bc", len(demo), 2 * len(demo), 2 * len(demo))
    assert dataset_info(data).config["method"] == "toy+bc"
    # the hook's policy input: the state estimate, not images
    assert isinstance(load_policy(round_dir(tmp_path, 0) / "train" / "policy.pt"), StatePolicy)
