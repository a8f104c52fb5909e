"""Pinhole camera rigidly mounted on the vehicle: intrinsics, mounting, poses and projection.

Frames (see also :mod:`tubeaug.dynamics.state`):

* World I: gravity-aligned, z up, x along the room's long side.
* Body B: x forward, y left, z up along the thrust; T_IB from the linear state (yaw 0).
* Camera C, OpenCV convention: x to the right of the image, y down the image, z forward along the
  optical axis. T_BC maps camera coordinates to body coordinates; T_IC = T_IB T_BC.

The default mounting looks straight down with the top of the image towards the body's nose:
x_C = -y_B (right), y_C = -x_B (down the image = backwards), z_C = -z_B (down). Seen from above,
the image then shows world +x upwards and world +y to the left, as a map with z towards the viewer.

Pixels: (u, v) = (column, row) with pixel centres at integers (OpenCV), image row 0 at the top.
Pixel (i, j) covers u in [j - 0.5, j + 0.5]; the principal point of a W x H image is
((W - 1) / 2, (H - 1) / 2). Square pixels: fx = fy = (W / 2) / tan(fov / 2), fov horizontal.

OpenGL conversion (the one place it is done): the renderer's clip-space matrix is
``P_cv @ T_CI`` where ``P_cv`` (see :func:`clip_from_camera`) acts directly on OpenCV camera
coordinates and puts the pixel (u, v) at GL window coordinates (u + 0.5, v + 0.5). Window row y
is stored as framebuffer row y, read back first, so the read-back array is already the image with
row 0 at the top (no flip). :func:`opengl_matrices` splits the same product into a conventional
GL view matrix (GL camera: x right, y up, z backwards; ``F T_CI`` with F = diag(1, -1, -1, 1)) and
a projection ``P_cv F``. The y flip reverses triangle winding, so the renderer does not cull faces.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from tubeaug.dynamics.state import pose_from_linear
from tubeaug.errors import require

Matrix4 = tuple[
    tuple[float, float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float, float],
    tuple[float, float, float, float],
]

ImageSource = Callable[[np.ndarray], np.ndarray]
"""What the camera sees from linear states: true states (B, 8) [p, v, roll, pitch] to images
(B, H, W) uint8 (a renderer's ``render_states``, possibly seen through
:func:`tubeaug.vision.camera.photometric.photometric_source`)."""



@runtime_checkable
class EpisodeImages(Protocol):
    """An :data:`ImageSource` whose images depend on each episode's past: a real camera's
    auto-exposure, latency and noise stream (``tubeaug.vision.onboard``). A rollout calls
    :meth:`start` with its episodes' seeds and then, at every step, the capture it returned with
    the true states (n, 8) of the episodes still flying and their rows (n,) among the seeds.
    Called directly (``source(x)``) it images independent states from a fresh camera."""

    def __call__(self, x: np.ndarray) -> np.ndarray:
        ...

    def start(self, seeds: Sequence[int]) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
        ...


#: Downward-facing mounting: x_C = -y_B, y_C = -x_B, z_C = -z_B, no offset.
T_BC_DOWNWARD: Matrix4 = (
    (0.0, -1.0, 0.0, 0.0),
    (-1.0, 0.0, 0.0, 0.0),
    (0.0, 0.0, -1.0, 0.0),
    (0.0, 0.0, 0.0, 1.0),
)

#: GL camera frame from the OpenCV one (and back): flip y and z.
GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole camera with square pixels, rigidly mounted on the body.

    Attributes:
        fov_deg: horizontal field of view [deg], in (0, 180).
        width: image width [px].
        height: image height [px].
        near: near clipping distance along the optical axis [m].
        far: far clipping distance along the optical axis [m]; beyond it the image is white.
        T_BC: 4x4 rigid transform, camera (OpenCV frame) to body, rows of a homogeneous matrix;
            rotation orthonormal with determinant +1, translation in metres (body frame).
    """

    fov_deg: float = 100.0
    width: int = 64
    height: int = 64
    near: float = 0.01
    far: float = 10.0
    T_BC: Matrix4 = T_BC_DOWNWARD

    def __post_init__(self) -> None:
        require(0.0 < self.fov_deg < 180.0, "camera.fov_deg",
                f"must lie in the open interval (0, 180) degrees, got {self.fov_deg}")
        for name in ("width", "height"):
            value = getattr(self, name)
            require(isinstance(value, (int, np.integer)) and bool(value > 0), f"camera.{name}",
                    f"must be a positive number of pixels, got {value!r}")
            require(value <= 4096, f"camera.{name}", f"must be at most 4096 pixels, got {value}")
        require(self.near > 0, "camera.near", f"must be positive, got {self.near}")
        require(self.far > self.near, "camera.far",
                f"must exceed camera.near = {self.near}, got {self.far}")
        t = np.asarray(self.T_BC, dtype=float)
        require(t.shape == (4, 4), "camera.T_BC", f"must be a 4x4 matrix, got shape {t.shape}")
        require(bool(np.all(np.isfinite(t))), "camera.T_BC", "must be finite")
        require(bool(np.allclose(t[3], [0, 0, 0, 1])), "camera.T_BC",
                "last row must be [0, 0, 0, 1] (a rigid transform)")
        r = t[:3, :3]
        require(bool(np.allclose(r.T @ r, np.eye(3), atol=1e-6)) and np.linalg.det(r) > 0,
                "camera.T_BC", "rotation block must be orthonormal with determinant +1")

    @property
    def t_bc(self) -> np.ndarray:
        """T_BC as a (4, 4) array."""
        return np.asarray(self.T_BC, dtype=float)

    @property
    def focal_px(self) -> float:
        """Focal length fx = fy [px]."""
        return 0.5 * self.width / float(np.tan(np.radians(self.fov_deg) / 2.0))

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) [px], pixel centres at integers."""
        return (self.width - 1) / 2.0, (self.height - 1) / 2.0

    @property
    def intrinsics(self) -> np.ndarray:
        """K (3, 3): [u, v, 1]^T ~ K [x_C, y_C, z_C]^T, pixels."""
        f = self.focal_px
        cx, cy = self.principal_point
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])

    def with_size(self, width: int, height: int | None = None) -> CameraConfig:
        """The same camera at another resolution (same field of view)."""
        return CameraConfig(self.fov_deg, width, width if height is None else height,
                            self.near, self.far, self.T_BC)


def camera_poses(x: np.ndarray, camera: CameraConfig) -> np.ndarray:
    """Camera poses T_IC (..., 4, 4) = T_IB(x) T_BC of linear states x (..., 8), yaw 0."""
    return pose_from_linear(x) @ camera.t_bc


def invert_rigid(t: np.ndarray) -> np.ndarray:
    """Inverse (..., 4, 4) of rigid transforms t (..., 4, 4)."""
    t = np.asarray(t, dtype=float)
    r = np.swapaxes(t[..., :3, :3], -1, -2)
    out = np.zeros_like(t)
    out[..., :3, :3] = r
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", r, t[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def project(points_world: np.ndarray, t_ic: np.ndarray, camera: CameraConfig
            ) -> tuple[np.ndarray, np.ndarray]:
    """Project world points into the image of a camera at pose T_IC.

    Args:
        points_world: (..., 3) points in the world frame [m].
        t_ic: (4, 4) camera pose (camera to world), broadcastable with the points' batch shape.
        camera: intrinsics.

    Returns:
        uv: (..., 2) pixel coordinates (column, row), pixel centres at integers.
        depth: (...,) z_C [m]; a point is in front of the camera where depth > 0.
    """
    p = np.asarray(points_world, dtype=float)
    t_ci = invert_rigid(t_ic)
    pc = np.einsum("...ij,...j->...i", t_ci[..., :3, :3], p) + t_ci[..., :3, 3]
    z = pc[..., 2]
    k = camera.intrinsics
    with np.errstate(divide="ignore", invalid="ignore"):
        u = k[0, 0] * pc[..., 0] / z + k[0, 2]
        v = k[1, 1] * pc[..., 1] / z + k[1, 2]
    return np.stack([u, v], axis=-1), z


def clip_from_camera(camera: CameraConfig) -> np.ndarray:
    """P_cv (4, 4): OpenCV camera coordinates to GL clip coordinates (see the module docstring).

    x_ndc = 2 (u + 0.5) / W - 1, y_ndc = 2 (v + 0.5) / H - 1 with (u, v) the pixel of the point,
    z_ndc = -1 at depth ``near`` and +1 at ``far``; w_clip = z_C.
    """
    w, h = camera.width, camera.height
    f = camera.focal_px
    cx, cy = camera.principal_point
    n, fa = camera.near, camera.far
    return np.array(
        [
            [2.0 * f / w, 0.0, 2.0 * (cx + 0.5) / w - 1.0, 0.0],
            [0.0, 2.0 * f / h, 2.0 * (cy + 0.5) / h - 1.0, 0.0],
            [0.0, 0.0, (fa + n) / (fa - n), -2.0 * fa * n / (fa - n)],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )


def clip_from_world(t_ic: np.ndarray, camera: CameraConfig) -> np.ndarray:
    """The renderer's model-view-projection matrices (..., 4, 4) = P_cv T_CI."""
    return clip_from_camera(camera) @ invert_rigid(t_ic)


def opengl_matrices(t_ic: np.ndarray, camera: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Conventional GL (view, projection) with projection @ view == :func:`clip_from_world`.

    view = F T_CI maps world points into the GL camera frame (x right, y up, z backwards);
    projection = P_cv F is a GL perspective matrix whose y row is negated, so that image row 0
    (the top) is framebuffer row 0. Both are row-major numpy arrays (transpose for GL upload).
    """
    view = GL_FROM_CV @ invert_rigid(t_ic)
    return view, clip_from_camera(camera) @ GL_FROM_CV
