"""The camera file: ROS ``sensor_msgs/CameraInfo`` / OpenCV intrinsics plus a ``sensor:`` block.

The layout is that of ``camera_calibration_parsers`` (what ROS's calibrator writes and
``camera_info_manager`` reads)::

    image_width: 320
    image_height: 240
    camera_name: downward
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob            # or rational_polynomial, equidistant
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
    projection_matrix: {rows: 3, cols: 4, data: [...]}
    sensor: {exposure_s: ..., ...}          # SensorConfig's fields, auto_exposure a sub-block
    mounting: {T_BC: [16 numbers, rows], near: 0.01, far: 10.0}
    render_oversample: 1.0

A monocular camera: ``rectification_matrix`` must be the identity when given;
``projection_matrix`` is written as [K | 0] for ROS tools and ignored when read (the policy's
view is defined by its own pinhole, rectify.py). Unknown keys, malformed matrices and every bad
value are a ConfigError naming the field, raised while loading.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from tubeaug.errors import ConfigError, require
from tubeaug.io import atomic_path
from tubeaug.vision.camera.lens import Lens, Matrix3, pinhole_matrix
from tubeaug.vision.camera.pinhole import T_BC_DOWNWARD, CameraConfig, Matrix4
from tubeaug.vision.camera.sensor import AutoExposureConfig, SensorConfig

#: the default lens: 320 x 240, fx = fy = 105 px, mild barrel distortion (127 deg horizontal)
DEFAULT_K: Matrix3 = ((105.0, 0.0, 159.5), (0.0, 105.0, 119.5), (0.0, 0.0, 1.0))
DEFAULT_D = (-0.1, 0.01, 0.0, 0.0, 0.0)


def _default_lens() -> Lens:
    return Lens(320, 240, DEFAULT_K, "plumb_bob", DEFAULT_D)


@dataclass(frozen=True)
class CameraModel:
    """One camera on the vehicle: lens, sensor, mounting and how it is rendered.

    Attributes:
        lens: sensor size, intrinsics and distortion.
        sensor: exposure, noise, read-out, response, auto-exposure, latency.
        T_BC: camera (OpenCV frame) to body, 4 x 4 rigid transform (as
            :class:`~tubeaug.vision.camera.pinhole.CameraConfig`).
        near: near clipping distance [m].
        far: far clipping distance [m].
        render_oversample: focal length of the ideal pinhole render over the sensor's
            (formation.py), > 0; 1 renders the centre at the sensor's own sampling.
        name: ``camera_name``.
    """

    lens: Lens = field(default_factory=_default_lens)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    T_BC: Matrix4 = T_BC_DOWNWARD
    near: float = 0.01
    far: float = 10.0
    render_oversample: float = 1.0
    name: str = "downward"

    def __post_init__(self) -> None:
        r = self.render_oversample
        require(isinstance(r, (int, float)) and bool(np.isfinite(r)) and 0 < r <= 8,
                "render_oversample", f"must lie in (0, 8], got {r!r}")
        # the mounting's own checks (orthonormal, near < far) with its field names
        CameraConfig(90.0, 8, 8, self.near, self.far, self.T_BC)

    @staticmethod
    def ideal(camera: CameraConfig) -> CameraModel:
        """The camera that reproduces the pinhole ``camera``'s renders bit for bit."""
        lens = Lens(camera.width, camera.height,
                    pinhole_matrix(camera.fov_deg, camera.width, camera.height))
        return CameraModel(lens, SensorConfig.ideal(), camera.T_BC, camera.near, camera.far, 1.0,
                           "ideal")

    def to_mapping(self) -> dict[str, Any]:
        """The camera file's content (plain lists and numbers)."""
        k = self.lens.K
        d = list(self.lens.distortion_coefficients)
        p = np.hstack([k, np.zeros((3, 1))])
        sensor = dataclasses.asdict(self.sensor)
        if sensor["response_table"] is not None:
            sensor["response_table"] = list(sensor["response_table"])
        return {
            "image_width": self.lens.width,
            "image_height": self.lens.height,
            "camera_name": self.name,
            "camera_matrix": {"rows": 3, "cols": 3, "data": k.reshape(-1).tolist()},
            "distortion_model": self.lens.distortion_model,
            "distortion_coefficients": {"rows": 1, "cols": len(d), "data": [float(x) for x in d]},
            "rectification_matrix": {"rows": 3, "cols": 3,
                                     "data": np.eye(3).reshape(-1).tolist()},
            "projection_matrix": {"rows": 3, "cols": 4, "data": p.reshape(-1).tolist()},
            "sensor": sensor,
            "mounting": {"T_BC": np.asarray(self.T_BC, float).reshape(-1).tolist(),
                         "near": self.near, "far": self.far},
            "render_oversample": self.render_oversample,
        }

    @staticmethod
    def from_mapping(data: Any) -> CameraModel:
        """A camera from the camera file's content; ConfigError naming the field if bad."""
        require(isinstance(data, dict), "camera", "must be a mapping of the CameraInfo keys")
        known = {"image_width", "image_height", "camera_name", "camera_matrix",
                 "distortion_model", "distortion_coefficients", "rectification_matrix",
                 "projection_matrix", "sensor", "mounting", "render_oversample"}
        _no_unknown(data, known, "")
        for key in ("image_width", "image_height", "camera_matrix"):
            require(key in data, key, "missing")
        k = _matrix(data["camera_matrix"], "camera_matrix", 3, 3)
        model = data.get("distortion_model", "plumb_bob")
        if "distortion_coefficients" in data:
            raw = data["distortion_coefficients"]
            cols = len(raw.get("data", [])) if isinstance(raw, dict) else 0
            d = tuple(_matrix(raw, "distortion_coefficients", 1, cols).reshape(-1).tolist())
        else:
            d = (0.0,) * 5
        if "rectification_matrix" in data:
            r = _matrix(data["rectification_matrix"], "rectification_matrix", 3, 3)
            require(bool(np.allclose(r, np.eye(3))), "rectification_matrix",
                    "must be the identity (a monocular camera)")
        lens = Lens(data["image_width"], data["image_height"],
                    tuple(tuple(float(x) for x in row) for row in k),  # type: ignore[arg-type]
                    model, d)
        sensor = _sensor(data.get("sensor", {}))
        mounting = data.get("mounting", {})
        require(isinstance(mounting, dict), "mounting", "must be a mapping")
        _no_unknown(mounting, {"T_BC", "near", "far"}, "mounting.")
        t_bc: Matrix4 = T_BC_DOWNWARD
        if "T_BC" in mounting:
            t = _numbers(mounting["T_BC"], "mounting.T_BC")
            require(t.size == 16, "mounting.T_BC", f"must hold 16 numbers, got {t.size}")
            t_bc = tuple(tuple(float(x) for x in row) for row in t.reshape(4, 4))  # type: ignore
        return CameraModel(lens, sensor, t_bc, float(mounting.get("near", 0.01)),
                           float(mounting.get("far", 10.0)),
                           data.get("render_oversample", 1.0),
                           str(data.get("camera_name", "camera")))


