"""Dense depth maps by semi-global matching (OpenCV StereoSGBM) on rectified pairs of frames.

The camera looks down and flies sideways, so frames a few tenths of a metre apart form good
stereo pairs. For each registered image the partner whose baseline is closest to a target is
chosen among its neighbours in time. Both frames are warped (a homography each,
``cv2.warpPerspective``) into one virtual camera whose x axis points along the baseline and whose
optical axis is the pair's mean one, so that epipolar lines are image rows whatever the direction
of flight; SGBM then matches along rows and depth is z = f B / d. The rectification is written
here rather than taken from ``cv2.stereoRectify`` because that one turns a baseline along the
image's y axis into vertical epipolar lines, which SGBM cannot match. The rectified frame is
square with the original's diagonal as its side, so that any in-plane rotation keeps the whole
image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tubeaug.reconstruction.config import StereoConfig
from tubeaug.reconstruction.stages import Progress


@dataclass(frozen=True, eq=False)
class DepthMaps:
    """Depth maps in rectified virtual cameras, each with its image.

    Attributes:
        depth: (P, S, S) float32 depth z along the rectified camera's optical axis [m]; 0 where
            unknown.
        intrinsics: (P, 3, 3) K of each rectified camera [px, OpenCV convention].
        poses: (P, 4, 4) rectified camera-to-world T_IC (OpenCV camera frame).
        pairs: (P, 2) indices (reference, partner) into the input images.
    """

    depth: np.ndarray
    intrinsics: np.ndarray
    poses: np.ndarray
    pairs: np.ndarray

    def __len__(self) -> int:
        return int(self.depth.shape[0])


def select_pairs(poses: np.ndarray, registered: np.ndarray, cfg: StereoConfig) -> np.ndarray:
    """Stereo pairs (P, 2) of registered images: up to ``cfg.partners`` partners per image.

    A partner lies within ``cfg.search_window`` images, its baseline within
    ``cfg.baseline_m[0]..[2]`` and its optical axis within ``cfg.max_axis_angle_deg``; the
    partners with baselines closest to ``cfg.baseline_m[1]`` are taken, alternately from the
    images before and after: SGBM leaves the strip of the reference image beyond its disparity
    range unmatched, on the side away from the partner, so opposite partners fill each other's.
    """
    lo, target, hi = cfg.baseline_m
    cos_max = math.cos(math.radians(cfg.max_axis_angle_deg))
    n = len(poses)
    pairs = []
    for i in map(int, np.flatnonzero(registered)):
        j = np.arange(max(0, i - cfg.search_window), min(n, i + cfg.search_window + 1))
        j = j[(j != i) & registered[j]]
        if len(j) == 0:
            continue
        base = np.linalg.norm(poses[j, :3, 3] - poses[i, :3, 3], axis=1)
        axis = poses[j, :3, 2] @ poses[i, :3, 2]
        ok = (base >= lo) & (base <= hi) & (axis >= cos_max)
        cand, score = j[ok], np.abs(base[ok] - target)
        ranked = [list(cand[m][np.argsort(score[m])]) for m in (cand < i, cand > i)]
        chosen: list[int] = []
        while len(chosen) < cfg.partners and (ranked[0] or ranked[1]):
            for side in ranked:  # alternate earlier / later partners
                if side and len(chosen) < cfg.partners:
                    chosen.append(int(side.pop(0)))
        pairs += [(i, k) for k in chosen]
    return np.asarray(pairs, dtype=int).reshape(-1, 2)


def rectifying_camera(t_a: np.ndarray, t_b: np.ndarray, k: np.ndarray, size: tuple[int, int]
                      ) -> tuple[np.ndarray, np.ndarray, float, int]:
    """The virtual camera of pair (a, b): (T_IC (4, 4) at a's centre, K (3, 3), baseline [m],
    side S [px] of the square rectified image).

    x along the baseline from a to b (so a is the left camera and disparities are positive),
    z the mean optical axis made orthogonal to it, same focal length as the input camera.
    """
    c_a, c_b = t_a[:3, 3], t_b[:3, 3]
    base = c_b - c_a
    length = float(np.linalg.norm(base))
    ex = base / length
    z = t_a[:3, 2] + t_b[:3, 2]
    z = z - ex * float(z @ ex)
    ez = z / np.linalg.norm(z)
    ey = np.cross(ez, ex)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([ex, ey, ez], axis=1)
    pose[:3, 3] = c_a
    side = int(math.ceil(math.hypot(*size))) + 8
    f = float(k[0, 0])
    k_rect = np.array([[f, 0.0, (side - 1) / 2], [0.0, f, (side - 1) / 2], [0.0, 0.0, 1.0]])
    return pose, k_rect, length, side


def _warp(image: np.ndarray, t_ic: np.ndarray, k: np.ndarray, rect_pose: np.ndarray,
          k_rect: np.ndarray, side: int) -> tuple[np.ndarray, np.ndarray]:
    """An image and its validity mask warped into the rectified camera (pure rotation)."""
    import cv2

    h = k_rect @ rect_pose[:3, :3].T @ t_ic[:3, :3] @ np.linalg.inv(k)
    warped = cv2.warpPerspective(image, h, (side, side), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    mask = cv2.warpPerspective(np.full(image.shape, 255, np.uint8), h, (side, side),
                               flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                               borderValue=0)
    return warped, mask > 0


def pair_depth(img_a: np.ndarray, img_b: np.ndarray, t_a: np.ndarray, t_b: np.ndarray,
               k: np.ndarray, cfg: StereoConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth (S, S) float32 in the rectified camera of pair (a, b), its K and pose T_IC."""
    import cv2

    h, w = img_a.shape
    pose, k_rect, base, side = rectifying_camera(t_a, t_b, k, (w, h))
    a, mask_a = _warp(img_a, t_a, k, pose, k_rect, side)
    b, mask_b = _warp(img_b, t_b, k, pose, k_rect, side)
    f = float(k_rect[0, 0])
    n_disp = 16 * max(1, int(math.ceil(f * base / cfg.min_depth_m / 16)))
    n_disp = min(n_disp, 16 * (side // 32))
    bs = cfg.block_size
    sgbm = cv2.StereoSGBM.create(minDisparity=0, numDisparities=n_disp, blockSize=bs,
                                 P1=8 * bs * bs, P2=32 * bs * bs, disp12MaxDiff=1,
                                 uniquenessRatio=cfg.uniqueness_ratio,
                                 speckleWindowSize=cfg.speckle_window, speckleRange=2,
                                 mode=cv2.STEREO_SGBM_MODE_SGBM)
    disp = sgbm.compute(a, b).astype(np.float32) / 16.0
    # shrink the valid areas by the block so that SGBM's windows saw no warped-in border
    kernel = np.ones((bs + 2, bs + 2), np.uint8)
    mask_a = cv2.erode(mask_a.astype(np.uint8), kernel) > 0
    mask_b = cv2.erode(mask_b.astype(np.uint8), kernel) > 0
    rows, cols = np.indices((side, side))  # the disparities' shape, as the rectified images'
    right = np.round(cols - disp).astype(int)
    ok = (disp > 0) & (right >= 0) & (right < side) & mask_a
    ok[ok] &= mask_b[rows[ok], right[ok]]
    depth = np.where(ok, f * base / np.maximum(disp, 1e-6), 0.0).astype(np.float32)
    return depth, k_rect, pose


def depth_maps(images: np.ndarray, poses: np.ndarray, registered: np.ndarray, k: np.ndarray,
               cfg: StereoConfig, progress: Progress | None = None) -> DepthMaps:
    """Depth maps of all selected pairs of registered images.

    Args:
        images: (N, H, W) uint8 input images.
        poses: (N, 4, 4) registered T_IC (NaN where unregistered).
        registered: (N,) bool.
        k: (3, 3) input intrinsics.
        cfg: pair selection and SGBM settings.
        progress: optional callable(done, total) for progress reports.
    """
    pairs = select_pairs(poses, registered, cfg)
    depths, ks, rect = [], [], []
    for n, (i, j) in enumerate(pairs):
        d, kr, pr = pair_depth(images[i], images[j], poses[i], poses[j], k, cfg)
        depths.append(d.astype(np.float16))
        ks.append(kr)
        rect.append(pr)
        if progress is not None:
            progress(n + 1, len(pairs))
    side = depths[0].shape[0] if depths else 1
    return DepthMaps(np.asarray(depths, np.float16).reshape(-1, side, side),
                     np.asarray(ks, float).reshape(-1, 3, 3),
                     np.asarray(rect, float).reshape(-1, 4, 4), pairs)
