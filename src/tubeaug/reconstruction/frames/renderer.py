"""Policy views rendered from the demonstration's own frames (image-based rendering).

The tube-guided augmentation needs the view of the policy camera at poses the demonstration
never flew. :class:`~tubeaug.vision.render.renderer.Renderer` draws them from the
reconstruction's baked texture, a re-sampled average of the frames; this renderer instead takes
every pixel's grey level from the demonstration frames themselves and uses the mesh only for
geometry:

1. **Depth.** One ray per pixel of the policy view (pixel centre, OpenCV convention) is cast
   into the mesh (Open3D ``RaycastingScene``: the GL renderer exposes no depth); the hit
   distance t along a direction whose camera z is 1 is the depth z_C, so the pixel's surface
   point is X = C + z R K^-1 [u, v, 1]^T (C, R: the view's camera centre and rotation, world I).
   Hits nearer than ``camera.near`` or beyond ``camera.far`` count as no surface, as in GL.
2. **Candidate frames.** Per view, a ``probe`` x ``probe`` grid of its pixels is projected into
   the ``preselect`` frames whose camera centres and look-at points are closest to the view's;
   a probe point is seen by a frame when it projects inside the frame, in front of it, and its
   depth matches the frame's own depth map of the mesh (the occlusion test below). Each seen
   probe scores cos(angle between the rays to the view's and the frame's centre)^angle_power
   times min(1, frame pixels per policy pixel). ``candidates`` frames are picked greedily: each
   pick maximises the score over the probes, with probes already seen by a pick discounted by
   ``overlap_discount``, so later picks fill what earlier ones miss.
3. **Warp.** Each candidate frame f maps a policy pixel of depth z to the homogeneous frame
   pixel h = a + z M [u, v, 1]^T with M = K_f R_f^T R K^-1 and a = K_f R_f^T (C - C_f); the
   frame pixel is (h_0 / h_2, h_1 / h_2) and the point's depth in the frame is h_2.
4. **Visibility.** The pixel counts for frame f when that position lies inside the frame and
   |D_f - h_2| <= depth_tolerance h_2 + depth_tolerance_m, D_f the frame's own depth map of the
   mesh at the nearest frame pixel (computed once, at construction): a point hidden behind
   another surface in the frame is never taken from it.
5. **Prefiltering.** A policy pixel covers rho frame pixels, rho = max(|d(u_f, v_f)/du|,
   |d(u_f, v_f)/dv|) by finite differences across neighbouring policy pixels (the smaller of
   the forward and backward difference, so that a depth edge does not count), as GL computes
   its texture level of detail. Each frame is stored as a mip chain (2 x 2 area averages, as GL's
   ``build_mipmaps``) and sampled bilinearly (``cv2.remap``) in levels l0 = floor(log2 r) and
   l0 + 1, r = rho 2^lod_bias, mixed with weight r / 2^l0 - 1 on the finer one's complement
   (trilinear like the GL renderer's own texture sampling, but linear in the footprint rather
   than in its logarithm between two levels, which needs no logarithm), so that the warped view
   is as sharp as a view rendered at the policy camera's resolution.
6. **Blend and fill.** The visible candidates are averaged with weights w_view *
   min(1, (d + 0.5) / border_px), w_view the candidate's mean probe score and d the distance
   [frame px] to the frame's border (no seams where a frame ends), rounded and capped at
   ``MAX_GREY`` = 254, since 255 means "no surface" to the augmentation. Pixels that no
   candidate sees are taken from ``fill`` (by default the GL renderer of the mesh with its
   baked texture; white where it has no surface, like every renderer here).

A view whose probe pixels no frame sees at all raises :class:`~tubeaug.errors.ConfigError`
naming its index and camera position before anything is rendered (``on_uncovered="raise"``, the
default: the augmentation pose lies outside what the demonstration photographed); with
``on_uncovered="fill"`` such a view is rendered entirely by ``fill`` and counted in
:class:`FrameRenderStats`.

Frames and units: world I (z up, metres); poses T_IC camera-to-world with the camera in the
OpenCV convention of :mod:`tubeaug.vision.camera.pinhole` (x right, y down the image, z along the
optical axis); pixel centres at integer (u, v) = (column, row), row 0 at the top; grey levels
uint8. Deterministic: every step is per view (the result does not depend on the batch or chunk
a view is drawn in, nor on ``threads``), so equal inputs give byte-identical images.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal, TypeVar

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.reconstruction.frames.warp import (
    FrameAtlas,
    cast_depth,
    pixel_directions,
    pixel_footprint,
    warp_pixels,
)
from tubeaug.reconstruction.raycast import raycasting_scene
from tubeaug.reconstruction.records import ImageStack
from tubeaug.vision.camera.pinhole import CameraConfig, invert_rigid
from tubeaug.vision.render.base import StateRendering, ViewRenderer, check_poses
from tubeaug.vision.render.renderer import Renderer
from tubeaug.vision.worlds.world import World, frozen_array

_T = TypeVar("_T")

#: Brightest grey level taken from a frame: 255 is every renderer's "no surface" (white).
MAX_GREY = 254




@dataclass(frozen=True, eq=False)
class FrameSet(ImageStack):
    """The demonstration's frames with the poses the reconstruction's texture was baked with.

    Attributes:
        images: (N, H, W) uint8 grey images, row 0 at the top.
        intrinsics: K (3, 3) [px] of all frames, OpenCV convention (pixel centres at integers),
            no lens distortion.
        poses: (N, 4, 4) camera-to-world T_IC [m, world frame I], camera in the OpenCV frame;
            for a reconstruction, its SfM poses after the Sim3 alignment (registered images
            only).
    """

    images: np.ndarray
    intrinsics: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        images = np.asarray(self.images)
        require(images.ndim == 3 and images.shape[0] > 0, "frames.images",
                f"must have shape (N, H, W) with N > 0 grey images, got {images.shape}")
        require(images.dtype == np.uint8, "frames.images", f"must be uint8, got {images.dtype}")
        require(min(images.shape[1:]) >= 8, "frames.images",
                f"must be at least 8 x 8 pixels, got {images.shape[2]} x {images.shape[1]}")
        object.__setattr__(self, "images", frozen_array(images, np.uint8))
        k = np.asarray(self.intrinsics, dtype=float)
        require(k.shape == (3, 3) and bool(np.all(np.isfinite(k))), "frames.intrinsics",
                f"must be a finite 3 x 3 matrix K, got shape {k.shape}")
        require(k[0, 0] > 0 and k[1, 1] > 0 and k[0, 1] == 0 and k[1, 0] == 0
                and bool(np.allclose(k[2], [0, 0, 1])), "frames.intrinsics",
                "must be a pinhole K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
        object.__setattr__(self, "intrinsics", frozen_array(k, np.float64))
        n = images.shape[0]
        poses = np.asarray(self.poses, dtype=float)
        require(poses.shape == (n, 4, 4), "frames.poses",
                f"must have shape ({n}, 4, 4), one camera-to-world pose per image, got "
                f"{poses.shape}")
        finite = np.all(np.isfinite(poses), axis=(1, 2))
        require(bool(finite.all()), "frames.poses",
                f"pose of frame {int(np.argmin(finite))} is not finite (drop unregistered "
                "frames)")
        rot = poses[:, :3, :3]
        err = np.abs(np.einsum("nji,njk->nik", rot, rot) - np.eye(3)).max(axis=(1, 2))
        bottom = np.abs(poses[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
        bad = np.flatnonzero((err > 1e-4) | (bottom > 1e-9) | (np.linalg.det(rot) <= 0))
        require(len(bad) == 0, "frames.poses",
                f"pose of frame {int(bad[0]) if len(bad) else -1} is not a rigid transform "
                "(orthonormal rotation, last row [0, 0, 0, 1])")
        object.__setattr__(self, "poses", frozen_array(poses, np.float64))


@dataclass(frozen=True)
class FrameRenderConfig:
    """Settings of :class:`FrameRenderer` (see the module docstring for each step).

    Attributes:
        candidates: frames blended per view (the best 1 to ``candidates`` that see a pixel).
        preselect: frames, nearest in camera centre and look-at point, probed per view.
        probe: side of the grid of probe pixels per view that chooses the candidates.
        depth_tolerance: visibility tolerance, relative to the point's depth in the frame.
        depth_tolerance_m: visibility tolerance added to it [m].
        levels: mip levels above each frame's own resolution (level l halves it l times).
        lod_bias: added to the level of detail log2(rho) [levels]; > 0 blurs, < 0 sharpens.
        border_px: blending weights ramp up over this distance from a frame's border [px].
        angle_power: a probe's score is cos(angle between the two viewing rays)^angle_power.
        overlap_discount: factor on the scores of probes already seen by a picked frame.
        on_uncovered: ``"raise"``: a view no frame sees is a ConfigError naming it;
            ``"fill"``: it is rendered entirely by the fill renderer.
        chunk: views processed together (bounds memory: about 200 bytes per pixel).
        threads: worker threads over chunks (numpy, OpenCV and Open3D release the GIL).
    """

    candidates: int = 3
    preselect: int = 12
    probe: int = 8
    depth_tolerance: float = 0.03
    depth_tolerance_m: float = 0.02
    levels: int = 4
    lod_bias: float = 0.0
    border_px: float = 4.0
    angle_power: float = 4.0
    overlap_discount: float = 0.3
    on_uncovered: Literal["raise", "fill"] = "raise"
    chunk: int = 64
    threads: int = 1

    def __post_init__(self) -> None:
        require(self.candidates >= 1, "frames_render.candidates", "must be >= 1")
        require(self.preselect >= self.candidates, "frames_render.preselect",
                f"must be >= candidates = {self.candidates}")
        require(self.probe >= 1, "frames_render.probe", "must be >= 1")
        require(0 <= self.depth_tolerance < 1, "frames_render.depth_tolerance",
                "must lie in [0, 1)")
        require(self.depth_tolerance_m >= 0, "frames_render.depth_tolerance_m", "must be >= 0")
        require(0 <= self.levels <= 12, "frames_render.levels", "must lie in [0, 12]")
        require(bool(np.isfinite(self.lod_bias)), "frames_render.lod_bias", "must be finite")
        require(self.border_px > 0, "frames_render.border_px", "must be positive")
        require(self.angle_power >= 0, "frames_render.angle_power", "must be >= 0")
        require(0 <= self.overlap_discount <= 1, "frames_render.overlap_discount",
                "must lie in [0, 1]")
        require(self.on_uncovered in ("raise", "fill"), "frames_render.on_uncovered",
                f"must be 'raise' or 'fill', got {self.on_uncovered!r}")
        require(self.chunk >= 1, "frames_render.chunk", "must be >= 1")
        require(self.threads >= 1, "frames_render.threads", "must be >= 1")


@dataclass(frozen=True)
class FrameRenderStats:
    """Where the pixels of the rendered views came from.

    Attributes:
        views: views rendered.
        pixels: their pixels (views x H x W).
        from_frames: pixels blended from demonstration frames.
        filled: pixels with a mesh surface that no candidate frame saw (from the fill).
        empty: pixels without a mesh surface within [near, far] (from the fill: white).
        uncovered_views: views no frame saw at all, rendered wholly by the fill
            (``on_uncovered="fill"``).
    """

    views: int = 0
    pixels: int = 0
    from_frames: int = 0
    filled: int = 0
    empty: int = 0
    uncovered_views: int = 0

    def __add__(self, other: FrameRenderStats) -> FrameRenderStats:
        return FrameRenderStats(self.views + other.views, self.pixels + other.pixels,
                                self.from_frames + other.from_frames,
                                self.filled + other.filled, self.empty + other.empty,
                                self.uncovered_views + other.uncovered_views)

    @property
    def frame_fraction(self) -> float:
        """Fraction of all pixels taken from the frames."""
        return self.from_frames / max(self.pixels, 1)

    @property
    def fill_fraction(self) -> float:
        """Fraction of all pixels with a surface that came from the fill."""
        return self.filled / max(self.pixels, 1)

    @property
    def empty_fraction(self) -> float:
        """Fraction of all pixels without a surface."""
        return self.empty / max(self.pixels, 1)


@dataclass(frozen=True, eq=False)
class FrameViews:
    """Views rendered by :meth:`FrameRenderer.render_views`.

    Attributes:
        images: (B, H, W) uint8 grey levels, row 0 at the top.
        from_frames: (B, H, W) bool, the pixel was blended from frames (else: the fill).
        stats: where the pixels came from, counted.
    """

    images: np.ndarray
    from_frames: np.ndarray
    stats: FrameRenderStats


@dataclass(frozen=True)
class _Plan:
    """Candidate frames of B views: (B, C) frame indices (-1: none) and weights (B, C)."""

    frames: np.ndarray
    weights: np.ndarray
    covered: np.ndarray


class FrameRenderer(StateRendering):
    """Policy-camera views whose pixels come from the demonstration's frames (module docstring).

    Args:
        mesh: the reconstruction's mesh [m, world frame I] (its geometry gives the depths).
        frames: the frames, their intrinsics and poses (:class:`FrameSet`).
        camera: the policy camera (default ``CameraConfig()``: 64 x 64, 100 deg, downward).
        cfg: settings (default ``FrameRenderConfig()``).
        fill: renders what no frame sees, with the same camera; default a GL
            :class:`~tubeaug.vision.render.renderer.Renderer` of ``mesh`` (its baked texture),
            owned and closed by this renderer. A given one is not closed here.

    Satisfies :class:`~tubeaug.vision.render.base.ViewRenderer`: ``render(poses)`` with poses
    T_IC (B, 4, 4) and ``render_states(x)`` with linear states (B, 8), both giving (B, H, W)
    uint8; ``stats`` counts where the pixels of every view rendered so far came from.

    Raises:
        ConfigError: inconsistent frames, poses or intrinsics; a fill renderer with another
            camera.
    """

    def __init__(self, mesh: World, frames: FrameSet, camera: CameraConfig | None = None,
                 cfg: FrameRenderConfig | None = None, fill: ViewRenderer | None = None
                 ) -> None:
        require(isinstance(mesh, World), "frames_render.mesh", "must be a World")
        require(isinstance(frames, FrameSet), "frames_render.frames", "must be a FrameSet")
        self.camera = camera if camera is not None else CameraConfig()
        self.cfg = cfg if cfg is not None else FrameRenderConfig()
        if fill is not None:
            require(fill.camera == self.camera, "frames_render.fill",
                    "must render with the same camera as this renderer")
        self.mesh, self.frames = mesh, frames
        self._scene = raycasting_scene(mesh.vertices, mesh.faces)
        w, h = frames.size
        gu, gv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        fu, fv = gu.ravel(), gv.ravel()
        depth = np.concatenate([cast_depth(self._scene, frames.poses[s:s + 16], frames.intrinsics,
                                       fu, fv, 1e-3, np.inf)
                                for s in range(0, len(frames), 16)])
        self._atlas = FrameAtlas(frames.images, depth.reshape(-1, h, w), self.cfg.levels)
        self._t_ci = invert_rigid(frames.poses)
        self._centres = frames.poses[:, :3, 3]
        self._lookat = self._look_at(frames.poses, depth, fu, fv, frames.intrinsics)
        cam = self.camera
        pu, pv = np.meshgrid(np.arange(cam.width, dtype=np.float32),
                             np.arange(cam.height, dtype=np.float32))
        self._pu, self._pv = pu.ravel(), pv.ravel()
        side = self.cfg.probe
        cols = ((np.arange(min(side, cam.width)) + 0.5) * cam.width / min(side, cam.width))
        rows = ((np.arange(min(side, cam.height)) + 0.5) * cam.height / min(side, cam.height))
        qu, qv = np.meshgrid(np.floor(cols), np.floor(rows))
        self._qu, self._qv = qu.ravel().astype(np.float32), qv.ravel().astype(np.float32)
        self._owns_fill = fill is None
        self._fill: ViewRenderer | None = fill if fill is not None else Renderer(mesh, cam)
        self._lod_scale = np.float32(2.0 ** self.cfg.lod_bias)
        self.stats = FrameRenderStats()

    @staticmethod
    def _look_at(poses: np.ndarray, depth: np.ndarray, u: np.ndarray, v: np.ndarray,
                 k: np.ndarray) -> np.ndarray:
        """Mean surface point (N, 3) each frame sees (its centre where it sees none)."""
        step = max(1, len(u) // 1024)
        z = depth[:, ::step].astype(float)
        d = pixel_directions(poses, k, u[::step], v[::step]).astype(float)
        pts = poses[:, None, :3, 3] + d * np.where(np.isfinite(z), z, 0.0)[..., None]
        n = np.isfinite(z).sum(1)
        mean = np.where(np.isfinite(z)[..., None], pts, 0.0).sum(1) / np.maximum(n, 1)[:, None]
        return np.where((n > 0)[:, None], mean, poses[:, :3, 3])

    # -- the contract -----------------------------------------------------------------------

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the fill renderer if this renderer made it."""
        fill = getattr(self, "_fill", None)
        if fill is not None and self._owns_fill:
            fill.close()
        self._fill = None

    def render(self, poses: np.ndarray) -> np.ndarray:
        """Images (B, H, W) uint8 of camera poses T_IC (B, 4, 4); adds to ``stats``.

        Raises:
            ConfigError: a pose no frame covers (``on_uncovered="raise"``), before any view is
                rendered; bad poses.
        """
        views = self.render_views(poses)
        self.stats = self.stats + views.stats
        return views.images

    def render_views(self, poses: np.ndarray) -> FrameViews:
        """The images of :meth:`render` with the pixels taken from frames and the statistics
        of this call alone (``stats`` is not updated)."""
        poses = check_poses(poses)
        if self._fill is None:
            raise ConfigError("frames_render", "is closed")
        cam, cfg = self.camera, self.cfg
        starts = list(range(0, len(poses), cfg.chunk))
        plans = self._map(lambda s: self._plan(poses[s:s + cfg.chunk]), starts)
        covered = np.concatenate([p.covered for p in plans]) if plans else np.zeros(0, bool)
        if cfg.on_uncovered == "raise" and not covered.all():
            self._refuse(poses, covered)
        out = np.empty((len(poses), cam.height, cam.width), np.uint8)
        mask = np.empty((len(poses), cam.height, cam.width), bool)
        parts = self._map(lambda i: self._draw(poses[starts[i]:starts[i] + cfg.chunk], plans[i],
                                               out[starts[i]:starts[i] + cfg.chunk],
                                               mask[starts[i]:starts[i] + cfg.chunk]),
                          range(len(plans)))
        stats = FrameRenderStats()
        for part in parts:
            stats = stats + part
        need = ~mask.all(axis=(1, 2))
        if need.any():  # in the calling thread: the fill may hold a GL context current here
            fill = self._fill.render(poses[need])
            out[need] = np.where(mask[need], out[need], fill)
        return FrameViews(out, mask, stats)

    # -- the steps --------------------------------------------------------------------------

    def _map(self, fn: Callable[[int], _T], items: Iterable[int]) -> list[_T]:
        """``fn`` over ``items`` in order, on ``cfg.threads`` threads."""
        todo = list(items)
        if self.cfg.threads == 1 or len(todo) < 2:
            return [fn(i) for i in todo]
        with ThreadPoolExecutor(self.cfg.threads) as pool:
            return list(pool.map(fn, todo))

    def _refuse(self, poses: np.ndarray, covered: np.ndarray) -> None:
        bad = np.flatnonzero(~covered)
        i = int(bad[0])
        c = poses[i, :3, 3]
        near = float(np.linalg.norm(self._centres - c, axis=1).min())
        more = f" (and {len(bad) - 1} more of the {len(poses)} poses)" if len(bad) > 1 else ""
        raise ConfigError("poses", f"pose {i} (camera at x = {c[0]:.2f}, y = {c[1]:.2f}, "
                                   f"z = {c[2]:.2f} m) is covered by no demonstration frame: "
                                   f"none of its {len(self._qu)} probe pixels shows a mesh "
                                   "point that a frame sees (nearest frame camera "
                                   f"{near:.2f} m away){more}; sample poses inside what the "
                                   "demonstration photographed, or set "
                                   "on_uncovered='fill' to render such views from the mesh")

    def _plan(self, poses: np.ndarray) -> _Plan:
        """Candidate frames and their weights for views ``poses`` (B, 4, 4), from the probes."""
        cam, cfg = self.camera, self.cfg
        b, p = len(poses), len(self._qu)
        k = cam.intrinsics
        z = cast_depth(self._scene, poses, k, self._qu, self._qv, cam.near, cam.far)
        hit = np.isfinite(z)
        z = np.where(hit, z, 1.0).astype(np.float32)
        d = pixel_directions(poses, k, self._qu, self._qv).astype(float)
        pts = poses[:, None, :3, 3] + d * np.where(hit, z, 0.0)[..., None]
        n_hit = hit.sum(1)
        look = (np.where(hit[..., None], pts, 0.0).sum(1) / np.maximum(n_hit, 1)[:, None])
        centre = poses[:, :3, 3]
        dist = (np.linalg.norm(centre[:, None] - self._centres[None], axis=2)
                + np.linalg.norm(look[:, None] - self._lookat[None], axis=2))
        m = min(cfg.preselect, len(self.frames))
        near = np.argsort(dist, axis=1, kind="stable")[:, :m]  # (B, M)
        score = np.zeros((b, m, p))
        seen = np.zeros((b, m, p), bool)
        to_view = centre[:, None] - pts
        to_view /= np.maximum(np.linalg.norm(to_view, axis=2, keepdims=True), 1e-9)
        fw, fh = self.frames.size
        kf = self.frames.intrinsics
        for j in range(m):
            f = near[:, j]
            uf, vf, zf = warp_pixels(poses, k, z, self._qu, self._qv, self._t_ci[f], kf)
            ok = self._visible(f, uf, vf, zf, hit, fw, fh)[0]
            to_frame = self._centres[f][:, None] - pts
            to_frame /= np.maximum(np.linalg.norm(to_frame, axis=2, keepdims=True), 1e-9)
            cos = np.clip((to_view * to_frame).sum(2), 0.0, 1.0)
            ratio = (kf[0, 0] / np.maximum(zf, 1e-6)) / (k[0, 0] / z)
            score[:, j] = np.where(ok, cos ** cfg.angle_power * np.minimum(ratio, 1.0), 0.0)
            seen[:, j] = ok
        frames = np.full((b, cfg.candidates), -1, np.int64)
        weights = np.zeros((b, cfg.candidates))
        resid = np.ones((b, p))
        taken = np.zeros((b, m), bool)
        rows = np.arange(b)
        for c in range(min(cfg.candidates, m)):
            gain = np.where(taken, -1.0, (score * resid[:, None]).sum(2))
            best = np.argmax(gain, axis=1)
            good = gain[rows, best] > 0
            taken[rows, best] = True
            frames[good, c] = near[rows, best][good]
            s, n = score[rows, best].sum(1), seen[rows, best].sum(1)
            weights[good, c] = (s / np.maximum(n, 1))[good]
            resid *= np.where(seen[rows, best], cfg.overlap_discount, 1.0)
        return _Plan(frames, weights, frames[:, 0] >= 0)

    def _visible(self, f: np.ndarray, uf: np.ndarray, vf: np.ndarray, zf: np.ndarray,
                 hit: np.ndarray, fw: int, fh: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(B, Q) bool: the point lies inside frame f (B,), in front of it, and the frame's own
        depth of the mesh there matches its depth (not hidden behind another surface); and the
        frame pixel (u_f, v_f) clamped into the frame (B, Q) each."""
        cfg = self.cfg
        inside = hit & (zf > 1e-3) & (uf >= 0) & (uf <= fw - 1) & (vf >= 0) & (vf <= fh - 1)
        uc = np.clip(uf, 0, fw - 1).astype(np.float32, copy=False)
        vc = np.clip(vf, 0, fh - 1).astype(np.float32, copy=False)
        dm = self._atlas.depth_at(f, uc, vc)
        close = np.abs(dm - zf) <= cfg.depth_tolerance * zf + cfg.depth_tolerance_m
        return inside & close, uc, vc

    def _draw(self, poses: np.ndarray, plan: _Plan, out: np.ndarray, mask: np.ndarray
              ) -> FrameRenderStats:
        """Blend the frames' pixels of views ``poses`` (B, 4, 4) with their ``plan`` into
        ``out`` (B, H, W) and mark them in ``mask`` (B, H, W); the rest is left to the fill."""
        cam, cfg = self.camera, self.cfg
        b = len(poses)
        k = cam.intrinsics
        z = cast_depth(self._scene, poses, k, self._pu, self._pv, cam.near, cam.far)
        hit = np.isfinite(z)
        zz = np.where(hit, z, 1.0).astype(np.float32)
        num = np.zeros(z.shape, np.float32)
        den = np.zeros(z.shape, np.float32)
        fw, fh = self.frames.size
        kf = self.frames.intrinsics
        for c in range(plan.frames.shape[1]):
            use = plan.frames[:, c] >= 0
            if not use.any():
                continue
            f = np.where(use, plan.frames[:, c], 0)
            uf, vf, zf = warp_pixels(poses, k, zz, self._pu, self._pv, self._t_ci[f], kf)
            ok, uc, vc = self._visible(f, uf, vf, zf, hit, fw, fh)
            ok &= use[:, None]
            rho = pixel_footprint(uc, vc, ok, (cam.height, cam.width)) * self._lod_scale
            grey = self._atlas.grey_at(f, uc, vc, rho)
            edge = np.minimum(np.minimum(uc, fw - 1 - uc), np.minimum(vc, fh - 1 - vc))
            wgt = np.minimum(1.0, (edge + 0.5) / np.float32(cfg.border_px))
            wgt *= ok * plan.weights[:, c, None].astype(np.float32)
            num += wgt * grey
            den += wgt
        seen = den > 0
        with np.errstate(invalid="ignore", divide="ignore"):
            warped = np.clip(np.rint(num / (den + ~seen)), 0, MAX_GREY).astype(np.uint8)
        out[:] = warped.reshape(out.shape)
        mask[:] = seen.reshape(mask.shape)
        covered = plan.covered
        return FrameRenderStats(b, int(z.size), int(seen.sum()), int((hit & ~seen).sum()),
                                int((~hit).sum()), int((~covered).sum()))
