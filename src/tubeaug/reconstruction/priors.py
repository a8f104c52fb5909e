"""Geometric priors of a room where stereo finds too little: a floor plane and four walls.

When the images have too little texture for structure from motion and dense stereo, the
reconstruction still has the ESTIMATED camera poses (world frame, z up) and whatever sparse
points the triangulation at those poses found. From them:

* **Floor**: a horizontal plane. Its height is measured when at least ``min_floor_points``
  sparse points, and at least ``min_plane_fraction`` of those at least ``floor_clearance_m``
  below the lowest camera, lie within ``floor_band_m`` of one height (the densest 5 cm height
  bin, refined to the median of the points in its band); otherwise it is ASSUMED at
  ``floor_z_m`` of the world frame. (On a striped pitch the few triangulated points are
  mostly wrong matches along the repeated pattern and scatter over metres: the fraction rule
  refuses them.) The poses alone cannot give the floor: they fix where the cameras are, not how far
  below them the floor lies. What gives it is the world frame itself: the estimator's frame of
  the project's worlds (and of a vehicle whose estimator is initialised on the floor) has the
  floor at z = 0.
* **Walls**: four vertical planes aligned with the world frame's axes, from the floor to
  ``wall_height_m`` above it. On each side, the plane of the sparse points beyond the camera
  centres' bounds and above the floor band (as for the floor, within ``wall_band_m``) when
  there are at least ``min_wall_points`` of them; otherwise ``wall_margin_m`` outside the
  bounds (assumed).

The planes are split into cells of at most ``cell_m`` (so that texture baking projects only the
cells an image sees) and textured like any reconstructed surface by projecting the images onto
them (:mod:`tubeaug.reconstruction.texture`). No ceiling: it stays a hole (white), as in the
other paths.
"""

from __future__ import annotations

import numpy as np

from tubeaug.errors import ConfigError
from tubeaug.reconstruction.config import FallbackConfig
from tubeaug.reconstruction.fusion import SurfaceMesh
from tubeaug.reconstruction.summaries import PlaneSource

HEIGHT_BIN_M = 0.05  # bin of the floor height histogram [m]
MEASURED, ASSUMED = "sparse points", "assumed"


def image_contrast(images: np.ndarray) -> float:
    """Median over the images (N, H, W) of their 1st-99th percentile grey-level spread."""
    lo, hi = np.percentile(images.reshape(len(images), -1), [1, 99], axis=1)
    return float(np.median(hi - lo))


def require_content(images: np.ndarray, cfg: FallbackConfig) -> float:
    """The images' contrast (:func:`image_contrast`).

    Raises:
        ConfigError: it is under ``cfg.min_contrast``: nothing can be made of the images, not
            even a texture for the priors.
    """
    contrast = image_contrast(images)
    if contrast < cfg.min_contrast:
        raise ConfigError("images", f"too little texture to reconstruct anything: the images' "
                                    f"median grey-level spread (1st-99th percentile) is "
                                    f"{contrast:.1f} < fallback.min_contrast = "
                                    f"{cfg.min_contrast:g}; structure from motion registered "
                                    "too few of them and a texture projected from them would "
                                    "be one grey (a constant, black or blurred scene)")
    return contrast


def _plane_at(values: np.ndarray, cfg: FallbackConfig, band_m: float, min_points: int
              ) -> tuple[float, int] | None:
    """The coordinate of one plane through ``values`` (one coordinate of the points) and its
    support: the densest 5 cm bin, refined to the median of the values within ``band_m`` of
    it; None unless that band holds ``min_points`` and at least ``cfg.min_plane_fraction`` of
    the values (the points of a repetitive pattern, matched wrongly, scatter instead)."""
    if len(values) < min_points:
        return None
    edges = np.arange(values.min(), values.max() + 2 * HEIGHT_BIN_M, HEIGHT_BIN_M)
    counts, edges = np.histogram(values, edges)
    peak = 0.5 * (edges[np.argmax(counts)] + edges[np.argmax(counts) + 1])
    band = values[np.abs(values - peak) <= band_m]
    if len(band) < min_points or len(band) < cfg.min_plane_fraction * len(values):
        return None
    return float(np.median(band)), int(len(band))


