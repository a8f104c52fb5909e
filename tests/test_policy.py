"""Policy networks: shapes, clipping to U, checkpoints, ONNX export and the act() wrappers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from tubeaug.errors import ConfigError
from tubeaug.learning.data.normalization import NormStats
from tubeaug.learning.deployment.inference import OnnxPolicy, TorchPolicy, export_onnx
from tubeaug.learning.networks.policy import (
    PolicyConfig,
    PolicyNet,
    StatePolicy,
    VisuomotorPolicy,
    load_policy,
    policies_equal,
    save_policy,
)

torch.set_num_threads(1)
SMALL = PolicyConfig(image_size=32, conv_channels=(4, 8, 8, 4), hidden=(32, 16))


def _stats(scale: float = 1.0) -> NormStats:
    rng = np.random.default_rng(1)
    return NormStats(
        image_mean=90.0, image_std=40.0, other_mean=rng.normal(size=5),
        other_std=rng.uniform(0.1, 1, 5), reference_mean=rng.normal(size=8),
        reference_std=rng.uniform(0.1, 2, 8), u_mean=scale * rng.normal(size=3),
        u_std=rng.uniform(0.1, 1, 3), state_mean=rng.normal(size=8),
        state_std=rng.uniform(0.1, 2, 8), count=100,
    )


def _policy(cls: type[PolicyNet], config: PolicyConfig = SMALL, seed: int = 0) -> PolicyNet:
    torch.manual_seed(seed)
    p = cls(config)
    p.fit_normalization(_stats())
    return p.eval()


def _inputs(p: PolicyNet, batch: int, seed: int = 0) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    out = []
    for t in p.example_inputs(batch):
        if t.dtype == torch.uint8:
            out.append(torch.randint(0, 256, t.shape, generator=g, dtype=torch.uint8))
        else:
            out.append(torch.randn(t.shape, generator=g))
    return tuple(out)


@pytest.mark.parametrize("cls", [VisuomotorPolicy, StatePolicy])
def test_output_shapes(cls: type[PolicyNet]) -> None:
    p = _policy(cls)
    u, x = p(*_inputs(p, 4))
    assert u.shape == (4, 3) and x.shape == (4, 8)
    batch = dict(zip(p.input_keys, _inputs(p, 4), strict=True))
    u_n, x_n = p.forward_normalized(batch)
    assert u_n.shape == (4, 3) and x_n.shape == (4, 8)


def test_default_architecture_size() -> None:
    p = VisuomotorPolicy()
    assert p.num_parameters() == 177_027  # documented in docs/learning.md
    assert p.config.feature_side() == 8
    u, x = p(*_inputs(p, 2))
    assert u.shape == (2, 3)


@pytest.mark.parametrize("cls", [VisuomotorPolicy, StatePolicy])
def test_inference_clips_to_U_training_does_not(cls: type[PolicyNet]) -> None:
    p = _policy(cls)
    # push the denormalised output far outside U on both sides
    p.normalizer.u.mean.copy_(torch.tensor([50.0, -50.0, 100.0]))
    inputs = _inputs(p, 16)
    u, _ = p(*inputs)
    lo, hi = torch.tensor(SMALL.u_lower), torch.tensor(SMALL.u_upper)
    assert torch.equal(u, torch.stack([hi[0], lo[1], hi[2]]).expand(16, 3))
    u_n, _ = p.forward_normalized(dict(zip(p.input_keys, inputs, strict=True)))
    raw = p.normalizer.u.denormalize(u_n)
    assert (raw[:, 0] > hi[0]).all() and (raw[:, 1] < lo[1]).all()
    # inside U nothing changes
    p.normalizer.u.mean.zero_()
    p.normalizer.u.std.fill_(1e-3)
    u, _ = p(*inputs)
    u_n, _ = p.forward_normalized(dict(zip(p.input_keys, inputs, strict=True)))
    assert torch.equal(u, p.normalizer.u.denormalize(u_n))


@pytest.mark.parametrize("cls", [VisuomotorPolicy, StatePolicy])
def test_save_load_is_bit_identical(cls: type[PolicyNet], tmp_path: Path) -> None:
    p = _policy(cls, seed=7)
    path = save_policy(p, tmp_path / "p.pt")
    q = load_policy(path)
    assert type(q) is cls and q.config == p.config and policies_equal(p, q)
    assert q.normalizer.is_fitted
    inputs = _inputs(p, 8)
    for a, b in zip(p(*inputs), q(*inputs), strict=True):
        assert torch.equal(a, b)
    assert not policies_equal(p, _policy(cls, seed=8))  # the comparison does discriminate


def test_wrong_architecture_or_corrupt_checkpoint(tmp_path: Path) -> None:
    path = save_policy(_policy(StatePolicy), tmp_path / "state.pt")
    with pytest.raises(ConfigError, match="holds a StatePolicy, expected a VisuomotorPolicy"):
        load_policy(path, VisuomotorPolicy)
    with pytest.raises(ConfigError, match="holds a StatePolicy"):
        load_policy(path, "VisuomotorPolicy")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(path.read_bytes()[:200])
    with pytest.raises(ConfigError, match="cannot read"):
        load_policy(bad)
    torch.save({"state_dict": {}}, tmp_path / "foreign.pt")
    with pytest.raises(ConfigError, match="not a tubeaug policy"):
        load_policy(tmp_path / "foreign.pt")


def test_config_validation() -> None:
    with pytest.raises(ConfigError, match="policy.conv_kernels"):
        PolicyConfig(conv_channels=(4, 8), conv_kernels=(3,), conv_strides=(2, 2))
    with pytest.raises(ConfigError, match="policy.u_upper"):
        PolicyConfig(u_lower=(0, 0, 0), u_upper=(1, -1, 1))
    with pytest.raises(ConfigError, match="policy.image_size"):
        PolicyConfig(image_size=0)
    assert PolicyConfig(hidden=[8, 8]).hidden == (8, 8)  # lists from YAML become tuples


@pytest.mark.parametrize("cls", [VisuomotorPolicy, StatePolicy])
def test_onnx_equals_torch(cls: type[PolicyNet], tmp_path: Path) -> None:
    config = PolicyConfig(hidden=(64, 32)) if cls is VisuomotorPolicy else SMALL
    p = _policy(cls, config, seed=3)
    path = export_onnx(p, tmp_path / "p.onnx")
    onnx_policy = OnnxPolicy(path)
    assert onnx_policy.architecture == cls.architecture
    inputs = _inputs(p, 5, seed=11)
    with torch.no_grad():
        u_t, x_t = p(*inputs)
    u_o, x_o = onnx_policy.run({k: t.numpy() for k, t in zip(p.input_keys, inputs, strict=True)})
    np.testing.assert_allclose(u_o, u_t.numpy(), rtol=0, atol=1e-5)
    np.testing.assert_allclose(x_o, x_t.numpy(), rtol=0, atol=1e-5)
    # batch-1 predict() of both runners agree and return (3,) float64 inside U
    torch_policy = TorchPolicy(p)
    for i in range(5):
        obs = {k: t[i].numpy() for k, t in zip(p.input_keys, inputs, strict=True)}
        obs.setdefault("other", np.zeros(5))
        a, b = onnx_policy.predict(obs), torch_policy.predict(obs)
        assert a.shape == (3,) and a.dtype == np.float64
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-5)
        assert np.all(a >= np.array(config.u_lower)) and np.all(a <= np.array(config.u_upper))


def test_predict_rejects_bad_inputs(tmp_path: Path) -> None:
    p = _policy(VisuomotorPolicy)
    runners = [TorchPolicy(p), OnnxPolicy(export_onnx(p, tmp_path / "p.onnx"))]
    good = {"other": np.zeros(5), "reference": np.zeros((31, 8)),
            "image": np.zeros((1, 32, 32), dtype=np.uint8)}
    for w in runners:
        assert w.predict(good).shape == (3,)
        with pytest.raises(ConfigError, match="inputs.image"):
            w.predict({"other": np.zeros(5), "reference": np.zeros((31, 8))})
        with pytest.raises(ConfigError, match="inputs.reference"):
            w.predict({**good, "reference": np.zeros((30, 8))})
        with pytest.raises(ConfigError, match="uint8"):
            w.predict({**good, "image": np.zeros((1, 32, 32))})
