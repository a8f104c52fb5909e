"""The next batch prepared in a background thread (``train.prefetch``): the same items in the
same order, errors where they happen, and a training run equal bit for bit to one without it."""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from tubeaug.learning.data.dataset import PolicyDataset
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import PREPARED_IMAGE, PolicyConfig, VisuomotorPolicy
from tubeaug.learning.training.consistency import Consistency
from tubeaug.learning.training.jitter import LightPatches, PhotometricJitter
from tubeaug.learning.training.prefetch import ahead
from tubeaug.learning.training.trainer import TrainConfig, train


def test_ahead_yields_every_item_in_order_made_in_another_thread() -> None:
    made_in: list[str] = []

    def items() -> Iterator[int]:
        for i in range(7):
            made_in.append(threading.current_thread().name)
            yield i

    assert list(ahead(items())) == list(range(7))
    assert made_in and all(name.startswith("tubeaug-prefetch") for name in made_in)
    assert list(ahead(iter(range(3)), enabled=False)) == [0, 1, 2]


def test_ahead_raises_an_items_error_at_that_item_and_stops_making_items_early() -> None:
    def failing() -> Iterator[int]:
        yield 0
        raise ValueError("item 1 is bad")

    got = []
    with pytest.raises(ValueError, match="item 1 is bad"):
        for item in ahead(failing()):
            got.append(item)
    assert got == [0]

    made: list[int] = []

    def counted() -> Iterator[int]:
        for i in range(100):
            made.append(i)
            yield i

    gen = ahead(counted())
    for item in gen:
        if item == 2:
            break
    gen.close()
    assert made == [0, 1, 2, 3]  # the item under way when the caller stopped, no more


def test_the_worker_computes_on_one_thread_and_leaves_the_callers_count() -> None:
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        counts = list(ahead(torch.get_num_threads() for _ in range(3)))
        assert counts == [1, 1, 1]
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)


def _bandpass_policy() -> VisuomotorPolicy:
    torch.manual_seed(0)
    return VisuomotorPolicy(PolicyConfig(input_blur_px=3.0, image_norm="log_local",
                                         local_norm_px=12.0, deploy_blur_px=1.5))


def test_the_prepared_image_is_the_trained_low_pass_and_gives_the_same_outputs(
        tmp_path: Path) -> None:
    policy = _bandpass_policy()
    data = PolicyDataset(write_dataset(tmp_path / "d.h5",
                                       samples=[regression_samples(8, 0, image_size=64)]))
    rows = np.arange(len(data))
    policy.fit_normalization(data.statistics(rows))
    batch = {k: v for k, v in data[rows[:4]].items() if k in policy.input_keys}
    policy.eval()  # eval mode: the deployed low-pass, which the prepared image is not
    prepared = policy.fixed_inputs(batch)
    assert not torch.equal(prepared[PREPARED_IMAGE], policy.normalized_image(batch["image"]))
    policy.train()
    assert torch.equal(prepared[PREPARED_IMAGE], policy.normalized_image(batch["image"]))
    assert not prepared[PREPARED_IMAGE].requires_grad
    u0, x0 = policy.forward_normalized(batch)  # training: the image through the trained path
    u1, x1 = policy.forward_normalized(prepared)
    assert torch.equal(u0, u1) and torch.equal(x0, x1)


def _weights(policy: torch.nn.Module) -> str:
    return hashlib.sha256(b"".join(v.numpy().tobytes()
                                   for v in policy.state_dict().values())).hexdigest()


@pytest.mark.parametrize("threads", [1, 2])
def test_a_run_with_prefetch_ends_with_the_same_weights_bit_for_bit(tmp_path: Path,
                                                                    threads: int) -> None:
    """The main job's kind of training (band-pass network, random cameras with fall-off, the
    light-step consistency loss, cosine rate): the same weights and losses with and without
    the background preparation."""
    path = write_dataset(tmp_path / "train.h5",
                         samples=[regression_samples(320, 0, image_size=64)])
    jitter = PhotometricJitter(p=0.8, gain=(0.7, 2.0),
                               patches=LightPatches(p_shadow=0.0, pools=0, falloff=(0.3, 1.1)))
    runs = {}
    for prefetch in (False, True):
        policy = _bandpass_policy()
        cfg = TrainConfig(epochs=2, batch_size=32, lr_schedule="cosine", precision="fp32",
                          threads=threads, photometric=jitter, progress=False,
                          consistency=Consistency(weight=1.0, u=False), prefetch=prefetch,
                          tensorboard=False)
        result = train(policy, path, cfg, tmp_path / f"run-{prefetch}")
        runs[prefetch] = (_weights(policy), [r.train_loss for r in result.history],
                          [r.val_loss for r in result.history])
    assert runs[True] == runs[False]
    assert np.all(np.isfinite(runs[True][1]))
