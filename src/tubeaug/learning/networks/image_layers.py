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

import torch
from torch import nn
from torch.nn import functional as F


def gaussian_kernel(sigma_px: float) -> tuple[torch.Tensor, int]:
    """A separable-by-construction 2-D Gaussian kernel (1, 1, 2r+1, 2r+1) of ``sigma_px`` with
    r = ceil(3 sigma), summing to 1, and its radius r (0 and a 1 x 1 identity for sigma 0)."""
    radius = int(math.ceil(3 * sigma_px)) if sigma_px > 0 else 0
    x = torch.arange(-radius, radius + 1, dtype=torch.float64)
    g = torch.exp(-0.5 * (x / max(sigma_px, 1e-12)) ** 2)
    g = (g / g.sum()).to(torch.float32)
    return (g[:, None] * g[None, :])[None, None].clone(), radius


class GaussianBlur(nn.Module):
    """A fixed (not trained) Gaussian low-pass of single-channel images (B, 1, H, W), edges
    replicated; the identity for sigma 0. Its kernel is rebuilt from the config (a buffer that
    is not saved) and is part of the exported ONNX graph."""

    kernel: torch.Tensor

    def __init__(self, sigma_px: float) -> None:
        super().__init__()
        self.sigma_px = float(sigma_px)
        kernel, self.radius = gaussian_kernel(self.sigma_px)
        self.register_buffer("kernel", kernel, persistent=False)  # derived from the config

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        if self.radius == 0:
            return image
        r = self.radius
        padded = F.pad(image, (r, r, r, r), mode="replicate")
        return F.conv2d(padded, self.kernel.to(padded.dtype))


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
    """

    row: torch.Tensor
    column: torch.Tensor

    def __init__(self, mode: str, sigma_px: float, eps: float) -> None:
        super().__init__()
        self.mode = mode
        self.eps2 = float(eps) ** 2
        kernel, self.radius = gaussian_kernel(float(sigma_px) if mode != "per_image" else 0.0)
        g = kernel[0, 0, self.radius]  # the 1-D Gaussian (2r+1,): the 2-D kernel is g g^T
        g = g / g.sum()
        self.register_buffer("row", g.reshape(1, 1, 1, -1).clone(), persistent=False)
        self.register_buffer("column", g.reshape(1, 1, -1, 1).clone(), persistent=False)

    def _local_mean(self, x: torch.Tensor) -> torch.Tensor:
        r = self.radius  # separable: a row pass, then a column pass
        x = F.conv2d(F.pad(x, (r, r, 0, 0), mode="replicate"), self.row.to(x.dtype))
        return F.conv2d(F.pad(x, (0, 0, r, r), mode="replicate"), self.column.to(x.dtype))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.mode == "log_local":
            y = torch.log(x + LOG_OFFSET)
            return F.instance_norm(y - self._local_mean(y), eps=self.eps2 / 255.0 ** 2)
        if self.mode != "local":
            # the same formula as one fused kernel, exported as ONNX InstanceNormalization (one
            # node instead of seven: 7 % of the deployed policy's latency, docs/learning.md)
            return F.instance_norm(x, eps=self.eps2)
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
