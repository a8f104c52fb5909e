"""The policy's input from a raw frame (undistortion, crop and resize with precomputed maps), and
the photogrammetry input from raw frames (:class:`Undistortion`: flat-field and undistortion).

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


class Undistortion:
    """Raw frames of a calibrated camera to pinhole frames for photogrammetry.

    What a photogrammetry user does with a calibrated camera's images: (1) flat-field: the
    calibrated vignetting divided out in the linear signal (the response curve inverted, the
    gain map of the raw pixels, formation.py, undone, the curve applied again), so that a
    surface's texture does not depend on where in the frame it was seen; (2) undistortion onto
    the widest centred pinhole of the sensor's size whose every pixel sees inside the raw frame
    (``cv2.getOptimalNewCameraMatrix`` with alpha 0; for the fisheye
    ``cv2.fisheye.estimateNewCameraMatrixForUndistortRectify`` with balance 0), bilinear.
    ``K`` is that pinhole's matrix: the reconstruction's intrinsics.
    """

    def __init__(self, lens: Lens, gain_map: np.ndarray | None, lut: np.ndarray) -> None:
        import cv2

        self.lens = lens
        size = (lens.width, lens.height)
        if lens.fisheye:
            k_new = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
                lens.K, lens.D, size, np.eye(3), balance=0.0)
            mx, my = cv2.fisheye.initUndistortRectifyMap(lens.K, lens.D, np.eye(3), k_new, size,
                                                         cv2.CV_32FC1)
        else:
            k_new, _ = cv2.getOptimalNewCameraMatrix(lens.K, lens.D, size, 0.0, size, True)
            mx, my = cv2.initUndistortRectifyMap(lens.K, lens.D, np.eye(3), k_new, size,
                                                 cv2.CV_32FC1)
        self.K = np.asarray(k_new, dtype=float)
        self.map1, self.map2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
        # grey -> linear signal (the response inverted on its own codes) -> / gain -> grey
        # each grey level's linear value is the middle of the codes that read out as it (the
        # bin's first code would bias dark corners low once divided by their small gain)
        codes = np.arange(len(lut), dtype=float) / (len(lut) - 1)
        count = np.bincount(lut, minlength=256)
        seen = count > 0
        middle = np.bincount(lut, weights=codes, minlength=256)[seen] / count[seen]
        to_linear = np.interp(np.arange(256.0), np.flatnonzero(seen), middle)
        to_linear[0], to_linear[255] = 0.0, 1.0  # black stays black, saturated saturated
        self._to_linear = to_linear.astype(np.float32)
        self._lut = lut
        self._gain = None if gain_map is None else gain_map.astype(np.float32)

    def __call__(self, frames: np.ndarray, exposure: np.ndarray | None = None) -> np.ndarray:
        """Pinhole frames (T, H, W) uint8 of raw frames (T, H, W) uint8.

        ``exposure``: each frame's exposure time x gain (T,) [s], from the frames' metadata;
        given, every frame is brought to their median exposure (its linear signal scaled by
        median / own; saturation where that exceeds full scale), so that a surface has one
        brightness in all of them whatever the auto-exposure did: what photogrammetry's
        exposure compensation does with a camera's metadata.
        """
        import cv2

        frames = np.asarray(frames)
        lens = self.lens
        require(frames.ndim == 3 and frames.shape[1:] == (lens.height, lens.width), "frames",
                f"must have shape (T, {lens.height}, {lens.width}), got {frames.shape}")
        scale = np.ones(len(frames))
        if exposure is not None:
            e = np.asarray(exposure, dtype=float)
            require(e.shape == (len(frames),) and bool(np.all(np.isfinite(e) & (e > 0))),
                    "exposure", f"must be {len(frames)} positive exposures, got {e.shape}")
            scale = float(np.median(e)) / e
        out = np.empty_like(frames)
        n = len(self._lut) - 1
        gain = np.ones((lens.height, lens.width), np.float32) if self._gain is None else self._gain
        for i, frame in enumerate(frames):
            flat = frame
            if self._gain is not None or scale[i] != 1.0:
                lin = self._to_linear[frame] * np.float32(scale[i]) / gain
                dn = np.clip(np.rint(lin * n), 0, n).astype(np.intp)
                flat = self._lut[dn]
            out[i] = cv2.remap(flat, self.map1, self.map2, cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)
        return out
