"""The appearance-robust image path: per-image and local normalisation, the pooled and keypoint
encoders, their ONNX graphs, and policy files of older schema versions."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from tubeaug.errors import ConfigError
from tubeaug.learning.data.normalization import NormStats
from tubeaug.learning.deployment.inference import OnnxPolicy, export_onnx, folded_policy
from tubeaug.learning.networks.image_layers import (
    GaussianBlur,
    ImageStandardize,
    SpatialSoftmax,
    gaussian_kernel,
    gaussian_taps,
)
from tubeaug.learning.networks.policy import (
    PolicyConfig,
    VisuomotorPolicy,
    atomic_torch_save,
    load_policy,
    policy_payload,
)

torch.set_num_threads(1)
BASE = dict(image_size=32, conv_channels=(4, 8, 8, 4), hidden=(32, 16))
VARIANTS = {
    "dense, per image": PolicyConfig(**BASE, image_norm="per_image", encoder="dense"),
    "pooled, per image": PolicyConfig(**BASE, image_norm="per_image", encoder="pooled",
                                      pool_side=2),
    "keypoints, local": PolicyConfig(**BASE, image_norm="local", local_norm_px=4.0,
                                     encoder="keypoints"),
    "pooled, dataset": PolicyConfig(**BASE, encoder="pooled", pool_side=4,
                                    image_norm="dataset"),
    "dense, log local": PolicyConfig(**BASE, image_norm="log_local", local_norm_px=3.0),
    "dense, low-pass": PolicyConfig(**BASE, input_blur_px=3.0),
    "dense, band-pass": PolicyConfig(**BASE, input_blur_px=2.0, image_norm="log_local",
                                     local_norm_px=3.0),
    "dense, band-pass, deployed blur": PolicyConfig(**BASE, input_blur_px=2.0,
                                                    deploy_blur_px=1.5, image_norm="log_local",
                                                    local_norm_px=3.0),
}


def _stats() -> NormStats:
    rng = np.random.default_rng(3)
    return NormStats(image_mean=90.0, image_std=40.0, other_mean=rng.normal(size=5),
                     other_std=rng.uniform(0.1, 1, 5), reference_mean=rng.normal(size=8),
                     reference_std=rng.uniform(0.1, 2, 8), u_mean=rng.normal(size=3),
                     u_std=rng.uniform(0.1, 1, 3), state_mean=rng.normal(size=8),
                     state_std=rng.uniform(0.1, 2, 8), count=10)


def _policy(cfg: PolicyConfig) -> VisuomotorPolicy:
    torch.manual_seed(0)
    p = VisuomotorPolicy(cfg)
    p.fit_normalization(_stats())
    return p.eval()


def _images(n: int, side: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(40, 200, (n, 1, side, side), generator=g, dtype=torch.uint8)


@pytest.mark.parametrize("mode", ["per_image", "local"])
def test_standardisation_is_invariant_to_gain_and_offset(mode: str) -> None:
    x = _images(3, 32).to(torch.float32)
    std = ImageStandardize(mode, 4.0, eps=1e-3)
    for gain, offset in ((0.6, 0.0), (1.4, -30.0), (0.8, 25.0)):
        torch.testing.assert_close(std(gain * x + offset), std(x), atol=2e-4, rtol=0)
    if mode == "per_image":  # zero mean, unit variance per image
        y = std(x)
        torch.testing.assert_close(y.mean(dim=(2, 3)), torch.zeros(3, 1), atol=1e-5, rtol=0)
        torch.testing.assert_close(y.var(dim=(2, 3), unbiased=False), torch.ones(3, 1),
                                   atol=1e-4, rtol=0)


def test_log_local_is_invariant_to_a_gain_and_removes_a_smooth_light_field() -> None:
    from tubeaug.learning.networks.image_layers import LOG_OFFSET

    x = _images(3, 32).to(torch.float32)
    std = ImageStandardize("log_local", 4.0, eps=1e-3)
    for gain in (0.5, 1.7):  # a gain on the signal plus the log's offset: exactly invariant
        torch.testing.assert_close(std(gain * (x + LOG_OFFSET) - LOG_OFFSET), std(x),
                                   atol=2e-4, rtol=0)
    # light that falls off across the image (a factor 2.7 from one side to the other, and a
    # lens's radial fall-off): the per-image form sees it, the retinex hardly
    v, u = torch.meshgrid(torch.linspace(-1, 1, 32), torch.linspace(-1, 1, 32), indexing="ij")
    field = torch.exp(0.5 * u) * (1 - 0.3 * (u * u + v * v))
    lit = field * (x + LOG_OFFSET) - LOG_OFFSET
    per_image = ImageStandardize("per_image", 4.0, eps=1e-3)
    change = float((std(lit) - std(x)).pow(2).mean().sqrt())
    change_per_image = float((per_image(lit) - per_image(x)).pow(2).mean().sqrt())
    assert change < 0.25 * change_per_image, (change, change_per_image)


@pytest.mark.parametrize("sigma", [0.7, 3.0])
def test_low_pass_is_the_gaussian_of_opencv_and_of_its_2d_kernel(sigma: float) -> None:
    x = _images(2, 40, seed=5).to(torch.float32)
    got = GaussianBlur(sigma)(x)
    kernel, r = gaussian_kernel(sigma)
    two_d = torch.nn.functional.conv2d(torch.nn.functional.pad(x, (r, r, r, r), mode="replicate"),
                                       kernel)
    torch.testing.assert_close(got, two_d, atol=1e-3, rtol=0)
    g = gaussian_taps(sigma)[0].numpy()
    for k in range(2):
        want = cv2.sepFilter2D(x[k, 0].numpy().astype(np.float64), -1, g, g,
                               borderType=cv2.BORDER_REPLICATE)
        np.testing.assert_allclose(got[k, 0].numpy(), want, atol=1e-3)
    assert torch.equal(GaussianBlur(0.0)(x), x)


def test_a_flat_image_standardises_to_zeros() -> None:
    flat = torch.full((1, 1, 16, 16), 77.0)
    for mode in ("per_image", "local", "log_local"):
        out = ImageStandardize(mode, 3.0, eps=1.0)(flat)  # float rounding of the local mean
        torch.testing.assert_close(out, torch.zeros_like(flat), atol=1e-4, rtol=0)


def test_spatial_softmax_finds_a_peak() -> None:
    f = torch.zeros(1, 2, 5, 7)
    f[0, 0, 0, 6] = 50.0  # top right
    f[0, 1, 4, 0] = 50.0  # bottom left
    xy = SpatialSoftmax(5, 7)(f)
    torch.testing.assert_close(xy, torch.tensor([[1.0, -1.0, -1.0, 1.0]]), atol=1e-4, rtol=0)


def test_policy_output_is_invariant_to_the_camera_gain() -> None:
    p = _policy(VARIANTS["pooled, per image"])
    img = _images(4, 32)
    other, ref = torch.randn(4, 5), torch.randn(4, 31, 8)
    darker = (img.to(torch.float32) * 0.5).round().to(torch.uint8)
    with torch.no_grad():
        u, _ = p(img, other, ref)
        u_dark, _ = p(darker, other, ref)
        u_ref, _ = _policy(VARIANTS["pooled, dataset"])(img, other, ref)
        u_ref_dark, _ = _policy(VARIANTS["pooled, dataset"])(darker, other, ref)
    # the rounding of the darker image to grey levels is the only difference left
    assert float((u - u_dark).abs().max()) < 0.05 * float((u_ref - u_ref_dark).abs().max())


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_onnx_graph_equals_the_policy(name: str, tmp_path: Path) -> None:
    p = _policy(VARIANTS[name])
    folded_policy(p)  # raises if the folded function differs
    runner = OnnxPolicy(export_onnx(p, tmp_path / "p.onnx"))
    rng = np.random.default_rng(1)
    for _ in range(3):
        inputs = {"image": rng.integers(0, 256, (1, 32, 32), dtype=np.uint8),
                  "other": rng.normal(size=5).astype(np.float32),
                  "reference": rng.normal(size=(31, 8)).astype(np.float32)}
        with torch.no_grad():
            want, _ = p(torch.from_numpy(inputs["image"][None]),
                        torch.from_numpy(inputs["other"][None]),
                        torch.from_numpy(inputs["reference"][None]))
        np.testing.assert_allclose(runner.predict(inputs), want.numpy()[0], atol=1e-4)


def test_the_gaussians_are_constants_of_the_onnx_graph(tmp_path: Path) -> None:
    """A fresh policy (no forward pass before its export, as one loaded from its file) exports
    its Gaussian matrices as initializers: two matrix products per Gaussian, nothing that
    builds them at every call (a traced construction cost 0.15 ms of a 0.05 ms action)."""
    import onnx

    p = _policy(VARIANTS["dense, band-pass"])
    graph = onnx.load(str(export_onnx(p, tmp_path / "p.onnx"))).graph
    ops = Counter(node.op_type for node in graph.node)
    assert ops["MatMul"] == 4
    assert not {"ScatterElements", "ScatterND", "Range", "Where", "Expand"} & set(ops)


def test_the_deployed_band_pass_leaves_out_the_centring(tmp_path: Path) -> None:
    """The log image's centring (training's) is not in the exported graph: its only mean is the
    instance normalisation's; its actions are the policy's (torch, with the centring) within
    float32 rounding, and so are those of the band-pass without it in torch."""
    import onnx

    p = _policy(VARIANTS["dense, band-pass"])
    graph = onnx.load(str(export_onnx(p, tmp_path / "p.onnx"))).graph
    ops = Counter(node.op_type for node in graph.node)
    assert "ReduceMean" not in ops and ops["InstanceNormalization"] == 1
    x = _images(4, 32).to(torch.float32)
    assert p.standardize is not None and p.standardize.centre
    uncentred = ImageStandardize("log_local", 3.0, eps=1.0, centre=False)
    torch.testing.assert_close(uncentred(x), p.standardize(x), atol=2e-5, rtol=0)


def test_pooled_and_keypoint_encoders_shrink_the_first_layer() -> None:
    dense = VisuomotorPolicy(PolicyConfig(encoder="dense"))
    pooled = VisuomotorPolicy(PolicyConfig(encoder="pooled"))
    keypoints = VisuomotorPolicy(PolicyConfig(encoder="keypoints"))
    first = {name: next(m for m in p.mlp if isinstance(m, torch.nn.Linear)).in_features
             for name, p in (("dense", dense), ("pooled", pooled), ("kp", keypoints))}
    # the default's last (1 x 1) conv layer leaves 8 channels of an 8 x 8 map
    assert first == {"dense": 8 * 8 * 8 + 5 + 31 * 8, "pooled": 8 * 4 * 4 + 5 + 31 * 8,
                     "kp": 2 * 8 + 5 + 31 * 8}


def test_schema_1_file_loads_as_the_dense_dataset_policy(tmp_path: Path) -> None:
    legacy = _policy(PolicyConfig(**BASE, encoder="dense", image_norm="dataset"))
    blob = policy_payload(legacy)
    blob["schema_version"] = 1
    for key in ("image_norm", "local_norm_px", "encoder", "pool_side"):
        del blob["config"][key]  # what a schema-1 file holds
    atomic_torch_save(blob, tmp_path / "old.pt")
    loaded = load_policy(tmp_path / "old.pt")
    assert loaded.config.encoder == "dense" and loaded.config.image_norm == "dataset"
    img, other, ref = _images(2, 32), torch.randn(2, 5), torch.randn(2, 31, 8)
    with torch.no_grad():
        torch.testing.assert_close(loaded(img, other, ref)[0], legacy(img, other, ref)[0])
    blob["schema_version"] = 7
    atomic_torch_save(blob, tmp_path / "future.pt")
    with pytest.raises(ConfigError, match="schema version 7"):
        load_policy(tmp_path / "future.pt")


def test_bad_encoder_options_are_refused() -> None:
    with pytest.raises(ConfigError, match="policy.encoder"):
        PolicyConfig(encoder="resnet")
    with pytest.raises(ConfigError, match="policy.image_norm"):
        PolicyConfig(image_norm="clahe")
    with pytest.raises(ConfigError, match="policy.pool_side"):
        PolicyConfig(encoder="pooled", pool_side=3)  # 8 x 8 features: 3 does not divide it


def test_blank_training_images_are_refused() -> None:
    import dataclasses

    blank = dataclasses.replace(_stats(), image_mean=255.0, image_std=0.0)
    with pytest.raises(ConfigError, match="stats.image_std"):
        VisuomotorPolicy(PolicyConfig(**BASE)).fit_normalization(blank)


def test_the_deployed_policy_low_passes_at_the_combined_sigma() -> None:
    """With ``deploy_blur_px`` the policy trains on the image low-passed at ``input_blur_px``
    and flies (eval mode) on it low-passed at sqrt(input^2 + deploy^2): the same numbers as the
    same weights in a policy whose training low-pass is that sigma, and as the training
    low-pass in training mode."""
    cfg = VARIANTS["dense, band-pass, deployed blur"]
    assert cfg.deployed_blur_px() == pytest.approx(2.5)
    p = _policy(cfg)
    wide = VisuomotorPolicy(PolicyConfig(**{**BASE, "input_blur_px": 2.5,
                                            "image_norm": "log_local", "local_norm_px": 3.0}))
    narrow = VisuomotorPolicy(PolicyConfig(**{**BASE, "input_blur_px": 2.0,
                                              "image_norm": "log_local", "local_norm_px": 3.0}))
    for other in (wide, narrow):
        other.load_state_dict(p.state_dict())
    img = _images(3, 32)
    with torch.no_grad():
        deployed = p.eval().normalized_image(img)
        trained = p.train().normalized_image(img)
        assert torch.equal(deployed, wide.eval().normalized_image(img))
        assert torch.equal(trained, narrow.train().normalized_image(img))
        assert float((deployed - trained).abs().max()) > 0.1
    with pytest.raises(ConfigError, match="deploy_blur_px"):
        PolicyConfig(deploy_blur_px=-1.0)
