"""CPU frustum culling of large meshes: faces sorted into cells, a visibility test per view."""

from __future__ import annotations

import numpy as np

from tubeaug.vision.worlds.world import World


class Cells:
    """Faces sorted into cubic cells with their bounding boxes, for per-view frustum culling."""

    def __init__(self, world: World, cell: float) -> None:
        tri = world.vertices[world.faces]
        key = np.floor(tri.mean(axis=1) / cell).astype(np.int64)
        _, cell_of_face = np.unique(key, axis=0, return_inverse=True)
        cell_of_face = cell_of_face.reshape(-1)
        self.order = np.argsort(cell_of_face, kind="stable")
        sorted_cells = cell_of_face[self.order]
        n_cells = int(sorted_cells.max()) + 1
        self.start = np.searchsorted(sorted_cells, np.arange(n_cells))
        self.count = np.bincount(sorted_cells, minlength=n_cells)
        lo = np.full((n_cells, 3), np.inf)
        hi = np.full((n_cells, 3), -np.inf)
        np.minimum.at(lo, cell_of_face, tri.min(axis=1))
        np.maximum.at(hi, cell_of_face, tri.max(axis=1))
        corners = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(8, 3)
        # (C, 8, 4) homogeneous corners of each cell's box
        pts = np.where(corners[None], hi[:, None], lo[:, None])
        self.corners = np.concatenate([pts, np.ones(pts.shape[:2] + (1,))], axis=-1)

    def visible_ranges(self, mvp: np.ndarray) -> list[tuple[int, int]]:
        """(first face, face count) ranges of the cells a clip matrix ``mvp`` (4, 4) can see."""
        clip = self.corners @ mvp.T  # (C, 8, 4)
        w = clip[..., 3]
        outside = np.zeros(len(clip), bool)
        for axis in range(3):
            outside |= np.all(clip[..., axis] > w, axis=1) | np.all(clip[..., axis] < -w, axis=1)
        vis = np.flatnonzero(~outside)
        ranges: list[tuple[int, int]] = []
        for c in vis:
            s, n = int(self.start[c]), int(self.count[c])
            if ranges and ranges[-1][0] + ranges[-1][1] == s:
                ranges[-1] = (ranges[-1][0], ranges[-1][1] + n)
            else:
                ranges.append((s, n))
        return ranges