def _no_unknown(data: dict, known: set[str], prefix: str) -> None:
    for key in data:
        require(key in known, f"{prefix}{key}", f"unknown key; known: {', '.join(sorted(known))}")


def _numbers(value: Any, name: str) -> np.ndarray:
    require(isinstance(value, (list, tuple)), name, "must be a list of numbers")
    require(all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value), name,
            "must hold numbers only")
    arr = np.asarray(value, dtype=float)
    require(bool(np.all(np.isfinite(arr))), name, "must be finite")
    return arr


def _matrix(value: Any, name: str, rows: int, cols: int) -> np.ndarray:
    require(isinstance(value, dict) and "data" in value, name,
            "must be a mapping {rows, cols, data} (CameraInfo layout)")
    _no_unknown(value, {"rows", "cols", "data"}, f"{name}.")
    arr = _numbers(value["data"], f"{name}.data")
    require(value.get("rows", rows) == rows and value.get("cols", cols) == cols
            and arr.size == rows * cols, name,
            f"must be {rows} x {cols} with {rows * cols} numbers, got rows={value.get('rows')}, "
            f"cols={value.get('cols')}, {arr.size} numbers")
    return arr.reshape(rows, cols)


def _sensor(data: Any) -> SensorConfig:
    require(isinstance(data, dict), "sensor", "must be a mapping")
    fields = {f.name for f in dataclasses.fields(SensorConfig)}
    _no_unknown(data, fields, "sensor.")
    kwargs = dict(data)
    ae = kwargs.pop("auto_exposure", {})
    require(isinstance(ae, dict), "sensor.auto_exposure", "must be a mapping")
    _no_unknown(ae, {f.name for f in dataclasses.fields(AutoExposureConfig)},
                "sensor.auto_exposure.")
    if kwargs.get("response_table") is not None:
        kwargs["response_table"] = tuple(_numbers(kwargs["response_table"],
                                                  "sensor.response_table").tolist())
    return SensorConfig(**kwargs, auto_exposure=AutoExposureConfig(**ae))


def load_camera(path: str | Path) -> CameraModel:
    """The camera of a YAML camera file (the layout of the module docstring)."""
    path = Path(path)
    require(path.is_file(), "camera", f"no such file: {path}")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ConfigError("camera", f"{path} is not valid YAML: {' '.join(str(err).split())}"
                          ) from err
    return CameraModel.from_mapping(data)


def save_camera(model: CameraModel, path: str | Path) -> None:
    """Write ``model`` as a camera file (atomically); :func:`load_camera` reads it back equal."""
    with atomic_path(path) as tmp:
        tmp.write_text(yaml.safe_dump(model.to_mapping(), sort_keys=False))
