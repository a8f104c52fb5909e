"""How good a reconstruction is: pose, geometric, coverage and photometric errors.

Definitions (all in the world frame, metres):

* Camera-centre error: distance between each registered image's aligned camera centre and its
  true one (median, max).
* Accuracy: distances from points sampled uniformly on the reconstructed surface to the true
  world's surface (median, 90th percentile). Completeness: fraction of the true surface the
  demonstration saw (the true surface hit by the rays of a grid of pixels of every image at its
  true pose) that lies within ``completeness_tolerance_m`` of the reconstruction.
* Coverage of the reference's footprint: the footprint is the set of points of a square grid
  (spacing ``grid_m``) on the floor plane z = floor_z, inside the floor's extent (the true
  world's x-y bounds when it is given), that lie in the view of the policy camera from at least
  one reference state (in front of the camera and inside its image). A footprint point is
  covered when a vertical ray cast down from 1 m above it first meets the reconstructed mesh
  within ``tolerance_m`` of the floor. Coverage = covered / footprint points.
* Photometric error: policy-camera views (e.g. 64 x 64) rendered from the reconstruction and
  from the true world at the same states, along the reference and at states drawn uniformly in
  the tube box around it: mean absolute grey-level difference over all pixels and over the
  pixels where the reconstruction is not empty, and the fraction of white (255, no surface)
  pixels in each.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from tubeaug.reconstruction.fusion import SurfaceMesh
from tubeaug.reconstruction.raycast import raycasting_scene
from tubeaug.reconstruction.summaries import CentreErrors, GeometricErrors, ViewErrors
from tubeaug.reconstruction.texture import pixel_rays
from tubeaug.vision.camera.pinhole import invert_rigid

if TYPE_CHECKING:
    import open3d as o3d

RAY_HEIGHT_M = 1.0


def centre_errors(poses: np.ndarray, registered: np.ndarray, true_poses: np.ndarray
                  ) -> CentreErrors:
    """Median and max distance [m] of registered camera centres (poses (N, 4, 4), registered
    (N,) bool) to the true ones."""
    err = np.linalg.norm(poses[registered, :3, 3] - true_poses[registered, :3, 3], axis=1)
    return CentreErrors(float(np.median(err)), float(err.max()))


def sample_surface(mesh: SurfaceMesh, n: int, seed: int = 0) -> np.ndarray:
    """n points (n, 3) uniformly distributed on the mesh's area."""
    rng = np.random.default_rng(seed)
    v = mesh.vertices[mesh.faces]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    tri = rng.choice(len(area), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w0, w1, w2 = 1 - s, s * (1 - r2), s * r2
    t = v[tri]
    return t[:, 0] * w0[:, None] + t[:, 1] * w1[:, None] + t[:, 2] * w2[:, None]


def seen_true_surface(true_scene: o3d.t.geometry.RaycastingScene, true_poses: np.ndarray,
                      k: np.ndarray, size: tuple[int, int], step: int = 8) -> np.ndarray:
    """Points (Q, 3) of the true surface hit by every ``step``-th pixel of every image."""
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    w, h = size
    pts = []
    for t_ic in true_poses:
        rays = pixel_rays(t_ic, k, w, h)[::step, ::step].reshape(-1, 6)
        t = true_scene.cast_rays(o3c.Tensor(rays, o3c.float32, cpu))["t_hit"].numpy()
        ok = np.isfinite(t)
        pts.append(rays[ok, :3] + rays[ok, 3:] * t[ok, None])
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def seen_by_images(points: np.ndarray, true_scene: o3d.t.geometry.RaycastingScene,
                   poses: np.ndarray, k: np.ndarray, size: tuple[int, int],
                   tolerance_m: float = 0.05) -> np.ndarray:
    """Which points (Q, 3) of the true surface some image at ``poses`` (true) saw: inside its
    image, in front, and not occluded (the true surface's depth at that pixel matches)."""
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    w, h = size
    seen = np.zeros(len(points), bool)
    for t_ic in poses:
        todo = np.flatnonzero(~seen)
        if len(todo) == 0:
            break
        t_ci = invert_rigid(t_ic)
        pc = points[todo] @ t_ci[:3, :3].T + t_ci[:3, 3]
        z = pc[:, 2]
        front = z > 1e-3
        todo, pc, z = todo[front], pc[front], z[front]
        u = np.round(k[0, 0] * pc[:, 0] / z + k[0, 2]).astype(int)
        v = np.round(k[1, 1] * pc[:, 1] / z + k[1, 2]).astype(int)
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        todo, u, v, z = todo[inside], u[inside], v[inside], z[inside]
        rays = o3c.Tensor(pixel_rays(t_ic, k, w, h), o3c.float32, cpu)
        depth = true_scene.cast_rays(rays)["t_hit"].numpy()
        seen[todo[np.abs(depth[v, u] - z) <= tolerance_m + 0.01 * z]] = True
    return seen


def geometric_errors(mesh: SurfaceMesh, true_vertices: np.ndarray, true_faces: np.ndarray,
                     true_poses: np.ndarray, k: np.ndarray, size: tuple[int, int],
                     tolerance_m: float = 0.05, n_samples: int = 200_000) -> GeometricErrors:
    """Accuracy (median, p90 [m]) and completeness (fraction within ``tolerance_m``)."""
    import open3d.core as o3c

    cpu = o3c.Device("CPU:0")
    true_scene = raycasting_scene(true_vertices, true_faces)
    pts = sample_surface(mesh, n_samples).astype(np.float32)
    dist = true_scene.compute_distance(o3c.Tensor(pts, o3c.float32, cpu)).numpy()
    seen = seen_true_surface(true_scene, true_poses, k, size).astype(np.float32)
    rec_scene = raycasting_scene(mesh.vertices, mesh.faces)
    back = rec_scene.compute_distance(o3c.Tensor(seen, o3c.float32, cpu)).numpy()
    return GeometricErrors(float(np.median(dist)), float(np.percentile(dist, 90)),
                           float(np.mean(back <= tolerance_m)), tolerance_m)


def footprint(poses: np.ndarray, k: np.ndarray, size: tuple[int, int], floor_z: float,
              grid_m: float, floor_bounds: np.ndarray | None = None) -> np.ndarray:
    """Grid points (G, 3) on the floor seen by some camera at poses T_IC (B, 4, 4).

    Args:
        poses: camera-to-world poses of the views whose footprints are united.
        k: (3, 3) intrinsics; size: (width, height) [px] of those views.
        floor_z: floor height [m]; grid_m: grid spacing [m].
        floor_bounds: (2, 2) [[x_min, y_min], [x_max, y_max]] of the floor, or None.
    """
    centre = poses[:, :3, 3]
    reach = float(np.max(np.abs(centre[:, 2] - floor_z))) * 6.0 + 1.0
    lo = centre[:, :2].min(0) - reach
    hi = centre[:, :2].max(0) + reach
    if floor_bounds is not None:
        lo, hi = np.maximum(lo, floor_bounds[0]), np.minimum(hi, floor_bounds[1])
    xs = np.arange(lo[0] + grid_m / 2, hi[0], grid_m)
    ys = np.arange(lo[1] + grid_m / 2, hi[1], grid_m)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, floor_z)], axis=1)
    inside = np.zeros(len(grid), bool)
    w, h = size
    for t_ic in poses:
        t_ci = invert_rigid(t_ic)
        pc = grid @ t_ci[:3, :3].T + t_ci[:3, 3]
        z = pc[:, 2]
        front = z > 1e-6
        u = np.where(front, k[0, 0] * pc[:, 0] / np.where(front, z, 1.0) + k[0, 2], -1e9)
        v = np.where(front, k[1, 1] * pc[:, 1] / np.where(front, z, 1.0) + k[1, 2], -1e9)
        inside |= (u >= -0.5) & (u <= w - 0.5) & (v >= -0.5) & (v <= h - 0.5)
    return grid[inside]


