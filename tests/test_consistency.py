"""The consistency loss to light steps (``train.consistency``): its copies, its penalty, and
that it makes a trained policy less sensitive to a step than the same training without it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from tubeaug.errors import ConfigError
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy
from tubeaug.learning.training.consistency import Consistency
from tubeaug.learning.training.trainer import TrainConfig, train


def test_copies_darken_one_side_of_an_edge_and_are_drawn_from_their_own_stream() -> None:
    c = Consistency(fraction=0.5)
    images = torch.full((10, 1, 32, 32), 200, dtype=torch.uint8)
    a = c.copies(images, seed=3, epoch=1, step=7)
    assert a.shape == (5, 1, 32, 32) and a.dtype == torch.uint8
    assert torch.equal(a, c.copies(images, seed=3, epoch=1, step=7))  # the stream decides
    assert not torch.equal(a, c.copies(images, seed=3, epoch=1, step=8))
    for copy in a.float():
        ratio = copy / 200.0
        assert ratio.max() <= 1.0  # a shadow only darkens
        # the lit side left nearly as it was (a logistic edge: far from it the factor tends to
        # 1), the other darker behind the edge (its factor <= 0.8)
        assert (ratio > 0.95).float().mean() > 0.05
        assert (ratio < 0.85).float().mean() > 0.05
    assert c.rows(7) == 4 and Consistency(fraction=1.0).rows(7) == 7


def test_the_penalty_is_the_weighted_squared_difference_of_both_heads() -> None:
    c = Consistency(weight=2.0)
    u = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])  # B = 2, k = 1
    x = torch.zeros((3, 8))
    x[2, 0] = 4.0
    # the copy (row 2) against the first original (row 0): du^2 = 1 over 3, dx^2 = 16 over 8
    got = c.penalty(u, x, k=1, aux_weight=0.5)
    assert got.item() == pytest.approx(2.0 * (1.0 / 3 + 0.5 * 16.0 / 8))
    same = c.penalty(torch.cat([u[:2], u[:1]]), torch.cat([x[:2], x[:1]]), 1, 0.5)
    assert same.item() == 0.0
    # u alone: the state's difference no longer counts
    u_only = Consistency(weight=2.0, state=False)
    assert u_only.penalty(u, x, k=1, aux_weight=0.5).item() == pytest.approx(2.0 / 3)
    # the state alone: u's difference no longer counts
    state_only = Consistency(weight=2.0, u=False)
    assert state_only.penalty(u, x, k=1, aux_weight=0.5).item() == pytest.approx(2.0 * 0.5 * 2)


def test_bad_weights_and_fractions_are_refused_naming_the_field() -> None:
    with pytest.raises(ConfigError, match="train.consistency.weight"):
        Consistency(weight=0.0)
    with pytest.raises(ConfigError, match="train.consistency.fraction"):
        Consistency(fraction=1.5)
    with pytest.raises(ConfigError, match="train.consistency.state"):
        Consistency(u=False, state=False)


def _step_sensitivity(policy: VisuomotorPolicy, data: dict[str, torch.Tensor]) -> float:
    """Mean |du| (normalised) of the policy between images and the same under a light step
    drawn from a stream no training saw."""
    policy.eval()
    steps = Consistency(fraction=1.0).copies(data["image"], seed=99, epoch=0, step=0)
    with torch.no_grad():
        u0, _ = policy.forward_normalized(data)
        u1, _ = policy.forward_normalized({**data, "image": steps})
    return float((u1 - u0).abs().mean())


def test_the_consistency_loss_makes_the_policy_less_sensitive_to_a_light_step(
        tmp_path: Path) -> None:
    data = write_dataset(tmp_path / "d.h5", samples=[regression_samples(1024, 0, image_size=32)])
    held = regression_samples(256, 1, image_size=32)
    held_batch = {"image": torch.from_numpy(held.image.copy()), "other": torch.from_numpy(
        held.other).float(), "reference": torch.from_numpy(held.reference).float()}
    plain = TrainConfig(epochs=8, batch_size=64, progress=False, tensorboard=False, lr=3e-3,
                        precision="fp32")
    paired = dataclasses.replace(plain, consistency=Consistency(weight=3.0, fraction=0.5))
    cfg = PolicyConfig(image_size=32)
    torch.manual_seed(0)
    a = train(VisuomotorPolicy(cfg), data, plain, tmp_path / "a")
    torch.manual_seed(0)
    b = train(VisuomotorPolicy(cfg), data, paired, tmp_path / "b")
    assert all(np.isfinite(r.train_loss) for r in b.history)
    s_plain = _step_sensitivity(a.policy, held_batch)
    s_paired = _step_sensitivity(b.policy, held_batch)
    assert s_paired < 0.6 * s_plain, (s_plain, s_paired)
    # and it still learns the task: the held-out u loss within 2x of the plain policy's
    for p in (a.policy, b.policy):
        p.eval()
    with torch.no_grad():
        errs = [float(torch.mean((p.forward_normalized(held_batch)[0]
                                  - p.normalizer.u.normalize(torch.from_numpy(held.u).float()))
                                 ** 2)) for p in (a.policy, b.policy)]
    assert errs[1] < 2.0 * errs[0] + 0.02, errs