def floor_plane(points: np.ndarray, centres: np.ndarray, cfg: FallbackConfig) -> PlaneSource:
    """The floor's height from the sparse points (N, 3) below the camera centres (M, 3), or
    the assumed ``cfg.floor_z_m``."""
    below = points[points[:, 2] < centres[:, 2].min() - cfg.floor_clearance_m, 2]
    plane = _plane_at(below, cfg, cfg.floor_band_m, cfg.min_floor_points)
    if plane is not None:
        return PlaneSource("floor", plane[0], MEASURED, plane[1])
    return PlaneSource("floor", float(cfg.floor_z_m), ASSUMED, 0)


def wall_planes(points: np.ndarray, centres: np.ndarray, floor_z: float, cfg: FallbackConfig
                ) -> tuple[PlaneSource, ...]:
    """The walls -x, +x, -y, +y: each at the plane of the sparse points beyond the camera
    centres' bounds on its side (above the floor band), or ``wall_margin_m`` outside them."""
    above = points[points[:, 2] > floor_z + cfg.floor_band_m]
    lo, hi = centres[:, :2].min(0), centres[:, :2].max(0)
    walls = []
    for axis, name in ((0, "x"), (1, "y")):
        for sign, bound in ((-1, lo[axis]), (1, hi[axis])):
            beyond = above[sign * (above[:, axis] - bound) > 0, axis]
            label = f"wall {'-' if sign < 0 else '+'}{name}"
            plane = _plane_at(beyond, cfg, cfg.wall_band_m, cfg.min_wall_points)
            if plane is not None:
                walls.append(PlaneSource(label, plane[0], MEASURED, plane[1]))
            else:
                walls.append(PlaneSource(label, float(bound + sign * cfg.wall_margin_m),
                                         ASSUMED, 0))
    return tuple(walls)


def grid_quad(origin: np.ndarray, edge_u: np.ndarray, edge_v: np.ndarray, cell_m: float
              ) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) and triangles (F, 3) of the rectangle origin + a edge_u + b edge_v,
    (a, b) in [0, 1]^2, split into cells of at most ``cell_m`` [m]; triangles wind
    counter-clockwise seen along -(edge_u x edge_v)."""
    nu = max(1, int(np.ceil(np.linalg.norm(edge_u) / cell_m)))
    nv = max(1, int(np.ceil(np.linalg.norm(edge_v) / cell_m)))
    a, b = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    verts = origin + a.reshape(-1, 1) * edge_u + b.reshape(-1, 1) * edge_v
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    v00 = (i * (nv + 1) + j).ravel()
    v10, v01, v11 = v00 + nv + 1, v00 + 1, v00 + nv + 2
    faces = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    return verts, faces.astype(np.int32)


def prior_surfaces(points: np.ndarray, centres: np.ndarray, cfg: FallbackConfig
                   ) -> tuple[SurfaceMesh, tuple[PlaneSource, ...]]:
    """The floor and the four walls as one mesh [m, world frame], and where each came from.

    Args:
        points: (N, 3) sparse points [m, world frame] (N may be 0).
        centres: (M, 3) estimated camera centres [m, world frame].
        cfg: the priors' settings.

    Raises:
        ConfigError: the floor (measured or assumed) is not below every camera.
    """
    points = np.asarray(points, float).reshape(-1, 3)
    floor = floor_plane(points, centres, cfg)
    lowest = float(centres[:, 2].min())
    if floor.position_m >= lowest:
        raise ConfigError("fallback.floor_z_m", f"the {floor.source} floor at z = "
                                                f"{floor.position_m:.2f} m is not below the "
                                                f"cameras (the lowest at z = {lowest:.2f} m): "
                                                "the estimated poses' world frame must have z "
                                                "up and the floor at fallback.floor_z_m")
    walls = wall_planes(points, centres, floor.position_m, cfg)
    x0, x1, y0, y1 = (w.position_m for w in walls)
    z0, h = floor.position_m, cfg.wall_height_m
    ex, ey, ez = np.array([x1 - x0, 0, 0]), np.array([0, y1 - y0, 0]), np.array([0, 0, h])
    o = np.array([x0, y0, z0])
    quads = [(o, ex, ey),                      # floor, normal +z
             (o, ez, ey), (o + ex, ey, ez),    # walls x0, x1, normals inward
             (o, ex, ez), (o + ey, ez, ex)]    # walls y0, y1
    verts, faces, offset = [], [], 0
    for origin, eu, ev in quads:
        v, f = grid_quad(origin, eu, ev, cfg.cell_m)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    return SurfaceMesh(np.concatenate(verts), np.concatenate(faces)), (floor, *walls)
