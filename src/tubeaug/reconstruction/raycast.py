"""The one ray-cast scene of a triangle mesh (Open3D's ``RaycastingScene``), for the
reconstruction's evaluation and the image-based renderer's depths."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import open3d as o3d


def raycasting_scene(vertices: np.ndarray, faces: np.ndarray
                     ) -> o3d.t.geometry.RaycastingScene:
    """An Open3D RaycastingScene of one triangle mesh (vertices (V, 3) [m], faces (F, 3))."""
    import open3d as o3d
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3c.Tensor(np.ascontiguousarray(vertices, np.float32), o3c.float32, cpu),
                        o3c.Tensor(np.ascontiguousarray(faces, np.uint32), o3c.uint32, cpu))
    return scene
