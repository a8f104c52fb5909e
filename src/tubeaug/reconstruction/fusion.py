"""A surface from the depth maps: TSDF fusion, marching cubes, clean-up and decimation (Open3D).

The depth maps are fused in a sparse truncated signed distance volume (Open3D's tensor
``VoxelBlockGrid`` on the CPU; voxels seen by fewer than ``min_weight`` depth maps are left out,
which removes most stereo outliers), and its zero level set is extracted by marching cubes. Small
connected components (floating blobs of wrong matches) are dropped, then quadric decimation
brings the mesh to ``target_triangles``: the room's surfaces are smooth, the rasteriser's cost
grows with triangles, and the appearance is kept in the texture instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tubeaug.errors import ConfigError
from tubeaug.reconstruction.config import FusionConfig
from tubeaug.reconstruction.stages import Progress
from tubeaug.reconstruction.stereo import DepthMaps
from tubeaug.reconstruction.summaries import SurfaceSummary
from tubeaug.vision.camera.pinhole import invert_rigid

if TYPE_CHECKING:
    import open3d as o3d


@dataclass(frozen=True, eq=False)
class SurfaceMesh:
    """An untextured triangle mesh in the world frame.

    Attributes:
        vertices: (V, 3) float64 positions [m, world frame].
        faces: (F, 3) int32 vertex indices.
    """

    vertices: np.ndarray
    faces: np.ndarray

    @property
    def area_m2(self) -> float:
        """Total surface area [m^2]."""
        v = self.vertices[self.faces]
        return float(0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]),
                                          axis=1).sum())


def to_legacy(mesh: SurfaceMesh) -> o3d.geometry.TriangleMesh:
    """The mesh as an ``open3d.geometry.TriangleMesh``."""
    import open3d as o3d

    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                     o3d.utility.Vector3iVector(mesh.faces.astype(np.int32)))


def from_legacy(mesh: o3d.geometry.TriangleMesh) -> SurfaceMesh:
    """A SurfaceMesh of an ``open3d.geometry.TriangleMesh``."""
    return SurfaceMesh(np.asarray(mesh.vertices, dtype=float).reshape(-1, 3),
                       np.asarray(mesh.triangles, dtype=np.int32).reshape(-1, 3))


def fuse(depth: DepthMaps, cfg: FusionConfig, progress: Progress | None = None) -> SurfaceMesh:
    """Marching-cubes surface of the TSDF of all depth maps (not yet cleaned).

    Raises:
        ConfigError: when the depth maps hold no surface seen often enough.
    """
    import open3d as o3d
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
        attr_channels=(o3c.SizeVector([1]), o3c.SizeVector([1])), voxel_size=cfg.voxel_m,
        block_resolution=8, block_count=20000, device=cpu)
    for n in range(len(depth)):
        d = np.ascontiguousarray(depth.depth[n].astype(np.float32)[..., None])
        d[d > cfg.max_depth_m] = 0.0
        if not np.any(d > 0):
            continue
        image = o3d.t.geometry.Image(o3c.Tensor(d, o3c.float32, cpu))
        k = o3c.Tensor(depth.intrinsics[n], o3c.float64, cpu)
        ext = o3c.Tensor(invert_rigid(depth.poses[n]), o3c.float64, cpu)
        blocks = grid.compute_unique_block_coordinates(
            image, k, ext, depth_scale=1.0, depth_max=cfg.max_depth_m,
            trunc_voxel_multiplier=cfg.trunc_voxels)
        grid.integrate(blocks, image, k, ext, depth_scale=1.0, depth_max=cfg.max_depth_m,
                       trunc_voxel_multiplier=cfg.trunc_voxels)
        if progress is not None:
            progress(n + 1, len(depth))
    mesh: o3d.geometry.TriangleMesh | None
    try:
        mesh = grid.extract_triangle_mesh(weight_threshold=cfg.min_weight).to_legacy()
    except RuntimeError:  # Open3D raises on an empty extraction
        mesh = None
    if mesh is None or len(mesh.triangles) == 0:
        raise ConfigError("images", f"the {len(depth)} depth maps hold no surface seen by at "
                                    f"least {cfg.min_weight:g} of them (fusion.min_weight): "
                                    "stereo matching found no consistent depth")
    return from_legacy(mesh)


def clean_and_simplify(mesh: SurfaceMesh, cfg: FusionConfig
                       ) -> tuple[SurfaceMesh, SurfaceSummary]:
    """Drop small components and degenerate parts, decimate to ``cfg.target_triangles``.

    Returns:
        The simplified mesh and counts (triangles before and after, components dropped).

    Raises:
        ConfigError: when nothing is left (all components smaller than the minimum area).
    """
    m = to_legacy(mesh)
    before = len(m.triangles)
    cluster_of, _, cluster_area = m.cluster_connected_triangles()
    clusters, areas = np.asarray(cluster_of), np.asarray(cluster_area)
    small = areas < cfg.min_component_m2
    m.remove_triangles_by_mask(small[clusters])
    m.remove_unreferenced_vertices()
    if len(m.triangles) == 0:
        raise ConfigError("fusion.min_component_m2", f"every surface piece is smaller than "
                                                     f"{cfg.min_component_m2} m^2; the fused "
                                                     "surface is fragments only")
    if len(m.triangles) > cfg.target_triangles:
        m = m.simplify_quadric_decimation(cfg.target_triangles)
    m.remove_degenerate_triangles()
    m.remove_duplicated_triangles()
    m.remove_duplicated_vertices()
    m.remove_non_manifold_edges()
    m.remove_unreferenced_vertices()
    out = from_legacy(m)
    return out, SurfaceSummary(before, int(small.sum()), int((~small).sum()), len(out.faces),
                               len(out.vertices), out.area_m2)