def coverage(mesh: SurfaceMesh, points: np.ndarray, tolerance_m: float) -> float:
    """Fraction of floor ``points`` (G, 3) whose vertical ray from 1 m above first meets the mesh
    within ``tolerance_m`` of the floor (0 for an empty footprint)."""
    import open3d.core as o3c

    if len(points) == 0:
        return 0.0
    scene = raycasting_scene(mesh.vertices, mesh.faces)
    rays = np.zeros((len(points), 6), np.float32)
    rays[:, :3] = points + np.array([0.0, 0.0, RAY_HEIGHT_M])
    rays[:, 5] = -1.0
    t = scene.cast_rays(o3c.Tensor(rays, o3c.float32, o3c.Device("CPU:0")))["t_hit"].numpy()
    return float(np.mean(np.abs(t - RAY_HEIGHT_M) <= tolerance_m))


def tube_states(reference: np.ndarray, half_widths: np.ndarray, n: int, seed: int
                ) -> np.ndarray:
    """n states (n, 8) drawn uniformly in the tube boxes around random reference states."""
    rng = np.random.default_rng(seed)
    base = reference[rng.integers(0, len(reference), n)]
    return base + rng.uniform(-1.0, 1.0, (n, 8)) * half_widths


def photometric_errors(recon_view: np.ndarray, true_view: np.ndarray,
                       white_seen: np.ndarray | None = None) -> ViewErrors:
    """Grey-level errors of two stacks of views (B, H, W) uint8 of the same states.

    ``white_seen`` (B, H, W) bool, when given, marks the white reconstruction pixels whose true
    surface point some demonstration image saw (``white_fraction_seen_by_demo``: white although
    photographed; the rest of the white was never photographed).
    """
    a, b = recon_view.astype(float), true_view.astype(float)
    full = recon_view < 255
    return ViewErrors(
        mae_grey=float(np.mean(np.abs(a - b))),
        mae_grey_nonwhite=float(np.mean(np.abs(a - b)[full])) if full.any() else None,
        white_fraction=float(np.mean(recon_view == 255)),
        white_fraction_true=float(np.mean(true_view == 255)), views=int(len(recon_view)),
        white_fraction_seen_by_demo=(None if white_seen is None
                                     else float(np.mean(white_seen & ~full))))
