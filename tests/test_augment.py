"""Tube-guided augmentation and DAgger labelling: facts about samples and labels."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import short_task

from tubeaug.agent import Observation
from tubeaug.errors import ConfigError
from tubeaug.experiments.rounds import RunConfig
from tubeaug.learning.imitation.augment import (
    AugmentConfig,
    TubeLaw,
    iter_tube_samples,
    tube_augment,
)
from tubeaug.learning.imitation.collect import collect
from tubeaug.vision.render.renderer import Renderer


@pytest.fixture(scope="module")
def setup():
    return short_task(4.0)  # 40 steps


@pytest.fixture(scope="module")
def demo(setup):
    demos, episodes = collect(setup, "noise", [5])
    assert episodes[0].n_steps == 40
    return demos[0]


@pytest.fixture(scope="module")
def law(setup):
    return TubeLaw.of_design(setup.design)


@pytest.mark.parametrize("scale", [1.0, 1.5])
def test_samples_lie_in_the_tube_and_labels_are_the_ancillary_law(setup, demo, law,
                                                                  scale) -> None:
    cfg = AugmentConfig(samples_per_step=50, seed=3, steps_per_block=7, tube_scale=scale)
    aug = tube_augment(demo, law, cfg)
    assert len(aug) == 40 * 50 and aug.image is None
    t = aug.source_step
    x = aug.x_target.astype(float)
    dev = x - demo.x_bar[t]
    tol = 1e-5 * (1 + np.abs(demo.x_bar[t]))  # float32 storage
    lo, hi = scale * law.z_lower, scale * law.z_upper
    assert np.all(dev >= lo - tol) and np.all(dev <= hi + tol)
    # uniform in the (scaled) box: every axis fills most of its width
    span = (dev.max(0) - dev.min(0)) / (hi - lo)
    assert np.all(span > 0.95)
    d = setup.design  # the ancillary law u+ = clip(u_bar + K (x+ - x_bar), U), by definition
    expected = np.clip(demo.u_bar[t] + (x - demo.x_bar[t]) @ d.K.T, d.U.lower, d.U.upper)
    np.testing.assert_allclose(aug.u, expected.astype(np.float32), rtol=0, atol=1e-6)
    # o_other = S C x+ without noise, and the reference window of the source step
    np.testing.assert_array_equal(aug.other, aug.x_target[:, 3:8])
    np.testing.assert_array_equal(aug.reference, demo.reference[t].astype(np.float32))


def test_augmentation_is_seeded_and_blocked_consistently(demo, law) -> None:
    a = tube_augment(demo, law, AugmentConfig(samples_per_step=10, seed=1, steps_per_block=40))
    b = tube_augment(demo, law, AugmentConfig(samples_per_step=10, seed=1, steps_per_block=40))
    c = tube_augment(demo, law, AugmentConfig(samples_per_step=10, seed=2, steps_per_block=40))
    np.testing.assert_array_equal(a.x_target, b.x_target)
    assert not np.array_equal(a.x_target, c.x_target)
    cfg = AugmentConfig(samples_per_step=10, steps_per_block=8)
    blocks = list(iter_tube_samples(demo, law, cfg))
    assert [len(bl) for bl in blocks] == [80] * 5


def test_vsa_images_are_the_views_of_the_sampled_states(demo, law) -> None:
    with Renderer() as r:
        aug = tube_augment(demo, law, AugmentConfig(samples_per_step=4, steps_per_block=10),
                           render=r.render_states)
        assert aug.image.shape == (160, 1, 64, 64)
        np.testing.assert_array_equal(aug.image[:, 0], r.render_states(aug.x_target[:, :]))


def test_a_scaled_tube_draws_the_same_samples_stretched_about_the_nominal(demo, law) -> None:
    """The same seed draws the same uniform numbers: the deviations at scale s are s times
    those of the tube itself (the option changes where, not which, samples are drawn)."""
    base = tube_augment(demo, law, AugmentConfig(samples_per_step=10, seed=4))
    wide = tube_augment(demo, law, AugmentConfig(samples_per_step=10, seed=4, tube_scale=1.5))
    t = base.source_step
    dev = base.x_target.astype(float) - demo.x_bar[t]
    dev_wide = wide.x_target.astype(float) - demo.x_bar[t]
    tol = 2e-5 * (1 + np.abs(demo.x_bar[t]))
    assert np.all(np.abs(dev_wide - 1.5 * dev) <= tol)


def test_zero_samples_is_rejected() -> None:
    with pytest.raises(ConfigError, match="augment.samples_per_step"):
        AugmentConfig(samples_per_step=0)


@pytest.mark.parametrize("scale", [0.0, -1.0])
def test_a_tube_scale_that_is_not_positive_is_rejected(scale) -> None:
    with pytest.raises(ConfigError, match="augment.tube_scale"):
        AugmentConfig(tube_scale=scale)
    with pytest.raises(ConfigError, match="run.tube_scale"):
        RunConfig(tube_scale=scale)


class _Drifting:
    """A poor learner: hover thrust with a slow roll drift."""

    def reset(self, obs: Observation) -> None:
        self.k = 0

    def act(self, obs: Observation) -> np.ndarray:
        self.k += 1
        return np.array([0.002 * self.k, 0.0, 0.1])


def test_dagger_labels_come_from_the_expert_at_the_learners_states(setup) -> None:
    demos, episodes = collect(setup, "noise", [9], learners=[_Drifting()])
    demo, ep = demos[0], episodes[0]
    # the learner flew: the applied commands are its own, not the expert's labels
    np.testing.assert_allclose(ep.u[:, 0], 0.002 * np.arange(1, ep.n_steps + 1))
    assert np.abs(demo.u - ep.u).max() > 0.05
    # replaying the measurements and the applied commands through a fresh expert gives the labels
    expert = setup.new_expert()
    for t in range(ep.n_steps):
        obs = Observation(t_index=t, o=ep.o[t], reference=setup.windows[t])
        if t == 0:
            expert.reset(obs)
        label = expert.act(obs)
        np.testing.assert_allclose(label, demo.u[t], atol=1e-9)
        expert.observe_applied(ep.u[t])
    np.testing.assert_array_equal(demo.x, ep.x[:-1])


def test_collection_in_the_dr_domain_applies_wind(setup) -> None:
    _, eps = collect(setup, "dr", [1, 2])
    assert all(np.linalg.norm(e.wind, axis=1).max() > 0 for e in eps)
    _, eps = collect(dataclasses.replace(setup), "noise", [1])
    assert np.linalg.norm(eps[0].wind, axis=1).max() == 0


def test_unseen_pixels_are_filled_and_the_seen_ones_kept() -> None:
    from tubeaug.vision.textures.unseen import UNSEEN, fill_unseen

    rng = np.random.default_rng(0)
    img = rng.integers(0, 240, (6, 1, 64, 64), dtype=np.uint8)
    img[:3, 0, :20] = UNSEEN  # a third of three images never photographed
    out = fill_unseen(img, np.random.default_rng(1))
    seen = img != UNSEEN
    np.testing.assert_array_equal(out[seen], img[seen])
    assert (out != UNSEEN).all()
    filled = out[:3, 0, :20].astype(float)
    assert filled.std(axis=(1, 2)).min() > 1.0  # texture, not a flat grey
    assert len({round(float(f.mean())) for f in filled}) == 3  # a different field per image
    np.testing.assert_array_equal(out, fill_unseen(img, np.random.default_rng(1)))
