"""Photometric augmentation during training: each batch's images seen through a random camera.

A remedy for deployment cameras that differ from the renders (exposure, gain, response curve, blur,
noise): a fraction ``p`` of a batch's images get a random gain, gamma and offset, a Gaussian blur
(half of them) and Gaussian noise; the rest stay as rendered, so the clean case keeps its share of
the training signal. The camera model and its formula are :mod:`tubeaug.vision.camera.photometric`'s
(:func:`~tubeaug.vision.camera.photometric.through_camera`, the same as the deployment cameras');
this module draws its parameters per image and supplies torch's blur and noise. Deterministic in
(seed, epoch, step), so a resumed training jitters the same way.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import torch
from torch.nn import functional as F

from tubeaug.errors import require
from tubeaug.vision.camera.photometric import through_camera


@dataclass(frozen=True)
class RegionGain:
    """A smooth random gain field over each jittered image: a ``cells`` x ``cells`` grid of
    independent factors, log-uniform in ``gain``, interpolated bilinearly across the image.

    A reconstruction's texture is baked from a blend of views: one wall comes out darker, a
    corner brighter, than the camera sees it. A single gain per image (which per-image
    standardisation removes anyway) cannot imitate that; a field that varies across the image
    can. Drawn in image space, so it is not tied to a surface from one view to the next.

    Attributes:
        gain: (low, high) factor of each cell.
        cells: side of the grid of independent cells (>= 2: one cell is a global gain).
    """

    gain: tuple[float, float] = (0.75, 1.33)
    cells: int = 3

    def __post_init__(self) -> None:
        lo, hi = self.gain
        require(0 < lo <= hi, "jitter.regions.gain",
                f"needs 0 < low <= high, got {self.gain}")
        require(self.cells >= 2, "jitter.regions.cells",
                f"needs at least a 2 x 2 grid, got {self.cells}")

    def field(self, on: torch.Tensor, size: tuple[int, int],
              generator: torch.Generator) -> torch.Tensor:
        """(B, 1, H, W) factors: the field where ``on`` (B, 1, 1, 1) is 1, else 1."""
        b = on.shape[0]
        lo, hi = (math.log(v) for v in self.gain)
        cells = lo + (hi - lo) * torch.rand(b, 1, self.cells, self.cells, generator=generator)
        log_field = F.interpolate(cells, size=size, mode="bilinear", align_corners=True)
        return torch.exp(on * log_field)


@dataclass(frozen=True)
class LightPatches:
    """Light that changes in patches over each jittered image: a hard-edged shadow, pools of
    light that appear or go, and a lens fall-off other than the calibrated one.

    A room's lamps and sun light the floor in pools and cast shadows with sharp edges; a lamp
    switched off takes its pool away, a shadow cuts one in two, another lens darkens the corners
    more. The smooth fields of :class:`RegionGain` have none of these shapes. Each is drawn in
    image space, as a factor on the image: log factor = a shadow (a half-plane of random
    direction and position, its factor log-uniform in ``shadow``, a penumbra of logistic
    width in ``penumbra_px``) with probability ``p_shadow``, plus ``pools`` Gaussian pools (a
    centre anywhere over the image or just past its edge, a radius in ``pool_radius`` of the
    image's half-side, a peak factor log-uniform in ``pool``: below 1 a pool that went away),
    plus a radial fall-off (the factor at the corners log-uniform in ``falloff``).

    Attributes:
        p_shadow: fraction of the jittered images with a shadow edge.
        shadow: (low, high) factor inside the shadow.
        penumbra_px: (low, high) logistic width of the shadow's edge [px].
        pools: number of pools on each jittered image.
        pool: (low, high) factor at a pool's centre.
        pool_radius: (low, high) standard deviation of a pool, in half image sides.
        falloff: (low, high) factor at the image's corners relative to its centre.
    """

    p_shadow: float = 0.5
    shadow: tuple[float, float] = (0.3, 0.9)
    penumbra_px: tuple[float, float] = (0.5, 4.0)
    pools: int = 2
    pool: tuple[float, float] = (0.4, 2.5)
    pool_radius: tuple[float, float] = (0.15, 0.6)
    falloff: tuple[float, float] = (0.5, 1.1)

    def __post_init__(self) -> None:
        require(0 <= self.p_shadow <= 1, "jitter.patches.p_shadow",
                f"is a fraction, got {self.p_shadow}")
        for name in ("shadow", "penumbra_px", "pool", "pool_radius", "falloff"):
            lo, hi = getattr(self, name)
            require(0 < lo <= hi, f"jitter.patches.{name}", f"needs 0 < low <= high, got "
                                                            f"{(lo, hi)}")
        require(self.pools >= 0, "jitter.patches.pools", f"must be >= 0, got {self.pools}")

    def log_field(self, on: torch.Tensor, size: tuple[int, int],
                  generator: torch.Generator) -> torch.Tensor:
        """(B, 1, H, W) log factors, 0 where ``on`` (B, 1, 1, 1) is 0."""
        b = on.shape[0]
        h, w = size
        v, u = torch.meshgrid(torch.linspace(-1.0, 1.0, h), torch.linspace(-1.0, 1.0, w),
                              indexing="ij")
        u, v = u[None, None], v[None, None]

        def uniform(lo: float, hi: float, n: int = 1) -> torch.Tensor:
            return lo + (hi - lo) * torch.rand(b, n, 1, 1, generator=generator)

        def log_uniform(bounds: tuple[float, float], n: int = 1) -> torch.Tensor:
            return uniform(math.log(bounds[0]), math.log(bounds[1]), n)

        has_shadow = (torch.rand(b, 1, 1, 1, generator=generator) < self.p_shadow).float()
        angle = uniform(0.0, 2 * math.pi)
        cut = uniform(-0.8, 0.8)
        width = uniform(*self.penumbra_px) * 2.0 / max(h, w)  # px -> image coordinates
        side = (u * torch.cos(angle) + v * torch.sin(angle) - cut) / width
        field = has_shadow * torch.sigmoid(side) * log_uniform(self.shadow)
        if self.pools:
            cu, cv = uniform(-1.2, 1.2, self.pools), uniform(-1.2, 1.2, self.pools)
            radius = uniform(*self.pool_radius, self.pools)
            peak = log_uniform(self.pool, self.pools)
            d2 = (u - cu) ** 2 + (v - cv) ** 2
            field = field + (peak * torch.exp(-0.5 * d2 / radius ** 2)).sum(1, keepdim=True)
        field = field + log_uniform(self.falloff) * (u * u + v * v) / 2.0
        return on * field


@dataclass(frozen=True)
class PhotometricJitter:
    """Ranges of the random camera (uniform draws per image).

    Attributes:
        p: fraction of the images jittered.
        gain: (low, high) factor on the normalised intensity.
        gamma: (low, high) exponent of the normalised intensity.
        offset: (low, high) added grey levels.
        blur_px: sigma of the blur applied to half of the jittered images [px].
        noise: largest standard deviation of the additive noise [grey levels].
        regions: a smooth gain field across each jittered image on top of its camera
            (:class:`RegionGain`; None: one gain per image). Its draws follow the others, so
            a jitter without it draws exactly what it did before it existed.
        sharpen: largest amount a of an unsharp mask x + a (x - blur(x)) (the blur's sigma
            ``blur_px``) on the jittered images that are not blurred, a drawn uniformly in
            [0, sharpen] (0: none): a deployment camera sharper than every training image (a
            reconstruction's texture is a blend of views) is then inside the training
            cameras, which a blur alone never makes. Drawn after ``regions``.
        sharpen_px: sigma of the unsharp mask's blur [px] (0: ``blur_px``): the band it lifts.
            A policy whose input is low-passed (``PolicyConfig.input_blur_px``, e.g. 3 px)
            never sees the 1 px band that ``blur_px`` lifts; a mask at its own scale lifts the
            band the policy keeps. Changes no draw.
        patches: shadows, pools of light and another fall-off across each jittered image on
            top of its camera (:class:`LightPatches`; None: none). Drawn last.
    """

    p: float = 0.8
    gain: tuple[float, float] = (0.7, 1.4)
    gamma: tuple[float, float] = (0.7, 1.4)
    offset: tuple[float, float] = (-15.0, 15.0)
    blur_px: float = 1.0
    noise: float = 6.0
    regions: RegionGain | None = None
    sharpen: float = 0.0
    sharpen_px: float = 0.0
    patches: LightPatches | None = None

    def __post_init__(self) -> None:
        require(0 <= self.p <= 1, "jitter.p", f"is a fraction, got {self.p}")
        for name in ("gain", "gamma", "offset"):
            lo, hi = getattr(self, name)
            require(lo <= hi, f"jitter.{name}", f"needs low <= high, got {(lo, hi)}")
        require(self.gain[0] > 0 and self.gamma[0] > 0, "jitter.gain",
                "gain and gamma must be positive")
        require(self.blur_px >= 0 and self.noise >= 0, "jitter.blur_px",
                "blur and noise must be >= 0")
        require(self.sharpen >= 0 and (self.sharpen == 0 or self.blur_px > 0), "jitter.sharpen",
                f"must be >= 0, and needs blur_px > 0 (its mask's blur), got {self.sharpen}")
        require(math.isfinite(self.sharpen_px) and 0 <= self.sharpen_px <= 12,
                "jitter.sharpen_px", f"must lie in [0, 12] px, got {self.sharpen_px}")

    def sample(self, b: int, generator: torch.Generator,
               size: tuple[int, int] | None = None) -> CameraDraws:
        """The cameras of a batch of ``b`` images, drawn from ``generator`` in a fixed order;
        ``size`` (H, W): the images' (needed with ``regions``, whose gain is then (B, 1, H, W))."""

        def uniform(lo: float, hi: float) -> torch.Tensor:
            return lo + (hi - lo) * torch.rand(b, 1, 1, 1, generator=generator)

        on = (torch.rand(b, 1, 1, 1, generator=generator) < self.p).to(torch.float32)
        gamma = 1 + on * (uniform(*self.gamma) - 1)
        gain = 1 + on * (uniform(*self.gain) - 1)
        offset = on * uniform(*self.offset)
        blurred = (on * (torch.rand(b, 1, 1, 1, generator=generator) < 0.5).to(torch.float32)
                   if self.blur_px > 0 else None)
        noise = on * uniform(0.0, self.noise) if self.noise > 0 else None
        if self.regions is not None:
            require(size is not None, "jitter.regions", "needs the images' size")
            assert size is not None
            gain = gain * self.regions.field(on, size, generator)
        sharp = None
        if self.sharpen > 0:
            assert blurred is not None
            sharp = (on - blurred) * uniform(0.0, self.sharpen)
        if self.patches is not None:
            require(size is not None, "jitter.patches", "needs the images' size")
            assert size is not None
            gain = gain * torch.exp(self.patches.log_field(on, size, generator))
        return CameraDraws(gain, gamma, offset, blurred, noise, sharp)

    def apply(self, images: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """``images`` (B, 1, H, W) uint8 through random cameras (a new uint8 tensor)."""
        draws = self.sample(images.shape[0], generator, (images.shape[-2], images.shape[-1]))
        return through_camera(images, draws.gain, draws.gamma, draws.offset,
                              _TorchOps(self.blur_px, draws, generator,
                                        self.sharpen_px or self.blur_px))


@dataclass(frozen=True)
class CameraDraws:
    """The random cameras of one batch, one per image; each tensor (B, 1, 1, 1) float32.

    Attributes:
        gain: factor on the normalised intensity (1 where the image is not jittered); with a
            region gain (B, 1, H, W).
        gamma: exponent of the normalised intensity (1 where not jittered).
        offset: added grey levels (0 where not jittered).
        blurred: 1 where the image is blurred, else 0; None when the jitter has no blur.
        noise: standard deviation of the additive noise [grey levels]; None without noise.
        sharpen: the unsharp mask's amount (0 where not sharpened); None without sharpening.
    """

    gain: torch.Tensor
    gamma: torch.Tensor
    offset: torch.Tensor
    blurred: torch.Tensor | None
    noise: torch.Tensor | None
    sharpen: torch.Tensor | None = None


@functools.lru_cache(maxsize=16)
def blur_matrix(sigma_px: float, n: int) -> torch.Tensor:
    """(n, n) float32 matrix B of the 1-D Gaussian blur of sigma ``sigma_px`` (kernel radius
    ceil(3 sigma), normalised) along an axis of ``n`` pixels, edges replicated: row i holds
    the weights of the pixels that blur pixel i, a weight that falls beyond an edge added to
    the edge pixel. The 2-D blur of an image X is B_rows X B_cols^T (the separable kernel as
    two matrix products: the same filter as a convolution of the replicate-padded image with
    the 2-D kernel, to float rounding, at a fraction of its cost for single-channel images).
    Built once per (sigma, n) and shared by every batch: callers must not change it in place."""
    r = math.ceil(3 * sigma_px)
    t = torch.arange(-r, r + 1, dtype=torch.float64)
    k = torch.exp(-0.5 * (t / sigma_px) ** 2)
    k = k / k.sum()
    cols = (torch.arange(n)[:, None] + torch.arange(-r, r + 1)[None, :]).clamp(0, n - 1)
    b = torch.zeros(n, n, dtype=torch.float64)
    b.scatter_add_(1, cols, k.expand(n, -1).contiguous())
    return b.to(torch.float32)


@dataclass(frozen=True)
class _TorchOps:
    """torch's part of the camera model for one batch of drawn cameras."""

    blur_px: float
    draws: CameraDraws
    generator: torch.Generator
    sharpen_px: float = 0.0  # the unsharp mask's sigma (0: blur_px)

    def to_float(self, images: torch.Tensor) -> torch.Tensor:
        return images.to(torch.float32)

    def blur(self, x: torch.Tensor) -> torch.Tensor:
        if self.draws.blurred is None:
            return x
        rows = blur_matrix(self.blur_px, x.shape[-2])
        cols = blur_matrix(self.blur_px, x.shape[-1])
        which = self.draws.blurred
        if self.draws.sharpen is None:
            # only the images drawn blurred (a blend with weights 0 and 1 is exactly this):
            # 9x faster for a batch of 32 of which 40 % are blurred
            picked = which.flatten().nonzero().flatten()
            out = x.clone()
            out[picked] = torch.matmul(rows, torch.matmul(x[picked], cols.T))
            return out
        # the unsharp mask on the others needs every image's blur
        blurred = torch.matmul(rows, torch.matmul(x, cols.T))
        out = which * blurred + (1 - which) * x
        if self.sharpen_px and self.sharpen_px != self.blur_px:
            rows = blur_matrix(self.sharpen_px, x.shape[-2])
            cols = blur_matrix(self.sharpen_px, x.shape[-1])
            blurred = torch.matmul(rows, torch.matmul(x, cols.T))
        return out + self.draws.sharpen * (x - blurred)

    def add_noise(self, x: torch.Tensor) -> torch.Tensor:
        if self.draws.noise is None:
            return x
        return x + self.draws.noise * torch.randn(x.shape, generator=self.generator)

    def quantise(self, x: torch.Tensor) -> torch.Tensor:
        return x.round().clamp(0, 255).to(torch.uint8)
