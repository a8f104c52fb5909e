"""``policy.json``: what a deployment of ``policy.onnx`` must feed it and what it returns.

A flight stack that runs the ONNX file needs, beside the graph: each input's name, shape,
dtype, units and frame; how the image is made from the camera's raw frame (the camera file
and the policy's view: undistortion, crop, resize, :mod:`tubeaug.vision.camera.rectify`) and
how the network normalises it; the control rate; the command's meaning and limits. The card
states them as one typed record (:class:`PolicyCard`), written beside the ONNX file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tubeaug.dynamics.state import INPUT_NAMES, STATE_NAMES
from tubeaug.io import write_json
from tubeaug.learning.networks.policy import PolicyNet

FRAMES = ("world: gravity-aligned, z up, x along the room (an ENU odometry frame, REP 103), "
          "yaw held at 0; body: x forward, y left, z up (FLU, base_link); camera: optical "
          "frame (x right, y down, z forward), mounted by the camera file's T_BC")


@dataclass(frozen=True)
class TensorSpec:
    """One ONNX input or output.

    Attributes:
        name: the graph's name; shape: dims ("batch" dynamic); dtype: element type.
        fields: the names of the last axis' entries (empty for images).
        units: their units; frame: their frame; description: what to feed.
    """

    name: str
    shape: tuple[int | str, ...]
    dtype: str
    fields: tuple[str, ...]
    units: str
    frame: str
    description: str


@dataclass(frozen=True)
class PolicyCard:
    """The deployment contract of one ``policy.onnx`` (see the module docstring).

    Attributes:
        inputs, outputs: the graph's tensors in order.
        control_rate_hz: how often the policy is run; each command is held one period.
        command_lower, command_upper: the box U the graph clips u to
            [rad, rad, m/s^2].
        image_preprocessing: how the raw frame becomes the ``image`` input, and what the
            network does with it.
        camera: the camera the policy was trained with (the camera file's mapping and the
            policy's view; None: the ideal pinhole of the policy's view).
        frames: the frames of every quantity.
    """

    inputs: tuple[TensorSpec, ...]
    outputs: tuple[TensorSpec, ...]
    control_rate_hz: float
    command_lower: tuple[float, ...]
    command_upper: tuple[float, ...]
    image_preprocessing: str
    camera: dict[str, Any] | None
    frames: str = FRAMES


def _input(name: str, policy: PolicyNet) -> TensorSpec:
    c = policy.config
    if name == "image":
        return TensorSpec("image", ("batch", 1, c.image_size, c.image_size), "uint8", (),
                          "grey level 0..255", "camera",
                          "the policy's view of the latest camera frame (image_preprocessing)")
    if name == "other":
        return TensorSpec("other", ("batch", 5), "float32", STATE_NAMES[3:8],
                          "m/s, m/s, m/s, rad, rad", "world (velocity), ZYX Euler (tilt)",
                          "the state estimate's world velocity and roll, pitch (an odometry "
                          "twist rotated from the body to the world frame)")
    if name == "reference":
        return TensorSpec("reference", ("batch", c.window, 8), "float32", STATE_NAMES,
                          "m, m/s, rad", "world",
                          f"the reference x_des(t + i dt), i = 0..{c.window - 1}, absolute")
    return TensorSpec(name, ("batch", 8), "float32", STATE_NAMES, "m, m/s, rad", "world",
                      "the state estimate")


def policy_card(policy: PolicyNet, control_dt: float) -> PolicyCard:
    """The card of ``policy`` run every ``control_dt`` [s]."""
    c = policy.config
    prep = (f"raw frame (grey uint8; rgb8/bgr8 converted with OpenCV's grey weights) -> "
            f"undistorted onto the policy's {c.image_size} x {c.image_size} pinhole view "
            f"(the camera entry's policy_view) by cv2.remap of cv2.initUndistortRectifyMap "
            f"(cv2.fisheye for equidistant lenses) and an INTER_AREA resize "
            f"(tubeaug.vision.camera.rectify.PolicyView) -> fed as uint8; inside the graph: "
            f"blur sigma {c.input_blur_px} px, normalisation {c.image_norm!r}")
    outputs = (
        TensorSpec("u", ("batch", 3), "float32", INPUT_NAMES, "rad, rad, m/s^2", "body",
                   "the command: roll and pitch set-points of the attitude loop and the "
                   "collective thrust acceleration minus g along body z (hover: 0), clipped "
                   "to [command_lower, command_upper]"),
        TensorSpec("state_estimate", ("batch", 8), "float32", STATE_NAMES, "m, m/s, rad",
                   "world", "the auxiliary state estimate (a diagnostic)"))
    return PolicyCard(inputs=tuple(_input(k, policy) for k in policy.input_keys),
                      outputs=outputs, control_rate_hz=1.0 / control_dt,
                      command_lower=tuple(c.u_lower), command_upper=tuple(c.u_upper),
                      image_preprocessing=prep if policy.uses_images else "no image input",
                      camera=policy.camera)


def write_policy_card(policy: PolicyNet, control_dt: float, path: str | Path) -> Path:
    """Write ``policy``'s card as JSON to ``path`` (beside its ONNX file)."""
    return write_json(path, policy_card(policy, control_dt))
