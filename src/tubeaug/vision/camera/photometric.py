"""The photometric camera model: how a real camera's grey levels differ from the renders.

A real camera changes exposure and gain, has its own response curve, blurs and adds noise; a
reconstructed texture is a blend of views. One model describes such a camera, on grey levels
x, y in [0, 255]:

    y = quantise(noise(blur(255 gain (x / 255) ** gamma + offset)))

with ``gain`` a factor on the normalised intensity (exposure x gain), ``gamma`` the response
curve's exponent (> 1 darker mid-tones), ``offset`` the added black level [grey levels], a
Gaussian ``blur`` of sigma ``blur_px`` [px], additive Gaussian ``noise`` of standard deviation
``noise`` [grey levels], and ``quantise`` rounding half to even, clipping to [0, 255] and storing
uint8. Identity at gain = gamma = 1, offset = blur = noise = 0.

:func:`through_camera` is that formula, written once for any array type; the blur, the noise and
the quantisation come from a :class:`CameraOps` of the array library. Two uses:

* :class:`Photometric`: one fixed camera (numpy), the deployment camera of a policy;
  :func:`photometric_source` wraps an :data:`~tubeaug.vision.camera.pinhole.ImageSource` (a
  renderer's ``render_states``) so that the policy sees through it. Blur: scipy's Gaussian
  filter (truncated at 4 sigma, edges repeated); noise: the camera's numpy Generator.
* :class:`tubeaug.learning.training.jitter.PhotometricJitter`: a random camera per image of a
  training batch (torch), the remedy trained for such deployment cameras. Blur: a 3-sigma separable
  kernel, edges repeated, on the images drawn for it; noise: the batch's torch Generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

import numpy as np
from scipy.ndimage import gaussian_filter

from tubeaug.errors import require
from tubeaug.vision.camera.pinhole import ImageSource

A = TypeVar("A")


class CameraOps(Protocol[A]):
    """The array library's part of the model: conversion, blur, noise, quantisation."""

    def to_float(self, images: A) -> A:
        """Images (..., H, W) uint8 as float32 grey levels."""
        ...

    def blur(self, x: A) -> A:
        """``x`` (..., H, W) float32 blurred by the camera's Gaussian (or unchanged)."""
        ...

    def add_noise(self, x: A) -> A:
        """``x`` plus the camera's Gaussian noise [grey levels] (or unchanged)."""
        ...

    def quantise(self, x: A) -> A:
        """``x`` rounded half to even, clipped to [0, 255], as uint8."""
        ...


def through_camera(images: A, gain: A | float, gamma: A | float, offset: A | float,
                   ops: CameraOps[A]) -> A:
    """``images`` (..., H, W) uint8 as the camera of the module docstring shows them (uint8).

    Args:
        images: the rendered images.
        gain: factor on the normalised intensity, a number or an array broadcasting with the
            images (one per image).
        gamma: exponent of the normalised intensity, likewise.
        offset: added grey levels, likewise.
        ops: blur, noise and quantisation of the array library.
    """
    x: Any = ops.to_float(images)
    x = (x / 255.0) ** gamma * gain * 255.0 + offset
    return ops.quantise(ops.add_noise(ops.blur(x)))


@dataclass(frozen=True)
class Photometric:
    """A fixed photometric camera (all off at the defaults); the parameters of the model.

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
        """Whether this camera shows the renders unchanged."""
        return (self.gain, self.gamma, self.offset, self.blur_px, self.noise) == (1, 1, 0, 0, 0)

    def apply(self, images: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The images (..., H, W) uint8 as this camera would show them.

        Args:
            images: rendered images.
            rng: source of the noise (default: a new Generator seeded with ``seed``).
        """
        if self.identity:
            return images
        gen = rng if rng is not None else np.random.default_rng(self.seed)
        return through_camera(images, self.gain, self.gamma, self.offset,
                              _NumpyOps(self.blur_px, self.noise, gen))


@dataclass(frozen=True)
class _NumpyOps:
    """numpy's part of the model for one fixed camera."""

    blur_px: float
    noise: float
    rng: np.random.Generator

    def to_float(self, images: np.ndarray) -> np.ndarray:
        return images.astype(np.float32)

    def blur(self, x: np.ndarray) -> np.ndarray:
        if self.blur_px <= 0:
            return x
        sigma = (0,) * (x.ndim - 2) + (self.blur_px, self.blur_px)
        out: np.ndarray = gaussian_filter(x, sigma=sigma, mode="nearest")
        return out

    def add_noise(self, x: np.ndarray) -> np.ndarray:
        if self.noise <= 0:
            return x
        return x + self.rng.normal(0.0, self.noise, x.shape).astype(np.float32)

    def quantise(self, x: np.ndarray) -> np.ndarray:
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def photometric_source(source: ImageSource, camera: Photometric) -> ImageSource:
    """``source`` seen through ``camera`` (the noise stream continues from call to call)."""
    if camera.identity:
        return source
    rng = np.random.default_rng(camera.seed)

    def render(x: np.ndarray) -> np.ndarray:
        return camera.apply(source(x), rng)

    return render
