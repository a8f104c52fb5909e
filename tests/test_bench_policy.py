"""The policy benchmark's comparison of the shipped network with the 16-32-32 reference runs and
reports every number it promises (a smoke run at tiny sizes; the numbers are in docs/)."""

from __future__ import annotations

import numpy as np
import torch

from tubeaug.agent import Observation
from tubeaug.bench.policy import REFERENCE_16_32_32, _networks
from tubeaug.learning.data.normalization import NormStats
from tubeaug.learning.networks.policy import PolicyConfig, VisuomotorPolicy


def test_network_comparison_reports_both_networks() -> None:
    torch.manual_seed(0)
    shipped = VisuomotorPolicy(PolicyConfig())
    shipped.fit_normalization(NormStats(100.0, 40.0, np.zeros(5), np.ones(5), np.zeros(8),
                                        np.ones(8), np.zeros(3), np.ones(3), np.zeros(8),
                                        np.ones(8), 10))
    rng = np.random.default_rng(0)
    obs = [Observation(t_index=i, o=rng.normal(size=8), reference=rng.normal(size=(31, 8)),
                       image=rng.integers(0, 256, (1, 64, 64), dtype=np.uint8),
                       state=rng.normal(size=8)) for i in range(4)]
    out = _networks(shipped, 64, obs, threads=1, seed=0, repeats=1, calls=5)
    # the reference: 16-32-32 convs without a bottleneck; the shipped net: stride 4 first
    assert REFERENCE_16_32_32.conv_channels == (16, 32, 32)
    assert shipped.config.conv_channels == (8, 16, 16, 8)
    assert shipped.config.conv_strides == (4, 2, 1, 1)
    assert REFERENCE_16_32_32.image_norm == shipped.config.image_norm == "per_image"
    for name in ("default", "16_32_32"):
        assert out[f"network_{name}_train_samples_per_s"] > 0
        assert out[f"network_{name}_onnx_ms_median"] > 0
    assert out["network_train_speedup_vs_16_32_32"] == (
        out["network_default_train_samples_per_s"] / out["network_16_32_32_train_samples_per_s"])
