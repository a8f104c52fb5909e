"""A texture atlas for the mesh, baked from the demonstration's images.

The atlas comes from xatlas (charts cut and packed into the unit square, deterministically).
The images are baked into it by hand, because Open3D's ``project_images_to_albedo`` is far too
slow for a reconstruction that must take minutes (``docs/reconstruction.md``) and blends all
views equally. The baking here:

1. rasterises every triangle into the atlas (``cv2.fillConvexPoly`` of triangle ids) and gives
   each texel its 3D point (barycentric interpolation) and the triangle's normal; texels up to
   ``2 * gutter`` outside a chart take the nearest chart texel's triangle (extrapolated point),
   so that mipmaps do not bleed the background into the charts;
2. per image, casts one ray per pixel into the mesh (Open3D ``RaycastingScene``) for a depth map
   and the ids of the triangles it sees; the texels of those triangles are projected into the
   image, and a texel counts as seen when its depth matches the ray's (an occlusion test);
3. averages the seen grey levels (bilinear, ``cv2.remap``) weighted by
   (cos(viewing angle) / distance)^p, so that close, head-on views dominate.

Texels that no image saw keep ``hole_value`` (white, as where there is no surface at all).
UV convention: OBJ's, v = 0 at the bottom row of the image (as
:class:`tubeaug.vision.worlds.world.World`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.errors import ConfigError, require
from tubeaug.reconstruction.config import TextureConfig
from tubeaug.reconstruction.fusion import SurfaceMesh
from tubeaug.reconstruction.stages import Progress
from tubeaug.vision.camera.pinhole import invert_rigid

if TYPE_CHECKING:
    import open3d as o3d


@dataclass(frozen=True, eq=False)
class TexturedMesh:
    """A mesh with per-vertex texture coordinates into one grayscale texture.

    Attributes:
        vertices: (V, 3) positions [m, world frame].
        faces: (F, 3) int32 vertex indices.
        uv: (V, 2) texture coordinates, v = 0 at the bottom row of ``texture``.
        texture: (S, S) uint8 grey levels, row 0 at the top.
        seen: (S, S) bool, the texel lies on the mesh and some image saw it.
        on_mesh: (S, S) bool, the texel lies inside a chart (not in the gutter or background).
    """

    vertices: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    texture: np.ndarray
    seen: np.ndarray
    on_mesh: np.ndarray

    @property
    def seen_fraction(self) -> float:
        """Fraction of the texels on the mesh that some image saw."""
        return float((self.seen & self.on_mesh).sum() / max(int(self.on_mesh.sum()), 1))


def uv_atlas(mesh: SurfaceMesh, cfg: TextureConfig, threads: int = 1) -> np.ndarray:
    """Per-corner texture coordinates (F, 3, 2) in [0, 1] of an xatlas atlas of ``mesh``.

    xatlas (charts by angle and area distortion, packed into one square atlas of ``cfg.size``
    texels with ``cfg.gutter`` texels of padding) is deterministic: the same mesh gives the
    same atlas, hence the same texture and the same augmentation images, run after run. Open3D's
    UVAtlas, used before, packs its charts differently on every call, even on one thread.
    ``threads`` is kept for the call's signature; xatlas decides its own.
    """
    import xatlas

    del threads
    atlas = xatlas.Atlas()
    atlas.add_mesh(np.ascontiguousarray(mesh.vertices, np.float32),
                   np.ascontiguousarray(mesh.faces, np.uint32))
    pack = xatlas.PackOptions()
    pack.resolution = int(cfg.size)
    pack.padding = int(round(cfg.gutter))
    pack.bilinear = True
    try:
        atlas.generate(xatlas.ChartOptions(), pack)
    except RuntimeError as e:
        raise ConfigError("texture", f"UV atlas failed on the mesh ({e})") from None
    require(atlas.atlas_count == 1, "texture.size",
            f"the mesh's charts need {atlas.atlas_count} atlases of {cfg.size} texels; "
            "raise texture.size")
    _, indices, uvs = atlas[0]
    require(len(indices) == len(mesh.faces), "texture",
            f"the atlas has {len(indices)} triangles, the mesh {len(mesh.faces)}")
    return np.asarray(uvs, float)[np.asarray(indices)].reshape(len(mesh.faces), 3, 2)


def _rasterise(corner_uv: np.ndarray, size: int, grow: int) -> tuple[np.ndarray, np.ndarray]:
    """Triangle id per texel (S, S) int32, -1 off the charts, with the charts grown by ``grow``
    texels; and the mask (S, S) of the texels inside the charts before growing."""
    import cv2
    from scipy import ndimage

    ids = np.full((size, size), -1, np.int32)
    shift = 4
    px = np.empty_like(corner_uv)
    px[..., 0] = corner_uv[..., 0] * size - 0.5
    px[..., 1] = (1.0 - corner_uv[..., 1]) * size - 0.5
    pts = np.round(px * (1 << shift)).astype(np.int32)
    for f in range(len(pts)):
        cv2.fillConvexPoly(ids, pts[f], int(f), lineType=cv2.LINE_8, shift=shift)
    core = ids >= 0
    if grow > 0:
        dist, (ri, ci) = ndimage.distance_transform_edt(ids < 0, return_indices=True)
        near = (ids < 0) & (dist <= grow)
        ids[near] = ids[ri[near], ci[near]]
    return ids, core


def _texel_points(ids: np.ndarray, corner_uv: np.ndarray, corners: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, cols (M,) of the texels on charts and their 3D points (M, 3) on their triangles."""
    size = ids.shape[0]
    rows, cols = np.nonzero(ids >= 0)
    tri = ids[rows, cols]
    uv = np.stack([(cols + 0.5) / size, 1.0 - (rows + 0.5) / size], axis=1)
    a, b, c = corner_uv[tri, 0], corner_uv[tri, 1], corner_uv[tri, 2]
    v0, v1, v2 = b - a, c - a, uv - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = d00 * d11 - d01 * d01
    den = np.where(np.abs(den) < 1e-20, 1e-20, den)
    w1 = np.clip((d11 * d20 - d01 * d21) / den, 0.0, 1.0)
    w2 = np.clip((d00 * d21 - d01 * d20) / den, 0.0, 1.0)
    s = w1 + w2
    over = s > 1.0
    w1[over] /= s[over]
    w2[over] /= s[over]
    w0 = 1.0 - w1 - w2
    c = corners[tri]
    p = c[:, 0] * w0[:, None] + c[:, 1] * w1[:, None] + c[:, 2] * w2[:, None]
    return rows, cols, p


