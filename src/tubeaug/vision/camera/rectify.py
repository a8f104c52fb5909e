"""The policy's input from a raw frame: undistortion, crop and resize with precomputed maps.

The policy sees an ideal pinhole ``policy`` (e.g. 64 x 64 at 100 deg, the project's
:class:`~tubeaug.vision.camera.pinhole.CameraConfig`) looking along the raw camera's axis. A
raw frame becomes that view in two steps, both with tables built once:

1. ``cv2.remap`` of the raw frame through ``cv2.initUndistortRectifyMap``
   (``cv2.fisheye.initUndistortRectifyMap``) onto an intermediate pinhole with s times the
   policy's pixels per side and s times its focal length, s = max(1, round(f_raw / f_policy)),
   so that the remap samples the raw frame near its own resolution (bilinear, no aliasing);
2. ``cv2.resize`` with ``INTER_AREA`` by the integer factor s: each policy pixel is the mean
   of an s x s block (the pixel centres of both grids coincide).

For a raw camera that already is the policy's pinhole (no distortion, same K and size) both
steps are the identity and the frame is returned unchanged: today's image path, bit for bit.
The crop must lie inside the sensor's frame; a policy view larger than the sensor, or a crop
that leaves it, is a ConfigError before any work.
"""

from __future__ import annotations

import numpy as np

from tubeaug.errors import require
from tubeaug.vision.camera.lens import Lens
from tubeaug.vision.camera.pinhole import CameraConfig


class PolicyView:
    """Raw frames (B, H, W) of ``lens`` to the policy's images (B, h, w) uint8."""

    def __init__(self, lens: Lens, policy: CameraConfig) -> None:
        import cv2

        require(lens.width >= policy.width, "image_width",
                f"the sensor ({lens.width} px) is narrower than the policy's input "
                f"({policy.width} px)")
        require(lens.height >= policy.height, "image_height",
                f"the sensor ({lens.height} px) is shorter than the policy's input "
                f"({policy.height} px)")
        self.lens, self.policy = lens, policy
        k_p = policy.intrinsics
        self.identity = (lens.distortion_free and lens.width == policy.width
                         and lens.height == policy.height and bool(np.allclose(
                             lens.K, k_p, rtol=1e-12, atol=0)))
        f_raw = max(lens.K[0, 0], lens.K[1, 1])
        self.scale = 1 if self.identity else max(1, int(round(f_raw / policy.focal_px)))
        s = self.scale
        w, h = s * policy.width, s * policy.height
        k_i = np.array([[s * k_p[0, 0], 0.0, (w - 1) / 2.0],
                        [0.0, s * k_p[1, 1], (h - 1) / 2.0], [0.0, 0.0, 1.0]])
        if self.identity:
            self.map1 = self.map2 = None
            return
        if lens.fisheye:
            mx, my = cv2.fisheye.initUndistortRectifyMap(lens.K, lens.D, np.eye(3), k_i, (w, h),
                                                         cv2.CV_32FC1)
        else:
            mx, my = cv2.initUndistortRectifyMap(lens.K, lens.D, np.eye(3), k_i, (w, h),
                                                 cv2.CV_32FC1)
        inside = ((mx >= -0.5) & (mx <= lens.width - 0.5) & (my >= -0.5)
                  & (my <= lens.height - 0.5))
        require(bool(np.all(inside)), "camera_matrix",
                f"the policy's {policy.fov_deg:g} deg view leaves the sensor's frame "
                f"({100 * (1 - inside.mean()):.1f} % of its pixels): widen the lens or narrow the "
                "policy's field of view")
        self.map1, self.map2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """The policy's images (B, h, w) uint8 of raw frames (B, H, W) uint8."""
        import cv2

        frames = np.asarray(frames)
        lens = self.lens
        require(frames.ndim == 3 and frames.shape[1:] == (lens.height, lens.width), "frames",
                f"must have shape (B, {lens.height}, {lens.width}), got {frames.shape}")
        if self.identity or self.map1 is None or self.map2 is None:
            return frames
        p = self.policy
        out = np.empty((len(frames), p.height, p.width), np.uint8)
        for i, frame in enumerate(frames):
            view = cv2.remap(frame, self.map1, self.map2, cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)
            out[i] = view if self.scale == 1 else cv2.resize(view, (p.width, p.height),
                                                             interpolation=cv2.INTER_AREA)
        return out
