"""The calibrated camera's photometric look on ideal images of the policy's view.

Tube samples are rendered from the reconstruction as ideal pinhole images of the policy's view
(64 x 64): no fall-off towards the corners, no sensor noise, no exposure error, while the
demonstration's own images (and every deployment image) come through the real camera. A user
of a real drone knows the camera's calibration (its file: lens, vignetting, sensor), so the
tube samples can be given the same look, drawn around it (:class:`CameraLook`):

1. Vignetting: each policy pixel's ray angle theta through the policy's pinhole (the policy
   looks along the camera's axis, rectify.py) gives the camera's gain cos(theta)^(4 s), with s
   the file's strength times a factor drawn per image (``vignetting_scale``).
2. Exposure: the product exposure x white rate is set so that the image's mean signal equals
   the auto-exposure target (or the file's fixed exposure) times 2^u, u drawn uniformly in
   +-``exposure_stops`` per image: the error of an exposure loop that lags the scene.
3. Noise: shot and read noise in electrons as the sensor's (sensor.py), with the variance of a
   policy pixel, the mean of ``binning``^2 raw pixels (``PolicyView``'s area resize): variance
   divided by binning^2.
4. Read-out: ADC clipping at full well, the response curve, 8 bits (at analogue gain 1: the
   auto-exposure of a lit room stays within its exposure range).

The image's render grey is linear radiance, as in formation.py. Randomness comes only from the
Generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.lens import ray_angle
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig


@dataclass(frozen=True)
class LookConfig:
    """How far the tube samples' look is drawn around the calibrated camera.

    Attributes:
        exposure_stops: half-width of the uniform exposure error [stops] (>= 0).
        vignetting_scale: (low, high) factors on the file's vignetting strength, drawn
            uniformly per image (0 < low <= high).
    """

    exposure_stops: float = 0.5
    vignetting_scale: tuple[float, float] = (0.75, 1.25)

    def __post_init__(self) -> None:
        e = self.exposure_stops
        require(isinstance(e, (int, float)) and math.isfinite(e) and 0 <= e <= 4,
                "camera_look.exposure_stops", f"must lie in [0, 4], got {e!r}")
        lo, hi = self.vignetting_scale
        require(0 < lo <= hi and math.isfinite(hi), "camera_look.vignetting_scale",
                f"must be 0 < low <= high, got {self.vignetting_scale!r}")


class CameraLook:
    """The camera ``model``'s look on ideal images of ``policy``'s view."""

    def __init__(self, model: CameraModel, policy: CameraConfig, config: LookConfig,
                 binning: int) -> None:
        require(binning >= 1, "binning", f"must be >= 1, got {binning}")
        self.model, self.policy, self.config = model, policy, config
        f = policy.focal_px
        cx, cy = policy.principal_point
        u, v = np.meshgrid(np.arange(policy.width, dtype=float),
                           np.arange(policy.height, dtype=float))
        self.rays = np.stack([(u - cx) / f, (v - cy) / f], axis=-1)
        # cos(theta) of each pixel's ray, once: the gain of strength k is cos^(4 k) of it
        self.cos_theta = np.cos(ray_angle(self.rays))
        self.binning = binning
        self.lut = model.sensor.response_lut()

    def __call__(self, images: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Images (B, H, W) uint8 of the policy's view, seen through the camera."""
        images = np.asarray(images)
        p = self.policy
        require(images.ndim == 3 and images.shape[1:] == (p.height, p.width)
                and images.dtype == np.uint8, "images",
                f"must be (B, {p.height}, {p.width}) uint8, got {images.shape} {images.dtype}")
        s, cfg = self.model.sensor, self.config
        b = len(images)
        lo, hi = cfg.vignetting_scale
        strength = s.vignetting * rng.uniform(lo, hi, b)
        # cos(theta)^(4 k) per image: lens.vignetting_gain's formula on the angles kept above
        gain = self.cos_theta[None] ** (4.0 * strength[:, None, None])
        radiance = images.astype(np.float64) / 255.0 * gain  # fraction of a white surface's rate
        target = s.auto_exposure.target_mean if s.auto_exposure.enabled else None
        stops = rng.uniform(-cfg.exposure_stops, cfg.exposure_stops, b)
        if target is not None:  # electrons of white such that the mean signal is on target
            mean = np.maximum(radiance.mean(axis=(1, 2)), 1e-6)
            white_e = target * s.full_well_e / mean * 2.0 ** stops
        else:
            white_e = s.white_rate_e_per_s * s.exposure_s * s.analog_gain * 2.0 ** stops
        mu = radiance * white_e[:, None, None]
        # the sensor's noise per raw pixel, averaged over binning^2 of them
        var = np.maximum(mu, 0.0) if s.shot_noise != "none" else np.zeros_like(mu)
        var = var + s.read_noise_e ** 2
        e = mu + rng.standard_normal(mu.shape) * np.sqrt(var) / self.binning
        dn = np.clip(np.rint(e * (s.dn_max / s.full_well_e)), 0, s.dn_max).astype(np.intp)
        return np.asarray(self.lut[dn], dtype=np.uint8)