def sample_bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Grey levels (M,) of ``image`` at pixel coordinates (u, v) (M,), bilinear (cv2.remap)."""
    import cv2

    m = len(u)
    cols = 4096
    rows = -(-m // cols)
    maps = np.zeros((2, rows * cols), np.float32)
    maps[0, :m], maps[1, :m] = u, v
    out = cv2.remap(image, maps[0].reshape(rows, cols), maps[1].reshape(rows, cols),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(-1)[:m].astype(float)


def _scene(mesh: SurfaceMesh) -> o3d.t.geometry.RaycastingScene:
    import open3d as o3d
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    tm = o3d.t.geometry.TriangleMesh()
    tm.vertex.positions = o3c.Tensor(mesh.vertices.astype(np.float32), o3c.float32, cpu)
    tm.triangle.indices = o3c.Tensor(mesh.faces.astype(np.int32), o3c.int32, cpu)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(tm)
    return scene


def pixel_rays(t_ic: np.ndarray, k: np.ndarray, width: int, height: int) -> np.ndarray:
    """Rays (H, W, 6) [origin, direction] through every pixel centre; the direction's camera z
    is 1, so a ray's hit distance t is the depth z_C."""
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    cam = np.stack([(u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1], np.ones_like(u)], -1)
    dirs = cam @ t_ic[:3, :3].T
    origin = np.broadcast_to(t_ic[:3, 3], dirs.shape)
    return np.concatenate([origin, dirs], axis=-1).astype(np.float32)


