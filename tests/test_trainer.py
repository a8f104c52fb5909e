"""Trainer: it learns a known function, resumes bit-identically, and trains incrementally."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from tubeaug.errors import ConfigError
from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import (
    PolicyConfig,
    StatePolicy,
    VisuomotorPolicy,
    load_policy,
    policies_equal,
)
from tubeaug.learning.training.trainer import (
    EpochRecord,
    TrainConfig,
    epoch_batches,
    evaluate_loss,
    split_indices,
    train,
)

torch.set_num_threads(1)
TINY = PolicyConfig(image_size=16, conv_channels=(4, 8, 8, 4), hidden=(64, 32))
QUICK = TrainConfig(epochs=3, batch_size=32, progress=False, seed=5)


def _data(tmp_path: Path, name: str, n: int, seed: int, offset: float = 0.0) -> Path:
    return write_dataset(tmp_path / name, samples=[regression_samples(n, seed, offset=offset)])


def _new(seed: int = 0) -> VisuomotorPolicy:
    torch.manual_seed(seed)
    return VisuomotorPolicy(TINY)


def test_fits_a_known_function_far_better_than_the_mean(tmp_path: Path) -> None:
    path = _data(tmp_path, "fit.h5", 800, seed=1)
    cfg = TrainConfig(epochs=20, lr=3e-3, val_fraction=0.2, progress=False, seed=0)
    result = train(_new(), path, cfg, tmp_path / "run")
    hist = result.history
    assert len(hist) == 20 and hist[-1].train_loss < 0.2 * hist[0].train_loss
    # held-out rows, physical units: the policy against predicting the training mean
    ds = PolicyDataset(path)
    train_rows, val_rows = split_indices(ds, cfg.val_fraction, cfg.seed)
    val = ds[val_rows]
    with torch.no_grad():
        u, _ = result.policy(val["image"], val["other"], val["reference"])
    mse_policy = ((u - val["u"]) ** 2).mean(0)
    mean_u = ds[train_rows]["u"].mean(0)
    mse_mean = ((mean_u - val["u"]) ** 2).mean(0)
    assert torch.all(mse_policy < 0.25 * mse_mean), (mse_policy, mse_mean)
    # the image-dependent label component (spot column) is learned too: it needs the CNN
    assert mse_policy[0] < 0.25 * mse_mean[0]
    assert json.loads((tmp_path / "run" / "history.json").read_text())[-1]["epoch"] == 20
    assert policies_equal(load_policy(result.policy_path), result.policy)


class _Interrupt(RuntimeError):
    pass


def test_resume_after_interruption_is_bit_identical(tmp_path: Path) -> None:
    path = _data(tmp_path, "d.h5", 300, seed=2)
    full = train(_new(), path, QUICK, tmp_path / "full")

    def stop_after_2(record: EpochRecord) -> None:
        if record.epoch == 2:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        train(_new(), path, QUICK, tmp_path / "cut", callback=stop_after_2)
    with pytest.raises(ConfigError, match="resume=True"):
        train(_new(), path, QUICK, tmp_path / "cut")
    with pytest.raises(ConfigError, match="another train"):
        train(_new(), path, TrainConfig(epochs=3, lr=2e-3, progress=False, seed=5),
              tmp_path / "cut", resume=True)
    seen: list[int] = []
    resumed = train(_new(seed=99), path, QUICK, tmp_path / "cut", resume=True,
                    callback=lambda r: seen.append(r.epoch))
    assert seen == [3]  # finished epochs were not redone
    assert policies_equal(resumed.policy, full.policy)  # bit for bit
    assert [r.train_loss for r in resumed.history] == [r.train_loss for r in full.history]
    # a finished run resumed again does nothing and returns the same weights
    again = train(_new(seed=1), path, QUICK, tmp_path / "cut", resume=True)
    assert policies_equal(again.policy, full.policy)


def test_incremental_training_starts_from_the_previous_policy(tmp_path: Path) -> None:
    old_data = _data(tmp_path, "old.h5", 300, seed=3)
    new_data = _data(tmp_path, "new.h5", 300, seed=4, offset=0.3)  # shifted first label
    first = train(_new(), old_data, TrainConfig(epochs=4, lr=3e-3, progress=False),
                  tmp_path / "r1")
    ds_new = PolicyDataset(new_data)
    rows = np.arange(len(ds_new))
    before = evaluate_loss(first.policy, ds_new, rows, aux_weight=1.0)[1]
    cfg = TrainConfig(epochs=2, lr=3e-3, val_fraction=0.0, progress=False)
    second = train(_new(seed=42), ds_new, cfg, tmp_path / "r2", init_from=first.policy_path)
    # normalisation is kept from the first policy, the weights moved, the new data fits better
    for a, b in zip(first.policy.normalizer.buffers(), second.policy.normalizer.buffers(),
                    strict=True):
        assert torch.equal(a, b)
    assert not policies_equal(first.policy, second.policy)
    after = evaluate_loss(second.policy, ds_new, rows, aux_weight=1.0)[1]
    assert after < 0.5 * before
    # a from-scratch run of the same length does clearly worse than the incremental one
    scratch = train(_new(seed=42), ds_new, cfg, tmp_path / "r3")
    assert after < evaluate_loss(scratch.policy, ds_new, rows, aux_weight=1.0)[1]
    with pytest.raises(ConfigError, match="train.init_from"):
        train(StatePolicy(PolicyConfig()), new_data, cfg, tmp_path / "r4",
              init_from=first.policy_path)


def test_block_shuffle_of_lazy_datasets_covers_every_row_once(tmp_path: Path) -> None:
    path = _data(tmp_path, "b.h5", 700, seed=6)
    ds = PolicyDataset(path, in_memory=False)
    rows = np.arange(0, 700, 3)
    cfg = TrainConfig(shuffle_window=2, batch_size=32, progress=False)
    b0 = np.concatenate(epoch_batches(ds, rows, cfg, 0))
    assert np.array_equal(np.sort(b0), rows) and not np.array_equal(b0, rows)
    assert not np.array_equal(b0, np.concatenate(epoch_batches(ds, rows, cfg, 1)))


def test_state_policy_trains_without_images(tmp_path: Path) -> None:
    path = write_dataset(tmp_path / "sa.h5", samples=[regression_samples(300, 8, images=False)])
    result = train(StatePolicy(PolicyConfig(hidden=(32, 32))), path,
                   TrainConfig(epochs=2, progress=False), tmp_path / "sa")
    assert result.history[-1].train_loss < result.history[0].train_loss
    with pytest.raises(ConfigError, match="images were requested"):
        train(_new(), path, QUICK, tmp_path / "vis")


def test_train_config_validation() -> None:
    with pytest.raises(ConfigError, match="train.device"):
        TrainConfig(device="tpu")
    with pytest.raises(ConfigError, match="train.val_fraction"):
        TrainConfig(val_fraction=1.0)
    with pytest.raises(ConfigError, match="train.batch_size"):
        TrainConfig(batch_size=0)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_training_matches_cpu_closely(tmp_path: Path) -> None:
    path = _data(tmp_path, "c.h5", 300, seed=7)
    # fp32 on both sides: precision "auto" would pick AMP on the GPU (and bf16 on some CPUs)
    cpu = train(_new(), path, dataclasses.replace(QUICK, precision="fp32"), tmp_path / "cpu")
    gpu = train(_new(), path, TrainConfig(epochs=3, progress=False, seed=5, device="cuda",
                                          precision="fp32"), tmp_path / "gpu")
    for a, b in zip(cpu.policy.parameters(), gpu.policy.parameters(), strict=True):
        assert torch.allclose(a, b, atol=1e-3)


def test_cosine_schedule_decays_from_lr_to_zero() -> None:
    from tubeaug.learning.training.trainer import learning_rate

    cfg = TrainConfig(lr=2e-3, epochs=4, lr_schedule="cosine", progress=False)
    assert learning_rate(cfg, 0, 0, 10) == pytest.approx(2e-3)
    assert learning_rate(cfg, 2, 0, 10) == pytest.approx(1e-3)  # half-way
    assert learning_rate(cfg, 3, 9, 10) == pytest.approx(2e-3 * 0.5 * (1 + np.cos(np.pi * 0.975)))
    steps = [learning_rate(cfg, e, i, 10) for e in range(4) for i in range(10)]
    assert all(a > b for a, b in zip(steps, steps[1:], strict=False))
    assert learning_rate(TrainConfig(lr=2e-3, progress=False), 3, 9, 10) == 2e-3
    with pytest.raises(ConfigError, match="train.lr_schedule"):
        TrainConfig(lr_schedule="step")
