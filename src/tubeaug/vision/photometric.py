"""A camera whose images differ photometrically from the renders a policy was trained on.

A real camera changes exposure and gain, has its own response curve, blurs and adds noise; a
reconstructed texture is a blend of views. :class:`Photometric` describes such a difference and
:func:`photometric_source` wraps any image source (a renderer's ``render_states``) so that the
policy sees it at deployment: y = clip(255 (gain (x / 255) ** gamma) + offset, blurred, plus
Gaussian noise) — identity at the defaults.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

from tubeaug.errors import require

ImageSource = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Photometric:
    """A photometric camera difference (all off at the defaults).

    Attributes:
        gain: multiplies the normalised intensity (exposure x gain), e.g. 0.7 darker.
        gamma: response curve exponent on the normalised intensity (> 1 darker mid-tones).
        offset: added grey levels (black level) [0..255 scale].
        blur_px: Gaussian blur sigma [px] (defocus, motion).
        noise: standard deviation of additive Gaussian noise [grey levels].
        seed: seed of the noise (the same calls give the same images).
    """

    gain: float = 1.0
    gamma: float = 1.0
    offset: float = 0.0
    blur_px: float = 0.0
    noise: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        require(self.gain > 0, "photometric.gain", f"must be positive, got {self.gain}")
        require(self.gamma > 0, "photometric.gamma", f"must be positive, got {self.gamma}")
        require(self.blur_px >= 0, "photometric.blur_px", "must be >= 0")
        require(self.noise >= 0, "photometric.noise", "must be >= 0")

    @property
    def identity(self) -> bool:
        return (self.gain, self.gamma, self.offset, self.blur_px, self.noise) == (1, 1, 0, 0, 0)

    def apply(self, images: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The images (..., H, W) uint8 as this camera would show them."""
        if self.identity:
            return images
        x = (images.astype(np.float32) / 255.0) ** self.gamma * self.gain * 255.0 + self.offset
        if self.blur_px > 0:
            sigma = (0,) * (x.ndim - 2) + (self.blur_px, self.blur_px)
            x = gaussian_filter(x, sigma=sigma, mode="nearest")
        if self.noise > 0:
            gen = rng if rng is not None else np.random.default_rng(self.seed)
            x = x + gen.normal(0.0, self.noise, x.shape).astype(np.float32)
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def photometric_source(source: ImageSource, camera: Photometric) -> ImageSource:
    """``source`` seen through ``camera`` (the noise stream continues from call to call)."""
    if camera.identity:
        return source
    rng = np.random.default_rng(camera.seed)

    def render(x: np.ndarray) -> np.ndarray:
        return camera.apply(source(x), rng)

    return render