def bake(mesh: SurfaceMesh, corner_uv: np.ndarray, images: np.ndarray, poses: np.ndarray,
         registered: np.ndarray, k: np.ndarray, cfg: TextureConfig, voxel_m: float,
         progress: Progress | None = None) -> TexturedMesh:
    """Bake the registered images into the atlas ``corner_uv`` (F, 3, 2) of ``mesh``.

    Args:
        mesh: the surface [m, world frame].
        corner_uv: texture coordinates of each triangle's corners.
        images: (N, H, W) uint8; poses: (N, 4, 4) T_IC; registered: (N,) bool; k: (3, 3).
        cfg: atlas size, weighting, visibility tolerance, hole value.
        voxel_m: the fusion's voxel size [m], added to the visibility tolerance.
        progress: optional callable(done, total).
    """
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    size = cfg.size
    ids, core = _rasterise(corner_uv, size, int(round(2 * cfg.gutter)))
    corners = mesh.vertices[mesh.faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    rows, cols, points = _texel_points(ids, corner_uv, corners)
    tri = ids[rows, cols]
    num = np.zeros(len(rows))
    den = np.zeros(len(rows))
    scene = _scene(mesh)
    h, w = images.shape[1:]
    frames = np.flatnonzero(registered)
    for n, i in enumerate(frames):
        hit = scene.cast_rays(o3c.Tensor(pixel_rays(poses[i], k, w, h), o3c.float32, cpu))
        depth = hit["t_hit"].numpy()
        seen_tri = np.zeros(len(mesh.faces) + 1, bool)
        seen_tri[hit["primitive_ids"].numpy().ravel().astype(np.int64).clip(0, len(mesh.faces))] \
            = True
        seen_tri[-1] = False
        sel = np.flatnonzero(seen_tri[tri])
        t_ci = invert_rigid(poses[i])
        pc = points[sel] @ t_ci[:3, :3].T + t_ci[:3, 3]
        z = pc[:, 2]
        front = z > 1e-3
        sel, pc, z = sel[front], pc[front], z[front]
        u = k[0, 0] * pc[:, 0] / z + k[0, 2]
        v = k[1, 1] * pc[:, 1] / z + k[1, 2]
        inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
        sel, u, v, z = sel[inside], u[inside], v[inside], z[inside]
        d_ray = depth[np.round(v).astype(int), np.round(u).astype(int)]
        visible = np.abs(d_ray - z) <= cfg.depth_tolerance * z + voxel_m
        sel, u, v, z = sel[visible], u[visible], v[visible], z[visible]
        if len(sel) == 0:
            continue
        grey = sample_bilinear(images[i], u, v)
        ray = poses[i][:3, 3] - points[sel]
        dist = np.linalg.norm(ray, axis=1)
        cos = np.abs((ray * normals[tri[sel]]).sum(1)) / np.maximum(dist, 1e-9)
        wgt = (np.maximum(cos, 1e-3) / np.maximum(dist, 1e-3)) ** cfg.weight_power
        num[sel] += wgt * grey
        den[sel] += wgt
        if progress is not None:
            progress(n + 1, len(frames))
    texture = np.full((size, size), cfg.hole_value, np.uint8)
    seen = np.zeros((size, size), bool)
    ok = den > 0
    texture[rows[ok], cols[ok]] = np.clip(np.round(num[ok] / den[ok]), 0, 255).astype(np.uint8)
    seen[rows[ok], cols[ok]] = True
    verts, faces, uv = _unshare(mesh, corner_uv)
    return TexturedMesh(verts, faces, uv, texture, seen, core)


def _unshare(mesh: SurfaceMesh, corner_uv: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices with one texture coordinate each (a vertex on a chart seam is duplicated)."""
    key = np.concatenate([mesh.faces.reshape(-1, 1).astype(float),
                          np.round(corner_uv.reshape(-1, 2) * 2**20)], axis=1)
    uniq, inverse = np.unique(key, axis=0, return_inverse=True)
    verts = mesh.vertices[uniq[:, 0].astype(int)]
    uv = uniq[:, 1:] / 2**20
    return verts, inverse.reshape(-1, 3).astype(np.int32), uv
