"""Inputs of a reconstruction: the demonstration's images and poses, and the evaluation's inputs.

Frames and conventions are those of :mod:`tubeaug.vision.camera.pinhole`: world I (z up,
metres), camera C in the OpenCV convention (x right, y down the image, z along the optical axis),
poses T_IC camera-to-world, pixel centres at integer coordinates.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.vision.camera.pinhole import CameraConfig
from tubeaug.vision.worlds.world import World, WorldConfig, frozen_array


def check_pose_stack(poses: np.ndarray, n: int, field: str) -> None:
    """Raise ConfigError unless ``poses`` is (n, 4, 4) of finite rigid transforms.

    The message names the first bad image, e.g. a NaN pose where the estimator had no estimate.
    """
    require(poses.shape == (n, 4, 4), field,
            f"must have shape ({n}, 4, 4), one camera-to-world pose per image, got {poses.shape}")
    finite = np.all(np.isfinite(poses), axis=(1, 2))
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise ConfigError(field, f"{len(bad)} of {n} poses are missing or not finite (first: "
                                 f"image {int(bad[0])}); drop those images or supply their poses")
    rot = poses[:, :3, :3]
    err = np.abs(np.einsum("nji,njk->nik", rot, rot) - np.eye(3)).max(axis=(1, 2))
    bottom = np.abs(poses[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    bad = np.flatnonzero((err > 1e-4) | (bottom > 1e-9) | (np.linalg.det(rot) <= 0))
    require(len(bad) == 0, field, f"pose of image {int(bad[0]) if len(bad) else -1} is not a "
                                  "rigid transform (orthonormal rotation, last row [0, 0, 0, 1])")


class ImageStack:
    """What records of N grey images ``images`` (N, H, W) share: their count and size."""

    images: np.ndarray

    def __len__(self) -> int:
        return int(self.images.shape[0])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) [px]."""
        return int(self.images.shape[2]), int(self.images.shape[1])


@dataclass(frozen=True, eq=False)
class FlightImages(ImageStack):
    """Camera images taken along one demonstration, with the poses the vehicle believed it had.

    Attributes:
        images: (N, H, W) uint8 grayscale images, row 0 at the top.
        intrinsics: K (3, 3) of the pinhole camera [px], OpenCV convention (pixel centres at
            integers), the same for all images; no lens distortion.
        poses_estimated: (N, 4, 4) camera-to-world poses T_IC from the vehicle's own estimate
            (observer position, measured roll and pitch); the reconstruction's scale and frame
            come from these alone.
        poses_true: (N, 4, 4) true T_IC, or None; used only for the report's error metrics.
        timestamps: (N,) capture times [s], increasing, or None (then 0, 1, 2, ...).
    """

    images: np.ndarray
    intrinsics: np.ndarray
    poses_estimated: np.ndarray
    poses_true: np.ndarray | None = None
    timestamps: np.ndarray | None = None

    def __post_init__(self) -> None:
        images = np.asarray(self.images)
        require(images.ndim == 3 and images.shape[0] > 0, "images",
                f"must have shape (N, H, W) with N > 0 grayscale images, got {images.shape}")
        require(images.dtype == np.uint8, "images", f"must be uint8, got {images.dtype}")
        n = images.shape[0]
        require(min(images.shape[1:]) >= 16, "images",
                f"must be at least 16 x 16 pixels, got {images.shape[2]} x {images.shape[1]}")
        object.__setattr__(self, "images", frozen_array(images, np.uint8))
        k = np.asarray(self.intrinsics, dtype=float)
        require(k.shape == (3, 3) and bool(np.all(np.isfinite(k))), "intrinsics",
                f"must be a finite 3 x 3 matrix K, got shape {k.shape}")
        require(k[0, 0] > 0 and k[1, 1] > 0 and np.allclose(k[2], [0, 0, 1]) and k[1, 0] == 0
                and k[0, 1] == 0, "intrinsics",
                "must be a pinhole K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        object.__setattr__(self, "intrinsics", frozen_array(k, np.float64))
        est = np.asarray(self.poses_estimated, dtype=float)
        check_pose_stack(est, n, "poses_estimated")
        object.__setattr__(self, "poses_estimated", frozen_array(est, np.float64))
        if self.poses_true is not None:
            true = np.asarray(self.poses_true, dtype=float)
            check_pose_stack(true, n, "poses_true")
            object.__setattr__(self, "poses_true", frozen_array(true, np.float64))
        if self.timestamps is not None:
            t = np.asarray(self.timestamps, dtype=float)
            require(t.shape == (n,) and bool(np.all(np.isfinite(t))), "timestamps",
                    f"must be {n} finite times [s], got shape {t.shape}")
            require(bool(np.all(np.diff(t) > 0)), "timestamps", "must be strictly increasing")
            object.__setattr__(self, "timestamps", frozen_array(t, np.float64))

    def fingerprint(self) -> str:
        """A digest of the images, intrinsics and estimated poses (what the result depends on)."""
        h = hashlib.sha256()
        for a in (self.images, self.intrinsics, self.poses_estimated):
            h.update(str(a.shape).encode())
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class EvaluationInputs:
    """What the report compares the reconstruction against (all optional but the reference).

    Attributes:
        reference: (M, 8) linear states [p, v, roll, pitch] along the flight reference (world
            frame, m, m/s, rad); the coverage footprint and the photometric views follow it.
        tube_half_widths: (8,) half-widths of the tube box around the reference from which the
            tube-sample views are drawn uniformly [m, m/s, rad]; None skips those views.
        policy_camera: the policy's camera (intrinsics, resolution, mounting) for the footprint
            and the photometric views.
        true_world: the true world (a :class:`tubeaug.vision.worlds.world.World` or the
            WorldConfig it is built from), or None; needed for the geometric and photometric
            errors.
        floor_z: height of the floor [m, world frame] for the coverage test.
        tube_samples: tube-sample views drawn in total (spread over the reference states).
        seed: seed of the tube samples.
    """

    reference: np.ndarray
    tube_half_widths: np.ndarray | None = None
    policy_camera: CameraConfig = CameraConfig()
    true_world: World | WorldConfig | None = None
    floor_z: float = 0.0
    tube_samples: int = 600
    seed: int = 0

    def __post_init__(self) -> None:
        ref = np.asarray(self.reference, dtype=float)
        require(ref.ndim == 2 and ref.shape[1] == 8 and len(ref) > 0, "evaluation.reference",
                f"must have shape (M, 8) with M > 0 states, got {ref.shape}")
        require(bool(np.all(np.isfinite(ref))), "evaluation.reference", "must be finite")
        object.__setattr__(self, "reference", frozen_array(ref, np.float64))
        if self.tube_half_widths is not None:
            h = np.asarray(self.tube_half_widths, dtype=float)
            require(h.shape == (8,) and bool(np.all(np.isfinite(h))) and bool(np.all(h >= 0)),
                    "evaluation.tube_half_widths",
                    f"must be 8 finite non-negative half-widths, got {h}")
            object.__setattr__(self, "tube_half_widths", frozen_array(h, np.float64))
        require(bool(np.isfinite(self.floor_z)), "evaluation.floor_z", "must be finite")
        require(self.tube_samples > 0, "evaluation.tube_samples", "must be positive")
