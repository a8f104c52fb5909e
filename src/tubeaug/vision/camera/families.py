"""Deployment camera-setting families: the vehicle's calibrated camera changed one way.

Each family maps a camera model and a level (1 or 2) to the camera a deployment flies with,
while the policy was trained through the calibrated one (its files say which,
``PolicyNet.camera``). The levels are changes a drone engineer meets in the field:

* ``exposure_up`` / ``exposure_down``: the auto-exposure's target (or, without the loop, the
  fixed exposure) 0.5 / 1 stop brighter or darker (an exposure-compensation setting, a firmware's
  other default).
* ``vignetting``: the fall-off's strength raised by 0.25 / 0.5 (another lens of the same focal
  length, a cheaper M12 lens).
* ``defocus``: the lens out of focus, a Gaussian of sigma 1.5 / 3 sensor pixels (a loosened
  focus ring, a warm lens).
* ``latency``: 50 / 100 ms more capture-to-command latency (another driver, a busy computer).
* ``mounting``: the camera tilted 1.5 / 3 deg about its x axis (forwards) against its calibrated
  mounting (a bent mount after a crash), never re-calibrated.
* ``compression``: JPEG at quality 70 / 40 (a video link instead of the raw stream).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import Matrix4

LEVELS = (1, 2)


def _level(level: int, family: str) -> int:
    require(level in LEVELS, "levels", f"camera family {family} has levels 1 and 2, got {level!r}")
    return int(level)


def _exposure(model: CameraModel, stops: float) -> CameraModel:
    s = model.sensor
    if s.auto_exposure.enabled:
        target = min(0.95, s.auto_exposure.target_mean * 2.0 ** stops)
        ae = dataclasses.replace(s.auto_exposure, target_mean=target)
        return dataclasses.replace(model, sensor=dataclasses.replace(s, auto_exposure=ae))
    return dataclasses.replace(model, sensor=dataclasses.replace(
        s, exposure_s=s.exposure_s * 2.0 ** stops))


def exposure_up(model: CameraModel, level: int) -> CameraModel:
    return _exposure(model, 0.5 * _level(level, "exposure_up"))


def exposure_down(model: CameraModel, level: int) -> CameraModel:
    return _exposure(model, -0.5 * _level(level, "exposure_down"))


def vignetting(model: CameraModel, level: int) -> CameraModel:
    s = model.sensor
    return dataclasses.replace(model, sensor=dataclasses.replace(
        s, vignetting=s.vignetting + 0.25 * _level(level, "vignetting")))


def defocus(model: CameraModel, level: int) -> CameraModel:
    s = model.sensor
    return dataclasses.replace(model, sensor=dataclasses.replace(
        s, defocus_px=s.defocus_px + 1.5 * _level(level, "defocus")))


def latency(model: CameraModel, level: int) -> CameraModel:
    s = model.sensor
    return dataclasses.replace(model, sensor=dataclasses.replace(
        s, latency_s=s.latency_s + 0.05 * _level(level, "latency")))


def mounting(model: CameraModel, level: int) -> CameraModel:
    a = math.radians(1.5 * _level(level, "mounting"))
    rot = np.eye(4)
    rot[1:3, 1:3] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
    t: Matrix4 = tuple(tuple(float(v) for v in row)  # type: ignore[assignment]
                       for row in np.asarray(model.T_BC, float) @ rot)
    return dataclasses.replace(model, T_BC=t)


def compression(model: CameraModel, level: int) -> CameraModel:
    quality = {1: 70, 2: 40}[_level(level, "compression")]
    return dataclasses.replace(model, sensor=dataclasses.replace(model.sensor,
                                                                 jpeg_quality=quality))


#: family name -> (calibrated camera, level) -> the deployment's camera
CAMERA_FAMILIES: dict[str, Callable[[CameraModel, int], CameraModel]] = {
    "exposure_up": exposure_up, "exposure_down": exposure_down, "vignetting": vignetting,
    "defocus": defocus, "latency": latency, "mounting": mounting, "compression": compression,
}
