"""The deployed policy on its camera's raw frames: undistortion, crop and resize, then the policy.

A policy trained through a real camera (:mod:`tubeaug.vision.onboard`) stores that camera in its
files (``policy.pt``'s ``camera`` entry, the ONNX file's ``tubeaug.camera`` metadata: the camera
file's mapping and the policy's view). :class:`FramePolicy` is the documented runner of such a
file on a vehicle: ``predict({"frame": raw (H, W) uint8, "other": ..., ...})`` turns the raw
frame into the policy's image with the same precomputed OpenCV maps as in training
(:class:`~tubeaug.vision.camera.rectify.PolicyView`) and runs the policy on it. The ONNX graph
itself keeps the 64 x 64 image input: ONNX has no remap with OpenCV's interpolation, and the
maps are a per-camera table, not weights.

A file without a camera (trained before real cameras, or on the ideal pinhole) expects images
that already are its view: :func:`policy_camera` returns None and :class:`FramePolicy` refuses
it with that reason.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tubeaug.errors import require
from tubeaug.learning.deployment.inference import OnnxPolicy, PolicyRunner
from tubeaug.learning.networks.policy import load_policy
from tubeaug.vision.camera.model import CameraModel
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.camera.rectify import PolicyView


def policy_camera(path: str | Path) -> dict[str, Any] | None:
    """The camera a policy file (``.pt`` or ``.onnx``) was trained through; None: the ideal
    pinhole (images that already are its view)."""
    path = Path(path)
    if path.suffix == ".onnx":
        text = OnnxPolicy(path).metadata.get("tubeaug.camera")
        return None if text is None else dict(json.loads(text))
    return load_policy(path).camera


def policy_view(camera: Mapping[str, Any]) -> PolicyView:
    """The raw frame -> policy image maps of a stored camera entry."""
    model = CameraModel.from_mapping(camera["model"])
    v = camera["policy_view"]
    return PolicyView(model.lens, CameraConfig(float(v["fov_deg"]), int(v["width"]),
                                               int(v["height"])))


class FramePolicy:
    """A runner that takes the camera's raw frame (input ``frame``) instead of the image."""

    def __init__(self, runner: PolicyRunner, camera: Mapping[str, Any] | None,
                 source: str = "policy") -> None:
        require(camera is not None, source,
                "was trained on ideal pinhole images (no camera in the file): feed it images of "
                "its own view, not raw frames")
        assert camera is not None
        require("image" in runner.input_keys, source, "does not read an image")
        self.runner = runner
        self.view = policy_view(camera)
        self.input_keys = tuple("frame" if k == "image" else k for k in runner.input_keys)

    def predict(self, inputs: Mapping[str, np.ndarray]) -> np.ndarray:
        """The command (3,) from the raw frame (H, W) or (1, H, W) uint8 and the other inputs."""
        frame = np.asarray(inputs.get("frame"))
        require(frame.dtype == np.uint8, "inputs.frame", f"must be uint8, got {frame.dtype}")
        frame = frame.reshape(1, *frame.shape[-2:])
        rest = {k: v for k, v in inputs.items() if k != "frame"}
        return self.runner.predict({**rest, "image": self.view(frame)})
