"""The vehicle's camera from a flight log: the log's calibration on the job's camera model.

The lens (size, K, distortion) is the log's ``camera_info``, or a calibration file in the
camera file's layout (:mod:`tubeaug.vision.camera.model`, the ROS ``camera_calibration_parsers``
layout) when one is given, which then also gives the sensor and the mounting. Without a
calibration file the sensor block (exposure, noise, latency) and the mounting T_BC come from
the job's own camera file (``camera_model.file``): ``camera_info`` holds no extrinsics and no
photometric model, and the simulated room's evaluation needs both.
"""

from __future__ import annotations

import dataclasses

from tubeaug.errors import ConfigError
from tubeaug.vision.camera.lens import Lens
from tubeaug.vision.camera.model import CameraModel, load_camera


def flight_camera(lens: Lens | None, calibration: str | None, base: CameraModel,
                  topic: str) -> tuple[CameraModel, str]:
    """The vehicle's camera and where its lens came from ("calibration FILE" or
    "camera_info TOPIC").

    Raises:
        ConfigError: neither a ``camera_info`` topic nor a calibration file, or a calibration
            file that is bad or of another image size than the frames (naming the file).
    """
    if calibration is not None:
        try:
            model = load_camera(calibration)
        except ConfigError as err:
            raise ConfigError(f"calibration {calibration}: {err.field}", err.reason) from err
        if lens is not None and (lens.width, lens.height) != (model.lens.width,
                                                              model.lens.height):
            raise ConfigError(f"calibration {calibration}: image_width",
                              f"{model.lens.width} x {model.lens.height}, the log's frames "
                              f"{lens.width} x {lens.height}")
        return model, f"calibration {calibration}"
    if lens is None:
        raise ConfigError(topic, "the log has no camera_info and no calibration file was given "
                          "(--flight.calibration FILE, a camera file in the camera_info layout)")
    return dataclasses.replace(base, lens=lens, name="flight"), f"camera_info {topic}"
