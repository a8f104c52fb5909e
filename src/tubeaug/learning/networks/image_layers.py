"""Layers of the visuomotor policy's image path, before its fully connected layers.

* :class:`GaussianBlur`: a fixed low-pass of the input image.
* :class:`ImageStandardize`: normalisation of each image by its own statistics, global
  (``per_image``) or in a Gaussian window around each pixel (``local``, local contrast
  normalisation), or the log image less its local mean (``log_local``, a single-scale retinex:
  Land & McCann 1971, Jobson et al. 1997). A camera whose gain and offset differ from the
  renders' (exposure, auto-gain, another sensor) changes ``a * I + b``; the first two forms map
  ``a * I + b`` and ``I`` to the same input for every a > 0 (``local`` also for a and b that
  vary smoothly across the image), up to the std floor ``eps``. ``log_local`` removes a gain
  field a(u, v) that varies smoothly across the image (light that changes across a room, a
  lens's fall-off): log(a I) = log a + log I, and log a is its own local mean; it keeps the
  edges of a shadow, which no smooth normalisation can remove.
* :class:`SpatialSoftmax`: expected image coordinates of each channel's softmax over the feature
  map (Levine et al., *End-to-End Training of Deep Visuomotor Policies*, JMLR 2016): two numbers
  a channel that say *where* a feature is, without a dense layer over every cell.

All are plain torch operations, so the exported ONNX graph computes them too.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F


def gaussian_taps(sigma_px: float) -> tuple[torch.Tensor, int]:
    """The 1-D Gaussian (2r+1,) float64 of ``sigma_px`` with r = ceil(3 sigma), summing to 1,
    and its radius r (0 and the single tap 1 for sigma 0)."""
    radius = int(math.ceil(3 * sigma_px)) if sigma_px > 0 else 0
    x = torch.arange(-radius, radius + 1, dtype=torch.float64)
    g = torch.exp(-0.5 * (x / max(sigma_px, 1e-12)) ** 2)
    return g / g.sum(), radius


def gaussian_kernel(sigma_px: float) -> tuple[torch.Tensor, int]:
    """The 2-D Gaussian kernel (1, 1, 2r+1, 2r+1) float32 of :func:`gaussian_taps` (g g^T),
    summing to 1, and its radius r."""
    g, radius = gaussian_taps(sigma_px)
    g = g.to(torch.float32)
    return (g[:, None] * g[None, :])[None, None].clone(), radius


class GaussianSmoothing:
    """The Gaussian of :func:`gaussian_kernel` with edges replicated, as two matrix products:
    ``A_H @ x @ A_W^T`` for images (..., H, W), where A_n (n, n) holds each output pixel's taps
    with the taps that fall outside the image moved to the edge pixel (replication). The same
    numbers as a padded separable convolution, but one GEMM each: at batch 1 in ONNX Runtime
    20 us for sigma 3 px at 64 x 64 against 47 us for the two 1-D convolutions; the whole
    policy with a 3 px low-pass 0.056 ms against 0.52 ms with the 19 x 19 convolution
    (``docs/learning.md``). The matrices are built once per size, dtype and device (they are
    not saved: they follow from sigma)."""

    def __init__(self, sigma_px: float) -> None:
        self.taps, self.radius = gaussian_taps(sigma_px)
        self._matrices: dict[tuple[int, torch.dtype, torch.device], torch.Tensor] = {}

    def matrix(self, n: int, dtype: torch.dtype = torch.float32,
               device: torch.device | str = "cpu") -> torch.Tensor:
        """A_n (n, n): row i holds the taps around pixel i, the outside ones on the edges.

        Built in numpy, not by torch operations: a policy exported before its first forward
        pass (a fresh module, e.g. loaded from its file) would otherwise trace the matrix's
        construction into the ONNX graph (ScatterElements and friends at every call: 0.15 ms
        per action instead of 0.05); from a numpy array the tracer takes it as a constant."""
        key = (n, dtype, torch.device(device))
        if key not in self._matrices:
            r, i = self.radius, np.arange(n)
            a = np.zeros((n, n))
            for k, tap in zip(range(-r, r + 1), self.taps.numpy(), strict=True):
                a[i, np.clip(i + k, 0, n - 1)] += tap  # one column per row for each offset
            m = torch.from_numpy(a.astype(np.float32) if dtype == torch.float32 else a)
            self._matrices[key] = m.to(dtype=dtype, device=device)
        return self._matrices[key]

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        a_h = self.matrix(x.shape[-2], x.dtype, x.device)
        a_w = self.matrix(x.shape[-1], x.dtype, x.device)
        return a_h @ x @ a_w.T


class GaussianBlur(nn.Module):
    """A fixed (not trained) Gaussian low-pass of single-channel images (B, 1, H, W), edges
    replicated (:class:`GaussianSmoothing`); the identity for sigma 0. Nothing of it is saved:
    it follows from the config, and is part of the exported ONNX graph."""

    def __init__(self, sigma_px: float) -> None:
        super().__init__()
        self.sigma_px = float(sigma_px)
        self.smooth = GaussianSmoothing(self.sigma_px)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        if self.smooth.radius == 0:
            return image
        return self.smooth(image)


#: grey levels added before the log of ``log_local``: the log of a dark pixel's shot and read
#: noise would otherwise dominate (at 8 levels a pixel of 8 +- 2 varies by +-0.12 in log, as
#: much as a 12 % change of light).
LOG_OFFSET = 8.0


class ImageStandardize(nn.Module):
    """(x - mean) / sqrt(var + eps^2) of each image (B, 1, H, W), float grey levels in.

    ``mode="per_image"``: mean and variance over the whole image. ``mode="local"``: over a
    Gaussian window of ``sigma_px`` around each pixel (edges replicated). ``mode="log_local"``:
    y = log(x + LOG_OFFSET) less its Gaussian local mean (sigma ``sigma_px``, edges
    replicated), then y by its own mean and std over the image (``eps`` in log units / 255).
    ``eps`` [grey levels] keeps a flat image (or a flat window) finite: it maps to zeros.

    ``centre`` (``log_local``): subtract the log image's own mean before its local mean, as
    training does (fewer digits cancel in float32). The local mean of a constant is that
    constant, so the output is the same without it up to float32 rounding; the deployed graph
    (:class:`tubeaug.learning.deployment.inference.FoldedPolicy`) leaves it out: two of its
    ~25 ONNX nodes, 6 % of the band-pass policy's time per call through ``OnnxPolicy``
    (``docs/learning.md``).
    """

    def __init__(self, mode: str, sigma_px: float, eps: float, centre: bool = True) -> None:
        super().__init__()
        self.mode = mode
        self.eps2 = float(eps) ** 2
        self.centre = centre
        self._local_mean = GaussianSmoothing(float(sigma_px) if mode != "per_image" else 0.0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.mode == "log_local":
            y = torch.log(x + LOG_OFFSET)
            if self.centre:
                y = y - y.mean(dim=(-2, -1), keepdim=True)
            return F.instance_norm(y - self._local_mean(y), eps=self.eps2 / 255.0 ** 2)
        if self.mode != "local":
            # the same formula as one fused kernel, exported as ONNX InstanceNormalization (one
            # node instead of seven: 7 % of the deployed policy's latency, docs/learning.md)
            return F.instance_norm(x, eps=self.eps2)
        # the local statistics of the image less its own mean (the same values: the local mean
        # of a constant is that constant): a flat image is exactly zero, and E[x^2] - mean^2
        # does not cancel digits of the grey level
        x = x - x.mean(dim=(-2, -1), keepdim=True)
        mean = self._local_mean(x)
        var = (self._local_mean(x * x) - mean * mean).clamp_min(0.0)
        return (x - mean) * torch.rsqrt(var + self.eps2)


class SpatialSoftmax(nn.Module):
    """Feature maps (B, C, H, W) -> expected coordinates (B, 2C) in [-1, 1]: for each channel,
    sum over pixels of softmax(features / T) times the pixel's (x, y), x left to right and y top
    to bottom; T a trained temperature (one for all channels, started at 1)."""

    grid: torch.Tensor

    def __init__(self, height: int, width: int) -> None:
        super().__init__()
        ys, xs = torch.meshgrid(torch.linspace(-1.0, 1.0, height),
                                torch.linspace(-1.0, 1.0, width), indexing="ij")
        self.register_buffer("grid", torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=1),
                             persistent=False)  # (H*W, 2), derived from the shape
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        b, c = features.shape[0], features.shape[1]
        logits = features.flatten(2) * torch.exp(-self.log_temperature)
        weights = torch.softmax(logits, dim=2)  # (B, C, H*W)
        return torch.matmul(weights, self.grid.to(weights.dtype)).reshape(b, 2 * c)
