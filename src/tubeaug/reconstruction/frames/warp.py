"""The sampling primitives of :mod:`tubeaug.reconstruction.frames.renderer`: depths by ray
casting, the warp of policy pixels into a frame, the footprint of a policy pixel in a frame and
the frames' packed mip chains (see that module's docstring for the maths).

Frames and units: world I (z up, metres); poses T_IC camera-to-world, camera in the OpenCV
convention of :mod:`tubeaug.vision.camera.pinhole`; pixel centres at integer (u, v) = (column,
row). Arrays are float32 unless stated; B views, Q pixels each.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.errors import ConfigError

if TYPE_CHECKING:
    import open3d as o3d

#: cv2.remap addresses its source with 16-bit signed integers.
MAX_ATLAS_SIDE = 32767


class FrameAtlas:
    """All frames' mip chains packed into one float32 image, and their depth maps into another.

    The frames are padded (edge values repeated) to a multiple of 2^levels pixels a side, so that
    level l has exactly 1 / 2^l of the padded size and a level-0 pixel (u, v) lies at
    u_l = (u + 0.5) 2^-l - 0.5 in it. Frame n's tile sits at column n % cols, row n // cols of
    the atlas; in a tile, level 0 is at the top left and levels 1, 2, ... are stacked at its
    right (level l at x = W_p, y = H_p (1 - 2^(1-l))), so every position follows from l by
    arithmetic, with no per-pixel table look-ups.
    """

    def __init__(self, images: np.ndarray, depth: np.ndarray, levels: int) -> None:
        import cv2

        n, h, w = images.shape
        levels = min(levels, int(math.floor(math.log2(min(h, w)))))
        unit = 2 ** levels
        wp, hp = -(-w // unit) * unit, -(-h // unit) * unit
        chain = [np.pad(images, ((0, 0), (0, hp - h), (0, wp - w)), mode="edge")
                 .astype(np.float32)]
        for lev in range(1, levels + 1):
            size = (wp >> lev, hp >> lev)
            chain.append(np.stack([cv2.resize(im, size, interpolation=cv2.INTER_AREA)
                                   for im in chain[-1]]))
        self.levels = levels
        tile_w = wp + (wp // 2 if levels else 0)
        tile_h = hp
        cols = max(1, min(n, MAX_ATLAS_SIDE // tile_w,
                          math.ceil(math.sqrt(n * tile_h / tile_w))))
        rows = -(-n // cols)
        if rows * tile_h > MAX_ATLAS_SIDE or tile_w > MAX_ATLAS_SIDE:
            raise ConfigError("frames.images", f"{n} frames of {w} x {h} do not fit one "
                                               f"{MAX_ATLAS_SIDE}-pixel atlas; use fewer frames")
        grey = np.zeros((rows * tile_h, cols * tile_w), np.float32)
        dmap = np.full((rows * h, cols * w), np.inf, np.float32)
        idx = np.arange(n)
        self.ox = ((idx % cols) * tile_w).astype(np.float32)
        self.oy = ((idx // cols) * tile_h).astype(np.float32)
        self.dox = ((idx % cols) * w).astype(np.float32)
        self.doy = ((idx // cols) * h).astype(np.float32)
        for i in range(n):
            x0, y0 = int(self.ox[i]), int(self.oy[i])
            for lev, c in enumerate(chain):
                lx = wp if lev else 0
                ly = hp - (hp >> (lev - 1)) if lev else 0
                grey[y0 + ly:y0 + ly + (hp >> lev), x0 + lx:x0 + lx + (wp >> lev)] = c[i]
            dmap[int(self.doy[i]):int(self.doy[i]) + h, int(self.dox[i]):int(self.dox[i]) + w] \
                = depth[i]
        self.grey, self.depth = grey, dmap
        self.wp, self.hp = float(wp), float(hp)

    def depth_at(self, frame: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Frame depth maps (B, Q) at the nearest pixel of (u, v) (B, Q), inside the frames."""
        import cv2

        mx = u + self.dox[frame][:, None]
        my = v + self.doy[frame][:, None]
        out = cv2.remap(self.depth, mx.reshape(len(u), -1), my.reshape(len(u), -1),
                        cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                        borderValue=float("inf"))
        return np.asarray(out).reshape(u.shape)

    def grey_at(self, frame: np.ndarray, u: np.ndarray, v: np.ndarray, rho: np.ndarray
                ) -> np.ndarray:
        """Trilinear grey levels (B, Q) of frames ``frame`` (B,) at level-0 pixel positions
        (u, v) (B, Q) inside the frames, prefiltered for a footprint of ``rho`` (B, Q) level-0
        pixels: levels l0 = floor(log2 rho) and l0 + 1, mixed by rho / 2^l0 - 1 (exact at the
        levels, linear in the footprint between them). Done on float32 bits, no logarithm."""
        import cv2

        one, half = np.float32(1.0), np.float32(0.5)
        bits = np.maximum(rho, one).view(np.int32)
        l0 = (bits >> 23) - 127  # floor(log2 rho), >= 0
        t = (bits & 0x7FFFFF).astype(np.float32) * np.float32(2.0 ** -23)
        top = max(self.levels - 1, 0)
        over = l0 > top
        l0 = np.minimum(l0, top)
        t = np.maximum(t, over.astype(np.float32)) if self.levels else np.zeros_like(t)
        ox, oy = self.ox[frame][:, None], self.oy[frame][:, None]
        out = np.zeros(u.shape, np.float32)
        for step, wgt in ((0, one - t), (1, t)):
            if step and not self.levels:
                break
            lev = l0 + step
            s = ((127 - lev) << 23).view(np.float32)  # 2^-l
            up = (lev > 0).astype(np.float32)
            mx = np.minimum(np.maximum((u + half) * s - half, 0), self.wp * s - one)
            my = np.minimum(np.maximum((v + half) * s - half, 0), self.hp * s - one)
            mx += up * np.float32(self.wp) + ox
            my += up * (np.float32(self.hp) - np.float32(2 * self.hp) * s) + oy
            g = cv2.remap(self.grey, mx.reshape(len(u), -1), my.reshape(len(u), -1),
                          cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            out += wgt * np.asarray(g).reshape(u.shape)
        return out


def pixel_directions(poses: np.ndarray, k: np.ndarray, u: np.ndarray, v: np.ndarray
                ) -> np.ndarray:
    """World directions (B, Q, 3) float32 of pixels (u, v) (Q,) whose camera z is 1."""
    xc = ((u - k[0, 2]) / k[0, 0]).astype(np.float32)
    yc = ((v - k[1, 2]) / k[1, 1]).astype(np.float32)
    r = poses[:, :3, :3].astype(np.float32)
    out = np.empty((len(poses), len(u), 3), np.float32)
    for i in range(3):
        out[..., i] = r[:, i, 0, None] * xc + r[:, i, 1, None] * yc + r[:, i, 2, None]
    return out


def cast_depth(scene: o3d.t.geometry.RaycastingScene, poses: np.ndarray, k: np.ndarray,
           u: np.ndarray, v: np.ndarray, near: float, far: float) -> np.ndarray:
    """Depth z_C (B, Q) float32 of pixels (u, v) (Q,) of cameras ``poses``; inf: no surface
    within [near, far]."""
    import open3d.core as o3c

    d = pixel_directions(poses, k, u, v)
    rays = np.empty(d.shape[:2] + (6,), np.float32)
    rays[..., :3] = poses[:, None, :3, 3].astype(np.float32)
    rays[..., 3:] = d
    cast = o3c.Tensor(rays.reshape(-1, 6), o3c.float32, o3c.Device("CPU:0"))
    t = scene.cast_rays(cast, nthreads=1)["t_hit"].numpy()
    t = t.reshape(d.shape[:2]).astype(np.float32)
    t[(t < near) | (t > far)] = np.inf
    return t


def warp_pixels(poses: np.ndarray, k: np.ndarray, z: np.ndarray, u: np.ndarray, v: np.ndarray,
          t_ci: np.ndarray, kf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frame pixels (u_f, v_f) and frame depths (B, Q) of pixels (u, v) (Q,) at depth z (B, Q)
    of views ``poses`` (B, 4, 4), in frames T_CI ``t_ci`` (B, 4, 4) with intrinsics ``kf``."""
    rf = t_ci[:, :3, :3]
    m = kf @ rf @ poses[:, :3, :3] @ np.linalg.inv(k)
    a = np.einsum("ij,bj->bi", kf, np.einsum("bij,bj->bi", rf, poses[:, :3, 3]) + t_ci[:, :3, 3])
    m, a = m.astype(np.float32), a.astype(np.float32)
    h = [(m[:, i, 0, None] * u + m[:, i, 1, None] * v + m[:, i, 2, None]) * z + a[:, i, None]
         for i in range(3)]
    ahead = np.maximum(h[2], np.float32(1e-6))  # points behind the frame: finite, outside
    return h[0] / ahead, h[1] / ahead, h[2]


def pixel_footprint(uf: np.ndarray, vf: np.ndarray, ok: np.ndarray, shape: tuple[int, int]
               ) -> np.ndarray:
    """Frame pixels rho (B, Q) one policy pixel spans: the larger of the two image axes' steps,
    each the smaller of the forward and backward difference (a depth edge does not count)."""
    b = len(uf)
    h, w = shape
    uu, vv, kk = (a.reshape(b, h, w) for a in (uf, vf, ok))
    rho = np.zeros((b, h, w), np.float32)
    for axis in (1, 2):
        du, dv = np.diff(uu, axis=axis), np.diff(vv, axis=axis)
        with np.errstate(invalid="ignore"):
            step = np.sqrt(du * du + dv * dv)
        pair = kk[:, 1:] & kk[:, :-1] if axis == 1 else kk[:, :, 1:] & kk[:, :, :-1]
        step = np.where(pair, step, np.inf)
        pad = [(0, 0), (0, 0), (0, 0)]
        pad[axis] = (1, 0)
        back = np.pad(step, pad, constant_values=np.inf)
        pad[axis] = (0, 1)
        fwd = np.pad(step, pad, constant_values=np.inf)
        s = np.minimum(back, fwd)
        rho = np.maximum(rho, np.where(np.isfinite(s), s, 0.0))
    return rho.reshape(b, -1)
