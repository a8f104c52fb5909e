"""TensorBoard event files of training and of the rounds, read back by TensorBoard's own reader."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import short_task
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from tubeaug.eval.evaluate import ExpertBaseline
from tubeaug.experiments.rounds import RunConfig, run_method
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.imitation.methods import Method
from tubeaug.learning.networks.policy import PolicyConfig, StatePolicy
from tubeaug.learning.training.trainer import TrainConfig, train


def _scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(folder))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}


def test_training_writes_every_epochs_curves(tmp_path: Path) -> None:
    data = write_dataset(tmp_path / "d.h5", samples=[regression_samples(256, 0, images=False)])
    cfg = TrainConfig(epochs=3, progress=False, batch_size=64)
    result = train(StatePolicy(PolicyConfig()), data, cfg, tmp_path / "run")
    curves = _scalars(tmp_path / "run" / "tensorboard")
    for tag in ("train/loss", "train/u_loss", "train/aux_loss", "val/loss", "val/u_loss",
                "val/aux_loss", "train/lr", "train/samples_per_s"):
        assert [s for s, _ in curves[tag]] == [1, 2, 3], tag
    assert curves["train/loss"][-1][1] == pytest.approx(result.history[-1].train_loss, rel=1e-6)
    # switched off: no event files
    train(StatePolicy(PolicyConfig()), data, TrainConfig(epochs=1, progress=False,
                                                         tensorboard=False), tmp_path / "off")
    assert not (tmp_path / "off" / "tensorboard").exists()


def test_rounds_write_their_success_at_the_demonstrations_so_far(tmp_path: Path) -> None:
    task = short_task(2.0)
    cfg = RunConfig(rounds=2, eval_episodes=2, train=TrainConfig(epochs=1, progress=False))
    records = run_method(Method.parse("sa-2+bc"), 0, task, cfg, tmp_path,
                         ExpertBaseline(task, 2), None, log=lambda _m: None)
    curves = _scalars(tmp_path / "tensorboard")
    assert [s for s, _ in curves["noise+wind/success_rate"]] == [1, 2]
    last = records[-1].evaluation
    assert last is not None
    assert curves["noise/success_rate"][-1][1] == pytest.approx(
        last.domains[next(iter(last.domains))].policy.success_rate)
