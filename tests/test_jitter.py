"""Photometric training augmentation: off is the identity, the draws stay in their ranges, the
same seed gives the same images, each image is the deployment camera's model with its drawn
parameters, a region gain is a smooth field in its range, and a policy trains with it."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.nn import functional as F

from tubeaug.errors import ConfigError
from tubeaug.learning.data.store import write_dataset
from tubeaug.learning.data.synthetic import regression_samples
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy
from tubeaug.learning.training.jitter import PhotometricJitter, RegionGain, blur_matrix
from tubeaug.learning.training.trainer import TrainConfig, train
from tubeaug.vision.camera.photometric import Photometric

IMAGES = torch.from_numpy(np.tile(np.arange(0, 256, 4, dtype=np.uint8), (64, 64, 1))[:, None])


def test_p_zero_is_the_identity_and_the_seed_decides() -> None:
    g = torch.Generator().manual_seed(0)
    assert torch.equal(PhotometricJitter(p=0.0).apply(IMAGES, g), IMAGES)
    a = PhotometricJitter().apply(IMAGES, torch.Generator().manual_seed(5))
    b = PhotometricJitter().apply(IMAGES, torch.Generator().manual_seed(5))
    assert torch.equal(a, b) and not torch.equal(a, IMAGES)


def test_gain_alone_stays_in_its_range() -> None:
    jit = PhotometricJitter(p=1.0, gain=(0.5, 0.6), gamma=(1.0, 1.0), offset=(0.0, 0.0),
                            blur_px=0.0, noise=0.0)
    out = jit.apply(IMAGES, torch.Generator().manual_seed(1)).float()
    ratio = out[..., 40:] / IMAGES[..., 40:].float()  # bright pixels: rounding is small
    assert ratio.min() >= 0.49 and ratio.max() <= 0.61


def test_each_jittered_image_is_the_deployment_camera_with_its_draws() -> None:
    # One model: a training image through its drawn (gain, gamma, offset) equals the numpy
    # deployment camera with those parameters, bit for bit.
    jit = PhotometricJitter(p=0.5, gain=(0.6, 1.4), gamma=(0.7, 1.5), offset=(-20.0, 20.0),
                            blur_px=0.0, noise=0.0)
    images = IMAGES[:16]
    draws = jit.sample(len(images), torch.Generator().manual_seed(2))
    out = jit.apply(images, torch.Generator().manual_seed(2)).numpy()
    jittered = 0
    for i in range(len(images)):
        camera = Photometric(gain=float(draws.gain[i]), gamma=float(draws.gamma[i]),
                             offset=float(draws.offset[i]))
        jittered += not camera.identity
        np.testing.assert_array_equal(out[i], camera.apply(images[i].numpy()))
    assert 0 < jittered < len(images)  # both kinds were checked


def test_a_policy_trains_with_jitter_and_resumes_to_the_same_weights(tmp_path: Path) -> None:
    data = write_dataset(tmp_path / "d.h5", samples=[regression_samples(256, 0, image_size=32)])
    cfg = TrainConfig(epochs=2, batch_size=64, progress=False, photometric=PhotometricJitter())
    torch.manual_seed(0)
    a = train(VisuomotorPolicy(PolicyConfig(image_size=32)), data, cfg, tmp_path / "a")
    torch.manual_seed(0)
    b = train(VisuomotorPolicy(PolicyConfig(image_size=32)), data, cfg, tmp_path / "b")
    assert all(np.isfinite(r.train_loss) for r in a.history)
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items(),
                                  strict=True):
        assert ka == kb and torch.equal(va, vb)


def test_region_gain_is_a_smooth_field_in_its_range_drawn_after_the_camera() -> None:
    regions = RegionGain(gain=(0.5, 2.0), cells=3)
    plain = PhotometricJitter(p=1.0, gain=(1.0, 1.0), gamma=(1.0, 1.0), offset=(0.0, 0.0),
                              blur_px=0.0, noise=0.0)
    jit = dataclasses.replace(plain, regions=regions)
    images = torch.full((8, 1, 32, 32), 100, dtype=torch.uint8)
    draws = jit.sample(8, torch.Generator().manual_seed(3), (32, 32))
    before = plain.sample(8, torch.Generator().manual_seed(3))
    # the camera's own draws are unchanged by the field (it is drawn after them)
    assert torch.equal(draws.gamma, before.gamma) and torch.equal(draws.offset, before.offset)
    field = draws.gain
    assert field.shape == (8, 1, 32, 32)
    assert field.min() >= 0.5 - 1e-6 and field.max() <= 2.0 + 1e-6
    assert (field.amax(dim=(2, 3)) / field.amin(dim=(2, 3))).min() > 1.05  # it varies
    # smooth: neighbouring pixels differ by at most the largest cell step over 15.5 pixels
    assert (field[..., 1:] / field[..., :-1]).max() < 4.0 ** (1 / 15.5) + 1e-5
    out = jit.apply(images, torch.Generator().manual_seed(3))
    assert torch.equal(out, (100.0 * field).round().clamp(0, 255).to(torch.uint8))


def test_light_patches_draw_a_shadow_edge_pools_and_a_fall_off_after_the_camera() -> None:
    from tubeaug.learning.training.jitter import LightPatches

    plain = PhotometricJitter(p=1.0, gain=(1.0, 1.0), gamma=(1.0, 1.0), offset=(0.0, 0.0),
                              blur_px=0.0, noise=0.0)
    # a shadow only: a hard edge between 1 and the shadow's factor
    shadow = LightPatches(p_shadow=1.0, shadow=(0.4, 0.4), penumbra_px=(0.5, 0.5), pools=0,
                          falloff=(1.0, 1.0))
    draws = dataclasses.replace(plain, patches=shadow).sample(
        16, torch.Generator().manual_seed(5), (32, 32))
    before = plain.sample(16, torch.Generator().manual_seed(5))
    assert torch.equal(draws.gamma, before.gamma) and torch.equal(draws.offset, before.offset)
    g = draws.gain
    assert g.shape == (16, 1, 32, 32)
    assert g.min() >= 0.4 - 1e-6 and g.max() <= 1.0 + 1e-6
    lit = ((g > 0.95).flatten(1).float().mean(1))
    dark = ((g < 0.45).flatten(1).float().mean(1))
    assert ((lit + dark) > 0.9).all()  # almost every pixel on one side of a sharp edge
    assert ((lit > 0.05) & (dark > 0.05)).sum() >= 4  # and the edge crosses several images
    # a fall-off only: the centre keeps its light, the corners get the drawn factor
    falloff = LightPatches(p_shadow=0.0, pools=0, falloff=(0.5, 0.5))
    g = dataclasses.replace(plain, patches=falloff).sample(
        2, torch.Generator().manual_seed(1), (33, 33)).gain
    assert abs(float(g[0, 0, 16, 16]) - 1.0) < 1e-6 and abs(float(g[0, 0, 0, 0]) - 0.5) < 1e-5
    # pools only: between the darkest and the brightest peak the pools allow
    pools = LightPatches(p_shadow=0.0, pools=2, pool=(0.5, 2.0), falloff=(1.0, 1.0))
    g = dataclasses.replace(plain, patches=pools).sample(
        8, torch.Generator().manual_seed(2), (32, 32)).gain
    assert g.min() >= 0.25 - 1e-6 and g.max() <= 4.0 + 1e-6
    assert (g.amax(dim=(2, 3)) / g.amin(dim=(2, 3))).min() > 1.05
    with pytest.raises(ConfigError, match="jitter.patches.shadow"):
        LightPatches(shadow=(0.0, 0.5))


def test_region_gain_refuses_an_empty_range_and_a_single_cell() -> None:
    with pytest.raises(ConfigError, match="jitter.regions.gain"):
        RegionGain(gain=(0.0, 1.0))
    with pytest.raises(ConfigError, match="jitter.regions.cells"):
        RegionGain(cells=1)


def test_sharpen_is_an_unsharp_mask_on_the_images_not_blurred_drawn_last() -> None:
    plain = PhotometricJitter(p=1.0, gain=(1.0, 1.0), gamma=(1.0, 1.0), offset=(0.0, 0.0),
                              blur_px=1.0, noise=0.0)
    jit = dataclasses.replace(plain, sharpen=1.5)
    draws = jit.sample(16, torch.Generator().manual_seed(5))
    before = plain.sample(16, torch.Generator().manual_seed(5))
    assert draws.blurred is not None and draws.sharpen is not None
    assert torch.equal(draws.blurred, before.blurred)  # the camera's draws are unchanged
    assert torch.all((draws.sharpen == 0) | (draws.blurred == 0))  # never both
    assert draws.sharpen.max() <= 1.5 and (draws.sharpen > 0).any()
    step = torch.zeros((16, 1, 16, 16), dtype=torch.uint8)
    step[..., 8:] = 200
    out = jit.apply(step, torch.Generator().manual_seed(5)).to(torch.float32)
    sharp = draws.sharpen.flatten() > 0.2
    # sharpened edges overshoot: darker than black clips at 0, brighter than 200 beside the edge
    assert (out[sharp][..., 8].amax(dim=(1, 2)) > 200).all()
    blurred = draws.blurred.flatten() == 1
    assert (out[blurred][..., 8].amax(dim=(1, 2)) < 200).all()  # the blurred ones soften it
    with pytest.raises(ConfigError, match="jitter.sharpen"):
        dataclasses.replace(plain, blur_px=0.0, sharpen=1.0)


def test_the_unsharp_mask_at_its_own_scale_lifts_that_band_and_changes_no_draw() -> None:
    # sharpen_px sets the mask's sigma apart from the blur's: x + a (x - G_s x) with G_s the
    # replicate-edged Gaussian of sharpen_px, on the images not blurred; the draws are those of
    # the mask at blur_px, and sharpen_px 0 is blur_px itself, bit for bit
    plain = PhotometricJitter(p=1.0, gain=(1.0, 1.0), gamma=(1.0, 1.0), offset=(0.0, 0.0),
                              blur_px=1.0, noise=0.0, sharpen=1.0)
    wide = dataclasses.replace(plain, sharpen_px=3.0)
    images = torch.randint(40, 200, (12, 1, 32, 32), dtype=torch.uint8)
    d_plain = plain.sample(12, torch.Generator().manual_seed(3))
    d_wide = wide.sample(12, torch.Generator().manual_seed(3))
    for a, b in zip(dataclasses.astuple(d_plain), dataclasses.astuple(d_wide), strict=True):
        assert (a is None and b is None) or torch.equal(a, b)
    same = dataclasses.replace(plain, sharpen_px=1.0)
    assert torch.equal(plain.apply(images, torch.Generator().manual_seed(3)),
                       same.apply(images, torch.Generator().manual_seed(3)))
    out = wide.apply(images, torch.Generator().manual_seed(3))
    x = images.to(torch.float32)
    g3 = blur_matrix(3.0, 32)
    g1 = blur_matrix(1.0, 32)
    assert d_wide.blurred is not None and d_wide.sharpen is not None
    a = d_wide.sharpen
    want = d_wide.blurred * (g1 @ x @ g1.T) + (1 - d_wide.blurred) * x + a * (x - g3 @ x @ g3.T)
    assert torch.equal(out, want.round().clamp(0, 255).to(torch.uint8))
    assert not torch.equal(out, plain.apply(images, torch.Generator().manual_seed(3)))
    with pytest.raises(ConfigError, match="jitter.sharpen_px"):
        dataclasses.replace(plain, sharpen_px=-1.0)


@pytest.mark.parametrize("sigma", [0.5, 1.0, 2.3])
def test_the_blur_is_the_replicate_padded_gaussian_convolution(sigma: float) -> None:
    # the separable blur as two matrix products equals the 2-D kernel convolved over the
    # replicate-padded image (the textbook form), to float rounding, edges included
    r = math.ceil(3 * sigma)
    k = torch.exp(-0.5 * (torch.arange(-r, r + 1, dtype=torch.float64) / sigma) ** 2)
    k = k / k.sum()
    kernel = (k[:, None] * k[None, :])[None, None]
    x = torch.rand((4, 1, 24, 40), generator=torch.Generator().manual_seed(0),
                   dtype=torch.float64) * 255
    expected = F.conv2d(F.pad(x, (r, r, r, r), mode="replicate"), kernel)
    rows, cols = blur_matrix(sigma, 24), blur_matrix(sigma, 40)
    got = torch.matmul(rows, torch.matmul(x.float(), cols.T))
    assert torch.allclose(got.double(), expected, atol=2e-4, rtol=0)
    assert torch.allclose(rows.sum(dim=1), torch.ones(24))  # a flat image stays flat


def test_only_the_images_drawn_blurred_are_blurred_and_each_as_on_its_own() -> None:
    """The blur of the images drawn blurred (computed on those alone) equals the blend of the
    whole batch's blur with weights 0 and 1 it replaced; the others are left as they are."""
    from tubeaug.learning.training.jitter import CameraDraws, _TorchOps

    x = IMAGES[:32].to(torch.float32)
    which = (torch.arange(32) % 3 == 0).to(torch.float32).reshape(32, 1, 1, 1)
    one = torch.ones(32, 1, 1, 1)
    draws = CameraDraws(one, one, 0 * one, which, None)
    out = _TorchOps(1.0, draws, torch.Generator()).blur(x)
    rows, cols = blur_matrix(1.0, 64), blur_matrix(1.0, 64)
    blended = which * torch.matmul(rows, torch.matmul(x, cols.T)) + (1 - which) * x
    torch.testing.assert_close(out, blended, rtol=1e-6, atol=1e-4)
    kept = which.flatten() == 0
    assert torch.equal(out[kept], x[kept])
    assert not torch.equal(out[~kept], x[~kept])
