"""Locally unique, non-periodic grayscale textures built from the photographs in scikit-image.

A texture is a mosaic: soft-edged, irregular patches cut from randomly chosen photographs
(grass, gravel, brick, the moon's surface, and object photos such as coins, a clock, a page of
text), each rotated by a random angle, scaled by a random factor and given a random brightness and
contrast, alpha-blended one over the other until every point is covered several times; a
low-frequency brightness and gain field (a Gaussian-smoothed random field, ~1.5 m scale) is laid
on top so that even regions made of the same photograph differ. Everything is drawn from one
``numpy.random.Generator``, so the texture is a deterministic function of the seed. No region
repeats, so a small view of the floor identifies where it was taken, which a periodic pattern
(a checkerboard) would not.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from tubeaug.errors import ConfigError, require

#: Photographs used, with relative weights: surface textures dominate, object photos add
#: large distinctive landmarks. Names are ``skimage.data`` functions that ship with the wheel.
PHOTO_WEIGHTS: dict[str, float] = {
    "grass": 3.0,
    "gravel": 3.0,
    "brick": 2.0,
    "moon": 2.0,
    "camera": 1.0,
    "coins": 1.0,
    "coffee": 1.0,
    "chelsea": 1.0,
    "astronaut": 1.0,
    "rocket": 1.0,
    "clock": 1.0,
    "text": 0.5,
    "page": 0.5,
    "cell": 0.5,
    "hubble_deep_field": 0.5,
    "immunohistochemistry": 1.0,
}


@dataclass(frozen=True)
class MosaicConfig:
    """Parameters of a mosaic texture (lengths in metres of the textured surface).

    Attributes:
        patch_min_m: smallest patch diameter [m].
        patch_max_m: largest patch diameter [m].
        coverage: mean number of patches covering a point.
        zoom_range: photograph pixels per texture pixel, (min, max), drawn log-uniformly.
        contrast_range: standard deviation of a patch's intensity in [0, 1] units, (min, max).
        low_freq_m: length scale of the brightness/gain field [m].
        low_freq_amplitude: standard deviation of the brightness offset (gain: twice this).
    """

    patch_min_m: float = 0.25
    patch_max_m: float = 1.1
    coverage: float = 4.0
    zoom_range: tuple[float, float] = (0.5, 3.0)
    contrast_range: tuple[float, float] = (0.10, 0.22)
    low_freq_m: float = 1.5
    low_freq_amplitude: float = 0.22

    def __post_init__(self) -> None:
        require(0 < self.patch_min_m <= self.patch_max_m, "world.mosaic.patch_min_m",
                "must satisfy 0 < patch_min_m <= patch_max_m")
        require(self.coverage > 0, "world.mosaic.coverage", "must be positive")
        require(0 < self.zoom_range[0] <= self.zoom_range[1], "world.mosaic.zoom_range",
                "must be an increasing pair of positive numbers")
        require(0 < self.contrast_range[0] <= self.contrast_range[1],
                "world.mosaic.contrast_range", "must be an increasing pair of positive numbers")
        require(self.low_freq_m > 0, "world.mosaic.low_freq_m", "must be positive")


@functools.lru_cache(maxsize=1)
def load_photos() -> tuple[tuple[str, np.ndarray], ...]:
    """The photographs of :data:`PHOTO_WEIGHTS` that load offline, as float32 grey in [0, 1]."""
    import skimage.data
    from skimage.color import rgb2gray

    photos = []
    for name in PHOTO_WEIGHTS:
        try:
            img = np.asarray(getattr(skimage.data, name)())
        except Exception:  # a photo that needs a download in this scikit-image version
            continue
        if img.ndim == 3:
            img = rgb2gray(img[..., :3])
        img = img.astype(np.float32)
        if img.max() > 1.0:
            img = img / 255.0
        photos.append((name, img))
    if len(photos) < 3:
        raise ConfigError("world.texture", "fewer than 3 scikit-image photographs load offline; "
                          "reinstall scikit-image (its wheel ships them)")
    return tuple(photos)


def smooth_field(shape: tuple[int, int], sigma_px: float, rng: np.random.Generator) -> np.ndarray:
    """A zero-mean, unit-variance Gaussian random field (H, W) with correlation length sigma_px."""
    # Draw on a coarse grid and upsample: same statistics, far cheaper than a wide filter.
    step = max(1, int(sigma_px / 4))
    coarse_shape = (shape[0] // step + 3, shape[1] // step + 3)
    coarse = ndimage.gaussian_filter(rng.standard_normal(coarse_shape), sigma_px / step,
                                     mode="wrap")
    rows = np.arange(shape[0]) / step + 1.0
    cols = np.arange(shape[1]) / step + 1.0
    field = ndimage.map_coordinates(coarse, np.meshgrid(rows, cols, indexing="ij"), order=3)
    return ((field - field.mean()) / (field.std() + 1e-12)).astype(np.float32)


def _patch(photo: np.ndarray, d_px: int, rng: np.random.Generator, cfg: MosaicConfig
           ) -> tuple[np.ndarray, np.ndarray]:
    """One rotated, scaled patch (d, d) of ``photo`` and its soft irregular alpha mask (d, d)."""
    zoom = float(np.exp(rng.uniform(*np.log(cfg.zoom_range))))
    angle = rng.uniform(0.0, 2.0 * np.pi)
    c, s = np.cos(angle), np.sin(angle)
    r = np.arange(d_px, dtype=np.float32) - (d_px - 1) / 2.0
    yy, xx = np.meshgrid(r, r, indexing="ij")
    half = min(photo.shape) / 2.0 - 1.0
    reach = min(zoom * d_px / np.sqrt(2.0), half)
    center = [rng.uniform(reach, photo.shape[k] - 1 - reach) if photo.shape[k] - 1 > 2 * reach
              else (photo.shape[k] - 1) / 2.0 for k in range(2)]
    src_r = center[0] + zoom * (c * yy - s * xx)
    src_c = center[1] + zoom * (s * yy + c * xx)
    patch = ndimage.map_coordinates(photo, [src_r, src_c], order=1, mode="reflect")
    patch = (patch - patch.mean()) / (patch.std() + 1e-6)
    patch = patch * rng.uniform(*cfg.contrast_range) + rng.uniform(0.3, 0.7)
    if rng.random() < 0.25:
        patch = 1.0 - patch
    # Irregular outline: a radius modulated by a few random harmonics, feathered edge.
    theta = np.arctan2(yy, xx)
    radius = np.ones_like(theta)
    for k in (2, 3, 5):
        radius += rng.uniform(0.0, 0.35 / k) * np.cos(k * theta + rng.uniform(0, 2 * np.pi))
    radius *= d_px / 2.0 / radius.max()
    feather = max(1.0, 0.1 * d_px)
    alpha = np.clip((radius - np.hypot(yy, xx)) / feather, 0.0, 1.0)
    return patch.astype(np.float32), alpha.astype(np.float32)


def mosaic(shape: tuple[int, int], texels_per_m: float, rng: np.random.Generator,
           cfg: MosaicConfig = MosaicConfig()) -> np.ndarray:
    """A mosaic texture (H, W) uint8 in [8, 240] (pure white is kept for "no surface").

    Args:
        shape: (H, W) in texels.
        texels_per_m: texture resolution on the surface [texels/m].
        rng: source of randomness; the texture is a deterministic function of its state.
        cfg: patch statistics.
    """
    h, w = shape
    require(h > 0 and w > 0, "world.texture", f"texture shape must be positive, got {shape}")
    photos = load_photos()
    weights = np.array([PHOTO_WEIGHTS[name] for name, _ in photos])
    weights /= weights.sum()
    d_mean = 0.5 * (cfg.patch_min_m + cfg.patch_max_m) * texels_per_m
    n_patches = max(1, int(np.ceil(cfg.coverage * h * w / (np.pi / 4.0 * 0.8 * d_mean**2))))
    canvas: np.ndarray = np.full((h, w), 0.5, dtype=np.float32)  # float64 after the low-freq pass
    for _ in range(n_patches):
        _, photo = photos[rng.choice(len(photos), p=weights)]
        d_px = max(4, int(rng.uniform(cfg.patch_min_m, cfg.patch_max_m) * texels_per_m))
        patch, alpha = _patch(photo, d_px, rng, cfg)
        r0 = int(rng.integers(-d_px // 2, h - d_px // 2))
        c0 = int(rng.integers(-d_px // 2, w - d_px // 2))
        rs, cs = slice(max(r0, 0), min(r0 + d_px, h)), slice(max(c0, 0), min(c0 + d_px, w))
        ps = (slice(rs.start - r0, rs.stop - r0), slice(cs.start - c0, cs.stop - c0))
        a = alpha[ps]
        canvas[rs, cs] = canvas[rs, cs] * (1.0 - a) + patch[ps] * a
    sigma = cfg.low_freq_m * texels_per_m
    gain = 1.0 + 2.0 * cfg.low_freq_amplitude * smooth_field(shape, sigma, rng)
    offset = cfg.low_freq_amplitude * smooth_field(shape, sigma, rng)
    canvas = (canvas - 0.5) * np.clip(gain, 0.3, None) + 0.5 + offset
    lo, hi = np.percentile(canvas, [0.5, 99.5])
    canvas = (canvas - lo) / max(hi - lo, 1e-6)
    return np.clip(8.0 + canvas * 232.0, 8.0, 240.0).round().astype(np.uint8)
